#!/usr/bin/env bash
# Installs dependencies, builds, and runs the main job on the bundled example.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
mkdir -p out
build/apps/treemesh inspect examples/objaverse_nut.obj
build/apps/treemesh tokenize examples/objaverse_nut.obj -o out/nut.json
build/apps/treemesh detokenize out/nut.json -o out/nut_decoded.obj
echo "quickstart: wrote out/nut.json (tree sequence) and out/nut_decoded.obj (decoded mesh)"
