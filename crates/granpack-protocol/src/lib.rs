//! # granpack-protocol
//!
//! The paper's procedures (SPEC §5–6): the initial granular gas, the four assembly
//! protocols A (lubricated, μ0 = 0), B (μ0 = 0.02), C ("vibrated": an A state dilated and
//! mixed by event-driven hard-sphere dynamics) and D (direct, μ = 0.3), and the measurements
//! of an equilibrium state (Φ, z, z*, f0, force moments, friction mobilization).
//!
//! ```no_run
//! use granpack_protocol::{assemble, AssemblyParams, Protocol};
//!
//! let params = AssemblyParams { grains: 500, seed: 1, ..AssemblyParams::default() };
//! let out = assemble(Protocol::A, &params, &mut |_| {}).unwrap();
//! println!("Φ = {:.3}, z* = {:.2}", out.record.measurements.packing_fraction,
//!          out.record.measurements.backbone_coordination);
//! ```
//!
//! ## Stages as data
//!
//! Every MD stage of a protocol or of the cycle is a [`Stage`] value — label, isotropic
//! pressure, μ, ζ, inertia cap, rate control, tolerances, step budget, [`Relaxation`] — and
//! the protocols are lists of them: [`assembly_stages`] for A, B, C, D (C: A's stages, then
//! [`vibration_stage`] on the dilated and mixed state), [`CycleParams::stages`] for the cycle.
//! [`run_stage`] is the one driver: it sets on the simulation only what differs from the stage
//! and relaxes it under a [`StageControl`] (see [`stage`] for the order of the calls, which
//! keeps the trajectories of the code the lists replaced bit for bit). [`assemble_with`],
//! [`vibrate_with`] and [`run_cycle_with`] run these lists; a caller that needs the state or
//! the cost between stages (the speed-accuracy xtask) runs the same list one stage at a time.
//! A stage's label is its resume key in a job directory (`stages.json`, `current.ckpt`).
//!
//! Errors are typed ([`ProtocolError`]): a bad parameter names its field and range
//! ([`ParamError`]); [`GasError`] and [`OutputError`] carry the error they come from.
//!
//! ## Choices where SPEC is silent
//! - The gas is grown to Φ0 = 0.45 by Lubachevsky–Stillinger event-driven dynamics
//!   (`granpack-ed`); random sequential addition remains available for low Φ0.
//! - Assembly from the gas uses a larger inertia cap than the quasi-static cycle
//!   ([`AssemblyParams::assembly_inertia`], default 10⁻³; the cycle uses 10⁻⁴ while loading
//!   and 10⁻⁵ while unloading, see [`CycleParams`]). C's recompression of the mixed state has
//!   its own cap ([`AssemblyParams::recompression_inertia`], default 10⁻⁴): its z* and f0 still
//!   move between 10⁻³ and 10⁻⁴ and no longer below (`docs/physics.md`, §6).
//! - The grains of the gas start at rest (the gas's thermal velocities are discarded): the
//!   compression, not the gas temperature, is what the paper controls
//!   ([`GasVelocities::AtRest`], the default). [`GasVelocities::Thermal`] keeps the
//!   event-driven velocities instead, rescaled to a stated granular temperature (below).
//! - The contact damping during the compression of the gas is the material's ζ = 0.98
//!   unless [`AssemblyParams::assembly_damping_ratio`] sets another; the paper states no
//!   damping. `docs/protocol-d.md` measures what the cap, ζ and the gas velocities do to D.
//! - A and B: once in equilibrium with μ0, μ is set to 0.3 and the state is re-equilibrated;
//!   its rattlers are counted with the frictionless rule (4 contacts) for A, since its
//!   contacts were formed without friction, and with the frictional rule (2) otherwise.
//! - **Grain numbering.** The grains are identical-material beads whose labels carry no
//!   meaning, so the order in which they are numbered is a free choice. Where the soft-sphere
//!   MD starts from an event-driven state (the gas of A, B, D; the mixed packing of C), the
//!   grains are renumbered once in Morton order of their positions
//!   ([`Simulation::sort_spatially`]), so that grains in contact have nearby indices and the
//!   force loop reads memory locally (6–13 % faster per step at N = 4000–32000, measured with
//!   `cargo xtask bench-peers`). The renumbering is a deterministic function of the positions,
//!   so a seed still gives the same sample, bit for bit, for any thread count; grain k of a
//!   state is not grain k of the gas.

mod assembly;
mod cycle;
pub mod dynamic;
mod elastic;
mod ensemble;
mod error;
mod gas;
mod hard_spheres;
pub mod jammed;
pub mod jobs;
mod measure;
mod params;
mod rule;
pub mod stage;

pub use cycle::{
    Branch, CycleParams, CycleRecord, DEFAULT_RATE_CAP, LOADING_MAX_INERTIA, ModuliWhen,
    UNLOADING_MAX_INERTIA, run_cycle, run_cycle_with,
};
pub use ensemble::{
    EnsembleDir, EnsembleParams, JobEvent, JobProgress, JobSpec, SampleResult, ensemble_jobs,
    mean_rms, run_ensemble, run_ensemble_in,
};
pub use error::{GasError, OutputError};
pub use hard_spheres::{HARD_SPHERE_DIAMETER, hard_spheres, hard_spheres_min_grains};
pub use jammed::{JammedParams, JammedReport, jammed_state};
pub use jobs::{JobDir, StageControl, StageStart, Uninterrupted};
pub use rule::{RattlerRule, RecordStop};
pub use stage::{Stage, assembly_stages, initial_friction, run_stage, vibration_stage};

pub use elastic::{ModuliRecord, moduli, network, options_for};
pub use measure::{MOBILIZATION_BINS, Measurements, backbone, measure};

use glam::DVec3;
use granpack_core::{Cell, Grains, ParamError, Rng, check_positive, check_range};
use granpack_md::{MdError, MdParams, Residuals, Simulation, StopReason};
use serde::{Deserialize, Serialize};
use std::time::Instant;

pub use assembly::{
    assemble, assemble_with, equilibrate, equilibrate_with, make_record, relax_with, vibrate,
    vibrate_with,
};
pub use gas::{gas, granular_temperature, random_sequential_addition};
pub use params::{
    ASSEMBLY_MAX_INERTIA, AssemblyParams, GasMethod, GasVelocities, Protocol,
    RECOMPRESSION_MAX_INERTIA, Relaxation,
};

/// Errors of the procedures.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProtocolError {
    /// A parameter is out of range.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The MD driver refused the state or parameters.
    #[error(transparent)]
    Md(#[from] MdError),
    /// A stage ended without equilibrium.
    #[error("stage `{stage}` did not reach equilibrium: {}", reason.describe())]
    NoEquilibrium {
        /// The stage.
        stage: String,
        /// Why it stopped.
        reason: StopReason,
    },
    /// The gas (or the event-driven mixing of C) could not be made.
    #[error("gas: {0}")]
    Gas(#[from] GasError),
    /// Writing or reading back a result (checkpoint, record, log) failed.
    #[error("output: {0}")]
    Output(#[from] OutputError),
    /// A stop was requested (SIGINT, SIGTERM): the stage was checkpointed and can be resumed.
    #[error("interrupted in stage `{stage}` (checkpointed)")]
    Interrupted {
        /// The stage that was suspended.
        stage: String,
    },
    /// A job directory holds a run made with other parameters.
    #[error(
        "{dir}: holds a run made with other parameters ({field}: {found} there, {wanted} now); use another output directory or remove it"
    )]
    OtherRun {
        /// The job directory.
        dir: String,
        /// The first parameter that differs (JSON path).
        field: String,
        /// Its value in the directory.
        found: String,
        /// Its value asked for now.
        wanted: String,
    },
    /// An error inside one job of an ensemble (e.g. `C#1`).
    #[error("job {job}: {error}")]
    InJob {
        /// The job label: protocol and sample.
        job: String,
        /// What went wrong.
        error: Box<ProtocolError>,
    },
}

/// What a progress callback is told at each equilibrium check.
#[derive(Debug, Clone)]
pub struct Progress<'a> {
    /// Stage name (e.g. `compress gas, mu=0`).
    pub stage: &'a str,
    /// Steps done in this stage.
    pub steps: u64,
    /// Measured mean pressure (Pa).
    pub pressure: f64,
    /// Target pressure (Pa).
    pub target: f64,
    /// Packing fraction.
    pub packing_fraction: f64,
    /// Equilibrium residuals.
    pub residuals: Residuals,
    /// Wall seconds since the stage started.
    pub wall_seconds: f64,
}

/// One equilibrium state and how it was obtained (what `record.json` holds).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// Assembly protocol of the sample.
    pub protocol: Protocol,
    /// Number of grains N.
    pub grains: usize,
    /// Seed.
    pub seed: u64,
    /// Target confining pressure (Pa).
    pub pressure_pa: f64,
    /// Friction coefficient of the state's contacts.
    pub friction: f64,
    /// All measurements.
    #[serde(flatten)]
    pub measurements: Measurements,
    /// MD steps of the last stage.
    pub steps: u64,
    /// Total MD steps to obtain the state from the gas (or from the previous state).
    pub total_steps: u64,
    /// Wall time (s) to obtain the state.
    pub wall_seconds: f64,
    /// Stop reason of the last stage (`equilibrium` for a valid state).
    pub stop_reason: RecordStop,
    /// Final equilibrium residuals.
    pub residuals: Residuals,
}

/// An assembled state.
#[derive(Debug, Clone)]
pub struct Assembled {
    /// The simulation, in equilibrium at the requested pressure.
    pub sim: Simulation,
    /// Its record.
    pub record: Record,
    /// The rattler rule of its contacts (frictional if they were formed with friction).
    pub rattler_rule: RattlerRule,
    /// The random stream after assembly (saved in the checkpoint).
    pub rng: Rng,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rsa_has_no_overlaps_brute_force() {
        let mut rng = Rng::new(4);
        let (cell, pos) = random_sequential_addition(300, 1e-3, 0.3, &mut rng).unwrap();
        for i in 0..pos.len() {
            for j in 0..i {
                assert!(cell.branch(pos[j] - pos[i]).length() >= 1e-3);
            }
        }
        let phi = 300.0 * std::f64::consts::PI / 6.0 * 1e-9 / cell.volume();
        assert!((phi - 0.3).abs() < 1e-12);
    }

    #[test]
    fn protocol_parsing_names_the_field() {
        assert_eq!("C".parse::<Protocol>().unwrap(), Protocol::C);
        let e = "E".parse::<Protocol>().unwrap_err();
        assert_eq!(e.field, "protocol");
    }

    #[test]
    fn bad_params_are_refused() {
        let p = AssemblyParams {
            grains: 1,
            ..AssemblyParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "grains");
        let p = AssemblyParams {
            pressure: f64::NAN,
            ..AssemblyParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "pressure");
    }

    #[test]
    fn bad_gas_velocities_and_assembly_damping_name_the_field() {
        for (gv, method, field) in [
            (0.0, GasMethod::Growth, "gas_velocities.pressure_ratio"),
            (-1.0, GasMethod::Growth, "gas_velocities.pressure_ratio"),
            (f64::NAN, GasMethod::Growth, "gas_velocities.pressure_ratio"),
            (101.0, GasMethod::Growth, "gas_velocities.pressure_ratio"),
            (1.0, GasMethod::RandomSequentialAddition, "gas_velocities"),
        ] {
            let p = AssemblyParams {
                gas_velocities: GasVelocities::Thermal { pressure_ratio: gv },
                gas_method: method,
                gas_packing_fraction: 0.3,
                ..AssemblyParams::default()
            };
            assert_eq!(p.validate().unwrap_err().field, field, "{gv} {method:?}");
        }
        for zeta in [-0.1, f64::INFINITY, 1e4] {
            let p = AssemblyParams {
                assembly_damping_ratio: Some(zeta),
                ..AssemblyParams::default()
            };
            assert_eq!(p.validate().unwrap_err().field, "assembly_damping_ratio");
        }
        let ok = AssemblyParams {
            gas_velocities: GasVelocities::Thermal {
                pressure_ratio: 1.0,
            },
            assembly_damping_ratio: Some(0.05),
            ..AssemblyParams::default()
        };
        ok.validate().unwrap();
    }

    #[test]
    fn older_configs_load_with_the_new_fields_at_their_defaults() {
        // A config written before the fields existed: they take their defaults.
        let p: AssemblyParams = serde_json::from_str(r#"{"grains": 300, "seed": 4}"#).unwrap();
        assert_eq!(p.gas_velocities, GasVelocities::AtRest);
        assert_eq!(p.assembly_damping_ratio, None);
        let thermal = AssemblyParams {
            gas_velocities: GasVelocities::Thermal {
                pressure_ratio: 2.0,
            },
            assembly_damping_ratio: Some(0.3),
            ..AssemblyParams::default()
        };
        let back: AssemblyParams =
            serde_json::from_str(&serde_json::to_string(&thermal).unwrap()).unwrap();
        assert_eq!(back, thermal);
    }

    /// The thermal gas keeps the event-driven velocities (one common factor), at the
    /// temperature whose hard-sphere pressure is P: checked against the collider's own
    /// virial pressure measured in an elastic run from the rescaled velocities.
    #[test]
    fn thermal_gas_keeps_the_event_driven_velocities_at_the_pressure_of_p() {
        let base = AssemblyParams {
            grains: 400,
            ..AssemblyParams::default()
        };
        let thermal = AssemblyParams {
            gas_velocities: GasVelocities::Thermal {
                pressure_ratio: 1.0,
            },
            ..base.clone()
        };
        let (cell0, rest) = gas(&base, &mut Rng::new(7)).unwrap();
        let (cell1, hot) = gas(&thermal, &mut Rng::new(7)).unwrap();
        assert!(rest.velocities.iter().all(|v| *v == DVec3::ZERO));
        assert_eq!(cell0, cell1);
        assert_eq!(rest.positions, hot.positions);
        assert!(hot.spins.iter().all(|w| *w == DVec3::ZERO));
        // The same event-driven run, made directly: its velocities times one factor.
        let ed = granpack_ed::grow_gas(&rest.radii, &rest.masses, 0.45, &mut Rng::new(7)).unwrap();
        let scale = hot.velocities[0].x / ed.velocities[0].x;
        assert!(scale > 0.0);
        for (h, e) in hot.velocities.iter().zip(&ed.velocities) {
            assert!((*h - *e * scale).length() <= 1e-12 * h.length().max(1e-300));
        }
        // k T from the definition, against P V / (N Z_CS(0.45)) written out here.
        let n = 400.0;
        let ke: f64 = hot
            .masses
            .iter()
            .zip(&hot.velocities)
            .map(|(m, v)| 0.5 * m * v.length_squared())
            .sum();
        let kt = 2.0 / 3.0 * ke / n;
        let eta: f64 = 0.45;
        let z_cs = (1.0 + eta + eta * eta - eta.powi(3)) / (1.0 - eta).powi(3);
        let want = 1e4 * cell1.volume() / (n * z_cs);
        assert!((kt / want - 1.0).abs() < 1e-12, "kT {kt:e} vs {want:e}");
        // The collider's virial pressure of that gas is the confining pressure.
        let mixed = granpack_ed::mix(
            &cell1,
            &hot.positions,
            &hot.radii,
            &hot.masses,
            &hot.velocities,
            40.0,
        )
        .unwrap();
        let p_hs = mixed.report.reduced_pressure * n * kt / cell1.volume();
        assert!(
            (p_hs / 1e4 - 1.0).abs() < 0.05,
            "hard-sphere pressure {p_hs} Pa"
        );
    }

    /// A lower damping during the compression is used there and then replaced by the
    /// material's: the returned state carries ζ = 0.98 and is in equilibrium with it.
    #[test]
    fn assembly_damping_is_restored_and_the_state_reequilibrated() {
        let low = AssemblyParams {
            grains: 150,
            seed: 3,
            assembly_damping_ratio: Some(0.3),
            ..AssemblyParams::default()
        };
        let out = assemble(Protocol::D, &low, &mut |_| {}).unwrap();
        assert_eq!(out.sim.params().material.damping_ratio, 0.98);
        assert_eq!(out.record.stop_reason, "equilibrium");
        assert!(
            out.sim
                .residuals()
                .worst(&out.sim.params().tolerances)
                .is_none()
        );
        let plain = assemble(
            Protocol::D,
            &AssemblyParams {
                assembly_damping_ratio: None,
                ..low.clone()
            },
            &mut |_| {},
        )
        .unwrap();
        // Different dynamics, different packings (same gas).
        assert_ne!(out.sim.grains().positions, plain.sim.grains().positions);
        assert!(out.record.total_steps > out.record.steps);
    }
}
