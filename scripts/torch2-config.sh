# Sourced by scripts/build-torch2.sh and scripts/device-check.sh: the one definition of how
# treemesh configures against a pip LibTorch 2.x with CUDA, so that CI's build-torch2/ and
# the GPU machine's build are configured alike.
#   torch2_cmake_args TORCH_ROOT [nccl]   fills the array TORCH2_ARGS
# TORCH_ROOT: the wheel's torch/ folder (site-packages/torch). With "nccl": NCCL process
# groups on, nccl.h from the nvidia-nccl wheel beside it.
torch2_cmake_args() {
  local root=$1 nccl=${2:-}
  local site
  site=$(dirname "$root")
  # root first: its lib/ is then searched before /usr/lib (where Debian's LibTorch 1.13 may be)
  TORCH2_ARGS=(-DCMAKE_PREFIX_PATH="$root;$root/share/cmake"
               -DTORCH_CUDA_ARCH_LIST="${TORCH_CUDA_ARCH_LIST:-9.0}"  # Hopper: H100 / H200
               # as in ./build (where the Python module needs it): the core library's compile
               # lines are then the same, and ccache builds them once for both
               -DCMAKE_POSITION_INDEPENDENT_CODE=ON)
  # One OpenMP runtime: the wheel ships its own libgomp.so.1, which the binaries load first
  # (their RUNPATH); the kernels' OpenMP code links that one too, not GCC's.
  [ -f "$root/lib/libgomp.so.1" ] && TORCH2_ARGS+=(-DOpenMP_gomp_LIBRARY="$root/lib/libgomp.so.1")
  if [ "$nccl" = nccl ]; then
    TORCH2_ARGS+=(-DTREEMESH_WITH_NCCL=ON -DNCCL_INCLUDE_DIR="$site/nvidia/nccl/include")
  fi
  # the pip LibTorch's CMake config enables CUDA when it finds nvcc
  if ! command -v nvcc >/dev/null && [ -x /usr/local/cuda/bin/nvcc ]; then export PATH=$PATH:/usr/local/cuda/bin; fi
  return 0
}
