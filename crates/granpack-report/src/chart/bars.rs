//! Means with error bars against a log x, panels side by side (the protocol-D sweep): each
//! family of points is joined by a line, its bars span mean ± spread, and reference levels are
//! dashed lines with a label at the left.

use super::palette;
use crate::Result;
use plotters::prelude::*;

/// One family of points of a [`Panel`].
#[derive(Debug, Clone)]
pub struct Family {
    /// Legend entry.
    pub label: String,
    /// Colour (from [`palette`]).
    pub color: RGBColor,
    /// Points (x, mean, spread); the bar spans mean ± spread.
    pub points: Vec<(f64, f64, f64)>,
    /// Factor applied to x when drawn, so that families at the same x stay apart (1: none).
    pub x_shift: f64,
}

/// One panel: its title (also the y label), the x axis (log) and what it shows.
#[derive(Debug, Clone)]
pub struct Panel<'a> {
    /// Caption and y label.
    pub title: &'a str,
    /// Label of the x axis.
    pub x_label: &'a str,
    /// Range of the log x axis.
    pub x_range: (f64, f64),
    /// The families, drawn in order.
    pub families: Vec<Family>,
    /// Reference levels (y, label), dashed.
    pub references: &'a [(f64, &'a str)],
}

/// An SVG of `panels` side by side under `title`, `size` pixels; the y range of each panel
/// covers its bars and references with 8 % padding, y labels with 3 decimals.
pub fn figure(title: &str, size: (u32, u32), panels: &[Panel]) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let areas = root.split_evenly((1, panels.len().max(1)));
        for (area, panel) in areas.iter().zip(panels) {
            draw_panel(area, panel)?;
        }
        root.present()?;
    }
    Ok(svg)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for (_, m, r) in panel.families.iter().flat_map(|f| &f.points) {
        lo = lo.min(m - r);
        hi = hi.max(m + r);
    }
    for (v, _) in panel.references {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    let pad = 0.08 * (hi - lo).max(1e-3);
    let (x0, x1) = panel.x_range;
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((x0..x1).log_scale(), (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label)
        .y_desc(panel.title)
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .y_label_formatter(&|v| format!("{v:.3}"))
        .draw()?;
    for (v, label) in panel.references {
        let col = palette::REFERENCE;
        chart.draw_series(DashedLineSeries::new(
            vec![(x0, *v), (x1, *v)],
            6,
            4,
            col.stroke_width(1),
        ))?;
        chart.draw_series(std::iter::once(Text::new(
            label.to_string(),
            (1.2 * x0, *v),
            ("sans-serif", 13).into_font().color(&col),
        )))?;
    }
    for f in &panel.families {
        let c = f.color;
        let xy: Vec<(f64, f64)> = f
            .points
            .iter()
            .map(|(x, m, _)| (x * f.x_shift, *m))
            .collect();
        if xy.len() > 1 {
            chart.draw_series(LineSeries::new(xy.clone(), c.stroke_width(2)))?;
        }
        for (x, m, r) in &f.points {
            chart.draw_series(std::iter::once(ErrorBar::new_vertical(
                x * f.x_shift,
                m - r,
                *m,
                m + r,
                c.stroke_width(2),
                8,
            )))?;
        }
        chart
            .draw_series(xy.iter().map(|&pt| Circle::new(pt, 5, c.filled())))?
            .label(f.label.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 5, c.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.85))
        .label_font(("sans-serif", 14))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every family, bar and reference of the panels reaches the SVG: one legend entry and one
    /// bar per point (plotters draws a vertical error bar as three lines), the reference labels
    /// as text, and two panels give two captions.
    #[test]
    fn panels_draw_their_families_bars_and_references() {
        let fam = |label: &str, color, points: Vec<(f64, f64, f64)>| Family {
            label: label.into(),
            color,
            points,
            x_shift: 1.0,
        };
        let refs = [(0.6, "ref level 0.6")];
        let panel = |title| Panel {
            title,
            x_label: "cap",
            x_range: (1e-4, 1e-1),
            families: vec![
                fam(
                    "fam one",
                    palette::BLUE,
                    vec![(1e-3, 0.61, 0.01), (1e-2, 0.62, 0.02)],
                ),
                fam("fam two", palette::RED, vec![(1e-3, 0.59, 0.0)]),
            ],
            references: &refs,
        };
        let svg = figure("title", (900, 400), &[panel("left"), panel("right")]).unwrap();
        // The text of every <text> element.
        let texts: Vec<&str> = svg
            .split("</text>")
            .filter_map(|t| t.rsplit_once('>').map(|(_, x)| x.trim()))
            .collect();
        let count = |t: &str| texts.iter().filter(|x| **x == t).count();
        for (text, n) in [
            ("title", 1),
            ("left", 2), // caption and y label
            ("right", 2),
            ("fam one", 2),
            ("fam two", 2),
            ("ref level 0.6", 2),
        ] {
            assert_eq!(count(text), n, "{text}: {texts:?}");
        }
        let blue = "stroke=\"#1F77B4\"";
        // Per panel: one polyline and 2 bars of 3 lines for the blue family.
        assert!(
            svg.matches(blue).count() >= 2 * (1 + 2 * 3),
            "{}",
            svg.matches(blue).count()
        );
    }
}
