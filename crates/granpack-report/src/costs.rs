//! Where the time of an ensemble went, read from its job directories: the per-stage logs
//! (`stages.json`: MD steps, wall and thread-CPU seconds of every finished MD stage) and the
//! cycle records (`cycle.json`: the wall seconds of each moduli solve).
//!
//! A job's MD stages fall into three parts: the *assembly* (every stage before the cycle:
//! compression of the gas, changes of μ, C's mixing and recompression), the *loading* branch
//! (cycle states up to the highest pressure) and the *unloading* branch (states at a pressure
//! below one reached before). The event-driven gas set-up is not an MD stage and is not
//! logged (seconds at N = 4000); the moduli solves are logged in wall seconds only.
//!
//! [`ensemble_md`] is `cargo xtask stage-costs`; [`sample`] holds the records and the report of
//! `cargo xtask cost-table` (one sample per protocol, metered stage by stage as it runs).

pub mod sample;

use crate::{ReportError, Result};
use granpack_protocol::CycleRecord;
use granpack_protocol::jobs::{StageEntry, read_stages};
use std::fmt::Write as _;
use std::path::Path;

/// Steps and seconds of a group of MD stages.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Part {
    /// MD stages in the group.
    pub stages: usize,
    /// MD steps.
    pub steps: u64,
    /// Wall seconds.
    pub wall_seconds: f64,
    /// CPU seconds of the job's thread (stages logged without CPU time count 0).
    pub cpu_seconds: f64,
}

impl Part {
    fn add(&mut self, s: &StageEntry) {
        self.stages += 1;
        self.steps += s.steps;
        self.wall_seconds += s.wall_seconds;
        self.cpu_seconds += s.cpu_seconds.unwrap_or(0.0);
    }

    fn merge(&mut self, o: &Part) {
        self.stages += o.stages;
        self.steps += o.steps;
        self.wall_seconds += o.wall_seconds;
        self.cpu_seconds += o.cpu_seconds;
    }

    /// Microseconds of CPU per grain-step (`None` without steps).
    pub fn us_per_grain_step(&self, grains: usize) -> Option<f64> {
        us_per_grain_step(self.cpu_seconds, self.steps, grains)
    }
}

/// Microseconds of CPU per grain-step of `steps` MD steps of `grains` grains that took
/// `cpu_seconds` (`None` without steps or grains).
pub fn us_per_grain_step(cpu_seconds: f64, steps: u64, grains: usize) -> Option<f64> {
    (steps > 0 && grains > 0).then(|| cpu_seconds * 1e6 / (steps as f64 * grains as f64))
}

/// The cost of one job.
#[derive(Debug, Clone, PartialEq)]
pub struct JobCost {
    /// The job's directory name (`A-0`, …).
    pub job: String,
    /// Stages before the cycle.
    pub assembly: Part,
    /// Cycle states up to the highest pressure.
    pub loading: Part,
    /// Cycle states below a pressure reached before.
    pub unloading: Part,
    /// Cycle records written (finished states).
    pub states: usize,
    /// Moduli solves recorded, and their wall seconds.
    pub moduli: (usize, f64),
}

impl JobCost {
    /// Add `o`'s parts, states and moduli solves to this one's.
    fn merge(&mut self, o: &JobCost) {
        self.assembly.merge(&o.assembly);
        self.loading.merge(&o.loading);
        self.unloading.merge(&o.unloading);
        self.states += o.states;
        self.moduli.0 += o.moduli.0;
        self.moduli.1 += o.moduli.1;
    }

    /// The job's MD stages in all.
    pub fn md(&self) -> Part {
        let mut p = self.assembly;
        p.merge(&self.loading);
        p.merge(&self.unloading);
        p
    }
}

/// The pressure in a cycle stage's name (`P: state K at 3.162e5 Pa`), `None` for other stages.
fn state_pressure(name: &str) -> Option<f64> {
    let rest = &name[name.find(": state ")? + ": state ".len()..];
    let p = rest.split(" at ").nth(1)?.strip_suffix(" Pa")?;
    p.parse().ok()
}

/// Sorts a job's logged stages into assembly, loading and unloading.
pub fn job_cost(job: &str, stages: &[StageEntry], records: &[CycleRecord]) -> JobCost {
    let mut c = JobCost {
        job: job.to_string(),
        assembly: Part::default(),
        loading: Part::default(),
        unloading: Part::default(),
        states: records.len(),
        moduli: (0, 0.0),
    };
    let mut p_max = f64::NEG_INFINITY;
    for s in stages {
        match state_pressure(&s.name) {
            None => c.assembly.add(s),
            Some(p) if p < p_max => c.unloading.add(s),
            Some(p) => {
                p_max = p;
                c.loading.add(s)
            }
        }
    }
    for r in records {
        if let Some(m) = &r.moduli {
            c.moduli.0 += 1;
            c.moduli.1 += m.wall_seconds;
        }
    }
    c
}

/// The costs of every job directory under `jobs` (sorted by name; directories without a
/// `stages.json` are skipped).
pub fn ensemble_costs(jobs: &Path) -> Result<Vec<JobCost>> {
    let mut out = Vec::new();
    let entries = std::fs::read_dir(jobs).map_err(|source| ReportError::Io {
        path: jobs.to_path_buf(),
        source,
    })?;
    let mut dirs: Vec<_> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && p.join("stages.json").exists())
        .collect();
    dirs.sort();
    for d in dirs {
        let stages = read_stages(&d)?;
        let cycle = d.join("cycle.json");
        let records: Vec<CycleRecord> = if cycle.exists() {
            granpack_io::read_json(&cycle)?
        } else {
            Vec::new()
        };
        let name = d.file_name().map(|n| n.to_string_lossy().into_owned());
        out.push(job_cost(&name.unwrap_or_default(), &stages, &records));
    }
    Ok(out)
}

/// The stage costs of the ensemble run whose jobs are under `jobs` (finished or not), as
/// `cargo xtask stage-costs` prints them: a title naming the directory, N (from the first job's
/// `job.json`) and the jobs logged, then [`costs_md`]. Reads only; `None` when no job
/// directory has a `stages.json`.
pub fn ensemble_md(jobs: &Path) -> Result<Option<String>> {
    let costs = ensemble_costs(jobs)?;
    let Some(first) = costs.first() else {
        return Ok(None);
    };
    // N and the number of cycle states come from a job's manifest.
    #[derive(serde::Deserialize)]
    struct Manifest {
        assembly: granpack_protocol::AssemblyParams,
        cycle: Option<granpack_protocol::CycleParams>,
    }
    let manifest: Manifest = granpack_io::read_json(&jobs.join(&first.job).join("job.json"))?;
    let grains = manifest.assembly.grains;
    let states = manifest.cycle.map_or(1, |c| c.schedule().len());
    Ok(Some(format!(
        "Stage costs of {} (N = {grains}; {} jobs logged)\n\n{}",
        jobs.display(),
        costs.len(),
        costs_md(&costs, grains, states)
    )))
}

/// A markdown table of the costs: one row per job, a row per protocol (the sum of its jobs)
/// and the total; CPU seconds, µs per grain-step and the share of the total MD CPU.
pub fn costs_md(costs: &[JobCost], grains: usize, total_states: usize) -> String {
    let mut s = String::new();
    let total: f64 = costs.iter().map(|c| c.md().cpu_seconds).sum();
    let share = |x: f64| {
        if total > 0.0 {
            format!("{:.1} %", 100.0 * x / total)
        } else {
            "–".into()
        }
    };
    let cell = |p: &Part| {
        let us = p
            .us_per_grain_step(grains)
            .map_or("–".into(), |u| format!("{u:.3}"));
        format!("{} k / {:.0} / {us}", p.steps / 1000, p.cpu_seconds)
    };
    s.push_str(
        "Each part: k MD steps / CPU-s / µs per grain-step.\n\n\
         | job | states | assembly | loading | unloading | MD CPU-s | share | moduli solves (wall s) |\n\
         |---|---|---|---|---|---|---|---|\n",
    );
    let row = |s: &mut String, name: &str, c: &JobCost, jobs: usize| {
        let md = c.md();
        let _ = writeln!(
            s,
            "| {name} | {}/{} | {} | {} | {} | {:.0} | {} | {} ({:.0}) |",
            c.states,
            jobs * total_states,
            cell(&c.assembly),
            cell(&c.loading),
            cell(&c.unloading),
            md.cpu_seconds,
            share(md.cpu_seconds),
            c.moduli.0,
            c.moduli.1
        );
    };
    let mut groups: Vec<(String, JobCost, usize)> = Vec::new();
    for c in costs {
        row(&mut s, &c.job, c, 1);
        let key = c.job.split('-').next().unwrap_or(&c.job).to_string();
        match groups.iter_mut().find(|(k, _, _)| *k == key) {
            Some((_, g, n)) => {
                *n += 1;
                g.merge(c);
            }
            None => groups.push((key, c.clone(), 1)),
        }
    }
    let mut all: Option<JobCost> = None;
    for (k, g, n) in &groups {
        row(&mut s, &format!("**{k} (all)**"), g, *n);
        match &mut all {
            Some(a) => a.merge(g),
            None => all = Some(g.clone()),
        }
    }
    if let Some(a) = &all {
        row(&mut s, "**all**", a, costs.len());
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage(name: &str, steps: u64, cpu: f64) -> StageEntry {
        StageEntry {
            name: name.into(),
            steps,
            wall_seconds: 2.0 * cpu,
            cpu_seconds: Some(cpu),
        }
    }

    #[test]
    fn stages_are_sorted_into_assembly_loading_and_unloading_by_their_pressure() {
        let stages = [
            stage("A: compress gas, mu=0", 1000, 10.0),
            stage("A: set mu=0.3", 0, 0.0),
            stage("A: state 0 at 1.000e4 Pa", 0, 0.0),
            stage("A: state 1 at 1.000e5 Pa", 100, 1.0),
            stage("A: state 2 at 1.000e6 Pa", 200, 2.0),
            stage("A: state 3 at 1.000e5 Pa", 300, 3.0),
            stage("A: state 4 at 1.000e4 Pa", 400, 4.0),
        ];
        let c = job_cost("A-0", &stages, &[]);
        assert_eq!((c.assembly.stages, c.assembly.steps), (2, 1000));
        assert_eq!((c.loading.stages, c.loading.steps), (3, 300));
        assert_eq!((c.unloading.stages, c.unloading.steps), (2, 700));
        assert_eq!(c.md().cpu_seconds, 20.0);
        assert_eq!(c.md().wall_seconds, 40.0);
        // 10 CPU-s over 1000 steps of 100 grains: 100 µs per grain-step.
        assert_eq!(c.assembly.us_per_grain_step(100), Some(100.0));
        assert_eq!(Part::default().us_per_grain_step(100), None);
    }

    #[test]
    fn names_without_a_state_pressure_are_not_cycle_states() {
        assert_eq!(state_pressure("B: state 3 at 3.162e5 Pa"), Some(3.162e5));
        assert_eq!(state_pressure("C: mix at 1.005"), None);
        assert_eq!(state_pressure("A: state 3 at lots Pa"), None);
        assert_eq!(state_pressure("A: compress gas, mu=0"), None);
    }

    #[test]
    fn the_table_sums_jobs_per_protocol_and_in_all() {
        let a0 = job_cost("A-0", &[stage("A: compress gas, mu=0", 1000, 30.0)], &[]);
        let a1 = job_cost("A-1", &[stage("A: compress gas, mu=0", 1000, 10.0)], &[]);
        let b0 = job_cost("B-0", &[stage("B: state 1 at 1.000e5 Pa", 500, 60.0)], &[]);
        let md = costs_md(&[a0, a1, b0], 100, 17);
        let line = |k: &str| md.lines().find(|l| l.starts_with(k)).unwrap().to_string();
        assert!(line("| **A (all)**").contains("| 0/34 |"), "{md}");
        assert!(line("| **A (all)**").contains("| 40 | 40.0 % |"), "{md}");
        assert!(line("| **B (all)**").contains("| 60 | 60.0 % |"), "{md}");
        assert!(line("| **all**").contains("| 100 | 100.0 % |"), "{md}");
        assert!(line("| A-0").contains("| 30 | 30.0 % |"), "{md}");
    }

    /// `stage-costs` on a synthetic jobs directory: N and the states come from the job's
    /// manifest, the table from its stage log; a directory without logs gives `None`.
    #[test]
    fn the_ensemble_report_reads_n_and_the_states_from_the_manifest() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(ensemble_md(dir.path()).unwrap(), None);
        let job = dir.path().join("A-0");
        std::fs::create_dir(&job).unwrap();
        let stages = [stage("A: compress gas, mu=0", 2000, 50.0)];
        granpack_io::write_json(&job.join("stages.json"), &stages[..]).unwrap();
        let assembly = granpack_protocol::AssemblyParams {
            grains: 250,
            ..Default::default()
        };
        let cycle = granpack_protocol::CycleParams::default();
        let manifest = serde_json::json!({ "assembly": assembly, "cycle": cycle });
        granpack_io::write_json(&job.join("job.json"), &manifest).unwrap();
        let md = ensemble_md(dir.path()).unwrap().unwrap();
        let states = cycle.schedule().len();
        assert!(
            md.starts_with(&format!(
                "Stage costs of {} (N = 250; 1 jobs logged)\n\n",
                dir.path().display()
            )),
            "{md}"
        );
        // 50 CPU-s over 2000 steps of 250 grains: 100 µs per grain-step.
        let line = md.lines().find(|l| l.starts_with("| A-0 |")).unwrap();
        assert!(
            line.contains(&format!("| 0/{states} | 2 k / 50 / 100.000 |")),
            "{line}"
        );
    }
}
