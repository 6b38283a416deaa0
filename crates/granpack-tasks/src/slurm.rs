//! The Slurm scripts of a plan (`granpack plan --emit slurm`): `DIR/slurm/submit.sh` submits
//!
//! 1. a job array over the tasks that depend on nothing (array index = task index K),
//! 2. if the plan has C tasks, a second array whose index is the K of the A task each C task
//!    follows, with `--dependency=aftercorr` on the first array: element j starts when element
//!    j of the first array (A's task of the same sample) has finished successfully, so a C
//!    task waits only for its own A task; the script runs task `j + OFFSET` (OFFSET: C's
//!    index minus its A task's, the same for every sample by the plan's order),
//! 3. a gather job with `--dependency=afterok` on every element of both arrays. Not on the
//!    arrays as wholes: Slurm (22.05) remembers that an element of an array failed, so an
//!    `afterok:ARRAY` never becomes satisfied once a task was stopped by SIGTERM, even after
//!    the requeued task succeeds; the per-element form is evaluated on each element's latest
//!    run (found with the requeue test on a real cluster).
//!
//! Each array element is one task in a job step (`srun`, so that `scancel --signal` and the
//! `--signal` warning reach it), with `--requeue`, `--signal=TERM@S` (the task checkpoints
//! and exits with [`EXIT_INTERRUPTED`] before the time limit kills it), `--cpus-per-task`, and
//! logs opened in append mode so a requeued task adds to its log.

use crate::TaskError;
use crate::plan::Plan;
use std::path::{Path, PathBuf};

/// Exit status of a task stopped by SIGTERM (128 + 15): its checkpoints are written; `task.sbatch`
/// requeues it, and a rerun continues.
pub const EXIT_INTERRUPTED: u8 = 143;
/// Exit status of a task stopped by SIGINT (128 + 2), otherwise as [`EXIT_INTERRUPTED`].
pub const EXIT_INTERRUPTED_INT: u8 = 130;
/// Exit status of a task whose dependency has not finished.
pub const EXIT_NOT_READY: u8 = 3;

/// Options of the emitted scripts.
#[derive(Debug, Clone, PartialEq)]
pub struct SlurmOptions {
    /// At most this many tasks of an array run at once (`--array=...%N`; default: no limit).
    pub throttle: Option<usize>,
    /// CPUs per task, which the task uses as threads (default: 1).
    pub cpus_per_task: usize,
    /// Seconds before the time limit at which Slurm sends SIGTERM (default: 120).
    pub signal_seconds: u64,
}

impl Default for SlurmOptions {
    fn default() -> Self {
        SlurmOptions {
            throttle: None,
            cpus_per_task: 1,
            signal_seconds: 120,
        }
    }
}

/// `0-3,6,8-9` for the sorted indices.
fn ranges(v: &[usize]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < v.len() {
        let mut j = i;
        while j + 1 < v.len() && v[j + 1] == v[j] + 1 {
            j += 1;
        }
        out.push(if j == i {
            v[i].to_string()
        } else {
            format!("{}-{}", v[i], v[j])
        });
        i = j + 1;
    }
    out.join(",")
}

/// `0 1 4` for the indices.
fn spaced(v: &[usize]) -> String {
    v.iter()
        .map(|k| k.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}

/// Single-quote for the shell.
fn quote(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

/// Write `slurm/submit.sh`, `slurm/task.sbatch` and `slurm/gather.sbatch` into the plan
/// directory `dir` (absolute: the jobs may start elsewhere), calling `binary` (absolute).
/// Returns the files written.
pub fn write_scripts(
    dir: &Path,
    plan: &Plan,
    binary: &Path,
    opt: &SlurmOptions,
) -> Result<Vec<PathBuf>, TaskError> {
    if !dir.is_absolute() || !binary.is_absolute() {
        return Err(TaskError::Plan {
            dir: dir.display().to_string(),
            what: format!(
                "the Slurm scripts need absolute paths (binary {})",
                binary.display()
            ),
        });
    }
    if opt.cpus_per_task == 0 {
        return Err(granpack_core::ParamError::new("cpus-per-task", 0, "at least 1").into());
    }
    if opt.throttle == Some(0) {
        return Err(granpack_core::ParamError::new("throttle", 0, "at least 1").into());
    }
    let first: Vec<usize> = plan
        .tasks
        .iter()
        .filter(|t| t.after.is_none())
        .map(|t| t.index)
        .collect();
    let follows: Vec<(usize, usize)> = plan
        .tasks
        .iter()
        .filter_map(|t| t.after.map(|d| (d, t.index)))
        .collect();
    let offset = follows.first().map(|(d, k)| k - d);
    assert!(
        follows.iter().all(|(d, k)| Some(k - d) == offset),
        "the plan's order puts every C task at the same distance from its A task"
    );
    let throttle = opt.throttle.map(|n| format!("%{n}")).unwrap_or_default();
    let (d, b) = (quote(dir), quote(binary));
    let task = format!(
        r#"#!/bin/bash
# One task of the granpack plan in {dir}: task K = SLURM_ARRAY_TASK_ID + $1.
# Its job directory is tasks/K/; a finished task does nothing, an interrupted one resumes.
# Exit status 0: finished; {EXIT_INTERRUPTED}: stopped by SIGTERM, checkpointed, and requeued
# by this script; 2: bad plan or index; {EXIT_NOT_READY}: its dependency has not finished;
# 1: failed.
#SBATCH --job-name=granpack-task
#SBATCH --requeue
#SBATCH --signal=TERM@{signal}
#SBATCH --cpus-per-task={cpus}
#SBATCH --ntasks=1
#SBATCH --open-mode=append
set -u
srun --ntasks=1 --cpus-per-task="${{SLURM_CPUS_PER_TASK:-1}}" \
  {b} task {d} --index "$((SLURM_ARRAY_TASK_ID + ${{1:-0}}))"
code=$?
if [ "$code" -eq {EXIT_INTERRUPTED} ]; then
  # The step was stopped by SIGTERM (the time-limit warning, scancel --signal=TERM) and has
  # checkpointed: requeue this element while it still runs, so that it never ends FAILED and
  # the jobs that depend on it (its C task, the gather job) keep waiting for its next run.
  echo "granpack-task: stopped by SIGTERM and checkpointed; requeued"
  scontrol requeue "${{SLURM_ARRAY_JOB_ID}}_${{SLURM_ARRAY_TASK_ID}}"
fi
exit "$code"
"#,
        dir = dir.display(),
        signal = opt.signal_seconds,
        cpus = opt.cpus_per_task,
    );
    let gather = format!(
        r#"#!/bin/bash
# Gather the granpack plan in {dir}: Table 1, figures, records and REPORT.md into it.
#SBATCH --job-name=granpack-gather
#SBATCH --ntasks=1
#SBATCH --open-mode=append
exec {b} gather {d}
"#,
        dir = dir.display()
    );
    let logs = dir.join("logs");
    let second = match offset {
        None => String::new(),
        Some(off) => {
            let ids: Vec<usize> = follows.iter().map(|(d, _)| *d).collect();
            format!(
                r#"# Tasks {c}, each after the task {off} places before it (aftercorr: element j after element j).
after=$(sbatch --parsable --array={ids}{throttle} --dependency=aftercorr:"$first" \
  --output={l}/task-%a+{off}.log "$here/task.sbatch" {off})
for j in {ids_sp}; do deps="$deps:${{after}}_$j"; done
"#,
                c = ranges(&follows.iter().map(|(_, k)| *k).collect::<Vec<_>>()),
                ids = ranges(&ids),
                ids_sp = spaced(&ids),
                l = quote(&logs),
            )
        }
    };
    let submit = format!(
        r#"#!/bin/bash
# Submit the granpack plan in {dir} to Slurm; prints the job ids (tasks, [C tasks,] gather).
# Extra sbatch options (partition, account, time limit) can be given through sbatch's input
# environment variables (SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_TIMELIMIT, ...).
set -euo pipefail
here={s}
mkdir -p {l}
# Tasks {a}: independent of each other.
first=$(sbatch --parsable --array={a}{throttle} --output={l}/task-%a.log "$here/task.sbatch" 0)
# The gather job waits for every element (afterok on each: see docs/cluster.md).
deps=""
for k in {first_sp}; do deps="$deps:${{first}}_$k"; done
{second}gather=$(sbatch --parsable --dependency="afterok$deps" --output={l}/gather.log "$here/gather.sbatch")
echo "$first ${{after:-}} $gather"
"#,
        dir = dir.display(),
        s = quote(&dir.join("slurm")),
        l = quote(&logs),
        a = ranges(&first),
        first_sp = spaced(&first),
    );
    let sdir = dir.join("slurm");
    std::fs::create_dir_all(&sdir).map_err(|e| TaskError::Plan {
        dir: dir.display().to_string(),
        what: format!("cannot create slurm/: {e}"),
    })?;
    let mut written = Vec::new();
    for (name, text) in [
        ("task.sbatch", task),
        ("gather.sbatch", gather),
        ("submit.sh", submit),
    ] {
        let p = sdir.join(name);
        granpack_io::write_atomic(&p, text.as_bytes())?;
        written.push(p);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_compress_runs() {
        assert_eq!(ranges(&[0, 1, 2, 3, 6, 8, 9]), "0-3,6,8-9");
        assert_eq!(ranges(&[4]), "4");
        assert_eq!(ranges(&[]), "");
    }
}
