//! An ensemble as a directory of independent, resumable tasks, so that a batch system (Slurm)
//! or a plain local runner can run the samples of the paper's ensemble — or a sweep many times
//! its size — on as many machines as it has.
//!
//! ```text
//! DIR/plan.json        the Plan: the EnsembleParams, the run's metadata and the task list
//! DIR/tasks/K/         task K's job directory (granpack_protocol::jobs: job.json,
//!                      current.ckpt, stages.json, assembled.ckpt, assembly.json,
//!                      state-NN.ckpt, cycle.json), plus
//! DIR/tasks/K/result.json   the task's SampleResult, written last (its presence = done)
//! DIR/tasks/K/pieces.json   one RunPiece per invocation that ran (wall, CPU, outcome; a
//!                            killed one's from its heartbeat, DIR/tasks/K/running.json)
//! DIR/slurm/           submit.sh, task.sbatch, gather.sbatch (`granpack plan --emit slurm`)
//! DIR/logs/            the Slurm jobs' output (appended across requeues)
//! ```
//!
//! The tasks are the in-process ensemble's jobs ([`granpack_protocol::run_ensemble_in`]) cut
//! at the protocol: one task per protocol × sample, in the order A, B, C, D and samples
//! ascending. A C task is made from the assembled A state of its sample, so it depends on
//! that sample's A task (or, when A is not asked for, on a task that only assembles A and
//! whose record is not gathered). A task is the in-process job's code path on the same
//! parameters and seed, so its records are bit-identical to the in-process ensemble's (the
//! wall-clock fields aside; tested): see [`run::run_task`].

pub mod local;
mod plan;
pub mod run;
pub mod slurm;

pub use plan::{
    PRESET_PAPER, PRESET_QUICK, Plan, Preset, RunMeta, Task, TaskKind, read_plan, write_plan,
};
pub use run::{TaskOutcome, gather, run_info, run_task};

/// Errors of the task path.
#[derive(Debug, thiserror::Error)]
pub enum TaskError {
    /// A parameter of the plan is out of range (bad input: exit status 2).
    #[error(transparent)]
    Param(#[from] granpack_core::ParamError),
    /// The plan directory or its plan.json cannot be used (bad input: exit status 2).
    #[error("{dir}: {what}")]
    Plan {
        /// The plan directory.
        dir: String,
        /// What is wrong.
        what: String,
    },
    /// The task index is not in the plan (bad input: exit status 2).
    #[error("--index {index}: the plan has {tasks} tasks (allowed: 0 to {})", tasks.saturating_sub(1))]
    Index {
        /// The index asked for.
        index: usize,
        /// Tasks in the plan.
        tasks: usize,
    },
    /// A task's dependency has not finished (exit status 3; run the dependency first).
    #[error("task {index} ({label}) needs task {needs} to have finished first")]
    NotReady {
        /// The task.
        index: usize,
        /// Its label (`C#0`).
        label: String,
        /// The task it needs.
        needs: usize,
    },
    /// Tasks whose results `gather` needs have not finished.
    #[error("{} task(s) not finished: {}", .0.len(), list(.0))]
    Unfinished(Vec<usize>),
    /// The procedure failed or was interrupted (see [`granpack_protocol::ProtocolError`]).
    #[error("task {index}: {error}")]
    Protocol {
        /// The task.
        index: usize,
        /// What happened.
        error: granpack_protocol::ProtocolError,
    },
    /// A file could not be read or written.
    #[error(transparent)]
    Io(#[from] granpack_io::IoError),
}

fn list(v: &[usize]) -> String {
    v.iter()
        .map(|k| k.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

impl TaskError {
    /// Whether the task was stopped by a stop request (checkpointed; a rerun resumes it).
    pub fn is_interrupted(&self) -> bool {
        matches!(self, TaskError::Protocol { error, .. } if error.is_interrupted())
    }
}
