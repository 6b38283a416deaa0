//! Panels of quantities against the confining pressure P (log axis), mean ± r.m.s. error bars,
//! one colour and symbol per protocol (the paper's: A squares, C open circles, D crosses; B,
//! absent from the paper's Figures 1–2, triangles). Solid lines: increasing P; dashed:
//! decreasing P.

use super::palette;
use crate::Result;
use crate::stats::Point;
use granpack_protocol::Protocol;
use plotters::coord::Shift;
use plotters::prelude::*;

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
    let c = palette::protocol(p);
    if light { palette::tint(c) } else { c }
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
                    }))?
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
                    }))?
                    .label($label)
                    .legend(move |(x, y)| {
                        seg(x, y) + TriangleMarker::new((x + 10, y), l + 1, col.filled())
                    });
            }
            Protocol::C => {
                $chart
                    .draw_series($pts.iter().map(|&xy| {
                        EmptyElement::at(xy) + Circle::new((0, 0), s, col.stroke_width(2))
                    }))?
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
                    }))?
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
            .light_line_style(palette::GRID)
            .draw()?;
        for (gi, (n, label)) in panel.guides.iter().enumerate() {
            let grey = if gi == 0 {
                palette::GUIDE_LIGHT
            } else {
                palette::GUIDE_DARK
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
                ))?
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
                chart.draw_series(std::iter::once(ErrorBar::new_vertical(
                    p.pressure,
                    lo,
                    p.mean,
                    p.mean + p.rms,
                    col.stroke_width(1),
                    6,
                )))?;
            }
            match c.line {
                Line::Solid => {
                    chart.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))?;
                }
                Line::Dashed => {
                    chart.draw_series(DashedLineSeries::new(
                        pts.clone(),
                        8,
                        5,
                        col.stroke_width(2),
                    ))?;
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
            .draw()?;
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
        let mut chart =
            builder.build_cartesian_2d((X_RANGE.0..X_RANGE.1).log_scale(), (lo..hi).log_scale())?;
        draw_panel!(chart, panel, lo, hi);
    } else {
        let mut chart = builder.build_cartesian_2d((X_RANGE.0..X_RANGE.1).log_scale(), lo..hi)?;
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
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let areas = root.split_evenly((rows, cols));
        for (area, panel) in areas.iter().zip(panels) {
            draw(area, panel)?;
        }
        root.present()?;
    }
    Ok(svg)
}
