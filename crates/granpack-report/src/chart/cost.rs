//! Cost-against-error charts (log–log, SVG) with point labels and the Pareto front marked.

use super::palette::{ORANGE, SERIES as COLORS};
use crate::Result;
use plotters::prelude::*;
use std::path::Path;

/// One point: cost, error, label (the knob value).
#[derive(Debug, Clone)]
pub struct Pt {
    /// Cost (x).
    pub cost: f64,
    /// Error (y); 0 for the reference (drawn on the floor of the axis, labelled "ref").
    pub error: f64,
    /// Label written next to the point.
    pub label: String,
}

/// A series of points.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Points.
    pub points: Vec<Pt>,
    /// Label the points and mark this series' Pareto front.
    pub main: bool,
}

/// One panel of a chart.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// x-axis description.
    pub x_label: String,
    /// y-axis description.
    pub y_label: String,
    /// Series.
    pub series: Vec<Series>,
    /// Horizontal reference lines (value, legend, colour index: the series colours).
    pub hlines: Vec<(f64, String, usize)>,
}

/// Indices of the Pareto-optimal points (no other point has both a cost and an error at most
/// as large, one of them strictly smaller), sorted by cost. Non-finite points never qualify.
pub fn pareto(points: &[(f64, f64)]) -> Vec<usize> {
    let ok = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let mut idx: Vec<usize> = (0..points.len())
        .filter(|&i| ok(&points[i]))
        .filter(|&i| {
            let (c, e) = points[i];
            !points
                .iter()
                .any(|q| ok(q) && q.0 <= c && q.1 <= e && (q.0 < c || q.1 < e))
        })
        .collect();
    idx.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0));
    idx
}

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite() && *x > 0.0) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    if hi <= lo * 1.5 {
        return (lo / 2.0, hi * 2.0);
    }
    (lo / 1.6, hi * 1.6)
}

/// Render panels side by side (at most 2 per row) into one SVG, written atomically.
pub fn render(path: &Path, title: &str, panels: &[Panel]) -> Result<()> {
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols).max(1);
    let (w, h) = (620 * cols as u32, 460 * rows as u32 + 40);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 20))?;
        let areas = root.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            draw_panel(area, panel)?;
        }
        root.present()?;
    }
    granpack_io::write_atomic(path, svg.as_bytes())?;
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Panel,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let all = || p.series.iter().flat_map(|s| s.points.iter());
    let (x0, x1) = range(all().map(|q| q.cost));
    let nonzero = all().map(|q| q.error).chain(p.hlines.iter().map(|h| h.0));
    let (mut y0, y1) = range(nonzero);
    let has_ref = all().any(|q| q.error == 0.0);
    if has_ref {
        y0 /= 3.0;
    }
    let floor = y0 * 1.5;
    let y_of = |e: f64| if e == 0.0 { floor } else { e };
    let mut ch = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 15))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(62)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?;
    ch.configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .y_label_formatter(&|y| format!("{y:.0e}"))
        .label_style(("sans-serif", 12))
        .draw()?;
    for (v, name, c) in &p.hlines {
        let color = COLORS[c % COLORS.len()];
        if !(v.is_finite() && *v > 0.0) {
            continue;
        }
        ch.draw_series(LineSeries::new(
            vec![(x0, *v), (x1, *v)],
            color.mix(0.6).stroke_width(1),
        ))?
        .label(name.clone())
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.mix(0.6)));
    }
    let mut main_points: Vec<(f64, f64)> = Vec::new();
    for (k, s) in p.series.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let pts: Vec<(f64, f64, &str)> = s
            .points
            .iter()
            .filter(|q| q.cost.is_finite() && q.cost > 0.0 && q.error.is_finite())
            .map(|q| (q.cost, y_of(q.error), q.label.as_str()))
            .collect();
        let size = if s.main { 4 } else { 3 };
        let style = if s.main {
            color.filled()
        } else {
            color.mix(0.7).filled()
        };
        ch.draw_series(
            pts.iter()
                .map(|&(x, y, _)| Circle::new((x, y), size, style)),
        )?
        .label(s.name.clone())
        .legend(move |(x, y)| Circle::new((x + 9, y), 4, color.filled()));
        if s.main {
            for (i, &(x, y, l)) in pts.iter().enumerate() {
                let text = if y == floor && !l.contains("ref") {
                    format!("{l} (ref)")
                } else {
                    l.to_string()
                };
                let font = ("sans-serif", 12).into_font().color(&color);
                // Alternate above/below so that neighbours with equal errors stay readable.
                let dy = if i % 2 == 0 { -14 } else { 4 };
                ch.draw_series(std::iter::once(
                    EmptyElement::at((x, y)) + Text::new(text, (7, dy), font),
                ))?;
            }
            main_points.extend(pts.iter().map(|p| (p.0, p.1)));
        }
    }
    // One Pareto front over all the labelled series of the panel.
    let front: Vec<(f64, f64)> = pareto(&main_points)
        .into_iter()
        .map(|i| main_points[i])
        .collect();
    if !front.is_empty() {
        let orange = ORANGE;
        ch.draw_series(LineSeries::new(front.clone(), orange.stroke_width(2)))?
            .label("Pareto front")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], orange));
        ch.draw_series(
            front
                .iter()
                .map(|&(x, y)| Circle::new((x, y), 8, orange.stroke_width(2))),
        )?;
    }
    ch.configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 11))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_front_drops_dominated_points() {
        let p = [
            (1.0, 5.0),
            (2.0, 1.0),
            (3.0, 2.0),
            (0.5, 9.0),
            (f64::NAN, 0.0),
        ];
        assert_eq!(pareto(&p), vec![3, 0, 1]);
    }
}
