//! `cargo xtask speed-accuracy`: cost against error for each numerical knob (`docs/physics.md` §9), with
//! the "model no more than a scene needs" savings measured, written to `speed-accuracy/` (or
//! `--out`): one SVG chart per knob, `points.csv`, `results.json` (the raw measurements) and
//! `SPEED-ACCURACY.md`.
//!
//! The scenes (all seeded, all built from the code's public APIs):
//! - **N sweep**: protocol A assembled to 10 kPa for each N of `--sizes` (default N/2, N, 2N
//!   with N = `--grains`) and `--seeds` seeds: the finite-size spread of Φ, z*, B, G against
//!   the cost of a sample.
//! - **MD knobs** (I_max, c_Δt, tolerances): the base state (N = `--grains`, first seed) goes
//!   through a cycle segment 10 kPa → 1 MPa → 10 kPa in steps of √10 (the cycle's schedule, one
//!   equilibrium per pressure) with each knob value, the others at their defaults; Φ, z*, B, G
//!   at 1 MPa and back at 10 kPa are compared with the tightest value of the sweep. The default
//!   segment is also run from the other seeds' base states: half the seed-to-seed r.m.s. of each
//!   quantity is its accuracy target (an error below it is invisible in an ensemble at that N).
//! - **Rate control of the cycle** ([`RateCap`]): the segment with the cycle's split caps
//!   (10⁻⁴ loading, 10⁻⁵ unloading), the cap fixed or proportional with several bands, judged
//!   against the I_max reference. `--plan rate` runs only this sweep (and the default of every
//!   other knob, so that every section keeps its default point).
//! - **Assembly cap**: protocol A assembled with several `assembly_inertia` at N/2.
//! - **Energy drift**: the base configuration, fixed cell, ζ = 0, μ = 0, random velocities
//!   with kinetic = elastic energy, for each c_Δt.
//! - **Moduli solvers**: direct against CG at several tolerances, with and without geometric
//!   terms, on the 1 MPa state of the default segment and on a 10 kPa state of the largest N.
//! - **Model no more than a scene needs**: (a) μ = 0 reduced model on/off, (b) ED gas against
//!   an MD way to the same gas, (c) adaptive Δt against the fixed Δt of the 100 MPa target.
//!
//! Cost is the CPU time of the thread that ran the job (each MD run is serial inside; jobs run
//! side by side on a rayon pool) and MD steps; wall times are recorded too. `--from-results`
//! redraws the charts and the report from a previous `results.json` without simulating.

mod analysis;
mod plan;

mod report;
mod runs;
mod simulate;

pub use runs::thread_cpu_seconds;

use anyhow::{Context, Result, bail};
use clap::Parser;
use granpack_md::{EquilibriumTolerances, MdParams, RateCap, Simulation};
use granpack_moduli::{Ordering, Solver};
use granpack_protocol::{LOADING_MAX_INERTIA, UNLOADING_MAX_INERTIA};
use rayon::prelude::*;
use runs::{Assembled, Cost, Drift, Quantities, WithWithout};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::time::Instant;

pub use plan::*;
use simulate::*;

/// Cost against error for each numerical knob.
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
    /// Seeds per size in the N sweep (and for the accuracy targets).
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// First seed (the base state uses it).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Highest pressure of the cycle segment (Pa).
    #[arg(long, default_value_t = 1e6)]
    pub p_top: f64,
    /// Worker threads (default: available cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Step budget per equilibrium stage.
    #[arg(long, default_value_t = 5_000_000)]
    pub max_steps: u64,
    /// Tiny configuration (N ≤ 40, two values per knob, segment to 100 kPa): exercises every
    /// code path in seconds; the numbers mean little.
    #[arg(long)]
    pub quick: bool,
    /// Which sweeps: `full` (every knob) or `rate` (the cycle's rate control, with only the
    /// default value of the other knobs; see [`Plan::rate`]). Ignored with `--quick`.
    #[arg(long, value_enum, default_value_t = PlanChoice::Full)]
    pub plan: PlanChoice,
    /// Do not simulate: redraw the charts and rewrite the report from this `results.json`.
    #[arg(long, value_name = "RESULTS_JSON")]
    pub from_results: Option<PathBuf>,
}

/// Tolerances at force tolerance `t`: torque and stress scaled by the same factor from their
/// defaults, kinetic by its square (its default 10⁻⁸ = (10⁻⁴)²: kinetic energy goes as force²).
pub fn tolerances(t: f64) -> EquilibriumTolerances {
    let d = EquilibriumTolerances::default();
    let scale = t / d.force;
    EquilibriumTolerances {
        force: t,
        torque: d.torque * scale,
        stress: d.stress * scale,
        kinetic: d.kinetic * scale * scale,
    }
}

/// One assembled sample.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SampleRow {
    /// N.
    pub grains: usize,
    /// Seed.
    pub seed: u64,
    /// Assembly cap used.
    pub cap: f64,
    /// Quantities of the 10 kPa A state.
    pub q: Quantities,
    /// Cost of the gas.
    pub gas: Cost,
    /// Cost of the μ = 0 stage.
    pub frictionless: Cost,
    /// Cost of the μ = 0.3 stage.
    pub friction_on: Cost,
}

impl SampleRow {
    fn of(a: &Assembled, cap: f64) -> Self {
        Self {
            grains: a.grains,
            seed: a.seed,
            cap,
            q: a.q,
            gas: a.gas,
            frictionless: a.frictionless,
            friction_on: a.friction_on,
        }
    }

    /// Total cost of the sample.
    pub fn total(&self) -> Cost {
        self.gas.plus(self.frictionless).plus(self.friction_on)
    }
}

/// Measured part of a segment run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SegRaw {
    /// Quantities at the top pressure.
    pub top: Quantities,
    /// Quantities back at 10 kPa.
    pub back: Quantities,
    /// MD cost of the segment.
    pub cost: Cost,
}

/// One segment run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SegRow {
    /// Knob settings.
    pub key: SegKey,
    /// Seed of the base state.
    pub seed: u64,
    /// Result or failure message.
    pub result: Result<SegRaw, String>,
}

/// The run's context.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Meta {
    /// Command line.
    pub command: String,
    /// CPU model and date.
    pub machine: String,
    /// Cores.
    pub cores: usize,
    /// Worker threads.
    pub threads: usize,
    /// Base N.
    pub grains: usize,
    /// N of the assembly-cap sweep.
    pub cap_grains: usize,
    /// Sizes of the N sweep.
    pub sizes: Vec<usize>,
    /// Seeds per size.
    pub seeds: u64,
    /// First seed.
    pub seed: u64,
    /// Top pressure of the segment (Pa).
    pub p_top: f64,
    /// Quick mode.
    pub quick: bool,
    /// Wall seconds of the whole run.
    pub wall: f64,
    /// CPU seconds of the whole process.
    pub cpu: f64,
    /// Load average at the start.
    pub load_before: Option<String>,
    /// Load average at the end.
    pub load_after: Option<String>,
    /// Default MD parameters of the code at the time of the run.
    pub md_defaults: MdParams,
    /// Default assembly cap of the code at the time of the run.
    pub assembly_inertia_default: f64,
}

/// Everything measured (`results.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Raw {
    /// Context.
    pub meta: Meta,
    /// Knob values.
    pub plan: Plan,
    /// N-sweep samples (default assembly cap).
    pub samples: Vec<SampleRow>,
    /// Assembly-cap sweep at `meta.cap_grains`, first seed.
    pub caps: Vec<(f64, Result<SampleRow, String>)>,
    /// Segment runs.
    pub segments: Vec<SegRow>,
    /// Drift runs.
    pub drift: Vec<Drift>,
    /// Moduli scenes: (name, N, uses the segment targets).
    pub moduli_scenes: Vec<(String, usize, bool)>,
    /// Moduli solves: (scene, run).
    pub moduli: Vec<(String, runs::ModuliRun)>,
    /// MD cost (CPU s) of the state of each moduli scene, to put the solve times in proportion.
    pub moduli_state_cost: Vec<f64>,
    /// With/without rows.
    pub with_without: Vec<WithWithout>,
    /// Failed with/without rows.
    pub with_without_failed: Vec<String>,
    /// Δt at 10 kPa of the base state (s).
    pub dt_low: f64,
    /// Δt of the rule at the 100 MPa target (s).
    pub dt_cycle_max: f64,
}

struct Clock(Instant);

impl Clock {
    fn say(&self, msg: &str) {
        eprintln!("[{:7.1} s] {msg}", self.0.elapsed().as_secs_f64());
    }
}

/// `cargo xtask speed-accuracy [--out DIR] [--grains N] [--quick] ...`.
pub fn main(args: Args) -> Result<()> {
    run(&args).map(|_| ())
}

/// Run the task with parsed arguments; returns the raw results.
pub fn run(args: &Args) -> Result<Raw> {
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {:?}", args.out))?;
    let raw = match &args.from_results {
        Some(path) => {
            granpack_io::read_json::<Raw>(path).with_context(|| format!("reading {path:?}"))?
        }
        None => {
            let raw = simulate(args)?;
            granpack_io::write_json(&args.out.join("results.json"), &raw)?;
            raw
        }
    };
    let an = analysis::analyze(&raw)?;
    let redrawn = args
        .from_results
        .is_some()
        .then(|| std::env::args().skip(1).collect::<Vec<_>>().join(" "));
    report::write_all(&args.out, &raw, &an, redrawn.as_deref())?;
    eprintln!(
        "speed-accuracy: {} written to {:?}",
        if args.from_results.is_some() {
            "charts and report (from results)"
        } else {
            "results, charts and report"
        },
        args.out
    );
    Ok(raw)
}

fn load_average() -> Option<String> {
    granpack_core::cpu::load_average()
}

fn machine() -> String {
    let cpu = granpack_core::cpu::cpu_model().unwrap_or_else(|| "unknown CPU".into());
    let date = std::process::Command::new("date")
        .arg("-u")
        .arg("+%Y-%m-%d %H:%M UTC")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .and_then(|o| String::from_utf8(o.stdout).ok())
            .map(|s| s.trim().to_string())
    };
    let commit = match git(&["rev-parse", "--short", "HEAD"]) {
        Some(h) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .map(|s| s.lines().count())
                .unwrap_or(0);
            if dirty > 0 {
                format!(", code at commit {h} + uncommitted changes in {dirty} tracked file(s)")
            } else {
                format!(", code at commit {h}")
            }
        }
        None => String::new(),
    };
    format!("{cpu}, {date}{commit}")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole task on a tiny configuration: every scene, chart and file, in seconds.
    #[test]
    fn quick_run_writes_every_output() {
        let dir = tempfile::tempdir().unwrap();
        let args = Args::try_parse_from([
            "speed-accuracy",
            "--quick",
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .unwrap();
        let raw = run(&args).unwrap();
        for f in [
            "SPEED-ACCURACY.md",
            "points.csv",
            "results.json",
            "inertia.svg",
            "time-step.svg",
            "tolerances.svg",
            "assembly.svg",
            "moduli.svg",
            "grains.svg",
        ] {
            let p = dir.path().join(f);
            assert!(p.exists(), "{f} missing");
            assert!(std::fs::metadata(&p).unwrap().len() > 100, "{f} empty");
        }
        // (a): the reduced model changes nothing but the cost.
        let a = raw
            .with_without
            .iter()
            .find(|w| w.what.contains("reduced_model"))
            .expect("row (a)");
        assert_eq!(raw.with_without.len(), 3, "{:?}", raw.with_without_failed);
        assert_eq!(a.with.steps, a.without.steps);
        for (name, w, wo) in &a.results {
            assert_eq!(w, wo, "{name}");
        }
        // The replot path reads what the run wrote.
        let again = Args::try_parse_from([
            "speed-accuracy",
            "--out",
            dir.path().join("replot").to_str().unwrap(),
            "--from-results",
            dir.path().join("results.json").to_str().unwrap(),
        ])
        .unwrap();
        run(&again).unwrap();
        assert!(dir.path().join("replot/SPEED-ACCURACY.md").exists());
    }

    #[test]
    fn compress_a_is_the_library_protocol_a() {
        let p = runs::assembly_params(30, 3, 5_000_000);
        let ours = runs::assemble_a(&p).unwrap();
        let lib =
            granpack_protocol::assemble(granpack_protocol::Protocol::A, &p, &mut |_| {}).unwrap();
        assert_eq!(ours.sim.packing_fraction(), lib.sim.packing_fraction());
        assert_eq!(ours.total().steps, lib.record.total_steps);
    }

    #[test]
    fn tolerance_scaling_keeps_the_default_at_its_value() {
        let d = EquilibriumTolerances::default();
        assert_eq!(tolerances(d.force), d);
        assert_eq!(SegKey::defaults().md(), MdParams::default());
    }
}
