#!/usr/bin/env python3
"""Summarize a treemesh train run folder: steps, hours, losses (for MODEL.md)."""
import json
import sys

run = sys.argv[1]
train, val = [], []
for line in open(run + "/log.jsonl"):
    try:
        j = json.loads(line)
    except ValueError:
        continue
    (val if j.get("type") == "val" else train).append(j)
last = train[-50:]
mean = lambda xs: sum(xs) / max(1, len(xs))
print(json.dumps({
    "steps": train[-1]["step"] if train else 0,
    "hours": round(sum(t["seconds"] for t in train) / 3600, 2),
    "tokens": sum(t["tokens"] for t in train),
    "train_loss_last50": round(mean([t["loss"] for t in last]), 4),
    "train_zyx_last50": [round(mean([t[k] for t in last]), 4) for k in "zyx"],
    "tokens_per_s_last50": round(mean([t["tokens_per_s"] for t in last]), 1),
    "val": [(v["step"], round(v["loss"], 4), [round(v[k], 3) for k in "zyx"]) for v in val],
}, indent=1))
