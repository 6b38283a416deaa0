//! `cargo xtask cost-table`: where the CPU time of one sample goes, stage by stage. The runs are
//! `granpack_studies::cost`'s, the report `granpack_report::costs::sample`'s. Writes `cost.md`
//! and `cost.json` in `--out` and prints the report.

use anyhow::Result;
use clap::Parser;
use granpack_studies::cost::{Plan, Variant, run};
use std::path::PathBuf;

/// Stage-by-stage cost of one sample per protocol (defaults: `granpack_studies::cost::Plan`).
#[derive(Debug, Parser)]
pub struct Args {
    /// Grains N per sample [default: 1000].
    #[arg(long)]
    pub grains: Option<usize>,
    /// Seed of the sample [default: 1].
    #[arg(long)]
    pub seed: Option<u64>,
    /// Protocols (comma-separated, of A, B, C, D; C runs in A's job from A's state)
    /// [default: A,B,C,D].
    #[arg(long, value_delimiter = ',')]
    pub protocols: Option<Vec<String>>,
    /// Highest pressure of the cycle (Pa) [default: 1e8].
    #[arg(long)]
    pub p_max: Option<f64>,
    /// Rate-control variants of the cycle, comma-separated: `fixed` (the default) or
    /// `prop:BAND:FAR` (`RateCap::Proportional` with that band and far inertia).
    #[arg(long, value_delimiter = ',')]
    pub variants: Option<Vec<String>>,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "cost-table")]
    pub out: PathBuf,
}

impl Args {
    /// The study's plan: the flags given (validated), the library's defaults for the others.
    pub fn plan(&self) -> Result<Plan> {
        let d = Plan::default();
        Ok(Plan {
            grains: self.grains.unwrap_or(d.grains),
            seed: self.seed.unwrap_or(d.seed),
            protocols: match &self.protocols {
                Some(p) => p.iter().map(|p| p.parse()).collect::<Result<_, _>>()?,
                None => d.protocols,
            },
            p_max: self.p_max.unwrap_or(d.p_max),
            variants: match &self.variants {
                Some(v) => v
                    .iter()
                    .map(|v| v.parse::<Variant>())
                    .collect::<Result<_, _>>()?,
                None => d.variants,
            },
            threads: self.threads,
        })
    }
}

/// Entry point.
pub fn main(args: Args) -> Result<()> {
    let (jobs, info) = run(&args.plan()?, &|m| eprintln!("{m}"))?;
    let md = granpack_report::costs::sample::report(&info.header(), &jobs);
    std::fs::create_dir_all(&args.out)?;
    granpack_io::write_atomic(&args.out.join("cost.md"), md.as_bytes())?;
    granpack_io::write_atomic(
        &args.out.join("cost.json"),
        serde_json::to_string_pretty(&jobs)?.as_bytes(),
    )?;
    print!("{md}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_are_parsed_into_the_plan_and_bad_ones_refused() {
        let a = Args::try_parse_from(["cost-table"]).unwrap();
        assert_eq!(a.plan().unwrap(), Plan::default());
        let a = Args::try_parse_from([
            "cost-table",
            "--protocols",
            "A,C",
            "--variants",
            "prop:0.1:1e-3",
        ])
        .unwrap();
        let p = a.plan().unwrap();
        assert_eq!(p.protocols.len(), 2);
        assert_eq!(p.variants[0].label, "prop:0.1:1e-3");
        let a = Args::try_parse_from(["cost-table", "--protocols", "E"]).unwrap();
        assert!(a.plan().unwrap_err().to_string().contains("protocol"));
        let a = Args::try_parse_from(["cost-table", "--variants", "adaptive"]).unwrap();
        assert!(a.plan().is_err());
    }
}
