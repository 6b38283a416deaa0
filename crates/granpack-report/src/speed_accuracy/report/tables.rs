//! `points.csv`, the per-knob tables and the verdict on each knob (what it saves, what it costs in
//! accuracy).

use super::*;

pub(crate) fn write_csv(path: &Path, points: &[KnobPoint]) -> Result<()> {
    let mut s = String::from(
        "knob,value,label,reference,default,wall_s,cpu_s,steps,iterations,quantity,measured,\
         reference_value,rel_error,rel_seed_rms,target,target_n4000,max_error,max_ratio,\
         max_ratio_n4000,pareto,status\n",
    );
    let f = |x: f64| {
        if x.is_finite() {
            format!("{x:.6e}")
        } else {
            String::new()
        }
    };
    for p in points {
        let status = p
            .failed
            .clone()
            .unwrap_or_else(|| "ok".into())
            .replace(['"', '\n'], "'");
        let head = format!(
            "\"{}\",{},\"{}\",{},{},{},{},{},{}",
            p.knob,
            f(p.value),
            p.label,
            p.reference,
            p.default,
            f(p.cost.wall),
            p.cost.cpu.map(f).unwrap_or_default(),
            p.cost.steps,
            p.iterations.map(|i| i.to_string()).unwrap_or_default(),
        );
        let tail = format!(
            "{},{},{},{},\"{}\"",
            f(p.max_error),
            f(p.max_ratio),
            f(p.max_ratio_4000),
            p.pareto,
            status
        );
        if p.errors.is_empty() {
            writeln!(s, "{head},,,,,,,,{tail}")?;
        }
        for e in &p.errors {
            writeln!(
                s,
                "{head},\"{}\",{},{},{},{},{},{},{tail}",
                e.quantity,
                f(e.measured),
                f(e.reference),
                f(e.error),
                f(e.spread),
                f(e.target),
                f(e.target_4000),
            )?;
        }
    }
    granpack_io::write_atomic(path, s.as_bytes())?;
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
