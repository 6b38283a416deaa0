//! `granpack plan`, `task`, `gather` and `run-tasks`: an ensemble as a directory of
//! resumable tasks (granpack_tasks), run by Slurm job arrays or by the local runner.
//! Exit statuses (docs/cluster.md): 0 done; 2 bad input; 3 a dependency (or, for gather, a
//! task) has not finished; 130 / 143 stopped by SIGINT / SIGTERM with the checkpoints written
//! (rerun or `scontrol requeue` to continue); 1 anything else.

use crate::UsageError;
use anyhow::Result;
use granpack_md::RateCap;
use granpack_protocol::{EnsembleParams, JobEvent, JobProgress, Protocol};
use granpack_scene::{Overrides, Preset as ScenePreset, Scene};
use granpack_tasks::slurm::{EXIT_INTERRUPTED, EXIT_INTERRUPTED_INT, EXIT_NOT_READY, SlurmOptions};
use granpack_tasks::{Plan, RunMeta, TaskError};
use signal_hook::consts::{SIGINT, SIGTERM};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Size presets of `granpack plan` (those of `cargo xtask paper-figures`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PresetArg {
    /// N = 400, 3 samples per protocol.
    Quick,
    /// The paper: N = 4000, 5 samples per protocol.
    Paper,
}

/// What `granpack plan` writes besides plan.json.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Emit {
    /// The sbatch scripts in DIR/slurm/ (submit with `bash DIR/slurm/submit.sh`).
    Slurm,
}

/// Arguments of `granpack plan`.
#[derive(clap::Args, Debug)]
pub struct PlanArgs {
    /// Plan directory (created): plan.json, and later tasks/K/ and the report.
    #[arg(long)]
    out: PathBuf,
    /// Also write scripts for a batch system.
    #[arg(long, value_enum)]
    emit: Option<Emit>,
    /// Slurm: at most N tasks of an array at once (`--array=...%N`; default: no limit).
    #[arg(long)]
    throttle: Option<usize>,
    /// Slurm: CPUs per task, used as its threads (default: 1).
    #[arg(long, default_value_t = 1)]
    cpus_per_task: usize,
    /// Scene file (TOML, as for `granpack run`); without it, the preset's scene. The flags
    /// below override its values (built-in defaults < file < flags).
    scene: Option<PathBuf>,
    /// Size preset when no scene file is given (overridden by --grains and --samples).
    #[arg(long, value_enum, default_value_t = PresetArg::Quick)]
    preset: PresetArg,
    /// Number of grains N per sample (default: the scene's or the preset's).
    #[arg(long)]
    grains: Option<usize>,
    /// Samples per protocol (default: the scene's or the preset's).
    #[arg(long)]
    samples: Option<usize>,
    /// Protocols, comma-separated (default: the scene's, A,B,C,D; C needs A's assembly,
    /// which it makes without recording A when A is not asked for).
    #[arg(long, value_delimiter = ',')]
    protocols: Option<Vec<Protocol>>,
    /// Highest pressure of the cycle (Pa; default: the scene's, the paper's 1e8).
    #[arg(long)]
    p_max: Option<f64>,
    /// Seed of sample 0 (sample k uses seed + k; default: the scene's, 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Rate control of the cycle: `fixed` or `proportional:BAND:FAR` (default: the scene's,
    /// the code's default `proportional:0.1:1e-4`).
    #[arg(long, value_parser = granpack_scene::parse_rate_cap)]
    rate_cap: Option<RateCap>,
}

/// Arguments of `granpack task`.
#[derive(clap::Args, Debug)]
pub struct TaskArgs {
    /// Plan directory.
    dir: PathBuf,
    /// Task index K (default: $SLURM_ARRAY_TASK_ID).
    #[arg(long)]
    index: Option<usize>,
    /// Threads (default: $SLURM_CPUS_PER_TASK, else 1).
    #[arg(long)]
    threads: Option<usize>,
}

/// Arguments of `granpack run-tasks`.
#[derive(clap::Args, Debug)]
pub struct RunTasksArgs {
    /// Plan directory.
    dir: PathBuf,
    /// Tasks run at once (default: 1).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
}

/// `granpack plan`: a scene file (or a preset's scene) with the flags on top.
pub fn plan(a: &PlanArgs) -> Result<()> {
    let base = match &a.scene {
        Some(path) => Scene::from_path(path).map_err(|e| UsageError(e.to_string()))?,
        None => Scene::preset(match a.preset {
            PresetArg::Quick => ScenePreset::Quick,
            PresetArg::Paper => ScenePreset::Paper,
        }),
    };
    let scene = base
        .with(&Overrides {
            grains: a.grains,
            samples: a.samples,
            seed: a.seed,
            protocols: a.protocols.clone(),
            p_max: a.p_max,
            rate_cap: a.rate_cap,
            ..Overrides::default()
        })
        .map_err(|e| UsageError(format!("command line: {e}")))?;
    let slurm = SlurmOptions {
        throttle: a.throttle,
        cpus_per_task: a.cpus_per_task,
        ..SlurmOptions::default()
    };
    plan_ensemble(
        scene.ensemble_params(),
        scene.preset_label(),
        &a.out,
        a.emit,
        &slurm,
    )
}

/// Write the plan of an ensemble into `out` (and the scripts of `emit`): the one entry point,
/// whatever describes the ensemble (flags, a scene file).
pub fn plan_ensemble(
    params: EnsembleParams,
    preset: String,
    out: &Path,
    emit: Option<Emit>,
    slurm: &SlurmOptions,
) -> Result<()> {
    let meta = RunMeta {
        preset,
        command: std::env::args().collect::<Vec<_>>().join(" "),
        commit: git_commit(),
    };
    let plan = Plan::new(params, meta).map_err(user)?;
    if slurm.cpus_per_task == 0 {
        return Err(granpack_core::ParamError::new("cpus-per-task", 0, "at least 1").into());
    }
    if slurm.throttle == Some(0) {
        return Err(granpack_core::ParamError::new("throttle", 0, "at least 1").into());
    }
    std::fs::create_dir_all(out)
        .map_err(|e| UsageError(format!("--out {}: cannot create: {e}", out.display())))?;
    let out = out
        .canonicalize()
        .map_err(|e| UsageError(format!("--out {}: {e}", out.display())))?;
    granpack_tasks::write_plan(&out, &plan).map_err(user)?;
    println!(
        "wrote {} ({} tasks)",
        out.join("plan.json").display(),
        plan.tasks.len()
    );
    if emit == Some(Emit::Slurm) {
        let binary = std::env::current_exe()?.canonicalize()?;
        for p in granpack_tasks::slurm::write_scripts(&out, &plan, &binary, slurm).map_err(user)? {
            println!("wrote {}", p.display());
        }
        println!(
            "submit with: bash {}",
            out.join("slurm/submit.sh").display()
        );
    }
    Ok(())
}

/// SIGINT / SIGTERM raise `stop` (the task checkpoints at its next poll); a second signal ends
/// the process at once. Returns the flag and the number of the signal received.
fn stop_on_signals() -> Result<(Arc<AtomicBool>, Arc<AtomicUsize>)> {
    let stop = Arc::new(AtomicBool::new(false));
    let which = Arc::new(AtomicUsize::new(0));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&stop))?;
        signal_hook::flag::register(sig, Arc::clone(&stop))?;
        signal_hook::flag::register_usize(sig, Arc::clone(&which), sig as usize)?;
    }
    Ok((stop, which))
}

/// A positive integer from an environment variable, or a usage error naming it.
fn from_env(var: &str, flag: &str) -> Result<Option<usize>> {
    match std::env::var(var) {
        Err(_) => Ok(None),
        Ok(v) => v.trim().parse().map(Some).map_err(|_| {
            UsageError(format!(
                "{var}={v}: not a task index or count (set {flag} instead)"
            ))
            .into()
        }),
    }
}

/// `granpack task DIR --index K`.
pub fn task(a: &TaskArgs) -> Result<()> {
    let index = match a.index {
        Some(k) => k,
        None => from_env("SLURM_ARRAY_TASK_ID", "--index")?.ok_or_else(|| {
            UsageError("--index: missing (and SLURM_ARRAY_TASK_ID is not set)".into())
        })?,
    };
    let threads = match a.threads {
        Some(t) => t,
        None => from_env("SLURM_CPUS_PER_TASK", "--threads")?.unwrap_or(1),
    };
    if threads == 0 {
        return Err(granpack_core::ParamError::new("threads", 0, "at least 1").into());
    }
    let (stop, which) = stop_on_signals()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let show = |jp: &JobProgress| event(&format!("task {index} {}", jp.job), jp);
    let r = pool.install(|| granpack_tasks::run_task(&a.dir, index, threads, &stop, &show));
    match r {
        Ok(granpack_tasks::TaskOutcome::AlreadyDone) => {
            eprintln!("task {index}: finished before; nothing to do");
            Ok(())
        }
        Ok(granpack_tasks::TaskOutcome::Finished) => Ok(()),
        Err(e) => finish_with(e, &which),
    }
}

/// `granpack run-tasks DIR --jobs J`.
pub fn run_tasks(a: &RunTasksArgs) -> Result<()> {
    if a.jobs == 0 {
        return Err(granpack_core::ParamError::new("jobs", 0, "at least 1").into());
    }
    let (stop, which) = stop_on_signals()?;
    let plan = granpack_tasks::read_plan(&a.dir).map_err(user)?;
    let show = |jp: &JobProgress| {
        let k = plan
            .tasks
            .iter()
            .position(|t| t.label() == jp.job)
            .unwrap_or(0);
        event(&format!("task {k} {}", jp.job), jp)
    };
    match granpack_tasks::local::run_local(&a.dir, a.jobs, &stop, &show) {
        Ok(()) => {
            eprintln!(
                "run-tasks: all {} tasks finished; `granpack gather {}` writes the report",
                plan.tasks.len(),
                a.dir.display()
            );
            Ok(())
        }
        Err(e) => finish_with(e, &which),
    }
}

/// `granpack gather DIR`: the report of a finished plan, into DIR.
pub fn gather(dir: &Path) -> Result<()> {
    let results = match granpack_tasks::gather(dir) {
        Ok(r) => r,
        Err(e @ TaskError::Unfinished(_)) => {
            eprintln!("granpack: gather: {e}");
            std::process::exit(EXIT_NOT_READY.into());
        }
        Err(e) => return Err(user(e)),
    };
    let info = granpack_tasks::run_info(dir).map_err(user)?;
    for w in granpack_report::write_all(dir, &results, &info)? {
        println!("wrote {}", w.display());
    }
    Ok(())
}

/// One line per finished stage of note (assembly, cycle state, done) on stderr.
fn event(label: &str, jp: &JobProgress) {
    match &jp.event {
        JobEvent::Check(_) => {}
        JobEvent::Assembled {
            wall_seconds,
            reused,
        } => eprintln!(
            "{label}: assembled ({wall_seconds:.1} s{})",
            if *reused { ", read back" } else { "" }
        ),
        JobEvent::State {
            index,
            states,
            branch,
            wall_seconds,
            reused,
        } => eprintln!(
            "{label}: state {}/{states} ({branch:?}, {wall_seconds:.1} s{})",
            index + 1,
            if *reused { ", read back" } else { "" }
        ),
        JobEvent::Done => eprintln!("{label}: done"),
    }
}

/// Exit with the documented status of a task error that is not a plain failure, else return
/// it (bad input as a usage error: exit status 2).
fn finish_with(e: TaskError, which: &AtomicUsize) -> Result<()> {
    if e.is_interrupted() {
        let (name, code) = match which.load(Ordering::Relaxed) as i32 {
            SIGINT => ("SIGINT", EXIT_INTERRUPTED_INT),
            _ => ("SIGTERM", EXIT_INTERRUPTED),
        };
        eprintln!(
            "granpack: {e}: stopped by {name}; checkpoints written, rerun (or `scontrol requeue`) to continue"
        );
        std::process::exit(code.into());
    }
    if matches!(e, TaskError::NotReady { .. }) {
        eprintln!("granpack: {e}");
        std::process::exit(EXIT_NOT_READY.into());
    }
    Err(user(e))
}

/// A task error as an anyhow error, a usage error (exit status 2) where the input is at fault.
fn user(e: TaskError) -> anyhow::Error {
    use granpack_protocol::ProtocolError;
    match e {
        TaskError::Param(p) => p.into(),
        TaskError::Plan { .. } | TaskError::Index { .. } => UsageError(e.to_string()).into(),
        TaskError::Protocol { ref error, .. }
            if matches!(
                error.root(),
                ProtocolError::OtherRun { .. } | ProtocolError::Param(_)
            ) =>
        {
            UsageError(e.to_string()).into()
        }
        e => e.into(),
    }
}

/// `git describe --always --dirty` of the source tree, or `None`.
fn git_commit() -> Option<String> {
    std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
}
