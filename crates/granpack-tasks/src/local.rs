//! The plain local runner (`granpack run-tasks DIR --jobs J`): J worker threads take the
//! lowest-numbered unfinished task whose dependency has finished, as Slurm would; the tasks
//! run in this process through [`run_task`], so a local run and a cluster run leave the same
//! directory.

use crate::run::{is_done, run_task};
use crate::{TaskError, read_plan};
use granpack_protocol::JobProgress;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Condvar, Mutex};

#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    Waiting,
    Running,
    Done,
    /// Failed, interrupted, or its dependency did.
    Failed,
}

/// Run every unfinished task of the plan in `plan_dir` on `jobs` worker threads (finished
/// tasks are skipped). A failing task does not stop the independent ones; the tasks that
/// depend on it are not started. Returns the first real error, else the first interruption
/// (when `stop` is set, running tasks checkpoint and no new task starts).
pub fn run_local(
    plan_dir: &Path,
    jobs: usize,
    stop: &AtomicBool,
    progress: &(dyn Fn(&JobProgress) + Sync),
) -> Result<(), TaskError> {
    let plan = read_plan(plan_dir)?;
    let initial: Vec<State> = plan
        .tasks
        .iter()
        .map(|t| {
            if is_done(plan_dir, t) {
                State::Done
            } else {
                State::Waiting
            }
        })
        .collect();
    let state = Mutex::new((initial, Vec::<TaskError>::new()));
    let changed = Condvar::new();
    let worker = || {
        let mut guard = state.lock().unwrap();
        loop {
            let (st, _) = &mut *guard;
            // Tasks whose dependency failed cannot run.
            for t in &plan.tasks {
                if st[t.index] == State::Waiting && t.after.is_some_and(|d| st[d] == State::Failed)
                {
                    st[t.index] = State::Failed;
                }
            }
            let next = plan.tasks.iter().find(|t| {
                st[t.index] == State::Waiting && t.after.is_none_or(|d| st[d] == State::Done)
            });
            match next {
                Some(t) if !stop.load(Ordering::Relaxed) => {
                    let k = t.index;
                    st[k] = State::Running;
                    drop(guard);
                    let r = run_task(plan_dir, k, 1, stop, progress);
                    guard = state.lock().unwrap();
                    let (st, errors) = &mut *guard;
                    match r {
                        Ok(_) => st[k] = State::Done,
                        Err(e) => {
                            st[k] = State::Failed;
                            errors.push(e);
                        }
                    }
                    changed.notify_all();
                }
                _ => {
                    if !st.contains(&State::Running) {
                        changed.notify_all();
                        return;
                    }
                    guard = changed.wait(guard).unwrap();
                }
            }
        }
    };
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(worker);
        }
    });
    let (st, mut errors) = state.into_inner().unwrap();
    errors.sort_by_key(|e| e.is_interrupted());
    match errors.into_iter().next() {
        Some(e) => Err(e),
        None if st.iter().all(|s| *s == State::Done) => Ok(()),
        // Stopped before some tasks started.
        None => Err(TaskError::Protocol {
            index: st.iter().position(|s| *s != State::Done).unwrap_or(0),
            error: granpack_protocol::ProtocolError::Interrupted {
                stage: "not started".into(),
            },
        }),
    }
}
