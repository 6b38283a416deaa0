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

mod report;
mod runs;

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

/// The sweeps of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlanChoice {
    /// Every knob.
    Full,
    /// The cycle's rate control only.
    Rate,
}

/// Assembly cap of `--quick` (fewer steps than the default 10⁻³; quick numbers mean little).
pub const QUICK_CAP: f64 = 3e-3;

/// Default N of the base state (chosen by measured cost, see SPEED-ACCURACY.md).
pub const DEFAULT_GRAINS: usize = 500;

/// The knob values of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    /// I_max values of the cycle segment; the smallest is the reference.
    pub inertia: Vec<f64>,
    /// c_Δt values of the segments; the smallest is the reference.
    pub dt_factor: Vec<f64>,
    /// c_Δt values of the drift runs.
    pub drift_factor: Vec<f64>,
    /// Tolerance scales (force, torque, stress; kinetic ∝ scale²); the smallest is the reference.
    pub tolerance: Vec<f64>,
    /// Assembly caps (`AssemblyParams::assembly_inertia`); the smallest is the reference.
    pub assembly_cap: Vec<f64>,
    /// CG tolerances (no geometric terms).
    pub cg: Vec<f64>,
    /// CG tolerances with geometric terms.
    pub cg_geometric: Vec<f64>,
    /// Repeats of each moduli solve (the smallest time is kept).
    pub repeats: usize,
    /// Bands of [`RateCap::Proportional`] on the cycle's split caps (loading
    /// [`LOADING_MAX_INERTIA`], unloading [`UNLOADING_MAX_INERTIA`]), judged against the
    /// I_max reference; the fixed cap on the same split caps is always run beside them.
    #[serde(default)]
    pub rate_band: Vec<f64>,
    /// Far inertia of those runs.
    #[serde(default = "default_rate_far")]
    pub rate_far: f64,
}

fn default_rate_far() -> f64 {
    1e-3
}

impl Plan {
    /// The default sweeps.
    pub fn full() -> Self {
        Self {
            inertia: vec![1e-2, 1e-3, 1e-4, 1e-5],
            dt_factor: vec![0.02, 0.05, 0.1, 0.15, 0.2, 0.3],
            drift_factor: vec![0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5],
            tolerance: vec![1e-3, 3e-4, 1e-4, 3e-5, 1e-5],
            assembly_cap: vec![1e-2, 3e-3, 1e-3, 3e-4, 1e-4],
            cg: vec![1e-3, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12],
            cg_geometric: vec![1e-6, 1e-10],
            repeats: 5,
            rate_band: vec![0.3, 0.1, 0.03, 0.01],
            rate_far: default_rate_far(),
        }
    }

    /// `--plan rate`: the cycle's rate control only, with what its judgement needs (the
    /// default segment on every seed for the targets, the I_max reference 10⁻⁵) and one value
    /// of every other knob, so that every section of the report still has its default point.
    pub fn rate() -> Self {
        let d = MdParams::default();
        Self {
            inertia: vec![d.max_inertia, UNLOADING_MAX_INERTIA],
            dt_factor: vec![d.time_step_factor],
            drift_factor: vec![d.time_step_factor],
            tolerance: vec![d.tolerances.force],
            assembly_cap: vec![],
            cg: vec![1e-10],
            cg_geometric: vec![1e-10],
            repeats: 1,
            ..Self::full()
        }
    }

    /// `--quick`: two values per knob.
    pub fn quick() -> Self {
        Self {
            inertia: vec![1e-3, 1e-4],
            dt_factor: vec![0.05, 0.1],
            drift_factor: vec![0.1, 0.2],
            tolerance: vec![1e-3, 1e-4],
            assembly_cap: vec![1e-2, QUICK_CAP],
            cg: vec![1e-4, 1e-10],
            cg_geometric: vec![1e-10],
            repeats: 1,
            rate_band: vec![0.1],
            rate_far: default_rate_far(),
        }
    }
}

/// MD settings of one segment run: (I_max, c_Δt, tolerance scale).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegKey {
    /// I_max.
    pub inertia: f64,
    /// c_Δt.
    pub dt_factor: f64,
    /// Force tolerance (torque and stress scaled with it, kinetic with its square).
    pub tolerance: f64,
    /// I_max of the unloading stages (after the top); `None`: `inertia` on both branches.
    #[serde(default)]
    pub unloading_inertia: Option<f64>,
    /// How the cap follows the stress error.
    #[serde(default)]
    pub rate_cap: RateCap,
}

impl SegKey {
    /// The code's defaults.
    pub fn defaults() -> Self {
        Self::defaults_of(&MdParams::default())
    }

    /// The key of the given MD parameters.
    pub fn defaults_of(d: &MdParams) -> Self {
        Self {
            inertia: d.max_inertia,
            dt_factor: d.time_step_factor,
            tolerance: d.tolerances.force,
            unloading_inertia: None,
            rate_cap: d.rate_cap,
        }
    }

    /// The cycle's split caps (loading, unloading) with rate control `rate_cap`.
    pub fn split(rate_cap: RateCap) -> Self {
        Self {
            inertia: LOADING_MAX_INERTIA,
            unloading_inertia: Some(UNLOADING_MAX_INERTIA),
            rate_cap,
            ..Self::defaults()
        }
    }

    /// The MD parameters of this key (all else default).
    pub fn md(&self) -> MdParams {
        let d = MdParams::default();
        MdParams {
            max_inertia: self.inertia,
            time_step_factor: self.dt_factor,
            tolerances: tolerances(self.tolerance),
            rate_cap: self.rate_cap,
            ..d
        }
    }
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
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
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

fn cg(tolerance: f64) -> Solver {
    Solver::ConjugateGradient {
        tolerance,
        max_iterations: 100_000,
    }
}

enum Job1 {
    Assemble(usize, u64),
    Cap(f64),
    Reduced,
    Gas,
}

enum Out1 {
    Sample(Box<Assembled>),
    Cap(f64, Result<SampleRow, String>),
    Row(Result<WithWithout, String>),
}

enum Job2 {
    Segment(SegKey, u64),
    Drift(f64),
    AdaptiveDt,
}

enum Out2 {
    Segment(SegKey, u64, Box<Result<runs::Segment, String>>),
    Drift(Result<Drift, String>),
    AdaptiveDt(Result<(WithWithout, f64, f64), String>),
}

fn simulate(args: &Args) -> Result<Raw> {
    let clock = Clock(Instant::now());
    let cpu0 = runs::process_cpu_seconds();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = args.threads.unwrap_or(cores).max(1);
    let (grains, p_top, plan) = if args.quick {
        (args.grains.min(40), args.p_top.min(1e5), Plan::quick())
    } else {
        let plan = match args.plan {
            PlanChoice::Full => Plan::full(),
            PlanChoice::Rate => Plan::rate(),
        };
        (args.grains, args.p_top, plan)
    };
    let mut sizes = args.sizes.clone().unwrap_or_else(|| {
        if args.quick {
            vec![32, grains]
        } else {
            vec![grains / 2, grains, grains * 2]
        }
    });
    if !sizes.contains(&grains) {
        sizes.push(grains);
    }
    sizes.sort_unstable();
    sizes.dedup();
    let cap_grains = sizes[0];
    let seeds = if args.quick {
        args.seeds.min(2)
    } else {
        args.seeds
    };
    if seeds < 2 {
        bail!("--seeds must be at least 2 (the accuracy targets are spreads over seeds)");
    }
    if sizes.iter().any(|&n| n < 30) {
        bail!("every size must be at least 30 grains (the periodic cell needs > 2 cutoffs)");
    }
    let load_before = load_average();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    clock.say(&format!(
        "speed-accuracy: base N = {grains}, sizes {sizes:?} x {seeds} seeds, segment to \
         {p_top:.0e} Pa, {threads} thread(s) on {cores} core(s), out {:?}",
        args.out
    ));
    let max_steps = args.max_steps;
    let default_cap = granpack_protocol::AssemblyParams::default().assembly_inertia;
    // The cap of the N-sweep assemblies: the default, or 3e-3 in quick mode (fewer steps).
    let sample_cap = if args.quick { QUICK_CAP } else { default_cap };
    let params = |n: usize, seed: u64| runs::AssemblyParams {
        assembly_inertia: sample_cap,
        ..runs::assembly_params(n, seed, max_steps)
    };

    // ---- phase 1: assemblies (N sweep, caps) and the gas / reduced-model rows ----------------
    let base_params = params(grains, args.seed);
    let mut jobs1: Vec<Job1> = Vec::new();
    for &n in sizes.iter().rev() {
        for s in 0..seeds {
            jobs1.push(Job1::Assemble(n, args.seed + s));
        }
    }
    // Longest cap runs early (the smallest cap is the slowest), the rows in between.
    let mut caps: Vec<f64> = plan
        .assembly_cap
        .iter()
        .copied()
        .filter(|c| (c - sample_cap).abs() > 1e-12 * sample_cap)
        .collect();
    caps.sort_by(|a, b| a.total_cmp(b));
    for (k, &c) in caps.iter().enumerate() {
        jobs1.insert((2 * k + 1).min(jobs1.len()), Job1::Cap(c));
    }
    jobs1.insert(1.min(jobs1.len()), Job1::Gas);
    jobs1.insert(3.min(jobs1.len()), Job1::Reduced);
    let out1: Vec<Result<Out1>> = pool.install(|| {
        jobs1
            .par_iter()
            .map(|j| -> Result<Out1> {
                match j {
                    Job1::Assemble(n, seed) => {
                        let p = params(*n, *seed);
                        let a = runs::assemble_a(&p)
                            .with_context(|| format!("assembly N = {n}, seed {seed}"))?;
                        clock.say(&format!(
                            "assembled A N = {n} seed {seed}: Φ = {:.4}, z* = {:.3}, B = {:.3e}, \
                             G = {:.3e} (cpu {:.1} s, {} steps)",
                            a.q.phi,
                            a.q.z_star,
                            a.q.bulk,
                            a.q.shear,
                            a.total().seconds(),
                            a.total().steps
                        ));
                        Ok(Out1::Sample(Box::new(a)))
                    }
                    Job1::Cap(c) => {
                        let p = params(cap_grains, args.seed);
                        let r = runs::assemble_a_with_cap(&p, *c)
                            .map(|a| SampleRow::of(&a, *c))
                            .map_err(|e| format!("{e:#}"));
                        clock.say(&format!(
                            "assembly cap {c:.0e} (N = {cap_grains}): {}",
                            match &r {
                                Ok(s) => format!(
                                    "cpu {:.1} s, {} steps",
                                    s.total().seconds(),
                                    s.total().steps
                                ),
                                Err(e) => format!("FAILED: {e}"),
                            }
                        ));
                        Ok(Out1::Cap(*c, r))
                    }
                    Job1::Reduced => {
                        let r =
                            runs::reduced_model_rows(&base_params).map_err(|e| format!("{e:#}"));
                        clock.say("row (a) reduced model: done");
                        Ok(Out1::Row(r))
                    }
                    Job1::Gas => {
                        let r = runs::gas_rows(&base_params).map_err(|e| format!("{e:#}"));
                        clock.say("row (b) ED gas vs MD gas: done");
                        Ok(Out1::Row(r))
                    }
                }
            })
            .collect()
    });
    let mut assembled: Vec<Assembled> = Vec::new();
    let mut cap_rows: Vec<(f64, Result<SampleRow, String>)> = Vec::new();
    let mut rows: Vec<Result<WithWithout, String>> = Vec::new();
    for o in out1 {
        match o? {
            Out1::Sample(a) => assembled.push(*a),
            Out1::Cap(c, r) => cap_rows.push((c, r)),
            Out1::Row(r) => rows.push(r),
        }
    }
    assembled.sort_by_key(|a| (a.grains, a.seed));
    if let Some(a) = assembled
        .iter()
        .find(|a| a.grains == cap_grains && a.seed == args.seed)
    {
        cap_rows.push((sample_cap, Ok(SampleRow::of(a, sample_cap))));
    }
    cap_rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let state_of = |n: usize, seed: u64| -> Result<&Simulation> {
        assembled
            .iter()
            .find(|a| a.grains == n && a.seed == seed)
            .map(|a| &a.sim)
            .with_context(|| format!("state N = {n}, seed {seed} missing"))
    };
    let base = state_of(grains, args.seed)?;

    // ---- phase 2: segments, drift, adaptive Δt ----------------------------------------------
    let defaults = SegKey::defaults();
    let mut keys: Vec<SegKey> = vec![defaults];
    let mut add = |k: SegKey| {
        if !keys.contains(&k) {
            keys.push(k);
        }
    };
    for &i in &plan.inertia {
        add(SegKey {
            inertia: i,
            ..defaults
        });
    }
    for &c in &plan.dt_factor {
        add(SegKey {
            dt_factor: c,
            ..defaults
        });
    }
    for &t in &plan.tolerance {
        add(SegKey {
            tolerance: t,
            ..defaults
        });
    }
    add(SegKey::split(RateCap::Fixed));
    for &band in &plan.rate_band {
        add(SegKey::split(RateCap::Proportional {
            band,
            far_inertia: plan.rate_far,
        }));
    }
    let mut jobs2: Vec<Job2> = keys.iter().map(|&k| Job2::Segment(k, args.seed)).collect();
    for s in 1..seeds {
        jobs2.push(Job2::Segment(defaults, args.seed + s));
    }
    // The most expensive first (steps ∝ 1/c_Δt; a smaller I_max or tolerance costs more).
    let weight = |j: &Job2| match j {
        Job2::Segment(k, _) => {
            (0.1 / k.dt_factor) * (1e-4 / k.inertia).powf(0.15) * (1e-4 / k.tolerance).powf(0.2)
        }
        _ => 0.3,
    };
    jobs2.sort_by(|a, b| weight(b).total_cmp(&weight(a)));
    jobs2.insert(2.min(jobs2.len()), Job2::AdaptiveDt);
    jobs2.extend(plan.drift_factor.iter().map(|&c| Job2::Drift(c)));
    let out2: Vec<Out2> = pool.install(|| {
        jobs2
            .par_iter()
            .map(|j| match j {
                Job2::Segment(k, seed) => {
                    let r = state_of(grains, *seed)
                        .and_then(|b| {
                            runs::segment(b, k.md(), k.unloading_inertia, p_top, max_steps)
                        })
                        .map_err(|e| format!("{e:#}"));
                    clock.say(&format!(
                        "segment seed {seed}, I_max = {:.0e} (unloading {:?}, {:?}), c_dt = {}, \
                         tol = {:.0e}: {}",
                        k.inertia,
                        k.unloading_inertia,
                        k.rate_cap,
                        k.dt_factor,
                        k.tolerance,
                        match &r {
                            Ok(s) =>
                                format!("cpu {:.1} s, {} steps", s.cost.seconds(), s.cost.steps),
                            Err(e) => format!("FAILED: {e}"),
                        }
                    ));
                    Out2::Segment(*k, *seed, Box::new(r))
                }
                Job2::Drift(c) => {
                    let r = runs::drift(base, *c, args.seed).map_err(|e| format!("{e:#}"));
                    clock.say(&format!(
                        "drift c_dt = {c}: {}",
                        match &r {
                            Ok(d) =>
                                format!("{:.3e} ({}, {} steps)", d.drift, d.stop, d.cost.steps),
                            Err(e) => format!("FAILED: {e}"),
                        }
                    ));
                    Out2::Drift(r)
                }
                Job2::AdaptiveDt => {
                    let r = runs::adaptive_dt_rows(base, max_steps).map_err(|e| format!("{e:#}"));
                    clock.say("row (c) adaptive dt: done");
                    Out2::AdaptiveDt(r)
                }
            })
            .collect()
    });
    let mut segments: Vec<SegRow> = Vec::new();
    let mut default_top: Option<(Simulation, f64)> = None;
    let mut drift = Vec::new();
    let (mut dt_low, mut dt_cycle_max) = (f64::NAN, f64::NAN);
    for o in out2 {
        match o {
            Out2::Segment(key, seed, r) => {
                let result = match *r {
                    Ok(s) => {
                        if key == defaults && seed == args.seed {
                            default_top = Some((s.top_state.clone(), s.cost.seconds()));
                        }
                        Ok(SegRaw {
                            top: s.top,
                            back: s.back,
                            cost: s.cost,
                        })
                    }
                    Err(e) => Err(e),
                };
                segments.push(SegRow { key, seed, result });
            }
            Out2::Drift(r) => drift.push(r.map_err(anyhow::Error::msg)?),
            Out2::AdaptiveDt(r) => rows.push(r.map(|(w, a, b)| {
                dt_low = a;
                dt_cycle_max = b;
                w
            })),
        }
    }
    drift.sort_by(|a, b| a.c.total_cmp(&b.c));
    let (top_state, top_cost) = default_top.context("the default segment failed")?;

    // ---- phase 3: moduli solvers (one at a time, so the timings are not shared) --------------
    let largest = *sizes.last().expect("sizes");
    let big = assembled
        .iter()
        .find(|a| a.grains == largest && a.seed == args.seed)
        .context("largest state missing")?;
    let scenes: Vec<(String, usize, bool, &Simulation, bool, f64)> = vec![
        (
            format!(
                "N = {grains}, {} (default segment)",
                report::pressure_name(p_top)
            ),
            grains,
            true,
            &top_state,
            true,
            top_cost,
        ),
        (
            format!("N = {largest}, 10 kPa (assembled A)"),
            largest,
            false,
            &big.sim,
            false,
            big.total().seconds(),
        ),
    ];
    let mut moduli = Vec::new();
    for (scene, _, _, sim, rule, _) in &scenes {
        let mut solvers: Vec<(String, Solver, bool)> = vec![
            ("direct".into(), Solver::default(), true),
            ("direct".into(), Solver::default(), false),
            (
                "direct AMD".into(),
                Solver::Direct {
                    ordering: Ordering::Amd,
                },
                false,
            ),
            (
                "direct ND".into(),
                Solver::Direct {
                    ordering: Ordering::Geometric,
                },
                false,
            ),
        ];
        for &t in &plan.cg {
            solvers.push((format!("CG {t:.0e}"), cg(t), false));
        }
        for &t in &plan.cg_geometric {
            solvers.push((format!("CG {t:.0e}"), cg(t), true));
        }
        for (label, solver, geo) in solvers {
            let r = runs::moduli_run(sim, *rule, &label, solver, geo, plan.repeats);
            moduli.push((scene.clone(), r));
        }
        clock.say(&format!("moduli sweep on {scene}: done"));
    }

    let mut with_without = Vec::new();
    let mut with_without_failed = Vec::new();
    for r in rows {
        match r {
            Ok(w) => with_without.push(w),
            Err(e) => {
                eprintln!("a with/without row failed: {e}");
                with_without_failed.push(e);
            }
        }
    }
    let wall = clock.0.elapsed().as_secs_f64();
    let cpu = match (cpu0, runs::process_cpu_seconds()) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    clock.say(&format!(
        "speed-accuracy: simulated in {wall:.1} s wall, {cpu:.1} s CPU"
    ));
    Ok(Raw {
        meta: Meta {
            command: std::env::args().skip(1).collect::<Vec<_>>().join(" "),
            machine: machine(),
            cores,
            threads,
            grains,
            cap_grains,
            sizes,
            seeds,
            seed: args.seed,
            p_top,
            quick: args.quick,
            wall,
            cpu,
            load_before,
            load_after: load_average(),
            md_defaults: MdParams::default(),
            assembly_inertia_default: default_cap,
        },
        plan,
        samples: assembled
            .iter()
            .map(|a| SampleRow::of(a, sample_cap))
            .collect(),
        caps: cap_rows,
        segments,
        drift,
        moduli_scenes: scenes.iter().map(|s| (s.0.clone(), s.1, s.2)).collect(),
        moduli,
        moduli_state_cost: scenes.iter().map(|s| s.5).collect(),
        with_without,
        with_without_failed,
        dt_low,
        dt_cycle_max,
    })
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
