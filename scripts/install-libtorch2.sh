#!/usr/bin/env bash
# Installs the second LibTorch of treemesh: PyTorch 2.x from PyPI into a venv. Its wheel
# carries LibTorch's headers, libraries and CMake config (torch.utils.cmake_prefix_path), is
# built for CUDA 13 (the nvidia-* wheels beside it: cuDNN, NCCL, cuBLAS, ...) and runs on the
# CPU too. Prints the CMake prefix path as its last line.
#
# The version is pinned here (TORCH2_VERSION, 2.11.0: the PyTorch of the project's GPU
# machines). To change it, edit the pin or export TORCH2_VERSION=2.x.y: each version gets a
# venv of its own, so switching back costs nothing.
#
# Cached for reruns (CI runs on the same machine): the wheels in $TREEMESH_CACHE/wheels
# (2.6 GB, downloaded once; a rerun installs from them without the network), the venv in
# $TREEMESH_CACHE/torch-$TORCH2_VERSION (reused while `import torch` gives that version).
# TREEMESH_CACHE defaults to /var/cache/treemesh. Needs root for apt-get (python3-venv).
#
# Usage: scripts/install-libtorch2.sh        # installs if needed, prints the prefix path
set -euo pipefail
version=${TORCH2_VERSION:-2.11.0}
cache=${TREEMESH_CACHE:-/var/cache/treemesh}
venv=$cache/torch-$version
wheels=$cache/wheels
py=/usr/bin/python3  # Debian's Python (the python3 on PATH may be a pyenv shim)

have_torch() {
  [ -x "$venv/bin/python" ] && [ "$("$venv/bin/python" -c 'import torch; print(torch.__version__.split("+")[0])' 2>/dev/null)" = "$version" ]
}

if ! have_torch; then
  if ! "$py" -c 'import ensurepip, venv' 2>/dev/null; then
    echo "install-libtorch2: installing python3-venv" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq && apt-get install -y -qq --no-install-recommends python3-venv >&2
  fi
  mkdir -p "$wheels"
  rm -rf "$venv.partial"
  "$py" -m venv "$venv.partial"
  # Offline from the cached wheels first; only what is missing there comes from PyPI.
  if ! "$venv.partial/bin/pip" install -q --no-index --find-links "$wheels" "torch==$version" >&2 2>/dev/null; then
    echo "install-libtorch2: downloading torch==$version and its CUDA wheels into $wheels (about 2.6 GB, once)" >&2
    "$venv.partial/bin/pip" download -q -d "$wheels" "torch==$version" >&2
    "$venv.partial/bin/pip" install -q --no-index --find-links "$wheels" "torch==$version" >&2
  fi
  # numpy only silences torch's warning at import; it is small and cached the same way
  "$venv.partial/bin/pip" install -q --no-index --find-links "$wheels" numpy >&2 2>/dev/null ||
    { "$venv.partial/bin/pip" download -q -d "$wheels" numpy >&2 &&
      "$venv.partial/bin/pip" install -q --no-index --find-links "$wheels" numpy >&2; }
  rm -rf "$venv"
  mv "$venv.partial" "$venv"  # a venv's scripts name their own path: fix them up after the move
  sed -i "s|$venv.partial|$venv|g" "$venv"/bin/* 2>/dev/null || true
  have_torch || { echo "install-libtorch2: torch $version did not import from $venv" >&2; exit 1; }
  echo "install-libtorch2: torch $version in $venv" >&2
fi
"$venv/bin/python" -c 'import torch; print(torch.utils.cmake_prefix_path)'
