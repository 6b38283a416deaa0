//! Property tests: the moduli do not depend on how the network is written down.

mod common;

use common::rel_diff;
use granpack_moduli::networks::jittered_fcc;
use granpack_moduli::{DVec3, ModuliOptions, compute};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// Writing a contact from j to i (normal, shift and tangential force reversed), relabelling
    /// the grains, or moving grains by whole periods changes nothing.
    #[test]
    fn moduli_are_invariant_under_relabelling(seed in 0u64..1000, flips in any::<u64>(), geometric in any::<bool>()) {
        let net = jittered_fcc(2, seed, 0.05, 0.8);
        let o = ModuliOptions { geometric_terms: geometric, ..Default::default() };
        let Ok(m0) = compute(&net, &o) else { return Ok(()); };
        let mut alt = net.clone();
        // Reverse every other contact according to `flips`.
        for (k, c) in alt.contacts.iter_mut().enumerate() {
            if (flips >> (k % 64)) & 1 == 1 {
                std::mem::swap(&mut c.i, &mut c.j);
                c.normal = -c.normal;
                c.shift = -c.shift;
                c.tangential_force = -c.tangential_force;
            }
        }
        // Reverse the grain numbering.
        let n = alt.positions.len();
        alt.positions.reverse();
        alt.radii.reverse();
        for c in alt.contacts.iter_mut() {
            c.i = n - 1 - c.i;
            c.j = n - 1 - c.j;
        }
        // Move grain 0 by one period along x and fix the shifts of its contacts.
        alt.positions[0] += DVec3::new(alt.cell_lengths.x, 0.0, 0.0);
        for c in alt.contacts.iter_mut() {
            if c.i == 0 { c.shift.x -= 1; }
            if c.j == 0 { c.shift.x += 1; }
        }
        let m1 = compute(&alt, &o).unwrap();
        prop_assert!(rel_diff(&m1.stiffness, &m0.stiffness) < 1e-10);
        prop_assert_eq!(m1.floppy_modes, m0.floppy_modes);
    }

    /// Scaling all stiffnesses and forces by s scales C by s; relaxed ≤ affine.
    #[test]
    fn moduli_scale_with_stiffness(seed in 0u64..1000, s in 0.1f64..10.0) {
        let net = jittered_fcc(2, seed, 0.05, 0.8);
        let o = ModuliOptions::default();
        let Ok(m0) = compute(&net, &o) else { return Ok(()); };
        let mut alt = net.clone();
        for c in alt.contacts.iter_mut() {
            c.normal_stiffness *= s;
            c.tangential_stiffness *= s;
            c.normal_force *= s;
            c.tangential_force *= s;
        }
        let m1 = compute(&alt, &o).unwrap();
        let scaled: [[f64; 6]; 6] = std::array::from_fn(|a| std::array::from_fn(|b| m0.stiffness[a][b] * s));
        prop_assert!(rel_diff(&m1.stiffness, &scaled) < 1e-10);
        let aff = granpack_moduli::affine_moduli(&net, &o);
        prop_assert!(m0.bulk <= aff.bulk * (1.0 + 1e-12));
        prop_assert!(m0.shear <= aff.shear * (1.0 + 1e-12));
    }
}
