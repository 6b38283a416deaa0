//! The plan: what `plan.json` holds, how the task list is made from the ensemble, and the
//! presets of `granpack plan` (the same as `cargo xtask paper-figures`).

use crate::TaskError;
use granpack_core::ParamError;
use granpack_protocol::{AssemblyParams, CycleParams, EnsembleParams, Protocol};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Size presets (the same as `cargo xtask paper-figures --preset`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// N = 400, 3 samples per protocol.
    Quick,
    /// The paper: N = 4000, 5 samples per protocol.
    Paper,
}

/// (grains, samples) of the quick preset (xtask/src/paper.rs chose it by measurement).
pub const PRESET_QUICK: (usize, usize) = (400, 3);
/// (grains, samples) of the paper preset.
pub const PRESET_PAPER: (usize, usize) = (4000, 5);

impl Preset {
    /// (grains, samples) of the preset.
    pub fn size(self) -> (usize, usize) {
        match self {
            Preset::Quick => PRESET_QUICK,
            Preset::Paper => PRESET_PAPER,
        }
    }

    /// The ensemble of the preset with `paper-figures`' overrides (`None` = the preset's
    /// value; the cycle's p_max and rate control default to the paper's).
    pub fn ensemble(
        self,
        grains: Option<usize>,
        samples: Option<usize>,
        protocols: Vec<Protocol>,
        seed: u64,
        cycle: CycleParams,
    ) -> EnsembleParams {
        let (g, s) = self.size();
        let grains = grains.unwrap_or(g);
        EnsembleParams {
            protocols,
            samples: samples.unwrap_or(s),
            seed,
            assembly: AssemblyParams {
                grains,
                seed,
                ..AssemblyParams::default()
            },
            cycle: Some(cycle),
        }
    }
}

/// What the report says about the run (beside the ensemble's parameters).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunMeta {
    /// Preset name, as `paper-figures` writes it (e.g. `quick`, `paper (overridden: ...)`).
    pub preset: String,
    /// The command that made the plan.
    pub command: String,
    /// Commit of the code that made the plan (`None` where unknown).
    #[serde(default)]
    pub commit: Option<String>,
}

/// What a task does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskKind {
    /// Assemble the sample and run its cycle; its SampleResult is gathered.
    Sample,
    /// Only assemble protocol A's state, for the C task of the same sample when A itself is
    /// not asked for (not gathered; the in-process ensemble does the same).
    AssemblyOnly,
}

/// One task of a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Its index K (`granpack task DIR --index K`, the Slurm array index).
    pub index: usize,
    /// Protocol.
    pub protocol: Protocol,
    /// Sample number within the protocol.
    pub sample: usize,
    /// Seed of the sample (`EnsembleParams::seed + sample`; C shares its A sample's).
    pub seed: u64,
    /// What it does.
    pub kind: TaskKind,
    /// The task that must have finished before this one starts (C: the A task of its sample).
    pub after: Option<usize>,
    /// Its directory, relative to the plan directory (`tasks/K`).
    pub dir: String,
}

impl Task {
    /// `A#0`, as the in-process ensemble labels its jobs.
    pub fn label(&self) -> String {
        format!("{}#{}", self.protocol, self.sample)
    }
}

/// The content of `plan.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Format version (1).
    pub format: u32,
    /// The ensemble.
    pub params: EnsembleParams,
    /// The run's metadata for the report.
    pub meta: RunMeta,
    /// The tasks, in index order.
    pub tasks: Vec<Task>,
}

impl Plan {
    /// The plan of an ensemble, validated: protocols not empty and without repeats, at least
    /// one sample, at least 60 grains (the periodic cell must hold them), and the assembly and
    /// cycle parameters' own ranges.
    pub fn new(params: EnsembleParams, meta: RunMeta) -> Result<Plan, TaskError> {
        let p = &params;
        if p.protocols.is_empty() {
            return Err(ParamError::new("protocols", "(none)", "a list of A, B, C, D").into());
        }
        for (i, x) in p.protocols.iter().enumerate() {
            if p.protocols[..i].contains(x) {
                return Err(
                    ParamError::new("protocols", x, "each of A, B, C, D at most once").into(),
                );
            }
        }
        if p.samples == 0 {
            return Err(ParamError::new("samples", 0, "at least 1").into());
        }
        if p.assembly.grains < 60 {
            return Err(ParamError::new("grains", p.assembly.grains, "at least 60").into());
        }
        p.assembly.validate()?;
        if let Some(c) = &p.cycle {
            c.validate()?;
        }
        let tasks = tasks_of(p);
        Ok(Plan {
            format: 1,
            params,
            meta,
            tasks,
        })
    }
}

/// The task list: protocols in the order A, B, C, D, samples ascending within each; A's
/// tasks (or A's assembly-only tasks, when only C asks for them) come first.
fn tasks_of(p: &EnsembleParams) -> Vec<Task> {
    let want = |x: Protocol| p.protocols.contains(&x);
    let mut tasks: Vec<Task> = Vec::new();
    let mut push = |protocol, sample: usize, kind, after| {
        let index = tasks.len();
        tasks.push(Task {
            index,
            protocol,
            sample,
            seed: p.seed + sample as u64,
            kind,
            after,
            dir: format!("tasks/{index}"),
        });
        index
    };
    let mut a_task = Vec::new();
    for protocol in [Protocol::A, Protocol::B, Protocol::C, Protocol::D] {
        for k in 0..p.samples {
            match protocol {
                Protocol::A if want(Protocol::A) => {
                    a_task.push(push(protocol, k, TaskKind::Sample, None))
                }
                Protocol::A if want(Protocol::C) => {
                    a_task.push(push(protocol, k, TaskKind::AssemblyOnly, None))
                }
                Protocol::C if want(Protocol::C) => {
                    push(protocol, k, TaskKind::Sample, Some(a_task[k]));
                }
                Protocol::B | Protocol::D if want(protocol) => {
                    push(protocol, k, TaskKind::Sample, None);
                }
                _ => {}
            }
        }
    }
    tasks
}

/// Write `DIR/plan.json` (creating DIR). A directory that holds the same plan is accepted
/// (planning twice is harmless); one that holds another plan is refused, naming the first
/// field that differs, so that finished tasks are never mixed with other parameters.
pub fn write_plan(dir: &Path, plan: &Plan) -> Result<(), TaskError> {
    let path = dir.join("plan.json");
    let bad = |what: String| TaskError::Plan {
        dir: dir.display().to_string(),
        what,
    };
    if path.exists() {
        let found: serde_json::Value = granpack_io::read_json(&path)?;
        let mut wanted = serde_json::to_value(plan).map_err(|e| bad(e.to_string()))?;
        // The command and commit may change between two plannings of the same ensemble.
        let mut found_cmp = found.clone();
        for v in [&mut found_cmp, &mut wanted] {
            v["meta"] = serde_json::Value::Null;
        }
        if let Some(field) = first_difference("", &found_cmp, &wanted) {
            return Err(bad(format!(
                "holds another plan ({field} differs); use another --out"
            )));
        }
        return Ok(());
    }
    std::fs::create_dir_all(dir).map_err(|e| bad(format!("cannot create the directory: {e}")))?;
    granpack_io::write_json(&path, plan)?;
    Ok(())
}

/// Read `DIR/plan.json`.
pub fn read_plan(dir: &Path) -> Result<Plan, TaskError> {
    let path = dir.join("plan.json");
    if !path.exists() {
        return Err(TaskError::Plan {
            dir: dir.display().to_string(),
            what: "no plan.json (make one with `granpack plan --out DIR`)".into(),
        });
    }
    let plan: Plan = granpack_io::read_json(&path)?;
    if plan.format != 1 {
        return Err(TaskError::Plan {
            dir: dir.display().to_string(),
            what: format!("plan.json format {} (allowed: 1)", plan.format),
        });
    }
    Ok(plan)
}

/// The JSON path of the first place where two values differ.
fn first_difference(path: &str, a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| {
                let null = Value::Null;
                first_difference(
                    &format!("{path}.{k}"),
                    x.get(k).unwrap_or(&null),
                    y.get(k).unwrap_or(&null),
                )
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (u, v))| first_difference(&format!("{path}[{i}]"), u, v)),
        (x, y) if x != y => Some(path.trim_start_matches('.').to_string()),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(protocols: &[Protocol]) -> EnsembleParams {
        Preset::Quick.ensemble(
            Some(60),
            Some(2),
            protocols.to_vec(),
            5,
            CycleParams::default(),
        )
    }

    fn meta() -> RunMeta {
        RunMeta {
            preset: "test".into(),
            command: "test".into(),
            commit: None,
        }
    }

    #[test]
    fn c_tasks_follow_the_a_task_of_their_sample() {
        let plan = Plan::new(params(&[Protocol::D, Protocol::C, Protocol::A]), meta()).unwrap();
        let t: Vec<(String, TaskKind, Option<usize>, u64)> = plan
            .tasks
            .iter()
            .map(|t| (t.label(), t.kind, t.after, t.seed))
            .collect();
        use TaskKind::Sample as S;
        assert_eq!(
            t,
            vec![
                ("A#0".into(), S, None, 5),
                ("A#1".into(), S, None, 6),
                ("C#0".into(), S, Some(0), 5),
                ("C#1".into(), S, Some(1), 6),
                ("D#0".into(), S, None, 5),
                ("D#1".into(), S, None, 6),
            ]
        );
        assert!(
            plan.tasks
                .iter()
                .all(|t| t.dir == format!("tasks/{}", t.index))
        );
        // C without A: A's assembly-only tasks come first.
        let plan = Plan::new(params(&[Protocol::C]), meta()).unwrap();
        let kinds: Vec<_> = plan
            .tasks
            .iter()
            .map(|t| (t.label(), t.kind, t.after))
            .collect();
        assert_eq!(
            kinds,
            vec![
                ("A#0".into(), TaskKind::AssemblyOnly, None),
                ("A#1".into(), TaskKind::AssemblyOnly, None),
                ("C#0".into(), S, Some(0)),
                ("C#1".into(), S, Some(1)),
            ]
        );
    }

    #[test]
    fn bad_ensembles_name_the_field() {
        let cases: [(EnsembleParams, &str); 4] = [
            (params(&[]), "protocols"),
            (params(&[Protocol::A, Protocol::A]), "protocols"),
            (
                EnsembleParams {
                    samples: 0,
                    ..params(&[Protocol::A])
                },
                "samples",
            ),
            (
                Preset::Quick.ensemble(
                    Some(59),
                    None,
                    vec![Protocol::A],
                    1,
                    CycleParams::default(),
                ),
                "grains",
            ),
        ];
        for (p, field) in cases {
            let e = Plan::new(p, meta()).unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
    }

    #[test]
    fn another_plan_in_the_directory_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let plan = Plan::new(params(&[Protocol::A]), meta()).unwrap();
        write_plan(tmp.path(), &plan).unwrap();
        let mut again = plan.clone();
        again.meta.command = "another command".into();
        write_plan(tmp.path(), &again).unwrap();
        assert_eq!(read_plan(tmp.path()).unwrap(), plan);
        let other = Plan::new(params(&[Protocol::D]), meta()).unwrap();
        let e = write_plan(tmp.path(), &other).unwrap_err().to_string();
        assert!(e.contains("params.protocols[0] differs"), "{e}");
    }
}
