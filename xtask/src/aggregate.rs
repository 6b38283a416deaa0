//! Flat per-state rows, mean ± r.m.s. over samples and Table 1 rows (the qualitative claims of
//! SPEC §7 that test them are in [`crate::claims`]). Plain functions on plain data, so they are
//! unit-tested on synthetic rows.

use granpack_protocol::{Branch, ModuliRecord, Protocol, Record, SampleResult, mean_rms};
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
    /// Exact lower bound of B from the contact list (minimum complementary energy with the
    /// scaled-force trial field); `None` for records written before the field existed
    /// (read by [`bulk_reuss_exact`]).
    pub bulk_reuss_exact: Option<f64>,
}

/// `bulk_reuss_exact_pa` of a moduli record when it is known: records written before the field
/// existed load it as 0 (`#[serde(default)]`), which gives `None`, and the claims that need it
/// say NO DATA.
pub fn bulk_reuss_exact(m: &ModuliRecord) -> Option<f64> {
    Some(m.bulk_reuss_exact_pa).filter(|v| v.is_finite() && *v > 0.0)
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
    /// Z(5/3) (plain, without the friction weights of Z̃(5/3)).
    pub z5_3: f64,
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
        z5_3: m.force_moment_z5_3,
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
                bulk_reuss_exact: bulk_reuss_exact(m),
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A synthetic row following the paper's trends (B ∝ P^{1/3} for A, G ∝ P^{1/2} for C, D;
    /// z* rising with P to the same 7.2 in every protocol at 100 MPa, where the moduli of A and
    /// C meet; B's moduli equal to A's).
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
        let z_low = if protocol == Protocol::A && !up {
            5.0
        } else {
            z0
        };
        let z_star = z_low + (7.2 - z_low) * (k as f64 / 8.0).powi(2) + noise;
        // C's and D's G meets A's at 100 MPa (G_A = 0.7 B_A there).
        let (nb, ng, g0) = match protocol {
            Protocol::A | Protocol::B => (1.0 / 3.0, 1.0 / 3.0, 0.7),
            _ => (
                0.38,
                0.5,
                0.7 * (100.0 / 70.0) * 1e4f64.powf(1.0 / 3.0 - 0.5),
            ),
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
            affine_shear: 1.341 * 1.1 * bulk * (1.0 + 1e-4),
            anisotropy_normal: 0.01,
            anisotropy_shear: 0.01,
            floppy_modes: 0,
            bulk_reuss_exact_pa: 0.97 * bulk,
            bulk_stress_direction_pa: bulk,
            shear_compliance_pa: 0.98 * shear,
            p_wave_speed_m_s: ((bulk + 4.0 * shear / 3.0) / (2500.0 * 0.64)).sqrt(),
            s_wave_speed_m_s: (shear / (2500.0 * 0.64)).sqrt(),
            non_affinity_isotropic: 0.1,
            non_affinity_shear: 0.5,
            bulk_reuss_exact: Some(0.97 * bulk),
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
            z5_3: 1.2,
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
