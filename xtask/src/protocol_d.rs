//! `cargo xtask protocol-d`: what moves protocol D's packing fraction and coordination. Writes
//! `runs.csv` (one line per run, appended as runs finish; an interrupted sweep resumes),
//! `table.md` (mean ± r.m.s. per setting) and `protocol-d.svg` under `--out`; the discussion is
//! `docs/protocol-d.md`. The runs are `granpack_studies::protocol_d`, the table and figure
//! `granpack_report::protocol_d`.

use anyhow::{Context, Result};
use clap::Parser;
use granpack_studies::protocol_d::{self, ProtocolDError, ProtocolDPlan, grid};
use std::path::{Path, PathBuf};

/// Sweep protocol D's assembly settings.
#[derive(Debug, Parser)]
pub struct Args {
    /// Grains N per run.
    #[arg(long, default_value_t = 1000)]
    pub grains: usize,
    /// Seeds per setting (seeds `seed`, `seed + 1`, ...).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// First seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory (runs.csv, table.md, protocol-d.svg).
    #[arg(long, default_value = "docs/protocol-d")]
    pub out: PathBuf,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Run only the settings with these labels (comma-separated; see --list).
    #[arg(long, value_delimiter = ',')]
    pub only: Vec<String>,
    /// Seeds for the settings with I_max = 10⁻⁴ (about ten times the cost of the others);
    /// default: --seeds.
    #[arg(long)]
    pub slow_seeds: Option<u64>,
    /// Print the grid and exit.
    #[arg(long)]
    pub list: bool,
    /// Do not simulate: rewrite table.md and the figure from runs.csv.
    #[arg(long)]
    pub report_only: bool,
}

fn report(out: &Path, runs: &[protocol_d::Run], grains: usize) -> Result<()> {
    let t = granpack_report::protocol_d::write(out, &grid(), runs, grains)?;
    print!("{t}");
    println!("wrote {}", out.display());
    Ok(())
}

/// Entry point.
pub fn main(args: Args) -> Result<()> {
    let plan = ProtocolDPlan {
        grains: args.grains,
        seeds: args.seeds,
        seed: args.seed,
        threads: args.threads,
        only: args.only.clone(),
        slow_seeds: args.slow_seeds,
    };
    let settings = match plan.settings() {
        Ok(s) => s,
        Err(e @ (ProtocolDError::Plan { .. } | ProtocolDError::UnknownSetting(_))) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
        Err(e) => return Err(e.into()),
    };
    if args.list {
        for s in &settings {
            println!("{:8} {}", s.group, s.label);
        }
        return Ok(());
    }
    std::fs::create_dir_all(&args.out).with_context(|| args.out.display().to_string())?;
    let csv = args.out.join("runs.csv");
    let done = protocol_d::read_runs(&csv)?;
    if args.report_only {
        return report(&args.out, &done, args.grains);
    }
    let jobs = plan.jobs(&settings, &done);
    println!(
        "protocol-d: {} runs to do ({} already in {}), N = {}, {} threads",
        jobs.len(),
        done.len(),
        csv.display(),
        args.grains,
        args.threads.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
    );
    let runs = protocol_d::run(&plan, &jobs, &csv, &|r| {
        println!(
            "{} seed {}: Φ = {:.4}, z* = {:.3}, f0 = {:.1} %, {} steps, {:.0} CPU-s, {}",
            r.label,
            r.seed,
            r.phi,
            r.z_star,
            100.0 * r.f0,
            r.steps,
            r.cpu_s,
            r.stop
        )
    })?;
    report(&args.out, &runs, args.grains)
}
