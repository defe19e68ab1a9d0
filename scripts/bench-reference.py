#!/usr/bin/env python3
"""Times the reference TreeMeshGPT (github.com/sail-sg/TreeMeshGPT) on the CPU the way its
inference.py decodes: the point encoder and the prefill over the 2048 latents
(`decoder(acc_fea, return_hiddens=True)`), then one `predict(acc_fea, kv_cache=cache)` per
token, each after `encode_edge(...) + pe(p)` is packed onto acc_fea. Random weights
(torch.manual_seed(0)) at the paper-7bit shapes, fp32, random points on [-0.5, 0.5]^3; the
sampled tokens are ignored and every step's inputs are random vertices, so the cost per step
is the decoder step over a growing cache plus the heads, as in generation.

The same figures as `treemesh bench decode` (fp32 or --bf16, paper-7bit, prefix 2048):
encoder and prefill seconds, and tokens/s over `--steps` steps starting at each `--at`.

Needs the reference checkout (--ref) and a Python with torch, einops, beartype, packaging and
pytorch-custom-utils. The reference's fns.py also imports open3d, scipy and trimesh for other
functions; when those are missing, its dequantize_verts_tensor alone is taken from the file's
source (the only function the model uses).

Usage: bench-reference.py --ref DIR [--at 100,300] [--steps 16] [--threads 2] [--points 8192] [--json]
"""
import argparse
import ast
import json
import os
import sys
import time
import types


def import_reference(ref):
    sys.path.insert(0, ref)
    try:
        import fns  # noqa: F401  (the reference's own, when its imports are installed)
    except ImportError:
        path = os.path.join(ref, "fns.py")
        tree = ast.parse(open(path).read(), path)
        keep = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "dequantize_verts_tensor"]
        if not keep:
            sys.exit(f"bench-reference: {path} has no dequantize_verts_tensor")
        mod = types.ModuleType("fns")
        exec(compile(ast.Module(body=keep, type_ignores=[]), path, "exec"), mod.__dict__)
        sys.modules["fns"] = mod
    from model.treemeshgpt_inference import TreeMeshGPT, get_positional_encoding
    return TreeMeshGPT, get_positional_encoding


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", required=True, help="a checkout of sail-sg/TreeMeshGPT")
    ap.add_argument("--at", default="100", help="comma-separated steps where a timed window starts")
    ap.add_argument("--steps", type=int, default=16, help="steps per window")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--points", type=int, default=8192)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if not os.path.isfile(os.path.join(a.ref, "model", "treemeshgpt_inference.py")):
        sys.exit(f"bench-reference: {a.ref}: not a TreeMeshGPT checkout (no model/treemeshgpt_inference.py)")
    starts = sorted(int(s) for s in a.at.split(","))
    import torch
    torch.set_num_threads(a.threads)
    TreeMeshGPT, get_positional_encoding = import_reference(a.ref)
    torch.manual_seed(0)
    model = TreeMeshGPT(quant_bit=7, max_seq_len=30000).eval()
    bits = 7
    out = {"implementation": "reference", "torch": torch.__version__, "threads": torch.get_num_threads(),
           "dtype": "fp32", "prefix": None, "windows": []}
    with torch.no_grad():
        pc = torch.rand(1, a.points, 3) - 0.5
        t = time.perf_counter()
        pc_embed = model.pc_adapter(model.pc_encoder(pc.float()))
        out["encoder_seconds"] = time.perf_counter() - t
        out["prefix"] = pc_embed.shape[1]
        acc_fea = pc_embed
        t = time.perf_counter()
        _, cache = model.decoder(acc_fea, return_hiddens=True)
        out["prefill_seconds"] = time.perf_counter() - t
        init_pe = get_positional_encoding(30000, 1024).unsqueeze(0)
        gen = torch.Generator().manual_seed(1)
        last = starts[-1] + a.steps
        stamps = {}
        for p in range(last):
            if p in starts:
                stamps[p] = time.perf_counter()
            v = torch.randint(0, 2 ** bits, (2, 1, 3), generator=gen)
            fea = model.encode_edge(v[0], v[1]) + init_pe[:, p][:, None]
            acc_fea = torch.cat([acc_fea, fea], dim=1)
            _, _, cache = model.predict(acc_fea, t=1.0, kv_cache=cache)
            for s0 in starts:
                if p + 1 == s0 + a.steps:
                    sec = (time.perf_counter() - stamps[s0]) / a.steps
                    out["windows"].append({"step": s0, "ms_per_step": 1e3 * sec, "tokens_per_second": 1 / sec})
    if a.json:
        print(json.dumps(out, indent=2))
        return
    print(f"reference TreeMeshGPT (torch {out['torch']}, fp32, {out['threads']} threads): "
          f"point encoder {out['encoder_seconds']:.2f} s + prefill {out['prefill_seconds']:.2f} s over {out['prefix']} latents")
    for w in out["windows"]:
        print(f"step {w['step']:6d}: {w['tokens_per_second']:.2f} tokens/s  {w['ms_per_step']:.1f} ms/step")


if __name__ == "__main__":
    main()
