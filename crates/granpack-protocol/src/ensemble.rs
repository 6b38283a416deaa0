//! Ensembles: protocol × sample jobs run in parallel (rayon workers taking jobs from one queue,
//! longest first, each job with its own seed stream), and the paper's mean ± r.m.s. over samples.

use crate::cycle::{Branch, CycleParams, CycleRecord};
use crate::jobs::JobDir;
use crate::{Assembled, AssemblyParams, OutputError, Progress, Protocol, ProtocolError, Record};
use granpack_core::Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// One sample: its assembly and its cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleResult {
    /// Protocol.
    pub protocol: Protocol,
    /// Sample number within the protocol (0-based).
    pub sample: usize,
    /// Seed of the sample (C shares the seed of the A sample it was made from).
    pub seed: u64,
    /// The assembled state at 10 kPa.
    pub assembly: Record,
    /// The states of the cycle (empty if no cycle was asked for).
    pub cycle: Vec<CycleRecord>,
}

/// What an ensemble runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnsembleParams {
    /// Protocols to run.
    pub protocols: Vec<Protocol>,
    /// Samples per protocol.
    pub samples: usize,
    /// Seed of sample 0; sample k uses `seed + k`.
    pub seed: u64,
    /// Assembly parameters (`grains`, material ...); `seed` is overridden per sample.
    pub assembly: AssemblyParams,
    /// Cycle parameters; `None` = assemble only.
    pub cycle: Option<CycleParams>,
}

/// A progress message from one job of an ensemble.
#[derive(Debug, Clone)]
pub struct JobProgress<'a> {
    /// Job label, e.g. `A#0`.
    pub job: &'a str,
    /// What happened.
    pub event: JobEvent<'a>,
}

/// What a job reports.
#[derive(Debug, Clone)]
pub enum JobEvent<'a> {
    /// An equilibrium check inside an MD stage.
    Check(&'a Progress<'a>),
    /// The assembled state is ready.
    Assembled {
        /// Wall seconds of the assembly (of the run that made it).
        wall_seconds: f64,
        /// Read back from the job directory rather than computed now.
        reused: bool,
    },
    /// A state of the cycle is recorded.
    State {
        /// Its index in the schedule (0-based).
        index: usize,
        /// States in the schedule (17 for the paper).
        states: usize,
        /// Its branch.
        branch: Branch,
        /// Wall seconds of the state (of the run that made it).
        wall_seconds: f64,
        /// Read back from the job directory rather than computed now.
        reused: bool,
    },
    /// The job is complete.
    Done,
}

/// Where a resumable ensemble keeps its jobs, and the flag that stops it.
#[derive(Debug, Clone, Copy)]
pub struct EnsembleDir<'a> {
    /// Output directory; job `A#0` lives in `OUT/jobs/A-0/` (see [`crate::jobs`]).
    pub out: &'a Path,
    /// Set (e.g. by a signal handler) to checkpoint the running jobs and stop.
    pub stop: &'a AtomicBool,
}

/// One job of an ensemble: a sample of B or D, or sample k of A and/or C (C is made from A's
/// assembled state, so the two share the assembly).
#[derive(Debug, Clone, PartialEq)]
pub struct JobSpec {
    /// Sample number.
    pub sample: usize,
    /// The protocols whose results the job gives (`[A]`, `[C]`, `[A, C]`, `[B]` or `[D]`).
    pub chain: Vec<Protocol>,
}

/// The jobs of an ensemble (sample by sample; [`run_ensemble_in`] starts them longest first).
pub fn ensemble_jobs(params: &EnsembleParams) -> Vec<JobSpec> {
    let want = |p: Protocol| params.protocols.contains(&p);
    let mut jobs = Vec::new();
    for k in 0..params.samples {
        if want(Protocol::A) || want(Protocol::C) {
            let chain = [Protocol::A, Protocol::C]
                .into_iter()
                .filter(|p| want(*p))
                .collect();
            jobs.push(JobSpec { sample: k, chain });
        }
        for p in [Protocol::B, Protocol::D] {
            if want(p) {
                jobs.push(JobSpec {
                    sample: k,
                    chain: vec![p],
                });
            }
        }
    }
    jobs
}

impl Protocol {
    /// Prior cost of a job's units for this protocol, [assembly, loading state, unloading
    /// state]: MD steps per unit at N = 4000, the means of the published-size run
    /// (`docs/paper-run/README.md`, "Where the time goes"; C's assembly is its mixing and
    /// recompression from A's assembled state). Only their ratios are used — the order in which
    /// an ensemble starts its jobs and the progress display's ETA — never a result.
    pub fn prior_steps(self) -> [f64; 3] {
        match self {
            Protocol::A => [1587e3, 31.7e3, 43.3e3],
            Protocol::B => [323e3, 34.7e3, 52.5e3],
            Protocol::C => [199e3, 48.8e3, 55.2e3],
            Protocol::D => [370e3, 52.4e3, 64.0e3],
        }
    }
}

/// Prior MD steps of a job with `states` cycle states on each branch ([`Protocol::prior_steps`];
/// a job of C alone assembles A first), for the order in which an ensemble starts its jobs.
fn expected_steps(spec: &JobSpec, states: [usize; 2]) -> f64 {
    let unit = |p: Protocol| {
        let [assembly, up, down] = p.prior_steps();
        assembly + states[0] as f64 * up + states[1] as f64 * down
    };
    let a_assembly = if spec.chain == [Protocol::C] {
        Protocol::A.prior_steps()[0]
    } else {
        0.0
    };
    a_assembly + spec.chain.iter().map(|&p| unit(p)).sum::<f64>()
}

/// What a job directory's manifest holds: everything its results depend on.
#[derive(Serialize)]
struct JobManifest<'a> {
    format: u32,
    protocol: Protocol,
    sample: usize,
    seed: u64,
    assembly: serde_json::Value,
    cycle: &'a Option<CycleParams>,
}

/// The assembly parameters that a job of `protocol` depends on: all of `ap`, except, for A, B
/// and D, the recompression cap, which only C's recompression reads (so that their job
/// directories stay the same whatever C's cap is, and those made before the cap was a
/// parameter are still theirs).
fn assembly_manifest(
    protocol: Protocol,
    ap: &AssemblyParams,
) -> Result<serde_json::Value, ProtocolError> {
    let mut v = serde_json::to_value(ap).map_err(|e| ProtocolError::from(OutputError::from(e)))?;
    if protocol != Protocol::C
        && let Some(fields) = v.as_object_mut()
    {
        fields.remove("recompression_inertia");
    }
    Ok(v)
}

fn open_job<'a>(
    dir: Option<&EnsembleDir<'a>>,
    protocol: Protocol,
    sample: usize,
    ap: &AssemblyParams,
    cycle: &Option<CycleParams>,
) -> Result<JobDir<'a>, ProtocolError> {
    let Some(d) = dir else {
        return Ok(JobDir::in_memory());
    };
    let path = d.out.join("jobs").join(format!("{protocol}-{sample}"));
    let assembly = assembly_manifest(protocol, ap)?;
    let mut meta = BTreeMap::new();
    meta.insert("protocol".to_string(), protocol.to_string());
    meta.insert("seed".to_string(), ap.seed.to_string());
    meta.insert("params".to_string(), assembly.to_string());
    let manifest = JobManifest {
        format: 1,
        protocol,
        sample,
        seed: ap.seed,
        assembly,
        cycle,
    };
    JobDir::open(&path, &manifest, meta, d.stop)
}

/// Run an ensemble in memory; see [`run_ensemble_in`].
pub fn run_ensemble(
    params: &EnsembleParams,
    progress: &(dyn Fn(&JobProgress) + Sync),
) -> Result<Vec<SampleResult>, ProtocolError> {
    run_ensemble_in(params, None, progress)
}

/// Run an ensemble; jobs run in parallel on the current rayon pool, each worker taking the next
/// of one queue ordered longest first, each job serially inside (parallelism is across samples;
/// once the queue is empty, a free worker takes over the C chain of a running A job). Protocol
/// C sample k is made from the A state of sample k (assembled once and shared when both are
/// asked for). Results come back sorted by protocol
/// and sample, identical for any thread count.
///
/// With a directory, every job keeps its progress in `OUT/jobs/<P>-<k>/` ([`crate::jobs`]): a
/// rerun with the same parameters reuses finished jobs and states and continues unfinished
/// stages bit-exactly; a job directory made with other parameters is refused
/// ([`ProtocolError::OtherRun`]). When `stop` is set, every running job checkpoints at its next
/// poll (within 20 equilibrium checks), jobs not started do not start, and the result is
/// [`ProtocolError::Interrupted`] (inside [`ProtocolError::InJob`]).
pub fn run_ensemble_in(
    params: &EnsembleParams,
    dir: Option<&EnsembleDir>,
    progress: &(dyn Fn(&JobProgress) + Sync),
) -> Result<Vec<SampleResult>, ProtocolError> {
    params.assembly.validate()?;
    if let Some(c) = &params.cycle {
        c.validate()?;
    }
    let stopped = || dir.is_some_and(|d| d.stop.load(Ordering::Relaxed));
    let jobs = ensemble_jobs(params);
    // Every worker takes the next job of one queue, longest first, so that the ensemble ends
    // on short jobs (a queue rather than rayon's halving of the job list, whose last job can
    // be a whole A chain run alone). The results do not depend on the order.
    let states = params.cycle.as_ref().map_or([0, 0], |c| c.branch_counts());
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|&i, &k| {
        expected_steps(&jobs[k], states).total_cmp(&expected_steps(&jobs[i], states))
    });
    let next = AtomicUsize::new(0);
    let slots: Vec<OnceLock<Result<Vec<SampleResult>, ProtocolError>>> =
        jobs.iter().map(|_| OnceLock::new()).collect();
    rayon::scope(|s| {
        for _ in 0..rayon::current_num_threads().min(jobs.len()) {
            s.spawn(|_| {
                while let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) {
                    let r = if stopped() {
                        Err(ProtocolError::Interrupted {
                            stage: "not started".into(),
                        })
                    } else {
                        run_job(params, &jobs[i], dir, progress)
                    };
                    let _ = slots[i].set(r);
                }
            });
        }
    });
    let results = slots
        .into_iter()
        .map(|s| s.into_inner().expect("the queue hands out every job"));
    let mut all = Vec::new();
    let mut interrupted = None;
    for r in results {
        match r {
            Ok(r) => all.extend(r),
            Err(e) if e.is_interrupted() => {
                interrupted.get_or_insert(e);
            }
            Err(e) => return Err(e),
        }
    }
    if let Some(e) = interrupted {
        return Err(e);
    }
    all.sort_by_key(|s| (s.protocol as u8, s.sample));
    Ok(all)
}

fn in_job(job: &str) -> impl FnOnce(ProtocolError) -> ProtocolError + '_ {
    move |e| match e {
        e @ ProtocolError::InJob { .. } => e,
        e => ProtocolError::InJob {
            job: job.to_string(),
            error: Box::new(e),
        },
    }
}

/// One job: the assembly of its base protocol, then (in parallel) the base protocol's cycle and
/// C's vibration and cycle.
fn run_job(
    params: &EnsembleParams,
    spec: &JobSpec,
    dir: Option<&EnsembleDir>,
    progress: &(dyn Fn(&JobProgress) + Sync),
) -> Result<Vec<SampleResult>, ProtocolError> {
    let k = spec.sample;
    let chain = &spec.chain;
    let seed = params.seed + k as u64;
    let mut ap = params.assembly.clone();
    ap.seed = seed;
    ap.md.parallel_threshold = usize::MAX; // parallel across samples, serial inside
    let base_protocol = if chain[0] == Protocol::C {
        Protocol::A
    } else {
        chain[0]
    };
    let label = format!("{base_protocol}#{k}");
    let report = |label: &str, event: JobEvent| progress(&JobProgress { job: label, event });
    let mut base_job =
        open_job(dir, base_protocol, k, &ap, &params.cycle).map_err(in_job(&label))?;
    let mut reused = true;
    let a = base_job
        .assembled(|job| {
            reused = false;
            job.control(|control| {
                crate::assemble_with(base_protocol, &ap, control, &mut |p| {
                    report(&label, JobEvent::Check(p))
                })
            })
        })
        .map_err(in_job(&label))?;
    if chain.contains(&base_protocol) {
        report(
            &label,
            JobEvent::Assembled {
                wall_seconds: a.record.wall_seconds,
                reused,
            },
        );
    }
    // A's cycle and the C chain made from A's assembled state run as two parallel tasks.
    let run_base = || -> Result<Option<SampleResult>, ProtocolError> {
        if !chain.contains(&base_protocol) {
            return Ok(None);
        }
        let cycle = cycle_of(&mut base_job, &a, base_protocol, &ap, &params.cycle, &|e| {
            report(&label, e)
        })
        .map_err(in_job(&label))?;
        report(&label, JobEvent::Done);
        Ok(Some(SampleResult {
            protocol: base_protocol,
            sample: k,
            seed,
            assembly: a.record.clone(),
            cycle,
        }))
    };
    let run_c = || -> Result<Option<SampleResult>, ProtocolError> {
        if !chain.contains(&Protocol::C) {
            return Ok(None);
        }
        let label_c = format!("C#{k}");
        let mut c_job =
            open_job(dir, Protocol::C, k, &ap, &params.cycle).map_err(in_job(&label_c))?;
        let mut reused = true;
        let c = c_job
            .assembled(|job| {
                reused = false;
                let mut rng = Rng::stream(seed, Protocol::C as u64);
                let mut c = job.control(|control| {
                    crate::vibrate_with(&a.sim, &ap, &mut rng, control, &mut |p| {
                        report(&label_c, JobEvent::Check(p))
                    })
                })?;
                c.record.total_steps += a.record.total_steps;
                Ok(c)
            })
            .map_err(in_job(&label_c))?;
        report(
            &label_c,
            JobEvent::Assembled {
                wall_seconds: c.record.wall_seconds,
                reused,
            },
        );
        let cycle = cycle_of(&mut c_job, &c, Protocol::C, &ap, &params.cycle, &|e| {
            report(&label_c, e)
        })
        .map_err(in_job(&label_c))?;
        report(&label_c, JobEvent::Done);
        Ok(Some(SampleResult {
            protocol: Protocol::C,
            sample: k,
            seed,
            assembly: c.record.clone(),
            cycle,
        }))
    };
    let (ra, rc) = rayon::join(run_base, run_c);
    match (ra, rc) {
        (Ok(a), Ok(c)) => Ok([a, c].into_iter().flatten().collect()),
        // A real error wins over an interruption of the other half.
        (Err(e), Err(f)) if e.is_interrupted() => Err(f),
        (Err(e), _) | (_, Err(e)) => Err(e),
    }
}

fn cycle_of(
    job: &mut JobDir,
    a: &Assembled,
    protocol: Protocol,
    params: &AssemblyParams,
    cycle: &Option<CycleParams>,
    report: &(dyn Fn(JobEvent) + Sync),
) -> Result<Vec<CycleRecord>, ProtocolError> {
    let Some(c) = cycle else {
        return Ok(Vec::new());
    };
    let states = c.schedule().len();
    job.set_rng(a.rng.clone());
    job.cycle(
        &a.sim,
        protocol,
        params,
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
}

impl ProtocolError {
    /// The error inside any [`ProtocolError::InJob`] wrapping.
    pub fn root(&self) -> &ProtocolError {
        match self {
            ProtocolError::InJob { error, .. } => error.root(),
            e => e,
        }
    }

    /// Whether this is (or wraps) [`ProtocolError::Interrupted`].
    pub fn is_interrupted(&self) -> bool {
        matches!(self.root(), ProtocolError::Interrupted { .. })
    }
}

/// Mean and r.m.s. deviation over samples (the paper's error bars: one r.m.s. deviation,
/// population form, i.e. divided by the number of samples).
pub fn mean_rms(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_rms_of_known_values() {
        let (m, r) = mean_rms(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((r - 1.25f64.sqrt()).abs() < 1e-15);
    }

    /// One worker takes the jobs from the queue longest first: A's chain (then C from its
    /// assembled state), D, B — not in the listing's order (A and C, B, D).
    #[test]
    fn jobs_start_longest_first() {
        let params = EnsembleParams {
            protocols: vec![Protocol::A, Protocol::B, Protocol::C, Protocol::D],
            samples: 1,
            seed: 3,
            assembly: AssemblyParams {
                grains: 60,
                ..AssemblyParams::default()
            },
            cycle: None,
        };
        let order = std::sync::Mutex::new(Vec::new());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        pool.install(|| {
            run_ensemble(&params, &|jp| {
                if matches!(jp.event, JobEvent::Assembled { .. }) {
                    order.lock().unwrap().push(jp.job.to_string());
                }
            })
        })
        .unwrap();
        assert_eq!(order.into_inner().unwrap(), ["A#0", "C#0", "D#0", "B#0"]);
    }

    /// Only C's manifest holds C's recompression cap: A, B and D jobs are the same jobs
    /// whatever it is (and their manifests hold every other field), C's jobs are not.
    #[test]
    fn only_protocol_c_depends_on_the_recompression_cap() {
        let p = AssemblyParams::default();
        let q = AssemblyParams {
            recompression_inertia: 1e-3,
            ..p.clone()
        };
        for protocol in [Protocol::A, Protocol::B, Protocol::D] {
            let (mp, mq) = (
                assembly_manifest(protocol, &p).unwrap(),
                assembly_manifest(protocol, &q).unwrap(),
            );
            assert_eq!(mp, mq, "{protocol}");
            assert!(mp.get("recompression_inertia").is_none());
            assert_eq!(mp["assembly_inertia"], 1e-3);
            assert_eq!(mp["mixing_collisions"], 50.0);
        }
        let (cp, cq) = (
            assembly_manifest(Protocol::C, &p).unwrap(),
            assembly_manifest(Protocol::C, &q).unwrap(),
        );
        assert_eq!(cp["recompression_inertia"], 1e-4);
        assert_eq!(cq["recompression_inertia"], 1e-3);
        assert_eq!(cp, serde_json::to_value(&p).unwrap());
    }
}
