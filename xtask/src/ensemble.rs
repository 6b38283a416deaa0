//! The ensemble driver of `paper-figures`: the same jobs as `granpack_protocol::run_ensemble`
//! (same seeds, same streams, C made from the A state of the same sample), with two changes:
//!
//! 1. **Rattler rule of A on the descending branch.** `run_ensemble` keeps the frictionless
//!    rattler rule (4 contacts) for A through the whole cycle because A's contacts were formed
//!    with μ = 0. After the load to 100 MPa with μ = 0.3 the network has been rebuilt under
//!    friction; with the 4-contact rule the recursive removal then cascades (measured at
//!    N = 150: z* = 0, f0 = 1 from 100 kPa down). Here A's ascending branch keeps the engine's
//!    rule and the descending branch uses the frictional rule (2 contacts). At 100 MPa, where the
//!    switch happens, A has no rattlers under either rule, so the switch is seamless.
//!    (SPEC §6: "the rule used for a state is the friction coefficient its contacts were formed
//!    with".) Each record states the rule used (`rattler_min_contacts`).
//! 2. **Load balance.** A's cycle and the C chain (which starts from A's assembled state) run
//!    as two parallel tasks instead of one after the other.

use granpack_core::Rng;
use granpack_md::Simulation;
use granpack_protocol::{
    AssemblyParams, Branch, CycleParams, CycleRecord, EnsembleParams, JobProgress, Progress,
    Protocol, ProtocolError, SampleResult, assemble, run_cycle, vibrate,
};
use rayon::prelude::*;

const STOP: &str = "xtask: end of the ascending branch";

/// The cycle of one sample; for a state assembled with the frictionless rule, the descending
/// branch is measured with the frictional rule.
fn tag(label: &str) -> impl FnOnce(ProtocolError) -> (String, ProtocolError) + '_ {
    move |e| (label.to_string(), e)
}

fn cycle(
    sim: &mut Simulation,
    protocol: Protocol,
    ap: &AssemblyParams,
    frictional_rule: bool,
    params: &CycleParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Vec<CycleRecord>, ProtocolError> {
    if frictional_rule {
        return run_cycle(sim, protocol, ap, true, params, 0, progress, &mut |_, _| {
            Ok(())
        });
    }
    let schedule = params.schedule();
    let top = schedule
        .iter()
        .rposition(|s| s.1 == Branch::Ascending)
        .unwrap_or(0);
    let mut ascending = Vec::new();
    let stop = run_cycle(
        sim,
        protocol,
        ap,
        false,
        params,
        0,
        progress,
        &mut |_, rec| {
            ascending.push(rec.clone());
            if rec.index == top {
                Err(ProtocolError::Gas(STOP.into()))
            } else {
                Ok(())
            }
        },
    );
    match stop {
        Err(ProtocolError::Gas(m)) if m == STOP => {}
        Err(e) => return Err(e),
        Ok(_) => return Ok(ascending), // no descending branch
    }
    if top + 1 < schedule.len() {
        ascending.extend(run_cycle(
            sim,
            protocol,
            ap,
            true,
            params,
            top + 1,
            progress,
            &mut |_, _| Ok(()),
        )?);
    }
    Ok(ascending)
}

/// Run protocols A, B, C, D with `params.samples` samples each, on the current rayon pool.
/// Results sorted by protocol and sample. An error names the job (e.g. `C#1`).
pub fn run(
    params: &EnsembleParams,
    progress: &(dyn Fn(&JobProgress) + Sync),
) -> Result<Vec<SampleResult>, (String, ProtocolError)> {
    params
        .assembly
        .validate()
        .map_err(|e| ("parameters".to_string(), e.into()))?;
    let cp = params.cycle.clone().unwrap_or_default();
    cp.validate()
        .map_err(|e| ("parameters".to_string(), e.into()))?;
    let want = |p: Protocol| params.protocols.contains(&p);
    let mut jobs: Vec<(usize, Protocol)> = Vec::new();
    for k in 0..params.samples {
        for p in [Protocol::A, Protocol::B, Protocol::D] {
            if want(p) || (p == Protocol::A && want(Protocol::C)) {
                jobs.push((k, p));
            }
        }
    }
    let params_for = |k: usize| {
        let mut ap = params.assembly.clone();
        ap.seed = params.seed + k as u64;
        ap.md.parallel_threshold = usize::MAX; // parallel across jobs, serial inside
        ap
    };
    let results: Vec<Result<Vec<SampleResult>, (String, ProtocolError)>> = jobs
        .par_iter()
        .map(|&(k, p)| {
            let ap = params_for(k);
            let seed = ap.seed;
            let label = format!("{p}#{k}");
            let mut report = |pr: &Progress| {
                progress(&JobProgress {
                    job: &label,
                    progress: pr,
                })
            };
            let mut a = assemble(p, &ap, &mut report).map_err(tag(&label))?;
            if p != Protocol::A {
                let assembly = a.record.clone();
                let cyc = cycle(&mut a.sim, p, &ap, a.frictional_rule, &cp, &mut report)
                    .map_err(tag(&label))?;
                return Ok(vec![SampleResult {
                    protocol: p,
                    sample: k,
                    seed,
                    assembly,
                    cycle: cyc,
                }]);
            }
            let a_state = a.sim.clone();
            let a_steps = a.record.total_steps;
            let run_a = || -> Result<Option<SampleResult>, (String, ProtocolError)> {
                if !want(Protocol::A) {
                    return Ok(None);
                }
                let mut report = |pr: &Progress| {
                    progress(&JobProgress {
                        job: &label,
                        progress: pr,
                    })
                };
                let assembly = a.record.clone();
                let cyc = cycle(
                    &mut a.sim,
                    Protocol::A,
                    &ap,
                    a.frictional_rule,
                    &cp,
                    &mut report,
                )
                .map_err(tag(&label))?;
                Ok(Some(SampleResult {
                    protocol: Protocol::A,
                    sample: k,
                    seed,
                    assembly,
                    cycle: cyc,
                }))
            };
            let run_c = || -> Result<Option<SampleResult>, (String, ProtocolError)> {
                if !want(Protocol::C) {
                    return Ok(None);
                }
                let label_c = format!("C#{k}");
                let mut report_c = |pr: &Progress| {
                    progress(&JobProgress {
                        job: &label_c,
                        progress: pr,
                    })
                };
                let mut rng = Rng::stream(seed, Protocol::C as u64);
                let mut c =
                    vibrate(&a_state, &ap, &mut rng, &mut report_c).map_err(tag(&label_c))?;
                c.record.total_steps += a_steps;
                let assembly = c.record.clone();
                let cyc = cycle(
                    &mut c.sim,
                    Protocol::C,
                    &ap,
                    c.frictional_rule,
                    &cp,
                    &mut report_c,
                )
                .map_err(tag(&label_c))?;
                Ok(Some(SampleResult {
                    protocol: Protocol::C,
                    sample: k,
                    seed,
                    assembly,
                    cycle: cyc,
                }))
            };
            let (ra, rc) = rayon::join(run_a, run_c);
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
