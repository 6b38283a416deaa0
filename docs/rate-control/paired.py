"""Paired comparison of two `cargo xtask paper-figures` runs made with the same seeds and
sizes but different methods (docs/rate-control.md).

    python3 docs/rate-control/paired.py RUN_A RUN_B

RUN_A and RUN_B are output directories (their records.json, or the finished jobs under
jobs/ when records.json is not written yet). For every protocol, branch, quantity and state
it takes the per-sample differences d_k = x_B - x_A and prints one table row per protocol,
branch and quantity (Markdown): the largest mean relative shift, the largest shift in units of
the N = 4000 accuracy target (half the sample-to-sample r.m.s. of run A, scaled by
sqrt(N/4000)), the range of the paired t statistic mean(d) / (sd(d)/sqrt(n)), and the number
of states where |t| exceeds the two-sided 95 % point of Student's t with n - 1 degrees of
freedom (the states where the shift is larger than the noise of a re-drawn path explains).
The re-check of the assembled state (state 0) is the same in both runs and is left out.
"""
import glob, json, math, os, sys

# Two-sided 95 % points of Student's t (degrees of freedom 1..10).
T95 = [12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228]


def load(d):
    if os.path.isfile(os.path.join(d, 'records.json')):
        return {(r['protocol'], r['sample']): r['cycle'] for r in json.load(open(os.path.join(d, 'records.json')))}
    out = {}
    for j in sorted(glob.glob(os.path.join(d, 'jobs', '*-*'))):
        p, k = os.path.basename(j).split('-')
        cj = os.path.join(j, 'cycle.json')
        if os.path.exists(cj):
            out[(p, int(k))] = json.load(open(cj))
    return out


def moduli(name):
    return lambda s: s['moduli'][name] if s.get('moduli') else None


QUANTITIES = {
    'Φ': lambda s: s['packing_fraction'],
    'z': lambda s: s['coordination'],
    'z*': lambda s: s['backbone_coordination'],
    'B': moduli('bulk_pa'),
    'G': moduli('shear_pa'),
}


def mean_sd(x):
    m = sum(x) / len(x)
    return m, math.sqrt(sum((v - m) ** 2 for v in x) / (len(x) - 1))


def main(run_a, run_b):
    a, b = load(run_a), load(run_b)
    states = {len(c) for c in a.values()}
    total, noise_like = 0, 0
    print('| protocol | branch | quantity | states | cycle MD steps A → B | largest relative shift (at P) '
          '| largest shift / N = 4000 target | paired t | states with |t| > t₉₅ |')
    print('|---|---|---|---|---|---|---|---|---|')
    for p in sorted({k[0] for k in a}):
        keys = sorted(k for k in a if k[0] == p and k in b and len(a[k]) == len(b[k]) == max(states))
        n = len(keys)
        if n < 2:
            continue
        t95 = T95[min(n - 1, len(T95)) - 1]
        grains = a[keys[0]][0]['grains']
        sa = sum(s['steps'] for k in keys for s in a[k])
        sb = sum(s['steps'] for k in keys for s in b[k])
        for branch in ('ascending', 'descending'):
            for q, f in QUANTITIES.items():
                ts, worst, worst_target = [], (0.0, 0.0), 0.0
                for i, st in enumerate(a[keys[0]]):
                    if i == 0 or st['branch'] != branch:
                        continue
                    xa = [f(a[k][i]) for k in keys]
                    xb = [f(b[k][i]) for k in keys]
                    if None in xa + xb:
                        continue
                    d = [y - x for x, y in zip(xa, xb)]
                    md, sdd = mean_sd(d)
                    m, sd = mean_sd(xa)
                    target = 0.5 * sd * math.sqrt(grains / 4000)
                    t = md / (sdd / math.sqrt(n)) if sdd > 0 else 0.0
                    ts.append(t)
                    if abs(md / m) > abs(worst[0]):
                        worst = (md / m, st['pressure_pa'])
                    if target > 0:
                        worst_target = max(worst_target, abs(md) / target)
                if not ts:
                    continue
                big = sum(abs(t) > t95 for t in ts)
                if q != 'Φ':
                    total += len(ts)
                    noise_like += len(ts) - big
                print(f"| {p} ({n} samples, N = {grains}) | {branch} | {q} | {len(ts)} | {sa:,} → {sb:,} ({sa / sb:.2f}×) "
                      f"| {worst[0]:+.1e} ({worst[1]:.3g} Pa) | {worst_target:.2f} | {min(ts):+.1f} … {max(ts):+.1f} | {big} |")
    print(f"\nOf the {total} states × quantities other than Φ, {noise_like} "
          f"({100 * noise_like / max(total, 1):.0f} %) have |t| ≤ t₉₅ (noise alone gives 95 %).")


if __name__ == '__main__':
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
