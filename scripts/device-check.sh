#!/usr/bin/env bash
# The GPU check (docs/gpu.md): on a fresh machine with an NVIDIA GPU, CMake, a C++ compiler,
# nvcc and a pip PyTorch but no Debian packages, builds the minimal torch build of treemesh
# against the pip LibTorch (header-only libraries, zlib and GoogleTest from .device/vendor,
# made by scripts/device-vendor.sh), runs the `cuda` tests, `bench train` and `bench decode`
# on the GPU, trains the bundled model further on .device/corpus for M minutes, exports the
# weights and prints a summary. Everything it writes for the caller goes to OUT.
#
# Usage: scripts/device-check.sh [--device cuda|cpu] [--minutes M] [--build-dir DIR] [--out DIR]
#                                [--emulate-bare] [--no-nccl]
#   --device cpu     the dry run of every step on this machine's CPU (smaller benchmarks)
#   --emulate-bare   configure as on a bare machine: Debian's packages are not looked for
#   --no-nccl        leave out the NCCL process group (built by default where the wheel has
#                    nccl.h, as in build-torch2/)
# Budget on one H100 (planned): build 2-3 min, tests and benchmarks 2 min, training M (3).
set -euo pipefail
cd "$(dirname "$0")/.."
device=cuda minutes=3 build=build-device out=${OUT:-out/device-check} bare=0 nccl=1
while [ $# -gt 0 ]; do
  case "$1" in
    --device) device=$2; shift 2 ;;
    --minutes) minutes=$2; shift 2 ;;
    --build-dir) build=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --emulate-bare) bare=1; shift ;;
    --nccl) nccl=1; shift ;;
    --no-nccl) nccl=0; shift ;;
    *) echo "device-check: unknown argument $1" >&2; exit 2 ;;
  esac
done
[ -d .device/vendor ] && [ -f .device/corpus/manifest.json ] || {
  echo "device-check: .device/ is missing: run scripts/device-vendor.sh DATASET first (and carry .device)" >&2; exit 1; }
# Logs and the run live in $work; OUT receives at most 8 files (the device tool's limit):
# the summary and, in this order, what exists of the weights, benchmarks, test and training
# logs, and on failure the log of the step that failed.
work=$build/device-check
mkdir -p "$out" "$work"
summary=$work/summary.txt
: > "$summary"
failed_log=""
finish() {
  local n=1 f
  cp "$summary" "$out/"
  for f in $failed_log model.tmw bench-train.txt bench-decode.txt cuda-tests.log train-log.jsonl train.log loss.svg; do
    [ -f "$work/$f" ] && [ $n -lt 8 ] && cp "$work/$f" "$out/" && n=$((n + 1))
  done
  return 0
}
trap finish EXIT
say() { echo "$*" | tee -a "$summary"; }
t0=$(date +%s)
elapsed() { echo $(( $(date +%s) - t0 ))s; }
jobs=$(nproc)

# 1. configure and build: as scripts/build-torch2.sh configures build-torch2/ (scripts/torch2-config.sh),
# against this machine's pip PyTorch, plus the vendored header-only packages
torch_prefix=$(python3 -c 'import torch; print(torch.utils.cmake_prefix_path)' 2>/dev/null || true)
generator=Ninja
command -v ninja >/dev/null || generator="Unix Makefiles"
cmake_args=(-S . -B "$build" -G "$generator" -DTREEMESH_VENDOR_DIR="$PWD/.device/vendor"
            -DTREEMESH_BUILD_PYTHON=OFF -DTREEMESH_BUILD_BENCH=OFF -DTREEMESH_BUILD_TESTS=ON -DTREEMESH_BUILD_FUZZ=OFF)
if [ -n "$torch_prefix" ]; then
  . scripts/torch2-config.sh
  torch_root=$(dirname "$(dirname "$torch_prefix")")
  [ "$nccl" = 1 ] && [ ! -f "$(dirname "$torch_root")/nvidia/nccl/include/nccl.h" ] && nccl=0  # a CPU wheel
  torch2_cmake_args "$torch_root" "$([ "$nccl" = 1 ] && echo nccl)"
  cmake_args+=("${TORCH2_ARGS[@]}")
fi
if [ "$bare" = 1 ]; then
  for p in fmt nlohmann_json CLI11 nanoflann GTest assimp meshoptimizer Qhull PNG LibArchive CURL Open3D benchmark; do
    cmake_args+=(-DCMAKE_DISABLE_FIND_PACKAGE_$p=ON)
  done
fi
say "device-check: $(uname -n), $(nproc) cores, torch at ${torch_prefix:-the system default}"
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | sed 's/^/  gpu: /' | tee -a "$summary"
failed_log=configure.log
cmake "${cmake_args[@]}" > "$work/configure.log" 2>&1 || { tail -30 "$work/configure.log"; exit 1; }
awk '/treemesh: this build leaves out/ {on = 1; print; next} on && /^  / {print; next} {on = 0}' "$work/configure.log" | tee -a "$summary"
failed_log=build.log
cmake --build "$build" -j "$jobs" --target treemesh treemesh_cuda_tests > "$work/build.log" 2>&1 || { grep -B2 -A12 "error" "$work/build.log" | head -60; exit 1; }
failed_log=""
say "built in $(elapsed)"
tm=$build/apps/treemesh
[ -x "$build/apps/treemesh-full" ] || { echo "device-check: no treemesh-full (LibTorch not found?)" >&2; exit 1; }

# 2. the cuda tests (they skip without a GPU)
set +e
ctest --test-dir "$build" -L cuda --output-on-failure --timeout 300 > "$work/cuda-tests.log" 2>&1
tests_rc=$?
set -e
say "cuda tests: $(grep -E 'tests passed|tests failed' "$work/cuda-tests.log" | tail -1) $(grep -c '(Skipped)' "$work/cuda-tests.log") skipped (rc $tests_rc, $(elapsed))"

# 3. benchmarks
# batch and length: the attention scores of a step are B x H x N x (P + N) per layer, kept
# for backward (batch 16 at 1,500 faces needed over 24 GB on the CPU)
# (the CPU dry run decodes the small preset: paper-7bit's bf16 prefill alone takes many
# minutes on a CPU without native bf16, where LibTorch's bf16 GEMM runs at 1-4 GFLOP/s)
if [ "$device" = cpu ]; then tb=2 tf=500; bt=(--steps 2 --warmup 1); bd=(--preset small --at 100 --steps 4)
else tb=8 tf=1000; bt=(--steps 10 --warmup 3); bd=(--preset paper-7bit --at 100,10000 --steps 32); fi
bt+=(--batch "$tb" --accumulate 1 --max-faces "$tf")
failed_log=bench-train.log
"$tm" bench train --data .device/corpus --device "$device" --preset small-cpu "${bt[@]}" --json > "$work/bench-train.txt" 2> "$work/bench-train.log"
grep -E "GEMM peak|tokens/s|^split|^full" "$work/bench-train.txt" | tee -a "$summary"
failed_log=bench-decode.txt
"$tm" bench decode --device "$device" --bf16 "${bd[@]}" > "$work/bench-decode.txt" 2>&1
tee -a "$summary" < "$work/bench-decode.txt" | tail -15
failed_log=""
say "benchmarks done ($(elapsed))"

# 4. training: the bundled model, further, on the carried corpus, for M minutes
run=$work/run
rm -rf "$run"
loaders=$(( jobs > 2 ? (jobs / 2 > 8 ? 8 : jobs / 2) : 1 ))
cat > "$work/train-config.json" <<JSON
{"preset": "small-cpu", "max_faces": $tf, "batch": $tb, "accumulate": 1, "lr": 1e-4, "schedule": "constant",
 "warmup": 20, "steps": 1000000, "checkpoint_every": 100, "val_every": 100, "val_samples": 64,
 "loader_threads": $loaders, "prefetch": 64, "seed": 11}
JSON
set +e
timeout --preserve-status -k 90 -s INT "${minutes}m" "$tm" train --data .device/corpus --config "$work/train-config.json" \
  --init-weights models/default/model.tmw --device "$device" --out "$run" > "$work/train.log" 2>&1
train_rc=$?
set -e
tail -3 "$work/train.log" | tee -a "$summary"
[ "$train_rc" = 0 ] || [ "$train_rc" = 130 ] || { echo "device-check: train exited $train_rc" >&2; failed_log=train.log; exit 1; }
"$tm" train --out "$run" --export "$work/model.tmw" | tee -a "$summary"
cp "$run/log.jsonl" "$work/train-log.jsonl"; cp "$run/loss.svg" "$work/" 2>/dev/null || true
python3 - "$run/log.jsonl" <<'PY' | tee -a "$summary" || true
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1])]
tr = [r for r in rows if r["type"] == "train"]; va = [r for r in rows if r["type"] == "val"]
if tr:
    tps = sum(r["tokens"] for r in tr) / max(1e-9, sum(r["seconds"] for r in tr))
    print(f"trained {len(tr)} steps, {sum(r['tokens'] for r in tr)} tokens, {tps:.0f} tokens/s; "
          f"loss {tr[0]['loss']:.4f} -> {sum(r['loss'] for r in tr[-20:]) / len(tr[-20:]):.4f} (mean of the last 20)")
for r in va:
    print(f"  val step {r['step']}: loss {r['loss']:.4f}")
PY
say "device-check: done in $(elapsed); cuda tests rc $tests_rc"
exit $tests_rc
