"""Ensemble comparison of docs/relaxation.md: mean ± σ over seeds of every quantity, per
relaxation, from the JSON lines of `examples/relaxation.rs`; the difference of the means in
units of their combined standard error, and CPU/steps ratios on the seeds both ran.
usage: python3 compare.py N FILE.jsonl [FILE.jsonl ...]"""
import json, math, sys

n = int(sys.argv[1])
rows = [json.loads(l) for f in sys.argv[2:] for l in open(f) if l.startswith("{")]
rows = [r for r in rows if r["grains"] == n]
by = {}
for r in rows:
    by.setdefault(r["relaxation"], {})[r["seed"]] = r

def q(r, key):
    st, k = key.split(".")
    if st == "run":
        return r[k]
    return r[st][k]

keys = ["run.mu0_steps", "run.mu0_cpu_s", "run.mu0_first_within_1pc",
        "mu0_state.phi", "mu0_state.z_star", "mu0_state.pressure", "mu0_state.bulk", "mu0_state.shear",
        "mu03_state.phi", "mu03_state.z_star", "mu03_state.bulk", "mu03_state.shear"]

def stats(v):
    m = sum(v) / len(v)
    s = math.sqrt(sum((x - m) ** 2 for x in v) / (len(v) - 1)) if len(v) > 1 else float("nan")
    return m, s

ref = by.get("damped", {})
print(f"N = {n}; seeds per relaxation: " + ", ".join(f"{k}: {sorted(v)}" for k, v in by.items()))
print("| quantity | " + " | ".join(by) + " | " + " | ".join(f"Δ/se {k}" for k in by if k != "damped") + " |")
print("|---" * (1 + 2 * len(by) - 1) + "|")
for key in keys:
    cells, deltas = [], []
    m0 = s0 = None
    if ref:
        m0, s0 = stats([q(r, key) for r in ref.values()])
    for name, runs in by.items():
        m, s = stats([q(r, key) for r in runs.values()])
        cells.append(f"{m:.4g} ± {s:.2g}")
        if name != "damped" and m0 is not None:
            se = math.sqrt(s ** 2 / len(runs) + s0 ** 2 / len(ref))
            deltas.append(f"{(m - m0) / se:+.2f}" if se > 0 else "-")
    print(f"| {key} | " + " | ".join(cells) + " | " + " | ".join(deltas) + " |")
for name, runs in by.items():
    if name == "damped":
        continue
    common = sorted(set(runs) & set(ref))
    if common:
        cpu = sum(ref[s]["mu0_cpu_s"] for s in common) / sum(runs[s]["mu0_cpu_s"] for s in common)
        st = sum(ref[s]["mu0_steps"] for s in common) / sum(runs[s]["mu0_steps"] for s in common)
        print(f"damped/{name} on seeds {common}: CPU-s ratio {cpu:.2f}, MD-step ratio {st:.2f}")
