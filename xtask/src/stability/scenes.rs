//! The five stability scenes and their measured points: the Δt drift, the cell-mass and I_max
//! step, the closed loop of one contact, the event-driven growth near jamming and the moduli of
//! diluted FCC networks.

use super::*;

pub(crate) const A: f64 = 1e-3;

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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DtPoint {
    /// c_Δt.
    pub c: f64,
    /// Damping ratio ζ.
    pub zeta: f64,
    /// max_t |E(t) − E0| / E0 over the run (until the stop).
    #[serde(with = "float")]
    pub drift: f64,
    /// max_t (E(t) − E0) / E0: energy created (the damped runs only lose energy when stable).
    #[serde(with = "float")]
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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CellPoint {
    /// cell_mass_factor.
    pub mass_factor: f64,
    /// I_max.
    pub max_inertia: f64,
    /// max p(t) / P_target − 1 (P_target = 1.5 P0).
    #[serde(with = "float")]
    pub overshoot: f64,
    /// |p − P_target| / P_target at the end of the run.
    #[serde(with = "float")]
    pub final_error: f64,
    /// Crossings of the target pressure (oscillation count).
    pub crossings: usize,
    /// Time to first reach the target, in units of the time at the strain-rate cap.
    #[serde(with = "float")]
    pub rise_time: f64,
    /// Stop reason name.
    pub stop: String,
    /// Steps run.
    pub steps: u64,
    /// (t / t_cap, p / P_target) samples.
    #[serde(with = "float::pairs")]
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

pub(crate) fn g_mass(m: &Material) -> f64 {
    m.density * std::f64::consts::PI / 6.0 * A * A * A
}

// ---------------------------------------------------------------------------------------------
// 3. Tangential law
// ---------------------------------------------------------------------------------------------

/// Energy created by one contact on a closed loading loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoopPoint {
    /// Relative normal amplitude A: h = h0 (1 + A sin φ).
    pub amplitude: f64,
    /// Energy created per cycle, plain law, relative to the Hertz energy at h0.
    #[serde(with = "float")]
    pub plain: f64,
    /// Same, energy-consistent law.
    #[serde(with = "float")]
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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EdPoint {
    /// Target Φ.
    pub target: f64,
    /// "ok" or "target_unreachable" (or another error name).
    pub outcome: String,
    /// Φ reached.
    #[serde(with = "float")]
    pub reached: f64,
    /// Collisions of the growth (and thermalization).
    pub collisions: u64,
    /// Reduced pressure after 50 collisions per grain of mixing (successful targets).
    #[serde(with = "float::option")]
    pub reduced_pressure: Option<f64>,
    /// Collisions per grain per unit time (1/s, thermal speed = 1 diameter/s) during mixing.
    #[serde(with = "float::option")]
    pub collision_rate: Option<f64>,
    /// min over pairs of (distance − σ)/σ of the final state (negative = overlap).
    #[serde(with = "float::option")]
    pub min_gap: Option<f64>,
    /// Error message, if any.
    pub detail: String,
    /// Wall time (s).
    #[serde(with = "float")]
    pub wall: f64,
}

/// One window of the monitored growth.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EdWindow {
    /// Φ at the end of the window.
    #[serde(with = "float")]
    pub phi: f64,
    /// Reduced pressure over the window.
    #[serde(with = "float")]
    pub z: f64,
    /// Collisions per grain per unit time over the window (1/s).
    #[serde(with = "float")]
    pub rate: f64,
    /// Events per unit time (1/s).
    #[serde(with = "float")]
    pub event_rate: f64,
    /// min over listed pairs of (distance − σ)/σ at the end of the window.
    #[serde(with = "float")]
    pub min_gap: f64,
}

pub(crate) fn min_gap(cell: &Cell, pos: &[DVec3], radii: &[f64]) -> f64 {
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
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModuliPoint {
    /// Fraction of FCC contacts kept.
    pub keep: f64,
    /// z* on the structure (rattlers removed).
    #[serde(with = "float")]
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
    #[serde(with = "float::option")]
    pub bulk: Option<f64>,
}

pub(crate) fn outcome(r: &Result<granpack_moduli::Moduli, ModuliError>) -> String {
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
