//! `cargo xtask stability`: maps of where each method breaks (`docs/physics.md` §9), each as an
//! SVG chart plus a table of the boundary found, written to `stability/` (or `--out`) with
//! `STABILITY.md` and the raw results `stability.json`. The runs are
//! `granpack_studies::stability`, the report `granpack_report::stability`.

use anyhow::{Context, Result};
use clap::Parser;
use granpack_studies::stability::{self, StabilityPlan};
use std::path::PathBuf;

/// Stability maps: where each method breaks, with the guards that refuse it.
#[derive(Debug, Parser)]
pub struct Args {
    /// Output directory (charts, STABILITY.md, stability.json).
    #[arg(long, default_value = "stability")]
    pub out: PathBuf,
    /// Grains of the event-driven growth runs.
    #[arg(long, default_value_t = StabilityPlan::default().ed_grains)]
    pub ed_grains: usize,
    /// FCC unit cells per side of the moduli networks (4 cells³ grains).
    #[arg(long, default_value_t = StabilityPlan::default().fcc_cells)]
    pub fcc_cells: usize,
    /// Seed of the random states.
    #[arg(long, default_value_t = StabilityPlan::default().seed)]
    pub seed: u64,
    /// Run nothing: rewrite STABILITY.md and the charts in `--out` from the `stability.json`
    /// of this directory (the raw results of an earlier run).
    #[arg(long)]
    pub from_results: Option<PathBuf>,
}

/// `cargo xtask stability [--out DIR] [--from-results DIR]`.
pub fn main(args: Args) -> Result<()> {
    let plan = StabilityPlan {
        ed_grains: args.ed_grains,
        fcc_cells: args.fcc_cells,
        seed: args.seed,
        ..StabilityPlan::default()
    };
    // Refused before anything is written.
    if args.from_results.is_none() {
        plan.validate()?;
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {:?}", args.out))?;
    let results = match &args.from_results {
        Some(dir) => granpack_report::stability::read(dir)?,
        None => {
            let command: Vec<String> = std::env::args().skip(1).collect();
            let r = stability::run(&plan, &command.join(" "), &mut |map, s| {
                eprintln!("{map} map: {s:.1} s")
            })?;
            granpack_io::write_json(&args.out.join(granpack_report::stability::RESULTS_FILE), &r)?;
            r
        }
    };
    granpack_report::stability::write(&results, &args.out)?;
    eprintln!("stability: written to {:?}", args.out);
    Ok(())
}
