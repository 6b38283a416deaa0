//! `cargo xtask stage-costs`: where the time of an ensemble run went, from the stage logs its
//! jobs keep (`OUT/jobs/*/stages.json`, `cycle.json`); works on a finished or an unfinished run
//! and only reads the jobs directory. The table is `granpack_report::costs::ensemble_md`.

use anyhow::{Result, bail};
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
    let Some(md) = granpack_report::costs::ensemble_md(&args.jobs)? else {
        bail!("{}: no job with a stages.json", args.jobs.display());
    };
    match &args.out {
        Some(p) => {
            granpack_io::write_atomic(p, md.as_bytes())?;
            println!("wrote {}", p.display());
        }
        None => print!("{md}"),
    }
    Ok(())
}
