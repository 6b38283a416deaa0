//! The cell's rate control (`MdParams::rate_cap`): the fixed cap never lets |ε̇| exceed
//! I_max √(aP/m); the proportional cap raises it only beyond its band of stress error, never
//! above the far inertia; both reach the target's equilibrium.

use glam::DVec3;
use granpack_core::{Cell, Grains, Material, Rng, strain_rate_for_inertia};
use granpack_md::{MdParams, RateCap, Simulation, StopReason, StressTarget};

const A: f64 = 1e-3;

/// A frictionless packing of `n` equal grains in equilibrium at `p` (random sequential
/// addition at Φ = 0.3, compressed at I_max = 3·10⁻³).
fn packing(n: usize, p: f64) -> Simulation {
    let edge = (n as f64 * std::f64::consts::PI / 6.0 * A * A * A / 0.3).cbrt();
    let cell = Cell::cubic(edge);
    let mut rng = Rng::new(3);
    let mut pos: Vec<DVec3> = Vec::new();
    while pos.len() < n {
        let q = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * edge;
        if pos.iter().all(|r| cell.branch(*r - q).length() > A) {
            pos.push(q);
        }
    }
    let material = Material {
        friction: 0.0,
        ..Material::default()
    };
    let g = Grains::at_rest(pos, vec![0.5 * A; n], &material);
    let params = MdParams {
        material,
        max_inertia: 3e-3,
        ..MdParams::default()
    };
    let mut sim = Simulation::new(cell, g, params, StressTarget::isotropic(p)).unwrap();
    let stop = sim.run_to_equilibrium(3_000_000, &mut |_, _| {});
    assert_eq!(stop, StopReason::Equilibrium, "{}", stop.describe());
    sim
}

/// Unload `base` to `p` with cap `max_inertia` and rule `rate_cap`, checking after every step
/// that each axis's strain rate is within the cap the rule allows at its current stress error
/// (computed here from the definition). Returns (steps, largest |ε̇| / fixed cap, final sim).
fn unload(
    base: &Simulation,
    p: f64,
    max_inertia: f64,
    rate_cap: RateCap,
) -> (u64, f64, Simulation) {
    let mut sim = base.clone();
    sim.set_params(MdParams {
        max_inertia,
        rate_cap,
        ..*sim.params()
    })
    .unwrap();
    sim.set_target(StressTarget::isotropic(p)).unwrap();
    let g = sim.grains();
    let cap = strain_rate_for_inertia(max_inertia, g.mean_mass(), g.mean_diameter(), p);
    let (band, far) = match rate_cap {
        RateCap::Fixed => (f64::INFINITY, max_inertia),
        RateCap::Proportional { band, far_inertia } => (band, far_inertia),
    };
    let s0 = sim.steps();
    let mut largest = 0.0f64;
    let mut travel = None;
    for _ in 0..2_000_000 {
        assert!(sim.step().is_none());
        let s = sim.stress();
        for a in 0..3 {
            let error = (p - s.col(a)[a]).abs() / p;
            let allowed = cap * (error / band).clamp(1.0, (far / max_inertia).max(1.0));
            let rate = sim.strain_rate()[a].abs();
            assert!(
                rate <= allowed * (1.0 + 1e-12),
                "axis {a}: {rate} > {allowed}"
            );
            largest = largest.max(rate / cap);
        }
        if travel.is_none() && (sim.pressure() - p).abs() < 1e-2 * p {
            travel = Some(sim.steps() - s0);
        }
        if sim.steps().is_multiple_of(50)
            && sim.residuals().worst(&sim.params().tolerances).is_none()
        {
            println!(
                "{rate_cap:?}: {} steps, {travel:?} to 1 % of the target",
                sim.steps() - s0
            );
            return (sim.steps() - s0, largest, sim);
        }
    }
    panic!("no equilibrium after 2e6 steps");
}

#[test]
fn proportional_cap_raises_the_rate_only_far_from_the_target() {
    let p0 = 1e5;
    let base = packing(60, p0);
    let p = p0 / 10.0;
    let (fixed_steps, fixed_max, fixed) = unload(&base, p, 1e-4, RateCap::Fixed);
    let rule = RateCap::Proportional {
        band: 0.1,
        far_inertia: 1e-3,
    };
    let (prop_steps, prop_max, prop) = unload(&base, p, 1e-4, rule);
    println!(
        "fixed: {fixed_steps} steps, max rate/cap {fixed_max:.2}; proportional: {prop_steps} steps, max {prop_max:.2}"
    );
    // The fixed run travels at its cap; the proportional one goes faster (up to 10x) far from
    // the target. (Whether that saves steps depends on how much of the stage is travel: here,
    // N = 60 at 10⁻⁴, it is mostly the approach; see `cargo xtask cost-table`.)
    assert!(fixed_max > 0.99 && fixed_max <= 1.0 + 1e-12, "{fixed_max}");
    assert!(prop_max > 2.0, "{prop_max}");
    // Both are in equilibrium at the target.
    for sim in [&fixed, &prop] {
        for a in 0..3 {
            assert!((sim.stress().col(a)[a] - p).abs() < 1e-4 * p);
        }
    }
}

#[test]
fn bad_rate_cap_is_refused_with_the_field_name() {
    for (rule, field) in [
        (
            RateCap::Proportional {
                band: 0.0,
                far_inertia: 1e-3,
            },
            "rate_cap.band",
        ),
        (
            RateCap::Proportional {
                band: 0.1,
                far_inertia: f64::NAN,
            },
            "rate_cap.far_inertia",
        ),
    ] {
        let p = MdParams {
            rate_cap: rule,
            ..MdParams::default()
        };
        let e = p.validate().unwrap_err();
        assert_eq!(e.field, field);
    }
    // And it round-trips through JSON by name.
    let p = MdParams {
        rate_cap: RateCap::Proportional {
            band: 0.1,
            far_inertia: 1e-3,
        },
        ..MdParams::default()
    };
    let text = serde_json::to_string(&p).unwrap();
    assert!(
        text.contains(r#""rate_cap":{"proportional":{"band":0.1,"far_inertia":0.001}}"#),
        "{text}"
    );
    assert_eq!(serde_json::from_str::<MdParams>(&text).unwrap(), p);
    let fixed = serde_json::to_string(&MdParams::default()).unwrap();
    assert!(fixed.contains(r#""rate_cap":"fixed""#), "{fixed}");
}
