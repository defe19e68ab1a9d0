#!/usr/bin/env bash
# The bundled model's curriculum (models/default/MODEL.md, stages 4 to 6, and the mix after
# them): the procedural families of `treemesh dataset synth`, simple ones first, then all of
# them, then all of them mixed with the game-mesh corpus.
# Resumable: rerun the same command to continue a stage (its run folder keeps the config).
# Usage: scripts/train-curriculum.sh STAGE RUN_DIR INIT_WEIGHTS [STEPS]
#   STAGE         simple (boxes, prisms, cylinders, pyramids, cones, frustums) | all |
#                 mix (all families plus the corpus in $DATA, a share $SYNTH_WEIGHT synthetic)
#   RUN_DIR       run folder (created; if it exists the run resumes)
#   INIT_WEIGHTS  the weights to start from (the previous stage's export, or
#                 models/default/model.tmw for the first)
# Env: TREEMESH (the binary; default build/apps/treemesh-full; run from a copy, since a
# rebuild replaces the file under a running process), NICE (default 2), THREADS (default 2),
# LR (default 3e-4; stage 6 used 1e-4), DATA (mix: a dataset folder, `treemesh dataset build`),
# SYNTH_WEIGHT (mix: default 0.5), SEED (default 0: data order and augmentation; give each stage
# its own, or it draws the same meshes in the same order as the stage before).
# fp32: on a CPU without AVX512-BF16, bf16 autocast trains many times slower (bench train).
set -euo pipefail
STAGE=${1:?stage: simple, all or mix}; RUN=${2:?run folder}; INIT=${3:?initial weights}; STEPS=${4:-1500}
TM=${TREEMESH:-build/apps/treemesh-full}
DATA_ARGS=()
case "$STAGE" in
  simple) FAMILIES=box,bevel-box,prism,antiprism,cylinder,pyramid,cone,frustum ;;
  all) FAMILIES=all ;;
  mix)
    FAMILIES=all
    [ -n "${DATA:-}" ] || { echo "train-curriculum: mix needs DATA=DATASET_DIR (treemesh dataset build)" >&2; exit 2; }
    DATA_ARGS=(--data "$DATA" --synth-weight "${SYNTH_WEIGHT:-0.5}") ;;
  *) echo "train-curriculum: unknown stage '$STAGE' (simple, all or mix)" >&2; exit 2 ;;
esac
if [ -f "$RUN/config.json" ]; then
  exec nice -n "${NICE:-2}" "$TM" train --out "$RUN" --resume --steps "$STEPS" -q
fi
exec nice -n "${NICE:-2}" "$TM" train --out "$RUN" --synth "$FAMILIES" "${DATA_ARGS[@]}" --preset small-cpu \
  --init-weights "$INIT" --steps "$STEPS" --batch 8 --lr "${LR:-3e-4}" --warmup 20 --precision fp32 \
  --seed "${SEED:-0}" --threads "${THREADS:-2}" --checkpoint-every 50 --val-every 100 --val-samples 32 -q
