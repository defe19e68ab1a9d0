#!/usr/bin/env bash
# The second LibTorch configuration's tests: builds ./build-torch2 against the pinned pip
# LibTorch 2.x with CUDA (scripts/build-torch2.sh; warnings are errors, as in ./build), then
# runs every test program linked with LibTorch there (labels torch and cuda; the cuda tests
# skip without a GPU). The core tests do not link LibTorch and run in ./build only.
# Usage (as root on Debian 12): scripts/test-torch2.sh [ctest args]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build-torch2.sh -DTREEMESH_WERROR=ON
ctest --test-dir build-torch2 -L 'torch|cuda' --output-on-failure --timeout 600 -j 2 "$@"
