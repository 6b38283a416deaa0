//! `cargo xtask stage-costs`: where the time of an ensemble run went, from the stage logs its
//! jobs keep (`OUT/jobs/*/stages.json`, `cycle.json`); works on a finished or an unfinished run.

use anyhow::{Context, Result};
use clap::Parser;
use std::path::PathBuf;

/// Per-stage costs of an ensemble run, read from its job directories.
#[derive(Debug, Parser)]
pub struct Args {
    /// The run's jobs directory (`OUT/jobs` of `paper-figures --out OUT`).
    #[arg(long, default_value = "docs/paper-run/jobs")]
    pub jobs: PathBuf,
    /// Write the table to this file instead of printing it.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Entry point.
pub fn main(args: Args) -> Result<()> {
    let costs = granpack_report::costs::ensemble_costs(&args.jobs)?;
    // N and the number of cycle states come from a job's manifest.
    let first = costs
        .first()
        .with_context(|| format!("{}: no job with a stages.json", args.jobs.display()))?;
    #[derive(serde::Deserialize)]
    struct Manifest {
        assembly: granpack_protocol::AssemblyParams,
        cycle: Option<granpack_protocol::CycleParams>,
    }
    let path = args.jobs.join(&first.job).join("job.json");
    let manifest: Manifest =
        granpack_io::read_json(&path).with_context(|| format!("reading {}", path.display()))?;
    let grains = manifest.assembly.grains;
    let states = manifest.cycle.map_or(1, |c| c.schedule().len());
    let md = format!(
        "Stage costs of {} (N = {grains}; {} jobs logged)\n\n{}",
        args.jobs.display(),
        costs.len(),
        granpack_report::costs::costs_md(&costs, grains, states)
    );
    match &args.out {
        Some(p) => {
            granpack_io::write_atomic(p, md.as_bytes())?;
            println!("wrote {}", p.display());
        }
        None => print!("{md}"),
    }
    Ok(())
}
