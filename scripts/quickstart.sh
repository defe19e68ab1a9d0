#!/usr/bin/env bash
# Installs dependencies, builds, and runs the main job on the bundled example: generate a
# mesh from the nut's point cloud with the bundled model (models/default), then show it.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
mkdir -p out
build/apps/treemesh generate examples/objaverse_nut.obj -o out/nut_generated.obj \
  --model models/default/model.tmw --seed 0 --max-faces 2000
build/apps/treemesh inspect out/nut_generated.obj --bits 7 || true
build/apps/treemesh render out/nut_generated.obj -o out/nut_generated.png
echo "quickstart: wrote out/nut_generated.obj and out/nut_generated.png"
