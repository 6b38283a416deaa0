//! Measurement tool of `docs/relaxation.md`: protocol A's frictionless compression with each
//! relaxation, same seeds, then the μ = 0.3 re-equilibration; one JSON line per run with the
//! stage steps and CPU-s, Φ, z*, pressure, residuals and the moduli B, G of both states.
//! `cargo run --release -p granpack-protocol --example relaxation -- N SEEDS RELAXATIONS`
//! e.g. `-- 400 1,2,3 damped,fire,fire-cell`.

use granpack_core::Rng;
use granpack_core::cpu::thread_cpu_seconds;
use granpack_md::{FireCell, FireParams, Simulation, StressTarget};
use granpack_protocol::{
    AssemblyParams, Protocol, Relaxation, Uninterrupted, equilibrate, gas, measure, moduli,
    options_for, relax_with,
};

/// `damped`, or `fire` with optional suffixes `-cell` (the cell in the power test) and
/// `-dtC` (largest c_Δt C, e.g. `-dt0.1`: no growth); `-z0` (in [`zero_damping`]) runs the
/// stage without contact damping.
fn relaxation(name: &str) -> Relaxation {
    if name == "damped" || name == "approach-fire" {
        return Relaxation::Damped;
    }
    let mut fire = FireParams::default();
    for part in name.split('-').skip(1) {
        if part == "cell" {
            fire.cell = FireCell::Included;
        } else if part == "z0" {
        } else if let Some(c) = part.strip_prefix("dt") {
            fire.max_time_step_factor = c.parse().unwrap();
        } else {
            panic!("unknown relaxation {name}");
        }
    }
    fire.validate().unwrap();
    Relaxation::Fire(fire)
}

/// Whether the variant runs the frictionless stage without contact damping.
fn zero_damping(name: &str) -> bool {
    name.split('-').any(|p| p == "z0")
}

fn state_json(sim: &Simulation, frictional: bool) -> serde_json::Value {
    let m = measure(sim, frictional);
    let b_g = moduli(sim, &m, &options_for(sim, frictional))
        .map(|r| (r.bulk_pa, r.shear_pa))
        .unwrap_or((f64::NAN, f64::NAN));
    serde_json::json!({
        "phi": m.packing_fraction,
        "z_star": m.backbone_coordination,
        "z": m.coordination,
        "rattlers": m.rattler_fraction,
        "pressure": m.measured_pressure_pa,
        "residuals": sim.residuals(),
        "bulk": b_g.0,
        "shear": b_g.1,
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let grains: usize = args[1].parse().unwrap();
    let seeds: Vec<u64> = args[2].split(',').map(|s| s.parse().unwrap()).collect();
    let names: Vec<&str> = args[3].split(',').collect();
    for &seed in &seeds {
        for name in &names {
            let params = AssemblyParams {
                grains,
                seed,
                frictionless_relaxation: relaxation(name),
                ..AssemblyParams::default()
            };
            // The first stage of `assemble_with` for protocol A.
            let mut rng = Rng::stream(params.seed, Protocol::A as u64);
            let (cell, g) = gas(&params, &mut rng).unwrap();
            let mut md = params.md;
            md.material.friction = 0.0;
            md.max_inertia = params.assembly_inertia;
            if zero_damping(name) {
                md.material.damping_ratio = 0.0;
            }
            let mut sim =
                Simulation::new(cell, g, md, StressTarget::isotropic(params.pressure)).unwrap();
            sim.sort_spatially();
            let mut first_within = None;
            let c0 = thread_cpu_seconds().unwrap_or(0.0);
            // `approach-fire`: the damped run's own segments until the pressure first comes
            // within 1 % of the target (the travel, bit for bit the damped run's), then FIRE
            // without contact damping for the approach.
            let mut travel = 0;
            let mut fire_approach = false;
            if *name == "approach-fire" {
                // The segments of `relax_with` (20 checks), so that the damped prefix is the
                // damped run's; the pressure is looked at once per segment.
                let poll = 20 * sim.params().check_interval;
                let s0 = sim.steps();
                loop {
                    match sim.run_to_equilibrium(poll, &mut |_, _| {}) {
                        granpack_md::StopReason::Equilibrium => break,
                        granpack_md::StopReason::StepBudget { .. } => {}
                        other => panic!("seed {seed}, approach-fire travel: {other:?}"),
                    }
                    if (sim.pressure() / params.pressure - 1.0).abs() < 0.01 {
                        fire_approach = true;
                        break;
                    }
                }
                travel = sim.steps() - s0;
                first_within = Some(travel);
                if fire_approach {
                    sim.set_damping_ratio(0.0).unwrap();
                }
            }
            let approach = if fire_approach {
                relaxation("fire-cell-dt0.3")
            } else {
                params.frictionless_relaxation
            };
            let (s1, _) = relax_with(
                &mut sim,
                "A: compress gas, mu=0",
                params.max_steps,
                &approach,
                &mut Uninterrupted,
                &mut |p| {
                    if first_within.is_none() && (p.pressure / p.target - 1.0).abs() < 0.01 {
                        first_within = Some(p.steps);
                    }
                },
            )
            .unwrap();
            let s1 = s1 + travel;
            let c1 = thread_cpu_seconds().unwrap_or(0.0);
            let cz = thread_cpu_seconds().unwrap_or(0.0);
            let mut zeta_steps = 0;
            if zero_damping(name) || fire_approach {
                sim.set_damping_ratio(params.md.material.damping_ratio)
                    .unwrap();
                zeta_steps = equilibrate(&mut sim, "A: set damping", params.max_steps, &mut |_| {})
                    .unwrap()
                    .0;
            }
            let c1 = c1 + thread_cpu_seconds().unwrap_or(0.0) - cz;
            let frictionless = state_json(&sim, false);
            sim.set_friction(params.friction).unwrap();
            let c2 = thread_cpu_seconds().unwrap_or(0.0);
            let (s2, _) =
                equilibrate(&mut sim, "A: set mu=0.3", params.max_steps, &mut |_| {}).unwrap();
            let c3 = thread_cpu_seconds().unwrap_or(0.0);
            let frictional = state_json(&sim, true);
            let line = serde_json::json!({
                "grains": grains, "seed": seed, "relaxation": name,
                "mu0_steps": s1 + zeta_steps, "zeta_steps": zeta_steps, "mu0_cpu_s": c1 - c0, "mu0_first_within_1pc": first_within,
                "mu03_steps": s2, "mu03_cpu_s": c3 - c2,
                "mu0_state": frictionless, "mu03_state": frictional,
            });
            println!("{line}");
        }
    }
}
