#!/usr/bin/env bash
# Configures and builds treemesh (Release-with-debug-info, Ninja, ccache) into ./build.
# Usage: scripts/build.sh [extra cmake -D options]
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/ccache-env.sh
# The viewer bundle (Debian's three.js and esbuild) is built once; `treemesh view` inlines it.
if [ ! -f web/dist/treemesh-viewer.js ] && command -v esbuild >/dev/null 2>&1; then
  scripts/build-web.sh > build-web.log 2>&1 || { cat build-web.log; exit 1; }
fi
cmake -S . -B build -G Ninja "$@" > build-configure.log 2>&1 || { cat build-configure.log; exit 1; }
cmake --build build -j "$(nproc)"
