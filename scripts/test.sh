#!/usr/bin/env bash
# Install everything the tests need into .venv (Python 3.11) and run the whole suite, slow tests included.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e '.[train,dev,ray,openvino]'
bash .ci/serve_deps.sh  # Chromium, the glTF validator and the viewer's vendored three.js
.venv/bin/ruff check .
.venv/bin/ruff format --check .
.venv/bin/python -m pytest -q "$@"
