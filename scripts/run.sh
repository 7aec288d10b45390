#!/usr/bin/env bash
# Install the server into .venv (Python 3.11; no torch) and serve the bundled default model on
# http://127.0.0.1:8000 (viewer at /, POST /animate → GLB). Extra arguments go to ngif-serve.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e .
[ -f ngif_serve/static/vendor/three/build/three.module.js ] || sh ngif_serve/static/vendor.sh  # viewer JS from npm
exec .venv/bin/ngif-serve "$@"
