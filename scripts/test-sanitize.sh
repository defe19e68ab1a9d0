#!/usr/bin/env bash
# The core suite under AddressSanitizer + UndefinedBehaviorSanitizer: builds the core
# library, the CLI, the core tests and the fuzz replay programs without LibTorch or
# benchmarks into ./build-asan (TREEMESH_SANITIZE=ON) and runs ctest's "core" label there.
# Any sanitizer report aborts its test. Usage: scripts/test-sanitize.sh [ctest args, e.g.
# -R 'CkptHostile|DecodeFuzz|GameFormats|fuzz_replay' for the hostile-input tests only]
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/ccache-env.sh
scripts/install-deps.sh
cmake -S . -B build-asan -G Ninja -DTREEMESH_SANITIZE=ON -DTREEMESH_WITH_TORCH=OFF \
  -DTREEMESH_BUILD_BENCH=OFF > build-asan-configure.log 2>&1 || { cat build-asan-configure.log; exit 1; }
cmake --build build-asan -j "$(nproc)"
# detect_leaks: a test that leaks fails too. halt_on_error: the first UBSan report ends it.
export ASAN_OPTIONS="detect_leaks=1:strict_string_checks=1:check_initialization_order=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:${UBSAN_OPTIONS:-}"
ctest --test-dir build-asan --output-on-failure --timeout 900 -j "$(nproc)" -L core "$@"
