//! `points.csv`, the per-knob tables and the verdict on each knob (what it saves, what it costs in
//! accuracy).

use super::*;

/// Column names of `points.csv` (the field names of [`PointLine`]).
const POINTS_HEADER: &str = "knob,value,label,reference,default,wall_s,cpu_s,steps,iterations,\
     quantity,measured,reference_value,rel_error,rel_seed_rms,target,target_n4000,max_error,\
     max_ratio,max_ratio_n4000,pareto,status";

/// One line of `points.csv` (written with the `csv` crate): one knob value and one judged
/// quantity (the quantity columns empty for a point without errors); numbers in `{:.6e}`,
/// empty where not finite.
#[derive(serde::Serialize)]
struct PointLine<'a> {
    knob: &'a str,
    value: String,
    label: &'a str,
    reference: bool,
    default: bool,
    wall_s: String,
    cpu_s: String,
    steps: u64,
    iterations: Option<usize>,
    quantity: &'a str,
    measured: String,
    reference_value: String,
    rel_error: String,
    rel_seed_rms: String,
    target: String,
    target_n4000: String,
    max_error: String,
    max_ratio: String,
    max_ratio_n4000: String,
    pareto: bool,
    status: &'a str,
}

/// `{:.6e}`, empty where not finite.
fn sci(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.6e}")
    } else {
        String::new()
    }
}

impl<'a> PointLine<'a> {
    /// The line of point `p` and its judged quantity `e` (`None`: a point without errors).
    fn new(p: &'a KnobPoint, e: Option<&'a crate::speed_accuracy::analysis::ErrorEntry>) -> Self {
        let q = |v: fn(&crate::speed_accuracy::analysis::ErrorEntry) -> f64| {
            e.map_or_else(String::new, |e| sci(v(e)))
        };
        PointLine {
            knob: &p.knob,
            value: sci(p.value),
            label: &p.label,
            reference: p.reference,
            default: p.default,
            wall_s: sci(p.cost.wall),
            cpu_s: p.cost.cpu.map(sci).unwrap_or_default(),
            steps: p.cost.steps,
            iterations: p.iterations,
            quantity: e.map_or("", |e| e.quantity.as_str()),
            measured: q(|e| e.measured),
            reference_value: q(|e| e.reference),
            rel_error: q(|e| e.error),
            rel_seed_rms: q(|e| e.spread),
            target: q(|e| e.target),
            target_n4000: q(|e| e.target_4000),
            max_error: sci(p.max_error),
            max_ratio: sci(p.max_ratio),
            max_ratio_n4000: sci(p.max_ratio_4000),
            pareto: p.pareto,
            status: p.failed.as_deref().unwrap_or("ok"),
        }
    }
}

pub(crate) fn write_csv(path: &Path, points: &[KnobPoint]) -> Result<()> {
    let mut lines = Vec::new();
    for p in points {
        if p.errors.is_empty() {
            lines.push(PointLine::new(p, None));
        }
        lines.extend(p.errors.iter().map(|e| PointLine::new(p, Some(e))));
    }
    let text = crate::rows::write_csv(POINTS_HEADER, lines).map_err(crate::ReportError::from)?;
    granpack_io::write_atomic(path, text.as_bytes())?;
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Report
// ---------------------------------------------------------------------------------------------

pub(crate) fn note(p: &KnobPoint) -> String {
    let mut note = Vec::new();
    if p.reference {
        note.push("reference".to_string());
    }
    if p.default {
        note.push("**default of the run**".to_string());
    }
    if let Some(f) = &p.failed {
        note.push(format!(
            "failed: {}",
            f.chars().take(200).collect::<String>().replace('|', "/")
        ));
    }
    note.join(", ")
}

pub(crate) fn knob_table(md: &mut String, pts: &[&KnobPoint], columns: &[String]) -> Result<()> {
    write!(md, "| value | CPU s | steps |")?;
    for c in columns {
        write!(md, " {c} |")?;
    }
    writeln!(
        md,
        " max err/target | max err/target (N = 4000) | Pareto | note |"
    )?;
    writeln!(md, "|{}", "---|".repeat(columns.len() + 7))?;
    for p in pts {
        write!(
            md,
            "| {} | {:.1} | {} |",
            p.label,
            p.cost.seconds(),
            p.cost.steps
        )?;
        for c in columns {
            let e = p.errors.iter().find(|e| &e.quantity == c).map(|e| e.error);
            write!(md, " {} |", e.map(e3).unwrap_or_else(|| "—".into()))?;
        }
        writeln!(
            md,
            " {} | {} | {} | {} |",
            e3(p.max_ratio),
            e3(p.max_ratio_4000),
            if p.pareto { "yes" } else { "" },
            note(p)
        )?;
    }
    Ok(())
}

/// The verdict of a sweep.
pub(crate) struct Verdict {
    /// Cheapest value within its targets at the sweep's N.
    pub(crate) strict: Option<String>,
    /// Cheapest value within the targets' statistical uncertainty (ratio ≤ 1 + 1/√(2 seeds)).
    pub(crate) marginal: Option<String>,
    /// Cheapest value within the N = 4000 targets.
    pub(crate) at_4000: Option<String>,
    /// False when the knob re-draws the sample (errors of the order of the seed spread).
    pub(crate) resolved: bool,
    /// Partial verdicts (judged at one place only).
    pub(crate) notes: Vec<String>,
}

/// Mean error/spread of the non-reference points above which a sweep is "re-drawing the
/// sample" (two independent samples differ by ≈ 1.1 r.m.s. on average).
pub(crate) const REDRAW: f64 = 0.5;

pub(crate) fn verdict(
    md: &mut String,
    pts: &[&KnobPoint],
    extra: &dyn Fn(&KnobPoint) -> bool,
    current: &str,
    partials: &[(&str, &str)],
) -> Result<Verdict> {
    let n = pts.first().map(|p| p.target_grains).unwrap_or(0);
    let k = pts.iter().map(|p| p.target_samples).max().unwrap_or(0);
    let u = 1.0 / (2.0 * k.max(1) as f64).sqrt();
    let name = |p: Option<&KnobPoint>| p.map(|p| p.label.clone());
    let none = || "none of the values".to_string();
    let strict = recommend(pts, &|p| p.max_ratio, 1.0, extra);
    let marginal = recommend(pts, &|p| p.max_ratio, 1.0 + u, extra);
    let at_4000 = recommend(pts, &|p| p.max_ratio_4000, 1.0, extra);
    // Does a small step from the reference re-draw the sample? Judged on the non-reference
    // value nearest to the reference (in log of the value).
    let reference = pts.iter().find(|p| p.reference && p.value.is_finite());
    let nearest = reference.and_then(|r| {
        pts.iter()
            .filter(|p| {
                !p.reference
                    && p.failed.is_none()
                    && p.value.is_finite()
                    && p.spread_ratio.is_finite()
            })
            .min_by(|a, b| {
                (a.value / r.value)
                    .ln()
                    .abs()
                    .total_cmp(&(b.value / r.value).ln().abs())
            })
    });
    let resolved = nearest.is_none_or(|p| p.spread_ratio < REDRAW);
    writeln!(
        md,
        "\n**From the data** (targets from {k} seeds at N = {n}, themselves uncertain by \
         ±{:.0} %): cheapest value within every target: **{}**; within the targets' \
         uncertainty (error/target ≤ {:.2}): **{}**; within the N = 4000 targets: **{}**. \
         Current default: **{current}**.",
        100.0 * u,
        name(strict).unwrap_or_else(none),
        1.0 + u,
        name(marginal).unwrap_or_else(none),
        name(at_4000).unwrap_or_else(none),
    )?;
    let mut notes = Vec::new();
    for (suffix, what) in partials {
        let a = recommend(pts, &|p| p.ratio_at(suffix, false), 1.0, extra);
        let b = recommend(pts, &|p| p.ratio_at(suffix, true), 1.0, extra);
        let (a, b) = (name(a).unwrap_or_else(none), name(b).unwrap_or_else(none));
        writeln!(
            md,
            "\n- Judged {what} only: **{a}** (N = {n} targets), **{b}** (N = 4000 targets)."
        )?;
        notes.push(format!("{what}: {a} / {b}"));
    }
    if let (false, Some(p)) = (resolved, nearest) {
        writeln!(
            md,
            "\n**Not resolved**: already the value nearest the reference ({}) differs from it by \
             {:.1} seed-to-seed r.m.s. on average over the quantities (two independent samples \
             differ by ≈ 1.1). Changing this knob re-draws the sample, so one sample per value \
             cannot separate a systematic effect from the spread, and the rule's pick above is \
             no ground for changing the default (that would take several seeds per value).",
            p.label, p.spread_ratio
        )?;
    } else if [strict, marginal, at_4000]
        .iter()
        .flatten()
        .any(|p| p.reference)
    {
        writeln!(
            md,
            "\n(Where the value found is the sweep's reference itself, the data show that nothing \
             looser is good enough, not that the reference is converged.)"
        )?;
    }
    Ok(Verdict {
        strict: name(strict),
        marginal: name(marginal),
        at_4000: name(at_4000),
        resolved,
        notes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::speed_accuracy::analysis::ErrorEntry;
    use crate::speed_accuracy::records::Cost;

    #[test]
    fn points_csv_reads_back_cell_for_cell_with_the_header_and_quoting() {
        let point = |failed: Option<&str>, errors: Vec<ErrorEntry>| KnobPoint {
            knob: "I_max".into(),
            value: 1e-3,
            label: "1e-3".into(),
            reference: false,
            default: true,
            cost: Cost {
                wall: 2.5,
                cpu: None,
                steps: 1200,
            },
            iterations: Some(7),
            errors,
            max_error: f64::INFINITY,
            max_ratio: 0.5,
            max_ratio_4000: f64::NAN,
            spread_ratio: 1.0,
            target_grains: 400,
            target_samples: 3,
            pareto: true,
            failed: failed.map(String::from),
        };
        let e = ErrorEntry {
            quantity: "z_star@1 MPa".into(),
            measured: 6.2,
            reference: 6.0,
            error: 0.2 / 6.0,
            spread: 0.01,
            target: 0.005,
            target_4000: 0.0016,
        };
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("points.csv");
        // A failure message with a comma, a quote and a line break, which a hand-written
        // writer had to mangle.
        let failed = "stopped: budget, \"2e7\"\nsteps";
        write_csv(&path, &[point(None, vec![e]), point(Some(failed), vec![])]).unwrap();
        let mut r = csv::Reader::from_path(&path).unwrap();
        let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(header.join(","), POINTS_HEADER);
        let rows: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
        assert_eq!(rows.len(), 2);
        let cell = |row: usize, name: &str| {
            let k = header.iter().position(|h| h == name).unwrap();
            rows[row][k].to_string()
        };
        assert_eq!(cell(0, "quantity"), "z_star@1 MPa");
        assert_eq!(cell(0, "measured"), "6.200000e0");
        assert_eq!(cell(0, "cpu_s"), "");
        assert_eq!(cell(0, "iterations"), "7");
        assert_eq!(
            cell(0, "max_error"),
            "",
            "a non-finite value is an empty cell"
        );
        assert_eq!(cell(0, "max_ratio"), "5.000000e-1");
        assert_eq!(cell(0, "status"), "ok");
        assert_eq!(
            cell(1, "quantity"),
            "",
            "a point without errors has empty quantity cells"
        );
        assert_eq!(cell(1, "status"), failed);
    }
}
