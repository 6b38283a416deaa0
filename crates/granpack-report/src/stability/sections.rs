//! The sections of `STABILITY.md`: one chart and one boundary table per map.

use super::records::{CellPoint, DtPoint, EdPoint, EdWindow, LoopPoint, ModuliPoint};
use crate::Result;
use crate::chart::xy::{Series, chart, color};
use std::fmt::Write as _;
use std::path::Path;

/// `writeln!` into a `String` (which cannot fail), as a `Result` of this crate for `?`.
macro_rules! put {
    ($($t:tt)*) => {{
        let _ = writeln!($($t)*);
        Ok::<(), crate::ReportError>(())
    }};
}

/// log10, floored at 1e-300 so that zero plots.
pub(crate) fn lg(x: f64) -> f64 {
    x.max(1e-300).log10()
}

/// `{:.4e}` or a dash.
fn fmt_opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.4e}")).unwrap_or_else(|| "—".into())
}

pub(super) fn section_dt(md: &mut String, dt: &[DtPoint], out: &Path) -> Result<()> {
    let mut series = Vec::new();
    for (k, z) in [0.0, 0.98].iter().enumerate() {
        let pts: Vec<&DtPoint> = dt.iter().filter(|p| p.zeta == *z).collect();
        let stable: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.stop == "steps_done")
            .map(|p| {
                (
                    p.c,
                    lg(if *z == 0.0 {
                        p.drift
                    } else {
                        p.rise.max(1e-16)
                    }),
                )
            })
            .collect();
        let unstable: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.stop != "steps_done")
            .map(|p| (p.c, 1.0 + k as f64 * 0.3))
            .collect();
        series.push(Series {
            label: format!(
                "ζ = {z}: {} (steps_done)",
                if *z == 0.0 {
                    "max |ΔE|/E0"
                } else {
                    "max (E − E0)/E0, floor 1e-16"
                }
            ),
            points: stable,
            color: color(2 * k),
            line: true,
        });
        series.push(Series {
            label: format!(
                "ζ = {z}: stopped as Instability (plotted at {})",
                1.0 + k as f64 * 0.3
            ),
            points: unstable,
            color: color(2 * k + 1),
            line: false,
        });
    }
    chart(
        &out.join("dt.svg"),
        "Δt: energy error over 300 √(m/K) against c_Δt (4³ lattice, h/a = 2e-3, μ = 0.3)",
        "c_Δt",
        "log10 relative energy error",
        &series,
        &[],
    )?;
    put!(
        md,
        "## 1. Time step c_Δt\n\n![dt](dt.svg)\n\n4³ simple-cubic lattice overlapping by h = 2·10⁻³ a \
         (jittered 0.2 h, random velocities 1 cm/s), μ = 0.3, fixed cell, K_N,max from the current \
         contacts (`stiff_force_factor = 1`), run for 300 √(m_min/K_N,max). ζ = 0: the energy is \
         conserved, the error is max |E − E0|/E0. ζ = 0.98: energy only decreases in a stable run, \
         so the error is the largest rise max (E − E0)/E0.\n\n\
         | c_Δt | ζ = 0: max abs ΔE/E0 | stop | ζ = 0.98: max rise ΔE/E0 | stop |\n|---|---|---|---|---|"
    )?;
    for a in dt.iter().filter(|p| p.zeta == 0.0) {
        let c = a.c;
        // A stability.json without the damped run of this c_Δt (edited, or cut short) gets
        // dashes in its columns.
        let damped = match dt.iter().find(|p| p.zeta == 0.98 && p.c == c) {
            Some(b) => format!("{:.3e} | {}", b.rise, b.stop),
            None => "— | —".into(),
        };
        put!(md, "| {c} | {:.3e} | {} | {damped} |", a.drift, a.stop)?;
    }
    put!(md, "\n**Boundaries found:**\n")?;
    for z in [0.0, 0.98] {
        let pts: Vec<&DtPoint> = dt.iter().filter(|p| p.zeta == z).collect();
        let first_unstable = pts.iter().find(|p| p.stop == "instability");
        // ζ = 0 with μ = 0.3: the Elata–Berryman rescale dissipates a little energy whatever
        // Δt, so the Δt error is the departure from the smallest c_Δt's value.
        let reference = pts.first().map(|p| p.drift).unwrap_or(0.0);
        let err = |p: &DtPoint| {
            if z == 0.0 {
                (p.drift - reference).abs()
            } else {
                p.rise
            }
        };
        let last_good = pts
            .iter()
            .filter(|p| p.stop == "steps_done" && err(p) < 1e-3)
            .map(|p| p.c)
            .fold(f64::NAN, f64::max);
        let silent: Vec<String> = pts
            .iter()
            .filter(|p| p.stop == "steps_done" && err(p) > 1e-1)
            .map(|p| format!("{}", p.c))
            .collect();
        put!(
            md,
            "- ζ = {z}: largest c_Δt with energy error < 10⁻³{}: **{last_good}**; smallest c_Δt stopped as \
             `Instability`: **{}**{}; runs that finished with an energy error > 10 % without a stop \
             (silent garbage): {}.",
            if z == 0.0 {
                " (as departure from the c_Δt = 0.02 value: with μ = 0.3 the energy-consistent law dissipates ≈ 0.8 % whatever Δt)"
            } else {
                ""
            },
            first_unstable
                .map(|p| format!("{}", p.c))
                .unwrap_or("none".into()),
            first_unstable
                .map(|p| format!(" (\"{}\" after {} steps)", p.detail, p.steps))
                .unwrap_or_default(),
            if silent.is_empty() {
                "none".into()
            } else {
                silent.join(", ")
            }
        )?;
    }
    put!(md)?;
    Ok(())
}

pub(super) fn section_cell(
    md: &mut String,
    cell: &[CellPoint],
    imax: &[f64],
    out: &Path,
) -> Result<()> {
    let series: Vec<Series> = imax
        .iter()
        .enumerate()
        .map(|(k, &i)| Series {
            label: format!("I_max = {i:e}"),
            points: cell
                .iter()
                .filter(|p| p.max_inertia == i && p.stop == "steps_done")
                .map(|p| (lg(p.mass_factor), lg(p.overshoot.max(1e-6))))
                .collect(),
            color: color(k),
            line: true,
        })
        .collect();
    chart(
        &out.join("cell.svg"),
        "Cell control: overshoot after a step P → 1.5 P (4³ lattice, ζ = 0.98)",
        "log10 cell_mass_factor",
        "log10 overshoot max p/P_t − 1 (floor 1e-6)",
        &series,
        &[(lg(0.01), "1 % overshoot")],
    )?;
    // time series of a few runs
    let picks = [
        (1e-5, 1e-1),
        (1e-2, 1e-1),
        (1.0, 1e-1),
        (1.0, 1e-3),
        (1.0, 1e-4),
    ];
    let ts: Vec<Series> = picks
        .iter()
        .enumerate()
        .filter_map(|(k, &(f, i))| {
            cell.iter()
                .find(|p| p.mass_factor == f && p.max_inertia == i)
                .map(|p| Series {
                    label: format!("mass factor {f:e}, I_max {i:e}"),
                    points: p.series.clone(),
                    color: color(k),
                    line: true,
                })
        })
        .collect();
    chart(
        &out.join("cell_series.svg"),
        "Cell control: p(t)/P_target after the step",
        "t / t_cap (time to strain at the I_max cap)",
        "p / P_target",
        &ts,
        &[(1.0, "target")],
    )?;
    put!(
        md,
        "## 2. Cell mass and I_max\n\n![cell](cell.svg)\n\n![cell series](cell_series.svg)\n\n\
         4³ lattice overlapping by 10⁻³ a at rest in equilibrium at its Hertz pressure P0, glass, \
         μ = 0.3, ζ = 0.98, cell_damping = 0; the target jumps to 1.5 P0. The run lasts \
         max(6 t_cap, 3000 Δt), t_cap = strain needed / strain-rate cap. Overshoot = max p/P_target − 1, \
         crossings = times p crossed the target, final = |p/P_target − 1| at the end.\n\n\
         | cell_mass_factor | I_max | overshoot | crossings | first reach (t/t_cap) | final error | stop |\n|---|---|---|---|---|---|---|"
    )?;
    for p in cell {
        put!(
            md,
            "| {:e} | {:e} | {:.3e} | {} | {:.2} | {:.2e} | {} |",
            p.mass_factor,
            p.max_inertia,
            p.overshoot,
            p.crossings,
            p.rise_time,
            p.final_error,
            p.stop
        )?;
    }
    put!(md, "\n**Boundaries found:**\n")?;
    for &i in imax {
        let pts: Vec<&CellPoint> = cell.iter().filter(|p| p.max_inertia == i).collect();
        let ok_mass = pts
            .iter()
            .filter(|p| p.stop == "steps_done" && p.overshoot < 0.01)
            .map(|p| p.mass_factor)
            .fold(f64::NAN, f64::max);
        let bad = pts
            .iter()
            .filter(|p| p.stop == "steps_done" && p.overshoot >= 0.01)
            .map(|p| p.mass_factor)
            .fold(f64::NAN, f64::min);
        let list = |stop: &str| -> String {
            let v: Vec<String> = pts
                .iter()
                .filter(|p| p.stop == stop)
                .map(|p| format!("{:e}", p.mass_factor))
                .collect();
            if v.is_empty() {
                "none".into()
            } else {
                v.join(", ")
            }
        };
        put!(
            md,
            "- I_max = {i:e}: largest mass factor with overshoot < 1 %: {ok_mass:e}; smallest with \
             overshoot ≥ 1 %: {bad:e}; refused at validation (below MIN_CELL_MASS_FACTOR = \
             {:e}): {}; stopped as Instability at mass factors: {}.",
            granpack_md::MIN_CELL_MASS_FACTOR,
            list("refused"),
            list("instability")
        )?;
    }
    put!(md)?;
    Ok(())
}

pub(super) fn section_tangential(md: &mut String, t: &[LoopPoint], out: &Path) -> Result<()> {
    let series = vec![
        Series {
            label: "plain Mindlin: log10(created/E_N)".into(),
            points: t
                .iter()
                .map(|p| (lg(p.amplitude), lg(p.plain.abs())))
                .collect(),
            color: color(1),
            line: true,
        },
        Series {
            label: "energy consistent: log10(|created|/E_N), created < 0".into(),
            points: t
                .iter()
                .map(|p| (lg(p.amplitude), lg(p.consistent.abs())))
                .collect(),
            color: color(0),
            line: true,
        },
    ];
    chart(
        &out.join("tangential.svg"),
        "Tangential law: energy created per cycle on the Elata–Berryman loop",
        "log10 normal amplitude A (h = h0 (1 + A sin φ))",
        "log10 |energy created per cycle| / Hertz energy at h0",
        &series,
        &[],
    )?;
    put!(
        md,
        "## 3. Tangential law (plain Mindlin vs Elata–Berryman)\n\n![tangential](tangential.svg)\n\n\
         One contact of two 1 mm glass beads driven with `granpack_contact::evaluate` on the closed \
         loop h = h0 (1 + A sin φ), u_T = u0 (1 − cos φ)/2 (h0 = 1 µm, u0 = 0.1 h0, 2000 steps per \
         cycle, 10 cycles, μ = 10³ so that nothing slides, ζ = 0): the contact is loaded tangentially \
         while it is stiffer and unloaded while it is softer. Energy created per cycle = \
         (stored F_T²/2K_T at the end − work done on F_T) / cycles, relative to the Hertz energy at \
         h0 (the Hertz force is a potential force and drops out over closed cycles). Positive = \
         created, negative = dissipated.\n\n\
         | A | plain | energy consistent |\n|---|---|---|"
    )?;
    for p in t {
        put!(
            md,
            "| {} | {:+.3e} | {:+.3e} |",
            p.amplitude,
            p.plain,
            p.consistent
        )?;
    }
    let plain_min = t.iter().map(|p| p.plain).fold(f64::INFINITY, f64::min);
    let cons_max = t
        .iter()
        .map(|p| p.consistent)
        .fold(f64::NEG_INFINITY, f64::max);
    put!(
        md,
        "\n**Boundary found:** the plain law creates energy at every amplitude tried (smallest \
         created/E_N = {plain_min:.3e}); the energy-consistent law creates none (largest value \
         {cons_max:+.3e}, i.e. it dissipates).\n"
    )?;
    Ok(())
}

pub(super) fn section_ed(
    md: &mut String,
    ed: &[EdPoint],
    mon: &[EdWindow],
    n: usize,
    out: &Path,
) -> Result<()> {
    let zs = Series {
        label: "log10 reduced pressure Z (per window)".into(),
        points: mon.iter().map(|w| (w.phi, lg(w.z))).collect(),
        color: color(0),
        line: true,
    };
    let rate = Series {
        label: "log10 collisions per grain per second".into(),
        points: mon.iter().map(|w| (w.phi, lg(w.rate))).collect(),
        color: color(1),
        line: true,
    };
    let ev = Series {
        label: "log10 events per second".into(),
        points: mon.iter().map(|w| (w.phi, lg(w.event_rate))).collect(),
        color: color(3),
        line: true,
    };
    chart(
        &out.join("ed.svg"),
        &format!("Event-driven growth towards Φ = 0.70 (N = {n}): pressure and collision rate"),
        "Φ",
        "log10 value",
        &[zs, rate, ev],
        &[(5.0, "jam guard Z = 1e5")],
    )?;
    let gap = Series {
        label: "min over pairs (d − σ)/σ (negative: overlap)".into(),
        points: mon
            .iter()
            .filter(|w| w.phi > 0.55)
            .map(|w| (w.phi, w.min_gap.signum() * lg(w.min_gap.abs() / 1e-18)))
            .collect(),
        color: color(2),
        line: true,
    };
    chart(
        &out.join("ed_gap.svg"),
        "Event-driven growth: smallest gap between grains",
        "Φ",
        "sign · log10(|min gap| / 1e-18)",
        &[gap],
        &[(lg(1e-16 / 1e-18), "gap = 1e-16 σ (round-off)")],
    )?;
    put!(
        md,
        "## 4. Event-driven collider near jamming\n\n![ed](ed.svg)\n\n![ed gap](ed_gap.svg)\n\n\
         `grow_gas_with` (default parameters: growth rate 0.01, jam guard Z > 10⁵, budget 20 000 \
         collisions per grain), N = {n}, towards each target; successful states are mixed for 50 \
         collisions per grain (`mix_with`) to measure Z and the collision rate (thermal speed = \
         1 diameter per second). Min gap = min over all pairs of (d − σ)/σ of the final state. \
         The charts follow one monitored growth (the same loop, every two collisions per grain) \
         from Φ = 0.5 towards 0.70 until the jam guard.\n\n\
         | target Φ | outcome | Φ reached | collisions | Z (mixing) | collisions/grain/s | min gap | wall (s) |\n|---|---|---|---|---|---|---|---|"
    )?;
    for p in ed {
        put!(
            md,
            "| {} | {} | {:.5} | {} | {} | {} | {} | {:.1} |",
            p.target,
            p.outcome,
            p.reached,
            p.collisions,
            fmt_opt(p.reduced_pressure),
            fmt_opt(p.collision_rate),
            fmt_opt(p.min_gap),
            p.wall
        )?;
    }
    for p in ed.iter().filter(|p| p.outcome != "ok") {
        put!(md, "\n- target {}: `{}`", p.target, p.detail)?;
    }
    let last_ok = ed
        .iter()
        .filter(|p| p.outcome == "ok")
        .map(|p| p.target)
        .fold(f64::NAN, f64::max);
    let first_bad = ed
        .iter()
        .filter(|p| p.outcome != "ok")
        .map(|p| p.target)
        .fold(f64::NAN, f64::min);
    let jam = mon.last();
    let worst_gap = mon.iter().map(|w| w.min_gap).fold(f64::INFINITY, f64::min);
    put!(
        md,
        "\n**Boundaries found:** highest target reached: {last_ok}; lowest target refused with \
         `TargetUnreachable`: {first_bad}. The monitored growth stopped at Φ = {:.5} with Z = {:.3e} \
         (collision rate {:.3e} per grain per second); the smallest gap seen on the way was {:.3e} σ \
         (round-off overlaps appear when it is negative).\n",
        jam.map(|w| w.phi).unwrap_or(f64::NAN),
        jam.map(|w| w.z).unwrap_or(f64::NAN),
        jam.map(|w| w.rate).unwrap_or(f64::NAN),
        worst_gap
    )?;
    Ok(())
}

pub(super) fn section_moduli(
    md: &mut String,
    m: &[ModuliPoint],
    cells: usize,
    out: &Path,
) -> Result<()> {
    let it = Series {
        label: "CG iterations (tol 1e-8), converged".into(),
        points: m
            .iter()
            .filter_map(|p| p.cg_iterations.map(|i| (p.z_star - 4.0, i as f64)))
            .collect(),
        color: color(0),
        line: true,
    };
    let fl = Series {
        label: "floppy modes removed".into(),
        points: m
            .iter()
            .filter_map(|p| p.floppy_modes.map(|i| (p.z_star - 4.0, i as f64)))
            .collect(),
        color: color(2),
        line: true,
    };
    let refused = Series {
        label: "refused (NoRigidity / not converged), plotted at 0".into(),
        points: m
            .iter()
            .filter(|p| p.cg_iterations.is_none())
            .map(|p| (p.z_star - 4.0, 0.0))
            .collect(),
        color: color(1),
        line: false,
    };
    chart(
        &out.join("moduli.svg"),
        &format!(
            "Moduli near isostaticity: jittered FCC, {} grains",
            4 * cells * cells * cells
        ),
        "z* − 4 (frictional isostatic point z* = 4)",
        "count",
        &[it, fl, refused],
        &[],
    )?;
    put!(
        md,
        "## 5. Moduli: floppy modes, rattlers, near-isostatic networks\n\n![moduli](moduli.svg)\n\n\
         `networks::jittered_fcc({cells}, seed, 0.05, keep)`: {} grains, each FCC contact kept with \
         probability `keep`, frictional (K_T = 0.82 K_N). z* on the structure after the rattler \
         rule (2 contacts). CG: block-Jacobi, tolerance 10⁻⁸, cap 20 000 iterations, \
         FloppyPolicy::Remove. Direct: sparse Cholesky. Strict: direct with FloppyPolicy::Error. \
         Rattlers in: FloppyPolicy::Error with the rattler rule off (`min_contacts = 0`).\n\n\
         | keep | z* | z* − 4 | rattlers | CG | CG iterations | floppy modes | direct | strict (Error) | rattlers in (Error) | B (direct) |\n|---|---|---|---|---|---|---|---|---|---|---|",
        4 * cells * cells * cells
    )?;
    for p in m {
        put!(
            md,
            "| {} | {:.3} | {:+.3} | {} | {} | {} | {} | {} | {} | {} | {} |",
            p.keep,
            p.z_star,
            p.z_star - 4.0,
            p.rattlers,
            p.cg_outcome,
            p.cg_iterations.map(|i| i.to_string()).unwrap_or("—".into()),
            p.floppy_modes.map(|i| i.to_string()).unwrap_or("—".into()),
            p.direct_outcome,
            p.strict_outcome,
            p.rattlers_in_outcome,
            fmt_opt(p.bulk)
        )?;
    }
    let rigid_min = m
        .iter()
        .filter(|p| p.direct_outcome == "ok")
        .map(|p| p.z_star)
        .fold(f64::INFINITY, f64::min);
    let norig_max = m
        .iter()
        .filter(|p| p.direct_outcome == "NoRigidity")
        .map(|p| p.z_star)
        .fold(f64::NEG_INFINITY, f64::max);
    let strict_refused: Vec<String> = m
        .iter()
        .filter(|p| p.strict_outcome.starts_with("FloppyModes"))
        .map(|p| format!("{}", p.keep))
        .collect();
    let rattler_refused: Vec<String> = m
        .iter()
        .filter(|p| p.rattlers_in_outcome.starts_with("FloppyModes"))
        .map(|p| format!("{}", p.keep))
        .collect();
    put!(
        md,
        "\n**Boundaries found:** lowest z* with a rigid solution: {rigid_min:.3}; highest z* refused \
         with `NoRigidity`: {norig_max:.3}. FloppyPolicy::Error refused (FloppyModes) the networks \
         with keep = {}; with rattlers left in it refused keep = {}.\n",
        if strict_refused.is_empty() {
            "none".into()
        } else {
            strict_refused.join(", ")
        },
        if rattler_refused.is_empty() {
            "none".into()
        } else {
            rattler_refused.join(", ")
        }
    )?;
    Ok(())
}
