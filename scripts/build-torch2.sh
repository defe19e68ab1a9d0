#!/usr/bin/env bash
# Configures and builds treemesh against the pip LibTorch 2.x with CUDA
# (scripts/install-libtorch2.sh) into ./build-torch2: the CUDA LibTorch, NCCL process groups
# (TREEMESH_WITH_NCCL, nccl.h from the nvidia-nccl wheel) and the cuda tests, for the Hopper
# GPUs of the project's device machines (TORCH_CUDA_ARCH_LIST, default 9.0). No GPU is needed
# to build: CUDA code compiles and links against the toolkit (nvcc) and the wheel's libraries,
# and on the CPU the same binaries run the test suite (scripts/test-torch2.sh). The Python
# module and the core-only benchmark programs are built in ./build only (Debian's LibTorch).
# The configuration itself is scripts/torch2-config.sh (shared with scripts/device-check.sh).
# Usage: scripts/build-torch2.sh [extra cmake -D options]     (BUILD_DIR=... for another folder)
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/ccache-env.sh
build=${BUILD_DIR:-build-torch2}
prefix=$(scripts/install-libtorch2.sh | tail -1)  # .../site-packages/torch/share/cmake
torch_root=$(dirname "$(dirname "$prefix")")      # .../site-packages/torch
. scripts/torch2-config.sh
torch2_cmake_args "$torch_root" nccl
command -v nvcc >/dev/null || { echo "build-torch2: nvcc not found (the CUDA toolkit)" >&2; exit 1; }
cmake -S . -B "$build" -G Ninja "${TORCH2_ARGS[@]}" \
  -DTREEMESH_BUILD_PYTHON=OFF -DTREEMESH_BUILD_BENCH=OFF -DTREEMESH_BUILD_TESTS=ON "$@" \
  > "$build-configure.log" 2>&1 || { cat "$build-configure.log"; exit 1; }
cache=$build/CMakeCache.txt  # (CMake prints "Found Torch" on the first configure only)
grep -q "^TORCH_LIBRARY:.*=$torch_root/lib/libtorch.so" "$cache" ||
  { grep "^TORCH_LIBRARY:" "$cache"; echo "build-torch2: CMake did not pick the pip LibTorch in $torch_root" >&2; exit 1; }
grep -q "^CMAKE_CUDA_COMPILER:.*nvcc" "$cache" ||
  { echo "build-torch2: the pip LibTorch configured without CUDA (see $build-configure.log)" >&2; exit 1; }
cmake --build "$build" -j "$(nproc)"
