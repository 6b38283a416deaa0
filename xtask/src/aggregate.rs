//! Flat per-state rows, mean ± r.m.s. over samples, Table 1 rows and the qualitative claims of
//! SPEC §7 as tests on the data. Plain functions on plain data, so they are unit-tested on
//! synthetic rows.

use granpack_protocol::{Branch, Protocol, Record, SampleResult, mean_rms};
use serde::Serialize;

/// Moduli of one state (Pa).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModuliRow {
    /// Stiffness-matrix bulk modulus B.
    pub bulk: f64,
    /// Stiffness-matrix shear modulus G.
    pub shear: f64,
    /// Paper eq. 5 upper bound B_Voigt.
    pub bulk_voigt: f64,
    /// G_Voigt = (6 + 9 α_T)/10 B_Voigt.
    pub shear_voigt: f64,
    /// Paper eq. 6 lower bound B_Reuss.
    pub bulk_reuss: f64,
    /// Affine bulk modulus from the contact list.
    pub affine_bulk: f64,
    /// Affine shear modulus from the contact list.
    pub affine_shear: f64,
    /// Relative spread of C11, C22, C33.
    pub anisotropy_normal: f64,
    /// Relative spread of C44, C55, C66.
    pub anisotropy_shear: f64,
    /// Zero modes removed.
    pub floppy_modes: usize,
    /// Exact lower bound B_R (scaled-force trial field on the solver's backbone).
    pub bulk_reuss_exact_pa: f64,
    /// B_σ: modulus along the stress the backbone carries (≥ B_R rigorously, ≈ B).
    pub bulk_stress_direction_pa: f64,
    /// Shear modulus from the compliance S = C⁻¹.
    pub shear_compliance_pa: f64,
    /// P-wave speed √((B + 4G/3)/(ρΦ)) (m/s).
    pub p_wave_speed_m_s: f64,
    /// S-wave speed √(G/(ρΦ)) (m/s).
    pub s_wave_speed_m_s: f64,
    /// Non-affinity of the relaxed field, unit isotropic strain.
    pub non_affinity_isotropic: f64,
    /// Non-affinity of the relaxed field, unit simple shear.
    pub non_affinity_shear: f64,
}

/// One equilibrium state of one sample, flattened.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Protocol.
    pub protocol: Protocol,
    /// Sample number.
    pub sample: usize,
    /// Seed of the sample.
    pub seed: u64,
    /// `assembly` (the 10 kPa state of Table 1) or `cycle`.
    pub stage: &'static str,
    /// Index in the cycle schedule (0 for the assembly record).
    pub index: usize,
    /// Whether the state is on the ascending branch (the start counts as ascending).
    pub ascending: bool,
    /// Target pressure (Pa).
    pub pressure: f64,
    /// Measured pressure (Pa).
    pub measured_pressure: f64,
    /// Packing fraction Φ.
    pub phi: f64,
    /// Backbone coordination z*.
    pub z_star: f64,
    /// Total coordination z.
    pub z: f64,
    /// Rattler fraction f0 (fraction).
    pub f0: f64,
    /// Mean contact deflection over diameter ⟨h⟩/a.
    pub mean_deflection: f64,
    /// Minimum contacts of the rattler rule used (2 frictional, 4 frictionless).
    pub rattler_rule: usize,
    /// ⟨F_N⟩ (N).
    pub mean_force: f64,
    /// π a² P/(z Φ) (N).
    pub mean_force_identity: f64,
    /// Z(1/3).
    pub z1_3: f64,
    /// Z(2).
    pub z2: f64,
    /// Z̃(5/3).
    pub z5_3_tilde: f64,
    /// Fraction of contacts with r_TN/μ > 0.98.
    pub sliding: f64,
    /// Mean r_TN/μ.
    pub mobilization: f64,
    /// MD steps of the stage.
    pub steps: u64,
    /// Wall time of the state (s).
    pub wall_seconds: f64,
    /// Stop reason (`equilibrium` for a valid state).
    pub stop_reason: String,
    /// Moduli, when computed.
    pub moduli: Option<ModuliRow>,
    /// Why the moduli are missing when they were asked for.
    pub moduli_error: Option<String>,
}

fn row_of(s: &SampleResult, stage: &'static str, index: usize, ascending: bool, r: &Record) -> Row {
    let m = &r.measurements;
    Row {
        protocol: s.protocol,
        sample: s.sample,
        seed: s.seed,
        stage,
        index,
        ascending,
        pressure: r.pressure_pa,
        measured_pressure: m.measured_pressure_pa,
        phi: m.packing_fraction,
        z_star: m.backbone_coordination,
        z: m.coordination,
        f0: m.rattler_fraction,
        mean_deflection: m.mean_deflection,
        rattler_rule: m.rattler_min_contacts,
        mean_force: m.mean_normal_force_n,
        mean_force_identity: m.mean_normal_force_identity_n,
        z1_3: m.force_moment_z1_3,
        z2: m.force_moment_z2,
        z5_3_tilde: m.force_moment_z5_3_tilde,
        sliding: m.sliding_fraction,
        mobilization: m.mean_mobilization,
        steps: r.steps,
        wall_seconds: r.wall_seconds,
        stop_reason: r.stop_reason.clone(),
        moduli: None,
        moduli_error: None,
    }
}

/// The assembly rows (one per sample) and the cycle rows (one per sample and state).
pub fn rows(results: &[SampleResult]) -> (Vec<Row>, Vec<Row>) {
    let mut assembly = Vec::new();
    let mut cycle = Vec::new();
    for s in results {
        assembly.push(row_of(s, "assembly", 0, true, &s.assembly));
        for c in &s.cycle {
            let mut row = row_of(
                s,
                "cycle",
                c.index,
                c.branch == Branch::Ascending,
                &c.record,
            );
            row.moduli = c.moduli.as_ref().map(|m| ModuliRow {
                bulk: m.bulk_pa,
                shear: m.shear_pa,
                bulk_voigt: m.bulk_voigt_pa,
                shear_voigt: m.shear_voigt_pa,
                bulk_reuss: m.bulk_reuss_pa,
                affine_bulk: m.affine_bulk_pa,
                affine_shear: m.affine_shear_pa,
                anisotropy_normal: m.anisotropy_normal,
                anisotropy_shear: m.anisotropy_shear,
                floppy_modes: m.floppy_modes,
                bulk_reuss_exact_pa: m.bulk_reuss_exact_pa,
                bulk_stress_direction_pa: m.bulk_stress_direction_pa,
                shear_compliance_pa: m.shear_compliance_pa,
                p_wave_speed_m_s: m.p_wave_speed_m_s,
                s_wave_speed_m_s: m.s_wave_speed_m_s,
                non_affinity_isotropic: m.non_affinity_isotropic,
                non_affinity_shear: m.non_affinity_shear,
            });
            row.moduli_error = c.moduli_error.clone();
            cycle.push(row);
        }
    }
    (assembly, cycle)
}

/// Column names of `records.csv`.
pub const CSV_HEADER: &str = "protocol,sample,seed,stage,index,branch,pressure_pa,measured_pressure_pa,phi,z_star,z,f0,rattler_min_contacts,mean_deflection,\
mean_force_n,mean_force_identity_n,z1_3,z2,z5_3_tilde,sliding_fraction,mean_mobilization,steps,wall_seconds,stop_reason,\
bulk_pa,shear_pa,bulk_voigt_pa,shear_voigt_pa,bulk_reuss_pa,affine_bulk_pa,affine_shear_pa,anisotropy_normal,anisotropy_shear,\
floppy_modes,bulk_reuss_exact_pa,bulk_stress_direction_pa,shear_compliance_pa,p_wave_speed_m_s,s_wave_speed_m_s,\
non_affinity_isotropic,non_affinity_shear,moduli_error";

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `records.csv`: one line per row; moduli columns empty when absent.
pub fn csv(rows: &[Row]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for r in rows {
        let branch = if r.ascending {
            "ascending"
        } else {
            "descending"
        };
        out.push_str(&format!(
            "{},{},{},{},{},{branch},{:e},{:e},{},{},{},{},{},{:e},{:e},{:e},{},{},{},{},{},{},{:.3},{},",
            r.protocol,
            r.sample,
            r.seed,
            r.stage,
            r.index,
            r.pressure,
            r.measured_pressure,
            r.phi,
            r.z_star,
            r.z,
            r.f0,
            r.rattler_rule,
            r.mean_deflection,
            r.mean_force,
            r.mean_force_identity,
            r.z1_3,
            r.z2,
            r.z5_3_tilde,
            r.sliding,
            r.mobilization,
            r.steps,
            r.wall_seconds,
            csv_field(&r.stop_reason)
        ));
        match &r.moduli {
            Some(m) => out.push_str(&format!(
                "{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{},{},{:e},{:e},{:e},{},{},{:e},{:e},",
                m.bulk,
                m.shear,
                m.bulk_voigt,
                m.shear_voigt,
                m.bulk_reuss,
                m.affine_bulk,
                m.affine_shear,
                m.anisotropy_normal,
                m.anisotropy_shear,
                m.floppy_modes,
                m.bulk_reuss_exact_pa,
                m.bulk_stress_direction_pa,
                m.shear_compliance_pa,
                m.p_wave_speed_m_s,
                m.s_wave_speed_m_s,
                m.non_affinity_isotropic,
                m.non_affinity_shear
            )),
            None => out.push_str(",,,,,,,,,,,,,,,,,"),
        }
        out.push_str(&csv_field(r.moduli_error.as_deref().unwrap_or("")));
        out.push('\n');
    }
    out
}

/// Mean ± r.m.s. over samples of one quantity at one state of one protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    /// Protocol.
    pub protocol: Protocol,
    /// Schedule index.
    pub index: usize,
    /// Ascending branch.
    pub ascending: bool,
    /// Target pressure (Pa).
    pub pressure: f64,
    /// Mean over samples.
    pub mean: f64,
    /// r.m.s. deviation over samples (population form, as the paper).
    pub rms: f64,
    /// Samples that had the quantity.
    pub n: usize,
}

/// Mean ± r.m.s. of `f` per (protocol, index) over the rows of `protocol`, sorted by index;
/// rows where `f` is `None` (e.g. no moduli) or not finite are left out, and states with no
/// value at all are omitted.
pub fn series(rows: &[Row], protocol: Protocol, f: impl Fn(&Row) -> Option<f64>) -> Vec<Point> {
    let mut indices: Vec<usize> = rows
        .iter()
        .filter(|r| r.protocol == protocol)
        .map(|r| r.index)
        .collect();
    indices.sort_unstable();
    indices.dedup();
    let mut out = Vec::new();
    for index in indices {
        let at: Vec<&Row> = rows
            .iter()
            .filter(|r| r.protocol == protocol && r.index == index)
            .collect();
        let values: Vec<f64> = at
            .iter()
            .filter_map(|r| f(r))
            .filter(|v| v.is_finite())
            .collect();
        if values.is_empty() {
            continue;
        }
        let (mean, rms) = mean_rms(&values);
        out.push(Point {
            protocol,
            index,
            ascending: at[0].ascending,
            pressure: at[0].pressure,
            mean,
            rms,
            n: values.len(),
        });
    }
    out
}

/// The point of `series` at schedule `index`.
pub fn at(points: &[Point], index: usize) -> Option<Point> {
    points.iter().find(|p| p.index == index).copied()
}

/// One line of Table 1.
#[derive(Debug, Clone, PartialEq)]
pub struct TableRow {
    /// Protocol.
    pub protocol: Protocol,
    /// Samples.
    pub n: usize,
    /// Φ mean, r.m.s.
    pub phi: (f64, f64),
    /// z* mean, r.m.s.
    pub z_star: (f64, f64),
    /// f0 in percent, mean, r.m.s.
    pub f0_percent: (f64, f64),
    /// The paper's values, when the reference file was found.
    pub paper: Option<PaperRow>,
}

/// The paper's Table 1 line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PaperRow {
    /// Φ mean, r.m.s.
    pub phi: (f64, f64),
    /// z* mean, r.m.s.
    pub z_star: (f64, f64),
    /// f0 (%), mean, r.m.s.
    pub f0_percent: (f64, f64),
}

/// Parse `paper-table1.csv` (header line with `state,phi,phi_rms,z_star,z_star_rms,f0_percent,f0_rms_percent,...`).
pub fn parse_paper_table(text: &str) -> Result<Vec<(Protocol, PaperRow)>, String> {
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines
        .next()
        .ok_or("empty file")?
        .split(',')
        .map(str::trim)
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or(format!("no column `{name}`"))
    };
    let cols = [
        col("state")?,
        col("phi")?,
        col("phi_rms")?,
        col("z_star")?,
        col("z_star_rms")?,
        col("f0_percent")?,
        col("f0_rms_percent")?,
    ];
    let mut out = Vec::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let get = |i: usize| -> Result<f64, String> {
            f.get(cols[i])
                .ok_or(format!("short line `{line}`"))?
                .parse::<f64>()
                .map_err(|e| format!("`{line}`: {e}"))
        };
        let protocol: Protocol = f
            .get(cols[0])
            .ok_or("missing state")?
            .parse()
            .map_err(|e| format!("{e}"))?;
        out.push((
            protocol,
            PaperRow {
                phi: (get(1)?, get(2)?),
                z_star: (get(3)?, get(4)?),
                f0_percent: (get(5)?, get(6)?),
            },
        ));
    }
    Ok(out)
}

/// Table 1 from the assembly rows, with the paper's line beside ours when given.
pub fn table(assembly: &[Row], paper: Option<&[(Protocol, PaperRow)]>) -> Vec<TableRow> {
    [Protocol::A, Protocol::B, Protocol::C, Protocol::D]
        .into_iter()
        .filter_map(|p| {
            let of = |f: fn(&Row) -> f64| {
                mean_rms(
                    &assembly
                        .iter()
                        .filter(|r| r.protocol == p)
                        .map(f)
                        .collect::<Vec<_>>(),
                )
            };
            let n = assembly.iter().filter(|r| r.protocol == p).count();
            if n == 0 {
                return None;
            }
            let f0 = of(|r| r.f0);
            Some(TableRow {
                protocol: p,
                n,
                phi: of(|r| r.phi),
                z_star: of(|r| r.z_star),
                f0_percent: (100.0 * f0.0, 100.0 * f0.1),
                paper: paper.and_then(|t| t.iter().find(|(q, _)| *q == p).map(|(_, r)| *r)),
            })
        })
        .collect()
}

/// |ours − paper| in combined standard deviations sqrt(σ_ours² + σ_paper²).
pub fn sigmas(ours: (f64, f64), paper: (f64, f64)) -> f64 {
    let s = (ours.1 * ours.1 + paper.1 * paper.1).sqrt();
    if s > 0.0 {
        (ours.0 - paper.0).abs() / s
    } else {
        f64::INFINITY
    }
}

/// Verdict of a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The data satisfy the claim.
    Pass,
    /// The data contradict the claim.
    Fail,
    /// The data needed are missing (e.g. no moduli at that state).
    NoData,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::Pass => "PASS",
            Verdict::Fail => "FAIL",
            Verdict::NoData => "NO DATA",
        })
    }
}

/// One qualitative statement of the paper, tested on the data.
#[derive(Debug, Clone, PartialEq)]
pub struct Claim {
    /// What the paper says (SPEC §7 or the paper's text).
    pub paper: &'static str,
    /// The test applied, with its threshold.
    pub test: String,
    /// Outcome.
    pub verdict: Verdict,
    /// The numbers.
    pub numbers: String,
}

fn verdict(ok: bool) -> Verdict {
    if ok { Verdict::Pass } else { Verdict::Fail }
}

/// Index of the last state of the cycle and of the 1 MPa state, from the rows.
fn last_index(rows: &[Row]) -> Option<usize> {
    rows.iter().map(|r| r.index).max()
}

fn index_at_pressure(rows: &[Row], pressure: f64, ascending: bool) -> Option<usize> {
    rows.iter()
        .find(|r| r.ascending == ascending && (r.pressure / pressure - 1.0).abs() < 1e-6)
        .map(|r| r.index)
}

fn fmt_pm(p: Point) -> String {
    format!("{:.4} ± {:.4}", p.mean, p.rms)
}

/// Per-sample effective exponent d ln X / d ln P between schedule indices `i0` and `i1`,
/// mean ± r.m.s. over samples.
pub fn exponent(
    rows: &[Row],
    protocol: Protocol,
    i0: usize,
    i1: usize,
    f: impl Fn(&Row) -> Option<f64>,
) -> Option<(f64, f64)> {
    let mut values = Vec::new();
    let mut samples: Vec<usize> = rows
        .iter()
        .filter(|r| r.protocol == protocol)
        .map(|r| r.sample)
        .collect();
    samples.sort_unstable();
    samples.dedup();
    for s in samples {
        let get = |i: usize| {
            rows.iter()
                .find(|r| r.protocol == protocol && r.sample == s && r.index == i)
        };
        if let (Some(a), Some(b)) = (get(i0), get(i1))
            && let (Some(xa), Some(xb)) = (f(a), f(b))
            && xa > 0.0
            && xb > 0.0
        {
            values.push((xb / xa).ln() / (b.pressure / a.pressure).ln());
        }
    }
    if values.is_empty() {
        None
    } else {
        Some(mean_rms(&values))
    }
}

/// The qualitative results of SPEC §7 (and the paper's text) as tests on the cycle rows.
/// Thresholds come from the paper's statements, not from our results.
pub fn claims(cycle: &[Row]) -> Vec<Claim> {
    use Protocol::*;
    let mut out = Vec::new();
    let Some(last) = last_index(cycle) else {
        return out;
    };
    let i_start = 0;
    let i_1mpa = index_at_pressure(cycle, 1e6, true);
    let phi = |p| series(cycle, p, |r| Some(r.phi));
    let zs = |p| series(cycle, p, |r| Some(r.z_star));
    let no_data = |paper: &'static str, test: String| Claim {
        paper,
        test,
        verdict: Verdict::NoData,
        numbers: "missing states".into(),
    };

    // 1. Φ nearly reversible.
    {
        let paper = "Φ nearly reversible over the cycle (changes in Φ very nearly reversible)";
        let test =
            "|Φ_end − Φ_start| < 0.01 (a third of the Φ_A − Φ_D gap of Table 1) for A, C and D"
                .to_string();
        let mut ok = true;
        let mut nums = Vec::new();
        let mut missing = false;
        for p in [A, C, D] {
            let s = phi(p);
            match (at(&s, i_start), at(&s, last)) {
                (Some(a), Some(b)) => {
                    let d = (b.mean - a.mean).abs();
                    ok &= d < 0.01;
                    nums.push(format!("{p}: {:.4} → {:.4} (|Δ| = {d:.4})", a.mean, b.mean));
                }
                _ => missing = true,
            }
        }
        out.push(if missing {
            no_data(paper, test)
        } else {
            Claim {
                paper,
                test,
                verdict: verdict(ok),
                numbers: nums.join("; "),
            }
        });
    }
    // 2. Density differences maintained after one cycle.
    {
        let paper =
            "density differences between A, C and D are maintained at low pressure after one cycle";
        let test = "after the cycle Φ_D < Φ_A and Φ_D < Φ_C, each by more than 0.01".to_string();
        match (at(&phi(A), last), at(&phi(C), last), at(&phi(D), last)) {
            (Some(a), Some(c), Some(d)) => out.push(Claim {
                paper,
                test,
                verdict: verdict(a.mean - d.mean > 0.01 && c.mean - d.mean > 0.01),
                numbers: format!(
                    "Φ_A = {:.4}, Φ_C = {:.4}, Φ_D = {:.4}",
                    a.mean, c.mean, d.mean
                ),
            }),
            _ => out.push(no_data(paper, test)),
        }
    }
    // 3. z* of A drops irreversibly.
    {
        let paper =
            "z* of A drops irreversibly over the cycle (large coordination numbers do not survive)";
        let test = "z*_A(end) < z*_A(start) by more than 3 σ (σ = combined r.m.s. of the two states) and by more than 0.1".to_string();
        let s = zs(A);
        match (at(&s, i_start), at(&s, last)) {
            (Some(a), Some(b)) => {
                let drop = a.mean - b.mean;
                let sig = (a.rms * a.rms + b.rms * b.rms).sqrt();
                out.push(Claim {
                    paper,
                    test,
                    verdict: verdict(drop > 3.0 * sig && drop > 0.1),
                    numbers: format!(
                        "z*_A: {} → {} (drop {drop:.3}, 3σ = {:.3})",
                        fmt_pm(a),
                        fmt_pm(b),
                        3.0 * sig
                    ),
                });
            }
            _ => out.push(no_data(paper, test)),
        }
    }
    // 4. The change of z* is specific to the highly coordinated A.
    {
        let paper =
            "the cycle substantially reduces the coordination number when it was initially high";
        let test = "|Δz*| over the cycle smaller for C and for D than for A".to_string();
        let d = |p| {
            let s = zs(p);
            Some(at(&s, last)?.mean - at(&s, i_start)?.mean)
        };
        match (d(A), d(C), d(D)) {
            (Some(a), Some(c), Some(dd)) => out.push(Claim {
                paper,
                test,
                verdict: verdict(c.abs() < a.abs() && dd.abs() < a.abs()),
                numbers: format!("Δz*: A {a:+.3}, C {c:+.3}, D {dd:+.3}"),
            }),
            _ => out.push(no_data(paper, test)),
        }
    }
    // 5. Same density, different coordination at 10 kPa.
    {
        let paper = "configurations of a given density can vary considerably in coordination number (A vs C)";
        let test =
            "at 10 kPa |Φ_A − Φ_C| < 0.01 while z*_A − z*_C > 1 (paper: 0.002 and 1.5)".to_string();
        match (
            at(&phi(A), i_start),
            at(&phi(C), i_start),
            at(&zs(A), i_start),
            at(&zs(C), i_start),
        ) {
            (Some(pa), Some(pc), Some(za), Some(zc)) => out.push(Claim {
                paper,
                test,
                verdict: verdict((pa.mean - pc.mean).abs() < 0.01 && za.mean - zc.mean > 1.0),
                numbers: format!(
                    "Φ_A − Φ_C = {:+.4}, z*_A − z*_C = {:+.3}",
                    pa.mean - pc.mean,
                    za.mean - zc.mean
                ),
            }),
            _ => out.push(no_data(paper, test)),
        }
    }
    // 6. Z(2) decreases with P, fastest for A.
    {
        let paper = "Z(2) decreases at growing P, the fastest in well-coordinated A samples";
        let top = cycle.iter().filter(|r| r.ascending).map(|r| r.index).max();
        let test = "on the ascending branch Z(2)(P_max) < Z(2)(10 kPa) for A, B, C, D, and the relative decrease of A exceeds those of C and D".to_string();
        let rel = |p| {
            let s = series(cycle, p, |r| Some(r.z2));
            let (a, b) = (at(&s, i_start)?, at(&s, top?)?);
            Some((a.mean, b.mean, (a.mean - b.mean) / a.mean))
        };
        let all: Vec<_> = [A, B, C, D].into_iter().map(|p| (p, rel(p))).collect();
        if all.iter().any(|(_, r)| r.is_none()) {
            out.push(no_data(paper, test));
        } else {
            let get = |p: Protocol| all.iter().find(|x| x.0 == p).unwrap().1.unwrap();
            let ok = all.iter().all(|(_, r)| r.unwrap().2 > 0.0)
                && get(A).2 > get(C).2
                && get(A).2 > get(D).2;
            let nums = all
                .iter()
                .map(|(p, r)| {
                    let r = r.unwrap();
                    format!("{p}: {:.3} → {:.3} ({:.0} %)", r.0, r.1, -100.0 * r.2)
                })
                .collect::<Vec<_>>()
                .join("; ");
            out.push(Claim {
                paper,
                test,
                verdict: verdict(ok),
                numbers: nums,
            });
        }
    }
    // 7. Friction mobilization.
    {
        let paper = "as P grows, friction mobilization first decreases in C and D and increases in A (where it starts at zero)";
        let test = "mean r_TN/μ at the second state (31.6 kPa) vs the first: higher for A, lower for C and D".to_string();
        let step = |p| {
            let s = series(cycle, p, |r| Some(r.mobilization));
            Some((at(&s, 0)?.mean, at(&s, 1)?.mean))
        };
        match (step(A), step(C), step(D)) {
            (Some(a), Some(c), Some(d)) => out.push(Claim {
                paper,
                test,
                verdict: verdict(a.1 > a.0 && c.1 < c.0 && d.1 < d.0),
                numbers: format!(
                    "A: {:.3} → {:.3}; C: {:.3} → {:.3}; D: {:.3} → {:.3}",
                    a.0, a.1, c.0, c.1, d.0, d.1
                ),
            }),
            _ => out.push(no_data(paper, test)),
        }
    }
    let bulk = |r: &Row| r.moduli.map(|m| m.bulk);
    let shear = |r: &Row| r.moduli.map(|m| m.shear);
    // 8. B ∝ P^{1/3} for A, a little faster for C, D.
    {
        let paper = "B ∝ ~P^{1/3} for A, and a little faster for C and D";
        let test = "effective exponent d ln B/d ln P between 10 kPa and 1 MPa (per sample, mean ± r.m.s.): A within 1/3 ± 0.08; C and D larger than A".to_string();
        match i_1mpa.map(|i| {
            (
                exponent(cycle, A, 0, i, bulk),
                exponent(cycle, C, 0, i, bulk),
                exponent(cycle, D, 0, i, bulk),
            )
        }) {
            Some((Some(a), Some(c), Some(d))) => out.push(Claim {
                paper,
                test,
                verdict: verdict((a.0 - 1.0 / 3.0).abs() <= 0.08 && c.0 > a.0 && d.0 > a.0),
                numbers: format!(
                    "A {:.3} ± {:.3}, C {:.3} ± {:.3}, D {:.3} ± {:.3}",
                    a.0, a.1, c.0, c.1, d.0, d.1
                ),
            }),
            _ => out.push(no_data(paper, test)),
        }
    }
    // 9. G of C and D nearly as P^{1/2}.
    {
        let paper = "G of C and D rises nearly as P^{1/2}";
        let test = "effective exponent d ln G/d ln P between 10 kPa and 1 MPa closer to 1/2 than to 1/3 (> 5/12) for C and D".to_string();
        match i_1mpa.map(|i| {
            (
                exponent(cycle, C, 0, i, shear),
                exponent(cycle, D, 0, i, shear),
                exponent(cycle, A, 0, i, shear),
            )
        }) {
            Some((Some(c), Some(d), a)) => out.push(Claim {
                paper,
                test,
                verdict: verdict(c.0 > 5.0 / 12.0 && d.0 > 5.0 / 12.0),
                numbers: format!(
                    "C {:.3} ± {:.3}, D {:.3} ± {:.3} (A {})",
                    c.0,
                    c.1,
                    d.0,
                    d.1,
                    a.map(|a| format!("{:.3} ± {:.3}", a.0, a.1))
                        .unwrap_or("n/a".into())
                ),
            }),
            _ => out.push(no_data(paper, test)),
        }
    }
    // 10. G < B/2 at low P for C and D.
    {
        let paper = "G < B/2 at low pressure for C and D";
        let test = "mean G < mean B / 2 at 10 kPa for C and D".to_string();
        let ratio =
            |p| Some(at(&series(cycle, p, shear), 0)?.mean / at(&series(cycle, p, bulk), 0)?.mean);
        match (ratio(C), ratio(D)) {
            (Some(c), Some(d)) => out.push(Claim {
                paper,
                test,
                verdict: verdict(c < 0.5 && d < 0.5),
                numbers: format!(
                    "G/B: C {c:.3}, D {d:.3} (A {})",
                    ratio(A).map(|a| format!("{a:.3}")).unwrap_or("n/a".into())
                ),
            }),
            _ => out.push(no_data(paper, test)),
        }
    }
    // 11. Bounds bracket B.
    let with_moduli: Vec<(&Row, ModuliRow)> = cycle
        .iter()
        .filter_map(|r| r.moduli.map(|m| (r, m)))
        .collect();
    {
        let paper = "B_Reuss ≤ B ≤ B_Voigt (paper eq. 5–6)";
        let test = "B_Reuss (1 − ε) ≤ B ≤ B_Voigt (1 + ε) in every sample and state with moduli, ε = 10⁻⁶ \
                    (strict; the count within an O(h/a) allowance of 2⟨h⟩/a is reported beside it, since the \
                    formulas take branch length a; the exact affine bound is checked separately)"
            .to_string();
        if with_moduli.is_empty() {
            out.push(no_data(paper, test));
        } else {
            let outside = |_: &Row, m: &ModuliRow, eps: f64| {
                m.bulk < m.bulk_reuss * (1.0 - eps) || m.bulk > m.bulk_voigt * (1.0 + eps)
            };
            let bad: Vec<String> = with_moduli
                .iter()
                .filter(|(r, m)| outside(r, m, 1e-6))
                .map(|(r, m)| {
                    format!(
                        "{}#{} state {}: {:.4e} ≤ {:.4e} ≤ {:.4e}",
                        r.protocol, r.sample, r.index, m.bulk_reuss, m.bulk, m.bulk_voigt
                    )
                })
                .collect();
            let allowed = with_moduli
                .iter()
                .filter(|(r, m)| outside(r, m, 1e-6 + 2.0 * r.mean_deflection))
                .count();
            let (lo, hi) = with_moduli
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), (_, m)| {
                    (lo.min(m.bulk / m.bulk_voigt), hi.max(m.bulk_reuss / m.bulk))
                });
            out.push(Claim {
                paper,
                test,
                verdict: verdict(bad.is_empty()),
                numbers: format!(
                    "{} of {} states outside{}; with the O(h/a) allowance {allowed} outside; min B/B_Voigt = {lo:.4}, max B_Reuss/B = {hi:.4}",
                    bad.len(),
                    with_moduli.len(),
                    if bad.is_empty() { String::new() } else { format!(" ({})", bad.iter().take(4).cloned().collect::<Vec<_>>().join("; ")) }
                ),
            });
        }
    }
    // 11b. The exact upper bound: the affine moduli from the contact list (a theorem).
    {
        let paper = "the relaxed moduli never exceed the affine (Voigt-type) ones computed from the contact list";
        let test = "B ≤ B_affine (1 + 10⁻⁹) and G ≤ G_affine (1 + 10⁻⁹) in every state with moduli"
            .to_string();
        if with_moduli.is_empty() {
            out.push(no_data(paper, test));
        } else {
            let bad = with_moduli
                .iter()
                .filter(|(_, m)| {
                    m.bulk > m.affine_bulk * (1.0 + 1e-9) || m.shear > m.affine_shear * (1.0 + 1e-9)
                })
                .count();
            out.push(Claim {
                paper,
                test,
                verdict: verdict(bad == 0),
                numbers: format!(
                    "{bad} of {} states above the affine moduli",
                    with_moduli.len()
                ),
            });
        }
    }
    // 12. Narrow bracketing.
    {
        let paper = "relatively narrow bracketing of B in all cases (Z(1/3)Z(5/3) exceeds 1.15 only at low P with few contacts; r_TN²/α_T ≤ 0.11)";
        let test =
            "B_Voigt/B_Reuss < 1.3 (≈ 1.15 × 1.11) for every A and C state with moduli".to_string();
        let ac: Vec<f64> = with_moduli
            .iter()
            .filter(|(r, _)| matches!(r.protocol, A | C))
            .map(|(_, m)| m.bulk_voigt / m.bulk_reuss)
            .collect();
        if ac.is_empty() {
            out.push(no_data(paper, test));
        } else {
            let max = ac.iter().cloned().fold(0.0, f64::max);
            out.push(Claim {
                paper,
                test,
                verdict: verdict(max < 1.3),
                numbers: format!("max B_Voigt/B_Reuss = {max:.3} over {} states", ac.len()),
            });
        }
    }
    // 13. G_Voigt = 1.34 B_Voigt.
    {
        let paper = "G_Voigt = 1.34 B_Voigt (ν = 0.3)";
        let test = "G_Voigt/B_Voigt within 1.34 ± 0.01 in every state with moduli".to_string();
        if with_moduli.is_empty() {
            out.push(no_data(paper, test));
        } else {
            let (lo, hi) = with_moduli
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), (_, m)| {
                    let r = m.shear_voigt / m.bulk_voigt;
                    (lo.min(r), hi.max(r))
                });
            out.push(Claim {
                paper,
                test,
                verdict: verdict((lo - 1.34).abs() <= 0.01 && (hi - 1.34).abs() <= 0.01),
                numbers: format!("range [{lo:.4}, {hi:.4}]"),
            });
        }
    }
    // 14. G_Voigt overestimates G badly for C.
    {
        let paper = "G_Voigt overestimates G badly for C (with G < B/2 and G_Voigt = 1.34 B_Voigt ≥ 1.34 B the paper implies G_Voigt/G > 2.68)";
        let test =
            "mean G_Voigt / mean G at 10 kPa > 2 for C, and larger for C than for A".to_string();
        let r = |p| {
            Some(
                at(&series(cycle, p, |r| r.moduli.map(|m| m.shear_voigt)), 0)?.mean
                    / at(&series(cycle, p, shear), 0)?.mean,
            )
        };
        match (r(C), r(A)) {
            (Some(c), Some(a)) => out.push(Claim {
                paper,
                test,
                verdict: verdict(c > 2.0 && c > a),
                numbers: format!("G_Voigt/G: C {c:.2}, A {a:.2}"),
            }),
            _ => out.push(no_data(paper, test)),
        }
    }
    // 15. Moduli governed by z, not Φ.
    {
        let paper = "moduli governed by coordination, not density: C ≈ D although Φ_C > Φ_D";
        let test = "at 10 kPa |B_C − B_D|/B_D < 0.2 and |G_C − G_D|/G_D < 0.2, while Φ_C − Φ_D > 0.015 (paper: 0.029)".to_string();
        let m = |p, f: fn(&Row) -> Option<f64>| Some(at(&series(cycle, p, f), 0)?.mean);
        match (
            m(C, bulk),
            m(D, bulk),
            m(C, shear),
            m(D, shear),
            m(C, |r| Some(r.phi)),
            m(D, |r| Some(r.phi)),
        ) {
            (Some(bc), Some(bd), Some(gc), Some(gd), Some(pc), Some(pd)) => {
                let (db, dg) = ((bc - bd).abs() / bd, (gc - gd).abs() / gd);
                out.push(Claim {
                    paper,
                    test,
                    verdict: verdict(db < 0.2 && dg < 0.2 && pc - pd > 0.015),
                    numbers: format!(
                        "|ΔB|/B_D = {db:.3}, |ΔG|/G_D = {dg:.3}, Φ_C − Φ_D = {:+.4}",
                        pc - pd
                    ),
                });
            }
            _ => out.push(no_data(paper, test)),
        }
    }
    {
        let paper = "moduli governed by coordination, not density: A and C have the same Φ but different moduli";
        let test = "at 10 kPa |G_A − G_C| > |G_C − G_D| and |B_A − B_C| > |B_C − B_D|".to_string();
        let m = |p, f: fn(&Row) -> Option<f64>| Some(at(&series(cycle, p, f), 0)?.mean);
        match (
            m(A, bulk),
            m(C, bulk),
            m(D, bulk),
            m(A, shear),
            m(C, shear),
            m(D, shear),
        ) {
            (Some(ba), Some(bc), Some(bd), Some(ga), Some(gc), Some(gd)) => out.push(Claim {
                paper,
                test,
                verdict: verdict(
                    (ga - gc).abs() > (gc - gd).abs() && (ba - bc).abs() > (bc - bd).abs(),
                ),
                numbers: format!(
                    "B (MPa): A {:.1}, C {:.1}, D {:.1}; G (MPa): A {:.1}, C {:.1}, D {:.1}",
                    ba / 1e6,
                    bc / 1e6,
                    bd / 1e6,
                    ga / 1e6,
                    gc / 1e6,
                    gd / 1e6
                ),
            }),
            _ => out.push(no_data(paper, test)),
        }
    }
    // 17. Built-in consistency: paper eq. 4.
    {
        let paper = "⟨F_N⟩ = π a² P/(z Φ) (paper eq. 4, monosized rigid-limit beads)";
        let test = "|⟨F_N⟩ / (π a² P/(z Φ)) − 1| < 0.01 in every state with P ≤ 1 MPa (⟨h⟩/a ≲ 10⁻³; the identity \
                    holds up to O(h/a) and the spread of deflections)"
            .to_string();
        let dev = |r: &Row| {
            let d = (r.mean_force / r.mean_force_identity - 1.0).abs();
            if d.is_finite() { d } else { f64::INFINITY }
        };
        let low: Vec<&Row> = cycle
            .iter()
            .filter(|r| r.pressure <= 1e6 * (1.0 + 1e-9))
            .collect();
        let worst_low = low.iter().map(|r| dev(r)).fold(0.0, f64::max);
        let worst_all = cycle.iter().map(dev).fold(0.0, f64::max);
        out.push(Claim {
            paper,
            test,
            verdict: verdict(worst_low < 0.01),
            numbers: format!("largest relative deviation {worst_low:.2e} over {} states with P ≤ 1 MPa ({worst_all:.2e} over all {})", low.len(), cycle.len()),
        });
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A synthetic row following the paper's trends (B ∝ P^{1/3} for A, G ∝ P^{1/2} for C, D).
    pub(crate) fn synthetic_row(protocol: Protocol, sample: usize, index: usize) -> Row {
        let up = index <= 8;
        let k = if up { index } else { 16 - index };
        let p = 1e4 * 10f64.powf(k as f64 / 2.0);
        let x = (p / 1e4).ln();
        let noise = 1e-3 * sample as f64;
        let (phi0, z0) = match protocol {
            Protocol::A => (0.637, 6.07),
            Protocol::B => (0.627, 5.80),
            Protocol::C => (0.635, 4.56),
            Protocol::D => (0.606, 4.62),
        };
        let z_star = if protocol == Protocol::A && !up {
            5.0
        } else {
            z0
        } + 0.02 * x / 2.0
            + noise;
        let (nb, ng, g0) = match protocol {
            Protocol::A | Protocol::B => (1.0 / 3.0, 1.0 / 3.0, 0.7),
            _ => (0.38, 0.5, 0.3),
        };
        let b0 = if matches!(protocol, Protocol::A | Protocol::B) {
            100e6
        } else {
            70e6
        };
        let bulk = b0 * (p / 1e4).powf(nb) * (1.0 + noise);
        let shear = g0 * b0 * (p / 1e4).powf(ng);
        let moduli = up.then_some(ModuliRow {
            bulk,
            shear,
            bulk_voigt: 1.1 * bulk,
            shear_voigt: 1.341 * 1.1 * bulk,
            bulk_reuss: 0.95 * bulk,
            affine_bulk: 1.1 * bulk,
            affine_shear: 1.341 * 1.1 * bulk,
            anisotropy_normal: 0.01,
            anisotropy_shear: 0.01,
            floppy_modes: 0,
            bulk_reuss_exact_pa: 0.9 * bulk,
            bulk_stress_direction_pa: bulk,
            shear_compliance_pa: 0.98 * shear,
            p_wave_speed_m_s: ((bulk + 4.0 * shear / 3.0) / (2500.0 * 0.64)).sqrt(),
            s_wave_speed_m_s: (shear / (2500.0 * 0.64)).sqrt(),
            non_affinity_isotropic: 0.1,
            non_affinity_shear: 0.5,
        });
        let mob0 = if protocol == Protocol::A { 0.0 } else { 0.5 };
        let mobilization = if protocol == Protocol::A {
            0.1 * k as f64 / 8.0
        } else {
            mob0 - 0.02 * k as f64
        };
        let z2_rate = if protocol == Protocol::A { 0.04 } else { 0.02 };
        Row {
            protocol,
            sample,
            seed: sample as u64,
            stage: "cycle",
            index,
            ascending: up,
            pressure: p,
            measured_pressure: p,
            phi: phi0 + 0.01 * x / 10.0 + noise,
            z_star,
            z: z_star * 0.95,
            f0: 0.05,
            mean_deflection: 1e-4 * (p / 1e4).powf(2.0 / 3.0),
            rattler_rule: 2,
            mean_force: 1.0,
            mean_force_identity: 1.001,
            z1_3: 0.9,
            z2: 1.6 - z2_rate * k as f64,
            z5_3_tilde: 1.3,
            sliding: mobilization / 5.0,
            mobilization,
            steps: 1000,
            wall_seconds: 0.5,
            stop_reason: "equilibrium".into(),
            moduli,
            moduli_error: None,
        }
    }

    pub(crate) fn synthetic(samples: usize) -> Vec<Row> {
        let mut out = Vec::new();
        for p in [Protocol::A, Protocol::B, Protocol::C, Protocol::D] {
            for s in 0..samples {
                for i in 0..17 {
                    out.push(synthetic_row(p, s, i));
                }
            }
        }
        out
    }

    #[test]
    fn series_is_mean_and_rms_over_samples() {
        let rows = synthetic(3);
        let s = series(&rows, Protocol::C, |r| Some(r.phi));
        assert_eq!(s.len(), 17);
        let p0 = at(&s, 0).unwrap();
        assert_eq!(p0.n, 3);
        assert!((p0.mean - (0.635 + 1e-3)).abs() < 1e-12);
        assert!((p0.rms - (2.0f64 / 3.0).sqrt() * 1e-3).abs() < 1e-12);
        assert!(!at(&s, 9).unwrap().ascending);
        // Moduli only on the ascending branch: absent states are left out.
        let b = series(&rows, Protocol::C, |r| r.moduli.map(|m| m.bulk));
        assert_eq!(b.len(), 9);
    }

    #[test]
    fn exponent_recovers_power_law() {
        let rows = synthetic(2);
        let (e, _) = exponent(&rows, Protocol::C, 0, 4, |r| r.moduli.map(|m| m.shear)).unwrap();
        assert!((e - 0.5).abs() < 1e-12);
    }

    #[test]
    fn table_and_sigmas() {
        let mut rows = synthetic(2);
        rows.retain(|r| r.index == 0);
        let paper = parse_paper_table(
            "state,phi,phi_rms,z_star,z_star_rms,f0_percent,f0_rms_percent,assembly_mu,note\nA,0.637,0.009,6.074,0.002,1.3,0.2,0.0,x\n",
        )
        .unwrap();
        let t = table(&rows, Some(&paper));
        assert_eq!(t.len(), 4);
        assert_eq!(t[0].protocol, Protocol::A);
        assert!(t[0].paper.is_some() && t[1].paper.is_none());
        assert!((t[0].f0_percent.0 - 5.0).abs() < 1e-9);
        assert!((sigmas((1.0, 3.0), (5.0, 4.0)) - 0.8).abs() < 1e-12);
        assert!(parse_paper_table("state,phi\nA,0.6\n").is_err());
    }

    #[test]
    fn claims_pass_on_data_that_follow_the_paper() {
        let c = claims(&synthetic(3));
        assert!(c.len() >= 15);
        for claim in &c {
            assert_eq!(claim.verdict, Verdict::Pass, "{claim:?}");
        }
    }

    #[test]
    fn claims_fail_when_the_data_contradict_them() {
        // z* of A fully recovers over the cycle and Φ of C drifts by 0.05: both claims must FAIL.
        let mut rows = synthetic(3);
        for r in rows.iter_mut() {
            if r.protocol == Protocol::A {
                r.z_star = 6.07 + 1e-3 * r.sample as f64;
            }
            if r.protocol == Protocol::C && !r.ascending {
                r.phi += 0.05;
            }
            if let Some(m) = r.moduli.as_mut() {
                m.bulk_reuss = 1.5 * m.bulk; // violates the lower bound
            }
        }
        let c = claims(&rows);
        let find = |s: &str| c.iter().find(|c| c.test.contains(s)).unwrap().verdict;
        assert_eq!(find("|Φ_end − Φ_start| < 0.01"), Verdict::Fail);
        assert_eq!(find("z*_A(end) < z*_A(start)"), Verdict::Fail);
        assert_eq!(find("≤ B ≤ B_Voigt (1 + ε)"), Verdict::Fail);
        // Untouched claims still pass.
        assert_eq!(find("G < mean B / 2"), Verdict::Pass);
    }

    #[test]
    fn claims_report_missing_moduli() {
        let mut rows = synthetic(1);
        for r in rows.iter_mut() {
            r.moduli = None;
        }
        let c = claims(&rows);
        assert_eq!(
            c.iter()
                .find(|c| c.test.contains("G < mean B / 2"))
                .unwrap()
                .verdict,
            Verdict::NoData
        );
    }

    #[test]
    fn csv_has_one_line_per_row_and_empty_moduli_columns() {
        let rows = synthetic(1);
        let text = csv(&rows);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), rows.len() + 1);
        let ncol = CSV_HEADER.split(',').count();
        for l in &lines {
            assert_eq!(l.split(',').count(), ncol, "{l}");
        }
        // A descending state has no moduli: its moduli columns are empty.
        let desc = lines[1 + 10];
        assert!(desc.contains("descending"));
        assert!(desc.ends_with(",,,,,,,,,,"));
    }
}
