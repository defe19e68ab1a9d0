"""treemesh's safetensors files against the `safetensors` package from PyPI, both ways: the
package reads the bundled model, a converted model and a `score --dump`, with their values;
treemesh reads what the package's save_file writes in every dtype treemesh accepts (the
model itself in each float dtype, generating the same mesh), and refuses the rest in one line."""
import json
import os

import numpy as np
import pytest

import treemesh
from conftest import MODEL, NUT, cli, need

BUNDLED = os.path.join(MODEL, "model.safetensors")
BASIS = "pc_encoder.point_embed.basis"
# treemesh's dtypes (src/ckpt/safetensors_file.cpp) as numpy writes them; BF16 needs torch
NUMPY_DTYPES = ["float64", "float32", "float16", "int64", "int32", "int16", "int8", "uint8", "bool"]
# what safetensors.numpy writes and treemesh does not read
REFUSED = {"uint16": "U16", "uint32": "U32", "uint64": "U64", "complex64": "C64"}


def inspect(path):
    return json.loads(cli("inspect-model", "--json", path).stdout)


def bundled_in_torch():
    """(tensors as torch, metadata) of the bundled model, read by the package."""
    need("torch")
    st = need("safetensors")
    from safetensors.torch import load_file
    with st.safe_open(BUNDLED, framework="pt") as f:
        meta = f.metadata()
    return load_file(BUNDLED), meta


def test_package_reads_the_bundled_model():
    tensors, meta = bundled_in_torch()
    import torch
    info = inspect(BUNDLED)
    assert meta["format"] == "pt" and json.loads(meta["treemesh_config"])["model_config"] == info["model_config"]
    assert len(tensors) == info["tensors"]
    assert sum(t.numel() for k, t in tensors.items() if k != BASIS) == info["parameters"]
    assert {str(t.dtype) for k, t in tensors.items() if k != BASIS} == {"torch.bfloat16"}
    assert tensors[BASIS].dtype == torch.float32
    # the fixed PointEmbed basis, exactly: pi * 2^k on each axis's 8 columns
    want = torch.zeros(3, 24)
    for axis in range(3):
        want[axis, axis * 8:(axis + 1) * 8] = torch.pi * 2.0 ** torch.arange(8, dtype=torch.float32)
    assert torch.equal(tensors[BASIS], want)


def test_package_reads_a_converted_model(tmp_path):
    """convert-weights to fp32 (from .tmw and from .safetensors): safetensors.numpy reads it,
    and every value is the bundled bf16 value (bf16 to fp32 is exact)."""
    tensors, _ = bundled_in_torch()
    from safetensors.numpy import load_file
    for source in ("model.tmw", "model.safetensors"):
        out = tmp_path / f"{source}.fp32.safetensors"
        cli("convert-weights", os.path.join(MODEL, source), "-o", out, "--dtype", "fp32")
        converted = load_file(str(out))
        assert converted.keys() == tensors.keys()
        for k, t in tensors.items():
            assert converted[k].dtype == np.float32 and np.array_equal(converted[k], t.float().numpy()), (source, k)


def test_package_reads_the_score_dump(tmp_path):
    """The dump's log-softmax at its targets gives the loss `score` prints, read by the package."""
    st = need("safetensors")
    from safetensors.numpy import load_file
    dump = tmp_path / "d.safetensors"
    score = json.loads(cli("score", NUT, "--dump", dump, "--json", "--threads", "2").stdout)
    d = load_file(str(dump))
    with st.safe_open(str(dump), framework="np") as f:
        meta = f.metadata()
    assert meta["format"] == "treemesh-score-dump" and int(meta["faces"]) == score["faces"]
    n = score["positions"]
    assert d["log_softmax_z"].shape == (n, 130) and d["log_softmax_y"].shape == (n, 128) and d["points"].shape[1] == 3
    for axis in "zyx":
        logp, target = d[f"log_softmax_{axis}"], d[f"target_{axis}"]
        assert target.dtype == np.int64 and logp.dtype == np.float32
        assert np.allclose(np.exp(logp.astype(np.float64)).sum(axis=1), 1.0, atol=1e-4)
        scored = target >= 0
        assert scored.sum() == (n if axis == "z" else score["vertex_positions"])
        loss = -logp[np.flatnonzero(scored), target[scored]].astype(np.float64).mean()
        assert loss == pytest.approx(score[f"loss_{axis}"], abs=1e-4), axis


def test_treemesh_reads_every_dtype_save_file_writes(tmp_path):
    """One file with a tensor of each dtype (numpy's nine, torch's bfloat16): inspect-model
    counts each dtype's elements and bytes as written."""
    need("safetensors")
    torch = need("torch")
    from safetensors.numpy import save_file
    from safetensors.torch import save_file as save_torch
    rng = np.random.default_rng(1)
    arrays = {}
    for i, name in enumerate(NUMPY_DTYPES):
        shape = (i + 1, 3)
        arrays[f"t_{name}"] = (rng.integers(0, 2, shape) if name == "bool" else rng.integers(-100, 100, shape)).astype(name)
    path = tmp_path / "all.safetensors"
    save_file(arrays, str(path), metadata={"made_by": "safetensors.numpy"})
    info = inspect(path)
    assert info["dtypes"] == {name: (i + 1) * 3 for i, name in enumerate(NUMPY_DTYPES)}
    assert info["tensor_bytes"] == sum(a.nbytes for a in arrays.values())
    assert info["metadata_keys"] == ["made_by"] and not info["valid"]  # a file, not a model
    bf = tmp_path / "bf16.safetensors"
    save_torch({"t": torch.arange(12, dtype=torch.bfloat16).reshape(3, 4)}, str(bf))
    assert inspect(bf)["dtypes"] == {"bfloat16": 12}


@pytest.mark.parametrize("dtype", ["float32", "float64", "bfloat16", "float16"])
def test_treemesh_loads_the_model_as_save_file_writes_it(tmp_path, dtype):
    """The bundled model rewritten by the package in a float dtype (metadata kept): a valid
    model whose values treemesh reads back exactly; in float32, float64 and bfloat16 (every
    bf16 value exact) it generates the same mesh as the bundled file."""
    tensors, meta = bundled_in_torch()
    import torch
    path = tmp_path / f"model_{dtype}.safetensors"
    if dtype == "bfloat16":
        from safetensors.torch import save_file
        save_file({k: (t if k == BASIS else t.to(torch.bfloat16)) for k, t in tensors.items()}, str(path), metadata=meta)
    else:
        from safetensors.numpy import save_file
        save_file({k: (t.float().numpy() if k == BASIS else t.float().numpy().astype(dtype)) for k, t in tensors.items()},
                  str(path), metadata=meta)
    info = inspect(path)
    assert info["valid"], info["verdict"]
    basis = info["elements"] - info["parameters"]  # the float32 basis, kept as it is
    assert info["dtypes"] == ({"float32": info["elements"]} if dtype == "float32" else {dtype: info["parameters"], "float32": basis})
    back = tmp_path / "back.safetensors"
    cli("convert-weights", path, "-o", back, "--dtype", "fp32")
    from safetensors.numpy import load_file
    got = load_file(str(back))
    for k, t in tensors.items():
        want = t.float().numpy()
        if dtype == "float16" and k != BASIS:
            want = want.astype(np.float16).astype(np.float32)  # what numpy wrote
        assert np.array_equal(got[k], want), k
    if dtype != "float16":
        meshes = []
        for model in (BUNDLED, path):
            out = tmp_path / f"g_{os.path.basename(str(model))}.obj"
            cli("generate", NUT, "-o", out, "--model", model, "--max-faces", "30", "--threads", "1", "-q")
            meshes.append(treemesh.read_mesh(str(out)))
        assert len(meshes[0][1]) == 30
        assert np.array_equal(meshes[0][0], meshes[1][0]) and np.array_equal(meshes[0][1], meshes[1][1])


@pytest.mark.parametrize("dtype", sorted(REFUSED))
def test_treemesh_refuses_other_dtypes_in_one_line(tmp_path, dtype):
    need("safetensors")
    from safetensors.numpy import save_file
    path = tmp_path / f"{dtype}.safetensors"
    save_file({"ok": np.zeros(2, np.float32), "bad": np.zeros((2, 2), dtype)}, str(path))
    r = cli("inspect-model", path, check=False)
    assert r.returncode != 0 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"tensor 'bad' has dtype '{REFUSED[dtype]}', which treemesh does not read" in lines[0], r.stderr
