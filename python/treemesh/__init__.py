"""treemesh for Python: the C++ TreeMeshGPT tokenizer, mesh pipeline and generation.

Arrays are numpy: V float64 #V by 3, F int32 #F by 3 (corner indices, counter-clockwise).
Errors raise ValueError (bad input) or OSError (files) with treemesh's one-line message.
See docs/python.md.
"""
import os as _os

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

__all__ = [
    "read_mesh", "write_mesh", "prepare", "tokenize", "detokenize", "sample_points",
    "chamfer", "normal_consistency", "evaluate", "generate", "default_model", "STOP", "EOS",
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


def generate(points, model=None, seed=0, max_steps=0, max_faces=0, top_k=None, greedy=False,
             dtype="bf16", up=None, normalize=True, fix_normals=True, threads=0):
    """Generates a mesh from a point cloud (points: float #points by 3).

    model: a weights file (.tmw, .safetensors, .pt), "random:PRESET[:SEED]", or None for the
    default model (default_model()). The points are turned from `up` ("y" or "z"; default:
    the model's up axis) to the model's, normalized as the reference's inference prep unless
    normalize=False, and the result is turned back. The GIL is released while it runs, so
    other Python threads keep going.

    Returns (V float64 #V by 3, F int32 #F by 3, info) where info holds stop_reason ("eos",
    "max-steps", "max-faces", ...), steps and seconds.
    """
    _torch = _torch_module()  # LibTorch is loaded here, not at import
    if model is None:
        model = default_model()[0]
    return _torch.generate(points, str(model), seed=seed, max_steps=max_steps, max_faces=max_faces,
                           top_k=-1 if top_k is None else top_k, greedy=greedy, dtype=dtype,
                           up=up or "", normalize=normalize, fix_normals=fix_normals, threads=threads)
