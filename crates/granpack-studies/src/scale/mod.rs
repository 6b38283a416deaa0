//! The runs of `cargo xtask scale`: the MD step from 10³ to 10⁶ grains on one machine; the
//! report is `granpack_report::scale`.
//!
//! Each size N is a jammed frictional Hertz packing at P (`granpack_protocol::jammed`): N itself
//! when it is a tile base (`--bases`, built directly from a hard-sphere gas, frictionless
//! compression, μ = 0.3), else k×k×k periodic copies of a base state of N/k³ grains,
//! re-equilibrated with friction from fresh contacts (the builder's `tiles`). States are cached
//! with bench-peers' (`--states`). Every size is stepped from the same start with 1 thread and
//! with `--threads` threads, interleaved, `--repeats` times (about `--grain-steps` grain-steps
//! each); the table and the chart give the best and the median µs per grain-step.
//!
//! The largest size also gets: peak resident memory (VmHWM) after building and stepping it, and
//! at the end; a checkpoint written and read back (size, times), the restart stepped beside the
//! original and compared byte for byte; exports (LAMMPS data, extended XYZ) with size and time;
//! and, once every state is dropped, the peak memory of a restart cycle on its own
//! ([`cycle_memory`]). The grain order across rebuilds is studied on the largest state set
//! moving ([`order::order_study`]).

mod error;
pub mod order;

pub use error::ScaleError;

use error::io;
use granpack_core::cpu::process_cpu_seconds;
use granpack_io::{Checkpoint, Format, encode_checkpoint, read_checkpoint};
use granpack_md::{Simulation, StopReason};
use granpack_protocol::jammed::{CacheOutcome, JammedParams};
pub use granpack_report::scale::{Cost, CycleMemory, Large, ScaleRow};
use std::path::PathBuf;
use std::time::Instant;

/// The sizes and runs of the scaling study.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalePlan {
    /// Sizes N, each a base or a base times k³ (default: 1000, 4000, 8000, 32000, 64000,
    /// 216000, 512000, 1000000).
    pub grains: Vec<usize>,
    /// Sizes built directly; the others are tiled from the first base that divides them as k³
    /// (default: 1000, 4000).
    pub bases: Vec<usize>,
    /// Confining pressure, Pa (default: 10⁴).
    pub pressure: f64,
    /// Seed of the base states (default: 1).
    pub seed: u64,
    /// Threads of the parallel runs and of the state builds (default: 2).
    pub threads: usize,
    /// Grain-steps per timed run: steps = this / N, at least `min_steps` (default: 4·10⁷).
    pub grain_steps: f64,
    /// Fewest steps of a timed run (default: 20).
    pub min_steps: u64,
    /// Timed runs per size and thread count, interleaved 1, T, 1, T, … (default: 3).
    pub repeats: usize,
    /// Steps of the restart check on the largest size (default: 10).
    pub restart_steps: u64,
    /// Directory of the cached jammed states, shared with bench-peers (default:
    /// `target/bench-states`).
    pub states: PathBuf,
    /// Working directory of the largest state's checkpoint and exports (default:
    /// `target/scale`).
    pub work: PathBuf,
    /// Most steps of the grain-order study before its timed ones, and timed (default: 300, 60; 0
    /// timed steps: no study).
    pub order_steps: (u64, u64),
    /// Fewest steps between two sorts in the order study's re-sorting run (default: 100, so
    /// that its one sort falls before the timed steps).
    pub order_interval: u64,
}

impl Default for ScalePlan {
    fn default() -> Self {
        ScalePlan {
            grains: vec![1000, 4000, 8000, 32000, 64000, 216000, 512000, 1000000],
            bases: vec![1000, 4000],
            pressure: 1e4,
            seed: 1,
            threads: 2,
            grain_steps: 4e7,
            min_steps: 20,
            repeats: 3,
            restart_steps: 10,
            states: PathBuf::from("target/bench-states"),
            work: PathBuf::from("target/scale"),
            order_steps: (300, 60),
            order_interval: 100,
        }
    }
}

impl ScalePlan {
    /// Refuse an empty size list and counts of zero.
    pub fn validate(&self) -> Result<(), ScaleError> {
        let bad = |field, value: &str, allowed| ScaleError::Plan {
            field,
            value: value.to_string(),
            allowed,
        };
        if self.grains.is_empty() {
            return Err(bad("grains", "[]", "at least one size"));
        }
        if self.repeats == 0 {
            return Err(bad("repeats", "0", "≥ 1"));
        }
        if self.threads == 0 {
            return Err(bad("threads", "0", "≥ 1"));
        }
        if self.order_interval == 0 {
            return Err(bad("order_interval", "0", "≥ 1"));
        }
        Ok(())
    }
}

/// The resident-memory figures of this process, in kB (`VmRSS`, `VmHWM` of /proc/self/status).
pub fn memory_kb() -> (u64, u64) {
    let text = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// The jammed-state parameters of size `n`: a base, or k³ copies of the first base that
/// divides it.
pub fn params_for(n: usize, args: &ScalePlan) -> Result<JammedParams, ScaleError> {
    let tiles = if args.bases.contains(&n) {
        1
    } else {
        args.bases
            .iter()
            .find_map(|&b| (2..=64).find(|k| k * k * k * b == n))
            .ok_or_else(|| ScaleError::Size {
                n,
                bases: args.bases.clone(),
            })?
    };
    Ok(JammedParams {
        tiles,
        parallel_threshold: granpack_md::parallel_threshold_for(args.threads),
        ..JammedParams::new(n, args.pressure, args.seed)
    })
}

/// The state of size `n` (cached or built on `threads` threads), how it was made and the wall
/// seconds of its build.
pub fn state(n: usize, args: &ScalePlan) -> Result<(Simulation, String, f64), ScaleError> {
    let params = params_for(n, args)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    let (sim, report, outcome) =
        pool.install(|| crate::peers::cached_jammed(&params, &args.states))?;
    let how = match (report.tiles, outcome) {
        (1, CacheOutcome::Hit) => "built directly (cached)".to_string(),
        (1, _) => "built directly".to_string(),
        (k, o) => format!(
            "{k}³ copies of N = {}, {} re-equilibration steps{}",
            n / (k * k * k),
            report.tile_steps,
            if o == CacheOutcome::Hit {
                " (cached)"
            } else {
                ""
            }
        ),
    };
    Ok((sim, how, report.total_seconds))
}

/// Steps `steps` from `start` on a pool of `t` threads: the cost and the end state.
pub fn timed(start: &Simulation, steps: u64, t: usize) -> Result<(Cost, Simulation), ScaleError> {
    let mut sim = start.clone();
    let cost = step_timed(&mut sim, steps, t)?;
    Ok((cost, sim))
}

/// Steps `sim` itself `steps` on a pool of `t` threads: the cost.
pub fn step_timed(sim: &mut Simulation, steps: u64, t: usize) -> Result<Cost, ScaleError> {
    sim.set_params(sim.params().with_threads(t))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
    let cpu0 = process_cpu_seconds().unwrap_or(f64::NAN);
    let t0 = Instant::now();
    let stop = pool.install(|| sim.run_steps(steps));
    let wall = t0.elapsed().as_secs_f64();
    let cpu = process_cpu_seconds().unwrap_or(f64::NAN) - cpu0;
    if let StopReason::Instability { detail } = stop {
        return Err(ScaleError::Unstable {
            n: sim.grains().len(),
            detail,
        });
    }
    let per = 1e6 / (sim.grains().len() as f64 * steps as f64);
    Ok(Cost {
        wall: wall * per,
        cpu: cpu * per,
    })
}

/// Memory, checkpoint, restart and exports of the largest state.
pub fn large(sim: &Simulation, args: &ScalePlan) -> Result<Large, ScaleError> {
    let (rss_kb, hwm_kb) = memory_kb();
    std::fs::create_dir_all(&args.work).map_err(io(&args.work))?;
    let path = args.work.join("largest.ckpt");
    let t0 = Instant::now();
    granpack_io::write_state(
        &path,
        sim.state(),
        &granpack_core::Rng::new(args.seed),
        &Default::default(),
    )?;
    let write_s = t0.elapsed().as_secs_f64();
    let ckpt_bytes = std::fs::metadata(&path).map_err(io(&path))?.len();
    let t0 = Instant::now();
    let back = read_checkpoint(&path)?;
    let read_s = t0.elapsed().as_secs_f64();
    let restarted = Simulation::from_state(back.state)?;
    let (_, a) = timed(sim, args.restart_steps, args.threads)?;
    let (_, b) = timed(&restarted, args.restart_steps, args.threads)?;
    let bytes = |s: &Simulation| {
        encode_checkpoint(&Checkpoint {
            state: s.state().clone(),
            rng: granpack_core::Rng::new(args.seed),
            meta: Default::default(),
        })
    };
    let restart_identical = bytes(&a) == bytes(&b);
    let mut exports = Vec::new();
    for (format, name) in [
        (Format::LammpsData, "largest.data"),
        (Format::Xyz, "largest.xyz"),
    ] {
        let p = args.work.join(name);
        let t0 = Instant::now();
        granpack_io::export(sim, format, &p)?;
        exports.push((
            name.to_string(),
            std::fs::metadata(&p).map_err(io(&p))?.len(),
            t0.elapsed().as_secs_f64(),
        ));
    }
    Ok(Large {
        n: sim.grains().len(),
        rss_kb,
        hwm_kb,
        hwm_end_kb: 0,
        ckpt_bytes,
        write_s,
        read_s,
        restart_identical,
        exports,
        cycle: None,
        order: None,
    })
}

/// The memory of a restart cycle of the checkpoint at `path` ([`CycleMemory`]): read it, step
/// it `steps` on `threads` threads and write it to `out`, with the high-water mark reset first
/// (Linux: `5` into `/proc/self/clear_refs`). Meant for a fresh process (`cargo xtask scale`
/// runs it in one), where nothing else is resident: the peak is what a restart needs. `None`
/// where the mark cannot be reset.
pub fn cycle_memory(
    path: &std::path::Path,
    out: &std::path::Path,
    steps: u64,
    threads: usize,
) -> Result<Option<CycleMemory>, ScaleError> {
    if std::fs::write("/proc/self/clear_refs", "5").is_err() {
        return Ok(None);
    }
    let before_kb = memory_kb().0;
    let ckpt = read_checkpoint(path)?;
    let mut sim = Simulation::from_state(ckpt.state)?;
    step_timed(&mut sim, steps, threads)?;
    granpack_io::write_state(out, sim.state(), &ckpt.rng, &ckpt.meta)?;
    Ok(Some(CycleMemory {
        steps,
        threads,
        before_kb,
        peak_kb: memory_kb().1,
    }))
}

/// Run every size of `plan`: the rows of the table and the largest size's extra figures (all
/// but the restart cycle's memory, [`cycle_memory`], which needs a process of its own).
pub fn run(args: &ScalePlan) -> Result<(Vec<ScaleRow>, Large), ScaleError> {
    args.validate()?;
    let largest = *args.grains.iter().max().expect("non-empty");
    let mut rows = Vec::new();
    let mut big = None;
    for &n in &args.grains {
        eprintln!("scale: N = {n}");
        let t0 = Instant::now();
        let (sim, how, built_s) = state(n, args)?;
        eprintln!("  {how} in {:.0} s", t0.elapsed().as_secs_f64());
        let steps = ((args.grain_steps / n as f64).ceil() as u64).max(args.min_steps);
        let (mut one, mut many) = (Vec::new(), Vec::new());
        let mut identical = true;
        for _ in 0..args.repeats {
            let (u1, e1) = timed(&sim, steps, 1)?;
            let (ut, et) = timed(&sim, steps, args.threads)?;
            identical &= e1.grains().positions == et.grains().positions;
            eprintln!(
                "  {steps} steps: CPU {:.3} wall {:.3} µs/grain-step (1 thread); CPU {:.3} wall {:.3} ({} threads)",
                u1.cpu, u1.wall, ut.cpu, ut.wall, args.threads
            );
            one.push(u1);
            many.push(ut);
        }
        rows.push(ScaleRow {
            n,
            how,
            build_s: built_s,
            steps,
            contacts: sim.contact_count(),
            one,
            many,
            identical,
        });
        if n == largest {
            let mut l = large(&sim, args)?;
            let (warm, timed) = args.order_steps;
            if timed > 0 {
                l.order = Some(order::order_study(
                    &sim,
                    warm,
                    timed,
                    args.order_interval,
                    args.seed,
                )?);
            }
            big = Some(l);
        }
    }
    let mut big = big.expect("the largest size was run");
    big.hwm_end_kb = memory_kb().1;
    Ok((rows, big))
}
