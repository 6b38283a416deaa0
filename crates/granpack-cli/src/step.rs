//! `granpack step`: K plain MD steps on a checkpointed state with a fixed cell (no stress
//! control, no equilibrium test), timed; prints µs per grain-step and writes the final state.
//!
//! * `--dt DT` holds the time step at exactly `DT` (`MdParams::fixed_time_step`).
//! * `--threads T`: `T = 1` runs serially; `T > 1` runs the force loop in parallel on a rayon
//!   pool of `T` threads (`parallel_threshold = 0`). Results are bit-identical for any thread
//!   count (granpack-md sums per grain serially).
//! * `--no-damping` sets the normal damping ratio ζ to 0 (kept in the written state).
//! * `--lever-arm consistent|lammps` sets the contact law's lever arms
//!   (`MdParams::lever_arm`, kept in the written state): `consistent` (the default of every
//!   state) puts the contact point at `R − h/2` for the contact-point velocity and the
//!   torques; `lammps` uses the radii in the velocity, as LAMMPS `pair granular` does, to
//!   reproduce a LAMMPS trajectory. Without the flag the state's own setting is kept.
//! * `--sort` renumbers the grains in spatial (Morton) order before the timed steps, as LAMMPS
//!   does by default (`atom_modify sort`); the physical state is unchanged, the written state
//!   keeps the new numbering.
//! * `--sort-every K` re-sorts them during the run, at the first neighbour rebuild at least K
//!   steps after the last sort (`MdParams::spatial_sort`, kept in the written state); the grains
//!   keep their labels (the exported atom ids).
//!
//! The numerical parameters changed for the run (`fixed_time_step`, `parallel_threshold`) are
//! restored in the written state.

use crate::{UsageError, load_state};
use anyhow::{Result, bail};
use granpack_md::{LeverArm, StopReason, StressTarget};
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
    /// Lever arms of the contact law: `consistent` (R − h/2 for the contact-point velocity and
    /// the torques) or `lammps` (radii in the velocity, as LAMMPS `pair granular`); default:
    /// the state's own setting (consistent unless changed).
    #[arg(long, value_name = "consistent|lammps")]
    pub lever_arm: Option<String>,
    /// Renumber the grains in spatial (Morton) order first, as LAMMPS sorts its atoms.
    #[arg(long)]
    pub sort: bool,
    /// Re-sort the grains in Morton order during the run, at neighbour rebuilds at least this
    /// many steps apart (kept in the written state).
    #[arg(long, value_name = "STEPS")]
    pub sort_every: Option<u64>,
    /// Write the final state to this checkpoint.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Run `granpack step`.
pub fn run(a: &StepArgs) -> Result<()> {
    if a.steps == 0 {
        return Err(UsageError("--steps: must be >= 1".into()).into());
    }
    if a.threads == 0 {
        return Err(UsageError("--threads: must be >= 1".into()).into());
    }
    let spatial_sort = match a.sort_every {
        None => None,
        Some(interval) => {
            let s = granpack_md::SpatialSort::AtRebuild { interval };
            s.validate().map_err(|e| {
                UsageError(format!("--sort-every: {interval} must be in {}", e.allowed))
            })?;
            Some(s)
        }
    };
    if let Some(dt) = a.dt
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(UsageError(format!("--dt: {dt} must be finite and > 0")).into());
    }
    let lever_arm = match &a.lever_arm {
        None => None,
        Some(name) => Some(LeverArm::from_name(name).ok_or_else(|| {
            UsageError(format!(
                "--lever-arm: `{name}` is not one of {}",
                LeverArm::NAMES.join(", ")
            ))
        })?),
    };
    let (mut sim, ckpt) = load_state(&a.state)?;
    let original = *sim.params();
    let p_scale = sim.target().pressure_scale;
    sim.set_target(StressTarget::fixed_cell(p_scale))?;
    if a.no_damping {
        sim.set_damping_ratio(0.0)?;
    }
    let mut p = *sim.params();
    if let Some(arm) = lever_arm {
        p.lever_arm = arm;
    }
    if let Some(s) = spatial_sort {
        p.spatial_sort = s;
    }
    p.parallel_threshold = granpack_md::parallel_threshold_for(a.threads);
    if a.dt.is_some() {
        p.fixed_time_step = a.dt;
    }
    sim.set_params(p)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.threads)
        .build()?;
    if a.sort {
        sim.sort_spatially();
    }
    let n = sim.grains().len();
    let dt0 = sim.dt();
    let start = Instant::now();
    if let StopReason::Instability { detail } = pool.install(|| sim.run_steps(a.steps)) {
        bail!("unstable: {detail}; no state written");
    }
    let wall = start.elapsed().as_secs_f64();
    let us = 1e6 * wall / (n as f64 * a.steps as f64);
    let mut restored = *sim.params();
    restored.fixed_time_step = original.fixed_time_step;
    restored.parallel_threshold = original.parallel_threshold;
    sim.set_params(restored)?;
    if let Some(out) = &a.out {
        granpack_io::write_state(out, sim.state(), &ckpt.rng, &ckpt.meta)?;
    }
    println!(
        "step: N={n} steps={} dt={dt0:e} s threads={} isa={} damping={} lever-arm={} wall={wall:.3}s -> {us:.4} us per grain-step; P={:.4e} Pa contacts={}{}",
        a.steps,
        a.threads,
        granpack_md::force_loop_isa(),
        sim.params().material.damping_ratio,
        sim.params().lever_arm.name(),
        sim.pressure(),
        sim.contact_count(),
        a.out
            .as_ref()
            .map(|o| format!("; wrote {}", o.display()))
            .unwrap_or_default()
    );
    Ok(())
}
