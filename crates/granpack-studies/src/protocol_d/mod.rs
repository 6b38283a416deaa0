//! The runs of protocol D's assembly sweep (`cargo xtask protocol-d`): what moves protocol D's
//! packing fraction and coordination. The paper says only "directly compressing the granular
//! gas ... with μ = 0.3"; the sweep assembles D at N = 1000 (3 seeds) for settings the paper
//! leaves open, one factor at a time around the defaults ([`grid`]): the inertia-number cap of
//! the assembly, the contact damping ζ during the compression and a gas that keeps its
//! event-driven velocities, plus combined corners. Each run is appended to `runs.csv` as it
//! finishes; runs already in it are skipped, so an interrupted sweep resumes. The table and
//! the figure are `granpack_report::protocol_d`.
//!
//! Each run is serial inside (`parallel_threshold = usize::MAX`); runs go in parallel on a
//! rayon pool. CPU seconds are the run's thread CPU time
//! (`granpack_core::cpu::thread_cpu_seconds`, on-CPU nanoseconds), which a loaded machine
//! does not inflate the way it inflates wall time.

mod error;

pub use error::ProtocolDError;
pub use granpack_report::protocol_d::{Run, Setting, grid};

use granpack_protocol::{AssemblyParams, Protocol, assemble};
use granpack_report::protocol_d::{HEADER, csv_line, parse_csv};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Mutex;

/// The sweep: size, seeds, workers and which settings.
#[derive(Debug, Clone, PartialEq)]
pub struct ProtocolDPlan {
    /// Grains N per run (default: 1000).
    pub grains: usize,
    /// Seeds per setting: `seed`, `seed + 1`, … (default: 3).
    pub seeds: u64,
    /// First seed (default: 1).
    pub seed: u64,
    /// Worker threads; `None`: the available cores (default: `None`).
    pub threads: Option<usize>,
    /// Run only the settings with these labels; empty: all (default: empty).
    pub only: Vec<String>,
    /// Seeds for the settings with I_max < 2·10⁻⁴ (about ten times the cost of the others);
    /// `None`: `seeds` (default: `None`).
    pub slow_seeds: Option<u64>,
}

impl Default for ProtocolDPlan {
    fn default() -> Self {
        ProtocolDPlan {
            grains: 1000,
            seeds: 3,
            seed: 1,
            threads: None,
            only: Vec::new(),
            slow_seeds: None,
        }
    }
}

impl ProtocolDPlan {
    /// The settings to run: the grid, or its `only` part. Refuses sizes, seed counts and labels
    /// the sweep cannot run.
    pub fn settings(&self) -> Result<Vec<Setting>, ProtocolDError> {
        let bad = |field, value: String, allowed| ProtocolDError::Plan {
            field,
            value,
            allowed,
        };
        if self.grains < 2 {
            return Err(bad("grains", self.grains.to_string(), "≥ 2"));
        }
        if self.seeds == 0 {
            return Err(bad("seeds", "0".into(), "≥ 1"));
        }
        if self.slow_seeds == Some(0) {
            return Err(bad("slow_seeds", "0".into(), "≥ 1"));
        }
        let mut g = grid();
        if !self.only.is_empty() {
            if let Some(unknown) = self.only.iter().find(|l| !g.iter().any(|s| &s.label == *l)) {
                return Err(ProtocolDError::UnknownSetting(unknown.clone()));
            }
            g.retain(|s| self.only.contains(&s.label));
        }
        Ok(g)
    }

    /// The (setting, seed) runs of `settings` not yet in `done`, the slow ones first (so that
    /// the workers finish together).
    pub fn jobs(&self, settings: &[Setting], done: &[Run]) -> Vec<(Setting, u64)> {
        let mut jobs = Vec::new();
        for s in settings {
            let seeds = if s.cap < 2e-4 {
                self.slow_seeds.unwrap_or(self.seeds)
            } else {
                self.seeds
            };
            for k in 0..seeds {
                let seed = self.seed + k;
                let have = done
                    .iter()
                    .any(|r| r.label == s.label && r.seed == seed && r.grains == self.grains);
                if !have {
                    jobs.push((s.clone(), seed));
                }
            }
        }
        jobs.sort_by(|a, b| a.0.cap.total_cmp(&b.0.cap));
        jobs
    }
}

/// Assemble protocol D with setting `s` (serial inside) and measure it; a failed assembly is a
/// run with NaN measurements and the error as its stop.
pub fn run_one(s: &Setting, grains: usize, seed: u64) -> Run {
    let mut p = AssemblyParams {
        grains,
        seed,
        assembly_inertia: s.cap,
        gas_velocities: s.gas,
        assembly_damping_ratio: Some(s.zeta),
        ..AssemblyParams::default()
    };
    p.md.parallel_threshold = usize::MAX; // parallel across runs, serial inside
    let c0 = granpack_core::cpu::thread_cpu_seconds();
    let out = assemble(Protocol::D, &p, &mut |_| {});
    let cpu_s = match (c0, granpack_core::cpu::thread_cpu_seconds()) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    match out {
        Ok(a) => {
            let m = &a.record.measurements;
            Run {
                label: s.label.clone(),
                grains,
                seed,
                phi: m.packing_fraction,
                z_star: m.backbone_coordination,
                f0: m.rattler_fraction,
                steps: a.record.total_steps,
                cpu_s,
                stop: a.record.stop_reason.to_string(),
            }
        }
        Err(e) => Run {
            label: s.label.clone(),
            grains,
            seed,
            phi: f64::NAN,
            z_star: f64::NAN,
            f0: f64::NAN,
            steps: 0,
            cpu_s,
            stop: e.to_string(),
        },
    }
}

/// The runs already in `csv` (none if the file does not exist).
pub fn read_runs(csv: &Path) -> Result<Vec<Run>, ProtocolDError> {
    match std::fs::read_to_string(csv) {
        Ok(t) => Ok(parse_csv(&t)?),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(source) => Err(ProtocolDError::Io {
            path: csv.to_path_buf(),
            source,
        }),
    }
}

/// Run `jobs` on `threads` workers, appending each finished run to `csv` (rewritten
/// atomically) and passing it to `progress`; returns every run in `csv` at the end.
pub fn run(
    plan: &ProtocolDPlan,
    jobs: &[(Setting, u64)],
    csv: &Path,
    progress: &(dyn Fn(&Run) + Sync),
) -> Result<Vec<Run>, ProtocolDError> {
    let threads = plan.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let settings: BTreeMap<String, Setting> =
        grid().into_iter().map(|s| (s.label.clone(), s)).collect();
    let lines = Mutex::new(std::fs::read_to_string(csv).unwrap_or_else(|_| format!("{HEADER}\n")));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let grains = plan.grains;
    let results: Vec<Result<(), ProtocolDError>> = pool.install(|| {
        jobs.par_iter()
            .map(|(s, seed)| {
                let r = run_one(s, grains, *seed);
                progress(&r);
                // A worker that panicked while holding the lock left whole lines only.
                let mut text = lines.lock().unwrap_or_else(|p| p.into_inner());
                text.push_str(&csv_line(&r, &settings[&s.label]));
                text.push('\n');
                granpack_io::write_atomic(csv, text.as_bytes())?;
                Ok(())
            })
            .collect()
    });
    results.into_iter().collect::<Result<Vec<()>, _>>()?;
    read_runs(csv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_plan_refuses_bad_values_and_lists_the_missing_runs_slow_first() {
        let plan = ProtocolDPlan::default();
        assert_eq!(plan.settings().unwrap(), grid());
        let only = ProtocolDPlan {
            only: vec!["nope".into()],
            ..ProtocolDPlan::default()
        };
        assert!(matches!(only.settings(), Err(ProtocolDError::UnknownSetting(l)) if l == "nope"));
        let zero = ProtocolDPlan {
            seeds: 0,
            ..ProtocolDPlan::default()
        };
        assert!(matches!(
            zero.settings(),
            Err(ProtocolDError::Plan { field: "seeds", .. })
        ));
        let g = grid();
        let slow = ProtocolDPlan {
            slow_seeds: Some(1),
            ..ProtocolDPlan::default()
        };
        let done = vec![Run {
            label: g[1].label.clone(),
            grains: 1000,
            seed: 1,
            phi: 0.6,
            z_star: 4.6,
            f0: 0.1,
            steps: 1,
            cpu_s: 1.0,
            stop: "equilibrium".into(),
        }];
        let jobs = slow.jobs(&g[..2], &done);
        // g[0] (I_max = 1e-4) with one slow seed, g[1] with seeds 2 and 3 (1 is done).
        let got: Vec<(f64, u64)> = jobs.iter().map(|(s, k)| (s.cap, *k)).collect();
        assert_eq!(got, vec![(1e-4, 1), (3e-4, 2), (3e-4, 3)]);
    }
}
