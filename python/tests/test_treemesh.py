"""The Python module on real data: the reference tokenizer's golden sequences, round trips,
bad input, the CLI's counts, and a generation with the tiny test model. Run by ctest
(python.pytest) with PYTHONPATH=BUILD/python; TREEMESH_SOURCE_DIR and TREEMESH_CLI say where
the data and the CLI are."""
import importlib.util
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

import treemesh

SRC = os.environ.get("TREEMESH_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
SHARED = os.path.join(SRC, "..", "shared")
CLI = os.environ.get("TREEMESH_CLI", "treemesh")
NUT = os.path.join(SRC, "examples", "objaverse_nut.obj")
# A build without LibTorch (TREEMESH_WITH_TORCH=OFF) has no generation extension.
needs_torch = pytest.mark.skipif(importlib.util.find_spec("treemesh._torch") is None, reason="no treemesh._torch in this build")


def golden(name):
    with open(os.path.join(SHARED, "golden", f"official_sequence_{name}.json")) as f:
        return json.load(f)


def canonical_faces(F):
    """Faces as a sorted list of tuples, each rotated to start at its smallest corner."""
    out = []
    for f in np.asarray(F).tolist():
        k = f.index(min(f))
        out.append(tuple(f[k:] + f[:k]))
    return sorted(out)


@pytest.mark.parametrize("name", ["nut", "pig"])
def test_tokenize_reproduces_the_reference_sequence(name):
    g = golden(name)
    Vq = np.array(g["vertices_q"], dtype=np.int32)
    F = np.array(g["faces"], dtype=np.int32)
    rng = np.random.default_rng(7)
    # The order of vertices and of faces must not matter: shuffle both.
    perm = rng.permutation(len(Vq))
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(perm))
    Vs = np.empty_like(Vq)
    Vs[perm] = Vq
    Fs = perm[F][rng.permutation(len(F))].astype(np.int32)
    for V, faces, kw in [(Vq, F, {}), (Vs, Fs, {}),
                         # floats on the grid, dequantized as the golden file says, not renormalized
                         (Vq / 127.0 - 0.5, F, {"normalize": False})]:
        t = treemesh.tokenize(V, faces, bits=7, **kw)
        assert np.array_equal(t["vertices"], Vq)
        assert len(t["components"]) == len(g["components"])
        for got, want in zip(t["components"], g["components"]):
            assert got["inputs"].dtype == np.int32 and got["inputs"].shape[1] == 2
            assert got["inputs"].tolist() == want["inputs"]
            assert got["targets"].tolist() == want["targets"]
        n = sum(len(c["targets"]) for c in t["components"])
        assert n == g["n_seq"] == 2 * g["n_faces"] + 2 * len(g["components"])
        C = len(g["components"])
        assert len(t["decoder"]["targets"]) == 2 * g["n_faces"] + 4 * C + 1
        assert t["decoder"]["inputs"][0].tolist() == [-1, -1]
        assert t["decoder"]["targets"][-1] == treemesh.EOS


@pytest.mark.parametrize("name", ["nut", "pig"])
def test_detokenize_round_trip(name):
    g = golden(name)
    t = treemesh.tokenize(np.array(g["vertices_q"], dtype=np.int32), np.array(g["faces"], dtype=np.int32))
    dec = t["decoder"]
    faces, problems = treemesh.detokenize(dec["targets"], len(t["vertices"]))
    assert problems == []
    assert canonical_faces(faces) == canonical_faces(g["faces"])
    # With the inputs checked too, and back to float vertices.
    V, faces2, problems = treemesh.detokenize(dec["targets"], inputs=dec["inputs"], vertices=t["vertices"], bits=7)
    assert problems == [] and np.array_equal(faces, faces2)
    assert np.allclose(V, np.array(g["vertices_q"]) / 127.0 - 0.5)
    # The training sequence ends in EOS right after the last face and decodes the same faces.
    tr = t["training"]["targets"]
    assert tr[-1] == treemesh.EOS
    assert canonical_faces(treemesh.detokenize(tr, len(t["vertices"]))[0]) == canonical_faces(g["faces"])


def test_read_write_round_trip_without_copies(tmp_path):
    V, F = treemesh.read_mesh(NUT)
    assert V.dtype == np.float64 and V.ndim == 2 and V.shape[1] == 3
    assert F.dtype == np.int32 and F.shape[1] == 3 and F.max() < len(V)
    assert not V.flags.owndata and V.base is not None  # the C++ vector itself, not a copy
    for ext in ("obj", "ply", "glb"):
        out = str(tmp_path / f"nut.{ext}")
        treemesh.write_mesh(out, V, F)
        V2, F2 = treemesh.read_mesh(out)
        assert np.allclose(V2, V, atol=1e-6) and np.array_equal(F2, F), ext
    # Non-contiguous and other dtypes are converted (once), not refused.
    treemesh.write_mesh(str(tmp_path / "t.obj"), np.asfortranarray(V.astype(np.float32)), F.astype(np.int64))


def test_prepare_and_tokenize_match_the_cli():
    V, F = treemesh.read_mesh(NUT)
    Vq, Fq, report = treemesh.prepare(V, F, bits=7)
    cli = json.loads(subprocess.run([CLI, "inspect", NUT, "--json"], check=True, capture_output=True, text=True).stdout)
    if isinstance(cli, list):
        cli = cli[0]
    for key in ("input", "cleaned", "removed", "components", "boundary_loops", "closed", "tokenizable"):
        assert report[key] == cli[key], key
    assert Vq.dtype == np.int32 and len(Vq) == cli["cleaned"]["vertices"] and len(Fq) == cli["cleaned"]["faces"]
    t = treemesh.tokenize(V, F, bits=7)
    assert sum(len(c["targets"]) for c in t["components"]) == cli["tree_length"]
    assert len(t["decoder"]["targets"]) == cli["decoder_length"]
    # tokenize's mesh is prepare's
    assert np.array_equal(t["vertices"], Vq) and np.array_equal(t["faces"], Fq)


def test_bad_input_raises_with_the_reason(tmp_path):
    V, F = treemesh.read_mesh(NUT)
    with pytest.raises(ValueError, match="V must be #V by 3"):
        treemesh.tokenize(V[:, :2], F)
    with pytest.raises(TypeError, match="F must hold integers"):
        treemesh.tokenize(V, F.astype(np.float64))
    bad = F.copy()
    bad[5, 1] = len(V) + 3
    with pytest.raises(ValueError, match=r"F\[5, 1\] = \d+ is not a row of V"):
        treemesh.tokenize(V, bad)
    with pytest.raises(ValueError, match="does not fit int32"):
        treemesh.tokenize(V, F.astype(np.int64) + (1 << 32))
    nan = V.copy()
    nan[2, 0] = np.nan
    with pytest.raises(ValueError, match="2"):
        treemesh.prepare(nan, F)
    with pytest.raises(ValueError, match="bits = 4"):
        treemesh.tokenize(V, F, bits=4)
    with pytest.raises(ValueError, match=r"\[-0.5, 0.5\]"):
        treemesh.tokenize(V * 10, F, normalize=False)
    with pytest.raises(ValueError, match="normalize must be"):
        treemesh.prepare(V, F, normalize="sideways")
    # A non-manifold edge: the same directed edge in two faces.
    Vn = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float64)
    with pytest.raises(ValueError):
        treemesh.tokenize(Vn, np.array([[0, 1, 2], [0, 1, 3]], dtype=np.int32))
    with pytest.raises(FileNotFoundError, match="no such file"):
        treemesh.read_mesh(str(tmp_path / "missing.obj"))
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99999999\nend_header\n")
    with pytest.raises(OSError, match="junk.ply"):
        treemesh.read_mesh(str(junk))
    with pytest.raises(OSError):
        treemesh.write_mesh(str(tmp_path / "no" / "dir.obj"), V, F)
    with pytest.raises(OSError, match=".xyz"):
        treemesh.write_mesh(str(tmp_path / "x.xyz"), V, F)


def test_detokenize_is_garbage_safe():
    rng = np.random.default_rng(3)
    for i in range(300):
        n = int(rng.integers(0, 200))
        targets = rng.integers(-4, 40, size=n).astype(np.int64)
        faces, problems = treemesh.detokenize(targets, 30, strict=False)
        assert faces.shape[1] == 3 and (faces.size == 0 or faces.max() < 30)
        if problems:
            with pytest.raises(ValueError, match="detokenize: "):
                treemesh.detokenize(targets, 30)
    with pytest.raises(ValueError, match="inputs has 2 rows, targets 3"):
        treemesh.detokenize(np.array([0, 1, 2]), 3, inputs=np.zeros((2, 2), dtype=np.int32))
    with pytest.raises(ValueError, match="num_vertices"):
        treemesh.detokenize(np.array([0, 1, 2]))
    with pytest.raises(TypeError, match="targets must hold integers"):
        treemesh.detokenize(np.array([0.5]), 3)


def test_sampling_and_metrics():
    V, F = treemesh.read_mesh(NUT)
    P = treemesh.sample_points(V, F, 5000, seed=1)
    assert P.shape == (5000, 3) and P.dtype == np.float64
    assert np.array_equal(P, treemesh.sample_points(V, F, 5000, seed=1))
    assert not np.array_equal(P, treemesh.sample_points(V, F, 5000, seed=2))
    lo, hi = V.min(0), V.max(0)
    assert (P >= lo - 1e-9).all() and (P <= hi + 1e-9).all()
    assert treemesh.chamfer(P, P) == 0.0
    shifted = P + np.array([0.01, 0, 0])
    assert 0 < treemesh.chamfer(P, shifted) <= 0.01 + 1e-12
    nc, abs_nc, flipped = treemesh.normal_consistency(V, F, V, F)
    assert nc == pytest.approx(1.0) and abs_nc == pytest.approx(1.0) and flipped == 0.0
    nc_inv, _, flipped_inv = treemesh.normal_consistency(V, F[:, ::-1].copy(), V, F)
    assert nc_inv == pytest.approx(-1.0) and flipped_inv == 1.0
    m = treemesh.evaluate(V, F, V, F, points=2000)
    assert m["chamfer"] == 0.0 and m["nc"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="non-empty"):
        treemesh.chamfer(np.zeros((0, 3)), P)


@needs_torch
def test_generate_with_the_tiny_model(tmp_path):
    # The tiny reference-layout model, converted to safetensors by the CLI: a hub-style file
    # loads without flags.
    st = str(tmp_path / "tiny.safetensors")
    subprocess.run([CLI, "convert-weights", os.path.join(SRC, "tests", "fixtures", "model", "tiny_reference.pt"), "-o", st],
                   check=True, capture_output=True)
    P = treemesh.sample_points(*treemesh.read_mesh(NUT), 512, seed=0).astype(np.float32)
    V, F, info = treemesh.generate(P, model=st, seed=0, max_steps=40, dtype="fp32", threads=1)
    assert V.dtype == np.float64 and V.shape[1] == 3 and F.dtype == np.int32 and F.shape[1] == 3
    assert info["stop_reason"] in ("eos", "max-steps", "max-faces") and 0 < info["steps"] <= 40
    assert F.size == 0 or F.max() < len(V)
    # Deterministic for a seed.
    V2, F2, _ = treemesh.generate(P, model=st, seed=0, max_steps=40, dtype="fp32", threads=1)
    assert np.array_equal(V, V2) and np.array_equal(F, F2)
    with pytest.raises(ValueError, match="points must be"):
        treemesh.generate(P[:, :2], model=st)
    with pytest.raises(FileNotFoundError, match="model: .*none.safetensors: cannot open"):
        treemesh.generate(P, model=str(tmp_path / "none.safetensors"))
    path, source = treemesh.default_model()
    assert os.path.isfile(path) and source in ("installed default", "source tree default", "$TREEMESH_MODEL")


def test_generate_takes_the_cli_options():
    # samples, best_of and the sampling options of `treemesh generate`, through the same
    # library pipeline: sample k of samples=N is seed + k alone; best_of picks one of them.
    bundled = os.path.join(SRC, "models", "default", "model.tmw")
    P = treemesh.sample_points(*treemesh.read_mesh(NUT), 2048, seed=0).astype(np.float32)
    kw = dict(model=bundled, max_steps=200, dtype="fp32", threads=1)
    both = treemesh.generate(P, seed=3, samples=2, **kw)
    assert len(both) == 2 and [b[2]["seed"] for b in both] == [3, 4]
    V4, F4, _ = treemesh.generate(P, seed=4, **kw)
    assert np.array_equal(both[1][0], V4) and np.array_equal(both[1][1], F4)
    Vb, Fb, ib = treemesh.generate(P, seed=3, best_of=2, **kw)
    assert ib["sample"] in (0, 1) and ib["chamfer_to_points"] > 0
    assert np.array_equal(Fb, both[ib["sample"]][1])
    Vt, Ft, it = treemesh.generate(P, seed=3, temperature=0.3, paper=True, n_eos=0.5, ignore_eos=True,
                                   max_faces=10, **kw)
    assert it["stop_reason"] in ("max-faces", "max-steps")
    with pytest.raises(ValueError, match="not both"):
        treemesh.generate(P, samples=2, best_of=2, **kw)


def test_complete_and_remesh_keep_the_given_faces():
    # Random weights: what is checked is what complete() and remesh() promise whatever the
    # model draws: the given faces first and exactly, every sample, the seam, clear errors.
    V, F = treemesh.read_mesh(NUT)
    upper = V[F].mean(axis=1)[:, 2] > (V[:, 2].min() + V[:, 2].max()) / 2
    used = np.unique(F[upper])
    remap = -np.ones(len(V), dtype=np.int64)
    remap[used] = np.arange(len(used))
    hV, hF = V[used], remap[F[upper]].astype(np.int32)
    P = treemesh.sample_points(V, F, 1024, seed=0).astype(np.float32)
    model = "random:tiny:5"
    cV, cF, info = treemesh.complete(hV, hF, P, model=model, max_steps=600, dtype="fp32", threads=1)
    assert info["kept_faces"] == len(hF) and info["forced_steps"] > 0
    assert len(cF) == len(hF) + info["new_faces"] and set(info["seam"]) >= {"open_edges", "joined", "manifold"}
    assert np.array_equal(cV[cF[:len(hF)]], hV[hF])
    both = treemesh.complete(hV, hF, P, model=model, samples=2, max_steps=600, dtype="fp32", threads=1)
    assert len(both) == 2 and np.array_equal(both[0][0], cV) and np.array_equal(both[0][1], cF)
    region = np.nonzero(upper)[0]
    rV, rF, rinfo = treemesh.remesh(V, F, region, model=model, max_steps=600, dtype="fp32", threads=1)
    kept = F[~upper]
    assert rinfo["kept_faces"] == len(kept) and np.array_equal(rV[rF[:len(kept)]], V[kept])
    with pytest.raises(ValueError, match="partial mesh"):
        treemesh.complete(hV, np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 0, 5]], dtype=np.int32), P, model=model)
    with pytest.raises(ValueError, match="not a face"):
        treemesh.remesh(V, F, [len(F)], model=model)


def test_generate_int8_equals_an_int8_weights_file(tmp_path):
    # dtype="int8" quantizes the bundled model at load; the file convert-weights --dtype int8
    # writes decodes the same numbers as stored (in bf16, its default), so the meshes match.
    q8 = str(tmp_path / "model_int8.safetensors")
    bundled = os.path.join(SRC, "models", "default", "model.tmw")
    subprocess.run([CLI, "convert-weights", bundled, "-o", q8, "--dtype", "int8"], check=True, capture_output=True)
    P = treemesh.sample_points(*treemesh.read_mesh(NUT), 2048, seed=0).astype(np.float32)
    V, F, info = treemesh.generate(P, model=bundled, seed=0, max_steps=200, dtype="int8", threads=1)
    V8, F8, _ = treemesh.generate(P, model=q8, seed=0, max_steps=200, threads=1)
    assert info["steps"] > 0 and np.array_equal(V, V8) and np.array_equal(F, F8)
    with pytest.raises(ValueError, match="dtype must be"):
        treemesh.generate(P, model=bundled, dtype="int4")


def test_installed_package_imports_and_finds_the_installed_model(tmp_path):
    # The README's install, `cmake --install build --prefix ~/.local`, with HOME a fresh folder:
    # the package lands in that user's site-packages and imports with no PYTHONPATH.
    build = os.environ.get("TREEMESH_BUILD_DIR")
    if not build:
        pytest.skip("TREEMESH_BUILD_DIR is not set (ctest sets it)")
    with open(os.path.join(build, "CMakeCache.txt")) as f:
        if re.search(r"^TREEMESH_PYTHON_INSTALL_DIR:STRING=.+$", f.read(), re.M):
            pytest.skip("TREEMESH_PYTHON_INSTALL_DIR is set: the package goes where it says")
    home = tmp_path / "home"
    home.mkdir()
    prefix = home / ".local"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "TREEMESH_MODEL", "PYTHONNOUSERSITE")}
    env.update(HOME=str(home), NUT=os.path.abspath(NUT))
    subprocess.run(["cmake", "--install", build, "--prefix", str(prefix)], check=True, capture_output=True, env=env)
    assert any(prefix.glob("lib/python3*/site-packages/treemesh/_core*.so"))
    # The check, from a folder that is neither the source nor the build tree.
    code = ("import treemesh, os; t = treemesh.tokenize(*treemesh.read_mesh(os.environ['NUT'])); "
            "print(treemesh.__file__); print(len(t['decoder']['targets'])); print(treemesh.default_model())")
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=str(tmp_path),
                         env=env).stdout.splitlines()
    assert out[0].startswith(str(prefix))
    assert out[1] == "1361"  # 2F + 4C + 1 for the nut's 678 faces in one component
    assert out[2] == repr((str(prefix / "share" / "treemesh" / "models" / "default" / "model.tmw"), "installed default"))


@needs_torch
def test_generate_releases_the_gil():
    # The bundled default model (no model given), 150 steps in a thread: the main thread keeps
    # running meanwhile. Were the GIL held, it would get no turn until generate returned.
    import threading
    import time
    P = treemesh.sample_points(*treemesh.read_mesh(NUT), 2048, seed=0)
    treemesh.generate(P, max_steps=2, threads=1)  # loads the model outside the timed part
    res = {}
    t = threading.Thread(target=lambda: res.update(r=treemesh.generate(P, seed=0, max_steps=150, threads=1)))
    ticks = 0
    t.start()
    while t.is_alive():
        ticks += 1
        time.sleep(0.001)
    V, F, info = res["r"]
    assert info["steps"] == 150 and info["stop_reason"] == "max-steps"
    assert ticks >= 20, f"the main thread ran {ticks} times in {info['seconds']:.2f} s of generation"
