//! Equilibration to a stress target, the protocols' assembly and vibration (their stage lists,
//! [`crate::assembly_stages`], run by [`crate::run_stage`]), and the record of an equilibrated
//! state.

use super::*;

/// Run a stage to equilibrium, reporting progress; an error if it does not get there.
pub fn equilibrate(
    sim: &mut Simulation,
    stage: &str,
    max_steps: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(u64, f64), ProtocolError> {
    equilibrate_with(sim, stage, max_steps, &mut Uninterrupted, progress)
}

/// Equilibrium checks between two polls of [`StageControl::stop_requested`]. The check is a pure
/// function of the state, so where the loop is cut does not change the trajectory (only the
/// check at a cut is evaluated twice); 20 checks are 1000 steps with the default cadence, about
/// a second at N = 4000.
const CHECKS_PER_POLL: u64 = 20;

/// [`equilibrate`] under a [`StageControl`]: the stage may be skipped (finished before), continued
/// from a checkpoint taken inside it, or suspended at an equilibrium check when a stop is
/// requested (then `Err(ProtocolError::Interrupted)`). The check cadence counts from the stage's
/// start (`stage_start_steps`), so a continued stage checks at the same steps as an
/// uninterrupted one and ends bit-identically.
pub fn equilibrate_with(
    sim: &mut Simulation,
    stage: &str,
    max_steps: u64,
    control: &mut dyn StageControl,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(u64, f64), ProtocolError> {
    relax_with(
        sim,
        stage,
        max_steps,
        &Relaxation::Damped,
        control,
        progress,
    )
}

/// [`equilibrate_with`] with the given [`Relaxation`]; [`Relaxation::Fire`] starts its FIRE
/// state afresh at every poll, which falls at fixed step counts from the stage's start, so an
/// interrupted and continued stage still ends bit-identically.
pub fn relax_with(
    sim: &mut Simulation,
    stage: &str,
    max_steps: u64,
    relaxation: &Relaxation,
    control: &mut dyn StageControl,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(u64, f64), ProtocolError> {
    let start = Instant::now();
    let (s0, wall0) = match control.begin(stage, sim)? {
        StageStart::Fresh => (sim.steps(), 0.0),
        StageStart::Continue {
            stage_start_steps,
            wall_seconds,
        } => (stage_start_steps, wall_seconds),
        StageStart::Finished {
            steps,
            wall_seconds,
        } => return Ok((steps, wall_seconds)),
    };
    let poll = CHECKS_PER_POLL * sim.params().check_interval;
    loop {
        let done = sim.steps() - s0;
        let segment = poll.min(max_steps.saturating_sub(done));
        let mut report = |s: &Simulation, r: &Residuals| {
            progress(&Progress {
                stage,
                steps: s.steps() - s0,
                pressure: s.pressure(),
                target: s.target().pressure_scale,
                packing_fraction: s.packing_fraction(),
                residuals: *r,
                wall_seconds: wall0 + start.elapsed().as_secs_f64(),
            })
        };
        let stop = match relaxation {
            Relaxation::Damped => sim.run_to_equilibrium(segment, &mut report),
            Relaxation::Fire(fire) => sim.run_fire_to_equilibrium(fire, segment, &mut report),
        };
        let wall = wall0 + start.elapsed().as_secs_f64();
        match stop {
            StopReason::Equilibrium => {
                let steps = sim.steps() - s0;
                control.finish(stage, sim, steps, wall)?;
                return Ok((steps, wall));
            }
            StopReason::StepBudget { .. } if sim.steps() - s0 < max_steps => {
                if control.stop_requested() {
                    control.suspend(stage, sim, s0, wall)?;
                    return Err(ProtocolError::Interrupted {
                        stage: stage.to_string(),
                    });
                }
            }
            reason => {
                return Err(ProtocolError::NoEquilibrium {
                    stage: stage.to_string(),
                    reason,
                });
            }
        }
    }
}

/// Assemble a sample with `protocol` at `params.pressure`.
pub fn assemble(
    protocol: Protocol,
    params: &AssemblyParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Assembled, ProtocolError> {
    assemble_with(protocol, params, &mut Uninterrupted, progress)
}

/// [`assemble`] with its MD stages under a [`StageControl`] (resumable, interruptible).
pub fn assemble_with(
    protocol: Protocol,
    params: &AssemblyParams,
    control: &mut dyn StageControl,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Assembled, ProtocolError> {
    params.validate()?;
    let start = Instant::now();
    let mut rng = Rng::stream(params.seed, protocol as u64);
    if protocol == Protocol::C {
        let a = assemble_with(Protocol::A, params, control, progress)?;
        let mut c = vibrate_with(&a.sim, params, &mut rng, control, progress)?;
        c.record.total_steps += a.record.total_steps;
        c.record.wall_seconds = start.elapsed().as_secs_f64();
        return Ok(c);
    }
    let (cell, grains) = gas(params, &mut rng)?;
    let stages = assembly_stages(protocol, params);
    let first = &stages[0];
    let mut sim = Simulation::new(cell, grains, first.md(&params.md), first.target())?;
    // Grain labels carry no meaning: renumber once in Morton order (see the crate docs).
    sim.sort_spatially();
    let (mut steps, mut total) = (0, 0);
    for stage in &stages {
        steps = run_stage(&mut sim, stage, control, progress)?.0;
        total += steps;
    }
    let mu0 = first.friction;
    let rattler_rule = RattlerRule::of_friction(mu0);
    let record = make_record(
        protocol,
        params,
        &sim,
        rattler_rule,
        steps,
        total,
        start.elapsed().as_secs_f64(),
    );
    Ok(Assembled {
        sim,
        record,
        rattler_rule,
        rng,
    })
}

/// Protocol C from an equilibrated A state: scale coordinates and cell by λ
/// ([`AssemblyParams::dilation`], every contact opens), draw Maxwellian velocities, mix with
/// the elastic event-driven collider until [`AssemblyParams::mixing_collisions`] collisions per
/// grain, then compress with μ = [`AssemblyParams::friction`] to equilibrium at
/// [`AssemblyParams::pressure`], at the cap [`AssemblyParams::recompression_inertia`].
///
/// "Strongly dissipative collisions" (paper) means here: the grains start the compression at
/// rest (the hard-sphere velocities are discarded) and every contact carries the viscous normal
/// damping at ζ = `md.material.damping_ratio` (0.98 of critical by default), for which a binary
/// Hertz collision is nearly perfectly inelastic.
pub fn vibrate(
    a_state: &Simulation,
    params: &AssemblyParams,
    rng: &mut Rng,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Assembled, ProtocolError> {
    vibrate_with(a_state, params, rng, &mut Uninterrupted, progress)
}

/// [`vibrate`] with its MD stage under a [`StageControl`] (resumable, interruptible).
pub fn vibrate_with(
    a_state: &Simulation,
    params: &AssemblyParams,
    rng: &mut Rng,
    control: &mut dyn StageControl,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Assembled, ProtocolError> {
    params.validate()?;
    let start = Instant::now();
    let lambda = params.dilation;
    let g = a_state.grains();
    let cell = Cell::new(a_state.cell().lengths * lambda);
    let positions: Vec<DVec3> = g.positions.iter().map(|p| cell.wrap(*p * lambda)).collect();
    let kt = granpack_ed::reference_kt(&g.radii, &g.masses);
    let velocities = granpack_ed::maxwellian(&g.masses, kt, rng);
    let mixed = granpack_ed::mix(
        &cell,
        &positions,
        &g.radii,
        &g.masses,
        &velocities,
        params.mixing_collisions,
    )
    .map_err(GasError::Mixing)?;
    let grains = Grains::at_rest(mixed.positions, g.radii.clone(), &params.md.material);
    let stage = vibration_stage(params);
    let mut sim = Simulation::new(mixed.cell, grains, stage.md(&params.md), stage.target())?;
    // The mixing moved the grains away from the A state's order: renumber again.
    sim.sort_spatially();
    let (steps, _) = run_stage(&mut sim, &stage, control, progress)?;
    let record = make_record(
        Protocol::C,
        params,
        &sim,
        RattlerRule::Frictional,
        steps,
        steps,
        start.elapsed().as_secs_f64(),
    );
    Ok(Assembled {
        sim,
        record,
        rattler_rule: RattlerRule::Frictional,
        rng: rng.clone(),
    })
}

/// Build the record of an equilibrium state.
pub fn make_record(
    protocol: Protocol,
    params: &AssemblyParams,
    sim: &Simulation,
    rattler_rule: RattlerRule,
    steps: u64,
    total_steps: u64,
    wall_seconds: f64,
) -> Record {
    let residuals = sim.residuals();
    let stop = match residuals.worst(&sim.params().tolerances) {
        None => RecordStop::Equilibrium,
        Some(_) => RecordStop::StepBudget,
    };
    Record {
        protocol,
        grains: sim.grains().len(),
        seed: params.seed,
        pressure_pa: sim.target().pressure_scale,
        friction: sim.params().material.friction,
        measurements: measure(sim, rattler_rule),
        steps,
        total_steps,
        wall_seconds,
        stop_reason: stop,
        residuals,
    }
}
