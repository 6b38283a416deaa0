//! The runs of the stability maps (`cargo xtask stability`): the five scenes ([`scenes`], one
//! home shared with the regression tests `tests/stability.rs`) swept over their knobs, giving
//! the raw [`StabilityResults`] that `granpack_report::stability` renders.
//!
//! 1. **Δt**: relative energy drift over a fixed simulated time against c_Δt on an overlapping
//!    simple-cubic lattice (ζ = 0 and ζ = 0.98), and the smallest c_Δt that the driver stops
//!    as `StopReason::Instability`.
//! 2. **Cell mass and I_max**: stress overshoot `max p / P_target − 1` after a step of the
//!    target from P to 1.5 P, against `cell_mass_factor`, for several I_max.
//! 3. **Tangential law**: elastic energy created per cycle by the plain Mindlin law and by the
//!    Elata–Berryman (energy-consistent) law on a closed loading loop of one contact, against
//!    the normal amplitude, with `granpack_contact::evaluate` directly.
//! 4. **Event-driven collider near jamming**: growth towards Φ = 0.60 … 0.70 (N = 500):
//!    collision rate, reduced pressure, round-off overlaps and the `TargetUnreachable` guard.
//! 5. **Moduli**: CG iterations against z* − 4 on jittered FCC networks with contacts removed,
//!    floppy modes, rattlers left in (`FloppyPolicy::Error`) and the `NoRigidity` refusal.
//!
//! All on small states, so that the whole sweep runs in well under a minute.

mod error;
pub mod scenes;

pub use error::StabilityError;
pub use granpack_report::stability::StabilityResults;
pub use scenes::*;

use granpack_contact::TangentialUpdate;
use granpack_report::stability::LoopPoint;
use rayon::prelude::*;
use std::time::Instant;

/// The sweep: sizes and seed of the scenes, and the knob values of each map.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityPlan {
    /// Grains of the event-driven growth runs (default: 500).
    pub ed_grains: usize,
    /// FCC unit cells per side of the moduli networks, 4 cells³ grains (default: 4).
    pub fcc_cells: usize,
    /// Seed of the random states (default: 1).
    pub seed: u64,
    /// c_Δt values of the Δt map (default: 0.02 … 2.0, 19 values).
    pub time_step_factors: Vec<f64>,
    /// Damping ratios ζ of the Δt map (default: 0 and 0.98).
    pub dampings: Vec<f64>,
    /// `cell_mass_factor` values of the cell map (default: 10⁻⁷ … 10, by decades).
    pub cell_mass_factors: Vec<f64>,
    /// I_max values of the cell map (default: 10⁻⁴ … 10⁻¹, by decades).
    pub max_inertias: Vec<f64>,
    /// Normal amplitudes A of the tangential loop (default: 0.01 … 0.8, 8 values).
    pub amplitudes: Vec<f64>,
    /// Target packing fractions of the event-driven growths (default: 0.60, 0.62, 0.64,
    /// 0.66, 0.70).
    pub ed_targets: Vec<f64>,
    /// Fractions of FCC contacts kept in the moduli networks (default: 1.0 … 0.3, 11 values).
    pub keeps: Vec<f64>,
}

impl Default for StabilityPlan {
    fn default() -> Self {
        StabilityPlan {
            ed_grains: 500,
            fcc_cells: 4,
            seed: 1,
            time_step_factors: vec![
                0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.4,
                1.6, 1.8, 2.0,
            ],
            dampings: vec![0.0, 0.98],
            cell_mass_factors: vec![1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0],
            max_inertias: vec![1e-4, 1e-3, 1e-2, 1e-1],
            amplitudes: vec![0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.8],
            ed_targets: vec![0.60, 0.62, 0.64, 0.66, 0.70],
            keeps: vec![1.0, 0.9, 0.8, 0.7, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3],
        }
    }
}

impl StabilityPlan {
    /// Refuse sizes the scenes cannot be built with.
    pub fn validate(&self) -> Result<(), StabilityError> {
        if self.ed_grains < 2 {
            return Err(StabilityError::Plan {
                field: "ed_grains",
                value: self.ed_grains.to_string(),
                allowed: "≥ 2",
            });
        }
        if self.fcc_cells < 2 {
            return Err(StabilityError::Plan {
                field: "fcc_cells",
                value: self.fcc_cells.to_string(),
                allowed: "≥ 2",
            });
        }
        Ok(())
    }
}

/// Run the five maps of `plan` (in parallel on the current rayon pool). `command` is the
/// command line recorded in the results (after `cargo xtask`); `progress` gets each map's
/// name and wall seconds as it finishes.
pub fn run(
    plan: &StabilityPlan,
    command: &str,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<StabilityResults, StabilityError> {
    plan.validate()?;
    let started = Instant::now();
    let mut walls = Vec::new();
    let seed = plan.seed;
    let mut done = |name: &str, t: Instant, walls: &mut Vec<(String, f64)>| {
        let s = t.elapsed().as_secs_f64();
        walls.push((name.to_string(), s));
        progress(name, s);
    };

    // 1. Δt
    let t = Instant::now();
    let jobs: Vec<(f64, f64)> = plan
        .dampings
        .iter()
        .flat_map(|&z| plan.time_step_factors.iter().map(move |&c| (c, z)))
        .collect();
    let dt = jobs.par_iter().map(|&(c, z)| dt_run(c, z, seed)).collect();
    done("dt", t, &mut walls);

    // 2. Cell
    let t = Instant::now();
    let jobs: Vec<(f64, f64)> = plan
        .max_inertias
        .iter()
        .flat_map(|&i| plan.cell_mass_factors.iter().map(move |&f| (f, i)))
        .collect();
    let cell = jobs
        .par_iter()
        .map(|&(f, i)| cell_run(f, i, seed))
        .collect();
    done("cell", t, &mut walls);

    // 3. Tangential law
    let t = Instant::now();
    let tangential = plan
        .amplitudes
        .iter()
        .map(|&a| {
            let plain = loop_energy(TangentialUpdate::Plain, a, 10, 2000);
            let consistent = loop_energy(TangentialUpdate::EnergyConsistent, a, 10, 2000);
            LoopPoint {
                amplitude: a,
                plain: plain.created / plain.hertz_energy,
                consistent: consistent.created / plain.hertz_energy,
            }
        })
        .collect();
    done("tangential", t, &mut walls);

    // 4. ED
    let t = Instant::now();
    let n = plan.ed_grains;
    let (ed_targets, ed_monitor) = rayon::join(
        || {
            plan.ed_targets
                .par_iter()
                .map(|&phi| ed_target(n, phi, seed))
                .collect::<Vec<_>>()
        },
        || ed_monitor(n, 0.70, 1e5, 20_000.0, seed),
    );
    let ed_monitor = ed_monitor?;
    done("ed", t, &mut walls);

    // 5. Moduli
    let t = Instant::now();
    let moduli = plan
        .keeps
        .par_iter()
        .map(|&k| moduli_run(plan.fcc_cells, k, seed))
        .collect();
    done("moduli", t, &mut walls);

    walls.push(("total".to_string(), started.elapsed().as_secs_f64()));
    Ok(StabilityResults {
        command: command.to_string(),
        build: if cfg!(debug_assertions) {
            "dev"
        } else {
            "release"
        }
        .into(),
        ed_grains: plan.ed_grains,
        fcc_cells: plan.fcc_cells,
        dt,
        cell,
        cell_max_inertia: plan.max_inertias.clone(),
        tangential,
        ed_targets,
        ed_monitor,
        moduli,
        wall_seconds: walls,
    })
}
