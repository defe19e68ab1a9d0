#!/usr/bin/env bash
# Builds web/dist/treemesh-viewer.js (three.js + OrbitControls + the viewer, one minified
# script) from the npm registry, pinned by web/package-lock.json. `treemesh view` inlines it
# into every page it writes. Needs node and npm (Debian: nodejs, npm).
set -euo pipefail
cd "$(dirname "$0")/../web"
npm ci --no-audit --no-fund
npm run build
