//! `cargo xtask speed-accuracy`: cost against error for each numerical knob (`docs/physics.md`
//! §9), written to `speed-accuracy/` (or `--out`): one SVG chart per knob, `points.csv`,
//! `results.json` (the raw measurements) and `SPEED-ACCURACY.md`. The scenes and runs are
//! `granpack_studies::speed_accuracy`'s, the analysis and the report
//! `granpack_report::speed_accuracy`'s. `--from-results` redraws the charts and the report from
//! a previous `results.json` without simulating.

use anyhow::{Context, Result};
use clap::Parser;
use granpack_report::speed_accuracy::{Raw, write_report};
use granpack_studies::speed_accuracy::{DEFAULT_GRAINS, Plan, Sweeps, run as simulate};
use std::path::PathBuf;

/// The sweeps of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlanChoice {
    /// Every knob.
    Full,
    /// The cycle's rate control only.
    Rate,
}

/// Cost against error for each numerical knob (defaults: `granpack_studies::speed_accuracy::Plan`).
#[derive(Debug, Parser)]
pub struct Args {
    /// Output directory.
    #[arg(long, default_value = "speed-accuracy")]
    pub out: PathBuf,
    /// Grains N of the base state of the knob sweeps (the N sweep defaults to N/2, N, 2N).
    #[arg(long, default_value_t = DEFAULT_GRAINS)]
    pub grains: usize,
    /// Sizes of the N sweep (comma-separated); default N/2, N, 2N.
    #[arg(long, value_delimiter = ',')]
    pub sizes: Option<Vec<usize>>,
    /// Seeds per size in the N sweep (and for the accuracy targets) [default: 3].
    #[arg(long)]
    pub seeds: Option<u64>,
    /// First seed (the base state uses it) [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Highest pressure of the cycle segment (Pa) [default: 1e6].
    #[arg(long)]
    pub p_top: Option<f64>,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Step budget per equilibrium stage [default: 5000000].
    #[arg(long)]
    pub max_steps: Option<u64>,
    /// Tiny configuration (N ≤ 40, two values per knob, segment to 100 kPa): exercises every
    /// code path in seconds; the numbers mean little.
    #[arg(long)]
    pub quick: bool,
    /// Which sweeps: `full` (every knob) or `rate` (the cycle's rate control, with only the
    /// default value of the other knobs). Ignored with `--quick`.
    #[arg(long, value_enum, default_value_t = PlanChoice::Full)]
    pub plan: PlanChoice,
    /// Do not simulate: redraw the charts and rewrite the report from this `results.json`.
    #[arg(long, value_name = "RESULTS_JSON")]
    pub from_results: Option<PathBuf>,
}

impl Args {
    /// The study's plan: the flags given, the library's defaults for the others.
    pub fn plan(&self) -> Plan {
        let d = Plan::default();
        Plan {
            grains: self.grains,
            sizes: self.sizes.clone(),
            seeds: self.seeds.unwrap_or(d.seeds),
            seed: self.seed.unwrap_or(d.seed),
            p_top: self.p_top.unwrap_or(d.p_top),
            threads: self.threads,
            max_steps: self.max_steps.unwrap_or(d.max_steps),
            sweeps: match (self.quick, self.plan) {
                (true, _) => Sweeps::Quick,
                (false, PlanChoice::Full) => Sweeps::Full,
                (false, PlanChoice::Rate) => Sweeps::Rate,
            },
        }
    }
}

/// `cargo xtask speed-accuracy [--out DIR] [--grains N] [--quick] ...`.
pub fn main(args: Args) -> Result<()> {
    let plan = args.plan();
    if args.from_results.is_none() {
        plan.validate()?;
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {:?}", args.out))?;
    let command = std::env::args().skip(1).collect::<Vec<_>>().join(" ");
    let raw = match &args.from_results {
        Some(path) => {
            granpack_io::read_json::<Raw>(path).with_context(|| format!("reading {path:?}"))?
        }
        None => {
            let raw = simulate(&plan, &command, &|m| eprintln!("{m}"))?;
            granpack_io::write_json(&args.out.join("results.json"), &raw)?;
            raw
        }
    };
    let redrawn = args.from_results.is_some().then_some(command.as_str());
    write_report(&args.out, &raw, redrawn)?;
    eprintln!(
        "speed-accuracy: {} written to {:?}",
        if args.from_results.is_some() {
            "charts and report (from results)"
        } else {
            "results, charts and report"
        },
        args.out
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_not_given_take_the_plan_defaults() {
        let a = Args::try_parse_from(["speed-accuracy"]).unwrap();
        assert_eq!(a.plan(), Plan::default());
        let a = Args::try_parse_from(["speed-accuracy", "--plan", "rate", "--seeds", "4"]).unwrap();
        let p = a.plan();
        assert_eq!((p.sweeps, p.seeds), (Sweeps::Rate, 4));
        let a = Args::try_parse_from(["speed-accuracy", "--quick", "--plan", "rate"]).unwrap();
        assert_eq!(a.plan().sweeps, Sweeps::Quick);
    }
}
