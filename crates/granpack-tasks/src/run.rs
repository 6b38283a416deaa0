//! Running one task, and gathering the tasks' records.
//!
//! A task is the in-process ensemble's job (`granpack_protocol::ensemble`) for one protocol:
//! the same assembly parameters with the sample's seed, the same procedures
//! ([`granpack_protocol::assemble_with`], [`granpack_protocol::vibrate_with`] with the stream
//! `Rng::stream(seed, C)`, [`JobDir::cycle`] continuing the assembly's random stream), the
//! same job-directory code for checkpoints and resume. Only the place differs: C reads its A
//! state from the A task's directory instead of memory, and the state written there is the
//! state (Simulation::from_state continues bit-exactly), so the records are the same bits.
//! The MD driver's results do not depend on the thread count (granpack_md), so a task may use
//! its `--cpus-per-task` threads.

use crate::TaskError;
use crate::plan::{Plan, Task, TaskKind, read_plan};
use granpack_core::Rng;
use granpack_protocol::{
    Assembled, AssemblyParams, CycleParams, JobDir, JobEvent, JobProgress, Protocol, SampleResult,
};
use granpack_report::{RunInfo, RunPiece, pieces};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// The file whose presence marks a finished task (its [`SampleResult`], or for an
/// assembly-only task its assembly record).
pub const RESULT: &str = "result.json";
/// One [`RunPiece`] per invocation that ran the task.
pub const PIECES: &str = pieces::PIECES_FILE;

/// What running a task did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskOutcome {
    /// It ran (from the start or from its checkpoints) and is now finished.
    Finished,
    /// It was finished before; nothing was done.
    AlreadyDone,
}

/// The manifest of a task's job directory: everything its results depend on (the same fields
/// as the in-process ensemble's job manifest).
#[derive(Serialize)]
struct TaskManifest<'a> {
    format: u32,
    protocol: Protocol,
    sample: usize,
    seed: u64,
    assembly: &'a AssemblyParams,
    cycle: &'a Option<CycleParams>,
}

/// The directory of task `t` of the plan in `plan_dir`.
pub fn task_dir(plan_dir: &Path, t: &Task) -> PathBuf {
    plan_dir.join(&t.dir)
}

/// Whether task `t` has finished.
pub fn is_done(plan_dir: &Path, t: &Task) -> bool {
    task_dir(plan_dir, t).join(RESULT).exists()
}

fn open<'s>(
    plan: &Plan,
    plan_dir: &Path,
    t: &Task,
    ap: &AssemblyParams,
    stop: &'s AtomicBool,
) -> Result<JobDir<'s>, TaskError> {
    let manifest = TaskManifest {
        format: 1,
        protocol: t.protocol,
        sample: t.sample,
        seed: ap.seed,
        assembly: ap,
        cycle: &plan.params.cycle,
    };
    let mut meta = BTreeMap::new();
    meta.insert("protocol".to_string(), t.protocol.to_string());
    meta.insert("seed".to_string(), ap.seed.to_string());
    meta.insert(
        "params".to_string(),
        serde_json::to_string(ap).expect("assembly parameters serialize"),
    );
    JobDir::open(&task_dir(plan_dir, t), &manifest, meta, stop).map_err(|error| {
        TaskError::Protocol {
            index: t.index,
            error,
        }
    })
}

/// Run task `index` of the plan in `plan_dir` (see the module doc). A finished task does
/// nothing ([`TaskOutcome::AlreadyDone`]); an interrupted one continues from its checkpoints
/// bit-exactly. When `stop` is set the task checkpoints at its next poll and returns an
/// interrupted [`TaskError::Protocol`]. Each invocation that runs appends a [`RunPiece`] to
/// `tasks/K/pieces.json` (`threads`: the caller's count, for the report).
pub fn run_task(
    plan_dir: &Path,
    index: usize,
    threads: usize,
    stop: &AtomicBool,
    progress: &(dyn Fn(&JobProgress) + Sync),
) -> Result<TaskOutcome, TaskError> {
    let plan = read_plan(plan_dir)?;
    let t = plan.tasks.get(index).ok_or(TaskError::Index {
        index,
        tasks: plan.tasks.len(),
    })?;
    if is_done(plan_dir, t) {
        return Ok(TaskOutcome::AlreadyDone);
    }
    // A C task waits for its A task, and writes nothing before it can start. Finished, not
    // only assembled: the A task's directory is then no one's to write.
    if let Some(dep) = t.after.filter(|&d| !is_done(plan_dir, &plan.tasks[d])) {
        return Err(not_ready(t, dep));
    }
    // The task's directory is locked before its pieces are read: a second invocation of the
    // same task is refused here, and a killed one's piece is appended (`granpack_report::pieces`).
    let dir = task_dir(plan_dir, t);
    std::fs::create_dir_all(&dir).map_err(|error| granpack_io::IoError::Os {
        path: dir.clone(),
        error,
    })?;
    let _lock = granpack_io::lock_dir_unless_read_only(&dir)?;
    let mut pieces = pieces::recorded(&dir)?;
    let commit = plan.meta.commit.as_deref().unwrap_or("unknown");
    let running = pieces::Running::start(&dir, threads, commit)?;
    let result = running.beating(|| {
        run_unfinished(&plan, plan_dir, t, stop, &|jp| {
            running.on_event(jp);
            progress(jp)
        })
    });
    let outcome = match &result {
        Ok(()) => "complete".to_string(),
        Err(TaskError::NotReady { .. }) => {
            running.discard()?;
            return result.map(|()| TaskOutcome::Finished);
        }
        Err(e) if e.is_interrupted() => "interrupted".to_string(),
        Err(e) => format!("failed: {e}"),
    };
    running.finish(&mut pieces, &outcome)?;
    result.map(|()| TaskOutcome::Finished)
}

fn not_ready(t: &Task, needs: usize) -> TaskError {
    TaskError::NotReady {
        index: t.index,
        label: t.label(),
        needs,
    }
}

fn run_unfinished(
    plan: &Plan,
    plan_dir: &Path,
    t: &Task,
    stop: &AtomicBool,
    progress: &(dyn Fn(&JobProgress) + Sync),
) -> Result<(), TaskError> {
    let label = t.label();
    let report = |event: JobEvent| progress(&JobProgress { job: &label, event });
    let in_task = |error| TaskError::Protocol {
        index: t.index,
        error,
    };
    let mut ap = plan.params.assembly.clone();
    ap.seed = t.seed;
    let mut reused = true;
    let a = match t.after {
        None => {
            let mut job = open(plan, plan_dir, t, &ap, stop)?;
            let a = job
                .assembled(|job| {
                    reused = false;
                    job.control(|control| {
                        granpack_protocol::assemble_with(t.protocol, &ap, control, &mut |p| {
                            report(JobEvent::Check(p))
                        })
                    })
                })
                .map_err(in_task)?;
            (a, job)
        }
        Some(dep) => {
            // C: made from the assembled A state of its sample, read from the A task.
            let d = &plan.tasks[dep];
            let a_state = open(plan, plan_dir, d, &ap, stop)?
                .load_assembled()
                .map_err(in_task)?
                .ok_or_else(|| not_ready(t, dep))?;
            let mut job = open(plan, plan_dir, t, &ap, stop)?;
            let c = job
                .assembled(|job| {
                    reused = false;
                    let mut rng = Rng::stream(t.seed, Protocol::C as u64);
                    let mut c = job.control(|control| {
                        granpack_protocol::vibrate_with(
                            &a_state.sim,
                            &ap,
                            &mut rng,
                            control,
                            &mut |p| report(JobEvent::Check(p)),
                        )
                    })?;
                    c.record.total_steps += a_state.record.total_steps;
                    Ok(c)
                })
                .map_err(in_task)?;
            (c, job)
        }
    };
    let (a, mut job): (Assembled, JobDir) = a;
    report(JobEvent::Assembled {
        wall_seconds: a.record.wall_seconds,
        reused,
    });
    let dir = task_dir(plan_dir, t);
    if t.kind == TaskKind::AssemblyOnly {
        granpack_io::write_json(&dir.join(RESULT), &a.record)?;
        report(JobEvent::Done);
        return Ok(());
    }
    let cycle = match &plan.params.cycle {
        None => Vec::new(),
        Some(c) => {
            let states = c.schedule().len();
            job.set_rng(a.rng.clone());
            job.cycle(
                &a.sim,
                t.protocol,
                &ap,
                a.rattler_rule,
                c,
                &mut |p| report(JobEvent::Check(p)),
                &mut |r, reused| {
                    report(JobEvent::State {
                        index: r.index,
                        states,
                        branch: r.branch,
                        wall_seconds: r.record.wall_seconds,
                        reused,
                    })
                },
            )
            .map_err(in_task)?
        }
    };
    let result = SampleResult {
        protocol: t.protocol,
        sample: t.sample,
        seed: t.seed,
        assembly: a.record,
        cycle,
    };
    granpack_io::write_json(&dir.join(RESULT), &result)?;
    report(JobEvent::Done);
    Ok(())
}

/// The gathered records of a finished plan, in the in-process ensemble's order (protocol,
/// then sample). Refused, listing them, while tasks are unfinished.
pub fn gather(plan_dir: &Path) -> Result<Vec<SampleResult>, TaskError> {
    let plan = read_plan(plan_dir)?;
    let samples: Vec<&Task> = plan
        .tasks
        .iter()
        .filter(|t| t.kind == TaskKind::Sample)
        .collect();
    let missing: Vec<usize> = plan
        .tasks
        .iter()
        .filter(|t| !is_done(plan_dir, t))
        .map(|t| t.index)
        .collect();
    if !missing.is_empty() {
        return Err(TaskError::Unfinished(missing));
    }
    let mut all = Vec::new();
    for t in samples {
        let r: SampleResult = granpack_io::read_json(&task_dir(plan_dir, t).join(RESULT))?;
        all.push(r);
    }
    all.sort_by_key(|s| (s.protocol as u8, s.sample));
    Ok(all)
}

/// What the report says about a gathered run: the plan's metadata, and the pieces of all tasks
/// (`wall_seconds` is their sum: the CPU-time-like total, not the elapsed time of the cluster;
/// `threads`: the largest count a piece used).
pub fn run_info(plan_dir: &Path) -> Result<RunInfo, TaskError> {
    let plan = read_plan(plan_dir)?;
    let mut pieces = Vec::new();
    for t in &plan.tasks {
        let path = task_dir(plan_dir, t).join(PIECES);
        if path.exists() {
            let p: Vec<RunPiece> = granpack_io::read_json(&path)?;
            pieces.extend(p);
        }
    }
    let p = &plan.params;
    Ok(RunInfo {
        preset: plan.meta.preset.clone(),
        grains: p.assembly.grains,
        samples: p.samples,
        threads: pieces.iter().map(|x| x.threads).max().unwrap_or(1),
        cores: std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        seed: p.seed,
        wall_seconds: pieces.iter().map(|x| x.wall_seconds).sum(),
        command: plan.meta.command.clone(),
        commit: plan.meta.commit.clone(),
        cycle: p.cycle.clone(),
        pieces,
    })
}
