#!/usr/bin/env bash
# What the server tests need beyond the Python packages (which pyproject.toml lists):
#   - Debian chromium (+ a font) for the viewer test in headless Chromium;
#   - node + npm (Debian's, only when missing) for the two npm steps below;
#   - npm gltf-validator (tests/serve/package-lock.json), the Khronos glTF validator;
#   - npm three (ngif_serve/static/package-lock.json), vendored into ngif_serve/static/vendor/.
# Idempotent; needs root for apt (CI runs as root). About 30-40 s on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."

apt_install() {
  if [ -z "${NGIF_APT_UPDATED:-}" ]; then apt-get update -qq; NGIF_APT_UPDATED=1; fi
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@" >/dev/null
}

command -v chromium >/dev/null || apt_install chromium fonts-dejavu-core
command -v npm >/dev/null || apt_install nodejs npm
(cd tests/serve && npm ci --no-audit --no-fund --loglevel=error)
sh ngif_serve/static/vendor.sh
echo "serve deps: $(chromium --version 2>/dev/null | head -1); node $(node --version)"
