//! Unit and property tests of the contact law. Every reference is analytic (closed-form Hertz
//! and Mindlin expressions, finite differences, quadratures, exact rotations), not a rerun of
//! this code with other inputs.

use super::*;
use glam::DQuat;
use proptest::prelude::*;

mod elata_berryman;
mod lanes;
mod symmetry;

const EPS: f64 = f64::EPSILON;

fn glass() -> Material {
    Material::default()
}

fn params(friction: f64, damping_ratio: f64, tangential: TangentialUpdate) -> ContactParams {
    ContactParams {
        friction,
        damping_ratio,
        tangential,
        ..ContactParams::from_material(&glass())
    }
}

/// Analytic K_N = 2E*√(R*h) written out independently of the crate's helpers.
fn analytic_kn(e_star: f64, ri: f64, rj: f64, h: f64) -> f64 {
    let r_star = ri * rj / (ri + rj);
    2.0 * e_star * (r_star * h).sqrt()
}

fn pair_at(n: DVec3, ri: f64, rj: f64, h: f64) -> PairState {
    PairState {
        branch: n * (ri + rj - h),
        radius_i: ri,
        radius_j: rj,
        effective_mass: 1e-6,
        ..PairState::default()
    }
}

fn tangential_part(out: &ContactOutput) -> DVec3 {
    out.force - out.normal_force * out.normal
}

// ---------------------------------------------------------------- Hertz -------------------

#[test]
fn hertz_force_is_paper_eq_1_for_equal_spheres() {
    let m = glass();
    let e_tilde = m.young_modulus / (1.0 - m.poisson_ratio * m.poisson_ratio);
    for &a in &[1e-4_f64, 1e-3, 2e-2] {
        for &x in &[1e-6_f64, 1e-4, 1e-2] {
            let h = x * a;
            let paper = e_tilde * a.sqrt() / 3.0 * h.powf(1.5);
            let f = hertz_force(e_tilde / 2.0, a / 4.0, h);
            assert!(
                (f / paper - 1.0).abs() < 1e-13,
                "a={a} h={h}: {f} vs {paper}"
            );
            // the full law gives the same elastic force for a pair of beads of diameter a
            let out = evaluate(
                &params(0.3, 0.98, TangentialUpdate::EnergyConsistent),
                &pair_at(DVec3::X, a / 2.0, a / 2.0, h),
                1e-8,
                &mut ContactHistory::default(),
            )
            .unwrap();
            // h is recomputed from d = a − h, hence a round-off of order ε a/h
            let tol = 1e-13 + 4.0 * EPS * a / h;
            assert!((out.elastic_normal_force / paper - 1.0).abs() < tol);
            assert!((out.deflection / h - 1.0).abs() < tol);
        }
    }
    assert_eq!(hertz_force(1e9, 1e-3, 0.0), 0.0);
    assert_eq!(hertz_force(1e9, 1e-3, -1e-6), 0.0);
    assert_eq!(hertz_stiffness(1e9, 1e-3, -1e-6), 0.0);
    assert_eq!(hertz_energy(1e9, 1e-3, -1e-6), 0.0);
}

#[test]
fn hertz_stiffness_is_the_derivative_of_the_force() {
    let e_star = glass().effective_modulus();
    for &(r, h) in &[(2.5e-4, 1e-8), (2.5e-4, 1e-6), (1e-3, 3e-5), (1e-5, 1e-7)] {
        let dh = 1e-4 * h;
        let fd = (hertz_force(e_star, r, h + dh) - hertz_force(e_star, r, h - dh)) / (2.0 * dh);
        let k = hertz_stiffness(e_star, r, h);
        // truncation (dh/h)²/16 ≈ 6·10⁻¹⁰, round-off ε h/dh ≈ 2·10⁻¹²
        assert!((k / fd - 1.0).abs() < 1e-8, "r={r} h={h}: K={k} fd={fd}");
        // K_N = (3/2) F_N / h (SPEC §2)
        assert!((k / (1.5 * hertz_force(e_star, r, h) / h) - 1.0).abs() < 1e-14);
    }
}

#[test]
fn hertz_energy_is_the_integral_of_the_force() {
    let e_star = glass().effective_modulus();
    for &(r, h) in &[(2.5e-4, 1e-6), (1e-3, 1e-4), (1e-5, 2e-8)] {
        // composite Simpson, 20000 intervals; the h^{3/2} singularity at 0 limits it to
        // O(N^{-5/2}) ≈ 10⁻¹¹ relative
        let n = 20_000;
        let step = h / n as f64;
        let mut sum = hertz_force(e_star, r, 0.0) + hertz_force(e_star, r, h);
        for k in 1..n {
            let w = if k % 2 == 1 { 4.0 } else { 2.0 };
            sum += w * hertz_force(e_star, r, k as f64 * step);
        }
        let simpson = sum * step / 3.0;
        let u = hertz_energy(e_star, r, h);
        assert!(
            (u / simpson - 1.0).abs() < 1e-9,
            "r={r} h={h}: {u} vs {simpson}"
        );
        // closed form (8/15) E* √R* h^{5/2}
        assert!((u / (8.0 / 15.0 * e_star * r.sqrt() * h.powf(2.5)) - 1.0).abs() < 1e-13);
    }
}

#[test]
fn params_from_glass() {
    let p = ContactParams::from_material(&glass());
    // E* = Ẽ/2 = 70 GPa / (2 (1 − 0.09)), α_T = 2(0.7)/(1.7)
    assert!((p.effective_modulus / (70e9 / (2.0 * 0.91)) - 1.0).abs() < 1e-14);
    assert!((p.stiffness_ratio - 1.4 / 1.7).abs() < 1e-15);
    assert_eq!((p.friction, p.damping_ratio), (0.3, 0.98));
    assert_eq!(p.tangential, TangentialUpdate::EnergyConsistent);
    assert_eq!(p.with_friction(0.0).friction, 0.0);
    assert_eq!(
        p.with_tangential(TangentialUpdate::Plain).tangential,
        TangentialUpdate::Plain
    );
}

#[test]
fn stiffnesses_of_an_unequal_pair() {
    let p = params(0.3, 0.0, TangentialUpdate::EnergyConsistent);
    let (ri, rj, h) = (0.3e-3, 0.7e-3, 2e-6);
    let n = DVec3::new(1.0, -2.0, 0.5).normalize();
    let out = evaluate(
        &p,
        &pair_at(n, ri, rj, h),
        1e-8,
        &mut ContactHistory::default(),
    )
    .unwrap();
    let kn = analytic_kn(p.effective_modulus, ri, rj, h);
    let tol = 1e-13 + 4.0 * EPS * (ri + rj) / h;
    assert!((out.normal_stiffness / kn - 1.0).abs() < tol);
    assert!((out.tangential_stiffness / (p.stiffness_ratio * kn) - 1.0).abs() < tol);
    assert!((out.elastic_normal_force / (2.0 / 3.0 * kn * h) - 1.0).abs() < tol);
    assert!((out.normal - n).length() < 4.0 * EPS);
    // at rest: no damping, no tangential force, the force is F_N n on j
    assert!((out.force - out.normal_force * n).length() < 4.0 * EPS * out.normal_force);
}

#[test]
fn open_contact_returns_none_and_resets_the_history() {
    let p = params(0.3, 0.98, TangentialUpdate::EnergyConsistent);
    let mut hist = ContactHistory {
        tangential_force: DVec3::new(0.0, 1e-3, 0.0),
        deflection: 1e-6,
    };
    let touching = PairState {
        branch: DVec3::X * 1e-3,
        ..pair_at(DVec3::X, 0.5e-3, 0.5e-3, 0.0)
    };
    assert!(
        evaluate(&p, &touching, 1e-8, &mut hist).is_none(),
        "h = 0 is open"
    );
    assert_eq!(hist, ContactHistory::default());
    assert!(hist.is_new());
    let apart = pair_at(DVec3::Y, 0.5e-3, 0.5e-3, -1e-6);
    assert!(evaluate(&p, &apart, 1e-8, &mut hist).is_none());
}

// ------------------------------------------------------ damping, Coulomb, μ = 0 ------------

#[test]
fn viscous_normal_force_is_a_fraction_of_critical_damping() {
    let zeta = 0.98;
    let p = params(0.3, zeta, TangentialUpdate::EnergyConsistent);
    let (ri, rj, h, m_star) = (0.5e-3, 0.4e-3, 1e-6, 3e-7);
    let kn = analytic_kn(p.effective_modulus, ri, rj, h);
    let f_el = 2.0 / 3.0 * kn * h;
    let tol = 1e-12;
    for &h_dot in &[1e-3, 1e-2, -1e-3] {
        // ḣ = −(v_j − v_i)·n: approaching when j moves towards i (−x)
        let pair = PairState {
            relative_velocity: DVec3::new(-h_dot, 0.0, 0.0),
            effective_mass: m_star,
            ..pair_at(DVec3::X, ri, rj, h)
        };
        let out = evaluate(&p, &pair, 1e-8, &mut ContactHistory::default()).unwrap();
        let visc = 2.0 * zeta * (m_star * kn).sqrt() * h_dot;
        assert!(f_el + visc > 0.0, "test case must stay unclipped");
        assert!(((out.normal_force - out.elastic_normal_force) / visc - 1.0).abs() < 1e-10);
        assert!((out.normal_force / (f_el + visc) - 1.0).abs() < tol);
        assert!((out.elastic_normal_force / f_el - 1.0).abs() < tol);
        assert_eq!(out.force, DVec3::new(out.normal_force, 0.0, 0.0));
    }
    // receding fast: the total normal force would be attractive, it is clipped at 0
    let h_dot = -2.0 * f_el / (2.0 * zeta * (m_star * kn).sqrt());
    let pair = PairState {
        relative_velocity: DVec3::new(-h_dot, 0.0, 0.0),
        effective_mass: m_star,
        ..pair_at(DVec3::X, ri, rj, h)
    };
    let out = evaluate(&p, &pair, 1e-8, &mut ContactHistory::default()).unwrap();
    assert_eq!(out.normal_force, 0.0);
    assert_eq!(out.force, DVec3::ZERO);
    assert!(
        (out.elastic_normal_force / f_el - 1.0).abs() < tol,
        "Hertz part still reported"
    );
    // ζ = 0: no damping at all
    let out = evaluate(
        &params(0.3, 0.0, p.tangential),
        &pair,
        1e-8,
        &mut ContactHistory::default(),
    )
    .unwrap();
    assert_eq!(out.normal_force, out.elastic_normal_force);
}

#[test]
fn coulomb_cap_sets_the_tangential_force_to_mu_times_the_elastic_normal_force() {
    let mu = 0.3;
    let p = params(mu, 0.98, TangentialUpdate::EnergyConsistent);
    let n = DVec3::new(0.3, 0.4, -0.5).normalize();
    let t1 = n.any_orthonormal_vector();
    let t2 = n.cross(t1);
    let mut hist = ContactHistory::default();
    let dt = 1e-7;
    // a small slip: below the cap
    let slow = PairState {
        relative_velocity: 1e-6 * t1,
        ..pair_at(n, 0.5e-3, 0.5e-3, 1e-6)
    };
    let out = evaluate(&p, &slow, dt, &mut hist).unwrap();
    assert!(!out.sliding);
    assert!(
        (tangential_part(&out) + out.tangential_stiffness * dt * 1e-6 * t1).length()
            < 1e-9 * out.tangential_stiffness * dt * 1e-6
    );
    // a large slip, turning direction: at the cap, opposing the slip
    for k in 0..10 {
        let dir = (t1 * (0.3 * k as f64).cos() + t2 * (0.3 * k as f64).sin()).normalize();
        let fast = PairState {
            relative_velocity: 10.0 * dir,
            ..slow
        };
        let out = evaluate(&p, &fast, dt, &mut hist).unwrap();
        let ft = hist.tangential_force;
        assert!(out.sliding);
        assert!((ft.length() / (mu * out.elastic_normal_force) - 1.0).abs() < 1e-14);
        assert!(ft.dot(n).abs() < 1e-12 * ft.length());
        assert!(ft.dot(dir) < 0.0, "friction opposes the sliding of j");
        assert!((tangential_part(&out) - ft).length() < 1e-12 * out.normal_force);
    }
}

#[test]
fn zero_friction_gives_exactly_zero_tangential_force_and_torques() {
    let p = params(0.0, 0.98, TangentialUpdate::EnergyConsistent);
    let n = DVec3::new(0.2, -0.9, 0.4).normalize();
    let mut hist = ContactHistory {
        tangential_force: n.any_orthonormal_vector(), // stale force from a frictional stage
        deflection: 2e-6,
    };
    for k in 0..20 {
        let pair = PairState {
            relative_velocity: DVec3::new(1e-2, -3e-2, 2e-2) * (k as f64 - 7.0),
            spin_i: DVec3::new(3.0, 1.0, -2.0),
            spin_j: DVec3::new(-5.0, 2.0, 1.0),
            ..pair_at(n, 0.5e-3, 0.6e-3, 1e-6 * (1.0 + 0.1 * k as f64))
        };
        let out = evaluate(&p, &pair, 1e-7, &mut hist).unwrap();
        assert_eq!(hist.tangential_force, DVec3::ZERO);
        assert_eq!(out.force, out.normal_force * out.normal);
        assert_eq!(out.torque_i, DVec3::ZERO);
        assert_eq!(out.torque_j, DVec3::ZERO);
        assert!(!out.sliding);
        assert!(
            out.tangential_stiffness > 0.0,
            "K_T is still reported for the moduli"
        );
    }
}

#[test]
fn friction_opposes_the_motion_of_the_contact_points() {
    // i spins about +z, n = +x: i's surface point at the contact moves along +y, so j's
    // contact point moves along −y relative to i's. i drags j along +y, and the reaction
    // on i brakes its spin.
    let p = params(0.3, 0.0, TangentialUpdate::EnergyConsistent);
    let (ri, rj, h, omega, dt) = (0.5e-3, 0.4e-3, 1e-6, 10.0, 1e-8);
    let pair = PairState {
        spin_i: DVec3::Z * omega,
        ..pair_at(DVec3::X, ri, rj, h)
    };
    let out = evaluate(&p, &pair, dt, &mut ContactHistory::default()).unwrap();
    let kt = p.stiffness_ratio * analytic_kn(p.effective_modulus, ri, rj, h);
    let expected = kt * dt * (ri - h / 2.0) * omega; // F_T on j along +y
    let ft = tangential_part(&out);
    assert!((ft - DVec3::Y * expected).length() < 1e-10 * expected);
    assert!(out.torque_i.z < 0.0, "the contact brakes the spin of i");
    assert!((out.torque_i.z + (ri - h / 2.0) * expected).abs() < 1e-10 * expected * ri);
    // j receives the same tangential force at its contact point: torque about −z too
    assert!((out.torque_j.z + (rj - h / 2.0) * expected).abs() < 1e-10 * expected * rj);
}

#[test]
fn energy_consistent_rescale_only_when_the_deflection_decreases() {
    for rule in [TangentialUpdate::EnergyConsistent, TangentialUpdate::Plain] {
        let p = params(10.0, 0.0, rule);
        let (ri, rj, dt) = (0.5e-3, 0.5e-3, 1e-7);
        let mut hist = ContactHistory::default();
        let slide = PairState {
            relative_velocity: DVec3::Y * 1e-3,
            ..pair_at(DVec3::X, ri, rj, 2e-6)
        };
        evaluate(&p, &slide, dt, &mut hist).unwrap();
        let f0 = hist.tangential_force;
        let h0 = hist.deflection;
        // unload normally at fixed u_T
        let out = evaluate(&p, &pair_at(DVec3::X, ri, rj, 1e-6), dt, &mut hist).unwrap();
        let ratio = hist.tangential_force.length() / f0.length();
        let expected = match rule {
            TangentialUpdate::EnergyConsistent => (out.deflection / h0).sqrt(),
            TangentialUpdate::Plain => 1.0,
        };
        assert!(
            (ratio - expected).abs() < 1e-14,
            "{rule:?}: {ratio} vs {expected}"
        );
        // reload normally: never rescaled upwards
        let f1 = hist.tangential_force;
        evaluate(&p, &pair_at(DVec3::X, ri, rj, 3e-6), dt, &mut hist).unwrap();
        assert!((hist.tangential_force - f1).length() < 1e-15 * f1.length());
    }
}

/// The lever arms of the two conventions, against the closed-form increment of a pure spin:
/// grain j spinning at ω ⟂ n (centres at rest) moves its contact point by `ℓ_v ω × (−n)` per
/// unit time, so a new contact gets `F_T = −K_T Δt ℓ_v (ω × (−n))` with `ℓ_v = R_j − h/2`
/// (consistent) or `R_j` (LAMMPS), and both conventions give the torques `τ = ℓ F_T × n` with
/// `ℓ = R − h/2`. A rigid rotation of the pair loads the LAMMPS contact by `K_T Δt h Ω` per step
/// (the two contact points are `h` apart) and not the consistent one.
#[test]
fn lever_arm_conventions_for_the_velocity_and_the_torques() {
    let (ri, rj, h, dt) = (0.4e-3, 0.6e-3, 2e-6, 1e-7);
    let n = DVec3::new(1.0, 2.0, -0.5).normalize();
    let omega = n.any_orthonormal_vector() * 30.0; // ⟂ n
    let pair = PairState {
        spin_j: omega,
        ..pair_at(n, ri, rj, h)
    };
    for (arm, l_v) in [(LeverArm::Consistent, rj - 0.5 * h), (LeverArm::Lammps, rj)] {
        let prm = params(0.3, 0.0, TangentialUpdate::EnergyConsistent).with_lever_arm(arm);
        let mut hist = ContactHistory::default();
        let out = evaluate(&prm, &pair, dt, &mut hist).unwrap();
        let expected = -out.tangential_stiffness * dt * l_v * omega.cross(-out.normal);
        let ft = hist.tangential_force;
        assert!(
            (ft - expected).length() <= 1e-12 * expected.length(),
            "{arm:?}"
        );
        let lever = ft.cross(out.normal);
        let (li, lj) = (ri - 0.5 * out.deflection, rj - 0.5 * out.deflection);
        assert!((out.torque_i - lever * li).length() <= 1e-14 * lever.length() * li);
        assert!((out.torque_j - lever * lj).length() <= 1e-14 * lever.length() * lj);
    }
    // rigid rotation of the pair at Ω about an axis ⟂ n, one step from a new contact
    let big = DVec3::new(0.0, 0.0, 50.0);
    let m = DVec3::X;
    let rigid = PairState {
        relative_velocity: big.cross(m * (ri + rj - h)),
        spin_i: big,
        spin_j: big,
        ..pair_at(m, ri, rj, h)
    };
    let kt = |p: &ContactParams| {
        let mut hist = ContactHistory::default();
        let out = evaluate(p, &rigid, dt, &mut hist).unwrap();
        (hist.tangential_force, out.tangential_stiffness)
    };
    let base = params(0.3, 0.0, TangentialUpdate::EnergyConsistent);
    let (ft_c, _) = kt(&base);
    let (ft_l, k) = kt(&base.with_lever_arm(LeverArm::Lammps));
    assert!(ft_c.length() <= 1e-12 * k * dt * h * big.length());
    let expected = k * dt * h * big.length();
    assert!(
        (ft_l.length() / expected - 1.0).abs() < 1e-6,
        "{ft_l:?} vs {expected:e}"
    );
}

#[test]
fn lever_arm_names_round_trip_and_old_params_load_with_the_default() {
    for name in LeverArm::NAMES {
        assert_eq!(LeverArm::from_name(name).unwrap().name(), name);
    }
    assert_eq!(LeverArm::from_name("R"), None);
    assert_eq!(LeverArm::default(), LeverArm::Consistent);
    let mut v = serde_json::to_value(ContactParams::from_material(&glass())).unwrap();
    v.as_object_mut().unwrap().remove("lever_arm");
    let old: ContactParams = serde_json::from_value(v).unwrap();
    assert_eq!(old.lever_arm, LeverArm::Consistent);
}
