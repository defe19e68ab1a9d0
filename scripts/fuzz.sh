#!/usr/bin/env bash
# Runs the libFuzzer programs of fuzz/ (clang, ASan + UBSan, coverage-guided), each for
# SECONDS (default 60) on a copy of its seed files. Builds them into ./build-fuzz first.
# Usage: scripts/fuzz.sh [SECONDS] [TARGET...]   (targets: ckpt_open_fuzz tmw_open_fuzz
# safetensors_open_fuzz tmsq_parse_fuzz mesh_formats_fuzz scene_guard_fuzz config_json_fuzz pickle_fuzz
# shard_record_fuzz manifest_fuzz; default all). Crashing inputs are left in ./build-fuzz.
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(ckpt_open_fuzz tmw_open_fuzz safetensors_open_fuzz tmsq_parse_fuzz mesh_formats_fuzz scene_guard_fuzz
  config_json_fuzz pickle_fuzz shard_record_fuzz manifest_fuzz)
CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DTREEMESH_BUILD_FUZZ=ON -DTREEMESH_WITH_TORCH=OFF \
  -DTREEMESH_BUILD_TESTS=OFF -DTREEMESH_BUILD_BENCH=OFF > build-fuzz-configure.log 2>&1 ||
  { cat build-fuzz-configure.log; exit 1; }
cmake --build build-fuzz -j "$(nproc)" --target fuzz_programs
declare -A seeds=(
  [ckpt_open_fuzz]="tests/fixtures/ckpt"
  [tmw_open_fuzz]="fuzz/corpus/tmw"
  [safetensors_open_fuzz]="fuzz/corpus/safetensors"
  [tmsq_parse_fuzz]="fuzz/corpus/tmsq"
  [mesh_formats_fuzz]="tests/fixtures/dataset/real fuzz/corpus/points"
  [scene_guard_fuzz]="fuzz/corpus/scene"
  [config_json_fuzz]="fuzz/corpus/json"
  [pickle_fuzz]="fuzz/corpus/pickle"
  [shard_record_fuzz]="fuzz/corpus/shard"
  [manifest_fuzz]="fuzz/corpus/manifest"
)
for t in "${targets[@]}"; do
  corpus="build-fuzz/corpus/$t"
  mkdir -p "$corpus"
  for s in ${seeds[$t]}; do cp -n "$s"/* "$corpus"/ 2>/dev/null || true; done
  echo "== $t ($secs s)"
  (cd build-fuzz && "fuzz/$t" -max_total_time="$secs" -rss_limit_mb=2048 -print_final_stats=1 "corpus/$t")
done
