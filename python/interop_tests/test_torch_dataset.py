"""treemesh.Dataset in a real torch.utils.data.DataLoader (PyTorch from PyPI, 2 worker
processes), treemesh's arrays in and out of torch without copies, and three training steps
of a tiny PyTorch model on the tokenized sequences."""
import os

import numpy as np

import treemesh
from conftest import NUT, SRC, need

EXAMPLES = os.path.join(SRC, "examples")
BITS = 7


def test_dataloader_with_two_workers_gives_the_items_of_the_main_process():
    torch = need("torch")
    ds = treemesh.Dataset(EXAMPLES, points=256, tensors="torch")
    loader = torch.utils.data.DataLoader(ds, batch_size=None, num_workers=2)
    got = list(loader)
    assert len(got) == len(ds)
    for i, item in enumerate(got):
        want = ds[i]  # drawn here, in the main process: the same (seed, epoch, index)
        for k in ("points", "vertices", "inputs", "targets"):
            assert isinstance(item[k], torch.Tensor) and torch.equal(item[k], want[k]), (i, k)
        assert item["targets"].dtype == torch.int64 and item["points"].dtype == torch.float32
        assert item["augmented"] and item["path"] == ds.files[i]


def test_batches_pad_in_workers():
    torch = need("torch")
    ds = treemesh.Dataset(EXAMPLES, points=128, tensors="torch")
    loader = torch.utils.data.DataLoader(ds, batch_size=2, num_workers=2, collate_fn=treemesh.pad_collate)
    batches = list(loader)
    assert [len(b["path"]) for b in batches] == [2, 1]
    b = batches[0]
    lengths = [len(ds[i]["targets"]) for i in range(2)]
    assert isinstance(b["targets"], torch.Tensor) and b["targets"].shape == (2, max(lengths))
    assert b["lengths"].tolist() == lengths
    assert (b["targets"][1, lengths[1]:] == -100).all()


def test_arrays_cross_into_torch_without_copies():
    torch = need("torch")
    V, F = treemesh.read_mesh(NUT)
    tV, tF = torch.from_numpy(V), torch.from_numpy(F)
    assert tV.data_ptr() == V.ctypes.data and tF.data_ptr() == F.ctypes.data  # out: a view of treemesh's array
    # in: torch tensors are read where they lie (numpy sees the same memory), by DLPack too
    assert np.shares_memory(np.from_dlpack(tV), V)
    t = treemesh.tokenize(tV, tF)
    assert np.array_equal(t["training"]["targets"], treemesh.tokenize(V, F)["training"]["targets"])
    P = treemesh.sample_points(tV, tF, 1000, seed=4)
    assert treemesh.chamfer(torch.from_numpy(P), P) == 0.0


class TinyZHead:
    """What a TreeMeshGPT decoder's first head does, in miniature: from the two input vertices
    of a position (their grid coordinates embedded and summed; SOS has its own embedding),
    predict the z coordinate of the target vertex, or STOP, or EOS."""

    def __init__(self, torch, width=32):
        self.torch = torch
        self.coord = torch.nn.Embedding((1 << BITS) + 1, width)  # 2^bits coordinates, then "no vertex"
        self.head = torch.nn.Linear(width, (1 << BITS) + 2)  # z, then STOP, EOS
        self.parameters = list(self.coord.parameters()) + list(self.head.parameters())

    def loss(self, batch):
        torch = self.torch
        vertices, inputs, targets = batch["vertices"], batch["inputs"], batch["targets"]
        B, L = targets.shape
        corner = inputs.clamp(min=0).reshape(B, 2 * L, 1).expand(-1, -1, 3)
        coords = vertices.gather(1, corner).reshape(B, L, 2, 3)
        coords = torch.where(inputs.unsqueeze(-1) < 0, torch.full_like(coords, 1 << BITS), coords)
        logits = self.head(self.coord(coords).sum(dim=(2, 3)))
        z = vertices[..., 2].gather(1, targets.clamp(min=0))
        label = torch.where(targets >= 0, z, torch.where(targets == treemesh.STOP, 1 << BITS, (1 << BITS) + 1))
        label = torch.where(targets == -100, -100, label)  # padding: ignored
        return torch.nn.functional.cross_entropy(logits.reshape(B * L, -1), label.reshape(-1), ignore_index=-100)


def test_three_training_steps_of_a_tiny_model():
    torch = need("torch")
    torch.manual_seed(0)
    torch.set_num_threads(1)
    assert treemesh.STOP == -1 and treemesh.EOS == -2
    ds = treemesh.Dataset([NUT, os.path.join(EXAMPLES, "objaverse_nut_upper_half.obj")] * 3, points=64, tensors="torch")
    loader = torch.utils.data.DataLoader(ds, batch_size=2, shuffle=True, num_workers=2, collate_fn=treemesh.pad_collate,
                                         generator=torch.Generator().manual_seed(0))
    model = TinyZHead(torch)
    opt = torch.optim.Adam(model.parameters, lr=3e-2)
    held = treemesh.pad_collate([ds[0], ds[1]])  # augmentations the steps never see (the loader draws epoch 1)
    ds.set_epoch(1)
    with torch.no_grad():
        before = model.loss(held).item()
    steps = 0
    for batch in loader:
        loss = model.loss(batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        assert np.isfinite(loss.item())
        steps += 1
    assert steps == 3
    with torch.no_grad():
        after = model.loss(held).item()
    assert after < before - 0.3, (before, after)  # measured: 6.29 before, 4.60 after


def test_import_treemesh_loads_none_of_the_optional_packages():
    need("torch")
    need("trimesh")
    import subprocess
    import sys
    code = "import sys, treemesh; print(sorted(m for m in ('torch', 'trimesh', 'open3d', 'safetensors') if m in sys.modules))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert r.stdout.strip() == "[]", r.stdout
