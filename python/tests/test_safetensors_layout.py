"""The bundled models/default/model.safetensors read the way Python's safetensors conventions
read a file (the format's published description: an 8-byte little-endian header length, a
JSON header, raw little-endian row-major tensors), with json and numpy alone, since the
`safetensors` package is not a Debian package: every tensor maps to a numpy array of its
dtype and shape, and the values are the model's (the fixed PointEmbed basis, exactly)."""
import json
import os
import struct

import numpy as np

SRC = os.environ.get("TREEMESH_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
# safetensors dtype -> numpy (BF16 has no numpy dtype: its 16 bits are the top half of an F32)
NUMPY = {"F64": "<f8", "F32": "<f4", "F16": "<f2", "BF16": "<u2", "I64": "<i8", "I32": "<i4", "I16": "<i2",
         "I8": "i1", "U8": "u1", "BOOL": "?"}


def load(path):
    with open(path, "rb") as f:
        blob = f.read()
    (n,) = struct.unpack("<Q", blob[:8])
    header = blob[8:8 + n].decode("utf-8")
    assert header.startswith("{") and header.rstrip(" ").endswith("}")  # padded with spaces only
    meta = json.loads(header)
    data = memoryview(blob)[8 + n:]
    out = {}
    spans = []
    for name, e in meta.items():
        if name == "__metadata__":
            continue
        b, end = e["data_offsets"]
        a = np.frombuffer(data[b:end], dtype=NUMPY[e["dtype"]]).reshape(e["shape"])
        if e["dtype"] == "BF16":
            a = (a.astype(np.uint32) << 16).view(np.float32)
        out[name] = a
        spans.append((b, end))
    spans.sort()
    assert spans[0][0] == 0 and all(x[1] == y[0] for x, y in zip(spans, spans[1:])) and spans[-1][1] == len(data)
    return meta.get("__metadata__", {}), out


def test_bundled_safetensors_reads_with_numpy():
    meta, tensors = load(os.path.join(SRC, "models", "default", "model.safetensors"))
    assert all(isinstance(v, str) for v in meta.values()) and meta["format"] == "pt"
    cfg = json.loads(meta["treemesh_config"])["model_config"]
    assert (cfg["width"], cfg["depth"], cfg["quant_bits"]) == (256, 6, 7)
    assert len(tensors) == 111
    basis = tensors["pc_encoder.point_embed.basis"]
    assert basis.dtype == np.float32 and basis.shape == (3, 24)
    want = np.zeros((3, 24), dtype=np.float32)
    for axis in range(3):
        want[axis, axis * 8:(axis + 1) * 8] = np.float32(np.pi) * 2.0 ** np.arange(8, dtype=np.float32)
    assert np.array_equal(basis, want)
    w = tensors["fc_edges.weight"]
    assert w.shape == (cfg["width"], cfg["width"]) and np.isfinite(w).all() and 0 < np.abs(w).mean() < 1
    params = sum(a.size for k, a in tensors.items() if k != "pc_encoder.point_embed.basis")
    assert params == 7509058  # the count of MODEL.md and inspect-model
