//! `cargo xtask paper-figures`: run protocols A–D through the paper's pressure cycle and write
//! Table 1, Figures 1–3, the per-state records and REPORT.md.

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use granpack_md::RateCap;
use granpack_protocol::Protocol;
use granpack_report::RunInfo;
use granpack_scene::driver::{self, Outcome, Progress, RunOptions, Stop};
use granpack_scene::{Overrides, Scene};
use std::path::PathBuf;

/// Size presets (`granpack_scene::Preset`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// Small N and few samples: 1069 CPU-s measured, about 10 minutes on 2 unloaded cores;
    /// same qualitative results.
    Quick,
    /// The paper: N = 4000, 5 samples per protocol (estimated 8–10 h on 2 unloaded cores,
    /// see xtask/paper-figures.md).
    Paper,
}

impl From<Preset> for granpack_scene::Preset {
    fn from(p: Preset) -> Self {
        match p {
            Preset::Quick => granpack_scene::Preset::Quick,
            Preset::Paper => granpack_scene::Preset::Paper,
        }
    }
}

/// Reproduce the paper's Table 1 and Figures 1–3.
#[derive(Debug, Parser)]

pub struct Args {
    /// Size preset (overridden field by field by --grains and --samples).
    #[arg(long, value_enum, default_value_t = Preset::Quick)]
    pub preset: Preset,
    /// Number of grains N per sample.
    #[arg(long)]
    pub grains: Option<usize>,
    /// Samples per protocol.
    #[arg(long)]
    pub samples: Option<usize>,
    /// Output directory. The jobs keep their checkpoints in OUT/jobs/: rerunning the same
    /// command reuses finished jobs and resumes unfinished ones bit-exactly; a run with other
    /// parameters in the same OUT is refused (exit status 2).
    #[arg(long, default_value = "paper-figures")]
    pub out: PathBuf,
    /// Protocols to run, comma-separated (default: all four; C needs A's assembly, which it
    /// makes without recording A when A is not asked for).
    #[arg(long, value_delimiter = ',', default_value = "A,B,C,D")]
    pub protocols: Vec<Protocol>,
    /// Highest pressure of the cycle (Pa; default: the paper's 1e8, 17 states). A smaller value
    /// gives a shorter cycle (1e5: 5 states), for quick looks and tests.
    #[arg(long, default_value_t = 1e8)]
    pub p_max: f64,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seed of sample 0 (sample k uses seed + k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Rate control of the cycle's stages (`CycleParams::rate_cap`): `fixed` (the branch's
    /// inertia cap at all times) or `proportional:BAND:FAR` (the cap raised in proportion to
    /// the relative stress error beyond BAND, at most to the inertia number FAR).
    /// (default: the code's default, `proportional:0.1:1e-4`)
    #[arg(long, value_parser = granpack_scene::parse_rate_cap)]
    pub rate_cap: Option<RateCap>,
    /// Do not simulate: rewrite the tables, figures and report from a previous run's
    /// `records.json` (its `run.json`, when beside it, supplies the run's parameters).
    #[arg(long, value_name = "RECORDS_JSON")]
    pub from_records: Option<PathBuf>,
}

impl Args {
    /// The scene of these flags: the preset's, with every flag on top (the same
    /// `EnsembleParams`, hence the same job manifests, as before the scene existed).
    pub fn scene(&self) -> Result<Scene, granpack_core::ParamError> {
        Scene::preset(self.preset.into()).with(&Overrides {
            out: Some(self.out.clone()),
            threads: self.threads,
            samples: self.samples,
            grains: self.grains,
            seed: Some(self.seed),
            protocols: Some(self.protocols.clone()),
            p_max: Some(self.p_max),
            rate_cap: self.rate_cap,
        })
    }
}

/// Entry point: flags → a scene → `granpack_scene::driver::run`.
pub fn main(args: Args) -> Result<()> {
    if let Some(records) = &args.from_records {
        return replot(records, &args.out);
    }
    let scene = match args.scene() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("paper-figures: {e}");
            std::process::exit(2);
        }
    };
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let resume = format!(
        "cargo xtask {}",
        std::env::args().skip(1).collect::<Vec<_>>().join(" ")
    );
    let opts = RunOptions {
        name: "paper-figures",
        command: &command,
        resume: &resume,
        stop: Stop::Signals,
        progress: Progress::Display,
    };
    match driver::run(&scene, &opts) {
        Ok(Outcome::Complete { written, .. }) => {
            for w in written {
                println!("wrote {}", w.display());
            }
            Ok(())
        }
        Ok(o @ Outcome::Interrupted { .. }) => std::process::exit(o.exit_code().into()),
        Err(e) => {
            eprintln!("paper-figures: {e}");
            std::process::exit(e.exit_code().into());
        }
    }
}

fn replot(records: &std::path::Path, out: &std::path::Path) -> Result<()> {
    let results: Vec<granpack_protocol::SampleResult> = granpack_io::read_json(records)
        .with_context(|| format!("reading {}", records.display()))?;
    let run_json = records.with_file_name("run.json");
    let info: RunInfo = match granpack_io::read_json(&run_json) {
        Ok(i) => i,
        Err(e) => {
            eprintln!(
                "note: {} unreadable ({e}); the report's run parameters are reconstructed from the records",
                run_json.display()
            );
            let mut samples: Vec<usize> = results.iter().map(|r| r.sample).collect();
            samples.sort_unstable();
            samples.dedup();
            RunInfo {
                preset: "unknown (replotted)".into(),
                grains: results.first().map(|r| r.assembly.grains).unwrap_or(0),
                samples: samples.len(),
                threads: 0,
                cores: std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1),
                seed: results.iter().map(|r| r.seed).min().unwrap_or(0),
                wall_seconds: f64::NAN,
                command: "unknown".into(),
                commit: None,
                cycle: None,
                pieces: Vec::new(),
            }
        }
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let written = granpack_report::write_all(out, &results, &info)?;
    for w in written {
        println!("wrote {}", w.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use granpack_protocol::{AssemblyParams, CycleParams, EnsembleParams};

    /// The parameters the flags gave before the scene existed, written out as the old code
    /// built them: a job directory made by that code has these manifests.
    fn old_params(a: &Args) -> EnsembleParams {
        let (g0, s0) = match a.preset {
            Preset::Quick => (400, 3),
            Preset::Paper => (4000, 5),
        };
        EnsembleParams {
            protocols: a.protocols.clone(),
            samples: a.samples.unwrap_or(s0),
            seed: a.seed,
            assembly: AssemblyParams {
                grains: a.grains.unwrap_or(g0),
                seed: a.seed,
                ..AssemblyParams::default()
            },
            cycle: Some({
                let d = CycleParams::default();
                CycleParams {
                    p_max: a.p_max,
                    rate_cap: a.rate_cap.unwrap_or(d.rate_cap),
                    ..d
                }
            }),
        }
    }

    /// Flags → scene → `EnsembleParams` is the old construction, field for field, so that the
    /// published-size run's job directories (made by the old code) still resume.
    #[test]
    fn the_scene_of_the_flags_has_the_old_parameters() {
        for argv in [
            vec!["paper-figures"],
            vec!["paper-figures", "--preset", "paper", "--threads", "2"],
            vec![
                "paper-figures",
                "--grains",
                "60",
                "--samples",
                "1",
                "--protocols",
                "A,D",
                "--p-max",
                "31622.776601683792",
                "--seed",
                "5",
                "--rate-cap",
                "fixed",
            ],
            vec![
                "paper-figures",
                "--rate-cap",
                "proportional:0.2:1e-3",
                "--protocols",
                "C",
            ],
        ] {
            let a = Args::try_parse_from(argv.clone()).unwrap();
            let s = a.scene().unwrap();
            assert_eq!(s.ensemble_params(), old_params(&a), "{argv:?}");
        }
    }
}
