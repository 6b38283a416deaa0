//! Plain charts of series against a linear x (the stability maps).

use super::palette;
use crate::Result;
use plotters::prelude::*;
use std::path::Path;

/// One series of an [`xy`](self) chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend entry.
    pub label: String,
    /// Points (non-finite ones are left out).
    pub points: Vec<(f64, f64)>,
    /// Colour (from [`palette`]).
    pub color: RGBColor,
    /// Join the points with a line.
    pub line: bool,
}

/// The colour of series `k` of a chart: [`palette::SERIES`] without its black.
pub fn color(k: usize) -> RGBColor {
    palette::SERIES[1 + k % (palette::SERIES.len() - 1)]
}

/// A chart of several series against a linear x, with labelled horizontal reference lines,
/// written atomically to `path`; log axes are drawn as log10 of the values (labelled so).
pub fn chart(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    hlines: &[(f64, &str)],
) -> Result<()> {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for s in series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                xs.push(x);
                ys.push(y);
            }
        }
    }
    for &(y, _) in hlines {
        ys.push(y);
    }
    let (x0, x1) = bounds(&xs);
    let (y0, y1) = bounds(&ys);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (760, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut ch = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        ch.configure_mesh()
            .x_desc(xlabel)
            .y_desc(ylabel)
            .label_style(("sans-serif", 13))
            .draw()?;
        for &(y, label) in hlines {
            ch.draw_series(LineSeries::new(
                vec![(x0, y), (x1, y)],
                BLACK.mix(0.4).stroke_width(1),
            ))?
            .label(label)
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.4)));
        }
        for s in series {
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite())
                .collect();
            let color = s.color;
            if s.line {
                ch.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?;
            }
            ch.draw_series(pts.iter().map(|&p| Circle::new(p, 3, color.filled())))?
                .label(s.label.clone())
                .legend(move |(x, y)| Circle::new((x + 9, y), 4, color.filled()));
        }
        ch.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()?;
        root.present()?;
    }
    granpack_io::write_atomic(path, svg.as_bytes())?;
    Ok(())
}

fn bounds(v: &[f64]) -> (f64, f64) {
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-12 * hi.abs().max(1.0));
    (lo - pad, hi + pad)
}
