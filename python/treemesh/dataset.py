"""treemesh.Dataset: mesh files tokenized when drawn, for a PyTorch DataLoader or any loop.

Pure Python on top of read_mesh / tokenize / sample_points. It follows the trainer's sample
preparation (src/data/training_sample.cpp, spec section 6): augment (center, scale each axis
by U(0.75, 0.95), with probability 0.3 turn +-90 degrees about x or y, turn about z by a
uniform angle, scale the diagonal to 1, x0.97 when outside [-0.5, 0.5], clip), tokenize at
`bits`, redraw while the quantized mesh breaks, fall back to the plain mesh, then sample the
point cloud on the augmented surface and, with probability 0.5, add Gaussian noise. Its
random numbers are numpy's, not the C++ trainer's: the same kind of samples, not the same ones.
"""
import os

import numpy as np

from ._core import read_mesh, sample_points, tokenize

# The mesh extensions read_mesh reads as surfaces (src/mesh/formats/format_table.cpp); a
# folder given to Dataset is searched for these.
MESH_EXTENSIONS = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf", ".fbx", ".dae", ".3ds", ".b3d", ".x",
                   ".pmd", ".spm", ".g3d")


def _mesh_files(meshes):
    """The file list of `meshes`: a folder (its mesh files, sorted) or a list of paths."""
    if isinstance(meshes, (str, os.PathLike)):
        folder = os.fspath(meshes)
        if not os.path.isdir(folder):
            raise ValueError(f"meshes: '{folder}' is not a folder (give a folder or a list of mesh files)")
        files = sorted(os.path.join(folder, n) for n in os.listdir(folder)
                       if n.lower().endswith(MESH_EXTENSIONS) and os.path.isfile(os.path.join(folder, n)))
        if not files:
            raise ValueError(f"meshes: no mesh files ({', '.join(MESH_EXTENSIONS)}) in '{folder}'")
        return files
    try:
        files = [os.fspath(p) for p in meshes]
    except TypeError as e:
        raise TypeError(f"meshes: expected a folder or a list of mesh file paths, got {type(meshes).__name__}") from e
    if not files:
        raise ValueError("meshes: the list of mesh files is empty")
    return files


def _turn(V, axis, angle):
    """V turned by `angle` about coordinate axis `axis` (right-handed, as augment.cpp)."""
    c, s = np.cos(angle), np.sin(angle)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    out = V.copy()
    out[:, i] = c * V[:, i] - s * V[:, j]
    out[:, j] = s * V[:, i] + c * V[:, j]
    return out


def augment(V, rng=None):
    """V centered, augmented as the trainer augments (scale, upright turn, turn about z) when
    `rng` (a numpy Generator) is given, else only centered, then scaled to a unit diagonal,
    x0.97 when outside [-0.5, 0.5], and clipped to it."""
    V = np.asarray(V, dtype=np.float64)
    V = V - 0.5 * (V.min(axis=0) + V.max(axis=0))
    if rng is not None:
        V = V * rng.uniform(0.75, 0.95, size=3)
        if rng.uniform() < 0.3:
            V = _turn(V, 0 if rng.uniform() < 0.5 else 1, (0.5 if rng.uniform() < 0.5 else -0.5) * np.pi)
        V = _turn(V, 2, 2 * np.pi * rng.uniform())
    V = V / (np.linalg.norm(V.max(axis=0) - V.min(axis=0)) + 1e-6)  # not re-centered: the reference's order
    if V.max() > 0.5 or -V.min() > 0.5:
        V = V * 0.97
    return np.clip(V, -0.5, 0.5)


class Dataset:
    """Training samples from mesh files, augmented and tokenized when drawn.

    meshes: a folder (its mesh files, sorted by name) or a list of mesh file paths. Each item
    is one file, read on first use and kept (per process, so each DataLoader worker reads its
    own). An item is a dict: `points` float32 points by 3 (the point cloud), `vertices` int64
    #V by 3 (grid coordinates the indices refer to), `inputs` int64 n by 2 and `targets` int64
    n (tokenize()'s `training` sequence: -1 in inputs is SOS, targets -1 STOP and -2 EOS),
    `faces` (the count after cleaning), `attempts` and `augmented` (as the trainer's), `path`.

    The draw of item i is fixed by (seed, epoch, i): the same in any worker and any order;
    set_epoch(e) gives every item a new augmentation, as DistributedSampler.set_epoch does.
    tensors="torch" returns torch tensors (torch.from_numpy: no copy), "numpy" numpy arrays.
    A file that is unreadable, or that does not tokenize even without augmentation (or has
    more than max_faces faces), raises ValueError / OSError naming it.
    """

    def __init__(self, meshes, bits=7, points=8192, augment=True, noise=True, seed=0, max_attempts=8,
                 max_faces=5500, tensors="numpy"):
        self.files = _mesh_files(meshes)
        if tensors not in ("numpy", "torch"):
            raise ValueError(f"tensors: expected 'numpy' or 'torch', got {tensors!r}")
        if int(points) < 1:
            raise ValueError(f"points: expected at least 1, got {points}")
        if int(max_attempts) < 1:
            raise ValueError(f"max_attempts: expected at least 1, got {max_attempts}")
        self.bits, self.points, self.augment, self.noise = int(bits), int(points), bool(augment), bool(noise)
        self.seed, self.max_attempts, self.max_faces, self.tensors = int(seed), int(max_attempts), int(max_faces), tensors
        self.epoch = 0
        self._meshes = {}

    def __len__(self):
        return len(self.files)

    def set_epoch(self, epoch):
        """Draws of the next items come from epoch `epoch` (a new augmentation per epoch)."""
        self.epoch = int(epoch)

    def _mesh(self, i):
        if i not in self._meshes:
            self._meshes[i] = read_mesh(self.files[i])
        return self._meshes[i]

    def _tokenized(self, V, F):
        """(tokenize()'s result for V, already in [-0.5, 0.5], None) or (None, why not): it
        does not tokenize at `bits`, or has more than max_faces faces."""
        try:
            t = tokenize(V, F, bits=self.bits, normalize=False)
        except ValueError as e:
            return None, str(e)
        if len(t["faces"]) > self.max_faces:
            return None, f"{len(t['faces'])} faces after cleaning (limit max_faces={self.max_faces})"
        return t, None

    def __getitem__(self, i):
        if not -len(self) <= i < len(self):
            raise IndexError(f"index {i} is out of range for {len(self)} mesh files")
        i %= len(self)
        V, F = self._mesh(i)
        rng = np.random.default_rng([self.seed, self.epoch, i])
        t, attempts = None, 0
        while self.augment and t is None and attempts < self.max_attempts:
            attempts += 1
            used = augment(V, rng)
            t, why = self._tokenized(used, F)
        augmented = t is not None
        if t is None:  # the plain mesh: centered and scaled, no random draw
            used = augment(V)
            t, why = self._tokenized(used, F)
            if t is None:
                tried = f"no tokenizable augmentation in {attempts} draws, nor the plain mesh" if self.augment else "the plain mesh"
                raise ValueError(f"{self.files[i]}: cannot be used as a training sample ({tried}): {why}")
        cloud = sample_points(used, F, self.points, seed=int(rng.integers(1 << 62)))
        if self.noise and rng.uniform() < 0.5:
            cloud = cloud + rng.normal(0.0, 0.002 * rng.uniform(), size=cloud.shape)
        seq = t["training"]
        item = {
            "points": cloud.astype(np.float32),
            "vertices": t["vertices"].astype(np.int64),
            "inputs": seq["inputs"].astype(np.int64),
            "targets": seq["targets"].astype(np.int64),
            "faces": len(t["faces"]),
            "attempts": max(attempts, 1),
            "augmented": augmented,
            "path": self.files[i],
        }
        if self.tensors == "torch":
            import torch  # only here: treemesh itself does not need torch
            for k in ("points", "vertices", "inputs", "targets"):
                item[k] = torch.from_numpy(item[k])
        return item


def pad_collate(items, pad=-100):
    """Batches Dataset items of different lengths (a DataLoader's collate_fn): `inputs`,
    `targets`, `vertices` and `points` padded to the longest item (targets with `pad`, the
    label torch's cross_entropy ignores by default; inputs and vertices with 0), plus
    `lengths` (sequence lengths) and `num_vertices`. Torch tensors in, torch tensors out;
    numpy in, numpy out."""
    if not items:
        raise ValueError("items: an empty batch")
    torch_items = not isinstance(items[0]["targets"], np.ndarray)
    arrays = [{k: np.asarray(it[k]) for k in ("points", "vertices", "inputs", "targets")} for it in items]

    def stack(key, fill):
        longest = max(a[key].shape[0] for a in arrays)
        first = arrays[0][key]
        out = np.full((len(arrays), longest) + first.shape[1:], fill, dtype=first.dtype)
        for b, a in enumerate(arrays):
            out[b, :a[key].shape[0]] = a[key]
        return out

    batch = {
        "points": stack("points", 0),
        "vertices": stack("vertices", 0),
        "inputs": stack("inputs", 0),
        "targets": stack("targets", pad),
        "lengths": np.array([a["targets"].shape[0] for a in arrays], dtype=np.int64),
        "num_vertices": np.array([a["vertices"].shape[0] for a in arrays], dtype=np.int64),
    }
    if torch_items:
        import torch
        batch = {k: torch.from_numpy(v) for k, v in batch.items()}
    batch["path"] = [it["path"] for it in items]
    return batch

