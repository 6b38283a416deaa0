//! Figures 1–4 of the paper reproduction (SVG through [`crate::chart`]).
//!
//! Symbols follow the paper: A squares, C open circles, D crosses (B, not in the paper's
//! figures 1–2, triangles). Colour by protocol. Solid lines: increasing P; dashed lines:
//! decreasing P. Error bars: one r.m.s. deviation over samples.

use crate::Result;
use crate::chart::pressure::{Curve, Line, Panel, render};
use crate::rows::Row;
use crate::stats::{Point, series};
use granpack_protocol::Protocol;
use std::path::Path;

fn curves(
    rows: &[Row],
    protocols: &[Protocol],
    f: fn(&Row) -> Option<f64>,
    what: &str,
) -> Vec<Curve> {
    let mut out = Vec::new();
    for &p in protocols {
        let s = series(rows, p, f);
        let top = s.iter().filter(|q| q.ascending).map(|q| q.index).max();
        let up: Vec<Point> = s.iter().filter(|q| q.ascending).copied().collect();
        // The descending branch starts at the top state so that the dashed line joins it.
        let down: Vec<Point> = s
            .iter()
            .filter(|q| !q.ascending || Some(q.index) == top)
            .copied()
            .collect();
        let name = if what.is_empty() {
            format!("{p}")
        } else {
            format!("{p}: {what}")
        };
        out.push(Curve {
            label: format!("{name}, P increasing"),
            protocol: p,
            points: up,
            line: Line::Solid,
            size: 5,
            light: false,
        });
        if down.len() > 1 {
            out.push(Curve {
                label: format!("{name}, P decreasing"),
                protocol: p,
                points: down,
                line: Line::Dashed,
                size: 3,
                light: false,
            });
        }
    }
    out
}

fn write_svg(path: &Path, svg: &str) -> Result<()> {
    Ok(granpack_io::write_atomic(path, svg.as_bytes())?)
}

const NOTE: &str = "mean ± r.m.s. over samples; solid: P increasing, dashed: P decreasing";

/// Figure 1: Φ and z* against P over the cycle, A, C, D.
pub fn fig1(path: &Path, rows: &[Row]) -> Result<()> {
    let ps = [Protocol::A, Protocol::C, Protocol::D];
    let panels = [
        Panel {
            title: "packing fraction".into(),
            y_label: "packing fraction Φ".into(),
            log_y: false,
            curves: curves(rows, &ps, |r| Some(r.phi), ""),
            guides: vec![],
        },
        Panel {
            title: "coordination of the force-carrying structure".into(),
            y_label: "backbone coordination number z*".into(),
            log_y: false,
            curves: curves(rows, &ps, |r| Some(r.z_star), ""),
            guides: vec![],
        },
    ];
    write_svg(
        path,
        &render(
            &format!("Fig. 1 — Φ and z* over the 10 kPa → 100 MPa → 10 kPa cycle ({NOTE})"),
            1,
            2,
            &panels,
        )?,
    )
}

/// Figure 2: B (bottom) and G (top) against P, A, C, D, with Voigt (upper) and Reuss (lower,
/// B only) bounds for A and C as symbols without lines.
pub fn fig2(path: &Path, rows: &[Row]) -> Result<()> {
    let ps = [Protocol::A, Protocol::C, Protocol::D];
    let solid = |f: fn(&Row) -> Option<f64>, what: &str| -> Vec<Curve> {
        ps.iter()
            .map(|&p| Curve {
                label: format!("{p}: {what}"),
                protocol: p,
                points: series(rows, p, f),
                line: Line::Solid,
                size: 5,
                light: false,
            })
            .collect()
    };
    let bound = |f: fn(&Row) -> Option<f64>, what: &str, size: i32| -> Vec<Curve> {
        [Protocol::A, Protocol::C]
            .iter()
            .map(|&p| Curve {
                label: format!("{p}: {what}"),
                protocol: p,
                points: series(rows, p, f),
                line: Line::None,
                size,
                light: true,
            })
            .collect()
    };
    let mut g = solid(|r| r.moduli.map(|m| m.shear), "G");
    g.extend(bound(
        |r| r.moduli.map(|m| m.shear_voigt),
        "G_Voigt (upper bound)",
        6,
    ));
    let mut b = solid(|r| r.moduli.map(|m| m.bulk), "B");
    b.extend(bound(
        |r| r.moduli.map(|m| m.bulk_voigt),
        "B_Voigt (upper bound)",
        6,
    ));
    b.extend(bound(
        |r| r.moduli.map(|m| m.bulk_reuss),
        "B_Reuss (lower bound)",
        3,
    ));
    let guides = vec![
        (1.0 / 3.0, "∝ P^(1/3)".to_string()),
        (0.5, "∝ P^(1/2)".to_string()),
    ];
    let panels = [
        Panel {
            title: "shear modulus G (top)".into(),
            y_label: "shear modulus G (Pa)".into(),
            log_y: true,
            curves: g,
            guides: guides.clone(),
        },
        Panel {
            title: "bulk modulus B (bottom)".into(),
            y_label: "bulk modulus B (Pa)".into(),
            log_y: true,
            curves: b,
            guides,
        },
    ];
    write_svg(
        path,
        &render(
            "Fig. 2 — moduli on the ascending branch (mean ± r.m.s.; bounds: light symbols, no line)",
            2,
            1,
            &panels,
        )?,
    )
}

/// Figure 3: Z(2) and friction mobilization against P, A, B, C, D.
pub fn fig3(path: &Path, rows: &[Row]) -> Result<()> {
    let ps = [Protocol::A, Protocol::B, Protocol::C, Protocol::D];
    let panels = [
        Panel {
            title: "width of the normal force distribution".into(),
            y_label: "Z(2) = <F_N²>/<F_N>²".into(),
            log_y: false,
            curves: curves(rows, &ps, |r| Some(r.z2), ""),
            guides: vec![],
        },
        Panel {
            title: "mean friction mobilization".into(),
            y_label: "mean of r_TN/μ = |F_T|/(μ F_N)".into(),
            log_y: false,
            curves: curves(rows, &ps, |r| Some(r.mobilization), ""),
            guides: vec![],
        },
        Panel {
            title: "contacts close to sliding".into(),
            y_label: "fraction of contacts with r_TN/μ > 0.98".into(),
            log_y: false,
            curves: curves(rows, &ps, |r| Some(r.sliding), ""),
            guides: vec![],
        },
    ];
    write_svg(
        path,
        &render(
            &format!("Fig. 3 — force distribution and friction mobilization ({NOTE})"),
            1,
            3,
            &panels,
        )?,
    )
}

/// Figure 4: the wave speeds V_P = √((B + 4G/3)/ρ*) and V_S = √(G/ρ*), ρ* = ρΦ, against P on
/// the ascending branch (where the moduli are computed), A, C, D; P^(1/6) and P^(1/4) guides
/// (the Hertz-network exponents of B^(1/2) at fixed and at rising coordination).
pub fn fig4(path: &Path, rows: &[Row]) -> Result<()> {
    let ps = [Protocol::A, Protocol::C, Protocol::D];
    let speed = |f: fn(&Row) -> Option<f64>| -> Vec<Curve> {
        ps.iter()
            .map(|&p| Curve {
                label: format!("{p}"),
                protocol: p,
                points: series(rows, p, f),
                line: Line::Solid,
                size: 5,
                light: false,
            })
            .collect()
    };
    // Records written before the wave speeds existed load them as 0: left out.
    let guides = vec![
        (1.0 / 6.0, "∝ P^(1/6)".to_string()),
        (0.25, "∝ P^(1/4)".to_string()),
    ];
    let panels = [
        Panel {
            title: "compression waves".into(),
            y_label: "V_P = √((B + 4G/3)/(ρΦ)) (m/s)".into(),
            log_y: true,
            curves: speed(|r| r.moduli.map(|m| m.p_wave_speed_m_s).filter(|v| *v > 0.0)),
            guides: guides.clone(),
        },
        Panel {
            title: "shear waves".into(),
            y_label: "V_S = √(G/(ρΦ)) (m/s)".into(),
            log_y: true,
            curves: speed(|r| r.moduli.map(|m| m.s_wave_speed_m_s).filter(|v| *v > 0.0)),
            guides,
        },
    ];
    write_svg(
        path,
        &render(
            "Fig. 4 — wave speeds on the ascending branch (mean ± r.m.s. over samples; ρ = bead density)",
            1,
            2,
            &panels,
        )?,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::synthetic;

    fn check_svg(path: &Path, labels: &[&str]) {
        let text = std::fs::read_to_string(path).unwrap();
        assert!(
            text.starts_with("<svg") || text.starts_with("<?xml"),
            "{}",
            &text[..80.min(text.len())]
        );
        assert!(text.trim_end().ends_with("</svg>"));
        // Well-formed enough: every opened element is closed (self-closing or paired).
        let opens = text.matches("<text").count();
        assert_eq!(opens, text.matches("</text>").count());
        assert!(
            !text.contains("NaN") && !text.contains("inf"),
            "non-finite coordinates in {}",
            path.display()
        );
        for l in labels {
            let esc = l
                .replace('&', "&amp;")
                .replace('<', "&lt;")
                .replace('>', "&gt;");
            assert!(
                text.contains(l) || text.contains(&esc),
                "label `{l}` missing from {}",
                path.display()
            );
        }
    }

    #[test]
    fn svg_writers_produce_labelled_files() {
        let dir = tempfile::tempdir().unwrap();
        let rows = synthetic(2);
        let (p1, p2, p3, p4) = (
            dir.path().join("f1.svg"),
            dir.path().join("f2.svg"),
            dir.path().join("f3.svg"),
            dir.path().join("f4.svg"),
        );
        fig1(&p1, &rows).unwrap();
        fig2(&p2, &rows).unwrap();
        fig3(&p3, &rows).unwrap();
        fig4(&p4, &rows).unwrap();
        check_svg(
            &p1,
            &[
                "packing fraction Φ",
                "backbone coordination number z*",
                "confining pressure P (Pa)",
                "A, P increasing",
                "D, P decreasing",
            ],
        );
        check_svg(
            &p2,
            &[
                "shear modulus G (Pa)",
                "bulk modulus B (Pa)",
                "C: B_Reuss (lower bound)",
                "A: G_Voigt (upper bound)",
                "D: G",
            ],
        );
        check_svg(&p3, &["Z(2)", "r_TN/μ > 0.98", "B, P increasing"]);
        check_svg(
            &p4,
            &[
                "V_P = √((B + 4G/3)/(ρΦ)) (m/s)",
                "V_S = √(G/(ρΦ)) (m/s)",
                "∝ P^(1/6)",
            ],
        );
    }
}
