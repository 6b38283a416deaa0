//! The claims on the moduli: exponents, the comparison of protocols, the bounds (exact ones as
//! tests, the paper's formulas for information) and the affine ratio.

use super::{
    Claim, Verdict, ascending_exponent, bulk, claim, first_offenders, fmt_mr, index_at_pressure,
    mean_at, no_data, phi, shear, with_moduli,
};
use crate::rows::{ModuliRow, Row};
use crate::stats::{at, exponent, series};
use granpack_protocol::Protocol::*;

/// 10. B ∝ P^{1/3} for A, a little faster for C, D.
pub fn bulk_exponents(cycle: &[Row]) -> Claim {
    let paper = "B ∝ ~P^{1/3} for A, and a little faster for C and D";
    let test = "effective exponent d ln B/d ln P between 10 kPa and 1 MPa (per sample, mean ± r.m.s.): A within 1/3 ± 0.08; C and D larger than A";
    let Some(i) = index_at_pressure(cycle, 1e6, true) else {
        return no_data(paper, test);
    };
    let (Some(a), Some(c), Some(d)) = (
        exponent(cycle, A, 0, i, bulk),
        exponent(cycle, C, 0, i, bulk),
        exponent(cycle, D, 0, i, bulk),
    ) else {
        return no_data(paper, test);
    };
    claim(
        paper,
        test,
        (a.0 - 1.0 / 3.0).abs() <= 0.08 && c.0 > a.0 && d.0 > a.0,
        format!("A {}, C {}, D {}", fmt_mr(a), fmt_mr(c), fmt_mr(d)),
    )
}

/// 11. G of C and D nearly as P^{1/2}.
pub fn shear_exponents_c_d(cycle: &[Row]) -> Claim {
    let paper = "G of C and D rises nearly as P^{1/2}";
    let test = "effective exponent d ln G/d ln P between 10 kPa and 1 MPa closer to 1/2 than to 1/3 (> 5/12) for C and D";
    let Some(i) = index_at_pressure(cycle, 1e6, true) else {
        return no_data(paper, test);
    };
    let (Some(c), Some(d)) = (
        exponent(cycle, C, 0, i, shear),
        exponent(cycle, D, 0, i, shear),
    ) else {
        return no_data(paper, test);
    };
    let a = exponent(cycle, A, 0, i, shear).map_or("n/a".into(), fmt_mr);
    claim(
        paper,
        test,
        c.0 > 5.0 / 12.0 && d.0 > 5.0 / 12.0,
        format!("C {}, D {} (A {a})", fmt_mr(c), fmt_mr(d)),
    )
}

/// 12. The rise of z with P changes the exponents little (highly coordinated samples).
pub fn z_rise_small_effect_on_exponents(cycle: &[Row]) -> Claim {
    let paper = "the increase of z with P does not entail large effects (B nearly as P^{1/3}, with a small effect of \
                 contact creation, in highly coordinated samples)";
    let test = "least-squares exponents over the ascending branch 10 kPa … 100 MPa, per sample, for A and B: \
                d ln B/d ln P within 1/3 ± 0.08 (the tolerance of the P^{1/3} claim), and the part of the Voigt \
                formula's exponent due to z, n(B_Voigt) − n(B_Voigt z^{−2/3}) = (2/3) d ln z/d ln P, below 0.08; \
                C and D reported beside";
    let voigt = |r: &Row| r.moduli.map(|m| m.bulk_voigt);
    let voigt_fixed_z = |r: &Row| r.moduli.map(|m| m.bulk_voigt / r.z.powf(2.0 / 3.0));
    let mut ok = true;
    let mut nums = Vec::new();
    for p in [A, B, C, D] {
        let (Some(nb), Some(nv), Some(nf)) = (
            ascending_exponent(cycle, p, bulk),
            ascending_exponent(cycle, p, voigt),
            ascending_exponent(cycle, p, voigt_fixed_z),
        ) else {
            if matches!(p, A | B) {
                return no_data(paper, test);
            }
            continue;
        };
        if matches!(p, A | B) {
            ok &= (nb.0 - 1.0 / 3.0).abs() <= 0.08 && (nv.0 - nf.0).abs() < 0.08;
        }
        nums.push(format!(
            "{p}: n(B) = {}, n(B_Voigt) = {:.3}, n(B_Voigt, z fixed) = {:.3} (z's part {:+.3})",
            fmt_mr(nb),
            nv.0,
            nf.0,
            nv.0 - nf.0
        ));
    }
    claim(paper, test, ok, nums.join("; "))
}

/// 13. B's moduli very close to A's.
pub fn b_moduli_close_to_a(cycle: &[Row]) -> Claim {
    let paper = "results (moduli) for configurations B are very close to those of A samples";
    let test = "at every ascending state with moduli, |B_B − B_A|/B_A < 0.2 and |G_B − G_A|/G_A < 0.2 (means; the \
                reading of \"very similar\" used for C and D), and at 10 kPa |G_B − G_A| < |G_B − G_C| (B sits with \
                A, not with the poorly coordinated C)";
    let (ba, bb, ga, gb) = (
        series(cycle, A, bulk),
        series(cycle, B, bulk),
        series(cycle, A, shear),
        series(cycle, B, shear),
    );
    let mut worst = (0.0f64, 0.0f64, 0usize, 0usize);
    let mut states = 0;
    for a in &ba {
        let (Some(b), Some(g_a), Some(g_b)) =
            (at(&bb, a.index), at(&ga, a.index), at(&gb, a.index))
        else {
            continue;
        };
        states += 1;
        let (db, dg) = (
            (b.mean - a.mean).abs() / a.mean,
            (g_b.mean - g_a.mean).abs() / g_a.mean,
        );
        if db > worst.0 {
            worst.0 = db;
            worst.2 = a.index;
        }
        if dg > worst.1 {
            worst.1 = dg;
            worst.3 = a.index;
        }
    }
    let (Some(g_a), Some(g_b), Some(g_c)) = (
        mean_at(cycle, A, 0, shear),
        mean_at(cycle, B, 0, shear),
        mean_at(cycle, C, 0, shear),
    ) else {
        return no_data(paper, test);
    };
    if states == 0 {
        return no_data(paper, test);
    }
    claim(
        paper,
        test,
        worst.0 < 0.2 && worst.1 < 0.2 && (g_b - g_a).abs() < (g_b - g_c).abs(),
        format!(
            "over {states} states max |ΔB|/B_A = {:.3} (state {}), max |ΔG|/G_A = {:.3} (state {}); G at 10 kPa (MPa): A {:.1}, B {:.1}, C {:.1}",
            worst.0,
            worst.2,
            worst.1,
            worst.3,
            g_a / 1e6,
            g_b / 1e6,
            g_c / 1e6
        ),
    )
}

/// 14. G < B/2 at low P for C and D.
pub fn shear_below_half_bulk(cycle: &[Row]) -> Claim {
    let paper = "G < B/2 at low pressure for C and D";
    let test = "mean G < mean B / 2 at 10 kPa for C and D";
    let ratio = |p| Some(mean_at(cycle, p, 0, shear)? / mean_at(cycle, p, 0, bulk)?);
    let (Some(c), Some(d)) = (ratio(C), ratio(D)) else {
        return no_data(paper, test);
    };
    claim(
        paper,
        test,
        c < 0.5 && d < 0.5,
        format!(
            "G/B: C {c:.3}, D {d:.3} (A {})",
            ratio(A).map_or("n/a".into(), |a| format!("{a:.3}"))
        ),
    )
}

/// 15. The exact bracket of B: Reuss from the contact list below, affine above (theorems).
pub fn exact_bulk_bracket(cycle: &[Row]) -> Claim {
    let paper = "B_Reuss ≤ B ≤ B_Voigt (paper eq. 5–6), with the bounds computed exactly from the contact list";
    let test = "B_Reuss,exact (1 − 10⁻⁹) ≤ B ≤ B_affine (1 + 10⁻⁹) in every sample and state with moduli \
                (B_Reuss,exact: minimum complementary energy with the scaled-force trial field on the solver's \
                backbone and stiffnesses, record field `bulk_reuss_exact_pa`; B_affine: the strain block of the \
                stiffness matrix, no relaxation)";
    let states = with_moduli(cycle);
    if states.is_empty() {
        return no_data(paper, test);
    }
    let missing = states
        .iter()
        .filter(|(_, m)| m.bulk_reuss_exact.is_none())
        .count();
    if missing > 0 {
        return Claim {
            paper,
            test,
            verdict: Verdict::NoData,
            numbers: format!(
                "{missing} of {} states with moduli have no `bulk_reuss_exact_pa` (records written before the exact bound)",
                states.len()
            ),
        };
    }
    let mut bad = Vec::new();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for (r, m) in &states {
        let reuss = m.bulk_reuss_exact.unwrap_or(f64::NAN);
        lo = lo.min(m.bulk / reuss);
        hi = hi.max(m.bulk / m.affine_bulk);
        // Negated comparisons so that a NaN counts as outside.
        if !(m.bulk >= reuss * (1.0 - 1e-9) && m.bulk <= m.affine_bulk * (1.0 + 1e-9)) {
            bad.push(format!(
                "{}#{} state {}: {:.4e} ≤ {:.4e} ≤ {:.4e}",
                r.protocol, r.sample, r.index, reuss, m.bulk, m.affine_bulk
            ));
        }
    }
    claim(
        paper,
        test,
        bad.is_empty(),
        format!(
            "{} of {} states outside{}; min B/B_Reuss,exact = {lo:.4}, max B/B_affine = {hi:.4}",
            bad.len(),
            states.len(),
            first_offenders(&bad)
        ),
    )
}

/// 16. G never exceeds its affine value (a theorem for the solver's network).
pub fn shear_below_affine(cycle: &[Row]) -> Claim {
    let paper = "the relaxed shear modulus never exceeds the affine (Voigt-type) one computed from the contact list";
    let test = "G ≤ G_affine (1 + 10⁻⁹) in every state with moduli";
    let states = with_moduli(cycle);
    if states.is_empty() {
        return no_data(paper, test);
    }
    let bad = states
        .iter()
        .filter(|(_, m)| m.shear.is_nan() || m.shear > m.affine_shear * (1.0 + 1e-9))
        .count();
    let max = states
        .iter()
        .map(|(_, m)| m.shear / m.affine_shear)
        .fold(0.0, f64::max);
    claim(
        paper,
        test,
        bad == 0,
        format!(
            "{bad} of {} states above the affine shear modulus; max G/G_affine = {max:.4}",
            states.len()
        ),
    )
}

/// 17. The paper's bound formulas against B, for information.
pub fn paper_formula_bracket(cycle: &[Row]) -> Claim {
    let paper = "B_Reuss ≤ B ≤ B_Voigt with the paper's formulas (eq. 5–6)";
    let test = "information, not a test: the formulas take branch length a (not a − h) and the rigid-limit \
                ⟨F_N⟩ = πa²P/(zΦ) of eq. 4, both off by O(h/a), and no geometric terms, so at high P (⟨h⟩/a ≈ 2·10⁻² \
                at 100 MPa) eq. 6 is no longer a bound; counted strictly (ε = 10⁻⁶) and within an O(h/a) allowance \
                of 2⟨h⟩/a; the exact bounds are tested above";
    let states = with_moduli(cycle);
    if states.is_empty() {
        return no_data(paper, test);
    }
    let outside = |m: &ModuliRow, eps: f64| {
        m.bulk < m.bulk_reuss * (1.0 - eps) || m.bulk > m.bulk_voigt * (1.0 + eps)
    };
    let bad: Vec<String> = states
        .iter()
        .filter(|(_, m)| outside(m, 1e-6))
        .map(|(r, m)| {
            format!(
                "{}#{} state {} (⟨h⟩/a = {:.1e}): B_Reuss/B = {:.4}",
                r.protocol,
                r.sample,
                r.index,
                r.mean_deflection,
                m.bulk_reuss / m.bulk
            )
        })
        .collect();
    let allowed = states
        .iter()
        .filter(|(r, m)| outside(m, 1e-6 + 2.0 * r.mean_deflection))
        .count();
    let (lo, hi) = states
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), (_, m)| {
            (lo.min(m.bulk / m.bulk_voigt), hi.max(m.bulk_reuss / m.bulk))
        });
    Claim {
        paper,
        test,
        verdict: Verdict::Info,
        numbers: format!(
            "{} of {} states outside{}; with the O(h/a) allowance {allowed} outside; min B/B_Voigt = {lo:.4}, max B_Reuss/B = {hi:.4}",
            bad.len(),
            states.len(),
            first_offenders(&bad)
        ),
    }
}

/// 18. Narrow bracketing of B by the paper's formulas.
pub fn narrow_bracketing(cycle: &[Row]) -> Claim {
    let paper = "relatively narrow bracketing of B in all cases (Z(1/3)Z(5/3) exceeds 1.15 only at low P with few contacts; r_TN²/α_T ≤ 0.11)";
    let test = "B_Voigt/B_Reuss < 1.3 (≈ 1.15 × 1.11) for every A and C state with moduli";
    let ac: Vec<f64> = with_moduli(cycle)
        .iter()
        .filter(|(r, _)| matches!(r.protocol, A | C))
        .map(|(_, m)| m.bulk_voigt / m.bulk_reuss)
        .collect();
    if ac.is_empty() {
        return no_data(paper, test);
    }
    let max = ac.iter().cloned().fold(0.0, f64::max);
    claim(
        paper,
        test,
        max < 1.3,
        format!("max B_Voigt/B_Reuss = {max:.3} over {} states", ac.len()),
    )
}

/// 19. Z(1/3)·Z(5/3) ≤ 1.15 except with few contacts at low pressure.
pub fn moment_product(cycle: &[Row]) -> Claim {
    let paper =
        "the product Z(1/3)Z(5/3) only exceeds 1.15 for systems with few contacts at low pressure";
    let test = "Z(1/3)·Z(5/3) ≤ 1.15 in every sample and ascending state (the states whose moduli and bounds the \
                paper discusses there), except those with few contacts at low pressure, read as z* < 5 (below the \
                midpoint of the isostatic values 4, frictional, and 6, frictionless) and P < 1 MPa (the lower half, \
                in ln P, of the cycle); the excepted states and the descending branch are reported beside";
    let product = |r: &Row| r.z1_3 * r.z5_3;
    let excepted = |r: &Row| r.z_star < 5.0 && r.pressure < 1e6 * (1.0 - 1e-9);
    let up: Vec<&Row> = cycle.iter().filter(|r| r.ascending).collect();
    let (ex, tested): (Vec<&Row>, Vec<&Row>) = up.iter().partition(|r| excepted(r));
    if tested.is_empty() {
        return no_data(paper, test);
    }
    let bad: Vec<&&Row> = tested
        .iter()
        .filter(|r| product(r).is_nan() || product(r) > 1.15)
        .collect();
    let list = bad
        .iter()
        .take(6)
        .map(|r| {
            format!(
                "{}#{} state {} ({:.3}, z* = {:.2}, P = {:.2e} Pa)",
                r.protocol,
                r.sample,
                r.index,
                product(r),
                r.z_star,
                r.pressure
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let max = |v: &[&Row]| v.iter().map(|r| product(r)).fold(f64::NAN, f64::max);
    let over = |v: &[&Row]| v.iter().filter(|r| product(r) > 1.15).count();
    let down: Vec<&Row> = cycle.iter().filter(|r| !r.ascending).collect();
    let down_tested: Vec<&Row> = down.iter().filter(|r| !excepted(r)).copied().collect();
    claim(
        paper,
        test,
        bad.is_empty(),
        format!(
            "{} of {} tested states above 1.15 (max {:.3}){}; excepted ascending states: {} ({} above 1.15, max {:.3}); \
             descending branch outside the exception: {} of {} above 1.15 (max {:.3})",
            bad.len(),
            tested.len(),
            max(&tested),
            if list.is_empty() {
                String::new()
            } else {
                format!(": {list}")
            },
            ex.len(),
            over(&ex),
            max(&ex),
            over(&down_tested),
            down_tested.len(),
            max(&down_tested)
        ),
    )
}

/// 20. The ratio of the affine moduli from the contact list against the Voigt coefficient.
pub fn affine_ratio(cycle: &[Row]) -> Claim {
    let paper = "G_Voigt = 1.34 B_Voigt (eq. 5, (6 + 9α_T)/10 with α_T = K_T/K_N = 2(1 − ν)/(2 − ν), ν = 0.3)";
    let test = "in every state with moduli, the ratio of the affine moduli computed from the contact list against \
                c = (6 + 9α_T)/10 (the coefficient of the record's Voigt formula, G_Voigt/B_Voigt): \
                c (1 − 10⁻⁹) ≤ G_aff/B_aff ≤ c (1 + ε_fab), ε_fab = the larger relative spread of C11..C33 and \
                C44..C66. With K_T = α_T K_N in every contact the orientation average G_aff does not depend on the \
                contact fabric, and the stress-controlled B_aff lies below the strain-controlled Σ C_ab/9 by second \
                order in the fabric anisotropy, so the ratio can only exceed c, by less than ε_fab (the spread of the \
                relaxed tensor, a generous first-order allowance); it fails if K_T/K_N differs from α_T or the \
                averages are wrong";
    let states = with_moduli(cycle);
    if states.is_empty() {
        return no_data(paper, test);
    }
    let mut bad = Vec::new();
    let (mut lo, mut hi, mut c_seen) = (f64::INFINITY, f64::NEG_INFINITY, f64::NAN);
    for (r, m) in &states {
        let c = m.shear_voigt / m.bulk_voigt;
        c_seen = c;
        let dev = (m.affine_shear / m.affine_bulk) / c - 1.0;
        let eps = m.anisotropy_normal.max(m.anisotropy_shear);
        lo = lo.min(dev);
        hi = hi.max(dev);
        if !(dev >= -1e-9 && dev <= eps) {
            bad.push(format!(
                "{}#{} state {}: ratio/c − 1 = {dev:+.2e}, ε_fab = {eps:.3}",
                r.protocol, r.sample, r.index
            ));
        }
    }
    claim(
        paper,
        test,
        bad.is_empty(),
        format!(
            "c = {c_seen:.4}; G_aff/(c B_aff) − 1 in [{lo:+.2e}, {hi:+.2e}] over {} states; {} outside{}",
            states.len(),
            bad.len(),
            first_offenders(&bad)
        ),
    )
}

/// 21. G_Voigt overestimates G badly for C.
pub fn voigt_overestimates_shear_for_c(cycle: &[Row]) -> Claim {
    let paper = "G_Voigt overestimates G badly for C (with G < B/2 and G_Voigt = 1.34 B_Voigt ≥ 1.34 B the paper implies G_Voigt/G > 2.68)";
    let test = "mean G_Voigt / mean G at 10 kPa > 2 for C, and larger for C than for A";
    let r = |p| {
        Some(
            mean_at(cycle, p, 0, |r| r.moduli.map(|m| m.shear_voigt))?
                / mean_at(cycle, p, 0, shear)?,
        )
    };
    let (Some(c), Some(a)) = (r(C), r(A)) else {
        return no_data(paper, test);
    };
    claim(
        paper,
        test,
        c > 2.0 && c > a,
        format!("G_Voigt/G: C {c:.2}, A {a:.2}"),
    )
}

/// 22. Moduli governed by z, not Φ: C ≈ D.
pub fn c_like_d(cycle: &[Row]) -> Claim {
    let paper = "moduli governed by coordination, not density: C ≈ D although Φ_C > Φ_D";
    let test = "at 10 kPa |B_C − B_D|/B_D < 0.2 and |G_C − G_D|/G_D < 0.2, while Φ_C − Φ_D > 0.015 (paper: 0.029)";
    let m = |p, f: fn(&Row) -> Option<f64>| mean_at(cycle, p, 0, f);
    let (Some(bc), Some(bd), Some(gc), Some(gd), Some(pc), Some(pd)) = (
        m(C, bulk),
        m(D, bulk),
        m(C, shear),
        m(D, shear),
        m(C, phi),
        m(D, phi),
    ) else {
        return no_data(paper, test);
    };
    let (db, dg) = ((bc - bd).abs() / bd, (gc - gd).abs() / gd);
    claim(
        paper,
        test,
        db < 0.2 && dg < 0.2 && pc - pd > 0.015,
        format!(
            "|ΔB|/B_D = {db:.3}, |ΔG|/G_D = {dg:.3}, Φ_C − Φ_D = {:+.4}",
            pc - pd
        ),
    )
}

/// 23. Moduli governed by z, not Φ: A and C differ.
pub fn a_unlike_c(cycle: &[Row]) -> Claim {
    let paper = "moduli governed by coordination, not density: A and C have the same Φ but different moduli";
    let test = "at 10 kPa |G_A − G_C| > |G_C − G_D| and |B_A − B_C| > |B_C − B_D|";
    let m = |p, f: fn(&Row) -> Option<f64>| mean_at(cycle, p, 0, f);
    let (Some(ba), Some(bc), Some(bd), Some(ga), Some(gc), Some(gd)) = (
        m(A, bulk),
        m(C, bulk),
        m(D, bulk),
        m(A, shear),
        m(C, shear),
        m(D, shear),
    ) else {
        return no_data(paper, test);
    };
    claim(
        paper,
        test,
        (ga - gc).abs() > (gc - gd).abs() && (ba - bc).abs() > (bc - bd).abs(),
        format!(
            "B (MPa): A {:.1}, C {:.1}, D {:.1}; G (MPa): A {:.1}, C {:.1}, D {:.1}",
            ba / 1e6,
            bc / 1e6,
            bd / 1e6,
            ga / 1e6,
            gc / 1e6,
            gd / 1e6
        ),
    )
}
