#!/usr/bin/env bash
# Installs what the interop tests (python/interop_tests/, ctest python.interop) run against:
# the PyPI packages pinned in scripts/python-interop-requirements.txt (safetensors, trimesh,
# rtree, scipy, huggingface_hub; 62 MB of wheels, about 230 MB installed) in a venv made
# from Debian's /usr/bin/python3 with --system-site-packages, so it keeps the pytest,
# PyYAML and python3-open3d the module is tested with, and
# numpy at Debian's version (1.24.2: the module, built with Debian's pybind11 2.10, is wrong
# under numpy 2). torch is the pinned PyTorch 2.x of scripts/install-libtorch2.sh (the venv the
# second LibTorch build uses; CI installs it anyway), reached through a .pth file rather than
# installed a second time.
#
# Idempotent and cached: the venv ($TREEMESH_CACHE/python-interop, default
# /var/cache/treemesh) is reused while its stamp matches the requirements file and torch's
# version; a change rebuilds it (pip's own cache keeps the wheels). Without the network it
# keeps what it has, and a package that cannot be installed is left out with a message: the
# tests that need it skip, naming it. TREEMESH_INTEROP_TORCH=0 leaves torch out (no 2.6 GB).
# Prints the venv's python as its last line. Needs root for apt-get (python3-venv).
#
# Usage: scripts/install-python-interop.sh
set -euo pipefail
cd "$(dirname "$0")/.."
cache=${TREEMESH_CACHE:-/var/cache/treemesh}
venv=$cache/python-interop
req=scripts/python-interop-requirements.txt
py=/usr/bin/python3  # Debian's Python: the one the module is built for (not a pyenv shim)

torch_site=""
if [ "${TREEMESH_INTEROP_TORCH:-1}" = 1 ]; then
  if scripts/install-libtorch2.sh > /dev/null; then
    torch_site=$(ls -d "$cache/torch-${TORCH2_VERSION:-2.11.0}"/lib/python3*/site-packages 2>/dev/null | head -1)
  else
    echo "install-python-interop: torch could not be installed (scripts/install-libtorch2.sh failed); the torch tests will skip" >&2
  fi
fi
stamp="$(sha256sum "$req" | cut -c1-16) torch:$torch_site numpy:$("$py" -c 'import numpy; print(numpy.__version__)')"

if [ ! -x "$venv/bin/python" ] || [ "$(cat "$venv/.stamp" 2>/dev/null)" != "$stamp" ]; then
  if ! "$py" -c 'import ensurepip, venv' 2>/dev/null; then
    echo "install-python-interop: installing python3-venv" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq && apt-get install -y -qq --no-install-recommends python3-venv >&2
  fi
  rm -rf "$venv.partial"
  "$py" -m venv --system-site-packages "$venv.partial"
  # numpy stays Debian's: the constraint makes pip keep it rather than upgrade it
  constraint=$(mktemp)
  "$py" -c 'import numpy; print("numpy==" + numpy.__version__)' > "$constraint"
  if ! "$venv.partial/bin/pip" install -q --disable-pip-version-check -c "$constraint" -r "$req" >&2; then
    # one by one, so that one package that cannot be had does not take the others with it
    grep -v '^\s*#' "$req" | grep -v '^\s*$' | while read -r pkg; do
      "$venv.partial/bin/pip" install -q --disable-pip-version-check -c "$constraint" "$pkg" >&2 ||
        echo "install-python-interop: $pkg could not be installed; its tests will skip" >&2
    done
    stamp="$stamp incomplete"  # try again next time
  fi
  if [ -n "$torch_site" ]; then
    # torch's venv has numpy 2, which would come first through the .pth; treemesh built with
    # Debian's pybind11 2.10 returns wrong arrays under numpy 2, so the venv gets its own copy
    # of Debian's numpy version (from PyPI), ahead of torch's on sys.path
    "$venv.partial/bin/pip" install -q --disable-pip-version-check --ignore-installed -r "$constraint" >&2 ||
      { echo "install-python-interop: numpy $(cat "$constraint") could not be installed; torch left out" >&2; torch_site=""; }
  fi
  rm -f "$constraint"
  if [ -n "$torch_site" ]; then
    site=$("$venv.partial/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
    echo "$torch_site" > "$site/treemesh-interop-torch.pth"
  fi
  echo "$stamp" > "$venv.partial/.stamp"
  rm -rf "$venv"
  mv "$venv.partial" "$venv"  # a venv's scripts name their own path: fix them up after the move
  sed -i "s|$venv.partial|$venv|g" "$venv"/bin/* "$venv"/pyvenv.cfg 2>/dev/null || true
  echo "install-python-interop: $(cd "$venv" && bin/python -m pip list --disable-pip-version-check 2>/dev/null |
    grep -iE '^(safetensors|trimesh|rtree|scipy|huggingface.hub|numpy) ' | tr -s ' ' | tr '\n' ' ')in $venv" >&2
fi
echo "$venv/bin/python"
