//! The SIMD lanes against the scalar law, bit for bit, over random contacts.

use super::*;

/// Four random contacts in lanes give the bits of four scalar evaluations: open and closed
/// pairs, new and loaded histories, loading and unloading, sliding and sticking, both
/// tangential rules, with and without damping and friction, and non-finite input.
#[test]
fn four_lanes_equal_four_scalar_evaluations_bit_for_bit() {
    lanes_equal_scalar_evaluations_bit_for_bit::<F64x4>();
}

#[test]
fn eight_lanes_equal_eight_scalar_evaluations_bit_for_bit() {
    lanes_equal_scalar_evaluations_bit_for_bit::<F64x8>();
}

/// Each lane of `T` equals the scalar law on the same input, bit for bit, over random
/// contacts: open, new, carried and sliding, both tangential rules, both lever arms, μ = 0,
/// damping on and off, and NaN.
fn lanes_equal_scalar_evaluations_bit_for_bit<T: Lanes>() {
    use granpack_core::Rng;
    let mut rng = Rng::new(7);
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    let mut checked = [0usize; 4]; // open, new, carried, sliding
    for case in 0..16000 / T::N {
        let friction = [0.0, 0.3, 1e-3][case % 3];
        let damping = [0.0, 0.98][(case / 3) % 2];
        let rule = [TangentialUpdate::EnergyConsistent, TangentialUpdate::Plain][(case / 6) % 2];
        let prm = ContactParams {
            reduced_model: case % 13 != 0,
            lever_arm: [LeverArm::Consistent, LeverArm::Lammps][(case / 12) % 2],
            ..params(friction, damping, rule)
        };
        let dt = 1e-7;
        let mut lanes = LawInput::<T>::default();
        let mut scalar = Vec::new();
        for l in 0..T::N {
            let (ri, rj) = (u(0.3e-3, 0.6e-3), u(0.3e-3, 0.6e-3));
            let h = u(-2e-6, 5e-6);
            let n = DVec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)).normalize();
            let mut branch = n * (ri + rj - h);
            if case % 97 == 5 && l == 1 {
                branch.x = f64::NAN;
            }
            let v3 = |u: &mut dyn FnMut(f64, f64) -> f64, s: f64| {
                DVec3::new(u(-s, s), u(-s, s), u(-s, s))
            };
            let pair = PairState {
                branch,
                radius_i: ri,
                radius_j: rj,
                effective_mass: 1e-6,
                relative_velocity: v3(&mut u, 1e-2),
                spin_i: v3(&mut u, 10.0),
                spin_j: v3(&mut u, 10.0),
            };
            let k = PairConstants::new(&prm, ri, rj, u(1e-6, 2e-6), u(1e-6, 2e-6));
            let hist = if u(0.0, 1.0) < 0.2 {
                ContactHistory::default()
            } else {
                ContactHistory {
                    tangential_force: v3(&mut u, 1e-3),
                    deflection: h * u(0.9, 1.1),
                }
            };
            let put = |dst: &mut V3<T>, a: DVec3| {
                dst.x.set(l, a.x);
                dst.y.set(l, a.y);
                dst.z.set(l, a.z);
            };
            put(&mut lanes.branch, pair.branch);
            put(&mut lanes.relative_velocity, pair.relative_velocity);
            put(&mut lanes.spin_i, pair.spin_i);
            put(&mut lanes.spin_j, pair.spin_j);
            put(&mut lanes.tangential_force, hist.tangential_force);
            lanes.radius_i.set(l, ri);
            lanes.radius_j.set(l, rj);
            lanes.stiffness_coefficient.set(l, k.stiffness_coefficient);
            lanes.damping_coefficient.set(l, k.damping_coefficient);
            lanes.deflection.set(l, hist.deflection);
            let mut h1 = hist;
            let out = evaluate_with(&prm, &k, &pair, dt, &mut h1);
            scalar.push((out, h1, hist));
        }
        let o = law(&prm, dt, &lanes);
        let get = |a: &V3<T>, l: usize| DVec3::new(a.x.get(l), a.y.get(l), a.z.get(l));
        for (l, (out, h1, h0)) in scalar.iter().enumerate() {
            let bits = |a: DVec3| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits()];
            assert_eq!(T::lane(&o.closed, l), out.is_some(), "case {case} lane {l}");
            let Some(out) = out else {
                checked[0] += 1;
                continue;
            };
            if h0.is_new() {
                checked[1] += 1;
            } else {
                checked[2] += 1;
            }
            if out.sliding {
                checked[3] += 1;
            }
            let f = |x: f64| x.to_bits();
            assert_eq!(
                bits(get(&o.force, l)),
                bits(out.force),
                "case {case} lane {l}"
            );
            assert_eq!(bits(get(&o.torque_i, l)), bits(out.torque_i), "case {case}");
            assert_eq!(bits(get(&o.torque_j, l)), bits(out.torque_j), "case {case}");
            assert_eq!(bits(get(&o.normal, l)), bits(out.normal), "case {case}");
            assert_eq!(bits(get(&o.tangential_force, l)), bits(h1.tangential_force));
            assert_eq!(f(o.deflection.get(l)), f(out.deflection));
            assert_eq!(f(o.normal_force.get(l)), f(out.normal_force));
            assert_eq!(
                f(o.elastic_normal_force.get(l)),
                f(out.elastic_normal_force)
            );
            assert_eq!(f(o.normal_stiffness.get(l)), f(out.normal_stiffness));
            assert_eq!(T::lane(&o.sliding, l), out.sliding);
        }
    }
    assert!(checked.iter().all(|&c| c > 100), "coverage {checked:?}");
}
