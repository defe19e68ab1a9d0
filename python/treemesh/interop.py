"""Conversions between treemesh's (V, F) arrays and trimesh's Trimesh.

trimesh is optional: it is imported when a conversion is called, not by `import treemesh`.
"""
import numpy as np


def _trimesh():
    try:
        import trimesh
    except ImportError as e:
        raise ImportError(f"treemesh.to_trimesh / from_trimesh need the trimesh package (pip install trimesh): {e}") from e
    return trimesh


def to_trimesh(V, F):
    """A trimesh.Trimesh of the mesh V (#V by 3), F (#F by 3 corner indices), exactly as given:
    process=False, so trimesh neither merges vertices nor drops faces and the rows of V and F
    stay the rows of mesh.vertices and mesh.faces."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3:
        raise ValueError(f"V: expected #V by 3 coordinates, got shape {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3 or not np.issubdtype(F.dtype, np.integer):
        raise ValueError(f"F: expected #F by 3 integer corner indices, got shape {F.shape} of {F.dtype}")
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise ValueError(f"F: corner index {int(F.min()) if F.min() < 0 else int(F.max())} is outside 0..{len(V) - 1}")
    return _trimesh().Trimesh(vertices=V, faces=F, process=False)


def from_trimesh(mesh):
    """(V float64 #V by 3, F int32 #F by 3) of a trimesh.Trimesh, or of a trimesh.Scene (what
    trimesh.load returns for a glTF: its meshes with their node transforms, concatenated)."""
    trimesh = _trimesh()
    if isinstance(mesh, trimesh.Scene):
        mesh = mesh.to_geometry()
    if not isinstance(mesh, trimesh.Trimesh):
        raise TypeError(f"mesh: expected a trimesh.Trimesh or trimesh.Scene, got {type(mesh).__name__}")
    V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    F = np.ascontiguousarray(mesh.faces, dtype=np.int32)
    return V, F
