//! The stages of the benchmark builder (module docs of `jammed`, steps 1–4): the hard-sphere
//! gas, the frictionless compression, tiling, growth to the target pressure and the frictional
//! settle.

use super::*;

pub(crate) fn build_untiled(
    params: &JammedParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Jammed, ProtocolError> {
    let start = Instant::now();
    let cpu0 = thread_cpu_seconds();
    let base = MdParams::default();
    let material = base.material;
    let n = params.grains;
    let radii = vec![0.5 * params.diameter; n];
    let proto = Grains::at_rest(vec![glam::DVec3::ZERO; n], radii.clone(), &material);
    let mut rng = Rng::new(params.seed);
    let grow = granpack_ed::GrowParams {
        growth_rate: params.growth_rate,
        ..granpack_ed::GrowParams::default()
    };
    let mut target = params.gas_packing_fraction;
    let gas = loop {
        match granpack_ed::grow_gas_with(&proto.radii, &proto.masses, target, &grow, &mut rng) {
            Ok(g) => break g,
            Err(granpack_ed::EdError::TargetUnreachable { .. })
                if target > params.gas_packing_fraction - 0.01 * GAS_RETRIES as f64 + 1e-9 =>
            {
                target -= 0.01;
            }
            Err(e) => return Err(GasError::Growth(e).into()),
        }
    };
    let (cell, positions, gas_phi, gas_z, extra) = if params.gas_pressure > 0.0 {
        grow_to_pressure(&gas, &proto.radii, &proto.masses, params)?
    } else {
        (
            gas.cell,
            gas.positions.clone(),
            gas.report.packing_fraction,
            if gas.report.reduced_pressure.is_finite() {
                gas.report.reduced_pressure
            } else {
                0.0
            },
            0.0,
        )
    };
    let gas_seconds = start.elapsed().as_secs_f64();
    let gas_collisions = gas.report.collisions_per_grain + extra;

    let grains = Grains::at_rest(positions, radii, &material);
    let p_assembly = params.pressure.max(params.assembly_pressure);
    let mut sim = Simulation::new(
        cell,
        grains,
        params.md(BuildPhase::Frictionless),
        StressTarget::isotropic(p_assembly),
    )?;
    sim.sort_spatially();
    let (mut compress_steps, mut compress_seconds) = settle(
        &mut sim,
        &format!("jammed: compress to {p_assembly:e} Pa, mu=0"),
        params.max_steps,
        params.max_rattler_fraction,
        params.quench,
        progress,
    )?;
    if p_assembly != params.pressure {
        sim.set_target(StressTarget::isotropic(params.pressure))?;
        let (s, t) = settle(
            &mut sim,
            &format!("jammed: decompress to {:e} Pa, mu=0", params.pressure),
            params.max_steps,
            params.max_rattler_fraction,
            params.quench,
            progress,
        )?;
        compress_steps += s;
        compress_seconds += t;
    }
    let residuals_frictionless = sim.residuals();
    let frictionless = measure(&sim, false);

    // Friction on, production numerics, loose tolerances kept; the frictional rattler rule now
    // counts grains held by 2–3 contacts.
    sim.set_params(params.md(BuildPhase::Frictional))?;
    let (friction_steps, friction_seconds) = if sim.residuals().worst(&params.tolerances).is_some()
    {
        let stage = format!("jammed: set mu={}", params.friction);
        settle(
            &mut sim,
            &stage,
            params.max_steps,
            params.max_rattler_fraction,
            params.quench,
            progress,
        )?
    } else {
        (0, 0.0)
    };
    let residuals = sim.residuals();
    sim.set_params(params.md(BuildPhase::Handover))?;
    sim.freeze();
    let report = JammedReport {
        key: params.cache_key(),
        gas_packing_fraction: gas_phi,
        gas_reduced_pressure: gas_z,
        gas_collisions_per_grain: gas_collisions,
        gas_seconds,
        compress_steps,
        compress_seconds,
        friction_steps,
        friction_seconds,
        total_seconds: start.elapsed().as_secs_f64(),
        cpu_seconds: thread_cpu_seconds() - cpu0,
        packing_fraction: sim.packing_fraction(),
        pressure: sim.pressure(),
        contacts: sim.contact_count(),
        coordination: 2.0 * sim.contact_count() as f64 / n as f64,
        backbone_coordination: frictionless.backbone_coordination,
        rattler_fraction: frictionless.rattler_fraction,
        residuals_frictionless,
        residuals,
        tiles: 1,
        tile_steps: 0,
        tile_seconds: 0.0,
    };
    Ok(Jammed { sim, report, rng })
}

/// `params.tiles`³ periodic copies of the built state `base` (of `params.base()`), then
/// re-equilibrated with friction (the copies start with fresh contacts: their normal forces
/// are the base's, their tangential forces zero).
pub(crate) fn tile(
    base: &Simulation,
    base_report: &JammedReport,
    rng: Rng,
    params: &JammedParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Jammed, ProtocolError> {
    let start = Instant::now();
    let cpu0 = thread_cpu_seconds();
    let k = params.tiles;
    let l = base.cell().lengths;
    let g = base.grains();
    let mut positions = Vec::with_capacity(params.grains);
    let mut radii = Vec::with_capacity(params.grains);
    for a in 0..k {
        for b in 0..k {
            for c in 0..k {
                let shift = glam::DVec3::new(a as f64, b as f64, c as f64) * l;
                positions.extend(g.positions.iter().map(|p| *p + shift));
                radii.extend_from_slice(&g.radii);
            }
        }
    }
    let md = params.md(BuildPhase::Frictional);
    let grains = Grains::at_rest(positions, radii, &md.material);
    let mut sim = Simulation::new(
        Cell::new(l * k as f64),
        grains,
        md,
        StressTarget::isotropic(params.pressure),
    )?;
    // The copies are numbered tile by tile; renumber the whole cell in Morton order.
    sim.sort_spatially();
    let (tile_steps, tile_seconds) = settle(
        &mut sim,
        &format!("jammed: {k}x{k}x{k} tiles, mu={}", params.friction),
        params.max_steps,
        params.max_rattler_fraction,
        params.quench,
        progress,
    )?;
    let residuals = sim.residuals();
    sim.set_params(params.md(BuildPhase::Handover))?;
    sim.freeze();
    let n = params.grains;
    let report = JammedReport {
        key: params.cache_key(),
        total_seconds: base_report.total_seconds + start.elapsed().as_secs_f64(),
        cpu_seconds: base_report.cpu_seconds + thread_cpu_seconds() - cpu0,
        packing_fraction: sim.packing_fraction(),
        pressure: sim.pressure(),
        contacts: sim.contact_count(),
        coordination: 2.0 * sim.contact_count() as f64 / n as f64,
        residuals,
        tiles: k,
        tile_steps,
        tile_seconds,
        ..base_report.clone()
    };
    Ok(Jammed { sim, report, rng })
}

/// Continue the Lubachevsky–Stillinger growth of `gas` (grains of full radii `radii`) until the
/// reduced pressure Z = PV/(NkT), measured over windows of two collisions per grain, reaches
/// `params.gas_pressure` (or the event budget runs out). Returns the cell and positions scaled
/// so that the grains have exactly `radii` again, the packing fraction, the last Z and the
/// collisions per grain spent.
///
/// The collider only grows radii up to their "full size", so it is given radii 2 % larger
/// than `radii` and a starting scale of 1/1.02 (packing fraction 0.68 at full size, beyond
/// any random packing: the growth always stops on Z first).
pub(crate) fn grow_to_pressure(
    gas: &granpack_ed::GasState,
    radii: &[f64],
    masses: &[f64],
    params: &JammedParams,
) -> Result<(Cell, Vec<glam::DVec3>, f64, f64, f64), ProtocolError> {
    let ed = |e: granpack_ed::EdError| ProtocolError::from(GasError::GrowthToPressure(e));
    let n = radii.len();
    let over = 1.02;
    let big: Vec<f64> = radii.iter().map(|r| r * over).collect();
    let kt = granpack_ed::reference_kt(radii, masses);
    let mean_d = 2.0 * big.iter().sum::<f64>() / n as f64;
    let mean_m = masses.iter().sum::<f64>() / n as f64;
    let rate = params.growth_rate * (kt / mean_m).sqrt() / mean_d;
    let mut c = granpack_ed::Collider::with_growth(
        &gas.cell,
        &gas.positions,
        &big,
        masses,
        &gas.velocities,
        &granpack_ed::ColliderParams::default(),
        1.0 / over,
        rate,
    )
    .map_err(ed)?;
    let target_ke = 1.5 * n as f64 * kt;
    c.scale_velocities((target_ke / c.kinetic_energy()).sqrt());
    let window = n as u64;
    let budget = (params.gas_max_collisions_per_grain * n as f64 / 2.0).ceil() as u64;
    let z = loop {
        let t_end = c.time() + (1.0 - c.scale()) / c.growth_rate();
        let (t0, v0, ke0) = (c.time(), c.virial(), c.kinetic_energy());
        c.run(c.collisions() + window, t_end, u64::MAX);
        let dt = c.time() - t0;
        let kt_win = (ke0 + c.kinetic_energy()) / (3.0 * n as f64);
        let z = 1.0 + (c.virial() - v0) / (3.0 * n as f64 * kt_win * dt);
        // NaN (no time elapsed) also stops.
        let reached = z.is_nan() || z >= params.gas_pressure;
        if reached || c.collisions() >= budget || c.scale() >= 1.0 {
            break z;
        }
        let s = c.scale();
        c.scale_velocities((target_ke / c.kinetic_energy()).sqrt());
        c.set_growth(s, rate);
    };
    let s = c.scale();
    c.set_growth(s, 0.0);
    let shrink = 1.0 / (over * s);
    let cell = Cell::new(gas.cell.lengths * shrink);
    let positions = c
        .positions()
        .iter()
        .map(|p| cell.wrap(*p * shrink))
        .collect();
    let phi = c.packing_fraction();
    Ok((
        cell,
        positions,
        phi,
        z,
        2.0 * c.collisions() as f64 / n as f64,
    ))
}

/// CPU time (s) of the calling thread ([`granpack_core::cpu::thread_cpu_seconds`]); NaN where
/// it is unavailable.
fn thread_cpu_seconds() -> f64 {
    granpack_core::cpu::thread_cpu_seconds().unwrap_or(f64::NAN)
}

/// Fraction of rattlers of `sim` by the rule of its current friction (2 contacts with
/// friction, 4 without), contacts counting when F_N > tolerance · a² P.
pub(crate) fn rattler_fraction(sim: &Simulation) -> f64 {
    let a = sim.mean_diameter();
    let threshold = sim.params().tolerances.force * a * a * sim.target().pressure_scale;
    let r = sim.rattlers(threshold);
    r.iter().filter(|&&x| x).count() as f64 / r.len() as f64
}

/// Run until the tolerances hold **and** at most `max_rattlers` of the grains are rattlers.
///
/// The second condition matters: the residuals exclude rattlers, so a compression that has
/// reached the pressure dynamically, with too few force-carrying contacts for a frictionless
/// backbone (z < 6 after the 4-contact rule), counts every grain as a rattler and would pass
/// the force and kinetic criteria trivially.
pub(crate) fn settle(
    sim: &mut Simulation,
    stage: &str,
    max_steps: u64,
    max_rattlers: f64,
    quench: bool,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(u64, f64), ProtocolError> {
    let start = Instant::now();
    let s0 = sim.steps();
    let tol = sim.params().tolerances;
    let interval = sim.params().check_interval;
    loop {
        let r = sim.residuals();
        let done = sim.steps() - s0;
        progress(&Progress {
            stage,
            steps: done,
            pressure: sim.pressure(),
            target: sim.target().pressure_scale,
            packing_fraction: sim.packing_fraction(),
            residuals: r,
            wall_seconds: start.elapsed().as_secs_f64(),
        });
        let worst = r.worst(&tol);
        let f0 = rattler_fraction(sim);
        if worst.is_none() && f0 <= max_rattlers {
            return Ok((done, start.elapsed().as_secs_f64()));
        }
        if done >= max_steps {
            let (criterion, value, tolerance) =
                worst.unwrap_or((granpack_md::Criterion::Force, r.force, tol.force));
            return Err(ProtocolError::NoEquilibrium {
                stage: format!("{stage} (rattler fraction {f0:.3}, allowed {max_rattlers})"),
                reason: StopReason::StepBudget {
                    criterion,
                    value,
                    tolerance,
                },
            });
        }
        for _ in 0..interval {
            if let Some(reason) = sim.step() {
                return Err(ProtocolError::NoEquilibrium {
                    stage: stage.to_string(),
                    reason,
                });
            }
            if quench {
                let g = sim.grains();
                let power: f64 = sim
                    .forces()
                    .iter()
                    .zip(&g.velocities)
                    .map(|(f, v)| f.dot(*v))
                    .sum();
                if power < 0.0 {
                    sim.freeze();
                }
            }
        }
    }
}
