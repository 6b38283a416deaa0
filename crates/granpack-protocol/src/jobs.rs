//! Resumable, interruptible jobs: the one home of checkpoint-and-resume for the procedures.
//!
//! A procedure ([`crate::assemble_with`], [`crate::vibrate_with`], [`crate::run_cycle_with`])
//! runs its MD stages through [`crate::equilibrate_with`], which asks a [`StageControl`] at the
//! start of each stage whether it was done before, and polls it for a stop request every
//! 20 equilibrium checks. [`Uninterrupted`] never stops and never skips (the plain functions use
//! it); [`JobDir`] keeps a job's progress in a directory:
//!
//! ```text
//! DIR/job.json        the job's parameters; a rerun with other parameters is refused
//!                     (ProtocolError::OtherRun, naming the first field that differs)
//! DIR/current.ckpt    the latest state: inside a stage (suspended on a stop request) or at
//!                     the end of the last finished stage; metadata stage, status,
//!                     stage_start_steps, stage_steps, wall_seconds, cpu_seconds
//! DIR/stages.json     the finished MD stages: name, steps, wall and CPU seconds (the CPU
//!                     of the job's thread, summed over the pieces of a resumed run)
//! DIR/assembled.ckpt  the assembled state, DIR/assembly.json its record (ensemble jobs)
//! DIR/state-NN.ckpt   one checkpoint per finished cycle state, DIR/cycle.json the records so far
//! DIR/granpack.lock   held (OS advisory lock) while a run has the job open; names the run
//! ```
//!
//! A second run into a job directory that another process holds open is refused
//! ([`granpack_io::IoError::Locked`], naming the first run's pid, host, start time and command).
//! The lock dies with its process (SIGKILL, a Slurm requeue), and a directory this process
//! cannot write to is opened without it (its finished results can still be read).
//!
//! ## Why a resumed job is bit-identical
//! - A stage that is continued starts from the state saved at an equilibrium check, with the
//!   step count at which the stage began: the checks come at the same steps as in an
//!   uninterrupted run, and [`Simulation::from_state`] continues the trajectory bit-exactly.
//! - Whatever a procedure does to its state before a continued or finished stage (a new
//!   target, μ, the cap) is replaced by the saved state, which is the state after those same
//!   deterministic actions in the first run. Event-driven steps (the gas, C's mixing) are
//!   repeated (deterministic, seconds) and their result discarded.
//! - Records read back from JSON are the records written: serde_json parses with
//!   `float_roundtrip` (its default parser is up to 1 ulp off for about 1.3 % of doubles, which
//!   is what made resumed `granpack cycle` records differ in the last digit).
//!
//! Files are written atomically (`granpack-io`), so a SIGKILL at any point leaves either the
//! old or the new version of each file.

use crate::RattlerRule;
use crate::cycle::{CycleParams, CycleRecord, run_cycle_with};
use crate::{Assembled, AssemblyParams, OutputError, Progress, Protocol, ProtocolError, Record};
use granpack_core::Rng;
use granpack_io::{Checkpoint, read_checkpoint, read_json, write_checkpoint, write_json};
use granpack_md::Simulation;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// How an MD stage starts under a [`StageControl`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StageStart {
    /// Run the stage from the given state.
    Fresh,
    /// The state was replaced by one saved inside this stage; continue it.
    Continue {
        /// `Simulation::steps()` when the stage began (the check cadence counts from it).
        stage_start_steps: u64,
        /// Wall seconds already spent in the stage.
        wall_seconds: f64,
    },
    /// The stage was finished before (the state was replaced by its end state if that is the
    /// latest one saved, else a later stage will replace it).
    Finished {
        /// Steps the stage took.
        steps: u64,
        /// Its wall seconds.
        wall_seconds: f64,
    },
}

/// What [`crate::equilibrate_with`] asks about stopping, skipping and saving stages.
pub trait StageControl {
    /// A stage named `stage` (unique within the job) starts; may replace `sim`.
    fn begin(&mut self, stage: &str, sim: &mut Simulation) -> Result<StageStart, ProtocolError>;
    /// Whether the run should stop at this equilibrium check.
    fn stop_requested(&self) -> bool;
    /// Save the state inside `stage` before stopping.
    fn suspend(
        &mut self,
        stage: &str,
        sim: &Simulation,
        stage_start_steps: u64,
        wall_seconds: f64,
    ) -> Result<(), ProtocolError>;
    /// `stage` reached equilibrium after `steps` steps.
    fn finish(
        &mut self,
        stage: &str,
        sim: &Simulation,
        steps: u64,
        wall_seconds: f64,
    ) -> Result<(), ProtocolError>;
}

/// Never stops, never skips, saves nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Uninterrupted;

impl StageControl for Uninterrupted {
    fn begin(&mut self, _: &str, _: &mut Simulation) -> Result<StageStart, ProtocolError> {
        Ok(StageStart::Fresh)
    }
    fn stop_requested(&self) -> bool {
        false
    }
    fn suspend(&mut self, _: &str, _: &Simulation, _: u64, _: f64) -> Result<(), ProtocolError> {
        Ok(())
    }
    fn finish(&mut self, _: &str, _: &Simulation, _: u64, _: f64) -> Result<(), ProtocolError> {
        Ok(())
    }
}

/// One finished MD stage (an entry of `stages.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageEntry {
    /// The stage's name, unique within the job (e.g. `A: state 3 at 3.162e5 Pa`).
    pub name: String,
    /// MD steps the stage took.
    pub steps: u64,
    /// Wall seconds, summed over the pieces of a resumed run.
    pub wall_seconds: f64,
    /// CPU seconds of the job's thread in the stage, summed over the pieces of a resumed run
    /// (absent from older logs and where the thread's CPU time cannot be read).
    #[serde(default)]
    pub cpu_seconds: Option<f64>,
}

/// The finished MD stages logged in a job directory's `stages.json` (empty if none finished).
pub fn read_stages(dir: &Path) -> Result<Vec<StageEntry>, ProtocolError> {
    let path = dir.join(STAGES);
    if !path.exists() {
        return Ok(Vec::new());
    }
    read_json(&path).map_err(out_err)
}

const CURRENT: &str = "current.ckpt";
const STAGES: &str = "stages.json";
const MANIFEST: &str = "job.json";
const ASSEMBLED: &str = "assembled.ckpt";
const ASSEMBLY: &str = "assembly.json";
const CYCLE: &str = "cycle.json";

fn out_err(e: impl Into<OutputError>) -> ProtocolError {
    ProtocolError::Output(e.into())
}

/// The path of cycle state `index`'s checkpoint in a job directory.
pub fn state_path(dir: &Path, index: usize) -> PathBuf {
    dir.join(format!("state-{index:02}.ckpt"))
}

/// The first place where two JSON values differ, as (path, found, wanted).
fn first_difference(
    path: &str,
    found: &serde_json::Value,
    wanted: &serde_json::Value,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    match (found, wanted) {
        (Value::Object(a), Value::Object(b)) => {
            let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                let null = Value::Null;
                first_difference(&p, a.get(k).unwrap_or(&null), b.get(k).unwrap_or(&null))
            })
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => a
            .iter()
            .zip(b)
            .enumerate()
            .find_map(|(i, (x, y))| first_difference(&format!("{path}[{i}]"), x, y)),
        (a, b) if a != b => Some((path.to_string(), a.to_string(), b.to_string())),
        _ => None,
    }
}

/// Refuse `dir` if its manifest differs from `manifest`; write the manifest if there is none.
/// The error names the first field that differs.
pub fn check_manifest(dir: &Path, manifest: &impl Serialize) -> Result<(), ProtocolError> {
    let wanted = serde_json::to_value(manifest).map_err(out_err)?;
    let path = dir.join(MANIFEST);
    if path.exists() {
        let found: serde_json::Value = read_json(&path).map_err(out_err)?;
        if let Some((field, found, wanted)) = first_difference("", &found, &wanted) {
            return Err(ProtocolError::OtherRun {
                dir: dir.display().to_string(),
                field,
                found,
                wanted,
            });
        }
        Ok(())
    } else {
        std::fs::create_dir_all(dir).map_err(|e| out_err(OutputError::create_dir(dir, e)))?;
        write_json(&path, &wanted).map_err(out_err)
    }
}

/// A job's directory: its manifest, its latest state, its finished stages and its results. An
/// in-memory job ([`JobDir::in_memory`]) has no directory: nothing is read or written and it
/// never stops.
pub struct JobDir<'a> {
    dir: Option<PathBuf>,
    stop: Option<&'a AtomicBool>,
    meta: BTreeMap<String, String>,
    rng: Rng,
    stages: Vec<StageEntry>,
    /// Held while the job is open (`None` in memory or in a read-only directory).
    _lock: Option<granpack_io::DirLock>,
}

impl<'a> JobDir<'a> {
    /// Open (or create) the job directory `dir` for a job with parameters `manifest` (refused
    /// with [`ProtocolError::OtherRun`] if the directory holds another job). `meta` goes into
    /// every checkpoint; `stop` is polled at equilibrium checks.
    pub fn open(
        dir: &Path,
        manifest: &impl Serialize,
        meta: BTreeMap<String, String>,
        stop: &'a AtomicBool,
    ) -> Result<Self, ProtocolError> {
        std::fs::create_dir_all(dir).map_err(|e| out_err(OutputError::create_dir(dir, e)))?;
        let lock = granpack_io::lock_dir_unless_read_only(dir).map_err(out_err)?;
        check_manifest(dir, manifest)?;
        let stages = read_stages(dir)?;
        Ok(Self {
            dir: Some(dir.to_path_buf()),
            stop: Some(stop),
            meta,
            rng: Rng::new(0),
            stages,
            _lock: lock,
        })
    }

    /// A job without a directory.
    pub fn in_memory() -> Self {
        Self {
            dir: None,
            stop: None,
            meta: BTreeMap::new(),
            rng: Rng::new(0),
            stages: Vec::new(),
            _lock: None,
        }
    }

    /// The directory (`None` in memory).
    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    /// The random stream saved with the following checkpoints.
    pub fn set_rng(&mut self, rng: Rng) {
        self.rng = rng;
    }

    fn checkpoint(&self, sim: &Simulation, extra: &[(&str, String)]) -> Checkpoint {
        let mut meta = self.meta.clone();
        for (k, v) in extra {
            meta.insert(k.to_string(), v.clone());
        }
        Checkpoint {
            state: sim.state().clone(),
            rng: self.rng.clone(),
            meta,
        }
    }

    fn write_current(
        &self,
        stage: &str,
        status: &str,
        sim: &Simulation,
        numbers: (u64, u64, f64, Option<f64>),
    ) -> Result<(), ProtocolError> {
        let Some(dir) = &self.dir else { return Ok(()) };
        let (start, steps, wall, cpu) = numbers;
        let mut meta = vec![
            ("stage", stage.to_string()),
            ("status", status.to_string()),
            ("stage_start_steps", start.to_string()),
            ("stage_steps", steps.to_string()),
            ("wall_seconds", wall.to_string()),
        ];
        if let Some(cpu) = cpu {
            meta.push(("cpu_seconds", cpu.to_string()));
        }
        let c = self.checkpoint(sim, &meta);
        write_checkpoint(&dir.join(CURRENT), &c).map_err(out_err)
    }

    /// The assembled state saved by [`JobDir::save_assembled`], if any.
    pub fn load_assembled(&self) -> Result<Option<Assembled>, ProtocolError> {
        let Some(dir) = &self.dir else {
            return Ok(None);
        };
        let (ckpt, rec) = (dir.join(ASSEMBLED), dir.join(ASSEMBLY));
        if !(ckpt.exists() && rec.exists()) {
            return Ok(None);
        }
        let c = read_checkpoint(&ckpt).map_err(out_err)?;
        let record: Record = read_json(&rec).map_err(out_err)?;
        let sim = Simulation::from_state(c.state)?;
        Ok(Some(Assembled {
            sim,
            // A checkpoint without the key was written frictionless (the former `== "true"`).
            rattler_rule: RattlerRule::from_meta_value(
                c.meta.get(RattlerRule::META_KEY).map(String::as_str),
            )
            .unwrap_or(RattlerRule::Frictionless),
            record,
            rng: c.rng,
        }))
    }

    /// Save an assembled state and its record.
    pub fn save_assembled(&self, a: &Assembled) -> Result<(), ProtocolError> {
        let Some(dir) = &self.dir else { return Ok(()) };
        let mut c = self.checkpoint(
            &a.sim,
            &[(RattlerRule::META_KEY, a.rattler_rule.meta_value())],
        );
        c.rng = a.rng.clone();
        write_checkpoint(&dir.join(ASSEMBLED), &c).map_err(out_err)?;
        write_json(&dir.join(ASSEMBLY), &a.record).map_err(out_err)
    }

    /// The assembled state of the job: loaded if it was saved, else made by `make` (under this
    /// job's control) and saved.
    pub fn assembled(
        &mut self,
        make: impl FnOnce(&mut Self) -> Result<Assembled, ProtocolError>,
    ) -> Result<Assembled, ProtocolError> {
        if let Some(a) = self.load_assembled()? {
            return Ok(a);
        }
        let a = make(self)?;
        self.save_assembled(&a)?;
        Ok(a)
    }

    /// The cycle records saved so far (`cycle.json`).
    pub fn cycle_records(&self) -> Result<Vec<CycleRecord>, ProtocolError> {
        match &self.dir {
            Some(dir) if dir.join(CYCLE).exists() => read_json(&dir.join(CYCLE)).map_err(out_err),
            _ => Ok(Vec::new()),
        }
    }

    /// Run or resume the cycle from `start` (the state the cycle starts from, used when no
    /// cycle state was saved yet): it continues after the last saved cycle state, saving each
    /// new state as `state-NN.ckpt` and its record in `cycle.json`. `on_record` sees every
    /// record, old ones first (`true` = read back from the directory). Returns all records.
    pub fn cycle(
        &mut self,
        start: &Simulation,
        protocol: Protocol,
        assembly: &AssemblyParams,
        rattler_rule: RattlerRule,
        params: &CycleParams,
        progress: &mut dyn FnMut(&Progress),
        on_record: &mut dyn FnMut(&CycleRecord, bool),
    ) -> Result<Vec<CycleRecord>, ProtocolError> {
        let records = self.cycle_records()?;
        let total = params.schedule().len();
        if records.len() > total || records.iter().enumerate().any(|(k, r)| r.index != k) {
            return Err(out_err(OutputError::CycleMismatch {
                dir: self.dir.clone().unwrap_or_default(),
                states: total,
            }));
        }
        for r in &records {
            on_record(r, true);
        }
        if records.len() == total {
            return Ok(records);
        }
        let mut sim = match (records.last(), &self.dir) {
            (Some(last), Some(dir)) => {
                let c = read_checkpoint(&state_path(dir, last.index)).map_err(out_err)?;
                Simulation::from_state(c.state)?
            }
            _ => start.clone(),
        };
        let start_index = records.len();
        let this = &*self;
        let mut all = records;
        let mut on_state = |s: &Simulation, r: &CycleRecord| -> Result<(), ProtocolError> {
            if let Some(dir) = &this.dir {
                // The rattler rule this state was measured with (A switches to the frictional
                // rule after its assembled state), for `granpack inspect` and `moduli`.
                let rule = RattlerRule::of_min_contacts(r.record.measurements.rattler_min_contacts);
                let c = this.checkpoint(s, &[(RattlerRule::META_KEY, rule.meta_value())]);
                write_checkpoint(&state_path(dir, r.index), &c).map_err(out_err)?;
                all.push(r.clone());
                write_json(&dir.join(CYCLE), &all).map_err(out_err)?;
            } else {
                all.push(r.clone());
            }
            on_record(r, false);
            Ok(())
        };
        let mut control = JobControl {
            job: this,
            stages: this.stages.clone(),
            cpu: StageCpu::default(),
        };
        let result = run_cycle_with(
            &mut sim,
            protocol,
            assembly,
            rattler_rule,
            params,
            start_index,
            &mut control,
            progress,
            &mut on_state,
        );
        self.stages = control.stages;
        result?;
        Ok(all)
    }

    /// Run `f` with this job as the [`StageControl`] of its MD stages.
    pub fn control<T>(
        &mut self,
        f: impl FnOnce(&mut dyn StageControl) -> Result<T, ProtocolError>,
    ) -> Result<T, ProtocolError> {
        let mut control = JobControl {
            job: &*self,
            stages: self.stages.clone(),
            cpu: StageCpu::default(),
        };
        let r = f(&mut control);
        self.stages = control.stages;
        r
    }
}

/// The [`StageControl`] of a [`JobDir`] (a borrow of it plus its stage log).
struct JobControl<'j, 'a> {
    job: &'j JobDir<'a>,
    stages: Vec<StageEntry>,
    cpu: StageCpu,
}

/// CPU meter of the running stage: seconds carried over from earlier pieces and the thread's
/// CPU time when this piece of the stage began (`None`: not measurable).
#[derive(Debug, Clone, Copy, Default)]
struct StageCpu {
    carried: f64,
    at_begin: Option<f64>,
}

impl StageCpu {
    fn start(carried: f64) -> Self {
        StageCpu {
            carried,
            at_begin: granpack_core::cpu::thread_cpu_seconds(),
        }
    }

    fn so_far(&self) -> Option<f64> {
        let t0 = self.at_begin?;
        Some(self.carried + granpack_core::cpu::thread_cpu_seconds()? - t0)
    }
}

impl StageControl for JobControl<'_, '_> {
    fn begin(&mut self, stage: &str, sim: &mut Simulation) -> Result<StageStart, ProtocolError> {
        let Some(dir) = &self.job.dir else {
            return Ok(StageStart::Fresh);
        };
        let current = dir.join(CURRENT);
        if current.exists() {
            let c = read_checkpoint(&current).map_err(out_err)?;
            if c.meta.get("stage").map(String::as_str) == Some(stage) {
                let num = |k: &str| -> Result<f64, ProtocolError> {
                    c.meta
                        .get(k)
                        .and_then(|v| v.parse::<f64>().ok())
                        .ok_or_else(|| {
                            out_err(OutputError::MissingMeta {
                                path: current.clone(),
                                key: k.to_string(),
                            })
                        })
                };
                let (start, steps, wall) = (
                    num("stage_start_steps")? as u64,
                    num("stage_steps")? as u64,
                    num("wall_seconds")?,
                );
                let cpu = c
                    .meta
                    .get("cpu_seconds")
                    .and_then(|v| v.parse::<f64>().ok());
                let finished = c.meta.get("status").map(String::as_str) == Some("finished");
                *sim = Simulation::from_state(c.state)?;
                if finished {
                    self.log(stage, steps, wall, cpu)?;
                    return Ok(StageStart::Finished {
                        steps,
                        wall_seconds: wall,
                    });
                }
                self.cpu = StageCpu::start(cpu.unwrap_or(0.0));
                return Ok(StageStart::Continue {
                    stage_start_steps: start,
                    wall_seconds: wall,
                });
            }
        }
        if let Some(e) = self.stages.iter().find(|e| e.name == stage) {
            return Ok(StageStart::Finished {
                steps: e.steps,
                wall_seconds: e.wall_seconds,
            });
        }
        self.cpu = StageCpu::start(0.0);
        Ok(StageStart::Fresh)
    }

    fn stop_requested(&self) -> bool {
        self.job.stop.is_some_and(|s| s.load(Ordering::Relaxed))
    }

    fn suspend(
        &mut self,
        stage: &str,
        sim: &Simulation,
        stage_start_steps: u64,
        wall_seconds: f64,
    ) -> Result<(), ProtocolError> {
        let steps = sim.steps() - stage_start_steps;
        self.job.write_current(
            stage,
            "running",
            sim,
            (stage_start_steps, steps, wall_seconds, self.cpu.so_far()),
        )
    }

    fn finish(
        &mut self,
        stage: &str,
        sim: &Simulation,
        steps: u64,
        wall_seconds: f64,
    ) -> Result<(), ProtocolError> {
        let cpu = self.cpu.so_far();
        self.job.write_current(
            stage,
            "finished",
            sim,
            (sim.steps() - steps, steps, wall_seconds, cpu),
        )?;
        self.log(stage, steps, wall_seconds, cpu)
    }
}

impl JobControl<'_, '_> {
    fn log(
        &mut self,
        stage: &str,
        steps: u64,
        wall_seconds: f64,
        cpu_seconds: Option<f64>,
    ) -> Result<(), ProtocolError> {
        if self.stages.iter().any(|e| e.name == stage) {
            return Ok(());
        }
        self.stages.push(StageEntry {
            name: stage.to_string(),
            steps,
            wall_seconds,
            cpu_seconds,
        });
        match &self.job.dir {
            Some(dir) => write_json(&dir.join(STAGES), &self.stages).map_err(out_err),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manifest_difference_names_the_field() {
        let a = serde_json::json!({"assembly": {"grains": 400, "md": {"check_interval": 50}}, "samples": 3});
        let b = serde_json::json!({"assembly": {"grains": 200, "md": {"check_interval": 50}}, "samples": 3});
        assert_eq!(
            first_difference("", &a, &b),
            Some(("assembly.grains".into(), "400".into(), "200".into()))
        );
        assert_eq!(first_difference("", &a, &a), None);
        let c = serde_json::json!({"protocols": ["A", "B"]});
        let d = serde_json::json!({"protocols": ["A", "C"]});
        assert_eq!(
            first_difference("", &c, &d).unwrap().0,
            "protocols[1]".to_string()
        );
    }

    #[test]
    fn another_run_in_the_directory_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("job");
        check_manifest(&d, &serde_json::json!({"grains": 60})).unwrap();
        check_manifest(&d, &serde_json::json!({"grains": 60})).unwrap();
        let e = check_manifest(&d, &serde_json::json!({"grains": 80})).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(&e, ProtocolError::OtherRun { field, .. } if field == "grains"),
            "{msg}"
        );
        assert!(msg.contains("60 there, 80 now"), "{msg}");
    }

    #[test]
    fn a_job_directory_held_by_another_run_is_refused_and_an_old_one_opens() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("job");
        let stop = AtomicBool::new(false);
        let manifest = serde_json::json!({"grains": 60});
        // An old job directory (no lock file) opens, and its lock is released with the job.
        check_manifest(&d, &manifest).unwrap();
        let job = JobDir::open(&d, &manifest, BTreeMap::new(), &stop).unwrap();
        drop(job);
        // Another open file description holding the lock stands for another process.
        let other = std::fs::File::open(d.join(granpack_io::LOCK_FILE)).unwrap();
        other.try_lock().unwrap();
        let e = JobDir::open(&d, &manifest, BTreeMap::new(), &stop)
            .err()
            .expect("refused while held")
            .to_string();
        assert!(
            e.contains("another granpack run is using this directory"),
            "{e}"
        );
        drop(other);
        JobDir::open(&d, &manifest, BTreeMap::new(), &stop).unwrap();
    }
}
