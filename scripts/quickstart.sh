#!/usr/bin/env bash
# Installs dependencies, builds what the main job needs (the two executables, not the tests
# or benchmarks), and runs the main job: a mesh from the nut's surface points with the
# bundled default model (models/default), inspected and rendered, then the same for a
# procedural nut of a family the model was trained on. Everything goes to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh -DTREEMESH_BUILD_TESTS=OFF -DTREEMESH_BUILD_BENCH=OFF
mkdir -p out
build/apps/treemesh generate examples/objaverse_nut.obj -o out/nut_generated.obj --seed 0 --save-points out/nut_points.ply
build/apps/treemesh inspect out/nut_generated.obj --bits 7 || true
build/apps/treemesh render out/nut_generated.obj -o out/nut_generated.png
# a held-out procedural nut: a family the bundled model was trained on (models/default/MODEL.md)
build/apps/treemesh generate examples/synth_hex_nut.obj -o out/synth_nut_generated.obj --seed 0
build/apps/treemesh render out/synth_nut_generated.obj -o out/synth_nut_generated.png
echo "quickstart: wrote out/nut_generated.obj, out/nut_points.ply, out/nut_generated.png," \
  "out/synth_nut_generated.obj and out/synth_nut_generated.png"
