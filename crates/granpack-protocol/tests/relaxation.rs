//! The opt-in FIRE relaxation of the frictionless assembly stage
//! ([`AssemblyParams::frictionless_relaxation`]): the default leaves the serialized parameters
//! (job manifests, checkpoint metadata) byte-identical, and a FIRE-assembled A state is in
//! equilibrium by an all-pairs force sum that does not use the driver.

use glam::DVec3;
use granpack_md::{FireCell, FireParams};
use granpack_protocol::{
    AssemblyParams, Protocol, Relaxation, Uninterrupted, assemble, gas, relax_with,
};

#[test]
fn the_default_is_not_serialized_and_old_parameters_read_back_equal() {
    let d = AssemblyParams::default();
    let json = serde_json::to_string(&d).unwrap();
    assert!(!json.contains("frictionless_relaxation"), "{json}");
    // Parameters written before the field existed (the same JSON) read as the default.
    let old: AssemblyParams = serde_json::from_str(&json).unwrap();
    assert_eq!(old, d);
    assert_eq!(old.frictionless_relaxation, Relaxation::Damped);
    // A FIRE choice is written and read back.
    let fire = AssemblyParams {
        frictionless_relaxation: Relaxation::Fire(FireParams {
            cell: FireCell::Controller,
            ..FireParams::default()
        }),
        ..AssemblyParams::default()
    };
    let json = serde_json::to_string(&fire).unwrap();
    assert!(
        json.contains("\"frictionless_relaxation\":{\"fire\":"),
        "{json}"
    );
    assert_eq!(serde_json::from_str::<AssemblyParams>(&json).unwrap(), fire);
    // Missing FIRE fields take their defaults.
    let short: AssemblyParams =
        serde_json::from_str(r#"{"frictionless_relaxation":{"fire":{}}}"#).unwrap();
    assert_eq!(
        short.frictionless_relaxation,
        Relaxation::Fire(FireParams::default())
    );
}

#[test]
fn bad_relaxations_name_the_field() {
    assert_eq!(
        "fire".parse::<Relaxation>().unwrap(),
        Relaxation::Fire(FireParams::default())
    );
    assert_eq!("damped".parse::<Relaxation>().unwrap(), Relaxation::Damped);
    let e = "quick".parse::<Relaxation>().unwrap_err();
    assert_eq!(e.field, "frictionless_relaxation");
    let p = AssemblyParams {
        frictionless_relaxation: Relaxation::Fire(FireParams {
            alpha_start: 0.0,
            ..FireParams::default()
        }),
        ..AssemblyParams::default()
    };
    assert_eq!(p.validate().unwrap_err().field, "fire.alpha_start");
}

/// Largest net elastic Hertz force (N) on a grain of the force-carrying backbone, all from an
/// O(N²) minimum-image sum: contacts whose Hertz force exceeds `threshold` (N), grains with
/// fewer than 4 of them (the frictionless rule) removed recursively.
fn worst_net_force(sim: &granpack_md::Simulation, threshold: f64) -> f64 {
    let m = sim.params().material;
    let e_star = m.young_modulus / (2.0 * (1.0 - m.poisson_ratio * m.poisson_ratio));
    let g = sim.grains();
    let l = sim.cell().lengths;
    let n = g.len();
    let mut net = vec![DVec3::ZERO; n];
    let mut carrying = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let mut d = g.positions[j] - g.positions[i];
            d -= l * (d / l).round();
            let r_sum = g.radii[i] + g.radii[j];
            let delta = r_sum - d.length();
            if delta > 0.0 {
                let r_star = g.radii[i] * g.radii[j] / r_sum;
                let f = 4.0 / 3.0 * e_star * r_star.sqrt() * delta.powf(1.5);
                let nrm = d / d.length();
                net[i] -= nrm * f;
                net[j] += nrm * f;
                if f > threshold {
                    carrying.push((i, j));
                }
            }
        }
    }
    let mut alive = vec![true; n];
    loop {
        let mut count = vec![0usize; n];
        for &(i, j) in &carrying {
            if alive[i] && alive[j] {
                count[i] += 1;
                count[j] += 1;
            }
        }
        let removed: Vec<usize> = (0..n).filter(|&i| alive[i] && count[i] < 4).collect();
        if removed.is_empty() {
            break;
        }
        removed.into_iter().for_each(|i| alive[i] = false);
    }
    (0..n)
        .filter(|&i| alive[i])
        .map(|i| net[i].length())
        .fold(0.0, f64::max)
}

/// Protocol A's frictionless stage as `assemble` runs it with FIRE (μ = 0, no contact
/// damping), on its own so that the state is the frictionless one.
fn frictionless_stage(params: &AssemblyParams) -> granpack_md::Simulation {
    let mut rng = granpack_core::Rng::stream(params.seed, Protocol::A as u64);
    let (cell, grains) = gas(params, &mut rng).unwrap();
    let mut md = params.md;
    md.material.friction = 0.0;
    md.material.damping_ratio = 0.0;
    md.max_inertia = params.assembly_inertia;
    let target = granpack_md::StressTarget::isotropic(params.pressure);
    let mut sim = granpack_md::Simulation::new(cell, grains, md, target).unwrap();
    sim.sort_spatially();
    relax_with(
        &mut sim,
        "A: compress gas, mu=0",
        params.max_steps,
        &params.frictionless_relaxation,
        &mut Uninterrupted,
        &mut |_| {},
    )
    .unwrap();
    sim
}

#[test]
fn a_fire_relaxed_frictionless_packing_is_in_equilibrium_by_an_all_pairs_sum() {
    let params = AssemblyParams {
        grains: 120,
        seed: 2,
        frictionless_relaxation: Relaxation::Fire(FireParams::default()),
        ..AssemblyParams::default()
    };
    let sim = frictionless_stage(&params);
    let a = params.diameter;
    let tol = params.md.tolerances.force * a * a * params.pressure;
    let worst = worst_net_force(&sim, tol);
    assert!(worst < tol, "net force {worst:e} N > {tol:e} N");
    assert!((sim.pressure() / params.pressure - 1.0).abs() < params.md.tolerances.stress);
}

#[test]
fn a_fire_assembled_a_state_carries_the_default_parameters() {
    let params = AssemblyParams {
        grains: 60,
        seed: 4,
        frictionless_relaxation: Relaxation::Fire(FireParams::default()),
        ..AssemblyParams::default()
    };
    let out = assemble(Protocol::A, &params, &mut |_| {}).unwrap();
    assert_eq!(out.record.stop_reason, "equilibrium");
    // FIRE changes only the velocities, and the contact damping it ran without is back.
    let mut md = params.md;
    md.material.friction = params.friction;
    md.max_inertia = params.assembly_inertia;
    assert_eq!(*out.sim.params(), md);
}
