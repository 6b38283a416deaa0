//! FIRE relaxation (`granpack_md::fire`): it ends on the driver's equilibrium criteria, and the
//! state it ends on is checked against references outside the driver — an O(N²) Hertz force sum
//! on every grain, and the analytic compression of an fcc crystal under a given pressure.

use glam::DVec3;
use granpack_core::{Cell, Grains, Material};
use granpack_md::{FireCell, FireParams, MdParams, Simulation, StopReason, StressTarget};

const R: f64 = 0.5e-3;
const P: f64 = 1e4;

/// An fcc crystal of `k³` cubic cells (4 k³ grains) of radius R, nearest neighbours a gap of
/// `gap` (relative) apart, each grain displaced by up to `jitter` R (deterministic).
fn fcc(k: usize, gap: f64, jitter: f64, m: &Material) -> (Cell, Grains) {
    let a_l = std::f64::consts::SQRT_2 * 2.0 * R * (1.0 + gap);
    let basis = [
        DVec3::ZERO,
        DVec3::new(0.5, 0.5, 0.0),
        DVec3::new(0.5, 0.0, 0.5),
        DVec3::new(0.0, 0.5, 0.5),
    ];
    let mut pos = Vec::new();
    let mut u = 12345u64;
    let mut next = || {
        u = u
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (u >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for x in 0..k {
        for y in 0..k {
            for z in 0..k {
                for b in basis {
                    let site = (DVec3::new(x as f64, y as f64, z as f64) + b) * a_l;
                    pos.push(site + DVec3::new(next(), next(), next()) * jitter * R);
                }
            }
        }
    }
    let n = pos.len();
    (
        Cell::cubic(k as f64 * a_l),
        Grains::at_rest(pos, vec![R; n], m),
    )
}

/// The fcc crystal of equal Hertz spheres under isotropic pressure `p`: each of the 6 contacts
/// per grain carries F with P = (1/3V) Σ_c F d = 2√2 F / d², and F = (4/3) E* √(R/2) δ^{3/2},
/// δ = 2R − d, 1/E* = 2(1 − ν²)/E. Returns δ (m), by bisection.
fn fcc_overlap(m: &Material, p: f64) -> f64 {
    let e_star = m.young_modulus / (2.0 * (1.0 - m.poisson_ratio * m.poisson_ratio));
    let excess = |delta: f64| {
        let d = 2.0 * R - delta;
        let f = 4.0 / 3.0 * e_star * (R / 2.0).sqrt() * delta.powf(1.5);
        2.0 * std::f64::consts::SQRT_2 * f / (d * d) - p
    };
    let (mut lo, mut hi) = (0.0, 0.01 * R);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if excess(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Largest net elastic Hertz force on a grain (N) from an O(N²) sum over all pairs with the
/// minimum image (the viscous part vanishes with the velocities), and the mean overlap of the
/// contacts (m).
fn brute_force(sim: &Simulation) -> (f64, f64) {
    let m = sim.params().material;
    let e_star = m.young_modulus / (2.0 * (1.0 - m.poisson_ratio * m.poisson_ratio));
    let g = sim.grains();
    let l = sim.cell().lengths;
    let n = g.len();
    let mut net = vec![DVec3::ZERO; n];
    let (mut sum, mut count) = (0.0, 0usize);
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
                sum += delta;
                count += 1;
            }
        }
    }
    let worst = net.iter().map(|f| f.length()).fold(0.0, f64::max);
    (worst, sum / count as f64)
}

fn frictionless() -> MdParams {
    let mut md = MdParams::default();
    md.material.friction = 0.0;
    md.max_inertia = 1e-3;
    md
}

fn relaxed(fire: Option<FireParams>, damping_ratio: f64) -> (Simulation, StopReason) {
    let mut md = frictionless();
    md.material.damping_ratio = damping_ratio;
    let (cell, g) = fcc(3, 2e-4, 2e-4, &md.material);
    let mut sim = Simulation::new(cell, g, md, StressTarget::isotropic(P)).unwrap();
    let stop = match fire {
        Some(f) => {
            f.validate().unwrap();
            sim.run_fire_to_equilibrium(&f, 400_000, &mut |_, _| {})
        }
        None => sim.run_to_equilibrium(400_000, &mut |_, _| {}),
    };
    (sim, stop)
}

#[test]
fn fire_ends_on_the_equilibrium_of_an_fcc_crystal_under_pressure() {
    let md = frictionless();
    let a = 2.0 * R;
    let delta = fcc_overlap(&md.material, P);
    let controller = FireParams {
        cell: FireCell::Controller,
        ..FireParams::default()
    };
    // Without contact damping (FIRE the only dissipation, as the assembly runs it) and with.
    // (The cell under its controller alone needs the contact damping: without it nothing
    // takes the cell's energy, and the stress error still rang at 0.73 after 400 000 steps.)
    for (fire, zeta) in [
        (FireParams::default(), 0.0),
        (FireParams::default(), 0.98),
        (controller, 0.98),
    ] {
        let (sim, stop) = relaxed(Some(fire), zeta);
        assert_eq!(stop, StopReason::Equilibrium, "{fire:?} ζ = {zeta}");
        // Every grain's net force from an independent all-pairs sum is within the tolerance.
        let (worst, mean_overlap) = brute_force(&sim);
        assert!(
            worst < md.tolerances.force * a * a * P,
            "{fire:?}: net force {worst:e} N"
        );
        // The overlap is Hertz's under P (stress within 1e-4 of P: δ within ≈ 1e-4 · 2/3; the
        // bound leaves a factor 3 for the spread of the overlaps around their mean).
        assert!(
            (mean_overlap / delta - 1.0).abs() < 2e-4,
            "{fire:?}: overlap {mean_overlap:e} m, Hertz {delta:e} m"
        );
        // The state's parameters are the run's: the time step is the Δt rule's again.
        assert_eq!(sim.dt(), sim.time_step());
        assert_eq!(sim.params().time_step_factor, md.time_step_factor);
    }
}

#[test]
fn fire_and_damped_runs_reach_the_same_crystal() {
    let (damped, s0) = relaxed(None, 0.98);
    let (fire, s1) = relaxed(Some(FireParams::default()), 0.0);
    assert_eq!(s0, StopReason::Equilibrium);
    assert_eq!(s1, StopReason::Equilibrium);
    let (phi0, phi1) = (damped.packing_fraction(), fire.packing_fraction());
    // Φ ∝ 1/d³ with d = 2R − δ: a stress within 1e-4 of P fixes δ to ≈ 7·10⁻⁵ of itself, so
    // Φ to ≈ 3 · 7·10⁻⁵ · δ/d ≈ 3·10⁻⁹ in each run (δ/d ≈ 1.3·10⁻⁵ at 10 kPa), far below 1e-7.
    assert!((phi1 / phi0 - 1.0).abs() < 1e-7, "{phi0} vs {phi1}");
    // Different paths (else the test would show nothing).
    assert_ne!(damped.steps(), fire.steps());
}

#[test]
fn fire_is_deterministic_and_bad_parameters_name_the_field() {
    let (a, _) = relaxed(Some(FireParams::default()), 0.0);
    let (b, _) = relaxed(Some(FireParams::default()), 0.0);
    assert_eq!(a.state(), b.state());
    for (p, field) in [
        (
            FireParams {
                alpha_start: 1.0,
                ..FireParams::default()
            },
            "fire.alpha_start",
        ),
        (
            FireParams {
                alpha_decay: 0.0,
                ..FireParams::default()
            },
            "fire.alpha_decay",
        ),
        (
            FireParams {
                time_step_growth: 0.9,
                ..FireParams::default()
            },
            "fire.time_step_growth",
        ),
        (
            FireParams {
                time_step_shrink: f64::NAN,
                ..FireParams::default()
            },
            "fire.time_step_shrink",
        ),
        (
            FireParams {
                max_time_step_factor: 0.5,
                ..FireParams::default()
            },
            "fire.max_time_step_factor",
        ),
    ] {
        assert_eq!(p.validate().unwrap_err().field, field);
    }
}
