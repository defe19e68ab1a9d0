#!/usr/bin/env bash
# The bundled model's gates (models/default/MODEL.md), measured by `bench quality`: 200
# held-out procedural meshes (10 per family, `dataset synth --held-out`) and, given the
# folder of `dataset export --split eval`, the 132 held-out minetest meshes; one generation
# each (seed 0), against the decimation and convex-hull baselines at its face count.
# Usage: scripts/eval-default-model.sh MODEL OUT_DIR [MINETEST_DIR]
# Env: TREEMESH (default build/apps/treemesh), POINTS (metric samples per mesh, default 20000).
set -euo pipefail
MODEL=${1:?model weights}; OUT=${2:?output folder}; MINETEST=${3:-}
TM=${TREEMESH:-build/apps/treemesh}
mkdir -p "$OUT"
"$TM" dataset synth --held-out --count 10 -o "$OUT/eval-synth" > "$OUT/eval-synth.txt"
"$TM" bench quality "$OUT"/eval-synth/*.obj --out "$OUT/bq-synth" --model "$MODEL" --samples 1 --seed 0 \
  --baselines decimate,hull --points "${POINTS:-20000}" --gen-args "--threads 1" > "$OUT/bq-synth.md"
if [ -n "$MINETEST" ]; then
  "$TM" bench quality "$MINETEST"/*.obj --out "$OUT/bq-minetest" --model "$MODEL" --samples 1 --seed 0 \
    --baselines decimate,hull --points "${POINTS:-20000}" --gen-args "--threads 1" > "$OUT/bq-minetest.md"
fi
tail -n 12 "$OUT"/bq-*.md
