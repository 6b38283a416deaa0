//! The cost study (`cargo xtask cost-table`): where the CPU time of one sample goes, stage by
//! stage.
//!
//! One sample of each asked protocol (seed [`Plan::seed`], N = [`Plan::grains`]) runs the
//! paper's pipeline (gas, assembly stages, the full cycle with moduli on the ascending branch,
//! as `run_ensemble` does it: one thread per job, C made from A's assembled state in A's job)
//! and every stage is metered on the thread that ran it: MD steps, CPU seconds (Linux
//! `/proc/thread-self/schedstat`). For each cycle state the steps until the mean pressure first
//! comes within 1 % of the target (the *travel*, limited by the strain-rate cap) are split from
//! the rest (the *approach* to equilibrium). Several [`Plan::variants`] of the cycle's rate
//! control run side by side on the same pool, so that their costs are compared in one run.
//! The records ([`Job`]) and the report are `granpack_report::costs::sample`'s.

pub mod error;

pub use error::{CostError, Result};
pub use granpack_report::costs::sample::{Job, Kind, Row, RunInfo};

use granpack_core::Rng;
use granpack_core::cpu::thread_cpu_seconds;
use granpack_md::RateCap;
use granpack_protocol::{
    AssemblyParams, Branch, CycleParams, Progress, Protocol, RattlerRule, assemble, run_cycle,
    vibrate,
};
use rayon::prelude::*;
use std::cell::RefCell;
use std::time::Instant;

/// A rate-control variant of the cycle: its label and its [`RateCap`].
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    /// The label (`fixed`, `prop:BAND:FAR`), as it reads in the tables.
    pub label: String,
    /// The rate control.
    pub rate_cap: RateCap,
}

impl std::str::FromStr for Variant {
    type Err = CostError;

    /// `fixed` or `prop:BAND:FAR` ([`RateCap::Proportional`] with that band and far inertia,
    /// validated).
    fn from_str(v: &str) -> Result<Self> {
        let bad = || CostError::Variant { value: v.into() };
        let rate_cap = if v == "fixed" {
            RateCap::Fixed
        } else {
            match v.split(':').collect::<Vec<_>>().as_slice() {
                ["prop", band, far] => {
                    let r = RateCap::Proportional {
                        band: band.parse().map_err(|_| bad())?,
                        far_inertia: far.parse().map_err(|_| bad())?,
                    };
                    r.validate()?;
                    r
                }
                _ => return Err(bad()),
            }
        };
        Ok(Self {
            label: v.into(),
            rate_cap,
        })
    }
}

/// What a cost-table run measures. `Default`: one sample at N = 1000 of every protocol with
/// the cycle's fixed cap.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Grains N per sample (default: 1000).
    pub grains: usize,
    /// Seed of the sample (default: 1).
    pub seed: u64,
    /// Protocols; C runs in A's job from A's state (default: A, B, C, D).
    pub protocols: Vec<Protocol>,
    /// Highest pressure of the cycle in Pa (default: 10⁸).
    pub p_max: f64,
    /// Rate-control variants of the cycle (default: `fixed`).
    pub variants: Vec<Variant>,
    /// Worker threads (default: `None`, the available cores).
    pub threads: Option<usize>,
}

impl Default for Plan {
    fn default() -> Self {
        Self {
            grains: 1000,
            seed: 1,
            protocols: vec![Protocol::A, Protocol::B, Protocol::C, Protocol::D],
            p_max: 1e8,
            variants: vec![Variant {
                label: "fixed".into(),
                rate_cap: RateCap::Fixed,
            }],
            threads: None,
        }
    }
}

/// Splits a job's thread time into stages from the progress callbacks.
struct Meter {
    rows: Vec<Row>,
    /// CPU at the last event.
    last_cpu: f64,
    /// The open MD stage: (label, kind, CPU at its first check, steps, travel).
    open: Option<(String, Kind, f64, u64, Option<u64>)>,
    setup_label: String,
}

impl Meter {
    fn new(setup_label: &str) -> Self {
        Self {
            rows: Vec::new(),
            last_cpu: cpu(),
            open: None,
            setup_label: setup_label.into(),
        }
    }

    fn close(&mut self) {
        if let Some((label, kind, start, steps, travel)) = self.open.take() {
            self.rows.push(Row {
                label,
                kind,
                steps,
                cpu: self.last_cpu - start,
                travel_steps: travel,
            });
        }
    }

    fn progress(&mut self, p: &Progress, kind: Kind) {
        let now = cpu();
        if self.open.as_ref().is_none_or(|o| o.0 != p.stage) {
            self.close();
            if self.rows.is_empty() || now - self.last_cpu > 1e-3 {
                let label = std::mem::replace(&mut self.setup_label, "between stages".into());
                self.rows.push(Row {
                    label,
                    kind: Kind::Setup,
                    steps: 0,
                    cpu: now - self.last_cpu,
                    travel_steps: None,
                });
            }
            self.open = Some((p.stage.to_string(), kind, now, 0, None));
        }
        let o = self.open.as_mut().expect("opened above");
        o.3 = p.steps;
        if o.4.is_none() && (p.pressure - p.target).abs() <= 1e-2 * p.target {
            o.4 = Some(p.steps);
        }
        self.last_cpu = now;
    }

    /// A cycle state was recorded (after its moduli).
    fn state_done(&mut self, label: String) {
        self.close();
        let now = cpu();
        self.rows.push(Row {
            label,
            kind: Kind::Moduli,
            steps: 0,
            cpu: now - self.last_cpu,
            travel_steps: None,
        });
        self.last_cpu = now;
    }
}

fn cpu() -> f64 {
    thread_cpu_seconds().unwrap_or(f64::NAN)
}

/// Run one chain (A [+ C], B or D) with one variant; returns one job per protocol.
fn run_chain(
    chain: &[Protocol],
    variant: &str,
    rate_cap: RateCap,
    ap: &AssemblyParams,
    cp: &CycleParams,
) -> Result<Vec<Job>> {
    let start = Instant::now();
    let base = if chain[0] == Protocol::C {
        Protocol::A
    } else {
        chain[0]
    };
    let meter = RefCell::new(Meter::new("gas (event-driven growth) + setup"));
    let mut progress = |p: &Progress| meter.borrow_mut().progress(p, Kind::Assembly);
    let a = assemble(base, ap, &mut progress)?;
    meter.borrow_mut().close();
    let cp = CycleParams {
        rate_cap,
        ..cp.clone()
    };
    let mut out = Vec::new();
    let cycle = |mut sim: granpack_md::Simulation, protocol: Protocol, rule: RattlerRule| {
        let kind = RefCell::new(Kind::Loading);
        let mut progress = |p: &Progress| meter.borrow_mut().progress(p, *kind.borrow());
        let schedule = cp.schedule();
        let mut on_state = |_: &granpack_md::Simulation, r: &granpack_protocol::CycleRecord| {
            let label = format!("moduli + record, state {}", r.index);
            meter.borrow_mut().state_done(label);
            if let Some(&(_, b)) = schedule.get(r.index + 1) {
                *kind.borrow_mut() = match b {
                    Branch::Ascending => Kind::Loading,
                    Branch::Descending => Kind::Unloading,
                };
            }
            Ok(())
        };
        run_cycle(
            &mut sim,
            protocol,
            ap,
            rule,
            &cp,
            0,
            &mut progress,
            &mut on_state,
        )
    };
    let job = |protocol: Protocol, rows: Vec<Row>, wall: f64| Job {
        variant: variant.into(),
        protocol: protocol.to_string(),
        grains: ap.grains,
        rows,
        wall,
    };
    if chain.contains(&base) {
        cycle(a.sim.clone(), base, a.rattler_rule)?;
        let rows = std::mem::take(&mut meter.borrow_mut().rows);
        out.push(job(base, rows, start.elapsed().as_secs_f64()));
    }
    if chain.contains(&Protocol::C) {
        let start_c = Instant::now();
        {
            let mut m = meter.borrow_mut();
            m.rows.clear();
            m.setup_label = "dilate + event-driven mixing".into();
            m.last_cpu = cpu();
        }
        let mut rng = Rng::stream(ap.seed, Protocol::C as u64);
        let mut progress = |p: &Progress| meter.borrow_mut().progress(p, Kind::Assembly);
        let c = vibrate(&a.sim, ap, &mut rng, &mut progress)?;
        meter.borrow_mut().close();
        cycle(c.sim, Protocol::C, c.rattler_rule)?;
        let rows = std::mem::take(&mut meter.borrow_mut().rows);
        out.push(job(Protocol::C, rows, start_c.elapsed().as_secs_f64()));
    }
    Ok(out)
}

/// Run `plan`: every chain with every variant on one pool. Returns the jobs (sorted by
/// protocol, then variant) and what the header of the report says about the run; `say` is
/// told when each job is done.
pub fn run(plan: &Plan, say: &(dyn Fn(&str) + Sync)) -> Result<(Vec<Job>, RunInfo)> {
    let mut ap = AssemblyParams {
        grains: plan.grains,
        seed: plan.seed,
        ..AssemblyParams::default()
    };
    ap.md.parallel_threshold = usize::MAX;
    ap.validate()?;
    let cp = CycleParams {
        p_max: plan.p_max,
        ..CycleParams::default()
    };
    cp.validate()?;
    let want = |p: Protocol| plan.protocols.contains(&p);
    let mut chains: Vec<Vec<Protocol>> = Vec::new();
    if want(Protocol::A) || want(Protocol::C) {
        chains.push(
            [Protocol::A, Protocol::C]
                .into_iter()
                .filter(|p| want(*p))
                .collect(),
        );
    }
    for p in [Protocol::B, Protocol::D] {
        if want(p) {
            chains.push(vec![p]);
        }
    }
    let tasks: Vec<(&Vec<Protocol>, &Variant)> = plan
        .variants
        .iter()
        .flat_map(|v| chains.iter().map(move |c| (c, v)))
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(plan.threads.unwrap_or(0))
        .build()?;
    let load_before = granpack_core::cpu::load_average_text();
    let t0 = Instant::now();
    let results: Vec<Result<Vec<Job>>> = pool.install(|| {
        tasks
            .par_iter()
            .map(|(chain, v)| {
                let r = run_chain(chain, &v.label, v.rate_cap, &ap, &cp).map_err(|e| {
                    CostError::Context {
                        context: format!("{}, chain {chain:?}", v.label),
                        source: Box::new(e),
                    }
                });
                if let Ok(jobs) = &r {
                    for j in jobs {
                        say(&format!(
                            "cost-table: {} {} done in {:.0} s",
                            j.variant, j.protocol, j.wall
                        ));
                    }
                }
                r
            })
            .collect()
    });
    let mut jobs = Vec::new();
    for r in results {
        jobs.extend(r?);
    }
    jobs.sort_by(|a, b| (&a.protocol, &a.variant).cmp(&(&b.protocol, &b.variant)));
    let info = RunInfo {
        grains: plan.grains,
        seed: plan.seed,
        protocols: plan.protocols.iter().map(|p| p.to_string()).collect(),
        p_max: plan.p_max,
        variants: plan.variants.iter().map(|v| v.label.clone()).collect(),
        threads: pool.current_num_threads(),
        wall: t0.elapsed().as_secs_f64(),
        load_before,
        load_after: granpack_core::cpu::load_average_text(),
    };
    Ok((jobs, info))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variants_parse_and_bad_ones_are_refused() {
        let rc = |v: &str| v.parse::<Variant>().map(|v| v.rate_cap);
        assert_eq!(rc("fixed").unwrap(), RateCap::Fixed);
        assert_eq!(
            rc("prop:0.05:1e-3").unwrap(),
            RateCap::Proportional {
                band: 0.05,
                far_inertia: 1e-3
            }
        );
        assert_eq!(
            "prop:0.05:1e-3".parse::<Variant>().unwrap().label,
            "prop:0.05:1e-3"
        );
        assert!(matches!(rc("prop:0:1e-3"), Err(CostError::Param(_))));
        assert!(matches!(rc("prop:x:1e-3"), Err(CostError::Variant { .. })));
        let e = rc("adaptive").unwrap_err();
        assert!(e.to_string().contains("variant `adaptive`"), "{e}");
        assert!("E".parse::<Protocol>().is_err());
    }

    /// A tiny A sample through a short cycle: every stage is metered once and the step counts
    /// add up to the protocol's own records.
    #[test]
    fn tiny_chain_meters_every_stage() {
        let ap = AssemblyParams {
            grains: 30,
            assembly_inertia: 3e-3,
            ..AssemblyParams::default()
        };
        // The direct run below uses `cp` as it is: its rate control is the chain's.
        let cp = CycleParams {
            p_max: 1e5,
            moduli: granpack_protocol::ModuliWhen::Never,
            rate_cap: RateCap::Fixed,
            ..CycleParams::default()
        };
        let jobs = run_chain(&[Protocol::A], "fixed", RateCap::Fixed, &ap, &cp).unwrap();
        assert_eq!(jobs.len(), 1);
        let rows = &jobs[0].rows;
        assert_eq!(rows[0].kind, Kind::Setup);
        let states = cp.schedule().len();
        let count = |k: Kind| rows.iter().filter(|r| r.kind == k).count();
        assert_eq!(count(Kind::Moduli), states);
        assert_eq!(count(Kind::Loading) + count(Kind::Unloading), states);
        assert_eq!(count(Kind::Unloading), states / 2);
        // Same sample, run directly: the cycle's step counts agree with the meter's.
        let mut a = assemble(Protocol::A, &ap, &mut |_| {}).unwrap();
        let recs = run_cycle(
            &mut a.sim,
            Protocol::A,
            &ap,
            a.rattler_rule,
            &cp,
            0,
            &mut |_| {},
            &mut |_, _| Ok(()),
        )
        .unwrap();
        let metered: Vec<u64> = rows
            .iter()
            .filter(|r| matches!(r.kind, Kind::Loading | Kind::Unloading))
            .map(|r| r.steps)
            .collect();
        let direct: Vec<u64> = recs.iter().map(|r| r.record.steps).collect();
        assert_eq!(metered, direct);
        assert!(rows.iter().all(|r| r.cpu >= 0.0 || r.cpu.is_nan()));
    }
}
