//! The paper's qualitative statements (the text of Agnolin & Roux 2005, summarised in `docs/physics.md` §8) as tests on
//! the cycle rows: one small function per claim, each returning a [`Claim`] with its verdict and
//! the numbers, each unit-tested on synthetic rows that make it pass and rows that make it fail.
//!
//! Thresholds come from the paper's words (the test text says which), never from our results. A
//! statement that holds by construction of a formula is not tested as such: it is replaced by a
//! test on quantities computed independently (the affine ratio from the contact list). The
//! paper's bound formulas, used by the paper outside their range of validity at high P, are
//! compared with B as information ([`Verdict::Info`], not counted); the exact bounds computed
//! from the contact list are the test.

use crate::rows::{ModuliRow, Row};
use crate::stats::{Point, at, series};
use granpack_protocol::{Protocol, mean_rms};

/// Verdict of a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The data satisfy the claim.
    Pass,
    /// The data contradict the claim.
    Fail,
    /// The data needed are missing (e.g. no moduli at that state, or a record field absent).
    NoData,
    /// A comparison reported for information, not a test (not counted as PASS or FAIL).
    Info,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::Pass => "PASS",
            Verdict::Fail => "FAIL",
            Verdict::NoData => "NO DATA",
            Verdict::Info => "INFO",
        })
    }
}

/// One qualitative statement of the paper, tested on the data.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// What the paper says (its text, or its Table 1 and figures).
    pub paper: &'static str,
    /// The test applied, with its threshold.
    pub test: &'static str,
    /// Outcome.
    pub verdict: Verdict,
    /// The numbers.
    pub numbers: String,
}

/// Every claim, in the order of REPORT.md.
pub const CLAIMS: &[fn(&[Row]) -> Claim] = &[
    phi_reversible,
    density_differences_kept,
    a_coordination_drops,
    coordination_change_specific_to_a,
    same_density_different_coordination,
    a_and_c_similar_at_high_pressure,
    z2_decreases_fastest_in_a,
    z2_above_1mpa,
    mobilization_first_step,
    bulk_exponents,
    shear_exponents_c_d,
    z_rise_small_effect_on_exponents,
    b_moduli_close_to_a,
    shear_below_half_bulk,
    exact_bulk_bracket,
    shear_below_affine,
    paper_formula_bracket,
    narrow_bracketing,
    moment_product,
    affine_ratio,
    voigt_overestimates_shear_for_c,
    c_like_d,
    a_unlike_c,
    mean_force_identity,
];

/// The claims tested on the cycle rows (none when there are no rows).
pub fn claims(cycle: &[Row]) -> Vec<Claim> {
    if cycle.is_empty() {
        return Vec::new();
    }
    CLAIMS.iter().map(|f| f(cycle)).collect()
}

use Protocol::*;

fn claim(paper: &'static str, test: &'static str, ok: bool, numbers: String) -> Claim {
    Claim {
        paper,
        test,
        verdict: if ok { Verdict::Pass } else { Verdict::Fail },
        numbers,
    }
}

/// The first four offending states, as ` (a; b; c; d)`, or nothing when there are none.
fn first_offenders(bad: &[String]) -> String {
    if bad.is_empty() {
        String::new()
    } else {
        format!(" ({})", bad[..bad.len().min(4)].join("; "))
    }
}

fn no_data(paper: &'static str, test: &'static str) -> Claim {
    Claim {
        paper,
        test,
        verdict: Verdict::NoData,
        numbers: "missing states".into(),
    }
}

/// Index of the last state of the cycle.
fn last(cycle: &[Row]) -> usize {
    cycle.iter().map(|r| r.index).max().unwrap_or(0)
}

/// Index of the last ascending state (the top of the cycle).
fn top(cycle: &[Row]) -> Option<usize> {
    cycle.iter().filter(|r| r.ascending).map(|r| r.index).max()
}

fn index_at_pressure(rows: &[Row], pressure: f64, ascending: bool) -> Option<usize> {
    rows.iter()
        .find(|r| r.ascending == ascending && (r.pressure / pressure - 1.0).abs() < 1e-6)
        .map(|r| r.index)
}

/// Mean over samples of `f` at schedule `index` of `protocol`.
fn mean_at(
    cycle: &[Row],
    p: Protocol,
    index: usize,
    f: impl Fn(&Row) -> Option<f64>,
) -> Option<f64> {
    Some(at(&series(cycle, p, f), index)?.mean)
}

fn phi(r: &Row) -> Option<f64> {
    Some(r.phi)
}
fn z_star(r: &Row) -> Option<f64> {
    Some(r.z_star)
}
fn bulk(r: &Row) -> Option<f64> {
    r.moduli.map(|m| m.bulk)
}
fn shear(r: &Row) -> Option<f64> {
    r.moduli.map(|m| m.shear)
}

fn fmt_pm(p: Point) -> String {
    format!("{:.4} ± {:.4}", p.mean, p.rms)
}

fn fmt_mr(v: (f64, f64)) -> String {
    format!("{:.3} ± {:.3}", v.0, v.1)
}

fn with_moduli(cycle: &[Row]) -> Vec<(&Row, ModuliRow)> {
    cycle
        .iter()
        .filter_map(|r| r.moduli.map(|m| (r, m)))
        .collect()
}

/// Per-sample least-squares slope of `y` against ln P over the rows of `protocol` kept by
/// `keep` (at least two states with a finite `y`), mean ± r.m.s. over samples.
pub fn slope(
    rows: &[Row],
    protocol: Protocol,
    keep: impl Fn(&Row) -> bool,
    y: impl Fn(&Row) -> Option<f64>,
) -> Option<(f64, f64)> {
    let mut samples: Vec<usize> = rows
        .iter()
        .filter(|r| r.protocol == protocol)
        .map(|r| r.sample)
        .collect();
    samples.sort_unstable();
    samples.dedup();
    let mut values = Vec::new();
    for s in samples {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.protocol == protocol && r.sample == s && keep(r))
            .filter_map(|r| Some((r.pressure.ln(), y(r)?)))
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect();
        if pts.len() < 2 {
            continue;
        }
        let n = pts.len() as f64;
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
        let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
        let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
        if sxx > 0.0 {
            values.push(sxy / sxx);
        }
    }
    (!values.is_empty()).then(|| mean_rms(&values))
}

/// Least-squares exponent d ln X/d ln P over the ascending states (`None` where X ≤ 0).
fn ascending_exponent(
    rows: &[Row],
    protocol: Protocol,
    x: impl Fn(&Row) -> Option<f64>,
) -> Option<(f64, f64)> {
    slope(
        rows,
        protocol,
        |r| r.ascending,
        |r| x(r).filter(|v| *v > 0.0).map(f64::ln),
    )
}

/// 1. Φ nearly reversible.
pub fn phi_reversible(cycle: &[Row]) -> Claim {
    let paper = "Φ nearly reversible over the cycle (changes in Φ very nearly reversible)";
    let test = "|Φ_end − Φ_start| < 0.01 (a third of the Φ_A − Φ_D gap of Table 1) for A, C and D";
    let end = last(cycle);
    let mut ok = true;
    let mut nums = Vec::new();
    for p in [A, C, D] {
        let s = series(cycle, p, phi);
        let (Some(a), Some(b)) = (at(&s, 0), at(&s, end)) else {
            return no_data(paper, test);
        };
        let d = (b.mean - a.mean).abs();
        ok &= d < 0.01;
        nums.push(format!("{p}: {:.4} → {:.4} (|Δ| = {d:.4})", a.mean, b.mean));
    }
    claim(paper, test, ok, nums.join("; "))
}

/// 2. Density differences maintained after one cycle.
pub fn density_differences_kept(cycle: &[Row]) -> Claim {
    let paper =
        "density differences between A, C and D are maintained at low pressure after one cycle";
    let test = "after the cycle Φ_D < Φ_A and Φ_D < Φ_C, each by more than 0.01";
    let end = last(cycle);
    let (Some(a), Some(c), Some(d)) = (
        mean_at(cycle, A, end, phi),
        mean_at(cycle, C, end, phi),
        mean_at(cycle, D, end, phi),
    ) else {
        return no_data(paper, test);
    };
    claim(
        paper,
        test,
        a - d > 0.01 && c - d > 0.01,
        format!("Φ_A = {a:.4}, Φ_C = {c:.4}, Φ_D = {d:.4}"),
    )
}

/// 3. z* of A drops irreversibly.
pub fn a_coordination_drops(cycle: &[Row]) -> Claim {
    let paper =
        "z* of A drops irreversibly over the cycle (large coordination numbers do not survive)";
    let test = "z*_A(end) < z*_A(start) by more than 3 σ (σ = combined r.m.s. of the two states) and by more than 0.1";
    let s = series(cycle, A, z_star);
    let (Some(a), Some(b)) = (at(&s, 0), at(&s, last(cycle))) else {
        return no_data(paper, test);
    };
    let drop = a.mean - b.mean;
    let sig = (a.rms * a.rms + b.rms * b.rms).sqrt();
    claim(
        paper,
        test,
        drop > 3.0 * sig && drop > 0.1,
        format!(
            "z*_A: {} → {} (drop {drop:.3}, 3σ = {:.3})",
            fmt_pm(a),
            fmt_pm(b),
            3.0 * sig
        ),
    )
}

/// 4. The change of z* is specific to the highly coordinated A.
pub fn coordination_change_specific_to_a(cycle: &[Row]) -> Claim {
    let paper =
        "the cycle substantially reduces the coordination number when it was initially high";
    let test = "|Δz*| over the cycle smaller for C and for D than for A";
    let end = last(cycle);
    let d = |p| Some(mean_at(cycle, p, end, z_star)? - mean_at(cycle, p, 0, z_star)?);
    let (Some(a), Some(c), Some(dd)) = (d(A), d(C), d(D)) else {
        return no_data(paper, test);
    };
    claim(
        paper,
        test,
        c.abs() < a.abs() && dd.abs() < a.abs(),
        format!("Δz*: A {a:+.3}, C {c:+.3}, D {dd:+.3}"),
    )
}

/// 5. Same density, different coordination at 10 kPa.
pub fn same_density_different_coordination(cycle: &[Row]) -> Claim {
    let paper =
        "configurations of a given density can vary considerably in coordination number (A vs C)";
    let test = "at 10 kPa |Φ_A − Φ_C| < 0.01 while z*_A − z*_C > 1 (paper: 0.002 and 1.5)";
    let (Some(pa), Some(pc), Some(za), Some(zc)) = (
        mean_at(cycle, A, 0, phi),
        mean_at(cycle, C, 0, phi),
        mean_at(cycle, A, 0, z_star),
        mean_at(cycle, C, 0, z_star),
    ) else {
        return no_data(paper, test);
    };
    claim(
        paper,
        test,
        (pa - pc).abs() < 0.01 && za - zc > 1.0,
        format!("Φ_A − Φ_C = {:+.4}, z*_A − z*_C = {:+.3}", pa - pc, za - zc),
    )
}

/// 6. A and C alike at high pressure.
pub fn a_and_c_similar_at_high_pressure(cycle: &[Row]) -> Claim {
    let paper = "A and C samples exhibit very similar properties at high P";
    let test = "at the top of the cycle (100 MPa): |Φ_A − Φ_C| < 0.01 and |z*_A − z*_C| < 0.3 (the Table 1 gaps \
                between A and B, 0.010 and 0.27, which the paper calls very similar), |B_A − B_C|/B_A < 0.2 and \
                |G_A − G_C|/G_A < 0.2 (the reading of \"very similar\" used for C and D)";
    let Some(t) = top(cycle) else {
        return no_data(paper, test);
    };
    let m = |p, f: fn(&Row) -> Option<f64>| mean_at(cycle, p, t, f);
    let (Some(pa), Some(pc), Some(za), Some(zc), Some(ba), Some(bc), Some(ga), Some(gc)) = (
        m(A, phi),
        m(C, phi),
        m(A, z_star),
        m(C, z_star),
        m(A, bulk),
        m(C, bulk),
        m(A, shear),
        m(C, shear),
    ) else {
        return no_data(paper, test);
    };
    let (db, dg) = ((ba - bc).abs() / ba, (ga - gc).abs() / ga);
    let p_top = cycle
        .iter()
        .find(|r| r.index == t)
        .map_or(f64::NAN, |r| r.pressure);
    claim(
        paper,
        test,
        (pa - pc).abs() < 0.01 && (za - zc).abs() < 0.3 && db < 0.2 && dg < 0.2,
        format!(
            "at {:.3e} Pa: Φ_A = {pa:.4}, Φ_C = {pc:.4}; z*_A = {za:.3}, z*_C = {zc:.3}; |ΔB|/B_A = {db:.3}, |ΔG|/G_A = {dg:.3}",
            p_top
        ),
    )
}

/// 7. Z(2) decreases with P, the fastest for A: a statement about the rate.
pub fn z2_decreases_fastest_in_a(cycle: &[Row]) -> Claim {
    let paper = "Z(2) decreases at growing P, the fastest in well-coordinated A samples";
    let test = "slope d Z(2)/d ln P, least squares over the ascending states 10 kPa … 1 MPa of each sample \
                (mean ± r.m.s. over samples): negative for A, B, C and D, and most negative for A (below C's and D's); \
                the change over the first decade (10 → 100 kPa) is reported beside it";
    let low = |r: &Row| r.ascending && r.pressure <= 1e6 * (1.0 + 1e-9);
    let z2 = |r: &Row| Some(r.z2);
    let mut slopes = Vec::new();
    for p in [A, B, C, D] {
        match slope(cycle, p, low, z2) {
            Some(s) => slopes.push((p, s)),
            None => return no_data(paper, test),
        }
    }
    let get = |p: Protocol| slopes.iter().find(|x| x.0 == p).map(|x| x.1.0).unwrap();
    let ok = slopes.iter().all(|(_, s)| s.0 < 0.0) && get(A) < get(C) && get(A) < get(D);
    let decade = index_at_pressure(cycle, 1e5, true);
    let nums = slopes
        .iter()
        .map(|(p, s)| {
            let first = decade
                .and_then(|i| Some((mean_at(cycle, *p, 0, z2)?, mean_at(cycle, *p, i, z2)?)))
                .map_or(String::new(), |(a, b)| {
                    format!(" (10 → 100 kPa: {a:.3} → {b:.3})")
                });
            format!("{p}: {:+.4} ± {:.4}{first}", s.0, s.1)
        })
        .collect::<Vec<_>>()
        .join("; ");
    claim(paper, test, ok, nums)
}

/// 8. Z(2) above 1 MPa, for information.
pub fn z2_above_1mpa(cycle: &[Row]) -> Claim {
    let paper = "Z(2) decreases at growing P (continued above 1 MPa)";
    let test = "information, not a test: slope d Z(2)/d ln P over the ascending states 1 MPa … 100 MPa \
                (the paper's statement is tested on the first two decades, where the distribution narrows)";
    let high = |r: &Row| r.ascending && r.pressure >= 1e6 * (1.0 - 1e-9);
    let nums: Vec<String> = [A, B, C, D]
        .into_iter()
        .filter_map(|p| {
            slope(cycle, p, high, |r| Some(r.z2)).map(|s| format!("{p}: {:+.4} ± {:.4}", s.0, s.1))
        })
        .collect();
    if nums.is_empty() {
        return no_data(paper, test);
    }
    Claim {
        paper,
        test,
        verdict: Verdict::Info,
        numbers: nums.join("; "),
    }
}

/// 9. Friction mobilization.
pub fn mobilization_first_step(cycle: &[Row]) -> Claim {
    let paper = "as P grows, friction mobilization first decreases in C and D and increases in A (where it starts at zero)";
    let test =
        "mean r_TN/μ at the second state (31.6 kPa) vs the first: higher for A, lower for C and D";
    let mob = |r: &Row| Some(r.mobilization);
    let step = |p| Some((mean_at(cycle, p, 0, mob)?, mean_at(cycle, p, 1, mob)?));
    let (Some(a), Some(c), Some(d)) = (step(A), step(C), step(D)) else {
        return no_data(paper, test);
    };
    claim(
        paper,
        test,
        a.1 > a.0 && c.1 < c.0 && d.1 < d.0,
        format!(
            "A: {:.3} → {:.3}; C: {:.3} → {:.3}; D: {:.3} → {:.3}",
            a.0, a.1, c.0, c.1, d.0, d.1
        ),
    )
}

/// 24. Built-in consistency: paper eq. 4.
pub fn mean_force_identity(cycle: &[Row]) -> Claim {
    let paper = "⟨F_N⟩ = π a² P/(z Φ) (paper eq. 4, monosized rigid-limit beads)";
    let test = "|⟨F_N⟩ / (π a² P/(z Φ)) − 1| < 0.01 in every state with P ≤ 1 MPa (⟨h⟩/a ≲ 10⁻³; the identity \
                holds up to O(h/a) and the spread of deflections)";
    let dev = |r: &Row| {
        let d = (r.mean_force / r.mean_force_identity - 1.0).abs();
        if d.is_finite() { d } else { f64::INFINITY }
    };
    let low: Vec<&Row> = cycle
        .iter()
        .filter(|r| r.pressure <= 1e6 * (1.0 + 1e-9))
        .collect();
    if low.is_empty() {
        return no_data(paper, test);
    }
    let worst_low = low.iter().map(|r| dev(r)).fold(0.0, f64::max);
    let worst_all = cycle.iter().map(dev).fold(0.0, f64::max);
    claim(
        paper,
        test,
        worst_low < 0.01,
        format!(
            "largest relative deviation {worst_low:.2e} over {} states with P ≤ 1 MPa ({worst_all:.2e} over all {})",
            low.len(),
            cycle.len()
        ),
    )
}

mod moduli;
pub use moduli::*;

#[cfg(test)]
mod tests;
