"""Hostile arguments to every entry point of treemesh._core and treemesh._torch (issue 31):
wrong dtypes, object arrays, 0-d and 1-d arrays, NaN / inf, face indices out of range or
negative, a billion rows claimed through a zero stride, and model / mesh paths that are a
folder, a FIFO or /dev/zero. Each is a TypeError or ValueError (OSError for files) whose
message starts with the argument's name, never a crash, a hang or an allocation of the claimed
size. Non-contiguous and negative-stride views are accepted and give the contiguous answer.
Generation uses random:tiny with a few steps, so the file stays fast."""
import importlib.util
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from numpy.lib.stride_tricks import as_strided

import treemesh

SRC = os.environ.get("TREEMESH_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
NUT = os.path.join(SRC, "examples", "objaverse_nut.obj")
needs_torch = pytest.mark.skipif(importlib.util.find_spec("treemesh._torch") is None, reason="no treemesh._torch in this build")
FAST = dict(model="random:tiny:3", max_steps=24, dtype="fp32", threads=1)

V0, F0 = treemesh.read_mesh(NUT)
P0 = treemesh.sample_points(V0, F0, 256, seed=1)


def billion(dtype, cols=3):
    """A billion rows over one row of memory: 24 GB if anything copied it."""
    base = np.zeros(cols, dtype=dtype)
    return as_strided(base, shape=(10**9, cols), strides=(0, base.itemsize))


def billion_1d(dtype=np.int64):
    return as_strided(np.zeros(1, dtype=dtype), shape=(10**9,), strides=(0,))


def with_nan(a, value):
    b = np.array(a, dtype=np.float64)
    b[1, 2] = value
    return b


# (bad value, exception, what the message says after the name) for a coordinate argument ...
BAD_COORDS = [
    (lambda a: a.astype(object), TypeError, "must hold numbers, got dtype object"),
    (lambda a: a.astype(str), TypeError, "must hold numbers"),
    (lambda a: a.astype(np.complex128), TypeError, "must hold numbers"),
    (lambda a: a > 0, TypeError, "must hold numbers"),
    (lambda a: None, TypeError, "must hold numbers"),
    (lambda a: np.float64(0.5), ValueError, "got shape ()"),
    (lambda a: np.array(1.0), ValueError, "got shape ()"),
    (lambda a: a.ravel(), ValueError, "got shape ("),
    (lambda a: a[None], ValueError, "got shape (1, "),
    (lambda a: a[:, :2], ValueError, ", 2)"),
    (lambda a: with_nan(a, np.nan), ValueError, "[1, 2] = nan is not finite"),
    (lambda a: with_nan(a, -np.inf), ValueError, "[1, 2] = -inf is not finite"),
    (lambda a: billion(np.float64), ValueError, "claims 1000000000 rows"),
]
# ... and for a face-index argument (of a V with len(V0) rows).
BAD_FACES = [
    (lambda f: f.astype(np.float64), TypeError, "must hold integers, got dtype float64"),
    (lambda f: f.astype(object), TypeError, "must hold integers, got dtype object"),
    (lambda f: f > 0, TypeError, "must hold integers"),
    (lambda f: np.int32(0), ValueError, "got shape ()"),
    (lambda f: f.ravel(), ValueError, "got shape ("),
    (lambda f: f[:, :2], ValueError, ", 2)"),
    (lambda f: np.where(np.arange(f.size).reshape(f.shape) == 4, -1, f), ValueError, "[1, 1] = -1 is not a row of"),
    (lambda f: np.where(np.arange(f.size).reshape(f.shape) == 5, len(V0), f), ValueError, "[1, 2] = %d is not a row of" % len(V0)),
    (lambda f: f.astype(np.uint64) + np.uint64(2**63), ValueError, "does not fit int32"),
    (lambda f: billion(np.int32), ValueError, "claims 1000000000 rows"),
]


def raises_naming(exc, name, tail, call):
    """call() raises exc whose message starts with `name` and holds `tail`, within 20 s."""
    t0 = time.monotonic()
    with pytest.raises(exc) as e:
        call()
    msg = str(e.value)
    assert msg.startswith(name) and tail in msg, msg
    assert "\n" not in msg, msg
    assert time.monotonic() - t0 < 20, f"{name}: {time.monotonic() - t0:.1f} s"


# Every entry point with mesh arguments: (label, call(V, F) for the argument under test).
MESH_CALLS = {
    "write_mesh": lambda V, F, tmp: treemesh.write_mesh(str(tmp / "out.obj"), V, F),
    "prepare": lambda V, F, tmp: treemesh.prepare(V, F),
    "tokenize": lambda V, F, tmp: treemesh.tokenize(V, F),
    "sample_points": lambda V, F, tmp: treemesh.sample_points(V, F, 10),
    "normal_consistency 1": lambda V, F, tmp: treemesh.normal_consistency(V, F, V0, F0),
    "normal_consistency 2": lambda V, F, tmp: treemesh.normal_consistency(V0, F0, V, F),
    "evaluate 1": lambda V, F, tmp: treemesh.evaluate(V, F, V0, F0, points=100),
    "evaluate 2": lambda V, F, tmp: treemesh.evaluate(V0, F0, V, F, points=100),
}
NAMES = {"normal_consistency 1": ("V1", "F1"), "normal_consistency 2": ("V2", "F2"), "evaluate 1": ("V1", "F1"),
         "evaluate 2": ("V2", "F2")}


@pytest.mark.parametrize("label", sorted(MESH_CALLS))
def test_mesh_arguments(label, tmp_path):
    call = MESH_CALLS[label]
    vn, fn = NAMES.get(label, ("V", "F"))
    for bad, exc, tail in BAD_COORDS:
        raises_naming(exc, vn, tail, lambda: call(bad(V0), F0, tmp_path))
    for bad, exc, tail in BAD_FACES:
        raises_naming(exc, fn, tail, lambda: call(V0, bad(F0), tmp_path))
    assert not any(p.name.startswith("out.obj") for p in tmp_path.iterdir())


def views_of(a):
    """Views equal to `a` element by element: a strided slice, a negative-stride view, Fortran
    order, a read-only one, and a broadcast row (stride 0) of a small array."""
    wide = np.zeros((a.shape[0] * 2, a.shape[1] * 2), dtype=a.dtype)
    wide[::2, ::2] = a
    rev = np.ascontiguousarray(a[::-1, ::-1])
    ro = a.copy()
    ro.setflags(write=False)
    return [wide[::2, ::2], rev[::-1, ::-1], np.asfortranarray(a), ro]


def same(x, y):
    if isinstance(x, dict):
        return x.keys() == y.keys() and all(same(x[k], y[k]) for k in x)
    if isinstance(x, (tuple, list)):
        return len(x) == len(y) and all(same(a, b) for a, b in zip(x, y))
    if isinstance(x, np.ndarray):
        return x.dtype == y.dtype and np.array_equal(x, y)
    return x == y


def test_views_give_the_contiguous_answer(tmp_path):
    Vq, Fq, _ = treemesh.prepare(V0, F0)
    calls = [
        (lambda V, F: treemesh.prepare(V, F), V0, F0),
        (lambda V, F: treemesh.prepare(V, F), Vq, Fq),  # integer V: the grid
        (lambda V, F: treemesh.tokenize(V, F), V0, F0),
        (lambda V, F: treemesh.sample_points(V, F, 50, seed=2), V0, F0),
        (lambda V, F: treemesh.normal_consistency(V, F, V0, F0), V0, F0),
        (lambda V, F: treemesh.evaluate(V0, F0, V, F, points=500), V0, F0),
        (lambda P, Q: treemesh.chamfer(P, Q), P0, P0[::-1].copy()),
    ]
    for call, A, B in calls:
        want = call(A, B)
        for a, b in zip(views_of(A), views_of(B)):
            assert same(call(a, b), want)
    t = treemesh.tokenize(V0, F0)
    seq = t["decoder"]
    want = treemesh.detokenize(seq["targets"], inputs=seq["inputs"], vertices=t["vertices"])
    for tv, iv, vv in zip([seq["targets"][::-1].copy()[::-1], np.repeat(seq["targets"], 2)[::2]],
                          views_of(seq["inputs"]), views_of(t["vertices"])):
        assert same(treemesh.detokenize(tv, inputs=iv, vertices=vv), want)
    # a small broadcast (stride 0) is copied, not refused: one point repeated is one point
    one = np.broadcast_to(P0[:1], (100, 3))
    assert treemesh.chamfer(one, P0[:1]) == 0.0
    treemesh.write_mesh(str(tmp_path / "a.obj"), V0, F0)
    for k, (v, f) in enumerate(zip(views_of(V0), views_of(F0))):
        treemesh.write_mesh(str(tmp_path / f"{k}.obj"), v, f)
        assert (tmp_path / f"{k}.obj").read_bytes() == (tmp_path / "a.obj").read_bytes()


def test_chamfer_and_detokenize_arguments():
    for name, call in [("P", lambda x: treemesh.chamfer(x, P0)), ("Q", lambda x: treemesh.chamfer(P0, x))]:
        for bad, exc, tail in BAD_COORDS:
            raises_naming(exc, name, tail, lambda: call(bad(P0)))
    seq = treemesh.tokenize(V0, F0)["decoder"]
    T, I = seq["targets"], seq["inputs"]
    n = len(V0)
    for bad, exc, tail in [(T.astype(np.float32), TypeError, "must hold integers"),
                           (T.astype(object), TypeError, "got dtype object"),
                           ("0 1 2", TypeError, "must hold integers"),
                           (np.int64(3), ValueError, "must be one-dimensional, got shape ()"),
                           (T.reshape(-1, 1), ValueError, "got shape ("),
                           (T.astype(np.int64) + 2**40, ValueError, "does not fit int32"),
                           (billion_1d(), ValueError, "claims 1000000000 rows")]:
        raises_naming(exc, "targets", tail, lambda: treemesh.detokenize(bad, n))
    for bad, exc, tail in [(I.astype(np.float64), TypeError, "must hold integers"),
                           (I[:, :1], ValueError, ", 1)"),
                           (billion(np.int32, 2), ValueError, "claims 1000000000 rows")]:
        raises_naming(exc, "inputs", tail, lambda: treemesh.detokenize(T, n, inputs=bad))
    Vq = treemesh.tokenize(V0, F0)["vertices"]
    off_grid = Vq.copy()
    off_grid[3, 1] = 128
    for bad, exc, tail in [(Vq.astype(np.float64), TypeError, "must hold integers"),
                           (off_grid, ValueError, "[3, 1] = 128 is outside the grid 0..127"),
                           (-Vq - 1, ValueError, "is outside the grid"),
                           (billion(np.int32), ValueError, "claims 1000000000 rows")]:
        raises_naming(exc, "vertices", tail, lambda: treemesh.detokenize(T, inputs=I, vertices=bad))
    raises_naming(ValueError, "n = ", "outside 0..10,000,000", lambda: treemesh.sample_points(V0, F0, 2**31))
    with pytest.raises(TypeError):  # pybind11's own message, listing the signature
        treemesh.sample_points(V0, F0, 2.5)


def fifo(tmp_path, name):
    path = str(tmp_path / name)
    os.mkfifo(path)
    return path


def run_isolated(code, tmp_path):
    """Runs `code` in a fresh interpreter with a time limit: a blocking open would hang the
    test run itself. Returns its stdout (the code prints the exception)."""
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(os.path.abspath(treemesh.__file__))))
    r = subprocess.run([sys.executable, "-c", "import treemesh, numpy as np\n" + code], capture_output=True, text=True,
                       timeout=120, env=env, cwd=str(tmp_path))
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_mesh_paths_that_are_no_files(tmp_path):
    (tmp_path / "folder.obj").mkdir()
    paths = [str(tmp_path / "folder.obj"), fifo(tmp_path, "pipe.ply"), fifo(tmp_path, "pipe.obj"),
             fifo(tmp_path, "pipe.xyz"), "/dev/zero"]
    code = "for p in %r:\n" % paths + """
    try:
        treemesh.read_mesh(p)
        print('read', p)
    except OSError as e:
        print(type(e).__name__, str(e).replace(chr(10), ' '))
"""
    out = run_isolated(code, tmp_path).splitlines()
    assert len(out) == len(paths), out
    for p, line in zip(paths, out):
        assert line.split(" ", 1)[0] in ("OSError", "IsADirectoryError") and p in line, line
    # write_mesh over a folder: OSError, the folder kept
    with pytest.raises(OSError, match="folder.obj"):
        treemesh.write_mesh(str(tmp_path / "folder.obj"), V0, F0)
    assert (tmp_path / "folder.obj").is_dir()


@needs_torch
def test_model_paths_that_are_no_files(tmp_path):
    (tmp_path / "model.tmw").mkdir()
    paths = [str(tmp_path / "model.tmw"), fifo(tmp_path, "pipe.tmw"), fifo(tmp_path, "pipe.safetensors"),
             fifo(tmp_path, "pipe.pt"), "/dev/zero", str(tmp_path / "none.tmw")]
    code = "P = np.random.default_rng(0).random((64, 3))\nfor p in %r:\n" % paths + """
    try:
        treemesh.generate(P, model=p, max_steps=4, dtype='fp32', threads=1)
        print('generated', p)
    except OSError as e:
        print(type(e).__name__, str(e).replace(chr(10), ' '))
"""
    out = run_isolated(code, tmp_path).splitlines()
    assert len(out) == len(paths), out
    for p, line in zip(paths, out):
        assert line.startswith(("OSError model: " + p, "FileNotFoundError model: " + p)), line
    assert out[0].endswith("(a folder)") and out[1].endswith("(a FIFO)") and out[4].endswith("(a device or socket)")


@needs_torch
@pytest.mark.filterwarnings("ignore:overflow encountered in cast")  # numpy's, casting 1e300 to float32
def test_generate_arguments():
    for bad, exc, tail in BAD_COORDS:
        raises_naming(exc, "points", tail, lambda: treemesh.generate(bad(P0), **FAST))
    raises_naming(ValueError, "points", "0 rows", lambda: treemesh.generate(P0[:0], **FAST))
    raises_naming(ValueError, "points", "[0, 0] = inf is not finite",
                  lambda: treemesh.generate(np.full((4, 3), 1e300), **FAST))  # beyond float32
    kw = dict(FAST)
    for k, v, tail in [("max_steps", 10**9, "0..100,000,000"), ("max_faces", -1, "0..100,000,000"),
                       ("threads", 10**6, "threads must be in"), ("temperature", float("inf"), "temperature must be"),
                       ("temperature", float("nan"), "temperature must be"), ("n_eos", float("inf"), "n_eos must be"),
                       ("dtype", "int4", "dtype must be"), ("samples", 10**6, "samples and best_of")]:
        with pytest.raises(ValueError, match=tail):
            treemesh.generate(P0, **{**kw, k: v})
    # views: the contiguous answer
    want = treemesh.generate(P0, seed=5, **FAST)
    for view in views_of(P0) + [views_of(P0.astype(np.float32))[1]]:
        got = treemesh.generate(view, seed=5, **FAST)
        assert same(got[:2], want[:2])


@needs_torch
def test_complete_and_remesh_arguments():
    upper = V0[F0].mean(axis=1)[:, 2] > np.median(V0[:, 2])
    for bad, exc, tail in BAD_COORDS:
        raises_naming(exc, "V", tail, lambda: treemesh.complete(bad(V0), F0, P0, **FAST))
        if bad(P0) is None:  # points=None means "sample them on the mesh", for remesh only
            exc, tail = ValueError, "complete needs the whole object's points"
        raises_naming(exc, "points", tail, lambda: treemesh.complete(V0, F0, bad(P0), **FAST))
    for bad, exc, tail in BAD_FACES:
        raises_naming(exc, "F", tail, lambda: treemesh.complete(V0, bad(F0), P0, **FAST))
        raises_naming(exc, "F", tail, lambda: treemesh.remesh(V0, bad(F0), [0], **FAST))
    region = np.nonzero(upper)[0]
    for bad, exc, tail in [(region.astype(np.float64) + 0.5, TypeError, "must hold integers"),
                           (region.astype(object), TypeError, "got dtype object"),
                           (np.int64(1), ValueError, "one-dimensional"),
                           (region.reshape(-1, 1), ValueError, "one-dimensional"),
                           (np.array([-1]), ValueError, "region[0] = -1 is not a face"),
                           (np.array([0, len(F0)]), ValueError, "region[1] = %d is not a face" % len(F0)),
                           (billion_1d(), ValueError, "claims 1000000000 rows")]:
        raises_naming(exc, "region", tail, lambda: treemesh.remesh(V0, F0, bad, **FAST))
    kw = dict(FAST, max_steps=600, max_faces=40)  # room for the kept half's forced prefix
    want = treemesh.remesh(V0, F0, region, seed=2, **kw)
    for v, f in zip(views_of(V0), views_of(F0)):
        got = treemesh.remesh(v, f, region[::-1].copy()[::-1], seed=2, **kw)
        assert same(got[:2], want[:2])
