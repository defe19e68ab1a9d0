#!/usr/bin/env bash
# Builds web/dist/treemesh-viewer.js (three.js + OrbitControls + the viewer, one minified
# script) from Debian's packages: three.js r111 (libjs-three) bundled by esbuild 0.17
# (esbuild). `treemesh view` inlines it into every page it writes. No npm registry: the
# `three` import resolves to Debian's files through a throw-away node_modules.
# Usage: scripts/build-web.sh   (THREE_DIR=... to bundle another three.js tree)
set -euo pipefail
cd "$(dirname "$0")/../web"
three="${THREE_DIR:-/usr/share/javascript/three}"
for f in "$three/build/three.module.js" "$three/examples/jsm/controls/OrbitControls.js"; do
  [ -f "$f" ] || { echo "build-web: $f is missing (Debian: apt-get install libjs-three)" >&2; exit 1; }
done
command -v esbuild >/dev/null || { echo "build-web: esbuild is missing (Debian: apt-get install esbuild)" >&2; exit 1; }
modules="$(mktemp -d)"
trap 'rm -rf "$modules"' EXIT
mkdir -p "$modules/three" dist
ln -s "$three/build" "$modules/three/build"
ln -s "$three/examples" "$modules/three/examples"
echo '{"name": "three", "module": "build/three.module.js", "main": "build/three.module.js"}' > "$modules/three/package.json"
# Written beside the target and renamed: a failed build leaves no half-written bundle.
NODE_PATH="$modules" esbuild src/viewer.js --bundle --minify --format=iife --target=es2020 \
  --log-level=warning --outfile=dist/treemesh-viewer.js.tmp-build
mv dist/treemesh-viewer.js.tmp-build dist/treemesh-viewer.js
echo "build-web: web/dist/treemesh-viewer.js ($(stat -c %s dist/treemesh-viewer.js) bytes, three.js from $three)"
