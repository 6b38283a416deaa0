//! Records → rows: one flat [`Row`] per equilibrium state of one sample, and `records.csv`
//! (written with the `csv` crate through serde). Plain functions on plain data, unit-tested on
//! synthetic rows ([`crate::synthetic`]).

use granpack_protocol::{Branch, ModuliRecord, Protocol, Record, SampleResult};
use serde::{Serialize, Serializer};
use std::fmt::Display;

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
        stop_reason: r.stop_reason.to_string(),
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

/// Column names of `records.csv` (the field names of [`CsvLine`], checked by a test).
pub const CSV_HEADER: &str = "protocol,sample,seed,stage,index,branch,pressure_pa,measured_pressure_pa,phi,z_star,z,f0,rattler_min_contacts,mean_deflection,\
mean_force_n,mean_force_identity_n,z1_3,z2,z5_3_tilde,sliding_fraction,mean_mobilization,steps,wall_seconds,stop_reason,\
bulk_pa,shear_pa,bulk_voigt_pa,shear_voigt_pa,bulk_reuss_pa,affine_bulk_pa,affine_shear_pa,anisotropy_normal,anisotropy_shear,\
floppy_modes,bulk_reuss_exact_pa,bulk_stress_direction_pa,shear_compliance_pa,p_wave_speed_m_s,s_wave_speed_m_s,\
non_affinity_isotropic,non_affinity_shear,moduli_error";

/// A value written with `{:e}` (pressures, forces, moduli: exact and compact).
#[derive(Debug, Clone, Copy)]
pub struct Sci(pub f64);

impl Serialize for Sci {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:e}", self.0))
    }
}

/// A value written with its `Display` (shortest round-trip decimal for `f64`).
#[derive(Debug, Clone, Copy)]
pub struct Shown<T>(pub T);

impl<T: Display> Serialize for Shown<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&self.0)
    }
}

/// Seconds with three decimals (wall times: more digits would be noise).
#[derive(Debug, Clone, Copy)]
pub struct Millis(pub f64);

impl Serialize for Millis {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:.3}", self.0))
    }
}

/// One line of `records.csv`; moduli columns are empty (`None`) where not computed.
#[derive(Debug, Serialize)]
pub struct CsvLine<'a> {
    protocol: Shown<Protocol>,
    sample: usize,
    seed: u64,
    stage: &'a str,
    index: usize,
    branch: &'static str,
    pressure_pa: Sci,
    measured_pressure_pa: Sci,
    phi: Shown<f64>,
    z_star: Shown<f64>,
    z: Shown<f64>,
    f0: Shown<f64>,
    rattler_min_contacts: usize,
    mean_deflection: Sci,
    mean_force_n: Sci,
    mean_force_identity_n: Sci,
    z1_3: Shown<f64>,
    z2: Shown<f64>,
    z5_3_tilde: Shown<f64>,
    sliding_fraction: Shown<f64>,
    mean_mobilization: Shown<f64>,
    steps: u64,
    wall_seconds: Millis,
    stop_reason: &'a str,
    bulk_pa: Option<Sci>,
    shear_pa: Option<Sci>,
    bulk_voigt_pa: Option<Sci>,
    shear_voigt_pa: Option<Sci>,
    bulk_reuss_pa: Option<Sci>,
    affine_bulk_pa: Option<Sci>,
    affine_shear_pa: Option<Sci>,
    anisotropy_normal: Option<Shown<f64>>,
    anisotropy_shear: Option<Shown<f64>>,
    floppy_modes: Option<usize>,
    bulk_reuss_exact_pa: Option<Sci>,
    bulk_stress_direction_pa: Option<Sci>,
    shear_compliance_pa: Option<Sci>,
    p_wave_speed_m_s: Option<Shown<f64>>,
    s_wave_speed_m_s: Option<Shown<f64>>,
    non_affinity_isotropic: Option<Sci>,
    non_affinity_shear: Option<Sci>,
    moduli_error: &'a str,
}

impl<'a> From<&'a Row> for CsvLine<'a> {
    fn from(r: &'a Row) -> Self {
        let m = r.moduli.as_ref();
        let sci = |f: fn(&ModuliRow) -> f64| m.map(|m| Sci(f(m)));
        let shown = |f: fn(&ModuliRow) -> f64| m.map(|m| Shown(f(m)));
        CsvLine {
            protocol: Shown(r.protocol),
            sample: r.sample,
            seed: r.seed,
            stage: r.stage,
            index: r.index,
            branch: if r.ascending {
                "ascending"
            } else {
                "descending"
            },
            pressure_pa: Sci(r.pressure),
            measured_pressure_pa: Sci(r.measured_pressure),
            phi: Shown(r.phi),
            z_star: Shown(r.z_star),
            z: Shown(r.z),
            f0: Shown(r.f0),
            rattler_min_contacts: r.rattler_rule,
            mean_deflection: Sci(r.mean_deflection),
            mean_force_n: Sci(r.mean_force),
            mean_force_identity_n: Sci(r.mean_force_identity),
            z1_3: Shown(r.z1_3),
            z2: Shown(r.z2),
            z5_3_tilde: Shown(r.z5_3_tilde),
            sliding_fraction: Shown(r.sliding),
            mean_mobilization: Shown(r.mobilization),
            steps: r.steps,
            wall_seconds: Millis(r.wall_seconds),
            stop_reason: &r.stop_reason,
            bulk_pa: sci(|m| m.bulk),
            shear_pa: sci(|m| m.shear),
            bulk_voigt_pa: sci(|m| m.bulk_voigt),
            shear_voigt_pa: sci(|m| m.shear_voigt),
            bulk_reuss_pa: sci(|m| m.bulk_reuss),
            affine_bulk_pa: sci(|m| m.affine_bulk),
            affine_shear_pa: sci(|m| m.affine_shear),
            anisotropy_normal: shown(|m| m.anisotropy_normal),
            anisotropy_shear: shown(|m| m.anisotropy_shear),
            floppy_modes: m.map(|m| m.floppy_modes),
            bulk_reuss_exact_pa: sci(|m| m.bulk_reuss_exact_pa),
            bulk_stress_direction_pa: sci(|m| m.bulk_stress_direction_pa),
            shear_compliance_pa: sci(|m| m.shear_compliance_pa),
            p_wave_speed_m_s: shown(|m| m.p_wave_speed_m_s),
            s_wave_speed_m_s: shown(|m| m.s_wave_speed_m_s),
            non_affinity_isotropic: sci(|m| m.non_affinity_isotropic),
            non_affinity_shear: sci(|m| m.non_affinity_shear),
            moduli_error: r.moduli_error.as_deref().unwrap_or(""),
        }
    }
}

/// Serialize `lines` as CSV after the header `header` (written even when there are no lines).
pub fn write_csv<T: Serialize>(
    header: &str,
    lines: impl IntoIterator<Item = T>,
) -> Result<String, csv::Error> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    w.write_record(header.split(','))?;
    for l in lines {
        w.serialize(l)?;
    }
    let bytes = w.into_inner().map_err(|e| e.into_error())?;
    Ok(String::from_utf8(bytes).expect("CSV of UTF-8 fields is UTF-8"))
}

/// `records.csv`: one line per row; moduli columns empty when absent.
pub fn csv(rows: &[Row]) -> Result<String, csv::Error> {
    write_csv(CSV_HEADER, rows.iter().map(CsvLine::from))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::synthetic;

    /// The hand-written writer this module replaced, kept as the reference the `csv` crate's
    /// output must equal byte for byte (quoting included).
    fn hand_written(rows: &[Row]) -> String {
        fn field(s: &str) -> String {
            if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_string()
            }
        }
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
                r.protocol, r.sample, r.seed, r.stage, r.index, r.pressure, r.measured_pressure,
                r.phi, r.z_star, r.z, r.f0, r.rattler_rule, r.mean_deflection, r.mean_force,
                r.mean_force_identity, r.z1_3, r.z2, r.z5_3_tilde, r.sliding, r.mobilization,
                r.steps, r.wall_seconds, field(&r.stop_reason)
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
            out.push_str(&field(r.moduli_error.as_deref().unwrap_or("")));
            out.push('\n');
        }
        out
    }

    #[test]
    fn csv_crate_output_equals_the_hand_written_format() {
        let mut rows = synthetic(2);
        // Fields that need quoting, and odd numbers.
        rows[3].stop_reason = "budget: force 2e-3, \"stress\" 1e-2".into();
        rows[12].moduli_error = Some("singular, 3 zero modes".into());
        rows[5].phi = 1e-7;
        rows[6].wall_seconds = 12345.6789;
        rows[7].z2 = f64::NAN;
        assert_eq!(csv(&rows).unwrap(), hand_written(&rows));
        assert_eq!(csv(&[]).unwrap(), hand_written(&[]));
    }

    #[test]
    fn header_constant_names_the_serialized_fields() {
        let rows = synthetic(1);
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(CsvLine::from(&rows[0])).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), CSV_HEADER);
    }

    #[test]
    fn csv_has_one_line_per_row_and_empty_moduli_columns() {
        let rows = synthetic(1);
        let text = csv(&rows).unwrap();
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
