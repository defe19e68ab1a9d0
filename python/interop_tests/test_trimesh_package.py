"""treemesh.to_trimesh / from_trimesh against the `trimesh` package from PyPI, and treemesh's
Chamfer distances against trimesh's own surface sampling and nearest-point queries on the
same real meshes.

The tolerance of the Chamfer comparison was chosen from measured runs (10000 points, 10 seeds
per pair, each run treemesh.evaluate against trimesh's estimate): the single-run relative
difference had a mean within 0.4% of zero on every pair, a standard deviation of 0.45-2.0%
(the largest for the nut against its own upper half, where most of the distance is the
sampling floor) and a largest |difference| of 3.1%. The test averages 3 seeds per side
(standard deviation at most 1.2%) and allows 5%; a Chamfer distance that was squared, one
direction only, or measured in another normalization is off by far more. Seeds are fixed, so
a run gives the same numbers every time; only a change of either library moves them."""
import os

import numpy as np
import pytest

import treemesh
from conftest import NUT, SHARED, SRC, need

EXAMPLES = os.path.join(SRC, "examples")
POINTS, SEEDS, TOLERANCE = 10000, 3, 0.05
# (predicted, reference, compare the point-to-surface Chamfer too); trimesh's closest_point
# is slow (5 s per 5000 points on a 50000-face scan, 1.5 s per 10000 on the pig's 4316 faces),
# so only on the nuts
PAIRS = [
    (NUT, os.path.join(EXAMPLES, "synth_hex_nut.obj"), True),
    (NUT, os.path.join(EXAMPLES, "objaverse_nut_upper_half.obj"), True),
    (os.path.join(SHARED, "meshes", "objaverse_pig.obj"), NUT, False),
    (os.path.join(SHARED, "meshes", "luma_bunny.glb"), os.path.join(SHARED, "meshes", "luma_cat.glb"), False),
]
PAIR_IDS = ["nut-hex_nut", "nut-upper_half", "pig-nut", "bunny-cat"]
MESHES = [NUT, os.path.join(SHARED, "meshes", "objaverse_pig.obj"), os.path.join(SHARED, "meshes", "luma_bunny.glb")]


def unit_box(V):
    """V with its bounding box centered at 0 and a diagonal of 1: evaluate's "independent"."""
    V = V - 0.5 * (V.min(axis=0) + V.max(axis=0))
    return V / np.linalg.norm(V.max(axis=0) - V.min(axis=0))


@pytest.mark.parametrize("path", MESHES, ids=os.path.basename)
def test_round_trip_keeps_every_row(path):
    trimesh = need("trimesh")
    V, F = treemesh.read_mesh(path)
    m = treemesh.to_trimesh(V, F)
    assert isinstance(m, trimesh.Trimesh)
    assert np.array_equal(m.vertices, V) and np.array_equal(m.faces, F)  # process=False: nothing merged or dropped
    V2, F2 = treemesh.from_trimesh(m)
    assert V2.dtype == np.float64 and F2.dtype == np.int32
    assert np.array_equal(V2, V) and np.array_equal(F2, F)
    # and what comes back is usable by treemesh as it stands
    assert treemesh.prepare(V2, F2)[2]["cleaned"] == treemesh.prepare(V, F)[2]["cleaned"]


@pytest.mark.parametrize("path", MESHES, ids=os.path.basename)
def test_trimesh_load_and_read_mesh_see_the_same_surface(path):
    """trimesh's own reader (a Scene for a .glb) through from_trimesh against read_mesh: the
    same faces, area and bounds (trimesh keeps seam vertices that read_mesh welds)."""
    trimesh = need("trimesh")
    V, F = treemesh.from_trimesh(trimesh.load(path))
    V2, F2 = treemesh.read_mesh(path)
    assert len(F) == len(F2)
    a, b = treemesh.to_trimesh(V, F).area, treemesh.to_trimesh(V2, F2).area
    assert a == pytest.approx(b, rel=1e-7)
    assert np.allclose(V.min(axis=0), V2.min(axis=0), atol=1e-7) and np.allclose(V.max(axis=0), V2.max(axis=0), atol=1e-7)


def test_conversions_name_the_bad_argument():
    trimesh = need("trimesh")
    V, F = treemesh.read_mesh(NUT)
    with pytest.raises(ValueError, match=r"^V: expected #V by 3"):
        treemesh.to_trimesh(V[:, :2], F)
    with pytest.raises(ValueError, match=r"^F: expected #F by 3 integer"):
        treemesh.to_trimesh(V, F.astype(np.float64))
    with pytest.raises(ValueError, match=r"^F: corner index 339 is outside 0\.\.338"):
        treemesh.to_trimesh(V, np.vstack([F, [[0, 1, 339]]]))
    with pytest.raises(TypeError, match=r"^mesh: expected a trimesh\.Trimesh or trimesh\.Scene, got PointCloud"):
        treemesh.from_trimesh(trimesh.PointCloud(V))


def test_chamfer_is_the_brute_force_mean_nearest_distance():
    """treemesh.chamfer on trimesh's samples equals numpy's all-pairs answer."""
    trimesh = need("trimesh")
    V1, F1 = treemesh.read_mesh(NUT)
    V2, F2 = treemesh.read_mesh(os.path.join(EXAMPLES, "objaverse_nut_upper_half.obj"))
    P, _ = trimesh.sample.sample_surface(treemesh.to_trimesh(V1, F1), 1500, seed=1)
    Q, _ = trimesh.sample.sample_surface(treemesh.to_trimesh(V2, F2), 1200, seed=2)
    d = np.linalg.norm(P[:, None, :] - Q[None, :, :], axis=2)
    assert treemesh.chamfer(P, Q) == pytest.approx(0.5 * (d.min(axis=1).mean() + d.min(axis=0).mean()), rel=1e-12)


@pytest.mark.parametrize("pred,ref,surface", PAIRS, ids=PAIR_IDS)
def test_evaluate_matches_trimesh_sampling_and_nearest_points(pred, ref, surface):
    trimesh = need("trimesh")
    need("scipy")  # trimesh's kd-tree and closest_point use it
    V1, F1 = treemesh.read_mesh(pred)
    V2, F2 = treemesh.read_mesh(ref)
    ours = [treemesh.evaluate(V1, F1, V2, F2, points=POINTS, seed=s) for s in range(SEEDS)]
    A, B = treemesh.to_trimesh(unit_box(V1), F1), treemesh.to_trimesh(unit_box(V2), F2)
    samples, surfaces = [], []
    for s in range(SEEDS):
        Pa, _ = trimesh.sample.sample_surface(A, POINTS, seed=100 + s)
        Pb, _ = trimesh.sample.sample_surface(B, POINTS, seed=200 + s)
        # nearest sample: trimesh's point-cloud kd-tree; nearest surface point: closest_point
        ab = trimesh.PointCloud(Pb).kdtree.query(Pa)[0].mean()
        ba = trimesh.PointCloud(Pa).kdtree.query(Pb)[0].mean()
        samples.append(0.5 * (ab + ba))
        if surface:
            surfaces.append(0.5 * (trimesh.proximity.closest_point(B, Pa)[1].mean() +
                                   trimesh.proximity.closest_point(A, Pb)[1].mean()))
    chamfer = np.mean([r["chamfer"] for r in ours])
    assert chamfer == pytest.approx(np.mean(samples), rel=TOLERANCE)
    if surface:
        assert np.mean([r["chamfer_surface"] for r in ours]) == pytest.approx(np.mean(surfaces), rel=TOLERANCE)
        # the sampling floor: sample to sample is farther than sample to surface
        assert np.mean(samples) > np.mean(surfaces)
