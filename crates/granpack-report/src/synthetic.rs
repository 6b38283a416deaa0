//! Synthetic cycle rows that follow the paper's trends, for the unit tests of the claims, the
//! statistics and the writers (and for trying the report without a simulation).

use crate::rows::{ModuliRow, Row};
use granpack_protocol::Protocol;

/// A synthetic row following the paper's trends (B ∝ P^{1/3} for A, G ∝ P^{1/2} for C, D;
/// z* rising with P to the same 7.2 in every protocol at 100 MPa, where the moduli of A and
/// C meet; B's moduli equal to A's).
pub fn synthetic_row(protocol: Protocol, sample: usize, index: usize) -> Row {
    let up = index <= 8;
    let k = if up { index } else { 16 - index };
    let p = 1e4 * 10f64.powf(k as f64 / 2.0);
    let x = (p / 1e4).ln();
    let noise = 1e-3 * sample as f64;
    let (phi0, z0) = match protocol {
        Protocol::A => (0.637, 6.07),
        Protocol::B => (0.627, 5.80),
        Protocol::C => (0.635, 4.56),
        Protocol::D => (0.606, 4.62),
    };
    let z_low = if protocol == Protocol::A && !up {
        5.0
    } else {
        z0
    };
    let z_star = z_low + (7.2 - z_low) * (k as f64 / 8.0).powi(2) + noise;
    // C's and D's G meets A's at 100 MPa (G_A = 0.7 B_A there).
    let (nb, ng, g0) = match protocol {
        Protocol::A | Protocol::B => (1.0 / 3.0, 1.0 / 3.0, 0.7),
        _ => (
            0.38,
            0.5,
            0.7 * (100.0 / 70.0) * 1e4f64.powf(1.0 / 3.0 - 0.5),
        ),
    };
    let b0 = if matches!(protocol, Protocol::A | Protocol::B) {
        100e6
    } else {
        70e6
    };
    let bulk = b0 * (p / 1e4).powf(nb) * (1.0 + noise);
    let shear = g0 * b0 * (p / 1e4).powf(ng);
    let moduli = up.then_some(ModuliRow {
        bulk,
        shear,
        bulk_voigt: 1.1 * bulk,
        shear_voigt: 1.341 * 1.1 * bulk,
        bulk_reuss: 0.95 * bulk,
        affine_bulk: 1.1 * bulk,
        affine_shear: 1.341 * 1.1 * bulk * (1.0 + 1e-4),
        anisotropy_normal: 0.01,
        anisotropy_shear: 0.01,
        floppy_modes: 0,
        bulk_reuss_exact_pa: 0.97 * bulk,
        bulk_stress_direction_pa: bulk,
        shear_compliance_pa: 0.98 * shear,
        p_wave_speed_m_s: ((bulk + 4.0 * shear / 3.0) / (2500.0 * 0.64)).sqrt(),
        s_wave_speed_m_s: (shear / (2500.0 * 0.64)).sqrt(),
        non_affinity_isotropic: 0.1,
        non_affinity_shear: 0.5,
        bulk_reuss_exact: Some(0.97 * bulk),
    });
    let mob0 = if protocol == Protocol::A { 0.0 } else { 0.5 };
    let mobilization = if protocol == Protocol::A {
        0.1 * k as f64 / 8.0
    } else {
        mob0 - 0.02 * k as f64
    };
    let z2_rate = if protocol == Protocol::A { 0.04 } else { 0.02 };
    Row {
        protocol,
        sample,
        seed: sample as u64,
        stage: "cycle",
        index,
        ascending: up,
        pressure: p,
        measured_pressure: p,
        phi: phi0 + 0.01 * x / 10.0 + noise,
        z_star,
        z: z_star * 0.95,
        f0: 0.05,
        mean_deflection: 1e-4 * (p / 1e4).powf(2.0 / 3.0),
        rattler_rule: 2,
        mean_force: 1.0,
        mean_force_identity: 1.001,
        z1_3: 0.9,
        z2: 1.6 - z2_rate * k as f64,
        z5_3: 1.2,
        z5_3_tilde: 1.3,
        sliding: mobilization / 5.0,
        mobilization,
        steps: 1000,
        wall_seconds: 0.5,
        stop_reason: "equilibrium".into(),
        moduli,
        moduli_error: None,
    }
}

/// [`synthetic_row`] for every protocol, `samples` samples and the 17 states of the cycle.
pub fn synthetic(samples: usize) -> Vec<Row> {
    let mut out = Vec::new();
    for p in [Protocol::A, Protocol::B, Protocol::C, Protocol::D] {
        for s in 0..samples {
            for i in 0..17 {
                out.push(synthetic_row(p, s, i));
            }
        }
    }
    out
}
