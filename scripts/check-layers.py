#!/usr/bin/env python3
"""The library layers, checked: every #include "treemesh/AREA/..." in include/treemesh/ and
src/ goes to a lower layer than its own file's area, and no area outside nn/ and train/ (the
LibTorch library) includes a LibTorch header. Prints each violation as FILE: AREA -> AREA
and exits 1 if there is one. Usage: scripts/check-layers.py [SOURCE_DIR]"""
import os
import re
import sys

# Lowest first. An area may include only areas of a lower layer (and itself).
LAYERS = [
    ("util", "kernels"),          # bytes, files, dtypes, hashing; the torch-free decode kernels
    ("mesh",),                    # meshes, formats, cleaning, sampling
    ("token", "eval", "model"),   # tree sequencing; metrics and baselines; the model's description
    ("ckpt", "data"),             # weights files and the model store; datasets
    ("nn",),                      # LibTorch: modules, KV cache, generation
    ("train",),                   # LibTorch: the training loop
]
TORCH = {"nn", "train"}
RANK = {area: i for i, layer in enumerate(LAYERS) for area in layer}


def violations(root):
    out = []
    for top in ("include/treemesh", "src"):
        base = os.path.join(root, top)
        for d, _, files in os.walk(base):
            for f in sorted(files):
                if not f.endswith((".hpp", ".cpp", ".h")):
                    continue
                path = os.path.join(d, f)
                rel = os.path.relpath(path, base).split(os.sep)
                if len(rel) == 1:
                    continue  # include/treemesh/error.hpp, version.hpp: below every area
                area = rel[0]
                if area not in RANK:
                    out.append(f"{os.path.relpath(path, root)}: area '{area}' is in no layer of scripts/check-layers.py")
                    continue
                text = open(path, encoding="utf-8").read()
                for m in re.finditer(r'#include "treemesh/([a-z_]+)/', text):
                    to = m.group(1)
                    if to != area and RANK.get(to, 99) >= RANK[area]:
                        out.append(f"{os.path.relpath(path, root)}: {area} -> {to} (not a lower layer)")
                if area not in TORCH and re.search(r"#include <(torch|ATen|c10)/", text):
                    out.append(f"{os.path.relpath(path, root)}: {area} includes a LibTorch header")
    return out


def main():
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")
    bad = violations(root)
    for line in bad:
        print(line)
    print(f"check-layers: {len(bad)} violation(s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
