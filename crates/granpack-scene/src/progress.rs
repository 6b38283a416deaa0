//! Progress of an ensemble that a person can plan with: jobs done / total, state k of 17 per
//! running job, elapsed time and an ETA for the whole ensemble from the states finished so far.
//! A live bar (`indicatif`) on a terminal; a plain line every 10 s when standard error is piped
//! or `CI` is set.
//!
//! ## The ETA
//! Work is counted in units: a job's assembly and each of its cycle states. A unit's cost is
//! its prior MD steps (`Protocol::prior_steps`: by protocol and kind — assembly, loading state,
//! unloading state — as measured on the published-size run) times the wall seconds per prior
//! step of its kind, measured on the units of that kind finished in this invocation, whatever
//! their protocol (an A assembly, six times a B one, predicts the B assemblies without
//! inflating them); a kind with no finished unit yet takes the seconds per step of one that has.
//! The remaining work of the unfinished jobs, divided by the workers that can be busy
//! (threads, at most the unfinished jobs), is the ETA. Units read back from a previous
//! invocation count as done but not in the measurement. Before the first unit finishes there is
//! no ETA.

use granpack_protocol::{Branch, EnsembleParams, JobEvent, JobProgress, Protocol, ensemble_jobs};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Instant;

/// Seconds between two plain progress lines.
const PLAIN_INTERVAL: f64 = 10.0;
/// The prior steps ([`Protocol::prior_steps`]) of the protocol of a job label (`A#0`).
fn prior_steps(label: &str) -> [f64; 3] {
    let p: Protocol = label
        .split('#')
        .next()
        .unwrap_or("A")
        .parse()
        .unwrap_or(Protocol::A);
    p.prior_steps()
}

#[derive(Debug, Clone, Default)]
struct Job {
    assembled: bool,
    states_done: usize,
    done: bool,
    stage: String,
}

#[derive(Debug)]
struct Tracker {
    jobs: BTreeMap<String, Job>,
    states: usize,
    /// Cycle states of each branch in the schedule: [ascending, descending].
    per_branch: [usize; 2],
    /// (sum of wall seconds, sum of prior steps) of the units finished in this invocation, by
    /// kind: assembly, loading state, unloading state.
    kinds: [(f64, f64); 3],
    /// Units finished by job: (assembly done, ascending done, descending done).
    branch_done: BTreeMap<String, [usize; 2]>,
    last_line: f64,
}

/// The progress display of an ensemble run ([`crate::driver::Progress::Display`]).
pub struct Display {
    start: Instant,
    threads: usize,
    bar: Option<ProgressBar>,
    t: Mutex<Tracker>,
}

fn hms(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

impl Tracker {
    fn units(&self) -> (usize, usize) {
        let total = self.jobs.len() * (1 + self.states);
        let done = self
            .jobs
            .values()
            .map(|j| usize::from(j.assembled) + j.states_done)
            .sum();
        (done, total)
    }

    /// Wall seconds per prior step of each kind, from finished units; a kind not measured yet
    /// takes the latest measured kind's (kinds in order assembly, loading, unloading: a loading
    /// state predicts an unloading state better than the assembly does, the cost per step
    /// being the same).
    fn rates(&self) -> Option<[f64; 3]> {
        let known: Vec<(usize, f64)> = self
            .kinds
            .iter()
            .enumerate()
            .filter(|(_, (_, steps))| *steps > 0.0)
            .map(|(k, (s, steps))| (k, s / steps))
            .collect();
        let &(_, latest) = known.last()?;
        let mut r = [latest; 3];
        for &(k, v) in &known {
            r[k] = v;
        }
        Some(r)
    }

    fn eta(&self, threads: usize) -> Option<f64> {
        let r = self.rates()?;
        let mut remaining = 0.0;
        let mut open = 0;
        for (label, j) in &self.jobs {
            if j.done {
                continue;
            }
            open += 1;
            let prior = prior_steps(label);
            let [up, down] = self.branch_done.get(label).copied().unwrap_or([0, 0]);
            if !j.assembled {
                remaining += r[0] * prior[0];
            }
            remaining += (self.per_branch[0].saturating_sub(up)) as f64 * r[1] * prior[1];
            remaining += (self.per_branch[1].saturating_sub(down)) as f64 * r[2] * prior[2];
        }
        if open == 0 {
            return Some(0.0);
        }
        Some(remaining / threads.min(open).max(1) as f64)
    }

    fn line(&self, elapsed: f64, threads: usize) -> String {
        let done_jobs = self.jobs.values().filter(|j| j.done).count();
        let (units, total) = self.units();
        let running: Vec<String> = self
            .jobs
            .iter()
            .filter(|(_, j)| !j.done && !j.stage.is_empty())
            .map(|(l, j)| {
                if j.assembled {
                    format!(
                        "{l} state {}/{}",
                        (j.states_done + 1).min(self.states),
                        self.states
                    )
                } else {
                    format!("{l} assembling")
                }
            })
            .collect();
        let eta = match self.eta(threads) {
            Some(s) => format!("ETA {}", hms(s)),
            None => "ETA after the first finished state".to_string(),
        };
        format!(
            "jobs {done_jobs}/{} done | stages {units}/{total} | {} | elapsed {} | {eta}",
            self.jobs.len(),
            if running.is_empty() {
                "-".to_string()
            } else {
                running.join(", ")
            },
            hms(elapsed)
        )
    }
}

impl Display {
    /// A display for the jobs of `params` on `threads` workers.
    pub fn new(params: &EnsembleParams, threads: usize) -> Self {
        let mut jobs = BTreeMap::new();
        for spec in ensemble_jobs(params) {
            for p in &spec.chain {
                jobs.insert(format!("{p}#{}", spec.sample), Job::default());
            }
        }
        let per_branch = params.cycle.as_ref().map_or([0, 0], |c| c.branch_counts());
        let t = Tracker {
            states: per_branch[0] + per_branch[1],
            per_branch,
            kinds: [(0.0, 0.0); 3],
            branch_done: BTreeMap::new(),
            last_line: f64::NEG_INFINITY,
            jobs,
        };
        let live = std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
        let bar = live.then(|| {
            let (_, total) = t.units();
            let bar = ProgressBar::with_draw_target(
                Some(total as u64),
                ProgressDrawTarget::stderr_with_hz(4),
            );
            bar.set_style(
                ProgressStyle::with_template("[{elapsed_precise}] {bar:30} {pos}/{len} {wide_msg}")
                    .expect("valid template"),
            );
            bar
        });
        Self {
            start: Instant::now(),
            threads,
            bar,
            t: Mutex::new(t),
        }
    }

    /// Take one event of a job.
    pub fn event(&self, jp: &JobProgress) {
        let elapsed = self.start.elapsed().as_secs_f64();
        let mut t = self.t.lock().unwrap_or_else(|e| e.into_inner());
        let mut note = None;
        {
            let Some(job) = t.jobs.get_mut(jp.job) else {
                return;
            };
            match &jp.event {
                JobEvent::Check(p) => {
                    if job.stage != p.stage {
                        job.stage = p.stage.to_string();
                    }
                }
                JobEvent::Assembled {
                    wall_seconds,
                    reused,
                } => {
                    job.assembled = true;
                    if job.stage.is_empty() {
                        job.stage = "assembled".into();
                    }
                    if !reused {
                        note = Some((0, *wall_seconds, None));
                    }
                }
                JobEvent::State {
                    branch,
                    wall_seconds,
                    reused,
                    ..
                } => {
                    job.states_done += 1;
                    let b = usize::from(*branch == Branch::Descending);
                    note = Some((1 + b, *wall_seconds, Some(!*reused)));
                }
                JobEvent::Done => {
                    job.done = true;
                }
            }
        }
        if let Some((kind, wall, counted)) = note {
            if let Some(b) = kind.checked_sub(1) {
                t.branch_done.entry(jp.job.to_string()).or_insert([0, 0])[b] += 1;
            }
            if counted != Some(false) {
                t.kinds[kind].0 += wall;
                t.kinds[kind].1 += prior_steps(jp.job)[kind];
            }
        }
        let line = t.line(elapsed, self.threads);
        match &self.bar {
            Some(bar) => {
                bar.set_position(t.units().0 as u64);
                bar.set_message(line);
                if matches!(jp.event, JobEvent::Done) {
                    bar.println(format!("{} done", jp.job));
                }
            }
            None => {
                let done = matches!(jp.event, JobEvent::Done);
                if done || elapsed - t.last_line >= PLAIN_INTERVAL {
                    t.last_line = elapsed;
                    eprintln!("[{elapsed:7.1}s] {line}");
                }
            }
        }
    }

    /// Jobs done, as a sentence.
    pub fn summary(&self) -> String {
        let t = self.t.lock().unwrap_or_else(|e| e.into_inner());
        let (units, total) = t.units();
        format!(
            "{} of {} jobs finished, {units} of {total} stages",
            t.jobs.values().filter(|j| j.done).count(),
            t.jobs.len()
        )
    }

    /// Remove the live bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use granpack_md::Residuals;
    use granpack_protocol::{AssemblyParams, CycleParams, Progress};

    fn params() -> EnsembleParams {
        EnsembleParams {
            protocols: vec![Protocol::A, Protocol::B],
            samples: 2,
            seed: 1,
            assembly: AssemblyParams::default(),
            cycle: Some(CycleParams::default()),
        }
    }

    /// The ETA is the remaining units at the measured means over the busy workers: checked
    /// against the sum written out by hand.
    #[test]
    fn eta_from_finished_states() {
        let d = Display::new(&params(), 2);
        let ev = |job: &str, event: JobEvent| d.event(&JobProgress { job, event });
        assert!(d.t.lock().unwrap().eta(2).is_none());
        ev(
            "A#0",
            JobEvent::Assembled {
                wall_seconds: 100.0,
                reused: false,
            },
        );
        ev(
            "A#0",
            JobEvent::State {
                index: 0,
                states: 17,
                branch: Branch::Ascending,
                wall_seconds: 4.0,
                reused: false,
            },
        );
        // A reused state counts as done, not in the means.
        ev(
            "B#1",
            JobEvent::State {
                index: 0,
                states: 17,
                branch: Branch::Ascending,
                wall_seconds: 1000.0,
                reused: true,
            },
        );
        let t = d.t.lock().unwrap();
        // Seconds per prior step: assembly from A#0's, loading from A#0's state, unloading (none
        // finished) as loading. Each unit is its protocol's prior steps at its kind's rate.
        let [a, b] = [Protocol::A.prior_steps(), Protocol::B.prior_steps()];
        let (r_asm, r_state) = (100.0 / a[0], 4.0 / a[1]);
        let rest = |p: [f64; 3], asm: f64, up: f64| {
            asm * r_asm * p[0] + up * r_state * p[1] + 8.0 * r_state * p[2]
        };
        // A#0: 8 loading + 8 unloading states left; B#1: assembly + 8 + 8; A#1, B#0: all.
        let remaining =
            rest(a, 0.0, 8.0) + rest(b, 1.0, 8.0) + rest(a, 1.0, 9.0) + rest(b, 1.0, 9.0);
        // B's assembly is predicted from A's by the prior ratio, not as long as A's.
        assert!(rest(b, 1.0, 0.0) - rest(b, 0.0, 0.0) < 0.25 * 100.0);
        let eta = t.eta(2).unwrap();
        assert!(
            (eta - remaining / 2.0).abs() < 1e-9 * eta,
            "{eta} vs {}",
            remaining / 2.0
        );
        assert_eq!(t.units(), (3, 4 * 18));
        let line = t.line(10.0, 2);
        assert!(line.starts_with("jobs 0/4 done | stages 3/72"), "{line}");
        drop(t);
        let r = Residuals {
            force: 1.0,
            torque: 1.0,
            stress: 1.0,
            kinetic: 1.0,
            rotational_kinetic: 0.0,
        };
        let p = Progress {
            stage: "A: state 1 at 3.162e4 Pa",
            steps: 10,
            pressure: 1.0,
            target: 1.0,
            packing_fraction: 0.6,
            residuals: r,
            wall_seconds: 1.0,
        };
        ev("A#0", JobEvent::Check(&p));
        let line = d.t.lock().unwrap().line(10.0, 2);
        assert!(line.contains("A#0 state 2/17"), "{line}");
    }
}
