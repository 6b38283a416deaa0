//! From the raw measurements to points: errors against each sweep's reference, accuracy
//! targets from the seed-to-seed spread, Pareto fronts and the recommendation rule.

use super::error::{Result, SpeedAccuracyError};
use super::records::{Cost, JUDGED, ModuliRun, Raw, SegKey, SegRaw};
use super::report::{fmt_value, pressure_name};
use granpack_md::RateCap;
use serde::{Deserialize, Serialize};

/// One point of a knob sweep, with its errors against the sweep's reference.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct KnobPoint {
    /// Knob (`I_max`, `c_dt`, `tolerance`, `assembly_cap`, `c_dt_drift`, `moduli: <scene>`, `N`).
    pub knob: String,
    /// Knob value (NaN where it is not a number).
    pub value: f64,
    /// Label on the chart.
    pub label: String,
    /// The reference of its sweep.
    pub reference: bool,
    /// The code's current default.
    pub default: bool,
    /// Cost.
    pub cost: Cost,
    /// CG iterations (moduli sweep).
    pub iterations: Option<usize>,
    /// Errors of the judged quantities (and, for the moduli, the solver-only ones).
    pub errors: Vec<ErrorEntry>,
    /// Largest relative error over the judged quantities (∞ for a failed run).
    pub max_error: f64,
    /// Largest error/target ratio at the sweep's N (NaN where no target applies).
    pub max_ratio: f64,
    /// Largest error/target ratio with the targets of N = 4000.
    pub max_ratio_4000: f64,
    /// Mean over the judged quantities of error / (relative seed r.m.s.): about 1.1 when the
    /// knob re-draws the sample (two independent samples differ by √2 r.m.s. on average × 0.8).
    pub spread_ratio: f64,
    /// N the targets belong to.
    pub target_grains: usize,
    /// Seeds behind the targets (their relative uncertainty is 1/√(2·seeds)).
    pub target_samples: usize,
    /// On the Pareto front of (chart cost, max_error) of its sweep.
    pub pareto: bool,
    /// Failure message.
    pub failed: Option<String>,
}

/// One error of a point.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ErrorEntry {
    /// Quantity and where (`G@10 kPa back`).
    pub quantity: String,
    /// Measured value.
    pub measured: f64,
    /// Reference value.
    pub reference: f64,
    /// |measured / reference − 1|.
    pub error: f64,
    /// Relative seed-to-seed r.m.s. of the quantity in this scene (NaN: none applies).
    pub spread: f64,
    /// Target at the sweep's N: half the spread, at least the measurement's resolution.
    pub target: f64,
    /// Target for N = 4000: half the spread × √(N/4000), at least the resolution at 4000.
    pub target_4000: f64,
}

impl ErrorEntry {
    /// An error judged against `spread` at N = `n`; `quantum(n)` is the relative resolution
    /// of the quantity at N (one contact for z*), 0 for continuous quantities.
    fn judged(
        quantity: String,
        measured: f64,
        reference: f64,
        spread: f64,
        n: usize,
        quantum: &dyn Fn(f64) -> f64,
    ) -> Self {
        let n = n as f64;
        Self {
            quantity,
            measured,
            reference,
            error: (measured / reference - 1.0).abs(),
            spread,
            target: (0.5 * spread).max(quantum(n)),
            target_4000: (0.5 * spread * (n / 4000.0).sqrt()).max(quantum(4000.0)),
        }
    }

    /// An error without a target (reported only).
    fn plain(quantity: String, measured: f64, reference: f64, error: f64) -> Self {
        Self {
            quantity,
            measured,
            reference,
            error,
            spread: f64::NAN,
            target: f64::NAN,
            target_4000: f64::NAN,
        }
    }
}

/// Relative resolution of z*: one force-carrying contact, 2/(N z*).
fn z_quantum(z: f64) -> impl Fn(f64) -> f64 {
    move |n| 2.0 / (n * z)
}

fn no_quantum(_: f64) -> f64 {
    0.0
}

impl KnobPoint {
    fn new(knob: &str, value: f64, label: String, target_grains: usize) -> Self {
        Self {
            knob: knob.into(),
            value,
            label,
            reference: false,
            default: false,
            cost: Cost::default(),
            iterations: None,
            errors: Vec::new(),
            max_error: f64::INFINITY,
            max_ratio: f64::INFINITY,
            max_ratio_4000: f64::INFINITY,
            spread_ratio: f64::NAN,
            target_grains,
            target_samples: 0,
            pareto: false,
            failed: None,
        }
    }

    fn finish(&mut self) {
        let judged: Vec<&ErrorEntry> = self.errors.iter().filter(|e| !e.target.is_nan()).collect();
        self.max_error = judged.iter().map(|e| e.error).fold(0.0, f64::max);
        self.max_ratio = judged
            .iter()
            .map(|e| e.error / e.target)
            .fold(0.0, f64::max);
        self.max_ratio_4000 = judged
            .iter()
            .map(|e| e.error / e.target_4000)
            .fold(0.0, f64::max);
        self.spread_ratio =
            judged.iter().map(|e| e.error / e.spread).sum::<f64>() / judged.len().max(1) as f64;
    }

    /// Largest error/target ratio over the errors whose quantity ends with `suffix`.
    pub fn ratio_at(&self, suffix: &str, at_4000: bool) -> f64 {
        self.errors
            .iter()
            .filter(|e| !e.target.is_nan() && e.quantity.ends_with(suffix))
            .map(|e| e.error / if at_4000 { e.target_4000 } else { e.target })
            .fold(0.0, f64::max)
    }

    /// The x of the point on its chart: MD steps (MD knobs, deterministic; at one N and one
    /// scene the CPU time is proportional to them), wall seconds (moduli solves), CPU seconds
    /// per sample (N sweep).
    pub fn chart_cost(&self) -> f64 {
        if self.knob == "N" {
            self.cost.seconds()
        } else if self.cost.steps > 0 {
            self.cost.steps as f64
        } else {
            self.cost.wall
        }
    }
}

/// Mean and r.m.s. (population) over samples.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// r.m.s. deviation.
    pub rms: f64,
}

impl Spread {
    fn of(v: &[f64]) -> Self {
        let k = v.len() as f64;
        let mean = v.iter().sum::<f64>() / k;
        let rms = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / k).sqrt();
        Self { mean, rms }
    }
}

/// Finite-size statistics of one N.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SizeStats {
    /// N.
    pub grains: usize,
    /// Samples.
    pub samples: usize,
    /// Spread of Φ, z*, B, G.
    pub q: [Spread; 4],
    /// Mean f0.
    pub f0: f64,
    /// Mean CPU seconds per sample.
    pub cpu: f64,
    /// Mean wall seconds per sample.
    pub wall: f64,
    /// Mean MD steps per sample.
    pub steps: f64,
}

/// Everything derived from the raw data.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// All points.
    pub points: Vec<KnobPoint>,
    /// N sweep.
    pub sizes: Vec<SizeStats>,
    /// Spread over seeds of the default segment: 4 quantities at the top, then 4 back.
    pub segment_spread: Vec<Spread>,
    /// Seeds behind `segment_spread`.
    pub segment_seeds: usize,
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs())
}

fn min_of(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

/// Derive the points from the raw data.
pub fn analyze(raw: &Raw) -> Result<Analysis> {
    let m = &raw.meta;
    let defaults = SegKey::defaults_of(&m.md_defaults);
    let mut points = Vec::new();

    // N sweep.
    let sizes: Vec<SizeStats> = m
        .sizes
        .iter()
        .map(|&n| {
            let s: Vec<_> = raw.samples.iter().filter(|a| a.grains == n).collect();
            let k = s.len().max(1) as f64;
            SizeStats {
                grains: n,
                samples: s.len(),
                q: std::array::from_fn(|i| {
                    Spread::of(&s.iter().map(|a| a.q.judged()[i]).collect::<Vec<_>>())
                }),
                f0: s.iter().map(|a| a.q.f0).sum::<f64>() / k,
                cpu: s.iter().map(|a| a.total().seconds()).sum::<f64>() / k,
                wall: s.iter().map(|a| a.total().wall).sum::<f64>() / k,
                steps: s.iter().map(|a| a.total().steps as f64).sum::<f64>() / k,
            }
        })
        .collect();
    let stats_of = |n: usize| sizes.iter().find(|s| s.grains == n);

    // Segment targets: the default segment over seeds.
    let seed_runs: Vec<&SegRaw> = raw
        .segments
        .iter()
        .filter(|s| s.key == defaults)
        .filter_map(|s| s.result.as_ref().ok())
        .collect();
    if seed_runs.len() < 2 {
        return Err(SpeedAccuracyError::TooFewSeeds);
    }
    let both = |s: &SegRaw| -> [f64; 8] {
        let (a, b) = (s.top.judged(), s.back.judged());
        [a[0], a[1], a[2], a[3], b[0], b[1], b[2], b[3]]
    };
    let segment_spread: Vec<Spread> = (0..8)
        .map(|i| Spread::of(&seed_runs.iter().map(|s| both(s)[i]).collect::<Vec<_>>()))
        .collect();
    let top = pressure_name(m.p_top);
    let seg_names: Vec<String> = (0..8)
        .map(|i| {
            format!(
                "{}@{}",
                JUDGED[i % 4],
                if i < 4 { top.as_str() } else { "10 kPa back" }
            )
        })
        .collect();

    // MD knobs on the segment.
    let base_seg = |k: SegKey| -> Option<&Result<SegRaw, String>> {
        raw.segments
            .iter()
            .find(|s| s.key == k && s.seed == m.seed)
            .map(|s| &s.result)
    };
    type Setter = fn(SegKey, f64) -> SegKey;
    let knobs: [(&str, &Vec<f64>, Setter); 3] = [
        ("I_max", &raw.plan.inertia, |k, v| SegKey {
            inertia: v,
            ..k
        }),
        ("c_dt", &raw.plan.dt_factor, |k, v| SegKey {
            dt_factor: v,
            ..k
        }),
        ("tolerance", &raw.plan.tolerance, |k, v| SegKey {
            tolerance: v,
            ..k
        }),
    ];
    let judge = |pt: &mut KnobPoint, key: SegKey, reference: &SegRaw| -> Result<()> {
        match base_seg(key).ok_or(SpeedAccuracyError::SegmentMissing)? {
            Ok(s) => {
                pt.cost = s.cost;
                let (q, r) = (both(s), both(reference));
                for i in 0..8 {
                    let sp = &segment_spread[i];
                    let zq = z_quantum(sp.mean);
                    let quantum: &dyn Fn(f64) -> f64 = if i % 4 == 1 { &zq } else { &no_quantum };
                    pt.errors.push(ErrorEntry::judged(
                        seg_names[i].clone(),
                        q[i],
                        r[i],
                        sp.rms / sp.mean,
                        m.grains,
                        quantum,
                    ));
                }
                pt.target_samples = seed_runs.len();
                pt.finish();
            }
            Err(e) => pt.failed = Some(e.clone()),
        }
        Ok(())
    };
    // The cycle's rate control on its split caps, against the I_max reference (a fixed cap
    // of the smallest I_max on both branches). Value: the band (∞ for the fixed cap).
    if !raw.plan.rate_band.is_empty() {
        let ref_value = min_of(&raw.plan.inertia);
        let ref_key = SegKey {
            inertia: ref_value,
            ..defaults
        };
        let reference = match base_seg(ref_key) {
            Some(Ok(r)) => r,
            _ => {
                return Err(SpeedAccuracyError::NoReference {
                    knob: "I_max".into(),
                    value: ref_value,
                });
            }
        };
        let mut keys = vec![(f64::INFINITY, "fixed".to_string(), RateCap::Fixed)];
        for &band in &raw.plan.rate_band {
            let rc = RateCap::Proportional {
                band,
                far_inertia: raw.plan.rate_far,
            };
            keys.push((band, format!("band {}", fmt_value(band)), rc));
        }
        let cycle_default = granpack_protocol::CycleParams::default().rate_cap;
        let mut pts = Vec::new();
        let label = format!("reference: fixed {ref_value:.0e} on both branches");
        let mut r = KnobPoint::new("rate_cap", f64::NAN, label, m.grains);
        r.reference = true;
        judge(&mut r, ref_key, reference)?;
        pts.push(r);
        for (value, label, rc) in keys {
            let mut pt = KnobPoint::new("rate_cap", value, label, m.grains);
            pt.default = rc == cycle_default;
            judge(&mut pt, SegKey::split(rc), reference)?;
            pts.push(pt);
        }
        points.extend(pts);
    }
    for (knob, values, set) in knobs {
        let ref_value = min_of(values);
        let reference = match base_seg(set(defaults, ref_value)) {
            Some(Ok(r)) => r,
            _ => {
                return Err(SpeedAccuracyError::NoReference {
                    knob: knob.into(),
                    value: ref_value,
                });
            }
        };
        for &v in values {
            let key = set(defaults, v);
            let mut pt = KnobPoint::new(knob, v, fmt_value(v), m.grains);
            pt.reference = close(v, ref_value);
            pt.default = key == defaults;
            judge(&mut pt, key, reference)?;
            points.push(pt);
        }
    }

    // Assembly cap.
    if let Some(st) = stats_of(m.cap_grains) {
        let ref_cap = raw.caps.iter().map(|c| c.0).fold(f64::INFINITY, f64::min);
        let reference = raw
            .caps
            .iter()
            .find(|c| close(c.0, ref_cap))
            .and_then(|c| c.1.as_ref().ok());
        for (cap, r) in &raw.caps {
            let mut pt = KnobPoint::new("assembly_cap", *cap, fmt_value(*cap), m.cap_grains);
            pt.reference = close(*cap, ref_cap);
            pt.default = close(*cap, m.assembly_inertia_default);
            match (r, reference) {
                (Ok(s), Some(rf)) => {
                    pt.cost = s.total();
                    let (q, rq) = (s.q.judged(), rf.q.judged());
                    for i in 0..4 {
                        let zq = z_quantum(st.q[i].mean);
                        let quantum: &dyn Fn(f64) -> f64 = if i == 1 { &zq } else { &no_quantum };
                        pt.errors.push(ErrorEntry::judged(
                            format!("{}@10 kPa (A)", JUDGED[i]),
                            q[i],
                            rq[i],
                            st.q[i].rms / st.q[i].mean,
                            m.cap_grains,
                            quantum,
                        ));
                    }
                    pt.target_samples = st.samples;
                    pt.finish();
                }
                (Err(e), _) => pt.failed = Some(e.clone()),
                (Ok(_), None) => pt.failed = Some("reference run failed".into()),
            }
            points.push(pt);
        }
    }

    // Drift: the error is the drift itself (no target: judged by DRIFT_LIMIT).
    for d in &raw.drift {
        let mut pt = KnobPoint::new("c_dt_drift", d.c, fmt_value(d.c), m.grains);
        pt.default = close(d.c, m.md_defaults.time_step_factor);
        pt.cost = d.cost;
        pt.errors.push(ErrorEntry::plain(
            "energy drift".into(),
            d.drift,
            0.0,
            d.drift,
        ));
        pt.max_error = d.drift;
        pt.max_ratio = f64::NAN;
        if d.stop != "steps_done" {
            pt.failed = Some(format!("stopped: {}", d.stop));
            pt.max_error = f64::INFINITY;
        }
        points.push(pt);
    }

    // Moduli: reference = direct with geometric terms of the same scene.
    for (scene, n, segment_targets) in &raw.moduli_scenes {
        // Relative seed r.m.s. of B and G in the scene, and the seeds behind it.
        let (spreads, samples): ([f64; 2], usize) = if *segment_targets {
            (
                [
                    segment_spread[2].rms / segment_spread[2].mean,
                    segment_spread[3].rms / segment_spread[3].mean,
                ],
                seed_runs.len(),
            )
        } else {
            match stats_of(*n) {
                Some(s) => (
                    [s.q[2].rms / s.q[2].mean, s.q[3].rms / s.q[3].mean],
                    s.samples,
                ),
                None => ([f64::NAN; 2], 0),
            }
        };
        let here: Vec<&ModuliRun> = raw
            .moduli
            .iter()
            .filter(|(s, _)| s == scene)
            .map(|(_, r)| r)
            .collect();
        let find = |geo: bool| {
            here.iter()
                .find(|r| r.geometric == geo && r.label == "direct")
                .copied()
        };
        let (refr, plain) = (find(true), find(false));
        for r in &here {
            let knob = format!("moduli: {scene}");
            let label = format!("{}{}", r.label, if r.geometric { " +geo" } else { "" });
            let mut pt = KnobPoint::new(&knob, r.tolerance.unwrap_or(f64::NAN), label, *n);
            pt.reference = r.geometric && r.label == "direct";
            pt.default = !r.geometric && r.label == "direct";
            pt.cost = Cost {
                wall: r.wall,
                cpu: None,
                steps: 0,
            };
            pt.iterations = r.iterations;
            pt.failed = r.error.clone();
            let same = if r.geometric { refr } else { plain };
            match refr {
                Some(rf) if rf.error.is_none() && r.error.is_none() => {
                    for (k, (name, v, rv)) in [("B", r.bulk, rf.bulk), ("G", r.shear, rf.shear)]
                        .into_iter()
                        .enumerate()
                    {
                        pt.errors.push(ErrorEntry::judged(
                            name.into(),
                            v,
                            rv,
                            spreads[k],
                            *n,
                            &no_quantum,
                        ));
                    }
                    pt.target_samples = samples;
                    pt.finish();
                    if let Some(sm) = same.filter(|s| s.error.is_none()) {
                        for (name, v, sv) in [("B", r.bulk, sm.bulk), ("G", r.shear, sm.shear)] {
                            pt.errors.push(ErrorEntry::plain(
                                format!("{name} solver only"),
                                v,
                                sv,
                                (v / sv - 1.0).abs(),
                            ));
                        }
                    }
                }
                _ => {
                    if pt.failed.is_none() {
                        pt.failed = Some("reference solve failed".into());
                    }
                }
            }
            points.push(pt);
        }
    }

    // N sweep: error = relative r.m.s. over seeds.
    if let Some(big) = sizes.last() {
        for s in &sizes {
            let mut pt = KnobPoint::new("N", s.grains as f64, format!("N={}", s.grains), s.grains);
            pt.default = s.grains == m.grains;
            pt.cost = Cost {
                wall: s.wall,
                cpu: Some(s.cpu),
                steps: s.steps as u64,
            };
            for k in 0..4 {
                pt.errors.push(ErrorEntry::plain(
                    format!("{} rms/mean", JUDGED[k]),
                    s.q[k].mean,
                    s.q[k].rms,
                    s.q[k].rms / s.q[k].mean,
                ));
            }
            for k in 0..4 {
                pt.errors.push(ErrorEntry::plain(
                    format!("{} mean vs N={}", JUDGED[k], big.grains),
                    s.q[k].mean,
                    big.q[k].mean,
                    (s.q[k].mean / big.q[k].mean - 1.0).abs(),
                ));
            }
            pt.max_error = (0..4).map(|k| s.q[k].rms / s.q[k].mean).fold(0.0, f64::max);
            pt.max_ratio = f64::NAN;
            points.push(pt);
        }
    }

    // Pareto fronts per knob on (chart cost, max error).
    let mut knobs: Vec<String> = points.iter().map(|p| p.knob.clone()).collect();
    knobs.dedup();
    for knob in &knobs {
        let idx: Vec<usize> = (0..points.len())
            .filter(|&i| &points[i].knob == knob)
            .collect();
        let xy: Vec<(f64, f64)> = idx
            .iter()
            .map(|&i| {
                let p = &points[i];
                let e = if p.failed.is_some() {
                    f64::INFINITY
                } else {
                    p.max_error
                };
                (p.chart_cost(), e)
            })
            .collect();
        for j in crate::chart::cost::pareto(&xy) {
            points[idx[j]].pareto = true;
        }
    }
    Ok(Analysis {
        points,
        sizes,
        segment_spread,
        segment_seeds: seed_runs.len(),
    })
}

/// The cheapest point (by [`select_cost`]) whose error/target ratio (from `ratio`) is at most
/// `allowed` and that passes `extra`; failed points never qualify.
pub fn recommend<'a>(
    pts: &[&'a KnobPoint],
    ratio: &dyn Fn(&KnobPoint) -> f64,
    allowed: f64,
    extra: &dyn Fn(&KnobPoint) -> bool,
) -> Option<&'a KnobPoint> {
    pts.iter()
        .copied()
        .filter(|p| p.failed.is_none() && ratio(p) <= allowed && extra(p))
        .min_by(|a, b| select_cost(a).total_cmp(&select_cost(b)))
}

/// The cost a recommendation minimises: MD steps when there are any, else wall time.
pub fn select_cost(p: &KnobPoint) -> f64 {
    if p.cost.steps > 0 {
        p.cost.steps as f64
    } else {
        p.cost.wall
    }
}

#[cfg(test)]
mod tests;
