//! The data of a simulation: the stress target of the cell, the view of one contact, and the
//! full serializable state ([`SimulationState`]) that checkpoints hold.

use super::*;

/// What the cell is asked to do, axis by axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StressTarget {
    /// Target normal stresses σ_target,αα (Pa, compression positive) on controlled axes.
    pub stress: DVec3,
    /// Which axes are stress-controlled; the others deform at `strain_rate`.
    pub controlled: [bool; 3],
    /// Imposed strain rates (1/s, compression positive) on axes that are not controlled.
    pub strain_rate: DVec3,
    /// Pressure scale P (Pa) for the reduced tolerances, the inertia cap and the time step.
    pub pressure_scale: f64,
}

impl StressTarget {
    /// Isotropic stress control `σ_target = P·1`.
    pub fn isotropic(pressure: f64) -> Self {
        Self {
            stress: DVec3::splat(pressure),
            controlled: [true; 3],
            strain_rate: DVec3::ZERO,
            pressure_scale: pressure,
        }
    }

    /// Per-axis stress targets (triaxial states); the pressure scale is their mean.
    pub fn per_axis(stress: DVec3) -> Self {
        Self {
            stress,
            controlled: [true; 3],
            strain_rate: DVec3::ZERO,
            pressure_scale: (stress.x + stress.y + stress.z) / 3.0,
        }
    }

    /// A fixed cell (no axis controlled, zero strain rate); `pressure_scale` (Pa) still sets
    /// the reduced units and the time step.
    pub fn fixed_cell(pressure_scale: f64) -> Self {
        Self {
            stress: DVec3::ZERO,
            controlled: [false; 3],
            strain_rate: DVec3::ZERO,
            pressure_scale,
        }
    }

    pub(super) fn validate(&self) -> Result<(), ParamError> {
        granpack_core::check_positive("pressure", self.pressure_scale)?;
        for a in 0..3 {
            if self.controlled[a] {
                granpack_core::check_positive("stress target", self.stress[a])?;
            } else if !self.strain_rate[a].is_finite() {
                return Err(ParamError::new(
                    "strain_rate",
                    self.strain_rate[a],
                    "finite",
                ));
            }
        }
        Ok(())
    }
}

/// One contact of the current state, as measurements and the moduli need it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactView {
    /// First grain.
    pub i: usize,
    /// Second grain.
    pub j: usize,
    /// Image shift: `branch = r_j − r_i − shift ⊙ L`.
    pub shift: IVec3,
    /// Branch vector r_ij (m).
    pub branch: DVec3,
    /// Unit normal from i to j.
    pub normal: DVec3,
    /// Deflection h (m).
    pub deflection: f64,
    /// Total normal force F_N (N), elastic + viscous, ≥ 0.
    pub normal_force: f64,
    /// Elastic (Hertz) normal force (N).
    pub elastic_normal_force: f64,
    /// Elastic tangential force exerted by i on j (N).
    pub tangential_force: DVec3,
    /// Normal stiffness K_N (N/m).
    pub normal_stiffness: f64,
    /// Tangential stiffness K_T (N/m).
    pub tangential_stiffness: f64,
    /// Coulomb cap reached at the last step.
    pub sliding: bool,
}

/// Everything needed to continue a run bit-exactly (what a checkpoint stores).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulationState {
    /// Run parameters.
    pub params: MdParams,
    /// Cell.
    pub cell: Cell,
    /// Grains.
    pub grains: Grains,
    /// Cell control target.
    pub target: StressTarget,
    /// Cell strain rate ε̇ (1/s, compression positive).
    pub strain_rate: DVec3,
    /// Cell strain acceleration ε̈ from the last force evaluation (1/s²).
    pub strain_accel: DVec3,
    /// Simulated time (s).
    pub time: f64,
    /// Steps done.
    pub steps: u64,
    /// Current time step (s).
    pub dt: f64,
    /// Neighbour pairs (i < j, sorted).
    pub(super) pairs: Vec<[u32; 2]>,
    /// Tangential histories, one per pair.
    pub(super) histories: Vec<ContactHistory>,
    /// Last per-pair outputs.
    pub(super) outputs: Vec<PairOut>,
    /// Net contact force per grain (N).
    pub(super) forces: Vec<DVec3>,
    /// Net contact torque per grain (N m).
    pub(super) torques: Vec<DVec3>,
    /// Measured stress tensor (Pa).
    pub(super) stress: DMat3,
    /// Positions and cell at the last neighbour build.
    pub(super) reference_positions: Vec<DVec3>,
    pub(super) reference_cell: Cell,
    /// max over contacts of h − MAX_OVERLAP (R_i + R_j) at the last evaluation (m).
    pub(super) overlap_excess: f64,
    /// Kinetic energy threshold for the runaway detector (J).
    pub(super) runaway_energy: f64,
    /// Δt √(K_N,max/m_min) with the stiffest contact at the last Δt evaluation.
    pub(super) time_step_ratio: f64,
    /// `steps` at the last spatial sort (0: none since the state began), for
    /// [`MdParams::spatial_sort`].
    pub(super) sorted_at_step: u64,
}
