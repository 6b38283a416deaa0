//! SVG figures (plotters, SVG backend, no font files: text is emitted as SVG `<text>`).
//!
//! Symbols follow the paper: A squares, C open circles, D crosses (B, not in the paper's
//! figures 1–2, triangles). Colour by protocol. Solid lines: increasing P; dashed lines:
//! decreasing P. Error bars: one r.m.s. deviation over samples.

use crate::aggregate::{Point, Row, series};
use anyhow::{Result, anyhow};
use granpack_protocol::Protocol;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// How a curve is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line {
    /// Solid line through the points.
    Solid,
    /// Dashed line through the points.
    Dashed,
    /// Symbols only.
    None,
}

/// One curve of a panel.
#[derive(Debug, Clone)]
pub struct Curve {
    /// Legend label.
    pub label: String,
    /// Protocol (colour, symbol).
    pub protocol: Protocol,
    /// Points (mean ± r.m.s.).
    pub points: Vec<Point>,
    /// Line style.
    pub line: Line,
    /// Symbol size (px); a bound is drawn smaller or lighter.
    pub size: i32,
    /// Lighter tint (bounds).
    pub light: bool,
}

fn colour(p: Protocol, light: bool) -> RGBColor {
    let c = match p {
        Protocol::A => RGBColor(31, 90, 180),
        Protocol::B => RGBColor(130, 60, 160),
        Protocol::C => RGBColor(200, 40, 40),
        Protocol::D => RGBColor(20, 130, 60),
    };
    if light {
        RGBColor(
            ((c.0 as u16 + 2 * 255) / 3) as u8,
            ((c.1 as u16 + 2 * 255) / 3) as u8,
            ((c.2 as u16 + 2 * 255) / 3) as u8,
        )
    } else {
        c
    }
}

/// Draw the symbols of `$proto` at `$pts` with a legend entry (line segment + symbol).
macro_rules! draw_markers {
    ($chart:expr, $pts:expr, $proto:expr, $size:expr, $col:expr, $line:expr, $label:expr) => {{
        let (s, col, line) = ($size, $col, $line);
        let seg = move |x: i32, y: i32| {
            let (a, b) = match line {
                Line::Solid => ([(x - 4, y), (x + 10, y)], [(x + 10, y), (x + 24, y)]),
                Line::Dashed => ([(x - 4, y), (x + 4, y)], [(x + 16, y), (x + 24, y)]),
                Line::None => ([(x + 10, y), (x + 10, y)], [(x + 10, y), (x + 10, y)]),
            };
            EmptyElement::at((0, 0))
                + PathElement::new(a.to_vec(), col.stroke_width(2))
                + PathElement::new(b.to_vec(), col.stroke_width(2))
        };
        let l = s.min(5);
        match $proto {
            Protocol::A => {
                $chart
                    .draw_series($pts.iter().map(|&xy| {
                        EmptyElement::at(xy) + Rectangle::new([(-s, -s), (s, s)], col.filled())
                    }))
                    .map_err(|e| anyhow!("{e:?}"))?
                    .label($label)
                    .legend(move |(x, y)| {
                        seg(x, y)
                            + Rectangle::new(
                                [(x + 10 - l, y - l), (x + 10 + l, y + l)],
                                col.filled(),
                            )
                    });
            }
            Protocol::B => {
                $chart
                    .draw_series($pts.iter().map(|&xy| {
                        EmptyElement::at(xy) + TriangleMarker::new((0, 0), s + 1, col.filled())
                    }))
                    .map_err(|e| anyhow!("{e:?}"))?
                    .label($label)
                    .legend(move |(x, y)| {
                        seg(x, y) + TriangleMarker::new((x + 10, y), l + 1, col.filled())
                    });
            }
            Protocol::C => {
                $chart
                    .draw_series($pts.iter().map(|&xy| {
                        EmptyElement::at(xy) + Circle::new((0, 0), s, col.stroke_width(2))
                    }))
                    .map_err(|e| anyhow!("{e:?}"))?
                    .label($label)
                    .legend(move |(x, y)| {
                        seg(x, y) + Circle::new((x + 10, y), l, col.stroke_width(2))
                    });
            }
            Protocol::D => {
                $chart
                    .draw_series($pts.iter().map(|&xy| {
                        EmptyElement::at(xy)
                            + PathElement::new(vec![(-s, -s), (s, s)], col.stroke_width(2))
                            + PathElement::new(vec![(-s, s), (s, -s)], col.stroke_width(2))
                    }))
                    .map_err(|e| anyhow!("{e:?}"))?
                    .label($label)
                    .legend(move |(x, y)| {
                        seg(x, y)
                            + PathElement::new(
                                vec![(x + 10 - l, y - l), (x + 10 + l, y + l)],
                                col.stroke_width(2),
                            )
                            + PathElement::new(
                                vec![(x + 10 - l, y + l), (x + 10 + l, y - l)],
                                col.stroke_width(2),
                            )
                    });
            }
        }
    }};
}

/// One panel: `curves` against P (log axis), linear or logarithmic y.
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Y axis label with units.
    pub y_label: String,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Curves.
    pub curves: Vec<Curve>,
    /// Reference power laws P^n drawn as thin grey lines (exponent, label).
    pub guides: Vec<(f64, String)>,
}

fn y_range(panel: &Panel) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for c in &panel.curves {
        for p in &c.points {
            let (a, b) = (p.mean - p.rms, p.mean + p.rms);
            if panel.log_y {
                if p.mean > 0.0 {
                    lo = lo.min(if a > 0.0 { a } else { p.mean });
                    hi = hi.max(b);
                }
            } else {
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return if panel.log_y { (1.0, 10.0) } else { (0.0, 1.0) };
    }
    if panel.log_y {
        (lo / 1.5, hi * 1.5)
    } else {
        let pad = ((hi - lo) * 0.08).max(1e-3 * hi.abs().max(1e-9));
        (lo - pad, hi + pad)
    }
}

/// Tick label: on a log axis only mantissas 1, 2 and 5 are labelled (no clutter); on a linear
/// axis the decimals follow the span.
fn y_label(y: f64, log: bool, span: f64) -> String {
    if log {
        let m = y / 10f64.powf(y.log10().floor());
        let keep = [1.0, 2.0, 5.0].iter().any(|k| (m - k).abs() < 0.05);
        if keep {
            format!("{y:.0e}")
        } else {
            String::new()
        }
    } else if span >= 1.0 {
        format!("{y:.1}")
    } else if span >= 0.1 {
        format!("{y:.2}")
    } else {
        format!("{y:.3}")
    }
}

const X_RANGE: (f64, f64) = (6e3, 1.6e8);

macro_rules! draw_panel {
    ($chart:expr, $panel:expr, $ylo:expr, $yhi:expr) => {{
        let chart = &mut $chart;
        let panel = $panel;
        chart
            .configure_mesh()
            .x_desc("confining pressure P (Pa)")
            .y_desc(panel.y_label.as_str())
            .x_label_formatter(&|x: &f64| format!("{:.0e}", x))
            .y_label_formatter(&|y: &f64| y_label(*y, panel.log_y, $yhi - $ylo))
            .max_light_lines(2)
            .label_style(("sans-serif", 16))
            .axis_desc_style(("sans-serif", 18))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| anyhow!("{e:?}"))?;
        for (gi, (n, label)) in panel.guides.iter().enumerate() {
            let grey = if gi == 0 {
                RGBColor(150, 150, 150)
            } else {
                RGBColor(40, 40, 40)
            };
            // Anchor each guide a factor 0.6 below the lowest curve at the left end.
            let y0 = panel
                .curves
                .iter()
                .filter_map(|c| c.points.first().map(|p| p.mean))
                .fold(f64::INFINITY, f64::min)
                * 0.6;
            let (x0, x1) = (1e4f64, 1e8f64);
            let y1 = y0 * (x1 / x0).powf(*n);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(x0, y0), (x1, y1)],
                    4,
                    4,
                    grey.stroke_width(1),
                ))
                .map_err(|e| anyhow!("{e:?}"))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], grey));
        }
        for c in &panel.curves {
            let col = colour(c.protocol, c.light);
            let pts: Vec<(f64, f64)> = c
                .points
                .iter()
                .filter(|p| !panel.log_y || p.mean > 0.0)
                .map(|p| (p.pressure, p.mean))
                .collect();
            for p in &c.points {
                if panel.log_y && p.mean <= 0.0 {
                    continue;
                }
                let lo = if panel.log_y && p.mean - p.rms <= 0.0 {
                    p.mean
                } else {
                    p.mean - p.rms
                };
                chart
                    .draw_series(std::iter::once(ErrorBar::new_vertical(
                        p.pressure,
                        lo,
                        p.mean,
                        p.mean + p.rms,
                        col.stroke_width(1),
                        6,
                    )))
                    .map_err(|e| anyhow!("{e:?}"))?;
            }
            match c.line {
                Line::Solid => {
                    chart
                        .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                        .map_err(|e| anyhow!("{e:?}"))?;
                }
                Line::Dashed => {
                    chart
                        .draw_series(DashedLineSeries::new(
                            pts.clone(),
                            8,
                            5,
                            col.stroke_width(2),
                        ))
                        .map_err(|e| anyhow!("{e:?}"))?;
                }
                Line::None => {}
            }
            draw_markers!(
                chart,
                pts,
                c.protocol,
                c.size,
                col,
                c.line,
                c.label.as_str()
            );
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| anyhow!("{e:?}"))?;
    }};
}

fn draw<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, panel: &Panel) -> Result<()> {
    let (lo, hi) = y_range(panel);
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(panel.title.as_str(), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(80);
    if panel.log_y {
        let mut chart = builder
            .build_cartesian_2d((X_RANGE.0..X_RANGE.1).log_scale(), (lo..hi).log_scale())
            .map_err(|e| anyhow!("{e:?}"))?;
        draw_panel!(chart, panel, lo, hi);
    } else {
        let mut chart = builder
            .build_cartesian_2d((X_RANGE.0..X_RANGE.1).log_scale(), lo..hi)
            .map_err(|e| anyhow!("{e:?}"))?;
        draw_panel!(chart, panel, lo, hi);
    }
    Ok(())
}

/// Render panels laid out `rows × cols` into an SVG string, with a figure title.
pub fn render(title: &str, rows: usize, cols: usize, panels: &[Panel]) -> Result<String> {
    let (w, h) = ((620 * cols as u32).max(1000), 520 * rows as u32 + 40);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
        let root = root
            .titled(title, ("sans-serif", 22))
            .map_err(|e| anyhow!("{e:?}"))?;
        let areas = root.split_evenly((rows, cols));
        for (area, panel) in areas.iter().zip(panels) {
            draw(area, panel)?;
        }
        root.present().map_err(|e| anyhow!("{e:?}"))?;
    }
    Ok(svg)
}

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
    granpack_io::write_atomic(path, svg.as_bytes()).map_err(|e| anyhow!("{e}"))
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
    use crate::aggregate::tests::synthetic;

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
