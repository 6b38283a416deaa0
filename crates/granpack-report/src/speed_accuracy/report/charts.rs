//! The charts of `SPEED-ACCURACY.md`: cost against error for each knob, one panel per measured
//! quantity.

use super::*;

pub(crate) fn by<'a>(an: &'a Analysis, knob: &str) -> Vec<&'a KnobPoint> {
    an.points.iter().filter(|p| p.knob == knob).collect()
}

// ---------------------------------------------------------------------------------------------
// Charts
// ---------------------------------------------------------------------------------------------

/// Panels of a knob whose points carry errors named `<quantity>@<where>`: one panel per
/// `where`, the max over the quantities labelled, each quantity faint, its target as a line.
pub(crate) fn error_panels(
    pts: &[&KnobPoint],
    wheres: &[(&str, String)],
    x_label: &str,
) -> Vec<Panel> {
    let ok: Vec<&&KnobPoint> = pts.iter().filter(|p| p.failed.is_none()).collect();
    let mut panels = Vec::new();
    for (suffix, title) in wheres {
        let of = |p: &KnobPoint, q: &str| {
            p.errors
                .iter()
                .find(|e| e.quantity == format!("{q}@{suffix}"))
                .cloned()
        };
        let mut series = vec![Series {
            name: "max over Φ, z*, B, G".into(),
            points: ok
                .iter()
                .map(|p| Pt {
                    cost: p.chart_cost(),
                    error: JUDGED
                        .iter()
                        .filter_map(|q| of(p, q).map(|e| e.error))
                        .fold(0.0, f64::max),
                    label: if p.reference {
                        format!("{} ref", p.label)
                    } else {
                        p.label.clone()
                    },
                })
                .collect(),
            main: true,
        }];
        let mut hlines = Vec::new();
        for (k, q) in JUDGED.iter().enumerate() {
            series.push(Series {
                name: (*q).into(),
                points: ok
                    .iter()
                    .filter_map(|p| {
                        of(p, q).map(|e| Pt {
                            cost: p.chart_cost(),
                            error: e.error,
                            label: p.label.clone(),
                        })
                    })
                    .collect(),
                main: false,
            });
            if let Some(e) = ok.first().and_then(|p| of(p, q)) {
                hlines.push((e.target, format!("target {q}"), k + 1));
            }
        }
        panels.push(Panel {
            title: title.clone(),
            x_label: x_label.into(),
            y_label: "relative error vs reference".into(),
            series,
            hlines,
        });
    }
    panels
}

pub(crate) fn write_charts(out: &Path, raw: &Raw, an: &Analysis) -> Result<()> {
    let top = pressure_name(raw.meta.p_top);
    let wheres = [
        (top.as_str(), format!("at {top} (loading)")),
        (
            "10 kPa back",
            "back at 10 kPa (end of the segment)".to_string(),
        ),
    ];
    let seg_x = format!("cost: MD steps of the segment 10 kPa → {top} → 10 kPa");
    chart::render(
        &out.join("inertia.svg"),
        "Quasi-static cap I_max: cost against error (dots: Φ, z*, B, G; lines: their targets)",
        &error_panels(&by(an, "I_max"), &wheres, &seg_x),
    )?;
    if !raw.plan.rate_band.is_empty() {
        chart::render(
            &out.join("rate-cap.svg"),
            "Rate control of the cycle (split caps, cap raised beyond a band): cost against error",
            &error_panels(&by(an, "rate_cap"), &wheres, &seg_x),
        )?;
    }
    chart::render(
        &out.join("tolerances.svg"),
        "Equilibrium tolerances: cost against error (dots: Φ, z*, B, G; lines: their targets)",
        &error_panels(&by(an, "tolerance"), &wheres, &seg_x),
    )?;
    chart::render(
        &out.join("assembly.svg"),
        "Assembly cap (gas → 10 kPa, protocol A): cost against error",
        &error_panels(
            &by(an, "assembly_cap"),
            &[(
                "10 kPa (A)",
                format!("A state at 10 kPa, N = {}", raw.meta.cap_grains),
            )],
            "cost: MD steps of the assembly",
        ),
    )?;
    let mut panels = error_panels(&by(an, "c_dt"), &wheres, &seg_x);
    panels.push(Panel {
        title: "energy drift, ζ = 0, μ = 0, fixed cell".into(),
        x_label: format!("cost: MD steps for {} √(m/K_N,max)", DRIFT_DURATION),
        y_label: "max |E − E0| / E0".into(),
        series: vec![Series {
            name: "energy drift".into(),
            points: by(an, "c_dt_drift")
                .iter()
                .filter(|p| p.failed.is_none())
                .map(|p| Pt {
                    cost: p.chart_cost(),
                    error: p.max_error,
                    label: p.label.clone(),
                })
                .collect(),
            main: true,
        }],
        hlines: vec![(DRIFT_LIMIT, "drift limit".into(), 2)],
    });
    chart::render(
        &out.join("time-step.svg"),
        "Time-step factor c_Δt: cost against error",
        &panels,
    )?;
    // Moduli.
    let mut panels = Vec::new();
    for (scene, _, _) in &raw.moduli_scenes {
        let pts: Vec<&KnobPoint> = by(an, &format!("moduli: {scene}"))
            .into_iter()
            .filter(|p| p.failed.is_none())
            .collect();
        let mk = |geo: bool| Series {
            name: if geo {
                "with geometric terms".into()
            } else {
                "without geometric terms".into()
            },
            points: pts
                .iter()
                .filter(|p| p.label.ends_with("+geo") == geo)
                .map(|p| Pt {
                    cost: p.chart_cost(),
                    error: p.max_error,
                    label: if p.reference {
                        "direct ref".into()
                    } else {
                        p.label.replace(" +geo", "")
                    },
                })
                .collect(),
            main: true,
        };
        let mut hlines = Vec::new();
        if let Some(p) = pts.first() {
            for (k, e) in p.errors.iter().take(2).enumerate() {
                hlines.push((e.target, format!("target {}", e.quantity), k + 3));
            }
        }
        panels.push(Panel {
            title: scene.clone(),
            x_label: "cost: wall seconds of the solve (best of repeats)".into(),
            y_label: "max rel. error of B, G vs direct + geometric".into(),
            series: vec![mk(false), mk(true)],
            hlines,
        });
    }
    chart::render(
        &out.join("moduli.svg"),
        "Moduli: direct vs CG, with and without geometric terms",
        &panels,
    )?;
    // N (not drawn for records without the size sweep, e.g. a rate-only run).
    let Some(b) = an.sizes.last() else {
        return Ok(());
    };
    let big = b.grains;
    let mk = |bias: bool| -> Vec<Series> {
        let value = |s: &super::super::analysis::SizeStats, k: usize| {
            if bias {
                (s.q[k].mean / b.q[k].mean - 1.0).abs()
            } else {
                s.q[k].rms / s.q[k].mean
            }
        };
        let shown: Vec<&super::super::analysis::SizeStats> = an
            .sizes
            .iter()
            .filter(|s| !bias || s.grains != big)
            .collect();
        let mut series = vec![Series {
            name: "max over Φ, z*, B, G".into(),
            points: shown
                .iter()
                .map(|s| Pt {
                    cost: s.cpu,
                    error: (0..4).map(|k| value(s, k)).fold(0.0, f64::max),
                    label: format!("N={}", s.grains),
                })
                .collect(),
            main: true,
        }];
        for k in 0..4 {
            series.push(Series {
                name: JUDGED[k].into(),
                points: shown
                    .iter()
                    .map(|s| Pt {
                        cost: s.cpu,
                        error: value(s, k),
                        label: format!("N={}", s.grains),
                    })
                    .collect(),
                main: false,
            });
        }
        series
    };
    chart::render(
        &out.join("grains.svg"),
        "System size N: cost of a sample against the finite-size spread (A, 10 kPa)",
        &[
            Panel {
                title: "r.m.s. over seeds / mean".into(),
                x_label: "cost: CPU seconds per sample (gas + assembly)".into(),
                y_label: "relative r.m.s.".into(),
                series: mk(false),
                hlines: Vec::new(),
            },
            Panel {
                title: format!("|mean / mean(N = {big}) − 1|"),
                x_label: "cost: CPU seconds per sample (gas + assembly)".into(),
                y_label: "relative difference of the means".into(),
                series: mk(true),
                hlines: Vec::new(),
            },
        ],
    )?;
    Ok(())
}
