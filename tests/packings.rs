//! End-to-end scenes on real packings from the engine (issue 4 d, issue 12 items 2–3 and the
//! SPEC §6 cross-check): stiffness-matrix moduli between the paper's bounds and between the
//! exact bounds in every state of a short cycle of the four protocols, on the record's backbone;
//! the affine moduli against the Voigt formula; and the stiffness-matrix bulk modulus against a
//! dynamic MD measurement.

use granpack::md::StressTarget;
use granpack::protocol::{
    AssemblyParams, CycleParams, ModuliWhen, Protocol, RattlerRule, assemble, backbone,
    equilibrate, measure, moduli, options_for, run_cycle,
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
        let opts = options_for(&a.sim, a.rattler_rule);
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
            let rule = a.rattler_rule;
            let b0 = moduli(&a.sim, &measure(&a.sim, rule), &options_for(&a.sim, rule))
                .unwrap()
                .bulk_pa;
            let dp = 0.01 * p0;
            a.sim.set_target(StressTarget::isotropic(p0 + dp)).unwrap();
            equilibrate(&mut a.sim, "increment", 5_000_000, &mut |_| {}).unwrap();
            let v1 = a.sim.cell().volume();
            let b1 = moduli(&a.sim, &measure(&a.sim, rule), &options_for(&a.sim, rule))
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

/// Issue 12 items 2–3. In every state of a short cycle (10 kPa → 31.6 kPa → 10 kPa, moduli on
/// every state) of the four protocols: the moduli solver's backbone is the record's (same
/// rattler set, same contact count: `run_cycle` passes the record's rattler rule), and the
/// exact bounds hold strictly, B_R,exact < B < B_aff, with B_R,exact ≤ B_σ (the modulus along
/// the stress actually carried, rigorous) and B_σ close to B (the carried stress is isotropic
/// on the diagonal to 10⁻⁴ but keeps a residual shear stress of a few per cent at N = 200,
/// which the orthorhombic cell does not control).
#[test]
fn exact_bounds_hold_in_every_state_and_moduli_use_the_records_backbone() {
    let cycle = CycleParams {
        p_min: 1e4,
        p_max: 1e4 * 10f64.sqrt(),
        steps_per_decade: 2,
        moduli: ModuliWhen::Always,
        ..CycleParams::default()
    };
    for protocol in [Protocol::A, Protocol::B, Protocol::C, Protocol::D] {
        let params = AssemblyParams {
            grains: 200,
            seed: 5,
            ..AssemblyParams::default()
        };
        let mut a = assemble(protocol, &params, &mut |_| {}).unwrap();
        // States where the other rattler rule would give another backbone (the test's power).
        let mut sensitive = 0;
        let records = run_cycle(
            &mut a.sim,
            protocol,
            &params,
            a.rattler_rule,
            &cycle,
            0,
            &mut |_| {},
            &mut |sim, rec| {
                let me = &rec.record.measurements;
                let rule = RattlerRule::of_min_contacts(me.rattler_min_contacts);
                let m = rec.moduli.as_ref().expect("moduli on every state");
                let bb = backbone(sim, rule);
                let n = sim.grains().len();
                assert_eq!(m.rattler_grains, bb.rattler_indices(), "{protocol} {}", rec.index);
                assert_eq!(m.rattlers, m.rattler_grains.len());
                assert_eq!(m.backbone_contacts, bb.contacts.len());
                assert_eq!(m.backbone_contacts, me.force_contacts);
                assert!((me.rattler_fraction * n as f64 - m.rattlers as f64).abs() < 1e-9);
                if backbone(sim, rule.other()) != bb {
                    sensitive += 1;
                }
                let (br, b, ba, bs) = (
                    m.bulk_reuss_exact_pa,
                    m.bulk_pa,
                    m.affine_bulk_pa,
                    m.bulk_stress_direction_pa,
                );
                println!(
                    "{protocol} state {} P={:.3e}: B_R,exact={br:.5e} B={b:.5e} B_aff={ba:.5e} B_sigma={bs:.5e} \
                     (B-B_R)/B={:.3e} (B_aff-B)/B={:.3e} paper B_Reuss={:.5e} B_Voigt={:.5e} \
                     stress anisotropy {:.1e} imbalance {:.1e} G={:.4e} G_S={:.4e} V_P={:.1} V_S={:.1} \
                     non-affinity iso {:.3e} shear {:.3e} rattlers {}",
                    rec.index,
                    me.measured_pressure_pa,
                    (b - br) / b,
                    (ba - b) / b,
                    m.bulk_reuss_pa,
                    m.bulk_voigt_pa,
                    m.backbone_stress_anisotropy,
                    m.reuss_force_imbalance,
                    m.shear_pa,
                    m.shear_compliance_pa,
                    m.p_wave_speed_m_s,
                    m.s_wave_speed_m_s,
                    m.non_affinity_isotropic,
                    m.non_affinity_shear,
                    m.rattlers,
                );
                assert!(m.residual < 1e-8);
                assert!(br > 0.0 && br < b && b < ba, "{protocol} {}: {br} {b} {ba}", rec.index);
                assert!(br <= bs, "{protocol} {}: B_R {br} > B_sigma {bs}", rec.index);
                // B_σ departs from B by the residual shear stress (the cell controls only the
                // diagonal), times the anisotropy of S: below the stress anisotropy itself.
                let aniso = m.backbone_stress_anisotropy;
                assert!((bs - b).abs() < aniso * b, "B_sigma {bs} vs B {b} ({aniso:e})");
                assert!(m.reuss_force_imbalance < 1e-3);
                assert!(m.shear_compliance_pa <= m.shear_pa * (1.0 + 1e-12));
                assert!(m.s_wave_speed_m_s > 0.0 && m.p_wave_speed_m_s > m.s_wave_speed_m_s);
                assert!(m.non_affinity_isotropic > 0.0 && m.non_affinity_shear > 0.0);
                Ok(())
            },
        )
        .unwrap();
        assert_eq!(records.len(), 3);
        println!("{protocol}: {sensitive} of 3 states depend on the rattler rule");
        if protocol == Protocol::A {
            // A's later states keep 2- and 3-contact grains: with the assembly's 4-contact
            // rule the backbone would differ, so the checks above can fail.
            assert!(sensitive > 0);
        }
    }
}
