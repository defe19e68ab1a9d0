"""treemesh for Python: the C++ TreeMeshGPT tokenizer, mesh pipeline and generation.

Arrays are numpy: V float64 #V by 3, F int32 #F by 3 (corner indices, counter-clockwise).
Errors raise ValueError (bad input) or OSError (files) with treemesh's one-line message.
See docs/python.md.
"""
import os as _os

import numpy as _numpy

from . import _core

if int(_numpy.__version__.split(".")[0]) >= 2 and _core._pybind11_version < (2, 12):
    # measured: tokenize's targets came back as zeros under numpy 2.4.6 with pybind11 2.10.3
    raise ImportError(f"treemesh was built with pybind11 {'.'.join(map(str, _core._pybind11_version))}, which "
                      f"returns wrong arrays under numpy {_numpy.__version__}: use numpy < 2 (Debian 12's 1.24) or "
                      "rebuild treemesh with pybind11 >= 2.12")

from ._core import (  # noqa: F401  (the public API)
    EOS,
    STOP,
    __version__,
    chamfer,
    detokenize,
    evaluate,
    normal_consistency,
    prepare,
    read_mesh,
    sample_points,
    tokenize,
    write_mesh,
)
from .dataset import Dataset, pad_collate  # noqa: F401  (pure Python; torch only when asked for)
from .interop import from_open3d, from_trimesh, to_open3d, to_trimesh  # noqa: F401  (imported when called)

__all__ = [
    "read_mesh", "write_mesh", "prepare", "tokenize", "detokenize", "sample_points",
    "chamfer", "normal_consistency", "evaluate", "generate", "complete", "remesh", "default_model", "STOP", "EOS",
    "Dataset", "pad_collate", "to_trimesh", "from_trimesh", "to_open3d", "from_open3d",
]


def _torch_module():
    """The generation extension, loaded (with LibTorch) on first use."""
    try:
        from . import _torch
    except ImportError as e:
        raise ImportError("treemesh.generate needs the LibTorch part of treemesh, which this build does not have "
                          f"(built with TREEMESH_WITH_TORCH=OFF?): {e}") from e
    return _torch


def default_model():
    """The weights file generate() uses when given no model, and how it was chosen.

    As the CLI: $TREEMESH_MODEL, else the bundled model installed beside this package
    (PREFIX/share/treemesh/models/default/model.tmw), else the source tree's.
    Returns (path, source); raises ValueError when there is none.
    """
    from . import _paths
    if not _os.environ.get("TREEMESH_MODEL") and _paths.INSTALLED_SHARE_RELATIVE:
        here = _os.path.dirname(_os.path.abspath(__file__))
        installed = _os.path.normpath(_os.path.join(here, _paths.INSTALLED_SHARE_RELATIVE, "models", "default", "model.tmw"))
        if _os.path.isfile(installed):
            return installed, "installed default"
    return _torch_module().resolve_model("")


def _model_path(model):
    """The weights file for `model` as the CLI's --model resolves it: None is the default
    model, 7bit / 9bit / an address / hf:ORG/REPO/FILE are fetched once into the model folder
    ($TREEMESH_MODEL_DIR), anything else (a file, random:PRESET) is used as given."""
    if model is None:
        return default_model()[0]
    return _torch_module().resolve_model(str(model))[0]


def generate(points, model=None, seed=0, samples=1, best_of=0, max_steps=0, max_faces=0, top_k=None,
             temperature=None, paper=False, n_eos=None, greedy=False, ignore_eos=False, reference_resampling=False,
             dtype="bf16", up=None, normalize=True, fix_normals=True, threads=0):
    """Generates a mesh from a point cloud (points: float #points by 3), as `treemesh generate`.

    model: a weights file (.tmw, .safetensors, .pt), "7bit" / "9bit" / an address /
    "hf:ORG/REPO/FILE" (fetched once into $TREEMESH_MODEL_DIR, as the CLI's --model),
    "random:PRESET[:SEED]", or None for the default model (default_model()). The points are
    turned from `up` ("y" or "z"; default: the model's up axis) to the model's, normalized as
    the reference's inference prep unless normalize=False, and the result is turned back. The
    GIL is released while it runs, so other Python threads keep going.

    The options are the CLI's: samples=N decodes N seeds (seed..seed+N-1) together and returns
    a list; best_of=N decodes N and returns the one nearest the points (Chamfer distance);
    top_k, temperature (one temperature at every step; None: the default schedule), paper (the
    paper's sampling settings, refined by the options given), n_eos (EOS bias per component),
    greedy, ignore_eos, reference_resampling, max_steps, max_faces.

    Returns (V float64 #V by 3, F int32 #F by 3, info) where info holds stop_reason ("eos",
    "max-steps", "max-faces", ...), steps, seconds, sample, seed (and chamfer_to_points with
    best_of); with samples > 1, a list of such tuples.
    """
    _torch = _torch_module()  # LibTorch is loaded here, not at import
    model = _model_path(model)
    return _torch.generate(points, str(model), seed=seed, samples=samples, best_of=best_of, max_steps=max_steps,
                           max_faces=max_faces, top_k=-1 if top_k is None else top_k,
                           temperature=0.0 if temperature is None else temperature, paper=paper,
                           n_eos=float("nan") if n_eos is None else n_eos, greedy=greedy, ignore_eos=ignore_eos,
                           reference_resampling=reference_resampling, dtype=dtype, up=up or "", normalize=normalize,
                           fix_normals=fix_normals, threads=threads)


def complete(V, F, points, model=None, seed=0, samples=1, max_steps=0, max_faces=0, top_k=None, greedy=False,
             dtype="bf16", up=None, normalize=True, threads=0):
    """Completes a partial mesh (V #V by 3, F #F by 3) from the whole object's points.

    The partial's faces are kept exactly: its tree sequence is forced through the decoder and
    generation goes on from the state it leaves (docs/complete.md). The partial must be in the
    points' frame; both are normalized together (by the points' bounding box) unless
    normalize=False. max_steps and max_faces count the partial's steps and faces too.

    Returns (V, F, info), V and F starting with the partial's own, info holding kept_faces,
    new_faces, dropped_faces, forced_steps, steps, seconds, stop_reason and seam (open_edges,
    joined, still_open, misoriented, non_manifold_edges, manifold); with samples > 1, a list of
    such tuples (seeds seed..seed+samples-1). Raises ValueError for a partial that cannot be
    tokenized or does not fit the model.
    """
    _torch = _torch_module()
    model = _model_path(model)
    return _torch.complete(V, F, points, None, str(model), seed=seed, samples=samples, max_steps=max_steps,
                           max_faces=max_faces, top_k=-1 if top_k is None else top_k, greedy=greedy, dtype=dtype,
                           up=up or "", normalize=normalize, threads=threads)


def remesh(V, F, region, points=None, model=None, seed=0, samples=1, max_steps=0, max_faces=0, top_k=None,
           greedy=False, dtype="bf16", up=None, normalize=True, threads=0):
    """Regenerates the faces `region` (face indices) of a mesh, keeping every other face exactly.

    The rest of the mesh is completed (as complete()) conditioned on `points`, by default
    points sampled on the whole mesh, and of the new faces those nearer the removed region than
    the kept surface are kept. Returns what complete() returns.
    """
    _torch = _torch_module()
    model = _model_path(model)
    return _torch.complete(V, F, points, region, str(model), seed=seed, samples=samples, max_steps=max_steps,
                           max_faces=max_faces, top_k=-1 if top_k is None else top_k, greedy=greedy, dtype=dtype,
                           up=up or "", normalize=normalize, threads=threads)
