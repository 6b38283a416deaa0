//! The five stability scenes and their measured points: the Δt drift, the cell-mass and I_max
//! step, the closed loop of one contact, the event-driven growth near jamming and the moduli of
//! diluted FCC networks.

use super::error::StabilityError;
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
use granpack_report::stability::{CellPoint, DtPoint, EdPoint, EdWindow, ModuliPoint};
use std::time::Instant;

/// The grain diameter of every scene (m).
pub const A: f64 = 1e-3;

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

/// The scene of the cell map: a 4³ lattice overlapping by 10⁻³ of a diameter at rest (glass,
/// μ = 0.3, ζ = 0.98), whose Hertz pressure P0 is measured on a fixed cell, under the target
/// 1.5 P0 with `cell_mass_factor = mass_factor` and `max_inertia`. Returns the simulation, or
/// the driver's refusal of the parameters (below `MIN_CELL_MASS_FACTOR`), and the target (Pa).
pub fn pressure_step(
    mass_factor: f64,
    max_inertia: f64,
    seed: u64,
) -> (Result<Simulation, granpack_md::MdError>, f64) {
    let material = Material::default();
    let (cell, g) = overlapping_lattice(4, 1e-6, &material, seed, 0.0);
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
    let target = 1.5 * probe.pressure();
    let params = MdParams {
        material,
        cell_mass_factor: mass_factor,
        max_inertia,
        ..MdParams::default()
    };
    (
        Simulation::new(cell, g, params, StressTarget::isotropic(target)),
        target,
    )
}

/// Pressure step P0 → 1.5 P0 on a 4³ lattice overlapping by 10⁻³ of a diameter (ζ = 0.98,
/// μ = 0.3), for a given cell mass factor and I_max. The run lasts 6 times the time the cell
/// needs at the strain-rate cap (at least 3000 steps).
pub fn cell_run(mass_factor: f64, max_inertia: f64, seed: u64) -> CellPoint {
    let material = Material::default();
    let h = 1e-6;
    let (sim, target) = pressure_step(mass_factor, max_inertia, seed);
    let mut sim = match sim {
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

/// The mass of a grain of diameter [`A`] of `m`.
pub fn g_mass(m: &Material) -> f64 {
    m.density * std::f64::consts::PI / 6.0 * A * A * A
}

// ---------------------------------------------------------------------------------------------
// 3. Tangential law
// ---------------------------------------------------------------------------------------------

/// Energy created per cycle (J, averaged over `cycles`) on the loop
/// `h = h0 (1 + A sin φ)`, `u_T = u0 (1 − cos φ)/2` (tangential loading while the contact is
/// stiffer, unloading while it is softer: the Elata–Berryman loop), with `steps` steps per
/// cycle. Energy created = stored tangential energy at the end − work done on the tangential
/// force (trapezoidal); the Hertz normal force is a potential force and cancels over a cycle.
/// Friction is made huge so that the contact never slides.
pub fn loop_energy(
    law: TangentialUpdate,
    amplitude: f64,
    cycles: usize,
    steps: usize,
) -> LoopEnergy {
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
    let mut slid = first.sliding;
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
        slid |= o.sliding;
    }
    let stored = tangential_energy(hist.tangential_force, last_kt);
    let e_ref = granpack_contact::hertz_energy(
        params.effective_modulus,
        granpack_contact::effective_radius(0.5 * A, 0.5 * A),
        h0,
    );
    LoopEnergy {
        created: (stored - work) / cycles as f64,
        hertz_energy: e_ref,
        slid,
    }
}

/// What [`loop_energy`] measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopEnergy {
    /// Energy created per cycle (J): positive created, negative dissipated.
    pub created: f64,
    /// The Hertz energy at h0 (J), the scale of `created`.
    pub hertz_energy: f64,
    /// Whether the contact reached the Coulomb limit at any step (it must not: μ = 10³).
    pub slid: bool,
}

// ---------------------------------------------------------------------------------------------
// 4. Event-driven collider
// ---------------------------------------------------------------------------------------------

/// min over all pairs of (distance − σ)/σ (negative: overlap), O(N²).
pub fn min_gap(cell: &Cell, pos: &[DVec3], radii: &[f64]) -> f64 {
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
) -> Result<Vec<EdWindow>, StabilityError> {
    let r0 = 0.5 * A;
    let radii0 = vec![r0; n];
    let masses = vec![g_mass(&Material::default()); n];
    let mut rng = Rng::new(seed);
    let phi0 = 0.5;
    let gas = grow_gas_with(&radii0, &masses, phi0, &GrowParams::default(), &mut rng)
        .map_err(StabilityError::Gas)?;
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

/// The name of a moduli outcome in the map: `ok` or the error kind.
pub fn outcome(r: &Result<granpack_moduli::Moduli, ModuliError>) -> String {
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
