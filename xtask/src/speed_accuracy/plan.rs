//! What to run: the plan (quick or full; the knobs and their values) and the key of one segment
//! of a run.

use super::*;

/// The sweeps of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PlanChoice {
    /// Every knob.
    Full,
    /// The cycle's rate control only.
    Rate,
}

/// Assembly cap of `--quick` (fewer steps than the default 10⁻³; quick numbers mean little).
pub const QUICK_CAP: f64 = 3e-3;

/// Default N of the base state (chosen by measured cost, see SPEED-ACCURACY.md).
pub const DEFAULT_GRAINS: usize = 500;

/// The knob values of a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    /// I_max values of the cycle segment; the smallest is the reference.
    pub inertia: Vec<f64>,
    /// c_Δt values of the segments; the smallest is the reference.
    pub dt_factor: Vec<f64>,
    /// c_Δt values of the drift runs.
    pub drift_factor: Vec<f64>,
    /// Tolerance scales (force, torque, stress; kinetic ∝ scale²); the smallest is the reference.
    pub tolerance: Vec<f64>,
    /// Assembly caps (`AssemblyParams::assembly_inertia`); the smallest is the reference.
    pub assembly_cap: Vec<f64>,
    /// CG tolerances (no geometric terms).
    pub cg: Vec<f64>,
    /// CG tolerances with geometric terms.
    pub cg_geometric: Vec<f64>,
    /// Repeats of each moduli solve (the smallest time is kept).
    pub repeats: usize,
    /// Bands of [`RateCap::Proportional`] on the cycle's split caps (loading
    /// [`LOADING_MAX_INERTIA`], unloading [`UNLOADING_MAX_INERTIA`]), judged against the
    /// I_max reference; the fixed cap on the same split caps is always run beside them.
    #[serde(default)]
    pub rate_band: Vec<f64>,
    /// Far inertia of those runs.
    #[serde(default = "default_rate_far")]
    pub rate_far: f64,
}

pub(crate) fn default_rate_far() -> f64 {
    1e-3
}

impl Plan {
    /// The default sweeps.
    pub fn full() -> Self {
        Self {
            inertia: vec![1e-2, 1e-3, 1e-4, 1e-5],
            dt_factor: vec![0.02, 0.05, 0.1, 0.15, 0.2, 0.3],
            drift_factor: vec![0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5],
            tolerance: vec![1e-3, 3e-4, 1e-4, 3e-5, 1e-5],
            assembly_cap: vec![1e-2, 3e-3, 1e-3, 3e-4, 1e-4],
            cg: vec![1e-3, 1e-4, 1e-6, 1e-8, 1e-10, 1e-12],
            cg_geometric: vec![1e-6, 1e-10],
            repeats: 5,
            rate_band: vec![0.3, 0.1, 0.03, 0.01],
            rate_far: default_rate_far(),
        }
    }

    /// `--plan rate`: the cycle's rate control only, with what its judgement needs (the
    /// default segment on every seed for the targets, the I_max reference 10⁻⁵) and one value
    /// of every other knob, so that every section of the report still has its default point.
    pub fn rate() -> Self {
        let d = MdParams::default();
        Self {
            inertia: vec![d.max_inertia, UNLOADING_MAX_INERTIA],
            dt_factor: vec![d.time_step_factor],
            drift_factor: vec![d.time_step_factor],
            tolerance: vec![d.tolerances.force],
            assembly_cap: vec![],
            cg: vec![1e-10],
            cg_geometric: vec![1e-10],
            repeats: 1,
            ..Self::full()
        }
    }

    /// `--quick`: two values per knob.
    pub fn quick() -> Self {
        Self {
            inertia: vec![1e-3, 1e-4],
            dt_factor: vec![0.05, 0.1],
            drift_factor: vec![0.1, 0.2],
            tolerance: vec![1e-3, 1e-4],
            assembly_cap: vec![1e-2, QUICK_CAP],
            cg: vec![1e-4, 1e-10],
            cg_geometric: vec![1e-10],
            repeats: 1,
            rate_band: vec![0.1],
            rate_far: default_rate_far(),
        }
    }
}

/// MD settings of one segment run: (I_max, c_Δt, tolerance scale).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegKey {
    /// I_max.
    pub inertia: f64,
    /// c_Δt.
    pub dt_factor: f64,
    /// Force tolerance (torque and stress scaled with it, kinetic with its square).
    pub tolerance: f64,
    /// I_max of the unloading stages (after the top); `None`: `inertia` on both branches.
    #[serde(default)]
    pub unloading_inertia: Option<f64>,
    /// How the cap follows the stress error.
    #[serde(default)]
    pub rate_cap: RateCap,
}

impl SegKey {
    /// The code's defaults.
    pub fn defaults() -> Self {
        Self::defaults_of(&MdParams::default())
    }

    /// The key of the given MD parameters.
    pub fn defaults_of(d: &MdParams) -> Self {
        Self {
            inertia: d.max_inertia,
            dt_factor: d.time_step_factor,
            tolerance: d.tolerances.force,
            unloading_inertia: None,
            rate_cap: d.rate_cap,
        }
    }

    /// The cycle's split caps (loading, unloading) with rate control `rate_cap`.
    pub fn split(rate_cap: RateCap) -> Self {
        Self {
            inertia: LOADING_MAX_INERTIA,
            unloading_inertia: Some(UNLOADING_MAX_INERTIA),
            rate_cap,
            ..Self::defaults()
        }
    }

    /// The MD parameters of this key (all else default).
    pub fn md(&self) -> MdParams {
        let d = MdParams::default();
        MdParams {
            max_inertia: self.inertia,
            time_step_factor: self.dt_factor,
            tolerances: tolerances(self.tolerance),
            rate_cap: self.rate_cap,
            ..d
        }
    }
}
