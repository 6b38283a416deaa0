//! Outputs: the charts, `points.csv` and `SPEED-ACCURACY.md`.

use super::analysis::{Analysis, KnobPoint, recommend, select_cost};
use super::error::Result;
use super::records::{DRIFT_DURATION, JUDGED, QUICK_CAP, Raw, SegKey};
use crate::chart::cost::{self as chart, Panel, Pt, Series};
use std::fmt::Write as _;
use std::path::Path;

mod charts;
mod tables;
use charts::*;
use tables::*;

/// Largest undamped energy drift for a c_Δt to qualify (the energy criterion of
/// `docs/stability`).
pub const DRIFT_LIMIT: f64 = 1e-3;

/// A change of the moduli solver default is recommended only when it saves at least this
/// factor in time (the solves take tens of milliseconds, timed on a shared machine) ...
pub const SIGNIFICANT_SAVING: f64 = 1.5;

/// ... and at least this fraction of the MD cost of the state it is computed on.
pub const MIN_SHARE: f64 = 0.01;

/// "1 MPa", "100 kPa".
pub fn pressure_name(p: f64) -> String {
    if p >= 1e6 {
        format!("{} MPa", p / 1e6)
    } else {
        format!("{} kPa", p / 1e3)
    }
}

/// A knob value for labels: powers of ten as `1e-4`, others as decimals.
pub fn fmt_value(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    let e = v.log10();
    if v < 1e-2 || ((e - e.round()).abs() < 1e-9 && e > 1.0) {
        format!("{v:.0e}")
    } else {
        format!("{v}")
    }
}

fn e3(x: f64) -> String {
    if x.is_nan() {
        "—".into()
    } else if x == 0.0 {
        "0".into()
    } else if x.is_infinite() {
        "∞".into()
    } else {
        format!("{x:.2e}")
    }
}

/// The cycle caps of the code now, beside the one cap `run` of the run (the run's `MdParams`
/// default) when they differ: the report is redrawn by newer code than the run's.
fn cycle_caps_now(run: f64) -> String {
    let c = granpack_protocol::CycleParams::default();
    if c.max_inertia == run && c.unloading_max_inertia == run {
        fmt_value(run)
    } else {
        format!(
            "loading {}, unloading {} (`CycleParams::max_inertia`, `unloading_max_inertia`; {} on \
             both branches at the time of the run)",
            fmt_value(c.max_inertia),
            fmt_value(c.unloading_max_inertia),
            fmt_value(run)
        )
    }
}

/// Name of the hand-written analysis beside the report, linked when it exists.
pub const ANALYSIS: &str = "ANALYSIS.md";

/// Write the charts, `points.csv` and `SPEED-ACCURACY.md` into `out` (which must exist).
/// `redrawn`: the command line when the report is redrawn from a previous `results.json`.
pub fn write_all(out: &Path, raw: &Raw, an: &Analysis, redrawn: Option<&str>) -> Result<()> {
    write_charts(out, raw, an)?;
    write_csv(&out.join("points.csv"), &an.points)?;
    let mut md = report(raw, an)?;
    if out.join(ANALYSIS).exists() {
        md.push_str(&format!(
            "---\n\nThis file is written by the xtask alone (regenerate it with `--from-results`). \
             What was concluded from it by hand, and the separate rate-control sweep, are in \
             [{ANALYSIS}]({ANALYSIS}).\n\n"
        ));
    }
    if let Some(cmd) = redrawn {
        md.push_str(&format!(
            "---\n\nCharts, `points.csv` and this report were redrawn without simulating by \
             `cargo xtask {cmd}` from the `results.json` of the run named at the top.\n"
        ));
    }
    granpack_io::write_atomic(&out.join("SPEED-ACCURACY.md"), md.as_bytes())?;
    Ok(())
}

fn report(raw: &Raw, an: &Analysis) -> Result<String> {
    let m = &raw.meta;
    let d = &m.md_defaults;
    let mut md = String::new();
    let top = pressure_name(m.p_top);
    writeln!(
        md,
        "# Speed against accuracy (docs/physics.md §9, issue 6)\n"
    )?;
    if m.quick {
        writeln!(
            md,
            "> **Quick mode** (`--quick`): tiny N, two values per knob, assembly cap {:.0e}, to \
             exercise the code. The numbers below are no basis for any default.\n",
            QUICK_CAP
        )?;
    }
    writeln!(
        md,
        "Produced by `cargo xtask {}` (release build) on {}: {} cores, {} worker threads; load \
         average (1, 5, 15 min) {} at the start and {} at the end. Other jobs shared the machine, \
         so wall times are inflated: every cost below is the **CPU time of the thread that ran \
         the job** (MD runs are serial inside, independent runs share a rayon pool) or MD steps. \
         Total: {:.0} s wall, {:.0} s CPU (≈ {:.1} min on {} free cores).\n",
        m.command,
        m.machine,
        m.cores,
        m.threads,
        m.load_before.clone().unwrap_or_else(|| "?".into()),
        m.load_after.clone().unwrap_or_else(|| "?".into()),
        m.wall,
        m.cpu,
        m.cpu / 60.0 / m.cores as f64,
        m.cores
    )?;
    writeln!(
        md,
        "Every number is measured by that run; the raw data are in `results.json`, one row per \
         point and quantity in `points.csv`. `cargo xtask speed-accuracy --from-results \
         results.json --out DIR` redraws this report without simulating.\n"
    )?;
    let base = raw
        .samples
        .iter()
        .find(|s| s.grains == m.grains && s.seed == m.seed);
    let dseg = raw
        .segments
        .iter()
        .find(|s| s.key == SegKey::defaults_of(d) && s.seed == m.seed)
        .and_then(|s| s.result.as_ref().ok());
    if let (Some(b), Some(s)) = (base, dseg) {
        writeln!(
            md,
            "**Scenes.** Base state: protocol A assembled to 10 kPa with the code's defaults, \
             N = {}, seed {} (Φ = {:.4}, z* = {:.3}, f0 = {:.3}, B = {:.4e} Pa, G = {:.4e} Pa; \
             {:.1} CPU s). The MD knobs take it through a cycle segment 10 kPa → {top} → 10 kPa \
             in steps of √10 (the cycle's own schedule, one equilibrium per pressure, μ = 0.3), \
             one knob changed at a time; Φ, z*, B, G (stiffness matrix, direct solve) at {top} \
             and back at 10 kPa are compared with the sweep's tightest value, the reference. \
             Force-carrying contacts (z*, moduli) are always counted with the default threshold \
             10⁻⁴ a² P, whatever tolerance the run used. With the defaults the segment costs {} \
             MD steps, {:.1} CPU s.\n",
            m.grains,
            m.seed,
            b.q.phi,
            b.q.z_star,
            b.q.f0,
            b.q.bulk,
            b.q.shear,
            b.total().seconds(),
            s.cost.steps,
            s.cost.seconds()
        )?;
    }

    // Targets.
    writeln!(md, "## Accuracy targets\n")?;
    writeln!(
        md,
        "A numerical error well below the sample-to-sample spread is invisible in an ensemble. \
         The target of each quantity is **half its relative r.m.s. over seeds**, measured on the \
         same scene with the default settings: for the MD knobs, the default segment run from \
         the base states of {} seeds at N = {}; for the assembly cap and the moduli at 10 kPa, \
         the A states of the N sweep. The spread goes as N^(−1/2), so for the paper's N = 4000 \
         the targets are √(N/4000) times smaller: each knob gets both verdicts. z* counts \
         contacts, so its target is at least one contact, 2/(N z*) relative (the resolution of \
         the measurement). With k seeds the r.m.s. itself is uncertain by about 1/√(2k).\n",
        an.segment_seeds, m.grains
    )?;
    writeln!(
        md,
        "| quantity (default segment, N = {}) | mean | r.m.s. | relative r.m.s. | target (N = {}) | target (N = 4000) |\n|---|---|---|---|---|---|",
        m.grains, m.grains
    )?;
    // The targets as the analysis applies them (with the z* resolution floor), read from the
    // default point of the I_max sweep.
    let default_pt = by(an, "I_max").into_iter().find(|p| p.default);
    for (i, s) in an.segment_spread.iter().enumerate() {
        let entry = default_pt.and_then(|p| p.errors.get(i));
        writeln!(
            md,
            "| {} @{} | {:.5e} | {:.2e} | {} | {} | {} |",
            JUDGED[i % 4],
            if i < 4 { top.as_str() } else { "10 kPa back" },
            s.mean,
            s.rms,
            e3(s.rms / s.mean),
            entry.map(|e| e3(e.target)).unwrap_or_else(|| "—".into()),
            entry
                .map(|e| e3(e.target_4000))
                .unwrap_or_else(|| "—".into()),
        )?;
    }
    writeln!(md)?;

    let mut summary: Vec<(String, String, Verdict)> = Vec::new();
    let seg_cols: Vec<String> = (0..8)
        .map(|i| {
            format!(
                "{}@{}",
                JUDGED[i % 4],
                if i < 4 { top.as_str() } else { "10 kPa back" }
            )
        })
        .collect();

    // I_max.
    writeln!(
        md,
        "## Quasi-static cap I_max of the cycle (`MdParams::max_inertia`)\n\n![I_max](inertia.svg)\n\n\
         Relative errors against the reference:\n"
    )?;
    let pts = by(an, "I_max");
    knob_table(&mut md, &pts, &seg_cols)?;
    let partials = [
        (top.as_str(), "at the top of the segment (loading)"),
        ("10 kPa back", "back at 10 kPa (unloading)"),
    ];
    let current = cycle_caps_now(d.max_inertia);
    let v = verdict(&mut md, &pts, &|_| true, &current, &partials)?;
    summary.push((
        "cycle cap `MdParams::max_inertia` (the cycle sets it from `CycleParams`)".into(),
        current,
        v,
    ));
    writeln!(md)?;

    // Rate control of the cycle.
    if !raw.plan.rate_band.is_empty() {
        writeln!(
            md,
            "## Rate control of the cycle (`CycleParams::rate_cap`, `MdParams::rate_cap`)\n\n\
             ![rate cap](rate-cap.svg)\n\n\
             The segment with the cycle's split caps (I_max = {} loading, {} unloading), the cap \
             fixed or raised in proportion to the stress error beyond a band \
             (`RateCap::Proportional`, far inertia {}), against the I_max reference (a fixed cap \
             {} on both branches). Relative errors:\n",
            fmt_value(granpack_protocol::LOADING_MAX_INERTIA),
            fmt_value(granpack_protocol::UNLOADING_MAX_INERTIA),
            fmt_value(raw.plan.rate_far),
            fmt_value(
                raw.plan
                    .inertia
                    .iter()
                    .copied()
                    .fold(f64::INFINITY, f64::min)
            ),
        )?;
        let pts = by(an, "rate_cap");
        knob_table(&mut md, &pts, &seg_cols)?;
        let partials = [
            (top.as_str(), "at the top of the segment (loading)"),
            ("10 kPa back", "back at 10 kPa (unloading)"),
        ];
        let current = match granpack_protocol::CycleParams::default().rate_cap {
            granpack_md::RateCap::Fixed => "fixed".to_string(),
            granpack_md::RateCap::Proportional { band, .. } => format!("band {}", fmt_value(band)),
        };
        let v = verdict(&mut md, &pts, &|_| true, &current, &partials)?;
        summary.push((
            "cycle rate control `CycleParams::rate_cap`".into(),
            current,
            v,
        ));
        writeln!(md)?;
    }

    // Assembly cap.
    writeln!(
        md,
        "## Assembly cap (`AssemblyParams::assembly_inertia`)\n\n![assembly](assembly.svg)\n\n\
         Protocol A from the same ED gas (N = {}, seed {}) compressed with each cap; Φ, z*, B, G \
         of the 10 kPa A state (frictionless rattler rule) against the smallest cap:\n",
        m.cap_grains, m.seed
    )?;
    let pts = by(an, "assembly_cap");
    let cols: Vec<String> = JUDGED.iter().map(|q| format!("{q}@10 kPa (A)")).collect();
    knob_table(&mut md, &pts, &cols)?;
    let v = verdict(
        &mut md,
        &pts,
        &|_| true,
        &fmt_value(m.assembly_inertia_default),
        &[],
    )?;
    summary.push((
        "assembly cap `AssemblyParams::assembly_inertia`".into(),
        fmt_value(m.assembly_inertia_default),
        v,
    ));
    writeln!(md)?;

    // c_dt.
    writeln!(
        md,
        "## Time-step factor c_Δt (`MdParams::time_step_factor`)\n\n![c_dt](time-step.svg)\n"
    )?;
    let pts = by(an, "c_dt");
    knob_table(&mut md, &pts, &seg_cols)?;
    writeln!(
        md,
        "\nEnergy drift without damping: the base configuration in a fixed cell, ζ = 0, μ = 0 \
         (nothing but the integrator changes the energy), random velocities with a kinetic \
         energy equal to the elastic energy (contacts open and close), for {} √(m_min/K_N,max):\n",
        DRIFT_DURATION
    )?;
    writeln!(
        md,
        "| c_Δt | steps | CPU s | max abs(E − E0)/E0 | stop |\n|---|---|---|---|---|"
    )?;
    for dr in &raw.drift {
        writeln!(
            md,
            "| {} | {} | {:.2} | {} | {} |",
            dr.c,
            dr.cost.steps,
            dr.cost.seconds(),
            e3(dr.drift),
            dr.stop
        )?;
    }
    if raw.drift.len() >= 2 {
        let (a, b) = (&raw.drift[0], &raw.drift[raw.drift.len() - 1]);
        writeln!(
            md,
            "\nThe drift grows as c_Δt^{:.2} between {} and {} (Verlet's global error is O(Δt²); \
             contacts that open and close within a step lower the order).",
            (b.drift / a.drift).ln() / (b.c / a.c).ln(),
            a.c,
            b.c
        )?;
    }
    let drift_ok = |p: &KnobPoint| {
        raw.drift
            .iter()
            .find(|dr| (dr.c - p.value).abs() < 1e-12)
            .is_none_or(|dr| dr.stop == "steps_done" && dr.drift < DRIFT_LIMIT)
    };
    writeln!(
        md,
        "\nA value qualifies when its segment errors are within the targets **and** its undamped \
         drift is below {DRIFT_LIMIT:.0e} (the energy criterion of `docs/stability`)."
    )?;
    let v = verdict(
        &mut md,
        &pts,
        &drift_ok,
        &fmt_value(d.time_step_factor),
        &[],
    )?;
    let any_ok = recommend(&pts, &|p| p.max_ratio_4000, 1.0, &|_| true);
    if let Some(p) = any_ok {
        writeln!(
            md,
            "Without the drift criterion, the cheapest value within the N = 4000 targets of the \
             segment would be **{}**.",
            p.label
        )?;
    }
    summary.push((
        "`MdParams::time_step_factor`".into(),
        fmt_value(d.time_step_factor),
        v,
    ));
    writeln!(md)?;

    // Tolerances.
    writeln!(
        md,
        "## Equilibrium tolerances (`MdParams::tolerances`)\n\n![tolerances](tolerances.svg)\n\n\
         Value t: force, torque and stress tolerances t (defaults {}, {}, {}), kinetic scaled \
         as t² (default {}).\n",
        e3(d.tolerances.force),
        e3(d.tolerances.torque),
        e3(d.tolerances.stress),
        e3(d.tolerances.kinetic)
    )?;
    let pts = by(an, "tolerance");
    knob_table(&mut md, &pts, &seg_cols)?;
    writeln!(
        md,
        "\nNote: `measure` and `options_for` take the force-carrying threshold from \
         `tolerances.force` (docs/physics.md §7: the force tolerance of the equilibrium criterion), so a \
         looser default tolerance would also change the definition of z*, f0 and the moduli's \
         network unless the two are decoupled; this sweep keeps the threshold at its default."
    )?;
    let v = verdict(
        &mut md,
        &pts,
        &|_| true,
        &fmt_value(d.tolerances.force),
        &partials,
    )?;
    summary.push((
        "`EquilibriumTolerances` (force = torque = stress; kinetic = t²)".into(),
        fmt_value(d.tolerances.force),
        v,
    ));
    writeln!(md)?;

    // Moduli.
    writeln!(
        md,
        "## Moduli: direct against conjugate gradient, with and without geometric terms\n\n\
         ![moduli](moduli.svg)\n\n\
         Reference: the direct solve **with** geometric (prestress) terms, the most complete \
         linear response; \"solver only\" compares with the direct solve of the same model. \
         Times are the best of {} repeats, run one at a time after the MD jobs. A change of the \
         solver default is recommended only for a saving of at least {SIGNIFICANT_SAVING}× (the \
         solves take milliseconds on a shared machine) that is also at least {:.0} % of the MD \
         cost of the state.\n",
        raw.plan.repeats,
        100.0 * MIN_SHARE
    )?;
    let mut solver_verdicts = Vec::new();
    for (k, (scene, _, _)) in raw.moduli_scenes.iter().enumerate() {
        writeln!(md, "### {scene}\n")?;
        writeln!(
            md,
            "| solver | wall s | CG iterations | B vs ref | G vs ref | B solver only | G solver only | max err/target | Pareto | note |\n|---|---|---|---|---|---|---|---|---|---|"
        )?;
        let pts = by(an, &format!("moduli: {scene}"));
        for p in &pts {
            let get = |q: &str| {
                p.errors
                    .iter()
                    .find(|e| e.quantity == q)
                    .map(|e| e3(e.error))
                    .unwrap_or_else(|| "—".into())
            };
            writeln!(
                md,
                "| {} | {:.4} | {} | {} | {} | {} | {} | {} | {} | {} |",
                p.label,
                p.cost.wall,
                p.iterations
                    .map(|i| i.to_string())
                    .unwrap_or_else(|| "—".into()),
                get("B"),
                get("G"),
                get("B solver only"),
                get("G solver only"),
                e3(p.max_ratio),
                if p.pareto { "yes" } else { "" },
                note(p)
            )?;
        }
        let current = pts.iter().find(|p| p.default).copied();
        if let Some(c) = current {
            writeln!(
                md,
                "\nEffect of the geometric terms on B, G (direct without them, against with): {}. \
                 The default direct solve takes {:.3} s, {:.2} % of the {:.1} CPU s of MD that made \
                 the state.",
                e3(c.max_error),
                c.cost.wall,
                100.0 * c.cost.wall / raw.moduli_state_cost.get(k).copied().unwrap_or(f64::NAN),
                raw.moduli_state_cost.get(k).copied().unwrap_or(f64::NAN)
            )?;
        }
        // A change must save a factor SIGNIFICANT_SAVING on the solve *and* at least
        // MIN_SHARE of the MD cost of the state; otherwise the default stays.
        let state_cost = raw.moduli_state_cost.get(k).copied().unwrap_or(f64::NAN);
        let significant = |p: &KnobPoint| {
            p.default
                || current.is_none_or(|c| {
                    select_cost(c) >= SIGNIFICANT_SAVING * select_cost(p)
                        && select_cost(c) - select_cost(p) >= MIN_SHARE * state_cost
                })
        };
        let v = verdict(
            &mut md,
            &pts,
            &significant,
            "direct (Auto ordering), no geometric terms",
            &[],
        )?;
        solver_verdicts.push(v);
        writeln!(md)?;
    }
    let join = |f: &dyn Fn(&Verdict) -> Option<String>| {
        Some(
            solver_verdicts
                .iter()
                .map(|v| f(v).unwrap_or_else(|| "—".into()))
                .collect::<Vec<_>>()
                .join(" / "),
        )
    };
    let moduli_summary = Verdict {
        strict: join(&|v| v.strict.clone()),
        marginal: join(&|v| v.marginal.clone()),
        at_4000: join(&|v| v.at_4000.clone()),
        resolved: solver_verdicts.iter().all(|v| v.resolved),
        notes: Vec::new(),
    };
    summary.push((
        "moduli `Solver`, `geometric_terms` (per scene)".into(),
        "direct, off".into(),
        moduli_summary,
    ));

    // N.
    writeln!(
        md,
        "## System size N: finite-size spread against cost\n\n![N](grains.svg)\n\n\
         Protocol A at 10 kPa, seeds {}…{} for each N:\n",
        m.seed,
        m.seed + m.seeds - 1
    )?;
    writeln!(
        md,
        "| N | samples | CPU s / sample | steps / sample | Φ | z* | f0 | B (Pa) | G (Pa) | rel. rms Φ, z*, B, G |\n|---|---|---|---|---|---|---|---|---|---|"
    )?;
    for s in &an.sizes {
        writeln!(
            md,
            "| {} | {} | {:.1} | {:.0} | {:.4} ± {:.4} | {:.3} ± {:.3} | {:.3} | {:.3e} ± {:.1e} | {:.3e} ± {:.1e} | {} |",
            s.grains,
            s.samples,
            s.cpu,
            s.steps,
            s.q[0].mean,
            s.q[0].rms,
            s.q[1].mean,
            s.q[1].rms,
            s.f0,
            s.q[2].mean,
            s.q[2].rms,
            s.q[3].mean,
            s.q[3].rms,
            (0..4)
                .map(|k| e3(s.q[k].rms / s.q[k].mean))
                .collect::<Vec<_>>()
                .join(", ")
        )?;
    }
    if let [a, .., b] = an.sizes.as_slice() {
        let expo = (b.cpu / a.cpu).ln() / (b.grains as f64 / a.grains as f64).ln();
        writeln!(
            md,
            "\nCost per sample grows as N^{expo:.2} between N = {} and {} (measured); by that \
             power law a sample at N = 4000 would cost ≈ {:.0} CPU s (extrapolated, not \
             measured). With {} seeds per N the r.m.s. values are themselves uncertain by \
             ≈ 1/√(2·{}) ≈ {:.0} %.",
            a.grains,
            b.grains,
            b.cpu * (4000.0 / b.grains as f64).powf(expo),
            m.seeds,
            m.seeds,
            100.0 / (2.0 * m.seeds as f64).sqrt()
        )?;
    }
    writeln!(md)?;

    // With / without.
    writeln!(md, "## Model no more than a scene needs\n")?;
    writeln!(
        md,
        "Each row: the same scene with the saving (the code's default) and without it, run back \
         to back on one thread; the ratio is CPU without / CPU with.\n"
    )?;
    writeln!(
        md,
        "| saving | scene | with: CPU s (steps) | without: CPU s (steps) | ratio | results with / without (relative difference) |\n|---|---|---|---|---|---|"
    )?;
    for w in &raw.with_without {
        let res: Vec<String> = w
            .results
            .iter()
            .map(|(n, a, b)| {
                let rel = if a == b { 0.0 } else { b / a - 1.0 };
                if a.abs() > 1e3 {
                    format!("{n}: {a:.5e} / {b:.5e} ({rel:+.1e})")
                } else {
                    format!("{n}: {a:.5} / {b:.5} ({rel:+.1e})")
                }
            })
            .collect();
        writeln!(
            md,
            "| {} | {} | {:.2} ({}) | {:.2} ({}) | **{:.2}×** | {} |",
            w.what,
            w.scene,
            w.with.seconds(),
            w.with.steps,
            w.without.seconds(),
            w.without.steps,
            w.without.seconds() / w.with.seconds(),
            res.join("; ")
        )?;
    }
    for e in &raw.with_without_failed {
        writeln!(md, "\nA row failed: {e}")?;
    }
    writeln!(
        md,
        "\nΔt at 10 kPa (adaptive rule) {} s; Δt of the rule at the 100 MPa target (the fixed Δt \
         of the adaptive-Δt row) {} s: ratio {:.2}.\n",
        e3(raw.dt_low),
        e3(raw.dt_cycle_max),
        raw.dt_low / raw.dt_cycle_max
    )?;
    if let Some(s) = an.sizes.iter().find(|s| s.grains == m.grains) {
        writeln!(
            md,
            "For scale: the seed-to-seed r.m.s. at N = {} (A, 10 kPa) is {:.1e} in Φ and {:.1e} \
             in z*.\n",
            m.grains, s.q[0].rms, s.q[1].rms
        )?;
    }

    // Summary.
    writeln!(md, "## Recommended defaults against the code's\n")?;
    writeln!(
        md,
        "Each entry: the cheapest value of the sweep that meets the rule of its section.\n"
    )?;
    writeln!(
        md,
        "| knob | current default | within the targets at N = {} | within the targets' uncertainty | within the targets at N = 4000 | judged at one place only (N = {} / 4000 targets) |\n|---|---|---|---|---|---|",
        m.grains, m.grains
    )?;
    let cell = |v: &Verdict, x: &Option<String>| {
        if !v.resolved {
            "not resolved (re-draws the sample)".to_string()
        } else {
            x.clone().unwrap_or_else(|| "none qualifies".into())
        }
    };
    for (k, cur, v) in &summary {
        writeln!(
            md,
            "| {k} | {cur} | {} | {} | {} | {} |",
            cell(v, &v.strict),
            cell(v, &v.marginal),
            cell(v, &v.at_4000),
            if v.notes.is_empty() {
                "—".to_string()
            } else {
                v.notes.join("; ")
            }
        )?;
    }
    writeln!(md)?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_and_pressures_are_named_as_the_report_writes_them() {
        assert_eq!(fmt_value(1e-4), "1e-4");
        assert_eq!(fmt_value(0.05), "0.05");
        assert_eq!(fmt_value(100.0), "1e2");
        assert_eq!(fmt_value(3.0), "3");
        assert_eq!(fmt_value(f64::INFINITY), "—");
        assert_eq!(pressure_name(1e6), "1 MPa");
        assert_eq!(pressure_name(1e5), "100 kPa");
        assert_eq!(e3(f64::NAN), "—");
        assert_eq!(e3(0.0), "0");
        assert_eq!(e3(f64::INFINITY), "∞");
        assert_eq!(e3(1.234e-3), "1.23e-3");
    }
}
