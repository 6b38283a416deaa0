//! Table 1: Φ, z* and f0 of the assembled states, mean ± r.m.s. over samples, beside the paper's
//! values ([`crate::reference`]) with the distance in combined standard deviations.

use crate::rows::{Row, Shown, write_csv};
use granpack_protocol::{Protocol, mean_rms};
use serde::Serialize;

/// One line of Table 1.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// Protocol.
    pub protocol: Protocol,
    /// Samples.
    pub n: usize,
    /// Φ mean, r.m.s.
    pub phi: (f64, f64),
    /// z* mean, r.m.s.
    pub z_star: (f64, f64),
    /// f0 in percent, mean, r.m.s.
    pub f0_percent: (f64, f64),
    /// The paper's values, when the reference file was found.
    pub paper: Option<PaperRow>,
}

/// The paper's Table 1 line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Φ mean, r.m.s.
    pub phi: (f64, f64),
    /// z* mean, r.m.s.
    pub z_star: (f64, f64),
    /// f0 (%), mean, r.m.s.
    pub f0_percent: (f64, f64),
}

/// Table 1 from the assembly rows, with the paper's line beside ours when given.
pub fn table(assembly: &[Row], paper: Option<&[(Protocol, PaperRow)]>) -> Vec<TableRow> {
    [Protocol::A, Protocol::B, Protocol::C, Protocol::D]
        .into_iter()
        .filter_map(|p| {
            let of = |f: fn(&Row) -> f64| {
                mean_rms(
                    &assembly
                        .iter()
                        .filter(|r| r.protocol == p)
                        .map(f)
                        .collect::<Vec<_>>(),
                )
            };
            let n = assembly.iter().filter(|r| r.protocol == p).count();
            if n == 0 {
                return None;
            }
            let f0 = of(|r| r.f0);
            Some(TableRow {
                protocol: p,
                n,
                phi: of(|r| r.phi),
                z_star: of(|r| r.z_star),
                f0_percent: (100.0 * f0.0, 100.0 * f0.1),
                paper: paper.and_then(|t| t.iter().find(|(q, _)| *q == p).map(|(_, r)| *r)),
            })
        })
        .collect()
}

/// |ours − paper| in combined standard deviations sqrt(σ_ours² + σ_paper²).
pub fn sigmas(ours: (f64, f64), paper: (f64, f64)) -> f64 {
    let s = (ours.1 * ours.1 + paper.1 * paper.1).sqrt();
    if s > 0.0 {
        (ours.0 - paper.0).abs() / s
    } else {
        f64::INFINITY
    }
}

fn pm(v: (f64, f64), digits: usize) -> String {
    format!("{:.*} ± {:.*}", digits, v.0, digits, v.1)
}

/// Table 1 as markdown.
pub fn table_md(t: &[TableRow]) -> String {
    let with_paper = t.iter().any(|r| r.paper.is_some());
    let mut s = String::new();
    if with_paper {
        s.push_str("| state | n | Φ | Φ (paper) | Δ/σ | z* | z* (paper) | Δ/σ | f0 (%) | f0 (%) (paper) | Δ/σ |\n");
        s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    } else {
        s.push_str("| state | n | Φ | z* | f0 (%) |\n|---|---|---|---|---|\n");
    }
    for r in t {
        if with_paper {
            let (pp, pz, pf, sp, sz, sf) = match &r.paper {
                Some(p) => (
                    pm(p.phi, 4),
                    pm(p.z_star, 3),
                    pm(p.f0_percent, 2),
                    format!("{:.1}", sigmas(r.phi, p.phi)),
                    format!("{:.1}", sigmas(r.z_star, p.z_star)),
                    format!("{:.1}", sigmas(r.f0_percent, p.f0_percent)),
                ),
                None => Default::default(),
            };
            s.push_str(&format!(
                "| {} | {} | {} | {pp} | {sp} | {} | {pz} | {sz} | {} | {pf} | {sf} |\n",
                r.protocol,
                r.n,
                pm(r.phi, 4),
                pm(r.z_star, 3),
                pm(r.f0_percent, 2)
            ));
        } else {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} |\n",
                r.protocol,
                r.n,
                pm(r.phi, 4),
                pm(r.z_star, 3),
                pm(r.f0_percent, 2)
            ));
        }
    }
    s
}

/// One line of `table1.csv` without the paper's columns.
#[derive(Serialize)]
struct CsvLine {
    state: Shown<Protocol>,
    samples: usize,
    phi: Shown<f64>,
    phi_rms: Shown<f64>,
    z_star: Shown<f64>,
    z_star_rms: Shown<f64>,
    f0_percent: Shown<f64>,
    f0_rms_percent: Shown<f64>,
}

/// The paper's columns of a `table1.csv` line (empty when the paper has no such state).
#[derive(Serialize, Default)]
struct PaperColumns {
    paper_phi: Option<Shown<f64>>,
    paper_phi_rms: Option<Shown<f64>>,
    phi_sigmas: Option<Shown<f64>>,
    paper_z_star: Option<Shown<f64>>,
    paper_z_star_rms: Option<Shown<f64>>,
    z_star_sigmas: Option<Shown<f64>>,
    paper_f0_percent: Option<Shown<f64>>,
    paper_f0_rms_percent: Option<Shown<f64>>,
    f0_sigmas: Option<Shown<f64>>,
}

const CSV_HEADER: &str = "state,samples,phi,phi_rms,z_star,z_star_rms,f0_percent,f0_rms_percent";
const CSV_PAPER_HEADER: &str = "paper_phi,paper_phi_rms,phi_sigmas,paper_z_star,paper_z_star_rms,z_star_sigmas,paper_f0_percent,paper_f0_rms_percent,f0_sigmas";

fn csv_line(r: &TableRow) -> CsvLine {
    CsvLine {
        state: Shown(r.protocol),
        samples: r.n,
        phi: Shown(r.phi.0),
        phi_rms: Shown(r.phi.1),
        z_star: Shown(r.z_star.0),
        z_star_rms: Shown(r.z_star.1),
        f0_percent: Shown(r.f0_percent.0),
        f0_rms_percent: Shown(r.f0_percent.1),
    }
}

fn paper_columns(r: &TableRow) -> PaperColumns {
    let Some(p) = &r.paper else {
        return PaperColumns::default();
    };
    let s = |v: f64| Some(Shown(v));
    PaperColumns {
        paper_phi: s(p.phi.0),
        paper_phi_rms: s(p.phi.1),
        phi_sigmas: s(sigmas(r.phi, p.phi)),
        paper_z_star: s(p.z_star.0),
        paper_z_star_rms: s(p.z_star.1),
        z_star_sigmas: s(sigmas(r.z_star, p.z_star)),
        paper_f0_percent: s(p.f0_percent.0),
        paper_f0_rms_percent: s(p.f0_percent.1),
        f0_sigmas: s(sigmas(r.f0_percent, p.f0_percent)),
    }
}

/// Table 1 as CSV (`csv` + serde); the paper's columns when any line has them.
pub fn table_csv(t: &[TableRow]) -> Result<String, csv::Error> {
    if t.iter().any(|r| r.paper.is_some()) {
        write_csv(
            &format!("{CSV_HEADER},{CSV_PAPER_HEADER}"),
            t.iter().map(|r| (csv_line(r), paper_columns(r))),
        )
    } else {
        write_csv(CSV_HEADER, t.iter().map(csv_line))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reference::{paper_table, parse_paper_table};
    use crate::synthetic::synthetic;

    #[test]
    fn table_and_sigmas() {
        let mut rows = synthetic(2);
        rows.retain(|r| r.index == 0);
        let paper = parse_paper_table(
            "state,phi,phi_rms,z_star,z_star_rms,f0_percent,f0_rms_percent,assembly_mu,note\nA,0.637,0.009,6.074,0.002,1.3,0.2,0.0,x\n",
        )
        .unwrap();
        let t = table(&rows, Some(&paper));
        assert_eq!(t.len(), 4);
        assert_eq!(t[0].protocol, Protocol::A);
        assert!(t[0].paper.is_some() && t[1].paper.is_none());
        assert!((t[0].f0_percent.0 - 5.0).abs() < 1e-9);
        assert!((sigmas((1.0, 3.0), (5.0, 4.0)) - 0.8).abs() < 1e-12);
    }

    /// The hand-written writer the `csv` crate replaced, kept as the reference.
    fn hand_written(t: &[TableRow]) -> String {
        let with_paper = t.iter().any(|r| r.paper.is_some());
        let mut s = String::from(CSV_HEADER);
        if with_paper {
            s.push(',');
            s.push_str(CSV_PAPER_HEADER);
        }
        s.push('\n');
        for r in t {
            s.push_str(&format!(
                "{},{},{},{},{},{},{},{}",
                r.protocol,
                r.n,
                r.phi.0,
                r.phi.1,
                r.z_star.0,
                r.z_star.1,
                r.f0_percent.0,
                r.f0_percent.1
            ));
            if with_paper {
                match &r.paper {
                    Some(p) => s.push_str(&format!(
                        ",{},{},{},{},{},{},{},{},{}",
                        p.phi.0,
                        p.phi.1,
                        sigmas(r.phi, p.phi),
                        p.z_star.0,
                        p.z_star.1,
                        sigmas(r.z_star, p.z_star),
                        p.f0_percent.0,
                        p.f0_percent.1,
                        sigmas(r.f0_percent, p.f0_percent)
                    )),
                    None => s.push_str(",,,,,,,,,"),
                }
            }
            s.push('\n');
        }
        s
    }

    #[test]
    fn table_csv_equals_the_hand_written_format_with_and_without_the_paper() {
        let mut rows = synthetic(3);
        rows.retain(|r| r.index == 0);
        let full = paper_table();
        let only_a: Vec<_> = full.iter().take(1).copied().collect();
        for paper in [None, Some(&full[..]), Some(&only_a[..])] {
            let t = table(&rows, paper);
            assert_eq!(table_csv(&t).unwrap(), hand_written(&t));
        }
        let md = table_md(&table(&rows, Some(&full)));
        assert!(
            md.starts_with("| state | n | Φ | Φ (paper) | Δ/σ |"),
            "{md}"
        );
        assert!(md.contains("| 0.6370 ± 0.0090 |"), "{md}");
    }
}
