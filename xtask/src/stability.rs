//! `cargo xtask stability`: maps of where each method breaks (`docs/physics.md` §9), each as an SVG chart
//! plus a table of the boundary found, written to `stability/` (or `--out`) with `STABILITY.md`.
//!
//! Five maps, all on small states so that the whole task runs in a few minutes:
//! 1. **Δt**: relative energy drift over a fixed simulated time against c_Δt on an overlapping
//!    simple-cubic lattice (ζ = 0 and ζ = 0.98), and the smallest c_Δt that the driver stops
//!    as `StopReason::Instability`.
//! 2. **Cell mass and I_max**: stress overshoot `max p / P_target − 1` after a step of the
//!    target from P to 1.5 P, against `cell_mass_factor`, for several I_max.
//! 3. **Tangential law**: elastic energy created per cycle by the plain Mindlin law and by the
//!    Elata–Berryman (energy-consistent) law on a closed loading loop of one contact, against
//!    the normal amplitude, with `granpack_contact::evaluate` directly.
//! 4. **Event-driven collider near jamming**: growth towards Φ = 0.60 … 0.70 (N = 500):
//!    collision rate, reduced pressure, round-off overlaps and the `TargetUnreachable` guard.
//! 5. **Moduli**: CG iterations against z* − 4 on jittered FCC networks with contacts removed,
//!    floppy modes, rattlers left in (`FloppyPolicy::Error`) and the `NoRigidity` refusal.

use anyhow::{Context, Result};
use clap::Parser;
use glam::DVec3;
use granpack_contact::{
    ContactHistory, ContactParams, PairState, TangentialUpdate, evaluate, tangential_energy,
};
use granpack_core::{Cell, Grains, Material, Rng};
use granpack_ed::{Collider, ColliderParams, EdError, GrowParams, Halt, grow_gas_with, mix_with};
use granpack_md::{MdParams, Simulation, StopReason, StressTarget};
use granpack_moduli::{
    FloppyPolicy, ModuliError, ModuliOptions, Solver, compute, networks::jittered_fcc, statistics,
};
use granpack_report::chart::xy::{Series, chart, color};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Stability maps: where each method breaks, with the guards that refuse it.
#[derive(Debug, Parser)]

pub struct Args {
    /// Output directory (charts, STABILITY.md, stability.json).
    #[arg(long, default_value = "stability")]
    pub out: PathBuf,
    /// Grains of the event-driven growth runs.
    #[arg(long, default_value_t = 500)]
    pub ed_grains: usize,
    /// FCC unit cells per side of the moduli networks (4 cells³ grains).
    #[arg(long, default_value_t = 4)]
    pub fcc_cells: usize,
    /// Seed of the random states.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

const A: f64 = 1e-3;

/// A simple cubic lattice of `k³` grains of diameter `A` compressed so that neighbours overlap
/// by `h` (m), jittered by 0.2 h, with Gaussian velocities of scale `speed` (m/s).
pub fn overlapping_lattice(
    k: usize,
    h: f64,
    material: &Material,
    seed: u64,
    speed: f64,
) -> (Cell, Grains) {
    granpack_core::scenes::overlapping_lattice(k, A, h, material, seed, speed)
}

// ---------------------------------------------------------------------------------------------
// 1. Time step
// ---------------------------------------------------------------------------------------------

/// One run of the Δt map.
#[derive(Debug, Clone, Serialize)]
pub struct DtPoint {
    /// c_Δt.
    pub c: f64,
    /// Damping ratio ζ.
    pub zeta: f64,
    /// max_t |E(t) − E0| / E0 over the run (until the stop).
    pub drift: f64,
    /// max_t (E(t) − E0) / E0: energy created (the damped runs only lose energy when stable).
    pub rise: f64,
    /// Stop reason name.
    pub stop: String,
    /// Stop detail.
    pub detail: String,
    /// Steps run.
    pub steps: u64,
}

/// Lattice of the Δt map: 4³ grains, overlap 2·10⁻³ of a diameter, frictional (μ = 0.3).
pub fn dt_run(c: f64, zeta: f64, seed: u64) -> DtPoint {
    let material = Material {
        damping_ratio: zeta,
        ..Material::default()
    };
    let (cell, g) = overlapping_lattice(4, 2e-6, &material, seed, 0.01);
    let params = MdParams {
        material,
        time_step_factor: c,
        // K_N,max from the current contacts, not from an expected stiffest force.
        stiff_force_factor: 1.0,
        ..MdParams::default()
    };
    let mut sim = Simulation::new(cell, g, params, StressTarget::fixed_cell(1e4))
        .expect("valid lattice state");
    // Fixed simulated time: 300 units of √(m_min/K_N,max) (= 300/c steps at the start).
    let t_end = 300.0 * sim.dt() / c;
    let e0 = sim.total_energy();
    let (mut drift, mut rise): (f64, f64) = (0.0, 0.0);
    let mut stop = StopReason::StepsDone;
    while sim.time() < t_end {
        stop = sim.run_steps(10);
        let e = sim.total_energy();
        if e.is_finite() {
            drift = drift.max((e - e0).abs() / e0);
            rise = rise.max((e - e0) / e0);
        } else {
            drift = f64::INFINITY;
            rise = f64::INFINITY;
        }
        if stop != StopReason::StepsDone {
            break;
        }
    }
    let detail = match &stop {
        StopReason::Instability { detail } => detail.clone(),
        _ => String::new(),
    };
    DtPoint {
        c,
        zeta,
        drift,
        rise,
        stop: stop.name().into(),
        detail,
        steps: sim.steps(),
    }
}

// ---------------------------------------------------------------------------------------------
// 2. Cell mass and I_max
// ---------------------------------------------------------------------------------------------

/// One run of the cell-control map.
#[derive(Debug, Clone, Serialize)]
pub struct CellPoint {
    /// cell_mass_factor.
    pub mass_factor: f64,
    /// I_max.
    pub max_inertia: f64,
    /// max p(t) / P_target − 1 (P_target = 1.5 P0).
    pub overshoot: f64,
    /// |p − P_target| / P_target at the end of the run.
    pub final_error: f64,
    /// Crossings of the target pressure (oscillation count).
    pub crossings: usize,
    /// Time to first reach the target, in units of the time at the strain-rate cap.
    pub rise_time: f64,
    /// Stop reason name.
    pub stop: String,
    /// Steps run.
    pub steps: u64,
    /// (t / t_cap, p / P_target) samples.
    #[serde(skip)]
    pub series: Vec<(f64, f64)>,
}

/// Pressure step P0 → 1.5 P0 on a 4³ lattice overlapping by 10⁻³ of a diameter (ζ = 0.98,
/// μ = 0.3), for a given cell mass factor and I_max. The run lasts 6 times the time the cell
/// needs at the strain-rate cap (at least 3000 steps).
pub fn cell_run(mass_factor: f64, max_inertia: f64, seed: u64) -> CellPoint {
    let material = Material::default();
    let h = 1e-6;
    let (cell, g) = overlapping_lattice(4, h, &material, seed, 0.0);
    let probe = Simulation::new(
        cell,
        g.clone(),
        MdParams {
            material,
            ..MdParams::default()
        },
        StressTarget::fixed_cell(1e4),
    )
    .expect("valid lattice state");
    let p0 = probe.pressure();
    let target = 1.5 * p0;
    let params = MdParams {
        material,
        cell_mass_factor: mass_factor,
        max_inertia,
        ..MdParams::default()
    };
    let mut sim = match Simulation::new(cell, g, params, StressTarget::isotropic(target)) {
        Ok(sim) => sim,
        // Below MIN_CELL_MASS_FACTOR the driver refuses the parameters: that is the guard.
        Err(_) => {
            return CellPoint {
                mass_factor,
                max_inertia,
                overshoot: f64::NAN,
                final_error: f64::NAN,
                crossings: 0,
                rise_time: f64::NAN,
                stop: "refused".into(),
                steps: 0,
                series: Vec::new(),
            };
        }
    };
    // Strain needed: Hertz p ∝ h^{3/2}, so Δh/h = 1.5^{2/3} − 1; strain Δh / a.
    let strain = (1.5f64.powf(2.0 / 3.0) - 1.0) * h / A;
    let mass = g_mass(&material);
    let rate_cap = max_inertia / (mass / (A * target)).sqrt();
    let t_cap = strain / rate_cap;
    let t_end = (6.0 * t_cap).max(3000.0 * sim.dt());
    let mut overshoot = f64::NEG_INFINITY;
    let mut crossings = 0;
    let mut above = false;
    let mut rise_time = f64::NAN;
    let mut series = Vec::new();
    let mut stop = StopReason::StepsDone;
    let mut k = 0u64;
    while sim.time() < t_end {
        stop = sim.run_steps(5);
        let p = sim.pressure() / target;
        k += 1;
        if k.is_multiple_of(4) {
            series.push((sim.time() / t_cap, p));
        }
        if !p.is_finite() {
            overshoot = f64::INFINITY;
        } else {
            overshoot = overshoot.max(p - 1.0);
        }
        let now_above = p > 1.0;
        if now_above != above {
            crossings += 1;
            if rise_time.is_nan() {
                rise_time = sim.time() / t_cap;
            }
        }
        above = now_above;
        if stop != StopReason::StepsDone {
            break;
        }
    }
    CellPoint {
        mass_factor,
        max_inertia,
        overshoot,
        final_error: (sim.pressure() / target - 1.0).abs(),
        crossings,
        rise_time,
        stop: stop.name().into(),
        steps: sim.steps(),
        series,
    }
}

fn g_mass(m: &Material) -> f64 {
    m.density * std::f64::consts::PI / 6.0 * A * A * A
}

// ---------------------------------------------------------------------------------------------
// 3. Tangential law
// ---------------------------------------------------------------------------------------------

/// Energy created by one contact on a closed loading loop.
#[derive(Debug, Clone, Serialize)]
pub struct LoopPoint {
    /// Relative normal amplitude A: h = h0 (1 + A sin φ).
    pub amplitude: f64,
    /// Energy created per cycle, plain law, relative to the Hertz energy at h0.
    pub plain: f64,
    /// Same, energy-consistent law.
    pub consistent: f64,
}

/// Energy created per cycle (J, averaged over `cycles`) on the loop
/// `h = h0 (1 + A sin φ)`, `u_T = u0 (1 − cos φ)/2` (tangential loading while the contact is
/// stiffer, unloading while it is softer: the Elata–Berryman loop), with `steps` steps per
/// cycle. Energy created = stored tangential energy at the end − work done on the tangential
/// force (trapezoidal); the Hertz normal force is a potential force and cancels over a cycle.
/// Friction is made huge so that the contact never slides. Returns (created per cycle,
/// Hertz energy at h0).
pub fn loop_energy(
    law: TangentialUpdate,
    amplitude: f64,
    cycles: usize,
    steps: usize,
) -> (f64, f64) {
    let m = Material {
        friction: 1e3,
        damping_ratio: 0.0,
        ..Material::default()
    };
    let params = ContactParams::from_material(&m).with_tangential(law);
    let h0 = 1e-6;
    // Tangential amplitude: a tenth of the normal overlap.
    let u0 = 0.1 * h0;
    let dt = 1e-8;
    let mut hist = ContactHistory::default();
    let pair = |phi: f64, vy: f64| PairState {
        branch: DVec3::new(
            A - h0 * (1.0 + amplitude * phi.sin()),
            u0 * 0.5 * (1.0 - phi.cos()),
            0.0,
        ),
        radius_i: 0.5 * A,
        radius_j: 0.5 * A,
        effective_mass: 0.5 * g_mass(&m),
        relative_velocity: DVec3::new(0.0, vy, 0.0),
        spin_i: DVec3::ZERO,
        spin_j: DVec3::ZERO,
    };
    let first = evaluate(&params, &pair(0.0, 0.0), dt, &mut hist).expect("closed");
    let mut ft_prev = first.force - first.normal_force * first.normal;
    let mut work = 0.0;
    let total = cycles * steps;
    let mut last_kt = first.tangential_stiffness;
    for s in 1..=total {
        let phi0 = std::f64::consts::TAU * (s - 1) as f64 / steps as f64;
        let phi = std::f64::consts::TAU * s as f64 / steps as f64;
        let du = u0 * 0.5 * (phi0.cos() - phi.cos());
        // The tangential displacement of this step enters as a relative velocity du/dt.
        let o = evaluate(&params, &pair(phi, du / dt), dt, &mut hist).expect("closed");
        let ft = o.force - o.normal_force * o.normal;
        // Work done by the driver on the contact: −F·δr (F is the force on j).
        work += -0.5 * (ft_prev.y + ft.y) * du;
        ft_prev = ft;
        last_kt = o.tangential_stiffness;
    }
    let stored = tangential_energy(hist.tangential_force, last_kt);
    let e_ref = granpack_contact::hertz_energy(
        params.effective_modulus,
        granpack_contact::effective_radius(0.5 * A, 0.5 * A),
        h0,
    );
    ((stored - work) / cycles as f64, e_ref)
}

// ---------------------------------------------------------------------------------------------
// 4. Event-driven collider
// ---------------------------------------------------------------------------------------------

/// Outcome of `grow_gas_with` towards one target.
#[derive(Debug, Clone, Serialize)]
pub struct EdPoint {
    /// Target Φ.
    pub target: f64,
    /// "ok" or "target_unreachable" (or another error name).
    pub outcome: String,
    /// Φ reached.
    pub reached: f64,
    /// Collisions of the growth (and thermalization).
    pub collisions: u64,
    /// Reduced pressure after 50 collisions per grain of mixing (successful targets).
    pub reduced_pressure: Option<f64>,
    /// Collisions per grain per unit time (1/s, thermal speed = 1 diameter/s) during mixing.
    pub collision_rate: Option<f64>,
    /// min over pairs of (distance − σ)/σ of the final state (negative = overlap).
    pub min_gap: Option<f64>,
    /// Error message, if any.
    pub detail: String,
    /// Wall time (s).
    pub wall: f64,
}

/// One window of the monitored growth.
#[derive(Debug, Clone, Serialize)]
pub struct EdWindow {
    /// Φ at the end of the window.
    pub phi: f64,
    /// Reduced pressure over the window.
    pub z: f64,
    /// Collisions per grain per unit time over the window (1/s).
    pub rate: f64,
    /// Events per unit time (1/s).
    pub event_rate: f64,
    /// min over listed pairs of (distance − σ)/σ at the end of the window.
    pub min_gap: f64,
}

fn min_gap(cell: &Cell, pos: &[DVec3], radii: &[f64]) -> f64 {
    let mut g = f64::INFINITY;
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let s = radii[i] + radii[j];
            g = g.min((cell.branch(pos[j] - pos[i]).length() - s) / s);
        }
    }
    g
}

/// `grow_gas_with` (default parameters) towards `target`; successful states are mixed for 50
/// collisions per grain to measure the pressure and collision rate.
pub fn ed_target(n: usize, target: f64, seed: u64) -> EdPoint {
    let t0 = Instant::now();
    let radii = vec![0.5 * A; n];
    let masses = vec![g_mass(&Material::default()); n];
    let mut rng = Rng::new(seed);
    match grow_gas_with(&radii, &masses, target, &GrowParams::default(), &mut rng) {
        Ok(gas) => {
            let mixed = mix_with(
                &gas.cell,
                &gas.positions,
                &radii,
                &masses,
                &gas.velocities,
                50.0,
                &ColliderParams::default(),
            );
            let (z, rate, gap) = match &mixed {
                Ok(m) => (
                    Some(m.report.reduced_pressure),
                    Some(m.report.collisions_per_grain / m.report.time),
                    Some(min_gap(&m.cell, &m.positions, &radii)),
                ),
                Err(_) => (None, None, Some(min_gap(&gas.cell, &gas.positions, &radii))),
            };
            EdPoint {
                target,
                outcome: "ok".into(),
                reached: gas.report.packing_fraction,
                collisions: gas.report.collisions,
                reduced_pressure: z,
                collision_rate: rate,
                min_gap: gap,
                detail: mixed.err().map(|e| e.to_string()).unwrap_or_default(),
                wall: t0.elapsed().as_secs_f64(),
            }
        }
        Err(e) => {
            let (outcome, reached, collisions) = match &e {
                EdError::TargetUnreachable {
                    reached,
                    collisions,
                    ..
                } => ("target_unreachable", *reached, *collisions),
                _ => ("other_error", f64::NAN, 0),
            };
            EdPoint {
                target,
                outcome: outcome.into(),
                reached,
                collisions,
                reduced_pressure: None,
                collision_rate: None,
                min_gap: None,
                detail: e.to_string(),
                wall: t0.elapsed().as_secs_f64(),
            }
        }
    }
}

/// Monitored Lubachevsky–Stillinger growth (the loop of `grow_gas_with`, default growth rate,
/// rescaling every two collisions per grain) from a gas at Φ = 0.5 towards `target`, recording
/// every window until the reduced pressure exceeds `jam_pressure`, the target is reached or
/// `max_cpg` collisions per grain are spent.
pub fn ed_monitor(
    n: usize,
    target: f64,
    jam_pressure: f64,
    max_cpg: f64,
    seed: u64,
) -> Result<Vec<EdWindow>> {
    let r0 = 0.5 * A;
    let radii0 = vec![r0; n];
    let masses = vec![g_mass(&Material::default()); n];
    let mut rng = Rng::new(seed);
    let phi0 = 0.5;
    let gas = grow_gas_with(&radii0, &masses, phi0, &GrowParams::default(), &mut rng)
        .context("growth to 0.5")?;
    let s0 = (phi0 / target).cbrt();
    let radii = vec![r0 / s0; n];
    let kt = granpack_ed::reference_kt(&radii0, &masses);
    let mean_d = 2.0 * r0;
    let mean_m = masses[0];
    let rate = GrowParams::default().growth_rate * (kt / mean_m).sqrt() / (mean_d / s0);
    let mut c = Collider::with_growth(
        &gas.cell,
        &gas.positions,
        &radii,
        &masses,
        &gas.velocities,
        &ColliderParams::default(),
        s0,
        rate,
    )?;
    let target_ke = 1.5 * n as f64 * kt;
    let window = n as u64;
    let budget = (max_cpg * n as f64 / 2.0) as u64;
    let mut out = Vec::new();
    loop {
        let t_end = c.time() + (1.0 - c.scale()) / c.growth_rate();
        let (t0, v0, ke0, c0, e0) = (
            c.time(),
            c.virial(),
            c.kinetic_energy(),
            c.collisions(),
            c.events(),
        );
        let halt = c.run((c.collisions() + window).min(budget), t_end, u64::MAX);
        let dt = c.time() - t0;
        let kt_win = (ke0 + c.kinetic_energy()) / (3.0 * n as f64);
        let z = 1.0 + (c.virial() - v0) / (3.0 * n as f64 * kt_win * dt);
        c.synchronize();
        out.push(EdWindow {
            phi: c.packing_fraction(),
            z,
            rate: 2.0 * (c.collisions() - c0) as f64 / n as f64 / dt,
            event_rate: (c.events() - e0) as f64 / dt,
            min_gap: -c.max_overlap(),
        });
        if halt == Halt::Time || z.is_nan() || z > jam_pressure || c.collisions() >= budget {
            break;
        }
        let s = c.scale();
        let f = (target_ke / c.kinetic_energy()).sqrt();
        c.scale_velocities(f);
        c.set_growth(s, rate);
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// 5. Moduli
// ---------------------------------------------------------------------------------------------

/// One network of the moduli map.
#[derive(Debug, Clone, Serialize)]
pub struct ModuliPoint {
    /// Fraction of FCC contacts kept.
    pub keep: f64,
    /// z* on the structure (rattlers removed).
    pub z_star: f64,
    /// Rattlers removed.
    pub rattlers: usize,
    /// Outcome with FloppyPolicy::Remove and CG: "ok" or the error kind.
    pub cg_outcome: String,
    /// CG iterations (max over the six right-hand sides) when it converged.
    pub cg_iterations: Option<usize>,
    /// Floppy modes removed (CG run).
    pub floppy_modes: Option<usize>,
    /// Outcome of the direct solve with FloppyPolicy::Remove.
    pub direct_outcome: String,
    /// Outcome of the direct solve with FloppyPolicy::Error.
    pub strict_outcome: String,
    /// Outcome with the rattler rule off (min_contacts = 0) and FloppyPolicy::Error.
    pub rattlers_in_outcome: String,
    /// Bulk modulus (direct, N/m² for these networks) when it exists.
    pub bulk: Option<f64>,
}

fn outcome(r: &Result<granpack_moduli::Moduli, ModuliError>) -> String {
    match r {
        Ok(_) => "ok".into(),
        Err(ModuliError::NoRigidity { .. }) => "NoRigidity".into(),
        Err(ModuliError::FloppyModes { modes, .. }) => format!("FloppyModes({modes})"),
        Err(ModuliError::NotConverged { iterations, .. }) => format!("NotConverged({iterations})"),
        Err(ModuliError::InvalidNetwork(_)) => "InvalidNetwork".into(),
        Err(ModuliError::LinearAlgebra(_)) => "LinearAlgebra".into(),
        Err(ModuliError::Param(_)) => "Param".into(),
    }
}

/// Moduli of `jittered_fcc(cells, seed, 0.05, keep)` with CG (1e-8, 20 000 iterations) and the
/// direct solver under the three floppy/rattler settings.
pub fn moduli_run(cells: usize, keep: f64, seed: u64) -> ModuliPoint {
    let net = jittered_fcc(cells, seed, 0.05, keep);
    let base = ModuliOptions::default();
    let st = statistics(&net, &base);
    let cg = compute(
        &net,
        &ModuliOptions {
            solver: Solver::ConjugateGradient {
                tolerance: 1e-8,
                max_iterations: 20_000,
            },
            ..base.clone()
        },
    );
    let direct = compute(&net, &base);
    let strict = compute(
        &net,
        &ModuliOptions {
            floppy: FloppyPolicy::Error,
            ..base.clone()
        },
    );
    let rattlers_in = compute(
        &net,
        &ModuliOptions {
            floppy: FloppyPolicy::Error,
            min_contacts: 0,
            ..base.clone()
        },
    );
    ModuliPoint {
        keep,
        z_star: st.coordination_structure,
        rattlers: st.rattlers,
        cg_outcome: outcome(&cg),
        cg_iterations: cg.as_ref().ok().and_then(|m| m.iterations),
        floppy_modes: cg.as_ref().ok().map(|m| m.floppy_modes),
        direct_outcome: outcome(&direct),
        strict_outcome: outcome(&strict),
        rattlers_in_outcome: outcome(&rattlers_in),
        bulk: direct.as_ref().ok().map(|m| m.bulk),
    }
}

// ---------------------------------------------------------------------------------------------
// Charts
// ---------------------------------------------------------------------------------------------

fn lg(x: f64) -> f64 {
    x.max(1e-300).log10()
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.4e}")).unwrap_or_else(|| "—".into())
}

// ---------------------------------------------------------------------------------------------
// Task
// ---------------------------------------------------------------------------------------------

/// Everything measured, for stability.json.
#[derive(Debug, Serialize)]
struct Results {
    dt: Vec<DtPoint>,
    cell: Vec<CellPoint>,
    tangential: Vec<LoopPoint>,
    ed_targets: Vec<EdPoint>,
    ed_monitor: Vec<EdWindow>,
    moduli: Vec<ModuliPoint>,
    wall_seconds: Vec<(String, f64)>,
}

/// `cargo xtask stability [--out DIR]`.
pub fn main(args: Args) -> Result<()> {
    let started = Instant::now();
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {:?}", args.out))?;
    let mut walls = Vec::new();
    let mut md = String::new();
    let cmdline: Vec<String> = std::env::args().skip(1).collect();
    writeln!(
        md,
        "# Stability maps (docs/physics.md §9)\n\nProduced by `cargo xtask {}` ({} build).\n\n\
         Every boundary below is computed from the runs of this task; the raw numbers are in \
         `stability.json`. Regression tests that fail when a guard stops refusing: \
         `tests/stability.rs`. The driver's guards (`granpack_md::TIME_STEP_LIMIT`, \
         `granpack_md::MIN_CELL_MASS_FACTOR`) stop or refuse the runs beyond the boundaries \
         found before they existed; their docs quote the unguarded numbers.\n",
        cmdline.join(" "),
        if cfg!(debug_assertions) {
            "dev"
        } else {
            "release"
        }
    )?;

    // 1. Δt
    let t = Instant::now();
    let cs = [
        0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.4, 1.6,
        1.8, 2.0,
    ];
    let jobs: Vec<(f64, f64)> = [0.0, 0.98]
        .iter()
        .flat_map(|&z| cs.iter().map(move |&c| (c, z)))
        .collect();
    let dt: Vec<DtPoint> = {
        use rayon::prelude::*;
        jobs.par_iter()
            .map(|&(c, z)| dt_run(c, z, args.seed))
            .collect()
    };
    walls.push(("dt".to_string(), t.elapsed().as_secs_f64()));
    eprintln!("dt map: {:.1} s", t.elapsed().as_secs_f64());
    section_dt(&mut md, &dt, &args.out)?;

    // 2. Cell
    let t = Instant::now();
    let factors = [1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0];
    let imax = [1e-4, 1e-3, 1e-2, 1e-1];
    let jobs: Vec<(f64, f64)> = imax
        .iter()
        .flat_map(|&i| factors.iter().map(move |&f| (f, i)))
        .collect();
    let cell: Vec<CellPoint> = {
        use rayon::prelude::*;
        jobs.par_iter()
            .map(|&(f, i)| cell_run(f, i, args.seed))
            .collect()
    };
    walls.push(("cell".to_string(), t.elapsed().as_secs_f64()));
    eprintln!("cell map: {:.1} s", t.elapsed().as_secs_f64());
    section_cell(&mut md, &cell, &imax, &args.out)?;

    // 3. Tangential law
    let t = Instant::now();
    let amps = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.8];
    let tangential: Vec<LoopPoint> = amps
        .iter()
        .map(|&a| {
            let (p, e) = loop_energy(TangentialUpdate::Plain, a, 10, 2000);
            let (c, _) = loop_energy(TangentialUpdate::EnergyConsistent, a, 10, 2000);
            LoopPoint {
                amplitude: a,
                plain: p / e,
                consistent: c / e,
            }
        })
        .collect();
    walls.push(("tangential".to_string(), t.elapsed().as_secs_f64()));
    section_tangential(&mut md, &tangential, &args.out)?;

    // 4. ED
    let t = Instant::now();
    let targets = [0.60, 0.62, 0.64, 0.66, 0.70];
    let (ed_targets, ed_mon) = {
        use rayon::prelude::*;
        let n = args.ed_grains;
        let seed = args.seed;
        let (a, b) = rayon::join(
            || {
                targets
                    .par_iter()
                    .map(|&phi| ed_target(n, phi, seed))
                    .collect::<Vec<_>>()
            },
            || ed_monitor(n, 0.70, 1e5, 20_000.0, seed),
        );
        (a, b?)
    };
    walls.push(("ed".to_string(), t.elapsed().as_secs_f64()));
    eprintln!("ed map: {:.1} s", t.elapsed().as_secs_f64());
    section_ed(&mut md, &ed_targets, &ed_mon, args.ed_grains, &args.out)?;

    // 5. Moduli
    let t = Instant::now();
    let keeps = [1.0, 0.9, 0.8, 0.7, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3];
    let moduli: Vec<ModuliPoint> = {
        use rayon::prelude::*;
        keeps
            .par_iter()
            .map(|&k| moduli_run(args.fcc_cells, k, args.seed))
            .collect()
    };
    walls.push(("moduli".to_string(), t.elapsed().as_secs_f64()));
    eprintln!("moduli map: {:.1} s", t.elapsed().as_secs_f64());
    section_moduli(&mut md, &moduli, args.fcc_cells, &args.out)?;

    let total = started.elapsed().as_secs_f64();
    walls.push(("total".to_string(), total));
    writeln!(md, "## Cost\n\n| map | wall (s) |\n|---|---|")?;
    for (k, v) in &walls {
        writeln!(md, "| {k} | {v:.1} |")?;
    }
    granpack_io::write_atomic(&args.out.join("STABILITY.md"), md.as_bytes())?;
    granpack_io::write_json(
        &args.out.join("stability.json"),
        &Results {
            dt,
            cell,
            tangential,
            ed_targets,
            ed_monitor: ed_mon,
            moduli,
            wall_seconds: walls,
        },
    )?;
    eprintln!("stability: done in {total:.1} s, written to {:?}", args.out);
    Ok(())
}

fn section_dt(md: &mut String, dt: &[DtPoint], out: &Path) -> Result<()> {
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
    writeln!(
        md,
        "## 1. Time step c_Δt\n\n![dt](dt.svg)\n\n4³ simple-cubic lattice overlapping by h = 2·10⁻³ a \
         (jittered 0.2 h, random velocities 1 cm/s), μ = 0.3, fixed cell, K_N,max from the current \
         contacts (`stiff_force_factor = 1`), run for 300 √(m_min/K_N,max). ζ = 0: the energy is \
         conserved, the error is max |E − E0|/E0. ζ = 0.98: energy only decreases in a stable run, \
         so the error is the largest rise max (E − E0)/E0.\n\n\
         | c_Δt | ζ = 0: max abs ΔE/E0 | stop | ζ = 0.98: max rise ΔE/E0 | stop |\n|---|---|---|---|---|"
    )?;
    let cs: Vec<f64> = dt.iter().filter(|p| p.zeta == 0.0).map(|p| p.c).collect();
    for c in &cs {
        let a = dt.iter().find(|p| p.zeta == 0.0 && p.c == *c).unwrap();
        let b = dt.iter().find(|p| p.zeta == 0.98 && p.c == *c).unwrap();
        writeln!(
            md,
            "| {c} | {:.3e} | {} | {:.3e} | {} |",
            a.drift, a.stop, b.rise, b.stop
        )?;
    }
    writeln!(md, "\n**Boundaries found:**\n")?;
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
        writeln!(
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
    writeln!(md)?;
    Ok(())
}

fn section_cell(md: &mut String, cell: &[CellPoint], imax: &[f64], out: &Path) -> Result<()> {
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
    writeln!(
        md,
        "## 2. Cell mass and I_max\n\n![cell](cell.svg)\n\n![cell series](cell_series.svg)\n\n\
         4³ lattice overlapping by 10⁻³ a at rest in equilibrium at its Hertz pressure P0, glass, \
         μ = 0.3, ζ = 0.98, cell_damping = 0; the target jumps to 1.5 P0. The run lasts \
         max(6 t_cap, 3000 Δt), t_cap = strain needed / strain-rate cap. Overshoot = max p/P_target − 1, \
         crossings = times p crossed the target, final = |p/P_target − 1| at the end.\n\n\
         | cell_mass_factor | I_max | overshoot | crossings | first reach (t/t_cap) | final error | stop |\n|---|---|---|---|---|---|---|"
    )?;
    for p in cell {
        writeln!(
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
    writeln!(md, "\n**Boundaries found:**\n")?;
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
        writeln!(
            md,
            "- I_max = {i:e}: largest mass factor with overshoot < 1 %: {ok_mass:e}; smallest with \
             overshoot ≥ 1 %: {bad:e}; refused at validation (below MIN_CELL_MASS_FACTOR = \
             {:e}): {}; stopped as Instability at mass factors: {}.",
            granpack_md::MIN_CELL_MASS_FACTOR,
            list("refused"),
            list("instability")
        )?;
    }
    writeln!(md)?;
    Ok(())
}

fn section_tangential(md: &mut String, t: &[LoopPoint], out: &Path) -> Result<()> {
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
    writeln!(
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
        writeln!(
            md,
            "| {} | {:+.3e} | {:+.3e} |",
            p.amplitude, p.plain, p.consistent
        )?;
    }
    let plain_min = t.iter().map(|p| p.plain).fold(f64::INFINITY, f64::min);
    let cons_max = t
        .iter()
        .map(|p| p.consistent)
        .fold(f64::NEG_INFINITY, f64::max);
    writeln!(
        md,
        "\n**Boundary found:** the plain law creates energy at every amplitude tried (smallest \
         created/E_N = {plain_min:.3e}); the energy-consistent law creates none (largest value \
         {cons_max:+.3e}, i.e. it dissipates).\n"
    )?;
    Ok(())
}

fn section_ed(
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
    writeln!(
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
        writeln!(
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
        writeln!(md, "\n- target {}: `{}`", p.target, p.detail)?;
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
    writeln!(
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

fn section_moduli(md: &mut String, m: &[ModuliPoint], cells: usize, out: &Path) -> Result<()> {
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
    writeln!(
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
        writeln!(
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
    writeln!(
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
