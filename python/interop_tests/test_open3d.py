"""treemesh.to_open3d / from_open3d against Open3D (Debian 12's python3-open3d 0.16.1, seen by
the interop venv through --system-site-packages): rows kept both ways, Open3D's own reader
and area agree with treemesh's, and the bad argument is named."""
import os

import numpy as np
import pytest

import treemesh
from conftest import NUT, SHARED, need

MESHES = [NUT, os.path.join(SHARED, "meshes", "objaverse_pig.obj")]


@pytest.mark.parametrize("path", MESHES, ids=os.path.basename)
def test_round_trip_and_open3ds_reader(path):
    o3d = need("open3d")
    V, F = treemesh.read_mesh(path)
    m = treemesh.to_open3d(V, F)
    assert isinstance(m, o3d.geometry.TriangleMesh)
    assert np.array_equal(np.asarray(m.vertices), V) and np.array_equal(np.asarray(m.triangles), F)
    V2, F2 = treemesh.from_open3d(m)
    assert V2.dtype == np.float64 and F2.dtype == np.int32 and np.array_equal(V2, V) and np.array_equal(F2, F)
    V3, F3 = treemesh.from_open3d(o3d.io.read_triangle_mesh(path))
    assert len(F3) == len(F) and np.allclose(V3.min(axis=0), V.min(axis=0), atol=1e-7)
    area = np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum() / 2
    assert m.get_surface_area() == pytest.approx(area, rel=1e-12)
    assert treemesh.to_open3d(V3, F3).get_surface_area() == pytest.approx(area, rel=1e-6)


def test_bad_arguments_are_named():
    o3d = need("open3d")
    V, F = treemesh.read_mesh(NUT)
    with pytest.raises(ValueError, match=r"^F: corner index -1 is outside 0\.\.338"):
        treemesh.to_open3d(V, np.vstack([F, [[0, 1, -1]]]))
    with pytest.raises(TypeError, match=r"^mesh: expected an open3d\.geometry\.TriangleMesh, got PointCloud"):
        treemesh.from_open3d(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(V)))
