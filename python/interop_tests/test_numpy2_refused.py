"""treemesh built with Debian's pybind11 2.10 under numpy 2 (what the torch venv of
scripts/install-libtorch2.sh has): pybind11 < 2.12 reads numpy 2's dtype descriptors wrongly
and tokenize's targets came back as zeros, so `import treemesh` refuses, saying why."""
import os
import subprocess

import pytest

from conftest import need


def test_import_refuses_numpy2_with_old_pybind11():
    import treemesh
    if treemesh._core._pybind11_version >= (2, 12):
        pytest.skip(f"built with pybind11 {treemesh._core._pybind11_version}, which reads numpy 2 correctly")
    torch = need("torch")
    # torch/__init__.py -> torch -> site-packages -> python3.X -> lib -> the venv
    python = os.path.join(os.path.dirname(torch.__file__), "..", "..", "..", "..", "bin", "python")
    numpy = subprocess.run([python, "-c", "import numpy; print(numpy.__version__)"], capture_output=True, text=True)
    if numpy.returncode != 0 or int(numpy.stdout.split(".")[0]) < 2:
        pytest.skip(f"torch's venv has no numpy 2 ({numpy.stdout.strip() or numpy.stderr.strip()})")
    r = subprocess.run([python, "-c", "import treemesh"], capture_output=True, text=True, env=dict(os.environ))
    assert r.returncode != 0
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("ImportError: treemesh was built with pybind11 2.") and f"numpy {numpy.stdout.strip()}" in last, r.stderr
