//! Ensembles: protocol × sample jobs run in parallel (rayon across samples, each with its own
//! seed stream), and the paper's mean ± r.m.s. over samples.

use crate::cycle::{CycleParams, CycleRecord, run_cycle};
use crate::{
    Assembled, AssemblyParams, Progress, Protocol, ProtocolError, Record, assemble, vibrate,
};
use granpack_core::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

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
    /// The stage progress.
    pub progress: &'a Progress<'a>,
}

fn cycle_of(
    a: &mut Assembled,
    protocol: Protocol,
    params: &AssemblyParams,
    cycle: &Option<CycleParams>,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<CycleRecord>, ProtocolError> {
    match cycle {
        None => Ok(Vec::new()),
        Some(c) => run_cycle(
            &mut a.sim,
            protocol,
            params,
            a.frictional_rule,
            c,
            0,
            progress,
            &mut |_, _| Ok(()),
        ),
    }
}

/// Run an ensemble; jobs run in parallel on the current rayon pool, each job serially inside
/// (parallelism is across samples). Protocol C sample k is made from the A state of sample k
/// (assembled once and shared when both are asked for). Results come back sorted by protocol
/// and sample, identical for any thread count.
pub fn run_ensemble(
    params: &EnsembleParams,
    progress: &(dyn Fn(&JobProgress) + Sync),
) -> Result<Vec<SampleResult>, ProtocolError> {
    params.assembly.validate()?;
    if let Some(c) = &params.cycle {
        c.validate()?;
    }
    let want = |p: Protocol| params.protocols.contains(&p);
    // Jobs: (sample, protocol-chain). A and C share a job.
    let mut jobs: Vec<(usize, Vec<Protocol>)> = Vec::new();
    for k in 0..params.samples {
        if want(Protocol::A) || want(Protocol::C) {
            jobs.push((
                k,
                [Protocol::A, Protocol::C]
                    .into_iter()
                    .filter(|p| want(*p))
                    .collect(),
            ));
        }
        for p in [Protocol::B, Protocol::D] {
            if want(p) {
                jobs.push((k, vec![p]));
            }
        }
    }
    let in_job = |job: &str| {
        let job = job.to_string();
        move |e: ProtocolError| ProtocolError::InJob {
            job,
            error: Box::new(e),
        }
    };
    let results: Vec<Result<Vec<SampleResult>, ProtocolError>> = jobs
        .par_iter()
        .map(|(k, chain)| {
            let seed = params.seed + *k as u64;
            let mut ap = params.assembly.clone();
            ap.seed = seed;
            ap.md.parallel_threshold = usize::MAX; // parallel across samples, serial inside
            let first = chain[0];
            let base_protocol = if first == Protocol::C {
                Protocol::A
            } else {
                first
            };
            let label = format!("{base_protocol}#{k}");
            let mut report = |p: &Progress| {
                progress(&JobProgress {
                    job: &label,
                    progress: p,
                })
            };
            let mut a = assemble(base_protocol, &ap, &mut report).map_err(in_job(&label))?;
            let a_state = a.sim.clone();
            let a_steps = a.record.total_steps;
            // A's cycle and the C chain made from A's assembled state run as two parallel tasks.
            let run_base = || -> Result<Option<SampleResult>, ProtocolError> {
                if !chain.contains(&base_protocol) {
                    return Ok(None);
                }
                let mut report = |p: &Progress| {
                    progress(&JobProgress {
                        job: &label,
                        progress: p,
                    })
                };
                let assembly = a.record.clone();
                let cycle = cycle_of(&mut a, base_protocol, &ap, &params.cycle, &mut report)
                    .map_err(in_job(&label))?;
                Ok(Some(SampleResult {
                    protocol: base_protocol,
                    sample: *k,
                    seed,
                    assembly,
                    cycle,
                }))
            };
            let run_c = || -> Result<Option<SampleResult>, ProtocolError> {
                if !chain.contains(&Protocol::C) {
                    return Ok(None);
                }
                let label_c = format!("C#{k}");
                let mut report_c = |p: &Progress| {
                    progress(&JobProgress {
                        job: &label_c,
                        progress: p,
                    })
                };
                let mut rng = Rng::stream(seed, Protocol::C as u64);
                let mut c =
                    vibrate(&a_state, &ap, &mut rng, &mut report_c).map_err(in_job(&label_c))?;
                c.record.total_steps += a_steps;
                let assembly = c.record.clone();
                let cycle = cycle_of(&mut c, Protocol::C, &ap, &params.cycle, &mut report_c)
                    .map_err(in_job(&label_c))?;
                Ok(Some(SampleResult {
                    protocol: Protocol::C,
                    sample: *k,
                    seed,
                    assembly,
                    cycle,
                }))
            };
            let (ra, rc) = rayon::join(run_base, run_c);
            Ok([ra?, rc?].into_iter().flatten().collect())
        })
        .collect();
    let mut all = Vec::new();
    for r in results {
        all.extend(r?);
    }
    all.sort_by_key(|s| (s.protocol as u8, s.sample));
    Ok(all)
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
}
