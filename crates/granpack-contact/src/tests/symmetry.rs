//! Symmetry, rigid motions and objectivity (property tests): Newton's third law, the pair's
//! angular momentum, invariance under rotations and the exchange i ↔ j, NaN input.

use super::*;

// --------------------------------------------- symmetry, rigid motions, objectivity --------

fn unit(cos_theta: f64, phi: f64) -> DVec3 {
    let s = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    DVec3::new(s * phi.cos(), s * phi.sin(), cos_theta)
}

fn vec3() -> impl Strategy<Value = DVec3> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn direction() -> impl Strategy<Value = DVec3> {
    (-1.0..1.0f64, 0.0..std::f64::consts::TAU).prop_map(|(c, p)| unit(c, p))
}

fn swapped(pair: &PairState) -> PairState {
    PairState {
        branch: -pair.branch,
        radius_i: pair.radius_j,
        radius_j: pair.radius_i,
        effective_mass: pair.effective_mass,
        relative_velocity: -pair.relative_velocity,
        spin_i: pair.spin_j,
        spin_j: pair.spin_i,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Newton's third law under the exchange i ↔ j, and conservation of the pair's angular
    /// momentum: τ_i + τ_j + (r_i − p) × (−f) + (r_j − p) × f = 0 about any point p
    /// (in particular about the contact point). Several steps of random motion, with sliding
    /// and damping; tolerances are a few ε of the magnitudes involved.
    #[test]
    fn newton_third_law_and_angular_momentum(
        ri in 0.2e-3..1e-3f64, rj in 0.2e-3..1e-3f64,
        overlap in 1e-5..1e-2f64,
        n0 in direction(),
        tilts in prop::collection::vec(vec3(), 6),
        vels in prop::collection::vec(vec3(), 6),
        spins in prop::collection::vec((vec3(), vec3()), 6),
        r_i in vec3(), p in vec3(),
        mu in 0.05..1.0f64,
        plain in any::<bool>(),
    ) {
        let rule = if plain { TangentialUpdate::Plain } else { TangentialUpdate::EnergyConsistent };
        let prm = params(mu, 0.98, rule);
        let r_star = ri * rj / (ri + rj);
        let dt = 1e-7;
        let (mut ha, mut hb) = (ContactHistory::default(), ContactHistory::default());
        for k in 0..6 {
            let n = (n0 + 0.05 * tilts[k]).normalize();
            let h = overlap * r_star * (1.0 + 0.3 * tilts[k].x);
            let pair = PairState {
                branch: n * (ri + rj - h),
                radius_i: ri, radius_j: rj,
                effective_mass: 1e-6,
                relative_velocity: 1e-2 * vels[k],
                spin_i: 30.0 * spins[k].0, spin_j: 30.0 * spins[k].1,
            };
            let a = evaluate(&prm, &pair, dt, &mut ha).unwrap();
            let b = evaluate(&prm, &swapped(&pair), dt, &mut hb).unwrap();
            let f = a.force.length();
            prop_assert!((a.force + b.force).length() <= 1e-13 * f);
            prop_assert!((a.torque_i - b.torque_j).length() <= 1e-13 * f * ri);
            prop_assert!((a.torque_j - b.torque_i).length() <= 1e-13 * f * rj);
            prop_assert!((ha.tangential_force + hb.tangential_force).length() <= 1e-13 * f);
            prop_assert_eq!(a.sliding, b.sliding);

            // angular momentum, about an arbitrary point p and about the contact point
            let r_i = 1e-2 * r_i;
            let r_j = r_i + pair.branch;
            let p = 1e-2 * p;
            let l_dot = a.torque_i + a.torque_j + (r_i - p).cross(-a.force) + (r_j - p).cross(a.force);
            let lever = (r_i - p).length() + (r_j - p).length();
            prop_assert!(l_dot.length() <= 32.0 * EPS * f * (lever + ri + rj), "{l_dot:?}");
            let r_c = r_i + (ri - 0.5 * a.deflection) * a.normal;
            let l_dot_c = a.torque_i + a.torque_j + (r_i - r_c).cross(-a.force) + (r_j - r_c).cross(a.force);
            prop_assert!(l_dot_c.length() <= 32.0 * EPS * f * (ri + rj), "{l_dot_c:?}");
        }
    }

    /// A rigid translation (v_i = v_j, zero spins) changes nothing: starting from a new contact
    /// F_T stays exactly zero, and a pre-loaded F_T stays unchanged to round-off.
    #[test]
    fn rigid_translation_gives_no_tangential_force(
        ri in 0.2e-3..1e-3f64, rj in 0.2e-3..1e-3f64, overlap in 1e-5..1e-2f64,
        n in direction(), v in vec3(), preload_angle in 0.0..std::f64::consts::TAU,
    ) {
        let prm = params(0.3, 0.98, TangentialUpdate::EnergyConsistent);
        let h = overlap * ri * rj / (ri + rj);
        let v_i = 0.1 * v;
        let v_j = 0.1 * v;
        let pair = PairState { relative_velocity: v_j - v_i, ..pair_at(n, ri, rj, h) };
        let mut hist = ContactHistory::default();
        for _ in 0..50 {
            let out = evaluate(&prm, &pair, 1e-7, &mut hist).unwrap();
            prop_assert_eq!(hist.tangential_force, DVec3::ZERO);
            prop_assert_eq!(out.torque_i, DVec3::ZERO);
            prop_assert_eq!(out.torque_j, DVec3::ZERO);
        }
        let f_el = hertz_force(prm.effective_modulus, ri * rj / (ri + rj), h);
        // a pre-loaded force below the cap, ⟂ n, in a random direction
        let t1 = n.any_orthonormal_vector();
        let t2 = n.cross(t1);
        let ft0 = 0.2 * f_el * (t1 * preload_angle.cos() + t2 * preload_angle.sin());
        hist.tangential_force = ft0;
        for _ in 0..50 {
            evaluate(&prm, &pair, 1e-7, &mut hist).unwrap();
        }
        prop_assert!((hist.tangential_force - ft0).length() <= 1e-13 * f_el);
    }

    /// A rigid rotation of the pair (v_j − v_i = Ω × r_ij, ω_i = ω_j = Ω, branch rotated by
    /// Ω Δt each step) from a new contact gives no tangential force. The only source is the
    /// round-off of v_c = Ω × r_ij − (ℓ_i + ℓ_j) Ω × n, |δv_c| ≲ 8ε|Ω|d, so the bound is
    /// |F_T| ≤ steps · K_T Δt · 8ε|Ω|d.
    #[test]
    fn rigid_rotation_gives_no_tangential_force(
        ri in 0.2e-3..1e-3f64, rj in 0.2e-3..1e-3f64, overlap in 1e-5..1e-2f64,
        n0 in direction(), axis in direction(), angle_step in 1e-4..1e-2f64,
        v in vec3(),
    ) {
        let prm = params(0.3, 0.98, TangentialUpdate::EnergyConsistent);
        let dt = 1e-6;
        let omega = axis * (angle_step / dt);
        let h = overlap * ri * rj / (ri + rj);
        let q = DQuat::from_scaled_axis(omega * dt);
        let mut branch = n0 * (ri + rj - h);
        let mut hist = ContactHistory::default();
        let steps = 200;
        let mut max_ft: f64 = 0.0;
        let mut kt: f64 = 0.0;
        for _ in 0..steps {
            branch = q * branch;
            let v_i = 0.1 * v; // any common translation on top
            let v_j = v_i + omega.cross(branch);
            let pair = PairState {
                branch, radius_i: ri, radius_j: rj, effective_mass: 1e-6,
                relative_velocity: v_j - v_i, spin_i: omega, spin_j: omega,
            };
            let out = evaluate(&prm, &pair, dt, &mut hist).unwrap();
            max_ft = max_ft.max(hist.tangential_force.length());
            kt = kt.max(out.tangential_stiffness);
            // ζ: ḣ is zero up to round-off as well
            prop_assert!((out.normal_force / out.elastic_normal_force - 1.0).abs() < 1e-9);
        }
        let bound = steps as f64 * kt * dt * 8.0 * EPS * omega.length() * (ri + rj);
        prop_assert!(max_ft <= bound, "max |F_T| = {max_ft:e} > {bound:e}");
    }

    /// Objectivity: a loaded contact (|F_T| = 0.5 μ F_N^el) rotated rigidly over 1000 small
    /// steps keeps |F_T| and stays ⟂ n. Tolerances on |F_T|/|F_T0|: 10⁻¹² plus the round-off
    /// increments of the rigid-rotation test, steps · K_T Δt 8ε|Ω|d / |F_T0|; the
    /// energy-consistent law also rescales by √(h_new/h_old) whenever the round-off of d makes
    /// h decrease by an ulp, which adds at most steps · 4ε d/h. The direction must
    /// be the exactly rotated initial force within Φ·φ (total angle × angle per step: the
    /// first-order frame rotation errs by O(φ²) per step).
    #[test]
    fn tangential_force_is_objective_under_rigid_rotation(
        ri in 0.2e-3..1e-3f64, rj in 0.2e-3..1e-3f64, overlap in 1e-5..1e-2f64,
        n0 in direction(), axis in direction(), angle_step in 1e-4..3e-3f64,
        slip_angle in 0.0..std::f64::consts::TAU,
        plain in any::<bool>(),
    ) {
        let rule = if plain { TangentialUpdate::Plain } else { TangentialUpdate::EnergyConsistent };
        let mu = 0.5;
        let prm = params(mu, 0.0, rule);
        let dt = 1e-6;
        let h = overlap * ri * rj / (ri + rj);
        let mut branch = n0 * (ri + rj - h);
        let mut hist = ContactHistory::default();
        // load tangentially in 10 steps at fixed branch
        let t1 = n0.any_orthonormal_vector();
        let slip_dir = t1 * slip_angle.cos() + n0.cross(t1) * slip_angle.sin();
        let out0 = evaluate(&prm, &pair_at(n0, ri, rj, h), dt, &mut hist).unwrap();
        let u = 0.5 * mu * out0.elastic_normal_force / out0.tangential_stiffness;
        for _ in 0..10 {
            let pair = PairState { relative_velocity: slip_dir * (u / (10.0 * dt)), ..pair_at(n0, ri, rj, h) };
            evaluate(&prm, &pair, dt, &mut hist).unwrap();
        }
        let ft0 = hist.tangential_force;
        let mag0 = ft0.length();
        prop_assert!((mag0 / (0.5 * mu * out0.elastic_normal_force) - 1.0).abs() < 1e-9);

        let omega = axis * (angle_step / dt);
        let q = DQuat::from_scaled_axis(omega * dt);
        let steps = 1000;
        let d = branch.length();
        let kt = out0.tangential_stiffness;
        let tol_mag = 1e-12 + steps as f64 * kt * dt * 8.0 * EPS * omega.length() * d / mag0 + match rule {
            TangentialUpdate::Plain => 0.0,
            TangentialUpdate::EnergyConsistent => steps as f64 * 4.0 * EPS * d / h,
        };
        for _ in 0..steps {
            branch = q * branch;
            let pair = PairState {
                branch, radius_i: ri, radius_j: rj, effective_mass: 1e-6,
                relative_velocity: omega.cross(branch), spin_i: omega, spin_j: omega,
            };
            let out = evaluate(&prm, &pair, dt, &mut hist).unwrap();
            let ft = hist.tangential_force;
            prop_assert!(!out.sliding);
            prop_assert!((ft.length() / mag0 - 1.0).abs() <= tol_mag,
                "|F_T| drift {:e} > {tol_mag:e}", ft.length() / mag0 - 1.0);
            prop_assert!(ft.dot(out.normal).abs() <= 1e-12 * mag0);
        }
        let total = DQuat::from_scaled_axis(omega * dt * steps as f64);
        let exact = total * ft0;
        let phi_total = angle_step * steps as f64;
        let err = (hist.tangential_force - exact).length() / mag0;
        prop_assert!(err <= phi_total * angle_step + tol_mag + 1e-9, "direction error {err:e}");
    }
}

#[test]
fn nan_input_propagates_instead_of_opening_the_contact() {
    let p = params(0.3, 0.98, TangentialUpdate::EnergyConsistent);
    let pair = PairState {
        branch: DVec3::new(f64::NAN, 0.0, 0.0),
        ..pair_at(DVec3::X, 5e-4, 5e-4, 1e-6)
    };
    let out = evaluate(&p, &pair, 1e-8, &mut ContactHistory::default()).expect("not dropped");
    assert!(out.force.is_nan());
}
