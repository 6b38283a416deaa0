//! Unit tests of the claims: each claim passes on synthetic rows that follow the paper
//! ([`synthetic`]) and fails on rows edited to contradict it.

use super::*;
use crate::synthetic::{synthetic, synthetic_row};

/// The verdict of `f` on synthetic rows (3 samples) after `edit`.
fn verdict_after(f: fn(&[Row]) -> Claim, edit: impl FnMut(&mut Row)) -> Verdict {
    let mut rows = synthetic(3);
    rows.iter_mut().for_each(edit);
    f(&rows).verdict
}

fn passes(f: fn(&[Row]) -> Claim) {
    let c = f(&synthetic(3));
    assert_eq!(c.verdict, Verdict::Pass, "{c:?}");
}

fn fails(f: fn(&[Row]) -> Claim, edit: impl FnMut(&mut Row)) {
    assert_eq!(verdict_after(f, edit), Verdict::Fail);
}

fn moduli(r: &mut Row) -> Option<&mut ModuliRow> {
    r.moduli.as_mut()
}

#[test]
fn every_claim_passes_or_informs_on_data_that_follow_the_paper() {
    let c = claims(&synthetic(3));
    assert_eq!(c.len(), CLAIMS.len());
    for claim in &c {
        assert!(
            matches!(claim.verdict, Verdict::Pass | Verdict::Info),
            "{claim:?}"
        );
    }
    assert!(claims(&[]).is_empty());
}

#[test]
fn missing_moduli_give_no_data() {
    let mut rows = synthetic(1);
    rows.iter_mut().for_each(|r| r.moduli = None);
    for f in [
        shear_below_half_bulk as fn(&[Row]) -> Claim,
        exact_bulk_bracket,
        affine_ratio,
        b_moduli_close_to_a,
        z_rise_small_effect_on_exponents,
        paper_formula_bracket,
    ] {
        assert_eq!(f(&rows).verdict, Verdict::NoData, "{:?}", f(&rows));
    }
}

#[test]
fn phi_reversible_pass_fail() {
    passes(phi_reversible);
    fails(phi_reversible, |r| {
        if r.protocol == C && !r.ascending {
            r.phi += 0.05;
        }
    });
}

#[test]
fn density_differences_kept_pass_fail() {
    passes(density_differences_kept);
    fails(density_differences_kept, |r| {
        if r.protocol == D {
            r.phi += 0.03;
        }
    });
}

#[test]
fn a_coordination_drops_pass_fail() {
    passes(a_coordination_drops);
    fails(a_coordination_drops, |r| {
        if r.protocol == A {
            r.z_star = 6.07 + 1e-3 * r.sample as f64;
        }
    });
}

#[test]
fn coordination_change_specific_to_a_pass_fail() {
    passes(coordination_change_specific_to_a);
    fails(coordination_change_specific_to_a, |r| {
        if r.protocol == C && !r.ascending {
            r.z_star -= 2.0;
        }
    });
}

#[test]
fn same_density_different_coordination_pass_fail() {
    passes(same_density_different_coordination);
    fails(same_density_different_coordination, |r| {
        if r.protocol == C {
            r.z_star += 1.5;
        }
    });
}

#[test]
fn a_and_c_similar_at_high_pressure_pass_fail() {
    passes(a_and_c_similar_at_high_pressure);
    // z* of C stays low at 100 MPa.
    fails(a_and_c_similar_at_high_pressure, |r| {
        if r.protocol == C && r.index == 8 {
            r.z_star -= 1.0;
        }
    });
    // G of C far from A's at 100 MPa.
    fails(a_and_c_similar_at_high_pressure, |r| {
        if r.protocol == C
            && let Some(m) = moduli(r)
        {
            m.shear *= 0.5;
        }
    });
}

#[test]
fn z2_rate_pass_fail_and_not_an_end_point_test() {
    passes(z2_decreases_fastest_in_a);
    // A decreases more slowly than C and D.
    fails(z2_decreases_fastest_in_a, |r| {
        if r.protocol == A {
            let k = if r.ascending { r.index } else { 16 - r.index } as f64;
            r.z2 = 1.6 - 0.01 * k;
        }
    });
    // A's Z(2) rises up to 1 MPa, then falls steeply: the end points (−54 %) would pass an
    // end-point reading, the rate over the first two decades does not.
    fails(z2_decreases_fastest_in_a, |r| {
        if r.protocol == A {
            let k = if r.ascending { r.index } else { 16 - r.index } as f64;
            r.z2 = if k <= 4.0 {
                1.6 + 0.01 * k
            } else {
                1.64 - 0.2 * (k - 4.0)
            };
        }
    });
}

#[test]
fn z2_above_1mpa_is_information() {
    let c = z2_above_1mpa(&synthetic(2));
    assert_eq!(c.verdict, Verdict::Info);
    assert!(c.numbers.contains("A: -0.0"), "{}", c.numbers);
    let mut rows = synthetic(1);
    rows.retain(|r| r.pressure < 1e6);
    assert_eq!(z2_above_1mpa(&rows).verdict, Verdict::NoData);
}

#[test]
fn slope_recovers_a_line_in_ln_p() {
    let rows = synthetic(2);
    let (s, rms) = slope(
        &rows,
        C,
        |r| r.ascending,
        |r| Some(3.0 - 0.25 * r.pressure.ln()),
    )
    .unwrap();
    assert!((s + 0.25).abs() < 1e-12 && rms < 1e-12);
    assert!(slope(&rows, C, |r| r.index == 0, |r| Some(r.z2)).is_none());
}

#[test]
fn mobilization_first_step_pass_fail() {
    passes(mobilization_first_step);
    fails(mobilization_first_step, |r| {
        if r.protocol == A {
            r.mobilization = 0.0;
        }
    });
}

#[test]
fn bulk_exponents_pass_fail() {
    passes(bulk_exponents);
    fails(bulk_exponents, |r| {
        let f = (r.pressure / 1e4).powf(0.2);
        if r.protocol == A
            && let Some(m) = moduli(r)
        {
            m.bulk *= f;
        }
    });
}

#[test]
fn shear_exponents_c_d_pass_fail() {
    passes(shear_exponents_c_d);
    fails(shear_exponents_c_d, |r| {
        let f = (r.pressure / 1e4).powf(-1.0 / 6.0);
        if r.protocol == D
            && let Some(m) = moduli(r)
        {
            m.shear *= f;
        }
    });
}

#[test]
fn z_rise_effect_pass_fail() {
    passes(z_rise_small_effect_on_exponents);
    // z of B rises as P^0.15: its part of the Voigt exponent is 0.1.
    fails(z_rise_small_effect_on_exponents, |r| {
        if r.protocol == B {
            r.z *= (r.pressure / 1e4).powf(0.15);
        }
    });
    // B of A rises as P^{1/2} over the whole branch.
    fails(z_rise_small_effect_on_exponents, |r| {
        let f = (r.pressure / 1e4).powf(1.0 / 6.0);
        if r.protocol == A
            && let Some(m) = moduli(r)
        {
            m.bulk *= f;
        }
    });
}

#[test]
fn b_moduli_close_to_a_pass_fail() {
    passes(b_moduli_close_to_a);
    fails(b_moduli_close_to_a, |r| {
        if r.protocol == B
            && r.index == 6
            && let Some(m) = moduli(r)
        {
            m.shear *= 0.7;
        }
    });
}

#[test]
fn shear_below_half_bulk_pass_fail() {
    passes(shear_below_half_bulk);
    fails(shear_below_half_bulk, |r| {
        if r.protocol == D
            && let Some(m) = moduli(r)
        {
            m.shear = 0.6 * m.bulk;
        }
    });
}

#[test]
fn exact_bulk_bracket_pass_fail_no_data() {
    passes(exact_bulk_bracket);
    // The exact lower bound above B in one state.
    fails(exact_bulk_bracket, |r| {
        if r.protocol == A
            && r.sample == 1
            && r.index == 8
            && let Some(m) = moduli(r)
        {
            m.bulk_reuss_exact = Some(m.bulk * (1.0 + 1e-6));
        }
    });
    // B above the affine bulk modulus.
    fails(exact_bulk_bracket, |r| {
        if r.protocol == C
            && r.index == 0
            && let Some(m) = moduli(r)
        {
            m.affine_bulk = 0.999 * m.bulk;
        }
    });
    // Old records: no exact bound.
    let v = verdict_after(exact_bulk_bracket, |r| {
        if let Some(m) = moduli(r) {
            m.bulk_reuss_exact = None;
        }
    });
    assert_eq!(v, Verdict::NoData);
}

#[test]
fn exact_reuss_of_old_records_is_missing() {
    use crate::rows::bulk_reuss_exact;
    let json = r#"{"bulk_pa":1.0,"shear_pa":1.0,"stiffness_pa":[[0,0,0,0,0,0],[0,0,0,0,0,0],[0,0,0,0,0,0],[0,0,0,0,0,0],[0,0,0,0,0,0],[0,0,0,0,0,0]],"anisotropy_normal":0,"anisotropy_shear":0,"residual":0,"affine_bulk_pa":1,"affine_shear_pa":1,"bulk_voigt_pa":1,"shear_voigt_pa":1,"bulk_reuss_pa":1,"floppy_modes":0,"rattlers":0,"dof":0,"wall_seconds":0}"#;
    let mut m: granpack_protocol::ModuliRecord = serde_json::from_str(json).unwrap();
    assert_eq!(bulk_reuss_exact(&m), None);
    m.bulk_reuss_exact_pa = 2.5e9;
    assert_eq!(bulk_reuss_exact(&m), Some(2.5e9));
    m.bulk_reuss_exact_pa = f64::NAN;
    assert_eq!(bulk_reuss_exact(&m), None);
}

#[test]
fn shear_below_affine_pass_fail() {
    passes(shear_below_affine);
    fails(shear_below_affine, |r| {
        if r.protocol == D
            && r.index == 3
            && r.sample == 2
            && let Some(m) = moduli(r)
        {
            m.shear = m.affine_shear * (1.0 + 1e-6);
        }
    });
}

#[test]
fn paper_formula_bracket_is_information_with_the_count() {
    let mut rows = synthetic(3);
    for r in rows.iter_mut() {
        if r.protocol == A
            && r.index == 8
            && r.sample == 0
            && let Some(m) = moduli(r)
        {
            m.bulk_reuss = 1.01 * m.bulk;
        }
    }
    let c = paper_formula_bracket(&rows);
    assert_eq!(c.verdict, Verdict::Info);
    assert!(
        c.numbers.starts_with("1 of 108 states outside"),
        "{}",
        c.numbers
    );
    // 1 % is within the allowance 2⟨h⟩/a at the top state (⟨h⟩/a = 0.046 there).
    assert!(c.numbers.contains("allowance 0 outside"), "{}", c.numbers);
}

#[test]
fn narrow_bracketing_pass_fail() {
    passes(narrow_bracketing);
    fails(narrow_bracketing, |r| {
        if r.protocol == C
            && let Some(m) = moduli(r)
        {
            m.bulk_reuss = 0.5 * m.bulk;
        }
    });
}

#[test]
fn moment_product_pass_fail_and_exception() {
    passes(moment_product);
    // A well-coordinated state at 10 MPa with a broad distribution: FAIL.
    fails(moment_product, |r| {
        if r.protocol == A && r.index == 6 && r.sample == 0 {
            r.z5_3 = 1.4;
        }
    });
    // A poorly coordinated state at high pressure: FAIL (the exception needs both).
    fails(moment_product, |r| {
        if r.protocol == C && r.index == 6 && r.sample == 0 {
            r.z_star = 4.6;
            r.z5_3 = 1.4;
        }
    });
    // Few contacts at low pressure: excepted, still PASS.
    let v = verdict_after(moment_product, |r| {
        if r.protocol == C && r.index == 0 {
            r.z5_3 = 1.4;
        }
    });
    assert_eq!(v, Verdict::Pass);
}

#[test]
fn affine_ratio_pass_fail() {
    passes(affine_ratio);
    // Tangential stiffness below α_T K_N: the ratio falls below c.
    fails(affine_ratio, |r| {
        if r.protocol == D
            && r.index == 2
            && let Some(m) = moduli(r)
        {
            m.affine_shear = (6.0 + 9.0 * 0.75) / 10.0 * m.affine_bulk;
        }
    });
    // Above c by more than the anisotropy allowance (0.01 in the synthetic rows).
    fails(affine_ratio, |r| {
        if r.protocol == B
            && r.index == 5
            && let Some(m) = moduli(r)
        {
            m.affine_shear = 1.02 * m.shear_voigt / m.bulk_voigt * m.affine_bulk;
        }
    });
}

#[test]
fn voigt_overestimates_shear_for_c_pass_fail() {
    passes(voigt_overestimates_shear_for_c);
    fails(voigt_overestimates_shear_for_c, |r| {
        if r.protocol == C
            && let Some(m) = moduli(r)
        {
            m.shear_voigt = 1.5 * m.shear;
        }
    });
}

#[test]
fn c_like_d_pass_fail() {
    passes(c_like_d);
    fails(c_like_d, |r| {
        if r.protocol == D
            && let Some(m) = moduli(r)
        {
            m.bulk *= 1.5;
        }
    });
}

#[test]
fn a_unlike_c_pass_fail() {
    passes(a_unlike_c);
    fails(a_unlike_c, |r| {
        if r.protocol == A {
            r.moduli = synthetic_row(C, r.sample, r.index).moduli;
        }
    });
}

#[test]
fn mean_force_identity_pass_fail() {
    passes(mean_force_identity);
    fails(mean_force_identity, |r| {
        if r.index == 2 && r.protocol == B {
            r.mean_force = 1.05;
        }
    });
}
