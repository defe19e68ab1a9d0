#!/usr/bin/env bash
# The decode figures of the README's per-CPU table, in one run on an otherwise idle machine:
# the CPU's model and SIMD flags, the GEMV kernels alone (kernels_bench), `bench decode` at
# paper-7bit in bf16 (with int8 and 5 sequences) and fp32, the small preset in bf16, the
# bundled model on the nut (`generate`, three runs), and, given a checkout of the reference
# (github.com/sail-sg/TreeMeshGPT) and a Python that runs it, the reference on the same CPU
# (scripts/bench-reference.py). Each part writes its output under OUT; summary.txt gathers
# the lines the README quotes.
# Usage: scripts/bench-cpu.sh OUT [REF_DIR [PYTHON]]     (THREADS=2, BUILD=build)
# About 10 minutes on a 2-core AVX2 machine.
set -euo pipefail
OUT=${1:?output folder}; REF=${2:-}; PY=${3:-python3}
cd "$(dirname "$0")/.."
B=${BUILD:-build}; T=${THREADS:-2}
mkdir -p "$OUT"
{
  echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2-) (family $(grep -m1 'cpu family' /proc/cpuinfo | awk '{print $NF}'), model $(grep -m1 '^model\s' /proc/cpuinfo | awk '{print $NF}')), $(nproc) cores"
  echo "simd: $(grep -m1 flags /proc/cpuinfo | tr ' ' '\n' | grep -E '^(avx2|fma|f16c|avx512[a-z_0-9]*|avx_vnni|amx[a-z_0-9]*|asimd|asimddp|bf16)$' | tr '\n' ' ')"
  echo "threads: $T"
} > "$OUT/cpu.txt"
cat "$OUT/cpu.txt"
echo "== kernels_bench (GEMV alone, every ISA this CPU has)" >&2
"$B/bench/kernels_bench" "$T" 512 1 > "$OUT/kernels_bench.txt"
"$B/bench/kernels_bench" "$T" 512 5 > "$OUT/kernels_bench_5.txt"
TM="$B/apps/treemesh-full"
echo "== bench decode paper-7bit bf16 (+int8, 5 sequences)" >&2
"$TM" bench decode --bf16 --at 100,300,10000 --steps 16 --batch 5 --int8 --threads "$T" --json > "$OUT/decode_paper_bf16.json"
echo "== bench decode paper-7bit fp32" >&2
"$TM" bench decode --at 100,300 --steps 16 --threads "$T" --json > "$OUT/decode_paper_fp32.json"
echo "== bench decode small bf16 (+int8)" >&2
"$TM" bench decode --preset small --bf16 --at 100 --steps 64 --int8 --threads "$T" --json > "$OUT/decode_small_bf16.json"
echo "== generate: the bundled model on the nut, 3 runs" >&2
for i in 1 2 3; do
  "$B/apps/treemesh" generate examples/objaverse_nut.obj -o "$OUT/nut_$i.obj" --threads "$T" --json > "$OUT/generate_nut_$i.json"
done
if [ -n "$REF" ]; then
  echo "== the reference on this CPU" >&2
  "$PY" scripts/bench-reference.py --ref "$REF" --at 100,300 --steps 16 --threads "$T" --json > "$OUT/reference.json"
fi
/usr/bin/python3 - "$OUT" <<'EOF'
import glob, json, os, sys
out = sys.argv[1]
lines = [open(os.path.join(out, "cpu.txt")).read().strip()]
def decode(name):
    d = json.load(open(os.path.join(out, name)))
    read = d["bandwidth_read_GBps"]
    lines.append(f"{name}: {d['preset']} {d['dtype']} {d['gemv']}; encoder {d['encoder_seconds']:.2f} s + prefill "
                 f"{d['prefill_seconds']:.2f} s ({d['prefill_gflops_achieved']:.0f} GFLOP/s, products "
                 f"{d.get('prefill_products', d['dtype'])}); read {read:.1f} GB/s, triad {d['bandwidth_triad_GBps']:.1f}, "
                 f"copy {d['bandwidth_copy_GBps']:.1f}; GEMV alone {d.get('gemv_GBps', 0):.1f} GB/s"
                 + (f", int8 {d['gemv_int8_GBps']:.1f} GB/s" if "gemv_int8_GBps" in d else ""))
    for w in d["windows"]:
        limit = d["step_weight_bytes"] / (read * 1e9) * 1e3  # ms: the weights once at the plain read
        extra = "".join(f", {k} {w[k]:.2f}x" for k in ("speedup_vs_bf16", "time_vs_one_sequence") if k in w)
        lines.append(f"  step {w['step']:>5} x{w['sequences']} {w['weights']}: {w['tokens_per_second']:.2f} tokens/s, "
                     f"{w['ms_per_step']:.1f} ms/step; weights at the plain read {limit:.1f} ms = "
                     f"{100 * limit / w['ms_per_step']:.0f}% of the step{extra}")
for name in ("decode_paper_bf16.json", "decode_paper_fp32.json", "decode_small_bf16.json"):
    decode(name)
runs = [json.load(open(p)) for p in sorted(glob.glob(os.path.join(out, "generate_nut_*.json")))]
for r in runs:
    g = r.get("generation", r)
    lines.append("generate nut: " + ", ".join(f"{k} {g[k]}" for k in ("faces", "steps", "tokens_per_s", "seconds") if k in g))
ref = os.path.join(out, "reference.json")
if os.path.exists(ref):
    d = json.load(open(ref))
    lines.append(f"reference (torch {d['torch']}, fp32): encoder {d['encoder_seconds']:.2f} s + prefill {d['prefill_seconds']:.2f} s; "
                 + ", ".join(f"step {w['step']} {w['tokens_per_second']:.2f} tokens/s" for w in d["windows"]))
open(os.path.join(out, "summary.txt"), "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
EOF
