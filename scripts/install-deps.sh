#!/usr/bin/env bash
# Installs every build and test dependency of treemesh from Debian's repository.
# Idempotent: packages already present are skipped by apt-get. Needs root.
# Usage: scripts/install-deps.sh [PACKAGE...]   (with names: only those, e.g. for test-arm.sh)
set -euo pipefail
PKGS=(
  build-essential cmake ninja-build ccache pkg-config git
  libassimp-dev libmeshoptimizer-dev libnanoflann-dev libcli11-dev libfmt-dev
  nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev zlib1g-dev libpng-dev
  libtorch-dev libopenblas0-openmp libtcmalloc-minimal4 libgoogle-perftools-dev
  libqhull-dev libopen3d-dev chromium libgloo-dev libarchive-dev
  # `treemesh model fetch` (the published weights over https): libcurl with OpenSSL
  libcurl4-openssl-dev
  assimp-testmodels
  # the viewer bundle of `treemesh view` (scripts/build-web.sh): three.js r111 and esbuild
  libjs-three esbuild
  # the Python module (python/, docs/python.md) and its tests (python3-yaml: the model-card check)
  pybind11-dev python3-pybind11 python3-pytest python3-numpy python3-dev python3-yaml
  # treemesh.to_open3d / from_open3d's test (python/interop_tests/test_open3d.py): 23 MB
  python3-open3d
  # the Blender add-on's headless test (integrations/blender/): Blender 3.4, 94 MB to download
  blender
  # clang and its runtime (libFuzzer, sanitizers) build the fuzz programs: scripts/fuzz.sh
  clang libclang-rt-14-dev
)
if [ $# -gt 0 ]; then PKGS=("$@"); fi
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "install-deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "install-deps: all ${#PKGS[@]} packages present"
fi
