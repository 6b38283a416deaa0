//! The run driver: a [`Scene`] → an ensemble in its output directory → the report. The one
//! home of what `cargo xtask paper-figures`, `granpack run` and Python's `run_scene` do around
//! `granpack_protocol::run_ensemble_in`: the thread pool, the stop flag (SIGINT/SIGTERM handlers
//! for the run, or the caller's flag), the progress display, `jobs/pieces.json` (one line per
//! invocation), `run.json`, `scene.toml` and the report files (`granpack_report::write_selected`).
//!
//! The output directory is the ensemble's job directory (`OUT/jobs/<P>-<k>/`,
//! `granpack_protocol::jobs`): a rerun of the same scene reuses finished jobs and resumes
//! unfinished ones bit-exactly; a scene with other physics in the same directory is refused
//! ([`DriverError::OtherRun`], exit status 2). The library never exits the process: the caller
//! maps [`Outcome::exit_code`] and [`DriverError::exit_code`] to its status (0, 130 for SIGINT
//! or a stop request, 143 for SIGTERM, 2 for bad input, 1 for a failed run).

use crate::progress::Display;
use crate::scene::Scene;
use granpack_io::IoError;
use granpack_protocol::{EnsembleDir, JobProgress, ProtocolError, SampleResult};
use granpack_report::{RunInfo, pieces};
use signal_hook::consts::{SIGINT, SIGTERM};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// File name of the resolved scene beside the records.
pub const SCENE_FILE: &str = "scene.toml";

/// Who can stop a run.
#[derive(Clone, Copy)]
pub enum Stop<'a> {
    /// SIGINT and SIGTERM, through handlers installed for the run and removed after it; a
    /// second signal ends the process at once (exit status 1).
    Signals,
    /// The caller's flag (e.g. Python's Ctrl-C watch): set it to checkpoint and stop.
    Flag(&'a AtomicBool),
}

/// How the run shows its progress.
#[derive(Clone, Copy)]
pub enum Progress<'a> {
    /// The ensemble display on standard error: a live bar on a terminal, a line every 10 s
    /// otherwise (jobs done, states, elapsed, ETA).
    Display,
    /// Every job event to the caller.
    Callback(&'a (dyn Fn(&JobProgress) + Sync)),
}

/// How a run is driven (everything but the physics, which is the scene's).
#[derive(Clone, Copy)]
pub struct RunOptions<'a> {
    /// Prefix of the messages on standard error (`granpack`, `paper-figures`).
    pub name: &'a str,
    /// The command line, as `run.json` and REPORT.md state it.
    pub command: &'a str,
    /// The command that resumes the run, printed when it is interrupted.
    pub resume: &'a str,
    /// Who can stop the run.
    pub stop: Stop<'a>,
    /// How progress is shown.
    pub progress: Progress<'a>,
}

/// Why the run ended without error.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Every job finished; the files written.
    Complete {
        /// Paths written (report files, `run.json`, `scene.toml`).
        written: Vec<PathBuf>,
        /// The records, sorted by protocol and sample (what `records.json` holds).
        results: Vec<SampleResult>,
    },
    /// Stopped; the running jobs are checkpointed, the same scene resumes them.
    Interrupted {
        /// By what.
        by: StopCause,
    },
}

/// What stopped a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopCause {
    /// SIGINT (Ctrl-C).
    Sigint,
    /// SIGTERM (a batch system's end of time).
    Sigterm,
    /// The caller's stop flag.
    Request,
}

impl StopCause {
    /// The name recorded in `pieces.json`.
    pub fn name(self) -> &'static str {
        match self {
            StopCause::Sigint => "SIGINT",
            StopCause::Sigterm => "SIGTERM",
            StopCause::Request => "a stop request",
        }
    }
}

impl Outcome {
    /// Exit status: 0 complete, 130 SIGINT or a stop request, 143 SIGTERM.
    pub fn exit_code(&self) -> u8 {
        match self {
            Outcome::Complete { .. } => 0,
            Outcome::Interrupted {
                by: StopCause::Sigterm,
            } => 143,
            Outcome::Interrupted { .. } => 130,
        }
    }
}

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    /// The scene is invalid (exit status 2; nothing written).
    #[error(transparent)]
    Scene(#[from] crate::SceneError),
    /// The output directory holds a run of other parameters (exit status 2).
    #[error("{0}")]
    OtherRun(Box<ProtocolError>),
    /// The ensemble failed (exit status 1); finished jobs and states are kept.
    #[error(
        "failed after {seconds:.0} s: {error} (finished jobs and states are kept in {}; no report written)",
        jobs.display()
    )]
    Run {
        /// Wall seconds of this invocation.
        seconds: f64,
        /// The protocol's error.
        error: Box<ProtocolError>,
        /// The jobs directory.
        jobs: PathBuf,
    },
    /// A file could not be read or written (exit status 2 when it is the output directory).
    #[error(transparent)]
    Io(#[from] IoError),
    /// The thread pool or the signal handlers could not be set up (exit status 1).
    #[error("{0}")]
    Setup(String),
    /// The report could not be written (exit status 1).
    #[error("writing the report: {0}")]
    Report(#[from] granpack_report::ReportError),
}

impl DriverError {
    /// Exit status: 2 for input the user can fix (the scene, the output directory, another
    /// run's directory), 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            DriverError::Scene(_) | DriverError::OtherRun(_) | DriverError::Io(_) => 2,
            DriverError::Run { .. } | DriverError::Setup(_) | DriverError::Report(_) => 1,
        }
    }
}

/// The installed signal handlers of one run, removed on drop.
struct Signals {
    stop: Arc<AtomicBool>,
    which: Arc<AtomicUsize>,
    ids: Vec<signal_hook::SigId>,
}

impl Signals {
    fn install() -> Result<Self, DriverError> {
        let stop = Arc::new(AtomicBool::new(false));
        let which = Arc::new(AtomicUsize::new(0));
        let mut ids = Vec::new();
        let setup = |e: std::io::Error| DriverError::Setup(format!("signal handlers: {e}"));
        for sig in [SIGINT, SIGTERM] {
            ids.push(
                signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&stop))
                    .map_err(setup)?,
            );
            ids.push(signal_hook::flag::register(sig, Arc::clone(&stop)).map_err(setup)?);
            ids.push(
                signal_hook::flag::register_usize(sig, Arc::clone(&which), sig as usize)
                    .map_err(setup)?,
            );
        }
        Ok(Self { stop, which, ids })
    }
}

impl Drop for Signals {
    fn drop(&mut self) {
        for id in self.ids.drain(..) {
            signal_hook::low_level::unregister(id);
        }
    }
}

/// Run (or resume) the ensemble of `scene` in `scene.outputs.directory` and write its files.
///
/// The scene is validated first (nothing is written when it is invalid). `scene.toml` is
/// written when the directory holds no jobs yet, and again with the report, so that it always
/// describes the last invocation of the run and never the parameters of a refused one.
///
/// ```no_run
/// use granpack_scene::{Scene, driver};
/// let scene = Scene::from_path("scene.toml")?;
/// let opts = driver::RunOptions {
///     name: "granpack",
///     command: "granpack run scene.toml",
///     resume: "granpack run scene.toml",
///     stop: driver::Stop::Signals,
///     progress: driver::Progress::Display,
/// };
/// let outcome = driver::run(&scene, &opts)?;
/// std::process::exit(outcome.exit_code().into());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run(scene: &Scene, opts: &RunOptions) -> Result<Outcome, DriverError> {
    scene.validate().map_err(crate::SceneError::from)?;
    let name = opts.name;
    let out = scene.outputs.directory.as_path();
    let params = scene.ensemble_params();
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let threads = scene.threads.unwrap_or(cores);
    std::fs::create_dir_all(out).map_err(|error| IoError::Os {
        path: out.to_path_buf(),
        error,
    })?;
    let jobs = out.join("jobs");
    let fresh = !jobs.exists();
    std::fs::create_dir_all(&jobs).map_err(|error| IoError::Os {
        path: jobs.clone(),
        error,
    })?;
    // One invocation at a time in the directory: a second is refused here, naming the first,
    // before it reads or writes anything of the run.
    let _lock = granpack_io::lock_dir_unless_read_only(&jobs)?;
    if fresh {
        write_scene(out, scene)?;
    }
    let mut pieces = pieces::recorded(&jobs)?;
    let protocols: Vec<String> = params.protocols.iter().map(|p| p.to_string()).collect();
    eprintln!(
        "{name}: preset {}, N = {}, {} sample(s) x protocols {}, {threads} thread(s) on {cores} core(s), seed {}, out {}",
        scene.preset_label(),
        scene.grains(),
        scene.samples(),
        protocols.join(" "),
        scene.seed,
        out.display()
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| DriverError::Setup(format!("thread pool: {e}")))?;
    let signals = match opts.stop {
        Stop::Signals => Some(Signals::install()?),
        Stop::Flag(_) => None,
    };
    let stop: &AtomicBool = match (&signals, opts.stop) {
        (Some(s), _) => &s.stop,
        (None, Stop::Flag(f)) => f,
        (None, Stop::Signals) => unreachable!("signals installed above"),
    };
    let commit = git_commit();
    let display =
        matches!(opts.progress, Progress::Display).then(|| Display::new(&params, threads));
    let running = pieces::Running::start(&jobs, threads, &commit)?;
    let dir = EnsembleDir { out, stop };
    let results = running.beating(|| {
        pool.install(|| {
            granpack_protocol::run_ensemble_in(&params, Some(&dir), &|jp| {
                running.on_event(jp);
                match opts.progress {
                    Progress::Callback(f) => f(jp),
                    Progress::Display => {
                        if let Some(d) = &display {
                            d.event(jp)
                        }
                    }
                }
            })
        })
    });
    let piece_seconds = running.seconds();
    if let Some(d) = &display {
        d.finish();
    }
    let cause = match signals
        .as_ref()
        .map(|s| s.which.load(Ordering::Relaxed) as i32)
    {
        Some(SIGINT) => StopCause::Sigint,
        Some(SIGTERM) => StopCause::Sigterm,
        _ => StopCause::Request,
    };
    drop(signals);
    let results: Vec<SampleResult> = match results {
        Ok(r) => r,
        Err(e) if e.is_interrupted() => {
            running.finish(&mut pieces, cause.name())?;
            eprintln!(
                "{name}: interrupted by {} after {piece_seconds:.1} s; {}; the running jobs are checkpointed in {}. Resume with the same command:\n  {}",
                cause.name(),
                display
                    .as_ref()
                    .map_or_else(|| "progress not tracked".to_string(), |d| d.summary()),
                jobs.display(),
                opts.resume
            );
            return Ok(Outcome::Interrupted { by: cause });
        }
        Err(e) if matches!(e.root(), ProtocolError::OtherRun { .. }) => {
            // Nothing of this run was done in the other run's directory.
            running.discard()?;
            return Err(DriverError::OtherRun(Box::new(e)));
        }
        Err(error) => {
            // The run's error is the one to report; a piece that cannot be written is lost.
            let _ = running.finish(&mut pieces, pieces::FAILED);
            return Err(DriverError::Run {
                seconds: piece_seconds,
                error: Box::new(error),
                jobs,
            });
        }
    };
    running.finish(&mut pieces, "complete")?;
    let wall_seconds = pieces.iter().map(|p| p.wall_seconds).sum();
    eprintln!(
        "{name}: ensemble done in {piece_seconds:.1} s ({} piece(s), {wall_seconds:.1} s in all); writing {}",
        pieces.len(),
        out.display()
    );
    let info = RunInfo {
        preset: scene.preset_label(),
        grains: scene.grains(),
        samples: scene.samples(),
        threads,
        cores,
        seed: scene.seed,
        wall_seconds,
        command: opts.command.to_string(),
        commit: Some(commit),
        cycle: params.cycle.clone(),
        pieces,
    };
    let mut written = granpack_report::write_selected(out, &results, &info, &scene.outputs.write)
        .map_err(DriverError::Report)?;
    written.push(write_scene(out, scene)?);
    Ok(Outcome::Complete { written, results })
}

/// Write `OUT/scene.toml` (atomically).
fn write_scene(out: &Path, scene: &Scene) -> Result<PathBuf, IoError> {
    let p = out.join(SCENE_FILE);
    granpack_io::write_atomic(&p, scene.to_toml().as_bytes())?;
    Ok(p)
}

/// `git describe --always --dirty` of the source tree, or `unknown`.
fn git_commit() -> String {
    std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}
