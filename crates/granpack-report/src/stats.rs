//! Mean ± r.m.s. over samples of one quantity along the cycle ([`series`]) and effective
//! exponents d ln X / d ln P ([`exponent`]).

use crate::rows::Row;
use granpack_protocol::{Protocol, mean_rms};

/// Mean ± r.m.s. over samples of one quantity at one state of one protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Protocol.
    pub protocol: Protocol,
    /// Schedule index.
    pub index: usize,
    /// Ascending branch.
    pub ascending: bool,
    /// Target pressure (Pa).
    pub pressure: f64,
    /// Mean over samples.
    pub mean: f64,
    /// r.m.s. deviation over samples (population form, as the paper).
    pub rms: f64,
    /// Samples that had the quantity.
    pub n: usize,
}

/// Mean ± r.m.s. of `f` per (protocol, index) over the rows of `protocol`, sorted by index;
/// rows where `f` is `None` (e.g. no moduli) or not finite are left out, and states with no
/// value at all are omitted.
pub fn series(rows: &[Row], protocol: Protocol, f: impl Fn(&Row) -> Option<f64>) -> Vec<Point> {
    let mut indices: Vec<usize> = rows
        .iter()
        .filter(|r| r.protocol == protocol)
        .map(|r| r.index)
        .collect();
    indices.sort_unstable();
    indices.dedup();
    let mut out = Vec::new();
    for index in indices {
        let at: Vec<&Row> = rows
            .iter()
            .filter(|r| r.protocol == protocol && r.index == index)
            .collect();
        let values: Vec<f64> = at
            .iter()
            .filter_map(|r| f(r))
            .filter(|v| v.is_finite())
            .collect();
        if values.is_empty() {
            continue;
        }
        let (mean, rms) = mean_rms(&values);
        out.push(Point {
            protocol,
            index,
            ascending: at[0].ascending,
            pressure: at[0].pressure,
            mean,
            rms,
            n: values.len(),
        });
    }
    out
}

/// The point of `series` at schedule `index`.
pub fn at(points: &[Point], index: usize) -> Option<Point> {
    points.iter().find(|p| p.index == index).copied()
}

/// Per-sample effective exponent d ln X / d ln P between schedule indices `i0` and `i1`,
/// mean ± r.m.s. over samples.
pub fn exponent(
    rows: &[Row],
    protocol: Protocol,
    i0: usize,
    i1: usize,
    f: impl Fn(&Row) -> Option<f64>,
) -> Option<(f64, f64)> {
    let mut values = Vec::new();
    let mut samples: Vec<usize> = rows
        .iter()
        .filter(|r| r.protocol == protocol)
        .map(|r| r.sample)
        .collect();
    samples.sort_unstable();
    samples.dedup();
    for s in samples {
        let get = |i: usize| {
            rows.iter()
                .find(|r| r.protocol == protocol && r.sample == s && r.index == i)
        };
        if let (Some(a), Some(b)) = (get(i0), get(i1))
            && let (Some(xa), Some(xb)) = (f(a), f(b))
            && xa > 0.0
            && xb > 0.0
        {
            values.push((xb / xa).ln() / (b.pressure / a.pressure).ln());
        }
    }
    if values.is_empty() {
        None
    } else {
        Some(mean_rms(&values))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::synthetic;

    #[test]
    fn series_is_mean_and_rms_over_samples() {
        let rows = synthetic(3);
        let s = series(&rows, Protocol::C, |r| Some(r.phi));
        assert_eq!(s.len(), 17);
        let p0 = at(&s, 0).unwrap();
        assert_eq!(p0.n, 3);
        assert!((p0.mean - (0.635 + 1e-3)).abs() < 1e-12);
        assert!((p0.rms - (2.0f64 / 3.0).sqrt() * 1e-3).abs() < 1e-12);
        assert!(!at(&s, 9).unwrap().ascending);
        // Moduli only on the ascending branch: absent states are left out.
        let b = series(&rows, Protocol::C, |r| r.moduli.map(|m| m.bulk));
        assert_eq!(b.len(), 9);
    }

    #[test]
    fn exponent_recovers_power_law() {
        let rows = synthetic(2);
        let (e, _) = exponent(&rows, Protocol::C, 0, 4, |r| r.moduli.map(|m| m.shear)).unwrap();
        assert!((e - 0.5).abs() < 1e-12);
    }
}
