//! The raw records of a speed-accuracy run (`results.json`): what was run (the knob values) and
//! what each run measured and cost. Written by `granpack_studies::speed_accuracy`, read back
//! here for the analysis, so that a report can be redrawn from committed records alone.

use granpack_md::{MdParams, RateCap};
use granpack_protocol::{LOADING_MAX_INERTIA, UNLOADING_MAX_INERTIA};
use serde::{Deserialize, Serialize};

/// Assembly cap of `--quick` (fewer steps than the default 10⁻³; quick numbers mean little).
pub const QUICK_CAP: f64 = 3e-3;

/// Names of the judged quantities, in the order of [`Quantities::judged`].
pub const JUDGED: [&str; 4] = ["phi", "z_star", "B", "G"];

/// Simulated duration of the drift runs, in units of √(m_min/K_N,max) at the start.
pub const DRIFT_DURATION: f64 = 300.0;

/// What a run cost.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Cost {
    /// Wall time (s); inflated by the load of the machine.
    pub wall: f64,
    /// CPU time of the thread that ran it (s); `None` when not measurable.
    pub cpu: Option<f64>,
    /// MD steps (0 for runs without MD).
    pub steps: u64,
}

impl Cost {
    /// CPU seconds when measured, otherwise wall seconds.
    pub fn seconds(&self) -> f64 {
        self.cpu.unwrap_or(self.wall)
    }

    /// Sum of two costs (CPU time only when both have it).
    pub fn plus(self, o: Cost) -> Cost {
        Cost {
            wall: self.wall + o.wall,
            cpu: match (self.cpu, o.cpu) {
                (Some(a), Some(b)) => Some(a + b),
                _ => None,
            },
            steps: self.steps + o.steps,
        }
    }
}

/// The four quantities every knob is judged on (and f0, reported).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Quantities {
    /// Packing fraction Φ.
    pub phi: f64,
    /// Backbone coordination z*.
    pub z_star: f64,
    /// Rattler fraction f0 (reported, not judged).
    pub f0: f64,
    /// Bulk modulus B (Pa), stiffness matrix, direct solve, no geometric terms.
    pub bulk: f64,
    /// Shear modulus G (Pa).
    pub shear: f64,
}

impl Quantities {
    /// (Φ, z*, B, G).
    pub fn judged(&self) -> [f64; 4] {
        [self.phi, self.z_star, self.bulk, self.shear]
    }
}

/// Result of a drift run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Drift {
    /// c_Δt.
    pub c: f64,
    /// max_t |E(t) − E0| / E0.
    pub drift: f64,
    /// Stop reason name (`steps_done` when it ran its time).
    pub stop: String,
    /// Cost.
    pub cost: Cost,
}

/// One moduli computation of the solver sweep.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModuliRun {
    /// Label (`direct`, `CG 1e-6`, ...).
    pub label: String,
    /// Geometric (prestress) terms included.
    pub geometric: bool,
    /// CG tolerance (`None` for the direct solver).
    pub tolerance: Option<f64>,
    /// B (Pa) or NaN when the solve failed.
    pub bulk: f64,
    /// G (Pa) or NaN.
    pub shear: f64,
    /// CG iterations.
    pub iterations: Option<usize>,
    /// Smallest wall time over the repeats (s).
    pub wall: f64,
    /// Error message of a failed solve.
    pub error: Option<String>,
}

/// A with/without comparison ("model no more than a scene needs").
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WithWithout {
    /// What is skipped.
    pub what: String,
    /// The scene.
    pub scene: String,
    /// Cost with the saving (the default).
    pub with: Cost,
    /// Cost without it.
    pub without: Cost,
    /// Results compared: (name, with, without).
    pub results: Vec<(String, f64, f64)>,
}

/// One assembled sample.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SampleRow {
    /// N.
    pub grains: usize,
    /// Seed.
    pub seed: u64,
    /// Assembly cap used.
    pub cap: f64,
    /// Quantities of the 10 kPa A state.
    pub q: Quantities,
    /// Cost of the gas.
    pub gas: Cost,
    /// Cost of the μ = 0 stage.
    pub frictionless: Cost,
    /// Cost of the μ = 0.3 stage.
    pub friction_on: Cost,
}

impl SampleRow {
    /// Total cost of the sample.
    pub fn total(&self) -> Cost {
        self.gas.plus(self.frictionless).plus(self.friction_on)
    }
}

/// Measured part of a segment run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SegRaw {
    /// Quantities at the top pressure.
    pub top: Quantities,
    /// Quantities back at 10 kPa.
    pub back: Quantities,
    /// MD cost of the segment.
    pub cost: Cost,
}

/// One segment run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SegRow {
    /// Knob settings.
    pub key: SegKey,
    /// Seed of the base state.
    pub seed: u64,
    /// Result or failure message.
    pub result: Result<SegRaw, String>,
}

/// MD settings of one segment run: (I_max, c_Δt, tolerance scale, rate control).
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
}

/// The knob values of a run (`results.json`'s `plan`). `Default` is [`Knobs::full`], the
/// sweeps behind `docs/speed-accuracy/SPEED-ACCURACY.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Knobs {
    /// I_max values of the cycle segment; the smallest is the reference (default: 10⁻², 10⁻³,
    /// 10⁻⁴, 10⁻⁵).
    pub inertia: Vec<f64>,
    /// c_Δt values of the segments; the smallest is the reference (default: 0.02, 0.05, 0.1,
    /// 0.15, 0.2, 0.3).
    pub dt_factor: Vec<f64>,
    /// c_Δt values of the drift runs (default: 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.5).
    pub drift_factor: Vec<f64>,
    /// Tolerance scales (force, torque, stress; kinetic ∝ scale²); the smallest is the
    /// reference (default: 10⁻³, 3·10⁻⁴, 10⁻⁴, 3·10⁻⁵, 10⁻⁵).
    pub tolerance: Vec<f64>,
    /// Assembly caps (`AssemblyParams::assembly_inertia`); the smallest is the reference
    /// (default: 10⁻², 3·10⁻³, 10⁻³, 3·10⁻⁴, 10⁻⁴).
    pub assembly_cap: Vec<f64>,
    /// CG tolerances, no geometric terms (default: 10⁻³, 10⁻⁴, 10⁻⁶, 10⁻⁸, 10⁻¹⁰, 10⁻¹²).
    pub cg: Vec<f64>,
    /// CG tolerances with geometric terms (default: 10⁻⁶, 10⁻¹⁰).
    pub cg_geometric: Vec<f64>,
    /// Repeats of each moduli solve, the smallest time is kept (default: 5).
    pub repeats: usize,
    /// Bands of [`RateCap::Proportional`] on the cycle's split caps (loading
    /// [`LOADING_MAX_INERTIA`], unloading [`UNLOADING_MAX_INERTIA`]), judged against the
    /// I_max reference; the fixed cap on the same split caps is always run beside them
    /// (default: 0.3, 0.1, 0.03, 0.01).
    #[serde(default)]
    pub rate_band: Vec<f64>,
    /// Far inertia of those runs (default: 10⁻³).
    #[serde(default = "default_rate_far")]
    pub rate_far: f64,
}

fn default_rate_far() -> f64 {
    1e-3
}

impl Default for Knobs {
    fn default() -> Self {
        Self::full()
    }
}

impl Knobs {
    /// The default sweeps (every knob).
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

/// The run's context.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Meta {
    /// Command line.
    pub command: String,
    /// CPU model and date.
    pub machine: String,
    /// Cores.
    pub cores: usize,
    /// Worker threads.
    pub threads: usize,
    /// Base N.
    pub grains: usize,
    /// N of the assembly-cap sweep.
    pub cap_grains: usize,
    /// Sizes of the N sweep.
    pub sizes: Vec<usize>,
    /// Seeds per size.
    pub seeds: u64,
    /// First seed.
    pub seed: u64,
    /// Top pressure of the segment (Pa).
    pub p_top: f64,
    /// Quick mode.
    pub quick: bool,
    /// Wall seconds of the whole run.
    pub wall: f64,
    /// CPU seconds of the whole process.
    pub cpu: f64,
    /// Load average at the start.
    pub load_before: Option<String>,
    /// Load average at the end.
    pub load_after: Option<String>,
    /// Default MD parameters of the code at the time of the run.
    pub md_defaults: MdParams,
    /// Default assembly cap of the code at the time of the run.
    pub assembly_inertia_default: f64,
}

/// Everything measured (`results.json`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Raw {
    /// Context.
    pub meta: Meta,
    /// Knob values.
    pub plan: Knobs,
    /// N-sweep samples (default assembly cap).
    pub samples: Vec<SampleRow>,
    /// Assembly-cap sweep at `meta.cap_grains`, first seed.
    pub caps: Vec<(f64, Result<SampleRow, String>)>,
    /// Segment runs.
    pub segments: Vec<SegRow>,
    /// Drift runs.
    pub drift: Vec<Drift>,
    /// Moduli scenes: (name, N, uses the segment targets).
    pub moduli_scenes: Vec<(String, usize, bool)>,
    /// Moduli solves: (scene, run).
    pub moduli: Vec<(String, ModuliRun)>,
    /// MD cost (CPU s) of the state of each moduli scene, to put the solve times in proportion.
    pub moduli_state_cost: Vec<f64>,
    /// With/without rows.
    pub with_without: Vec<WithWithout>,
    /// Failed with/without rows.
    pub with_without_failed: Vec<String>,
    /// Δt at 10 kPa of the base state (s).
    pub dt_low: f64,
    /// Δt of the rule at the 100 MPa target (s).
    pub dt_cycle_max: f64,
}
