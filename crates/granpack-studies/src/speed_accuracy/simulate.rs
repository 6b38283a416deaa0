//! Running the plan: the assemblies, the knob segments and their moduli, in parallel jobs, into
//! [`Raw`].

use super::error::{Context, Result, RunError};
use super::runs::{self, Assembled};
use super::{Plan, Resolved, Sweeps, machine, segment_md};
use granpack_md::{MdParams, RateCap, Simulation};
use granpack_moduli::{Ordering, Solver};
use granpack_protocol::RattlerRule;
use granpack_report::speed_accuracy::report::pressure_name;
use granpack_report::speed_accuracy::{
    Drift, Meta, QUICK_CAP, Raw, SampleRow, SegKey, SegRaw, SegRow, WithWithout,
};
use rayon::prelude::*;
use std::time::Instant;

struct Clock<'a>(Instant, &'a (dyn Fn(&str) + Sync));

impl Clock<'_> {
    fn say(&self, msg: &str) {
        (self.1)(&format!("[{:7.1} s] {msg}", self.0.elapsed().as_secs_f64()));
    }
}

pub(crate) fn cg(tolerance: f64) -> Solver {
    Solver::ConjugateGradient {
        tolerance,
        max_iterations: 100_000,
    }
}

pub(crate) enum Job1 {
    Assemble(usize, u64),
    Cap(f64),
    Reduced,
    Gas,
}

pub(crate) enum Out1 {
    Sample(Box<Assembled>),
    Cap(f64, Result<SampleRow, String>),
    Row(Result<WithWithout, String>),
}

pub(crate) enum Job2 {
    Segment(SegKey, u64),
    Drift(f64),
    AdaptiveDt,
}

pub(crate) enum Out2 {
    Segment(SegKey, u64, Box<Result<runs::Segment, String>>),
    Drift(Result<Drift, String>),
    AdaptiveDt(Result<(WithWithout, f64, f64), String>),
}

/// Simulate `plan` into its raw records. `command` is recorded as the run's command line;
/// `say` is told the progress (one line per finished job, with the elapsed wall time).
pub fn run(study: &Plan, command: &str, say: &(dyn Fn(&str) + Sync)) -> Result<Raw> {
    let quick = study.sweeps == Sweeps::Quick;
    let clock = Clock(Instant::now(), say);
    let cpu0 = runs::process_cpu_seconds();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = study.threads.unwrap_or(cores).max(1);
    let Resolved {
        grains,
        p_top,
        knobs: plan,
        sizes,
        seeds,
    } = study.resolve()?;
    let cap_grains = sizes[0];
    let load_before = granpack_core::cpu::load_average();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    clock.say(&format!(
        "speed-accuracy: base N = {grains}, sizes {sizes:?} x {seeds} seeds, segment to \
         {p_top:.0e} Pa, {threads} thread(s) on {cores} core(s)"
    ));
    let max_steps = study.max_steps;
    let default_cap = granpack_protocol::AssemblyParams::default().assembly_inertia;
    // The cap of the N-sweep assemblies: the default, or 3e-3 in quick mode (fewer steps).
    let sample_cap = if quick { QUICK_CAP } else { default_cap };
    let params = |n: usize, seed: u64| runs::AssemblyParams {
        assembly_inertia: sample_cap,
        ..runs::assembly_params(n, seed, max_steps)
    };

    // ---- phase 1: assemblies (N sweep, caps) and the gas / reduced-model rows ----------------
    let base_params = params(grains, study.seed);
    let mut jobs1: Vec<Job1> = Vec::new();
    for &n in sizes.iter().rev() {
        for s in 0..seeds {
            jobs1.push(Job1::Assemble(n, study.seed + s));
        }
    }
    // Longest cap runs early (the smallest cap is the slowest), the rows in between.
    let mut caps: Vec<f64> = plan
        .assembly_cap
        .iter()
        .copied()
        .filter(|c| (c - sample_cap).abs() > 1e-12 * sample_cap)
        .collect();
    caps.sort_by(|a, b| a.total_cmp(b));
    for (k, &c) in caps.iter().enumerate() {
        jobs1.insert((2 * k + 1).min(jobs1.len()), Job1::Cap(c));
    }
    jobs1.insert(1.min(jobs1.len()), Job1::Gas);
    jobs1.insert(3.min(jobs1.len()), Job1::Reduced);
    let out1: Vec<Result<Out1>> = pool.install(|| {
        jobs1
            .par_iter()
            .map(|j| -> Result<Out1> {
                match j {
                    Job1::Assemble(n, seed) => {
                        let p = params(*n, *seed);
                        let a = runs::assemble_a(&p)
                            .context_with(|| format!("assembly N = {n}, seed {seed}"))?;
                        clock.say(&format!(
                            "assembled A N = {n} seed {seed}: Φ = {:.4}, z* = {:.3}, B = {:.3e}, \
                             G = {:.3e} (cpu {:.1} s, {} steps)",
                            a.q.phi,
                            a.q.z_star,
                            a.q.bulk,
                            a.q.shear,
                            a.total().seconds(),
                            a.total().steps
                        ));
                        Ok(Out1::Sample(Box::new(a)))
                    }
                    Job1::Cap(c) => {
                        let p = params(cap_grains, study.seed);
                        let r = runs::assemble_a_with_cap(&p, *c)
                            .map(|a| a.row(*c))
                            .map_err(|e| e.to_string());
                        clock.say(&format!(
                            "assembly cap {c:.0e} (N = {cap_grains}): {}",
                            match &r {
                                Ok(s) => format!(
                                    "cpu {:.1} s, {} steps",
                                    s.total().seconds(),
                                    s.total().steps
                                ),
                                Err(e) => format!("FAILED: {e}"),
                            }
                        ));
                        Ok(Out1::Cap(*c, r))
                    }
                    Job1::Reduced => {
                        let r = runs::reduced_model_rows(&base_params).map_err(|e| e.to_string());
                        clock.say("row (a) reduced model: done");
                        Ok(Out1::Row(r))
                    }
                    Job1::Gas => {
                        let r = runs::gas_rows(&base_params).map_err(|e| e.to_string());
                        clock.say("row (b) ED gas vs MD gas: done");
                        Ok(Out1::Row(r))
                    }
                }
            })
            .collect()
    });
    let mut assembled: Vec<Assembled> = Vec::new();
    let mut cap_rows: Vec<(f64, Result<SampleRow, String>)> = Vec::new();
    let mut rows: Vec<Result<WithWithout, String>> = Vec::new();
    for o in out1 {
        match o? {
            Out1::Sample(a) => assembled.push(*a),
            Out1::Cap(c, r) => cap_rows.push((c, r)),
            Out1::Row(r) => rows.push(r),
        }
    }
    assembled.sort_by_key(|a| (a.grains, a.seed));
    if let Some(a) = assembled
        .iter()
        .find(|a| a.grains == cap_grains && a.seed == study.seed)
    {
        cap_rows.push((sample_cap, Ok(a.row(sample_cap))));
    }
    cap_rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    let state_of = |n: usize, seed: u64| -> Result<&Simulation> {
        assembled
            .iter()
            .find(|a| a.grains == n && a.seed == seed)
            .map(|a| &a.sim)
            .context_with(|| format!("state N = {n}, seed {seed} missing"))
    };
    let base = state_of(grains, study.seed)?;

    // ---- phase 2: segments, drift, adaptive Δt ----------------------------------------------
    let defaults = SegKey::defaults();
    let mut keys: Vec<SegKey> = vec![defaults];
    let mut add = |k: SegKey| {
        if !keys.contains(&k) {
            keys.push(k);
        }
    };
    for &i in &plan.inertia {
        add(SegKey {
            inertia: i,
            ..defaults
        });
    }
    for &c in &plan.dt_factor {
        add(SegKey {
            dt_factor: c,
            ..defaults
        });
    }
    for &t in &plan.tolerance {
        add(SegKey {
            tolerance: t,
            ..defaults
        });
    }
    add(SegKey::split(RateCap::Fixed));
    for &band in &plan.rate_band {
        add(SegKey::split(RateCap::Proportional {
            band,
            far_inertia: plan.rate_far,
        }));
    }
    let mut jobs2: Vec<Job2> = keys.iter().map(|&k| Job2::Segment(k, study.seed)).collect();
    for s in 1..seeds {
        jobs2.push(Job2::Segment(defaults, study.seed + s));
    }
    // The most expensive first (steps ∝ 1/c_Δt; a smaller I_max or tolerance costs more).
    let weight = |j: &Job2| match j {
        Job2::Segment(k, _) => {
            (0.1 / k.dt_factor) * (1e-4 / k.inertia).powf(0.15) * (1e-4 / k.tolerance).powf(0.2)
        }
        _ => 0.3,
    };
    jobs2.sort_by(|a, b| weight(b).total_cmp(&weight(a)));
    jobs2.insert(2.min(jobs2.len()), Job2::AdaptiveDt);
    jobs2.extend(plan.drift_factor.iter().map(|&c| Job2::Drift(c)));
    let out2: Vec<Out2> = pool.install(|| {
        jobs2
            .par_iter()
            .map(|j| match j {
                Job2::Segment(k, seed) => {
                    let r = state_of(grains, *seed)
                        .and_then(|b| {
                            runs::segment(b, segment_md(k), k.unloading_inertia, p_top, max_steps)
                        })
                        .map_err(|e| e.to_string());
                    clock.say(&format!(
                        "segment seed {seed}, I_max = {:.0e} (unloading {:?}, {:?}), c_dt = {}, \
                         tol = {:.0e}: {}",
                        k.inertia,
                        k.unloading_inertia,
                        k.rate_cap,
                        k.dt_factor,
                        k.tolerance,
                        match &r {
                            Ok(s) =>
                                format!("cpu {:.1} s, {} steps", s.cost.seconds(), s.cost.steps),
                            Err(e) => format!("FAILED: {e}"),
                        }
                    ));
                    Out2::Segment(*k, *seed, Box::new(r))
                }
                Job2::Drift(c) => {
                    let r = runs::drift(base, *c, study.seed).map_err(|e| e.to_string());
                    clock.say(&format!(
                        "drift c_dt = {c}: {}",
                        match &r {
                            Ok(d) =>
                                format!("{:.3e} ({}, {} steps)", d.drift, d.stop, d.cost.steps),
                            Err(e) => format!("FAILED: {e}"),
                        }
                    ));
                    Out2::Drift(r)
                }
                Job2::AdaptiveDt => {
                    let r = runs::adaptive_dt_rows(base, max_steps).map_err(|e| e.to_string());
                    clock.say("row (c) adaptive dt: done");
                    Out2::AdaptiveDt(r)
                }
            })
            .collect()
    });
    let mut segments: Vec<SegRow> = Vec::new();
    let mut default_top: Option<(Simulation, f64)> = None;
    let mut drift = Vec::new();
    let (mut dt_low, mut dt_cycle_max) = (f64::NAN, f64::NAN);
    for o in out2 {
        match o {
            Out2::Segment(key, seed, r) => {
                let result = match *r {
                    Ok(s) => {
                        if key == defaults && seed == study.seed {
                            default_top = Some((s.top_state.clone(), s.cost.seconds()));
                        }
                        Ok(SegRaw {
                            top: s.top,
                            back: s.back,
                            cost: s.cost,
                        })
                    }
                    Err(e) => Err(e),
                };
                segments.push(SegRow { key, seed, result });
            }
            Out2::Drift(r) => drift.push(r.map_err(RunError::Failed)?),
            Out2::AdaptiveDt(r) => rows.push(r.map(|(w, a, b)| {
                dt_low = a;
                dt_cycle_max = b;
                w
            })),
        }
    }
    drift.sort_by(|a, b| a.c.total_cmp(&b.c));
    let (top_state, top_cost) = default_top.context_with(|| "the default segment failed".into())?;

    // ---- phase 3: moduli solvers (one at a time, so the timings are not shared) --------------
    let largest = *sizes.last().expect("sizes");
    let big = assembled
        .iter()
        .find(|a| a.grains == largest && a.seed == study.seed)
        .context_with(|| "largest state missing".into())?;
    let scenes: Vec<(String, usize, bool, &Simulation, RattlerRule, f64)> = vec![
        (
            format!("N = {grains}, {} (default segment)", pressure_name(p_top)),
            grains,
            true,
            &top_state,
            RattlerRule::Frictional,
            top_cost,
        ),
        (
            format!("N = {largest}, 10 kPa (assembled A)"),
            largest,
            false,
            &big.sim,
            RattlerRule::Frictionless,
            big.total().seconds(),
        ),
    ];
    let mut moduli = Vec::new();
    for (scene, _, _, sim, rule, _) in &scenes {
        let mut solvers: Vec<(String, Solver, bool)> = vec![
            ("direct".into(), Solver::default(), true),
            ("direct".into(), Solver::default(), false),
            (
                "direct AMD".into(),
                Solver::Direct {
                    ordering: Ordering::Amd,
                },
                false,
            ),
            (
                "direct ND".into(),
                Solver::Direct {
                    ordering: Ordering::Geometric,
                },
                false,
            ),
        ];
        for &t in &plan.cg {
            solvers.push((format!("CG {t:.0e}"), cg(t), false));
        }
        for &t in &plan.cg_geometric {
            solvers.push((format!("CG {t:.0e}"), cg(t), true));
        }
        for (label, solver, geo) in solvers {
            let r = runs::moduli_run(sim, *rule, &label, solver, geo, plan.repeats);
            moduli.push((scene.clone(), r));
        }
        clock.say(&format!("moduli sweep on {scene}: done"));
    }

    let mut with_without = Vec::new();
    let mut with_without_failed = Vec::new();
    for r in rows {
        match r {
            Ok(w) => with_without.push(w),
            Err(e) => {
                say(&format!("a with/without row failed: {e}"));
                with_without_failed.push(e);
            }
        }
    }
    let wall = clock.0.elapsed().as_secs_f64();
    let cpu = match (cpu0, runs::process_cpu_seconds()) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    clock.say(&format!(
        "speed-accuracy: simulated in {wall:.1} s wall, {cpu:.1} s CPU"
    ));
    Ok(Raw {
        meta: Meta {
            command: command.to_string(),
            machine: machine(),
            cores,
            threads,
            grains,
            cap_grains,
            sizes,
            seeds,
            seed: study.seed,
            p_top,
            quick,
            wall,
            cpu,
            load_before,
            load_after: granpack_core::cpu::load_average(),
            md_defaults: MdParams::default(),
            assembly_inertia_default: default_cap,
        },
        plan,
        samples: assembled.iter().map(|a| a.row(sample_cap)).collect(),
        caps: cap_rows,
        segments,
        drift,
        moduli_scenes: scenes.iter().map(|s| (s.0.clone(), s.1, s.2)).collect(),
        moduli,
        moduli_state_cost: scenes.iter().map(|s| s.5).collect(),
        with_without,
        with_without_failed,
        dt_low,
        dt_cycle_max,
    })
}
