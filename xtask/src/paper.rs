//! `cargo xtask paper-figures`: run protocols A–D through the paper's pressure cycle and write
//! Table 1, Figures 1–3, the per-state records and REPORT.md.

use crate::progress::Display;
use anyhow::{Context, Result, bail};
use clap::{Parser, ValueEnum};
use granpack_md::RateCap;
use granpack_protocol::{
    AssemblyParams, CycleParams, EnsembleDir, EnsembleParams, Protocol, ProtocolError,
};
use granpack_report::{RunInfo, RunPiece};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

/// Size presets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Preset {
    /// Small N and few samples: 1069 CPU-s measured, about 10 minutes on 2 unloaded cores;
    /// same qualitative results.
    Quick,
    /// The paper: N = 4000, 5 samples per protocol (estimated 8–10 h on 2 unloaded cores,
    /// see xtask/paper-figures.md).
    Paper,
}

impl Preset {
    /// (grains, samples) of the preset.
    pub fn size(self) -> (usize, usize) {
        match self {
            Preset::Quick => (QUICK_GRAINS, QUICK_SAMPLES),
            Preset::Paper => (4000, 5),
        }
    }
}

/// Grains of the quick preset (chosen by measurement, see xtask/paper-figures.md).
pub const QUICK_GRAINS: usize = 400;
/// Samples per protocol of the quick preset.
pub const QUICK_SAMPLES: usize = 3;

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
    /// (default: the code's default, `fixed`)
    #[arg(long, value_parser = parse_rate_cap)]
    pub rate_cap: Option<RateCap>,
    /// Do not simulate: rewrite the tables, figures and report from a previous run's
    /// `records.json` (its `run.json`, when beside it, supplies the run's parameters).
    #[arg(long, value_name = "RECORDS_JSON")]
    pub from_records: Option<PathBuf>,
}

/// Entry point; `args[0]` is the task name.
pub fn main(args: Args) -> Result<()> {
    let (g0, s0) = args.preset.size();
    let grains = args.grains.unwrap_or(g0);
    let samples = args.samples.unwrap_or(s0);
    if grains < 60 {
        bail!(
            "--grains {grains}: need at least 60 grains for the periodic cell to hold them (200 or more for meaningful results)"
        );
    }
    if samples == 0 {
        bail!("--samples must be at least 1");
    }
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let threads = args.threads.unwrap_or(cores).max(1);
    let preset = match (args.grains, args.samples) {
        (None, None) => format!("{:?}", args.preset).to_lowercase(),
        _ => format!(
            "{} (overridden: N = {grains}, samples = {samples})",
            format!("{:?}", args.preset).to_lowercase()
        ),
    };
    if let Some(records) = &args.from_records {
        return replot(records, &args.out);
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let params = EnsembleParams {
        protocols: args.protocols.clone(),
        samples,
        seed: args.seed,
        assembly: AssemblyParams {
            grains,
            seed: args.seed,
            ..AssemblyParams::default()
        },
        cycle: Some({
            let d = CycleParams::default();
            CycleParams {
                p_max: args.p_max,
                rate_cap: args.rate_cap.unwrap_or(d.rate_cap),
                ..d
            }
        }),
    };
    if let Err(e) = params.cycle.as_ref().map_or(Ok(()), |c| c.validate()) {
        eprintln!("paper-figures: --p-max / --rate-cap: {e}");
        std::process::exit(2);
    }
    let protocols: Vec<String> = params.protocols.iter().map(|p| p.to_string()).collect();
    eprintln!(
        "paper-figures: preset {preset}, N = {grains}, {samples} sample(s) x protocols {}, {threads} thread(s) on {cores} core(s), seed {}, out {}",
        protocols.join(" "),
        args.seed,
        args.out.display()
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("building the thread pool")?;
    // SIGINT / SIGTERM: the running jobs checkpoint at their next equilibrium-check poll and the
    // run stops; a second signal ends the process at once (exit status 1).
    let stop = Arc::new(AtomicBool::new(false));
    let which = Arc::new(AtomicUsize::new(0));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&stop))
            .context("installing the signal handlers")?;
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("installing the signal handlers")?;
        signal_hook::flag::register_usize(sig, Arc::clone(&which), sig as usize)
            .context("installing the signal handlers")?;
    }
    let commit = git_commit();
    let display = Display::new(&params, threads);
    let start = Instant::now();
    let dir = EnsembleDir {
        out: &args.out,
        stop: &stop,
    };
    let results = pool.install(|| {
        granpack_protocol::run_ensemble_in(&params, Some(&dir), &|jp| display.event(jp))
    });
    let piece_seconds = start.elapsed().as_secs_f64();
    display.finish();
    let pieces_path = args.out.join("jobs").join("pieces.json");
    let mut pieces: Vec<RunPiece> = if pieces_path.exists() {
        granpack_io::read_json(&pieces_path)
            .with_context(|| format!("reading {}", pieces_path.display()))?
    } else {
        Vec::new()
    };
    let signal = match which.load(Ordering::Relaxed) as i32 {
        signal_hook::consts::SIGINT => Some(("SIGINT", 130)),
        signal_hook::consts::SIGTERM => Some(("SIGTERM", 143)),
        _ => None,
    };
    let results = match results {
        Ok(r) => r,
        Err(e) if e.is_interrupted() => {
            let (name, code) = signal.unwrap_or(("a stop request", 130));
            pieces.push(RunPiece {
                wall_seconds: piece_seconds,
                outcome: name.to_string(),
                threads,
                commit: Some(commit.clone()),
                cpu_seconds: process_cpu(),
                load_average: load_average(),
            });
            granpack_io::write_json(&pieces_path, &pieces)?;
            eprintln!(
                "paper-figures: interrupted by {name} after {piece_seconds:.1} s; {}; the running jobs are checkpointed in {}. Resume with the same command:\n  {}",
                display.summary(),
                args.out.join("jobs").display(),
                resume_command()
            );
            std::process::exit(code);
        }
        Err(e) if matches!(e.root(), ProtocolError::OtherRun { .. }) => {
            eprintln!("paper-figures: {e}");
            std::process::exit(2);
        }
        Err(e) => {
            bail!(
                "paper-figures: failed after {piece_seconds:.0} s: {e} (finished jobs and states are kept in {}; no report written)",
                args.out.join("jobs").display()
            )
        }
    };
    pieces.push(RunPiece {
        wall_seconds: piece_seconds,
        outcome: "complete".into(),
        threads,
        commit: Some(commit.clone()),
        cpu_seconds: process_cpu(),
        load_average: load_average(),
    });
    granpack_io::write_json(&pieces_path, &pieces)?;
    let wall_seconds = pieces.iter().map(|p| p.wall_seconds).sum();
    eprintln!(
        "paper-figures: ensemble done in {piece_seconds:.1} s ({} piece(s), {wall_seconds:.1} s in all); writing {}",
        pieces.len(),
        args.out.display()
    );
    let info = RunInfo {
        preset,
        grains,
        samples,
        threads,
        cores,
        seed: args.seed,
        wall_seconds,
        command: command_line(),
        commit: Some(commit),
        cycle: params.cycle.clone(),
        pieces,
    };
    let written = granpack_report::write_all(&args.out, &results, &info)?;
    for w in written {
        println!("wrote {}", w.display());
    }
    Ok(())
}

/// `fixed` or `proportional:BAND:FAR` (the values are checked by `CycleParams::validate`).
fn parse_rate_cap(s: &str) -> Result<RateCap, String> {
    let bad = || {
        format!(
            "`{s}`: allowed values are `fixed` and `proportional:BAND:FAR` (two numbers, e.g. proportional:0.1:1e-3)"
        )
    };
    let parts: Vec<&str> = s.split(':').collect();
    match parts.as_slice() {
        ["fixed"] => Ok(RateCap::Fixed),
        ["proportional", band, far] => Ok(RateCap::Proportional {
            band: band.parse().map_err(|_| bad())?,
            far_inertia: far.parse().map_err(|_| bad())?,
        }),
        _ => Err(bad()),
    }
}

/// `git describe --always --dirty` of the source tree, or `unknown`.
fn git_commit() -> String {
    std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// CPU seconds (user + system) of this process so far.
fn process_cpu() -> Option<f64> {
    granpack_core::cpu::process_cpu_seconds()
}

/// 1-minute load average of the machine.
fn load_average() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

fn command_line() -> String {
    std::env::args().collect::<Vec<_>>().join(" ")
}

/// The command to type to resume: `cargo xtask` and this invocation's arguments.
fn resume_command() -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!("cargo xtask {}", args.join(" "))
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

    #[test]
    fn rate_cap_values_parse_and_bad_ones_name_the_allowed_values() {
        assert_eq!(parse_rate_cap("fixed"), Ok(RateCap::Fixed));
        assert_eq!(
            parse_rate_cap("proportional:0.1:1e-3"),
            Ok(RateCap::Proportional {
                band: 0.1,
                far_inertia: 1e-3
            })
        );
        for bad in [
            "",
            "prop",
            "proportional:0.1",
            "proportional:x:1e-3",
            "fixed:1",
        ] {
            let e = parse_rate_cap(bad).unwrap_err();
            assert!(
                e.contains("allowed values are `fixed` and `proportional:BAND:FAR`"),
                "{e}"
            );
        }
    }
}
