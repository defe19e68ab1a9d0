"""treemesh.Dataset without torch (numpy arrays): the items are tokenize()'s training sequences
of the real meshes, a draw is fixed by (seed, epoch, index), augmentations differ and keep
the mesh, and unusable input is named. test_torch_dataset.py (python.interop) runs it in a
real DataLoader."""
import os

import numpy as np
import pytest

import treemesh
from treemesh.dataset import augment

SRC = os.environ.get("TREEMESH_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
EXAMPLES = os.path.join(SRC, "examples")
PIG = os.path.join(SRC, "..", "shared", "meshes", "objaverse_pig.obj")
FILES = ["objaverse_nut.obj", "objaverse_nut_upper_half.obj", "synth_hex_nut.obj"]


def test_a_folder_gives_its_mesh_files_sorted():
    ds = treemesh.Dataset(EXAMPLES)
    assert [os.path.basename(f) for f in ds.files] == FILES  # README.md is not a mesh
    assert len(ds) == 3


def test_plain_items_are_tokenizes_training_sequence():
    ds = treemesh.Dataset(EXAMPLES, augment=False, noise=False, points=512)
    for i, name in enumerate(FILES):
        item = ds[i]
        V, F = treemesh.read_mesh(os.path.join(EXAMPLES, name))
        t = treemesh.tokenize(V, F)  # the training normalization: what the plain mesh is
        assert item["inputs"].dtype == np.int64 and item["targets"].dtype == np.int64 and item["vertices"].dtype == np.int64
        assert np.array_equal(item["inputs"], t["training"]["inputs"]) and np.array_equal(item["targets"], t["training"]["targets"])
        assert np.array_equal(item["vertices"], t["vertices"]) and item["faces"] == len(t["faces"])
        assert item["points"].shape == (512, 3) and item["points"].dtype == np.float32
        assert not item["augmented"] and item["path"] == os.path.join(EXAMPLES, name)
    assert ds[-1]["faces"] == ds[2]["faces"]
    with pytest.raises(IndexError):
        ds[3]


def test_a_draw_is_fixed_by_seed_epoch_and_index():
    a, b = treemesh.Dataset(EXAMPLES, points=256), treemesh.Dataset(EXAMPLES, points=256)
    first = [a[i] for i in range(3)]
    again = [b[i] for i in reversed(range(3))][::-1]  # another object, another order
    for x, y in zip(first, again):
        assert x["augmented"] and y["augmented"]
        for k in ("points", "vertices", "inputs", "targets"):
            assert np.array_equal(x[k], y[k]), k
    a.set_epoch(1)
    assert not np.array_equal(a[0]["vertices"], first[0]["vertices"])  # a new augmentation
    other = treemesh.Dataset(EXAMPLES, points=256, seed=5)
    assert not np.array_equal(other[0]["points"], first[0]["points"])


def test_augmentation_keeps_the_mesh_in_the_unit_cube():
    V, F = treemesh.read_mesh(os.path.join(EXAMPLES, FILES[0]))
    rng = np.random.default_rng(3)
    for _ in range(20):
        W = augment(V, rng)
        assert np.abs(W).max() <= 0.5
        assert 0.97 * 0.999 < np.linalg.norm(W.max(axis=0) - W.min(axis=0)) <= 1.0 + 1e-9  # unit diagonal, x0.97
        assert W.shape == V.shape
    item = treemesh.Dataset(EXAMPLES, points=64)[0]
    assert item["faces"] == 678  # the nut tokenizes under augmentation with every face kept


def test_unusable_input_is_named():
    with pytest.raises(ValueError, match="is not a folder"):
        treemesh.Dataset(os.path.join(EXAMPLES, "missing"))
    with pytest.raises(ValueError, match="no mesh files"):
        treemesh.Dataset(os.path.join(SRC, "cmake"))
    with pytest.raises(TypeError, match="^meshes: expected a folder or a list"):
        treemesh.Dataset(7)
    with pytest.raises(ValueError, match="^tensors: expected 'numpy' or 'torch'"):
        treemesh.Dataset(EXAMPLES, tensors="jax")
    # the pig's OBJ is not manifold at 7 bits as it stands (docs/python.md)
    with pytest.raises(ValueError, match=r"objaverse_pig\.obj: cannot be used as a training sample \(the plain mesh\): .*not tokenizable"):
        treemesh.Dataset([PIG], augment=False)[0]
    with pytest.raises(ValueError, match=r"678 faces after cleaning \(limit max_faces=100\)"):
        treemesh.Dataset(EXAMPLES, max_faces=100)[0]
    with pytest.raises(FileNotFoundError):
        treemesh.Dataset([os.path.join(EXAMPLES, "nothing.obj")])[0]


def test_pad_collate_pads_to_the_longest():
    ds = treemesh.Dataset(EXAMPLES, points=128)
    items = [ds[0], ds[2]]
    b = treemesh.pad_collate(items)
    n = [len(it["targets"]) for it in items]
    assert b["targets"].shape == (2, max(n)) and b["inputs"].shape == (2, max(n), 2)
    assert b["lengths"].tolist() == n and b["num_vertices"].tolist() == [len(it["vertices"]) for it in items]
    assert (b["targets"][1, n[1]:] == -100).all() and np.array_equal(b["targets"][1, :n[1]], items[1]["targets"])
    assert b["points"].shape == (2, 128, 3) and b["path"] == [it["path"] for it in items]
