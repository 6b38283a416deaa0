//! The report of protocol D's assembly sweep (`cargo xtask protocol-d`, `docs/protocol-d/`):
//! the grid of settings, the runs as `runs.csv` holds them, the mean ± r.m.s. per setting
//! (`table.md`) and the figure (`protocol-d.svg`). The runs are `granpack_studies::protocol_d`.
//!
//! `runs.csv` is read and written with the `csv` crate, with the committed file's fixed
//! decimals per column, so that the committed file and the runs an interrupted sweep appends to
//! it stay one file (older files, whose stop reasons had `,` and line breaks replaced by `;`,
//! read the same).

mod error;
mod figure;

pub use error::RunsCsvError;
pub use figure::figure;

use crate::Result;
use granpack_protocol::GasVelocities;
use std::path::Path;

/// One point of the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Setting {
    /// Short unique label (the CSV key with the seed).
    pub label: String,
    /// Which sweep it belongs to (cap, zeta, gas, corner).
    pub group: &'static str,
    /// Inertia-number cap of the assembly.
    pub cap: f64,
    /// Contact damping ratio during the compression.
    pub zeta: f64,
    /// The gas's velocities.
    pub gas: GasVelocities,
}

/// The default contact damping ratio of the assembly, the centre of the ζ sweep.
pub const ZETA0: f64 = 0.98;
/// The default inertia-number cap of the assembly, the centre of the cap sweep.
pub const CAP0: f64 = 1e-3;
/// A gas that keeps its event-driven velocities at the temperature that balances P.
pub const THERMAL: GasVelocities = GasVelocities::Thermal {
    pressure_ratio: 1.0,
};

/// The setting of one grid point, with its label.
pub fn setting(group: &'static str, cap: f64, zeta: f64, gas: GasVelocities) -> Setting {
    let g = match gas {
        GasVelocities::AtRest => "rest".to_string(),
        GasVelocities::Thermal { pressure_ratio } => format!("thermal{pressure_ratio}"),
    };
    Setting {
        label: format!("cap{cap:e}_zeta{zeta}_{g}"),
        group,
        cap,
        zeta,
        gas,
    }
}

/// The grid: one factor at a time around the defaults (I_max = 10⁻³, ζ = 0.98, at rest),
/// plus corners combining the factors that raise Φ.
pub fn grid() -> Vec<Setting> {
    let rest = GasVelocities::AtRest;
    let mut g = Vec::new();
    for cap in [1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1] {
        g.push(setting("cap", cap, ZETA0, rest));
    }
    for zeta in [0.3, 0.05] {
        g.push(setting("zeta", CAP0, zeta, rest));
    }
    g.push(setting("gas", CAP0, ZETA0, THERMAL));
    g.push(setting("corner", CAP0, 0.05, THERMAL));
    g.push(setting("corner", 1e-1, 0.05, rest));
    g.push(setting("corner", 1e-1, 0.05, THERMAL));
    g
}

/// One finished run (a line of runs.csv).
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Setting label.
    pub label: String,
    /// Grains.
    pub grains: usize,
    /// Seed.
    pub seed: u64,
    /// Packing fraction Φ.
    pub phi: f64,
    /// Backbone coordination z*.
    pub z_star: f64,
    /// Rattler fraction f0.
    pub f0: f64,
    /// Total MD steps from the gas.
    pub steps: u64,
    /// Thread CPU seconds of the run.
    pub cpu_s: f64,
    /// Stop reason (`equilibrium`, or the error).
    pub stop: String,
}

/// The header line of runs.csv.
pub const HEADER: &str = "label,grains,seed,cap,zeta,gas,phi,z_star,f0,steps,cpu_s,stop";

/// The gas's name in runs.csv and the table.
pub fn gas_name(g: GasVelocities) -> String {
    match g {
        GasVelocities::AtRest => "at_rest".into(),
        GasVelocities::Thermal { pressure_ratio } => format!("thermal(p_ratio={pressure_ratio})"),
    }
}

/// One line of runs.csv as the `csv` crate writes it: the numbers pre-formatted with the
/// committed file's fixed decimals per column.
#[derive(serde::Serialize)]
struct Line<'a> {
    label: &'a str,
    grains: usize,
    seed: u64,
    cap: String,
    zeta: String,
    gas: String,
    phi: String,
    z_star: String,
    f0: String,
    steps: u64,
    cpu_s: String,
    stop: &'a str,
}

/// The line of runs.csv of run `r` of setting `s` (without its line break), written with the
/// `csv` crate: a stop reason with a comma, a quote or a line break is quoted, not altered.
pub fn csv_line(r: &Run, s: &Setting) -> String {
    let line = Line {
        label: &r.label,
        grains: r.grains,
        seed: r.seed,
        cap: format!("{:e}", s.cap),
        zeta: format!("{}", s.zeta),
        gas: gas_name(s.gas),
        phi: format!("{:.6}", r.phi),
        z_star: format!("{:.5}", r.z_star),
        f0: format!("{:.5}", r.f0),
        steps: r.steps,
        cpu_s: format!("{:.2}", r.cpu_s),
        stop: &r.stop,
    };
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    // Writing plain fields into memory cannot fail.
    let bytes = w
        .serialize(line)
        .ok()
        .and_then(|()| w.into_inner().ok())
        .unwrap_or_default();
    String::from_utf8_lossy(&bytes).trim_end().to_string()
}

/// Parse runs.csv (header, then one record per run, read with the `csv` crate; blank lines
/// are skipped); a record of another shape is an error naming its line.
pub fn parse_csv(text: &str) -> Result<Vec<Run>, RunsCsvError> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut out = Vec::new();
    for (k, record) in reader.records().enumerate() {
        let f = record.map_err(|e| RunsCsvError::Csv {
            line: e.position().map_or(k + 1, |p| p.line() as usize),
            message: e.to_string(),
        })?;
        if k == 0 {
            let header = f.iter().collect::<Vec<_>>().join(",");
            if header != HEADER {
                return Err(RunsCsvError::Header(header));
            }
            continue;
        }
        let line = f.position().map_or(k + 1, |p| p.line() as usize);
        if f.len() != 12 {
            return Err(RunsCsvError::Fields {
                line,
                fields: f.len(),
            });
        }
        let field = |i: usize| RunsCsvError::Field {
            line,
            field: i + 1,
            text: f[i].to_string(),
        };
        let num = |i: usize| f[i].parse::<f64>().map_err(|_| field(i));
        let int = |i: usize| f[i].parse::<u64>().map_err(|_| field(i));
        out.push(Run {
            label: f[0].to_string(),
            grains: int(1)? as usize,
            seed: int(2)?,
            phi: num(6)?,
            z_star: num(7)?,
            f0: num(8)?,
            steps: int(9)?,
            cpu_s: num(10)?,
            stop: f[11].to_string(),
        });
    }
    Ok(out)
}

/// Mean and r.m.s. deviation (population, as the paper's error bars) of finite values.
pub fn mean_rms(xs: &[f64]) -> (f64, f64) {
    let v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// Per-setting summary.
#[derive(Debug, Clone)]
pub struct Summary {
    /// The setting.
    pub setting: Setting,
    /// Runs that reached equilibrium.
    pub n: usize,
    /// Runs that failed.
    pub failed: usize,
    /// Φ mean, r.m.s.
    pub phi: (f64, f64),
    /// z* mean, r.m.s.
    pub z_star: (f64, f64),
    /// f0 mean, r.m.s.
    pub f0: (f64, f64),
    /// Mean steps.
    pub steps: f64,
    /// Mean CPU seconds.
    pub cpu_s: f64,
}

/// The summary of each setting of `grid` that has runs of `grains` grains.
pub fn summarize(grid: &[Setting], runs: &[Run], grains: usize) -> Vec<Summary> {
    grid.iter()
        .filter_map(|s| {
            let mine: Vec<&Run> = runs
                .iter()
                .filter(|r| r.label == s.label && r.grains == grains)
                .collect();
            let ok: Vec<&Run> = mine
                .iter()
                .copied()
                .filter(|r| r.stop == "equilibrium")
                .collect();
            if mine.is_empty() {
                return None;
            }
            let col = |f: fn(&Run) -> f64| ok.iter().map(|r| f(r)).collect::<Vec<f64>>();
            Some(Summary {
                setting: s.clone(),
                n: ok.len(),
                failed: mine.len() - ok.len(),
                phi: mean_rms(&col(|r| r.phi)),
                z_star: mean_rms(&col(|r| r.z_star)),
                f0: mean_rms(&col(|r| r.f0)),
                steps: mean_rms(&col(|r| r.steps as f64)).0,
                cpu_s: mean_rms(&col(|r| r.cpu_s)).0,
            })
        })
        .collect()
}

/// The Markdown table of the summaries.
pub fn table(sums: &[Summary], grains: usize) -> String {
    let mut t = format!(
        "Protocol D at N = {grains}, P = 10 kPa, μ = 0.3; mean ± r.m.s. over the seeds that \
         reached equilibrium (n). Paper 2005: Φ = 0.606 ± 0.002, z* = 4.62 ± 0.01, \
         f0 = 10.4 ± 0.9 %; PRE 76, 061302 (2007): Φ ≃ 0.593, z* ≃ 4.5.\n\n\
         | sweep | I_max | ζ | gas | n | Φ | z* | f0 (%) | steps | CPU-s |\n\
         |---|---|---|---|---|---|---|---|---|---|\n"
    );
    for s in sums {
        let st = &s.setting;
        let failed = if s.failed > 0 {
            format!(" ({} failed)", s.failed)
        } else {
            String::new()
        };
        t.push_str(&format!(
            "| {} | {:.0e} | {} | {} | {}{} | {:.4} ± {:.4} | {:.3} ± {:.3} | {:.1} ± {:.1} | {:.3e} | {:.0} |\n",
            st.group,
            st.cap,
            st.zeta,
            gas_name(st.gas),
            s.n,
            failed,
            s.phi.0,
            s.phi.1,
            s.z_star.0,
            s.z_star.1,
            100.0 * s.f0.0,
            100.0 * s.f0.1,
            s.steps,
            s.cpu_s
        ));
    }
    t
}

/// Write `table.md` and `protocol-d.svg` of the runs of `grains` grains into `out`; returns
/// the table.
pub fn write(out: &Path, grid: &[Setting], runs: &[Run], grains: usize) -> Result<String> {
    let sums = summarize(grid, runs, grains);
    let t = table(&sums, grains);
    granpack_io::write_atomic(&out.join("table.md"), t.as_bytes())?;
    granpack_io::write_atomic(
        &out.join("protocol-d.svg"),
        figure(&sums, grains)?.as_bytes(),
    )?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_labels_are_unique_and_vary_one_factor_around_the_default() {
        let g = grid();
        let mut labels: Vec<&str> = g.iter().map(|s| s.label.as_str()).collect();
        labels.sort();
        labels.dedup();
        assert_eq!(labels.len(), g.len());
        for s in g.iter().filter(|s| s.group != "corner") {
            let differs = [
                s.cap != CAP0,
                s.zeta != ZETA0,
                s.gas != GasVelocities::AtRest,
            ];
            assert!(differs.iter().filter(|d| **d).count() <= 1, "{}", s.label);
        }
    }

    #[test]
    fn csv_lines_read_back() {
        let s = setting("gas", 1e-3, 0.98, THERMAL);
        let r = Run {
            label: s.label.clone(),
            grains: 1000,
            seed: 2,
            phi: 0.5908,
            z_star: 4.605,
            f0: 0.114,
            steps: 296250,
            cpu_s: 19.9,
            stop: "equilibrium".into(),
        };
        let text = format!("{HEADER}\n{}\n", csv_line(&r, &s));
        assert_eq!(parse_csv(&text).unwrap(), vec![r.clone()]);
        // The committed file's format, byte for byte, and a stop reason that needs quoting.
        assert_eq!(
            csv_line(&r, &s),
            "cap1e-3_zeta0.98_thermal1,1000,2,1e-3,0.98,thermal(p_ratio=1),0.590800,4.60500,0.11400,296250,19.90,equilibrium"
        );
        let odd = Run {
            stop: "budget, \"2e7\" steps".into(),
            ..r.clone()
        };
        let text = format!("{HEADER}\n{}\n\n{}\n", csv_line(&r, &s), csv_line(&odd, &s));
        assert_eq!(parse_csv(&text).unwrap(), vec![r.clone(), odd]);
        assert!(matches!(parse_csv("a,b\n"), Err(RunsCsvError::Header(_))));
        let short = format!("{HEADER}\nx,1,2\n");
        assert!(matches!(
            parse_csv(&short),
            Err(RunsCsvError::Fields { line: 2, fields: 3 })
        ));
        let bad = format!(
            "{HEADER}\n{}\n",
            csv_line(&r, &s).replace("0.590800", "zero")
        );
        assert!(matches!(
            parse_csv(&bad),
            Err(RunsCsvError::Field {
                line: 2,
                field: 7,
                ..
            })
        ));
    }

    fn run(label: &str, seed: u64, phi: f64, stop: &str) -> Run {
        Run {
            label: label.into(),
            grains: 1000,
            seed,
            phi,
            z_star: 4.5 + phi,
            f0: 0.1,
            steps: 1000 * seed,
            cpu_s: 10.0,
            stop: stop.into(),
        }
    }

    #[test]
    fn summaries_average_the_equilibrated_runs_and_count_the_failed() {
        let g = grid();
        let a = &g[0].label;
        let runs = vec![
            run(a, 1, 0.60, "equilibrium"),
            run(a, 2, 0.62, "equilibrium"),
            run(a, 3, 0.99, "NotConverged"),
            // Another size of the same setting is left out.
            Run {
                grains: 8000,
                ..run(a, 1, 0.5, "equilibrium")
            },
        ];
        let s = summarize(&g, &runs, 1000);
        // Only the setting with runs has a summary.
        assert_eq!(s.len(), 1);
        assert_eq!((s[0].n, s[0].failed), (2, 1));
        assert!((s[0].phi.0 - 0.61).abs() < 1e-12);
        assert!((s[0].phi.1 - 0.01).abs() < 1e-12, "population r.m.s.");
        assert_eq!(s[0].steps, 1500.0);
        let t = table(&s, 1000);
        assert!(t.contains("| 2 (1 failed) | 0.6100 ± 0.0100 |"), "{t}");
        assert_eq!(mean_rms(&[f64::NAN, 1.0, 3.0]), (2.0, 1.0));
        assert!(mean_rms(&[]).0.is_nan());
    }
}
