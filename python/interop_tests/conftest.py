"""Shared by the interop tests: where the data, the CLI and the bundled model are, and `need`,
which skips a test naming the PyPI package it lacks. ctest (python.interop) runs them with the
venv of scripts/install-python-interop.sh, where every package is installed."""
import importlib
import os
import subprocess

import pytest

SRC = os.environ.get("TREEMESH_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
SHARED = os.path.join(SRC, "..", "shared")
CLI = os.environ.get("TREEMESH_CLI", "treemesh")
MODEL = os.path.join(SRC, "models", "default")
NUT = os.path.join(SRC, "examples", "objaverse_nut.obj")


def need(module):
    """The module, or a skip that names the package and how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        pytest.skip(f"{module.split('.')[0]} is not installed here ({e}); scripts/install-python-interop.sh installs it")


def cli(*args, check=True):
    """The CLI's result for args (text); a failure shows its stderr."""
    r = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"treemesh {' '.join(map(str, args))} failed ({r.returncode}): {r.stderr}")
    return r
