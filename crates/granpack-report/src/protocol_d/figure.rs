//! The figure of the sweep: Φ and z* against the assembly cap I_max, one colour of the one
//! palette per (ζ, gas) family, mean ± r.m.s. bars, the published values dashed. Two panels
//! with error bars on a log axis, which the generic charts of [`crate::chart`] do not draw.

use super::{Setting, Summary, ZETA0};
use crate::Result;
use crate::chart::palette;
use granpack_protocol::GasVelocities;
use plotters::prelude::*;
use std::collections::BTreeMap;

/// Colour and legend of a (ζ, gas) family; the x axis is I_max.
fn family(s: &Setting) -> (String, RGBColor) {
    let thermal = matches!(s.gas, GasVelocities::Thermal { .. });
    let name = format!(
        "ζ = {}, gas {}",
        s.zeta,
        if thermal { "thermal" } else { "at rest" }
    );
    let c = match (s.zeta == ZETA0, s.zeta >= 0.2, thermal) {
        (true, _, false) => palette::GREEN,
        (true, _, true) => palette::RED,
        (false, true, false) => palette::BLUE,
        (false, false, false) => palette::PURPLE,
        (false, _, true) => palette::ORANGE,
    };
    (name, c)
}

/// (I_max, (mean, r.m.s.)) of one setting.
type CapPoint = (f64, (f64, f64));

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    sums: &[Summary],
    title: &str,
    y: fn(&Summary) -> (f64, f64),
    refs: &[(f64, &str)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let pts: Vec<CapPoint> = sums
        .iter()
        .filter(|s| s.n > 0)
        .map(|s| (s.setting.cap, y(s)))
        .collect();
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for (_, (m, r)) in &pts {
        lo = lo.min(m - r);
        hi = hi.max(m + r);
    }
    for (v, _) in refs {
        lo = lo.min(*v);
        hi = hi.max(*v);
    }
    let pad = 0.08 * (hi - lo).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((5e-5..0.2f64).log_scale(), (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("assembly inertia-number cap I_max")
        .y_desc(title)
        .x_label_formatter(&|x| format!("{x:.0e}"))
        .y_label_formatter(&|v| format!("{v:.3}"))
        .draw()?;
    for (v, label) in refs {
        let col = palette::REFERENCE;
        chart.draw_series(DashedLineSeries::new(
            vec![(5e-5, *v), (0.2, *v)],
            6,
            4,
            col.stroke_width(1),
        ))?;
        chart.draw_series(std::iter::once(Text::new(
            label.to_string(),
            (6e-5, *v),
            ("sans-serif", 13).into_font().color(&col),
        )))?;
    }
    let mut fams: BTreeMap<String, (RGBColor, Vec<CapPoint>)> = BTreeMap::new();
    for s in sums.iter().filter(|s| s.n > 0) {
        let (name, c) = family(&s.setting);
        fams.entry(name)
            .or_insert((c, Vec::new()))
            .1
            .push((s.setting.cap, y(s)));
    }
    for (name, (c, mut p)) in fams {
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Families are drawn slightly apart along x so that the bars at I_max = 10⁻³ show.
        let shift = [
            (palette::GREEN, 1.0),
            (palette::RED, 1.12),
            (palette::BLUE, 0.89),
            (palette::PURPLE, 0.8),
        ]
        .into_iter()
        .find(|(k, _)| *k == c)
        .map_or(1.25, |(_, s)| s);
        let xy: Vec<(f64, f64)> = p.iter().map(|(x, (m, _))| (x * shift, *m)).collect();
        if xy.len() > 1 {
            chart.draw_series(LineSeries::new(xy.clone(), c.stroke_width(2)))?;
        }
        for (x, (m, r)) in &p {
            chart.draw_series(std::iter::once(ErrorBar::new_vertical(
                x * shift,
                m - r,
                *m,
                m + r,
                c.stroke_width(2),
                8,
            )))?;
        }
        chart
            .draw_series(xy.iter().map(|&pt| Circle::new(pt, 5, c.filled())))?
            .label(name)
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

/// The figure: Φ and z* against I_max, one colour per (ζ, gas), the published values dashed.
pub fn figure(sums: &[Summary], grains: usize) -> Result<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1300, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root
            .titled(
                &format!(
                    "protocol D at N = {grains}, 10 kPa: mean ± r.m.s. over seeds against the assembly cap"
                ),
                ("sans-serif", 22),
            )
            ?;
        let areas = root.split_evenly((1, 2));
        draw_panel(
            &areas[0],
            sums,
            "packing fraction Φ",
            |s| s.phi,
            &[(0.606, "paper 2005: 0.606"), (0.593, "PRE 2007: 0.593")],
        )?;
        draw_panel(
            &areas[1],
            sums,
            "backbone coordination z*",
            |s| s.z_star,
            &[(4.62, "paper 2005: 4.62"), (4.5, "PRE 2007: 4.5")],
        )?;
        root.present()?;
    }
    Ok(svg)
}
