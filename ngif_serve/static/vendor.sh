#!/bin/sh
# Install the viewer's browser dependencies from the npm registry (pinned by package-lock.json)
# and copy the files the page loads into vendor/ (served at /static/vendor/; no CDN at run time).
set -eu
cd "$(dirname "$0")"
npm ci --no-audit --no-fund --loglevel=error
rm -rf vendor
for f in LICENSE build/three.module.js build/three.core.js examples/jsm/controls/OrbitControls.js \
         examples/jsm/loaders/GLTFLoader.js examples/jsm/utils/BufferGeometryUtils.js \
         examples/jsm/utils/SkeletonUtils.js; do
  mkdir -p "vendor/three/$(dirname "$f")"
  cp "node_modules/three/$f" "vendor/three/$f"
done
rm -rf node_modules  # keep only vendor/ (package data ships static/**)
