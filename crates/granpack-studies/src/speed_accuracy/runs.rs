//! The measured runs of the speed-accuracy study: the scenes, one function per kind of run,
//! and the cost meter (wall time, CPU time of the running thread, MD steps). The records they
//! return ([`Cost`], [`Quantities`], [`Drift`], [`ModuliRun`], [`WithWithout`]) are
//! `granpack_report::speed_accuracy`'s.
//!
//! Every run is single-threaded inside (`MdParams::parallel_threshold = usize::MAX`; results
//! are bit-identical for any thread count, see ARCHITECTURE.md) so that independent runs can go
//! on a rayon pool side by side and the CPU time of the thread is the run's whole cost.

use super::error::{Context, Result, RunError};
use glam::DVec3;
use granpack_core::{Cell, Grains, Rng};
use granpack_md::{EquilibriumTolerances, MdParams, Simulation, StressTarget};
use granpack_moduli::{ModuliOptions, Solver};
pub use granpack_protocol::AssemblyParams;
use granpack_protocol::{
    CycleParams, GasMethod, ModuliWhen, Protocol, RattlerRule, Stage, Uninterrupted,
    assembly_stages, gas, measure, moduli, options_for, random_sequential_addition, run_stage,
};
use granpack_report::speed_accuracy::{
    Cost, DRIFT_DURATION, Drift, ModuliRun, Quantities, SampleRow, WithWithout,
};
use std::time::Instant;

/// Pressure of the assembled states (Pa): the paper's 10 kPa.
pub const P_LOW: f64 = 1e4;
/// Highest pressure of the cycle (Pa), whose time step the fixed-Δt comparison uses.
pub const P_CYCLE_MAX: f64 = 1e8;

// ---------------------------------------------------------------------------------------------
// Cost meter
// ---------------------------------------------------------------------------------------------

pub use granpack_core::cpu::thread_cpu_seconds;

/// Nothing spent yet (CPU time measurable when the platform allows).
pub fn zero_cost() -> Cost {
    Cost {
        wall: 0.0,
        cpu: thread_cpu_seconds().map(|_| 0.0),
        steps: 0,
    }
}

/// Starts a cost measurement on the calling thread.
#[derive(Debug, Clone, Copy)]
pub struct Meter {
    wall: Instant,
    cpu: Option<f64>,
}

impl Meter {
    /// Start measuring now.
    pub fn start() -> Self {
        Self {
            wall: Instant::now(),
            cpu: thread_cpu_seconds(),
        }
    }

    /// The cost since `start`, with `steps` MD steps.
    pub fn stop(&self, steps: u64) -> Cost {
        Cost {
            wall: self.wall.elapsed().as_secs_f64(),
            cpu: match (self.cpu, thread_cpu_seconds()) {
                (Some(a), Some(b)) => Some(b - a),
                _ => None,
            },
            steps,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Measurements of a state
// ---------------------------------------------------------------------------------------------

/// Measure Φ, z*, f0, B, G of an equilibrium state, always with the *default* force threshold
/// (10⁻⁴ a² P) for force-carrying contacts, whatever tolerances the run used, so that a
/// tolerance sweep changes the state and not the definition of z*.
pub fn quantities(sim: &Simulation, rule: RattlerRule) -> Result<Quantities> {
    let mut s = sim.clone();
    let mut p = *s.params();
    p.tolerances = EquilibriumTolerances::default();
    s.set_params(p)?;
    let m = measure(&s, rule);
    let r = moduli(&s, &m, &options_for(&s, rule))?;
    Ok(Quantities {
        phi: m.packing_fraction,
        z_star: m.backbone_coordination,
        f0: m.rattler_fraction,
        bulk: r.bulk_pa,
        shear: r.shear_pa,
    })
}

// ---------------------------------------------------------------------------------------------
// Assembly (protocol A)
// ---------------------------------------------------------------------------------------------

/// Assembly parameters of the task: the code's defaults, N and seed set, every run serial.
pub fn assembly_params(grains: usize, seed: u64, max_steps: u64) -> AssemblyParams {
    AssemblyParams {
        grains,
        seed,
        max_steps,
        md: MdParams::default().with_threads(1),
        ..AssemblyParams::default()
    }
}

/// An assembled protocol-A state at 10 kPa and what it cost.
#[derive(Debug, Clone)]
pub struct Assembled {
    /// Grains.
    pub grains: usize,
    /// Seed.
    pub seed: u64,
    /// The state (μ = 0.3, in equilibrium at 10 kPa).
    pub sim: Simulation,
    /// Its quantities (frictionless rattler rule, as for A's Table 1 state).
    pub q: Quantities,
    /// Cost of the gas (event-driven growth to Φ0 = 0.45).
    pub gas: Cost,
    /// Cost of the μ = 0 compression stage.
    pub frictionless: Cost,
    /// Cost of the μ = 0.3 re-equilibration.
    pub friction_on: Cost,
}

impl Assembled {
    /// Total cost of the sample.
    pub fn total(&self) -> Cost {
        self.gas.plus(self.frictionless).plus(self.friction_on)
    }

    /// Its record, assembled with cap `cap`.
    pub fn row(&self, cap: f64) -> SampleRow {
        SampleRow {
            grains: self.grains,
            seed: self.seed,
            cap,
            q: self.q,
            gas: self.gas,
            frictionless: self.frictionless,
            friction_on: self.friction_on,
        }
    }
}

/// The ED gas of protocol A for these parameters: the same random stream as
/// [`granpack_protocol::assemble`] uses for A, so the state is the library's A state.
pub fn a_gas(params: &AssemblyParams) -> Result<((Cell, Grains), Cost)> {
    let m = Meter::start();
    let mut rng = Rng::stream(params.seed, Protocol::A as u64);
    let g = gas(params, &mut rng)?;
    Ok((g, m.stop(0)))
}

/// Protocol A's MD stages from a gas: the library's stage list
/// ([`granpack_protocol::assembly_stages`]) on the simulation [`granpack_protocol::assemble`]
/// starts from the gas, run one stage at a time by the library's driver
/// ([`granpack_protocol::run_stage`]): the compression with μ = 0 at the assembly cap to
/// equilibrium at `params.pressure`, then the stages that set μ (and ζ) to the state's.
/// Returns the state after the compression and its cost, and the final state and the cost of
/// the later stages.
pub fn compress_a(
    cell: Cell,
    grains: Grains,
    params: &AssemblyParams,
) -> Result<(Simulation, Cost, Simulation, Cost)> {
    let stages = assembly_stages(Protocol::A, params);
    let (first, rest) = stages
        .split_first()
        .context_with(|| "protocol A has no stages".into())?;
    let m = Meter::start();
    let mut sim = Simulation::new(cell, grains, first.md(&params.md), first.target())?;
    // As `granpack_protocol::assemble` does: grains renumbered in Morton order before the MD.
    sim.sort_spatially();
    run_stage(&mut sim, first, &mut Uninterrupted, &mut |_| {})?;
    let c1 = m.stop(sim.steps());
    let frictionless = sim.clone();
    let m = Meter::start();
    let s0 = sim.steps();
    for stage in rest {
        run_stage(&mut sim, stage, &mut Uninterrupted, &mut |_| {})?;
    }
    let c2 = m.stop(sim.steps() - s0);
    Ok((frictionless, c1, sim, c2))
}

/// Gas + protocol A to 10 kPa with assembly cap `cap` (I_max of the gas compression).
pub fn assemble_a_with_cap(params: &AssemblyParams, cap: f64) -> Result<Assembled> {
    assemble_a(&AssemblyParams {
        assembly_inertia: cap,
        ..params.clone()
    })
}

/// Gas + protocol A to 10 kPa, measured.
pub fn assemble_a(params: &AssemblyParams) -> Result<Assembled> {
    let ((cell, grains), gas_cost) = a_gas(params)?;
    let (_, c1, sim, c2) = compress_a(cell, grains, params)?;
    let q = quantities(&sim, RattlerRule::Frictionless)?;
    Ok(Assembled {
        grains: params.grains,
        seed: params.seed,
        sim,
        q,
        gas: gas_cost,
        frictionless: c1,
        friction_on: c2,
    })
}

// ---------------------------------------------------------------------------------------------
// Cycle segment: the scene of the MD knobs
// ---------------------------------------------------------------------------------------------

/// The pressures of a cycle segment from [`P_LOW`] up to `p_top` in steps of ratio √10 and
/// back down to [`P_LOW`] (the cycle's own schedule, cut at `p_top`).
pub fn segment_schedule(p_top: f64) -> Vec<f64> {
    let k = (2.0 * (p_top / P_LOW).log10()).round() as i32;
    let p = |i: i32| P_LOW * 10f64.powf(i as f64 / 2.0);
    let mut v: Vec<f64> = (1..=k).map(p).collect();
    v.extend((0..k).rev().map(p));
    v
}

/// Result of a segment run.
#[derive(Debug, Clone)]
pub struct Segment {
    /// Quantities at `p_top` (frictional rattler rule).
    pub top: Quantities,
    /// Quantities back at 10 kPa.
    pub back: Quantities,
    /// Cost of the whole segment.
    pub cost: Cost,
    /// The state at `p_top` (kept for the moduli sweep).
    pub top_state: Simulation,
}

/// Run a cycle segment from `base` (in equilibrium at 10 kPa) with MD parameters `md` (the
/// material of `base` is kept): the stages of the cycle ([`CycleParams::stages`]) from
/// [`P_LOW`] to `p_top` and back, at `md`'s cap on both branches or, with `unloading`, at that
/// I_max after the top (the cycle's split caps), one equilibrium stage per pressure of
/// [`segment_schedule`].
pub fn segment(
    base: &Simulation,
    md: MdParams,
    unloading: Option<f64>,
    p_top: f64,
    max_steps: u64,
) -> Result<Segment> {
    let mut sim = base.clone();
    let md = MdParams {
        material: base.params().material,
        ..md.with_threads(1)
    };
    sim.set_params(md)?;
    let cycle = CycleParams {
        p_min: P_LOW,
        p_max: p_top,
        steps_per_decade: 2,
        max_inertia: md.max_inertia,
        unloading_max_inertia: unloading.unwrap_or(md.max_inertia),
        rate_cap: md.rate_cap,
        max_steps,
        moduli: ModuliWhen::Never,
    };
    // The cycle's entry 0 re-checks the base at 10 kPa; the segment starts at the next target.
    let stages = &cycle.stages(Protocol::A, &md)[1..];
    debug_assert!(
        stages
            .iter()
            .map(|s| s.pressure)
            .eq(segment_schedule(p_top))
    );
    let mut top = None;
    let mut cost = zero_cost();
    for (k, stage) in stages.iter().enumerate() {
        let p = stage.pressure;
        let stage = Stage {
            label: format!("segment stage {k} at {p:.3e} Pa"),
            ..stage.clone()
        };
        // The cost counts the MD only, not the measurements in between.
        let m = Meter::start();
        let s0 = sim.steps();
        run_stage(&mut sim, &stage, &mut Uninterrupted, &mut |_| {})
            .context_with(|| format!("stage {k} ({p:.3e} Pa)"))?;
        cost = cost.plus(m.stop(sim.steps() - s0));
        if (p - p_top).abs() <= 1e-9 * p_top && top.is_none() {
            top = Some((quantities(&sim, RattlerRule::Frictional)?, sim.clone()));
        }
    }
    let back = quantities(&sim, RattlerRule::Frictional)?;
    let (top, top_state) = top.context_with(|| "p_top not in the schedule".into())?;
    Ok(Segment {
        top,
        back,
        cost,
        top_state,
    })
}

// ---------------------------------------------------------------------------------------------
// Energy drift without damping
// ---------------------------------------------------------------------------------------------

/// Energy drift of velocity Verlet on `base`'s configuration: fixed cell, no damping (ζ = 0),
/// μ = 0 (so that nothing but the integrator can change the energy), random velocities with
/// a kinetic energy equal to the elastic energy of the state (contacts open and close), run
/// for [`DRIFT_DURATION`] √(m_min/K_N,max) with time-step factor `c`.
pub fn drift(base: &Simulation, c: f64, seed: u64) -> Result<Drift> {
    let mut params = base.params().with_threads(1);
    params.time_step_factor = c;
    params.material.friction = 0.0;
    params.material.damping_ratio = 0.0;
    let target = StressTarget::fixed_cell(base.target().pressure_scale);
    let mut g = base.grains().clone();
    g.velocities.iter_mut().for_each(|v| *v = DVec3::ZERO);
    g.spins.iter_mut().for_each(|v| *v = DVec3::ZERO);
    let at_rest = Simulation::new(*base.cell(), g.clone(), params, target)?;
    let elastic = at_rest.total_energy();
    let mut rng = Rng::stream(seed, 0xd41f7);
    let mut v: Vec<DVec3> = (0..g.len())
        .map(|_| DVec3::new(rng.normal(), rng.normal(), rng.normal()))
        .collect();
    let mean = v.iter().copied().sum::<DVec3>() / v.len() as f64;
    v.iter_mut().for_each(|x| *x -= mean);
    let ke: f64 = v
        .iter()
        .zip(&g.masses)
        .map(|(x, m)| 0.5 * m * x.length_squared())
        .sum();
    let scale = (elastic / ke).sqrt();
    g.velocities = v.into_iter().map(|x| x * scale).collect();
    let m = Meter::start();
    let mut sim = Simulation::new(*base.cell(), g, params, target)?;
    let unit = at_rest.dt() / c;
    let t_end = DRIFT_DURATION * unit;
    let e0 = sim.total_energy();
    let mut worst: f64 = 0.0;
    let mut stop = "steps_done".to_string();
    while sim.time() < t_end {
        let r = sim.run_steps(10);
        let e = sim.total_energy();
        worst = if e.is_finite() {
            worst.max((e - e0).abs() / e0)
        } else {
            f64::INFINITY
        };
        if r.name() != "steps_done" {
            stop = r.name().to_string();
            break;
        }
    }
    Ok(Drift {
        c,
        drift: worst,
        stop,
        cost: m.stop(sim.steps()),
    })
}

// ---------------------------------------------------------------------------------------------
// Moduli solvers
// ---------------------------------------------------------------------------------------------

/// Solve the moduli of `sim` with `solver` (± geometric terms), `repeats` times; the smallest
/// wall time is kept (the solve is deterministic).
pub fn moduli_run(
    sim: &Simulation,
    rule: RattlerRule,
    label: &str,
    solver: Solver,
    geometric: bool,
    repeats: usize,
) -> ModuliRun {
    let net = granpack_protocol::network(sim);
    let base = options_for(sim, rule);
    let opts = ModuliOptions {
        solver,
        geometric_terms: geometric,
        ..base
    };
    let tolerance = match solver {
        Solver::ConjugateGradient { tolerance, .. } => Some(tolerance),
        Solver::Direct { .. } => None,
    };
    let mut best = f64::INFINITY;
    let mut out = Err(String::new());
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let r = granpack_moduli::compute(&net, &opts);
        best = best.min(t.elapsed().as_secs_f64());
        out = r.map_err(|e| e.to_string());
    }
    match out {
        Ok(m) => ModuliRun {
            label: label.into(),
            geometric,
            tolerance,
            bulk: m.bulk,
            shear: m.shear,
            iterations: m.iterations,
            wall: best,
            error: None,
        },
        Err(e) => ModuliRun {
            label: label.into(),
            geometric,
            tolerance,
            bulk: f64::NAN,
            shear: f64::NAN,
            iterations: None,
            wall: best,
            error: Some(e),
        },
    }
}

// ---------------------------------------------------------------------------------------------
// "Model no more than a scene needs"
// ---------------------------------------------------------------------------------------------

/// (a) μ = 0: the frictionless compression of A's gas with `reduced_model` on (default) and
/// off, back to back on the same thread. Same Φ, z within round-off is expected.
pub fn reduced_model_rows(params: &AssemblyParams) -> Result<WithWithout> {
    let ((cell, grains), _) = a_gas(params)?;
    // The library's compression stage of A, on the gas as it comes (no renumbering: both runs
    // see the same grain order).
    let stage = assembly_stages(Protocol::A, params)
        .into_iter()
        .next()
        .context_with(|| "protocol A has no stages".into())?;
    let run = |reduced: bool| -> Result<(Cost, f64, f64, f64)> {
        let mut md = stage.md(&params.md);
        md.reduced_model = reduced;
        let m = Meter::start();
        let mut sim = Simulation::new(cell, grains.clone(), md, stage.target())?;
        run_stage(&mut sim, &stage, &mut Uninterrupted, &mut |_| {})?;
        let c = m.stop(sim.steps());
        let ms = measure(&sim, RattlerRule::Frictionless);
        Ok((
            c,
            ms.packing_fraction,
            ms.coordination,
            ms.backbone_coordination,
        ))
    };
    let (cw, pw, zw, sw) = run(true)?;
    let (co, po, zo, so) = run(false)?;
    Ok(WithWithout {
        what: "μ = 0: no tangential law, torques or spins (`reduced_model`)".into(),
        scene: format!(
            "A's frictionless compression of the ED gas (Φ0 = 0.45) to 10 kPa, N = {}",
            params.grains
        ),
        with: cw,
        without: co,
        results: vec![
            ("Φ".into(), pw, po),
            ("z".into(), zw, zo),
            ("z*".into(), sw, so),
        ],
    })
}

/// Packing fraction of the random sequential addition that starts the MD way to the gas.
pub const RSA_PHI: f64 = 0.30;
/// Inertia number (relative to 10 kPa) of the MD compression of the RSA gas to Φ0.
pub const MD_GAS_INERTIA: f64 = 1e-2;

/// The MD way to the gas at Φ0: random sequential addition at [`RSA_PHI`], then a
/// strain-controlled frictionless soft-sphere compression (ζ = 0.98) at the rate of inertia
/// number [`MD_GAS_INERTIA`] in units of 10 kPa, then, at Φ0, the grains are stopped and left
/// to push their overlaps apart in the fixed cell until no contact is left.
pub fn md_gas(params: &AssemblyParams) -> Result<((Cell, Grains), Cost)> {
    let m = Meter::start();
    let mut rng = Rng::stream(params.seed, Protocol::A as u64);
    let a = params.diameter;
    let (cell, pos) = random_sequential_addition(params.grains, a, RSA_PHI, &mut rng)?;
    let mut md = params.md;
    md.material.friction = 0.0;
    let grains = Grains::at_rest(pos, vec![0.5 * a; params.grains], &md.material);
    let mass = grains.mean_mass();
    let rate = granpack_core::strain_rate_for_inertia(MD_GAS_INERTIA, mass, a, P_LOW);
    // Pressure scale of the Δt floor: 1 kPa, the force scale of the collisions at this rate
    // (the adaptive Δt follows the stiffest actual contact anyway).
    let scale = P_LOW / 10.0;
    let mut target = StressTarget::fixed_cell(scale);
    target.strain_rate = DVec3::splat(rate);
    let mut sim = Simulation::new(cell, grains, md, StressTarget::fixed_cell(scale))?;
    sim.set_target(target)?;
    let phi0 = params.gas_packing_fraction;
    let mut guard = 0u64;
    while sim.packing_fraction() < phi0 {
        // Strain still needed for Φ0, then the exact number of steps at the current Δt.
        let need = (phi0 / sim.packing_fraction()).ln() / 3.0;
        let steps = ((need / (rate * sim.dt())).ceil() as u64).clamp(1, 100);
        let r = sim.run_steps(steps);
        if r.name() != "steps_done" {
            return Err(RunError::Stopped {
                what: "MD gas compression",
                reason: r.describe(),
            });
        }
        guard += steps;
        if guard > params.max_steps {
            return Err(RunError::Budget {
                what: "MD gas compression",
                steps: params.max_steps,
            });
        }
    }
    sim.set_target(StressTarget::fixed_cell(scale))?;
    sim.freeze();
    let mut relax = 0u64;
    while sim.contact_count() > 0 {
        let r = sim.run_steps(10);
        if r.name() != "steps_done" {
            return Err(RunError::Stopped {
                what: "MD gas relaxation",
                reason: r.describe(),
            });
        }
        relax += 10;
        if relax > params.max_steps {
            return Err(RunError::Budget {
                what: "MD gas relaxation",
                steps: params.max_steps,
            });
        }
    }
    let cost = m.stop(sim.steps());
    let g = Grains::at_rest(
        sim.grains().positions.clone(),
        sim.grains().radii.clone(),
        &params.md.material,
    );
    Ok(((*sim.cell(), g), cost))
}

/// (b) The ED gas (Lubachevsky–Stillinger growth, no contact model) against the MD way of
/// [`md_gas`]; each gas is then assembled with protocol A to 10 kPa and measured.
pub fn gas_rows(params: &AssemblyParams) -> Result<WithWithout> {
    debug_assert_eq!(params.gas_method, GasMethod::Growth);
    let ((c1, g1), ed) = a_gas(params)?;
    let ((c2, g2), md) = md_gas(params)?;
    let phi = |c: &Cell, g: &Grains| g.packing_fraction(c);
    let (p1, p2) = (phi(&c1, &g1), phi(&c2, &g2));
    let (_, _, s1, _) = compress_a(c1, g1, params)?;
    let (_, _, s2, _) = compress_a(c2, g2, params)?;
    let (m1, m2) = (
        measure(&s1, RattlerRule::Frictionless),
        measure(&s2, RattlerRule::Frictionless),
    );
    Ok(WithWithout {
        what: "event-driven gas: no contact model before contacts matter".into(),
        scene: format!(
            "gas at Φ0 = {:.2}, N = {}: ED growth vs RSA at {RSA_PHI} + soft-sphere MD compression \
             (I = {MD_GAS_INERTIA:.0e} at 10 kPa units) and relaxation; then A to 10 kPa",
            params.gas_packing_fraction, params.grains
        ),
        with: ed,
        without: md,
        results: vec![
            ("gas Φ".into(), p1, p2),
            ("A state Φ".into(), m1.packing_fraction, m2.packing_fraction),
            (
                "A state z*".into(),
                m1.backbone_coordination,
                m2.backbone_coordination,
            ),
        ],
    })
}

/// (c) Adaptive Δt against a fixed Δt equal to what the rule gives at the 100 MPa target, on
/// the low-pressure stages 10 kPa → 31.6 kPa → 10 kPa of the cycle, from `base`.
pub fn adaptive_dt_rows(base: &Simulation, max_steps: u64) -> Result<(WithWithout, f64, f64)> {
    let mut probe = base.clone();
    probe.set_target(StressTarget::isotropic(P_CYCLE_MAX))?;
    let dt_max_p = probe.dt();
    let dt_low = base.dt();
    let run = |fixed: Option<f64>| -> Result<(Cost, Quantities)> {
        let mut sim = base.clone();
        let mut md = sim.params().with_threads(1);
        md.fixed_time_step = fixed;
        sim.set_params(md)?;
        let m = Meter::start();
        let s0 = sim.steps();
        for p in [P_LOW * 10f64.sqrt(), P_LOW] {
            // A cycle stage: a new target, everything else as the state runs.
            let stage = Stage::from_md("low-pressure stage", p, sim.params(), max_steps);
            run_stage(&mut sim, &stage, &mut Uninterrupted, &mut |_| {})?;
        }
        let c = m.stop(sim.steps() - s0);
        Ok((c, quantities(&sim, RattlerRule::Frictional)?))
    };
    let (cw, qw) = run(None)?;
    let (co, qo) = run(Some(dt_max_p))?;
    let mut results = Vec::new();
    for (k, name) in ["Φ", "z*", "B (Pa)", "G (Pa)"].iter().enumerate() {
        results.push((name.to_string(), qw.judged()[k], qo.judged()[k]));
    }
    Ok((
        WithWithout {
            what: "adaptive Δt (every 100 steps from the stiffest contact)".into(),
            scene: format!(
                "cycle stages 10 kPa → 31.6 kPa → 10 kPa from the assembled A state, N = {}; \
                 without = fixed Δt of the 100 MPa target",
                base.grains().len()
            ),
            with: cw,
            without: co,
            results,
        },
        dt_low,
        dt_max_p,
    ))
}

pub use granpack_core::cpu::process_cpu_seconds;
