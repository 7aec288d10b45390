#!/usr/bin/env bash
# Install ngif into .venv (Python 3.11) and run the main job: build the default synthetic subject
# (scans + training samples) under data/default. Rerunning completes an interrupted build.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e '.[train]'
.venv/bin/ngif-data build --out data/default "$@"
.venv/bin/ngif-data render --subject data/default --frames walk_006 jumping_jacks_012 kick_006 squat_012 \
    --out data/default/preview.png
