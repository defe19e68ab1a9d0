"""Conversions between treemesh's (V, F) arrays and trimesh's Trimesh or Open3D's TriangleMesh.

Both are optional: each is imported when a conversion is called, not by `import treemesh`.
"""
import numpy as np


def _optional(module, what, install):
    """The optional package `module`, imported now; ImportError saying what needs it and how to
    install it when it is missing."""
    try:
        return __import__(module)
    except ImportError as e:
        raise ImportError(f"treemesh.{what} need {install}: {e}") from e


def _trimesh():
    return _optional("trimesh", "to_trimesh / from_trimesh", "the trimesh package (pip install trimesh)")


def _checked(V, F):
    """V as float64 #V by 3 and F as #F by 3 indices into it; ValueError naming the argument."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3:
        raise ValueError(f"V: expected #V by 3 coordinates, got shape {V.shape}")
    if F.ndim != 2 or F.shape[1] != 3 or not np.issubdtype(F.dtype, np.integer):
        raise ValueError(f"F: expected #F by 3 integer corner indices, got shape {F.shape} of {F.dtype}")
    if F.size and (F.min() < 0 or F.max() >= len(V)):
        raise ValueError(f"F: corner index {int(F.min()) if F.min() < 0 else int(F.max())} is outside 0..{len(V) - 1}")
    return V, F


def to_trimesh(V, F):
    """A trimesh.Trimesh of the mesh V (#V by 3), F (#F by 3 corner indices), exactly as given:
    process=False, so trimesh neither merges vertices nor drops faces and the rows of V and F
    stay the rows of mesh.vertices and mesh.faces."""
    V, F = _checked(V, F)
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


def _open3d():
    return _optional("open3d", "to_open3d / from_open3d", "Open3D (pip install open3d, or Debian's python3-open3d)")


def to_open3d(V, F):
    """An open3d.geometry.TriangleMesh of V, F (copied into Open3D's own vectors, rows kept)."""
    V, F = _checked(V, F)
    o3d = _open3d()
    return o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(F.astype(np.int32)))


def from_open3d(mesh):
    """(V float64 #V by 3, F int32 #F by 3) of an open3d.geometry.TriangleMesh."""
    o3d = _open3d()
    if not isinstance(mesh, o3d.geometry.TriangleMesh):
        raise TypeError(f"mesh: expected an open3d.geometry.TriangleMesh, got {type(mesh).__name__}")
    return (np.ascontiguousarray(np.asarray(mesh.vertices), dtype=np.float64),
            np.ascontiguousarray(np.asarray(mesh.triangles), dtype=np.int32))
