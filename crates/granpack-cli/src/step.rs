//! `granpack step`: K plain MD steps on a checkpointed state with a fixed cell (no stress
//! control, no equilibrium test), timed; prints µs per grain-step and writes the final state.
//!
//! * `--dt DT` holds the time step at exactly `DT`. granpack-md has no fixed-Δt switch: its
//!   `Δt = c_Δt √(m_min/K_N,max)` re-evaluates `K_N,max = max(K_expected, stiffest contact)`
//!   every `DT_INTERVAL` steps. This command raises `stiff_force_factor` to its ceiling so that
//!   `K_expected` dominates every contact, then picks `c_Δt` so that the driver's Δt is `DT` bit
//!   for bit, and checks after every re-evaluation that Δt is still `DT` (it stops with an
//!   error, before any step with another Δt, if a contact ever becomes stiffer).
//! * `--threads T`: `T = 1` runs serially; `T > 1` runs the force loop in parallel on a rayon
//!   pool of `T` threads (`parallel_threshold = 0`). The pool is rayon's global one, sized by
//!   `RAYON_NUM_THREADS`: if it is not already `T`, the command re-runs itself with it set.
//!   Results are bit-identical for any thread count (granpack-md sums per grain serially).
//! * `--no-damping` sets the normal damping ratio ζ to 0 (kept in the written state).
//!
//! The numerical parameters changed for the run (`time_step_factor`, `stiff_force_factor`,
//! `parallel_threshold`) are restored in the written state.

use crate::{UsageError, load_state};
use anyhow::{Result, bail};
use granpack_io::{Checkpoint, write_checkpoint};
use granpack_md::{DT_INTERVAL, MdParams, Simulation, StopReason, StressTarget};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `granpack step`.
#[derive(clap::Args, Debug)]
pub struct StepArgs {
    /// Checkpoint file (state.ckpt).
    pub state: PathBuf,
    /// Number of MD steps.
    #[arg(long)]
    pub steps: u64,
    /// Fixed time step (s); default: the driver's own Δt rule.
    #[arg(long)]
    pub dt: Option<f64>,
    /// Threads for the force loop (1 = serial).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// Switch the normal damping off (ζ = 0).
    #[arg(long)]
    pub no_damping: bool,
    /// Write the final state to this checkpoint.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

const ENV_THREADS: &str = "RAYON_NUM_THREADS";

/// Hold the driver's time step at exactly `dt` (see the module docs); returns the parameters used.
pub fn fix_time_step(sim: &mut Simulation, dt: f64) -> Result<MdParams> {
    let mut p = *sim.params();
    p.stiff_force_factor = 1e6;
    p.time_step_factor = 1.0;
    sim.set_params(p)?;
    let base = sim.dt(); // √(m_min/K_N,max) to round-off
    let k_expected_dominates = sim.contacts().iter().all(|c| {
        // √(m_min/K_c) must exceed the base, i.e. every contact is softer than K_expected.
        c.normal_stiffness * base * base
            < sim
                .grains()
                .masses
                .iter()
                .cloned()
                .fold(f64::INFINITY, f64::min)
    });
    if !k_expected_dominates {
        bail!(UsageError("--dt: a contact of this state is stiffer than the driver's reference stiffness; cannot hold Δt fixed".into()));
    }
    let mut c = dt / base;
    for _ in 0..64 {
        if !(1e-6..=2.0).contains(&c) {
            bail!(UsageError(format!(
                "--dt {dt:e}: needs time_step_factor {c:.3e} (allowed 1e-6..2, i.e. Δt up to {:.3e} s)",
                2.0 * base
            )));
        }
        p.time_step_factor = c;
        sim.set_params(p)?;
        let got = sim.dt();
        if got == dt {
            return Ok(p);
        }
        let bits = c.to_bits();
        c = f64::from_bits(if got < dt { bits + 1 } else { bits - 1 });
    }
    bail!("--dt {dt:e}: could not make the driver's time step exactly {dt:e} s")
}

/// Run `granpack step`.
pub fn run(a: &StepArgs) -> Result<()> {
    if a.steps == 0 {
        return Err(UsageError("--steps: must be >= 1".into()).into());
    }
    if a.threads == 0 {
        return Err(UsageError("--threads: must be >= 1".into()).into());
    }
    if let Some(dt) = a.dt
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(UsageError(format!("--dt: {dt} must be finite and > 0")).into());
    }
    if a.threads > 1 && std::env::var(ENV_THREADS).ok() != Some(a.threads.to_string()) {
        // Size rayon's global pool by re-running with RAYON_NUM_THREADS (no unsafe set_var).
        let status = std::process::Command::new(std::env::current_exe()?)
            .args(std::env::args_os().skip(1))
            .env(ENV_THREADS, a.threads.to_string())
            .status()?;
        std::process::exit(status.code().unwrap_or(1));
    }
    let (mut sim, ckpt) = load_state(&a.state)?;
    let original = *sim.params();
    let p_scale = sim.target().pressure_scale;
    sim.set_target(StressTarget::fixed_cell(p_scale))?;
    if a.no_damping {
        sim.set_damping_ratio(0.0)?;
    }
    let mut p = *sim.params();
    p.parallel_threshold = if a.threads > 1 { 0 } else { usize::MAX };
    sim.set_params(p)?;
    if let Some(dt) = a.dt {
        fix_time_step(&mut sim, dt)?;
    }
    let n = sim.grains().len();
    let dt0 = sim.dt();
    let start = Instant::now();
    let mut done = 0;
    while done < a.steps {
        // Chunks end where the driver re-evaluates Δt, so a fixed Δt is checked before it is used.
        let to_boundary = DT_INTERVAL - sim.steps() % DT_INTERVAL;
        let k = to_boundary.min(a.steps - done);
        let reason = sim.run_steps(k);
        done += k;
        if let StopReason::Instability { detail } = reason {
            bail!("unstable after {done} steps: {detail}");
        }
        if let Some(dt) = a.dt
            && done < a.steps
            && sim.dt() != dt
        {
            bail!(
                "--dt {dt:e}: a contact became stiffer than the reference after {done} steps (Δt would change); no state written"
            );
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let us = 1e6 * wall / (n as f64 * a.steps as f64);
    let mut restored = *sim.params();
    restored.time_step_factor = original.time_step_factor;
    restored.stiff_force_factor = original.stiff_force_factor;
    restored.parallel_threshold = original.parallel_threshold;
    sim.set_params(restored)?;
    if let Some(out) = &a.out {
        let ckpt = Checkpoint {
            state: sim.state().clone(),
            rng: ckpt.rng,
            meta: ckpt.meta,
        };
        write_checkpoint(out, &ckpt)?;
    }
    println!(
        "step: N={n} steps={} dt={dt0:e} s threads={} damping={} wall={wall:.3}s -> {us:.4} us per grain-step; P={:.4e} Pa contacts={}{}",
        a.steps,
        a.threads,
        sim.params().material.damping_ratio,
        sim.pressure(),
        sim.contact_count(),
        a.out
            .as_ref()
            .map(|o| format!("; wrote {}", o.display()))
            .unwrap_or_default()
    );
    Ok(())
}
