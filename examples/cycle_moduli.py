"""Worked example: assemble a protocol-D packing, run the compression cycle, plot the bulk and
shear moduli against the pressure, and write the last state for OVITO.

    pip install maturin numpy matplotlib && maturin develop --release -m crates/granpack-py/Cargo.toml
    python examples/cycle_moduli.py [--grains 1000] [--seed 1] [--out runs/D-example]

N = 1000 takes a few minutes on 2 cores; the cycle directory makes a rerun resume (Ctrl-C is
safe). Open OUT/last.xyz in OVITO (or `ovito OUT/last.xyz`), OUT/cycle.pvd in ParaView.
"""

import argparse
import pathlib

import granpack


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--p-max", type=float, default=1e8)
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/D-example"))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)

    assembled = a.out / "assembled.ckpt"
    if assembled.exists():
        state = granpack.State.load(assembled)
    else:
        state = granpack.assemble("D", grains=a.grains, seed=a.seed,
                                  progress=lambda p: print(f"\r{p['stage']}: P={p['pressure']:.3e} Pa", end=""))
        print()
        state.save(assembled)
    print(state)

    states = granpack.cycle(state, p_max=a.p_max, out=a.out / "cycle")
    rows = [(c["measured_pressure_pa"], c["moduli"]["bulk_pa"], c["moduli"]["shear_pa"])
            for c in states if c.get("moduli")]
    for p, b, g in rows:
        print(f"P = {p:.3e} Pa   B = {b:.4e} Pa   G = {g:.4e} Pa")

    granpack.export(states[-1]["state"], a.out / "last.xyz", "xyz")
    granpack.export_series([c["state"] for c in states], a.out / "cycle.pvd", "vtp")

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot (pip install matplotlib)")
        return
    p, b, g = zip(*rows)
    fig, ax = plt.subplots()
    ax.loglog(p, b, "o-", label="B")
    ax.loglog(p, g, "s-", label="G")
    ax.set_xlabel("P (Pa)")
    ax.set_ylabel("modulus (Pa)")
    ax.legend()
    fig.savefig(a.out / "moduli.png", dpi=120)
    print(f"wrote {a.out / 'moduli.png'}, {a.out / 'last.xyz'}, {a.out / 'cycle.pvd'}")


if __name__ == "__main__":
    main()
