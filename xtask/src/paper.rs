//! `cargo xtask paper-figures`: run protocols A–D through the paper's pressure cycle and write
//! Table 1, Figures 1–3, the per-state records and REPORT.md.

use anyhow::{Context, Result, bail};
use clap::{Parser, ValueEnum};
use granpack_protocol::{AssemblyParams, CycleParams, EnsembleParams, JobProgress, Protocol};
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Mutex;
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
#[command(name = "cargo xtask paper-figures")]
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
    /// Output directory.
    #[arg(long, default_value = "paper-figures")]
    pub out: PathBuf,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Seed of sample 0 (sample k uses seed + k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Do not simulate: rewrite the tables, figures and report from a previous run's
    /// `records.json` (its `run.json`, when beside it, supplies the run's parameters).
    #[arg(long, value_name = "RECORDS_JSON")]
    pub from_records: Option<PathBuf>,
}

/// What the report states about the run (also written as `run.json`).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RunInfo {
    /// Preset name.
    pub preset: String,
    /// Grains per sample.
    pub grains: usize,
    /// Samples per protocol.
    pub samples: usize,
    /// Worker threads.
    pub threads: usize,
    /// Cores of the machine.
    pub cores: usize,
    /// Seed of sample 0.
    pub seed: u64,
    /// Wall time of the ensemble (s).
    pub wall_seconds: f64,
    /// Command line.
    pub command: String,
    /// Cycle parameters of the run (absent from the `run.json` of older runs).
    #[serde(default)]
    pub cycle: Option<CycleParams>,
}

/// Throttled progress lines per job: a new stage at most once a second, else every 5 s.
struct Ticker {
    start: Instant,
    last: Mutex<HashMap<String, (String, f64)>>,
}

impl Ticker {
    fn tick(&self, jp: &JobProgress) {
        let now = self.start.elapsed().as_secs_f64();
        let p = jp.progress;
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        let entry = last
            .entry(jp.job.to_string())
            .or_insert_with(|| (String::new(), -1e9));
        // New stage: at most one line a second per job; same stage: one line every 5 s.
        let interval = if entry.0 == p.stage { 5.0 } else { 1.0 };
        if now - entry.1 < interval {
            return;
        }
        *entry = (p.stage.to_string(), now);
        drop(last);
        eprintln!(
            "[{now:7.1}s] {:4} {} | P = {:.3e} Pa (target {:.2e}) | phi = {:.4} | steps = {}",
            jp.job, p.stage, p.pressure, p.target, p.packing_fraction, p.steps
        );
    }
}

/// Entry point; `args[0]` is the task name.
pub fn main(args: &[String]) -> Result<()> {
    let args = Args::try_parse_from(args).unwrap_or_else(|e| e.exit());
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
        protocols: vec![Protocol::A, Protocol::B, Protocol::C, Protocol::D],
        samples,
        seed: args.seed,
        assembly: AssemblyParams {
            grains,
            seed: args.seed,
            ..AssemblyParams::default()
        },
        cycle: Some(CycleParams::default()),
    };
    eprintln!(
        "paper-figures: preset {preset}, N = {grains}, {samples} sample(s) x protocols A B C D, {threads} thread(s) on {cores} core(s), seed {}, out {}",
        args.seed,
        args.out.display()
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("building the thread pool")?;
    let ticker = Ticker {
        start: Instant::now(),
        last: Mutex::new(HashMap::new()),
    };
    let start = Instant::now();
    let results = pool.install(|| granpack_protocol::run_ensemble(&params, &|jp| ticker.tick(jp)));
    let wall_seconds = start.elapsed().as_secs_f64();
    let results = match results {
        Ok(r) => r,
        Err(e) => {
            bail!("paper-figures: failed after {wall_seconds:.0} s: {e} (no output files written)")
        }
    };
    eprintln!(
        "paper-figures: ensemble done in {wall_seconds:.1} s; writing {}",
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
        command: std::env::args().collect::<Vec<_>>().join(" "),
        cycle: params.cycle.clone(),
    };
    let written =
        crate::report::write_all(&args.out, &results, &info, &crate::report::reference_dir())?;
    for w in written {
        println!("wrote {}", w.display());
    }
    Ok(())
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
                cycle: None,
            }
        }
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let written = crate::report::write_all(out, &results, &info, &crate::report::reference_dir())?;
    for w in written {
        println!("wrote {}", w.display());
    }
    Ok(())
}
