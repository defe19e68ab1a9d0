#!/usr/bin/python3
"""Tokenization throughput from Python (docs/python.md): treemesh's module against the
reference's Python tokenizer, on the same meshes.

For each mesh, timed on arrays already in memory (file reading is not timed):
  treemesh      treemesh.tokenize(V, F): normalize, quantize, clean, sort, tree traversal
                and the decoder sequence;
  reference     prepare_halfedge_mesh + create_io_sequence of the reference's fns.py
                (github.com/sail-sg/TreeMeshGPT, a clone given with --reference; loaded from
                there, nothing of it is copied into treemesh), given treemesh's cleaned mesh
                dequantized (its quantize_remove_duplicates needs trimesh, which Debian 12
                does not package, so the reference's quantize-and-clean step is not timed:
                its time counts in treemesh's column only). Needs python3-open3d and
                python3-scipy (fns.py imports them); a missing trimesh is replaced by an
                empty module, since these two functions do not use it.
The two traversals are compared: they must be equal. A MESH may also be a golden sequence
file of ../shared/golden (the reference's own quantized mesh: vertices_q, faces), given to
treemesh as grid coordinates.
Then the sample loop of docs/python.md's Dataset, without torch: per sample a random
scale and rotation, tokenize (retrying a new augmentation when 7 bits break the manifold,
as the reference does), and 8192 surface points; one thread.

Usage: scripts/bench-python-tokenize.py [--reference DIR] [--repeats N] MESH...
(with PYTHONPATH=build/python, or treemesh installed)
"""
import argparse
import json
import os
import platform
import sys
import time
import types

import numpy as np

import treemesh


def best_time(fn, repeats):
    """The fastest of `repeats` runs of fn() in seconds, and fn's last result."""
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def read_input(path):
    """(V, F) of a mesh file, or of a golden sequence file (V then int32 grid coordinates)."""
    if path.endswith(".json"):
        with open(path) as f:
            g = json.load(f)
        return np.array(g["vertices_q"], dtype=np.int32), np.array(g["faces"], dtype=np.int32)
    return treemesh.read_mesh(path)


def dataset_item(V, F, rng, bits, points=8192):
    """docs/python.md's TreeMeshDataset.__getitem__ without the torch tensors (points 0: no
    point sampling); returns the number of tokenize calls it took, or None."""
    if V.dtype.kind == "i":
        V = V / float((1 << bits) - 1) - 0.5
    for tries in range(1, 11):
        scale = rng.uniform(0.75, 0.95, size=3)
        angle = rng.uniform(-np.pi, np.pi)
        c, s = np.cos(angle), np.sin(angle)
        Va = (V - 0.5 * (V.min(0) + V.max(0))) * scale @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
        try:
            t = treemesh.tokenize(Va, F, bits=bits)
            break
        except ValueError:
            continue
    else:
        return None
    if points:
        Vn = t["vertices"] / float((1 << bits) - 1) - 0.5
        treemesh.sample_points(Vn, t["faces"], points, seed=int(rng.integers(1 << 62)))
    return tries


def load_reference(folder):
    sys.path.insert(0, folder)
    try:
        import trimesh  # noqa: F401
    except ImportError:
        sys.modules["trimesh"] = types.ModuleType("trimesh")
    import fns  # the reference's module, from the clone
    return fns


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reference", help="a clone of github.com/sail-sg/TreeMeshGPT")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--bits", type=int, default=7)
    ap.add_argument("meshes", nargs="+")
    a = ap.parse_args()
    fns = load_reference(a.reference) if a.reference else None
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}, treemesh {treemesh.__version__}")
    print(f"{'mesh':<22} {'faces':>7} {'tokens':>7} {'treemesh ms':>12} {'samples/s':>10} {'reference ms':>13} {'samples/s':>10} {'ratio':>7}")
    loaded = []
    for path in a.meshes:
        name = os.path.basename(path)
        V, F = read_input(path)
        try:
            t_tm, out = best_time(lambda: treemesh.tokenize(V, F, bits=a.bits), a.repeats)
        except ValueError as e:
            print(f"{name:<22} {len(F):>7}  not tokenizable at {a.bits} bits: {str(e)[:80]}")
            continue
        loaded.append((V, F))
        n = sum(len(c["targets"]) for c in out["components"])
        row = f"{name:<22} {len(out['faces']):>7} {n:>7} {t_tm * 1e3:>12.3f} {1 / t_tm:>10.1f}"
        if fns is not None:
            Vd = out["vertices"] / float((1 << a.bits) - 1) - 0.5
            # the faces as read before the sort: the reference sorts and rotates them itself
            Fq = out["faces"][:, [1, 2, 0]].astype(np.int64)

            def reference():
                hf, _, _ = fns.prepare_halfedge_mesh(Vd, Fq)
                return fns.create_io_sequence(hf)
            t_ref, (edges, gt) = best_time(reference, max(1, a.repeats // 2))
            same = [list(map(list, e)) for e in edges] == [c["inputs"].tolist() for c in out["components"]] and \
                [list(g) for g in gt] == [c["targets"].tolist() for c in out["components"]]
            row += f" {t_ref * 1e3:>13.1f} {1 / t_ref:>10.1f} {t_ref / t_tm:>6.0f}x" + ("" if same else "  SEQUENCES DIFFER")
        print(row)
    if loaded:
        rng = np.random.default_rng(0)
        for label, points in (("augment + tokenize", 0), ("augment + tokenize + 8192 points", 8192)):
            k, failed, calls = 0, 0, 0
            t0 = time.perf_counter()
            while time.perf_counter() - t0 < 3.0:
                V, F = loaded[k % len(loaded)]
                tries = dataset_item(V, F, rng, a.bits, points)
                failed += tries is None
                calls += 10 if tries is None else tries
                k += 1
            dt = time.perf_counter() - t0
            print(f"Dataset loop ({label}) over the tokenizable inputs: {k / dt:.0f} samples/s "
                  f"({k} samples in {dt:.2f} s, {calls / k:.2f} tokenize calls per sample, {failed} with no "
                  f"tokenizable augmentation in 10 tries; one thread)")


if __name__ == "__main__":
    main()
