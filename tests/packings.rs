//! End-to-end scenes on real packings from the engine (issue 4 d and the SPEC §6 cross-check):
//! stiffness-matrix moduli between the paper's bounds, the affine moduli against the Voigt
//! formula, and the stiffness-matrix bulk modulus against a dynamic MD measurement.

use granpack::md::StressTarget;
use granpack::protocol::{
    AssemblyParams, Protocol, assemble, equilibrate, measure, moduli, options_for,
};

fn small(protocol: Protocol, seed: u64) -> granpack::protocol::Assembled {
    let params = AssemblyParams {
        grains: 200,
        seed,
        ..AssemblyParams::default()
    };
    assemble(protocol, &params, &mut |_| {}).unwrap()
}

#[test]
fn moduli_of_a_and_d_lie_between_the_bounds_and_match_md() {
    for (protocol, seed) in [(Protocol::A, 5), (Protocol::D, 5)] {
        let mut a = small(protocol, seed);
        let m = &a.record.measurements;
        let opts = options_for(&a.sim, a.frictional_rule);
        let r = moduli(&a.sim, m, &opts).unwrap();
        println!(
            "{protocol}: phi={:.4} z*={:.3} B={:.4e} G={:.4e} Breuss={:.4e} Bvoigt={:.4e} Gvoigt={:.4e} affine B={:.4e} G={:.4e} residual={:.1e}",
            m.packing_fraction,
            m.backbone_coordination,
            r.bulk_pa,
            r.shear_pa,
            r.bulk_reuss_pa,
            r.bulk_voigt_pa,
            r.shear_voigt_pa,
            r.affine_bulk_pa,
            r.affine_shear_pa,
            r.residual
        );
        assert!(r.residual < 1e-8, "residual {}", r.residual);
        assert!(
            r.bulk_reuss_pa <= r.bulk_pa * (1.0 + 1e-9),
            "Reuss {} > B {}",
            r.bulk_reuss_pa,
            r.bulk_pa
        );
        assert!(
            r.bulk_pa <= r.bulk_voigt_pa * 1.05,
            "B {} > B_Voigt {}",
            r.bulk_pa,
            r.bulk_voigt_pa
        );
        assert!(
            r.shear_pa <= r.shear_voigt_pa,
            "G {} > G_Voigt {}",
            r.shear_pa,
            r.shear_voigt_pa
        );
        assert!(
            r.bulk_pa <= r.affine_bulk_pa * (1.0 + 1e-9)
                && r.shear_pa <= r.affine_shear_pa * (1.0 + 1e-9)
        );
        // The Voigt formula assumes an isotropic fabric and branch lengths a: the affine moduli
        // from the contact list agree with it up to that (a few per cent here).
        let rel = (r.affine_bulk_pa - r.bulk_voigt_pa).abs() / r.bulk_voigt_pa;
        assert!(
            rel < 0.06,
            "affine bulk {} vs Voigt formula {} ({rel:.3})",
            r.affine_bulk_pa,
            r.bulk_voigt_pa
        );
        let relg = (r.affine_shear_pa - r.shear_voigt_pa).abs() / r.shear_voigt_pa;
        assert!(
            relg < 0.06,
            "affine shear {} vs Voigt formula {} ({relg:.3})",
            r.affine_shear_pa,
            r.shear_voigt_pa
        );

        if protocol == Protocol::A {
            // Dynamic cross-check: a +1 % isotropic stress increment applied by the stress-
            // controlled cell, with tight tolerances, against ΔP/B at the mid pressure.
            let p0 = a.sim.target().pressure_scale;
            let mut md = *a.sim.params();
            md.tolerances.force = 1e-6;
            md.tolerances.stress = 1e-6;
            md.tolerances.torque = 1e-6;
            md.tolerances.kinetic = 1e-12;
            a.sim.set_params(md).unwrap();
            equilibrate(&mut a.sim, "tighten", 5_000_000, &mut |_| {}).unwrap();
            let v0 = a.sim.cell().volume();
            let b0 = moduli(&a.sim, &measure(&a.sim, false), &options_for(&a.sim, false))
                .unwrap()
                .bulk_pa;
            let dp = 0.01 * p0;
            a.sim.set_target(StressTarget::isotropic(p0 + dp)).unwrap();
            equilibrate(&mut a.sim, "increment", 5_000_000, &mut |_| {}).unwrap();
            let v1 = a.sim.cell().volume();
            let b1 = moduli(&a.sim, &measure(&a.sim, false), &options_for(&a.sim, false))
                .unwrap()
                .bulk_pa;
            let dyn_b = dp / ((v0 - v1) / (0.5 * (v0 + v1)));
            let static_b = 0.5 * (b0 + b1);
            let rel = (dyn_b - static_b).abs() / static_b;
            println!(
                "dynamic B = {dyn_b:.4e} Pa, stiffness-matrix B = {static_b:.4e} Pa, relative difference {rel:.2e}"
            );
            assert!(rel < 0.03, "dynamic {dyn_b} vs static {static_b}");
        }
    }
}
