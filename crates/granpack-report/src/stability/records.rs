//! The raw results of the stability maps, as `stability.json` holds them: one record per run
//! of each map. Written by `granpack_studies::stability`, read back by [`super::render`].

use super::float;
use serde::{Deserialize, Serialize};

/// Everything measured, for stability.json; the report is rendered from it alone.
#[derive(Debug, Serialize, Deserialize)]
pub struct StabilityResults {
    /// The command line that produced the results (after `cargo xtask`).
    #[serde(default)]
    pub command: String,
    /// "dev" or "release".
    #[serde(default)]
    pub build: String,
    /// Grains of the event-driven growth runs.
    #[serde(default)]
    pub ed_grains: usize,
    /// FCC unit cells per side of the moduli networks.
    #[serde(default)]
    pub fcc_cells: usize,
    /// The Δt map.
    pub dt: Vec<DtPoint>,
    /// The cell-control map.
    pub cell: Vec<CellPoint>,
    /// The I_max values of the cell map.
    #[serde(default)]
    pub cell_max_inertia: Vec<f64>,
    /// The tangential-law loop, one point per amplitude.
    pub tangential: Vec<LoopPoint>,
    /// The event-driven growths towards each target.
    pub ed_targets: Vec<EdPoint>,
    /// The windows of the monitored growth.
    pub ed_monitor: Vec<EdWindow>,
    /// The moduli networks.
    pub moduli: Vec<ModuliPoint>,
    /// Wall seconds of each map and of the whole task (`total`).
    pub wall_seconds: Vec<(String, f64)>,
}

/// One run of the Δt map.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DtPoint {
    /// c_Δt.
    pub c: f64,
    /// Damping ratio ζ.
    pub zeta: f64,
    /// max_t |E(t) − E0| / E0 over the run (until the stop).
    #[serde(with = "float")]
    pub drift: f64,
    /// max_t (E(t) − E0) / E0: energy created (the damped runs only lose energy when stable).
    #[serde(with = "float")]
    pub rise: f64,
    /// Stop reason name.
    pub stop: String,
    /// Stop detail.
    pub detail: String,
    /// Steps run.
    pub steps: u64,
}

/// One run of the cell-control map.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CellPoint {
    /// cell_mass_factor.
    pub mass_factor: f64,
    /// I_max.
    pub max_inertia: f64,
    /// max p(t) / P_target − 1 (P_target = 1.5 P0).
    #[serde(with = "float")]
    pub overshoot: f64,
    /// |p − P_target| / P_target at the end of the run.
    #[serde(with = "float")]
    pub final_error: f64,
    /// Crossings of the target pressure (oscillation count).
    pub crossings: usize,
    /// Time to first reach the target, in units of the time at the strain-rate cap.
    #[serde(with = "float")]
    pub rise_time: f64,
    /// Stop reason name.
    pub stop: String,
    /// Steps run.
    pub steps: u64,
    /// (t / t_cap, p / P_target) samples.
    #[serde(with = "float::pairs")]
    pub series: Vec<(f64, f64)>,
}

/// Energy created by one contact on a closed loading loop.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LoopPoint {
    /// Relative normal amplitude A: h = h0 (1 + A sin φ).
    pub amplitude: f64,
    /// Energy created per cycle, plain law, relative to the Hertz energy at h0.
    #[serde(with = "float")]
    pub plain: f64,
    /// Same, energy-consistent law.
    #[serde(with = "float")]
    pub consistent: f64,
}

/// Outcome of `grow_gas_with` towards one target.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EdPoint {
    /// Target Φ.
    pub target: f64,
    /// "ok" or "target_unreachable" (or another error name).
    pub outcome: String,
    /// Φ reached.
    #[serde(with = "float")]
    pub reached: f64,
    /// Collisions of the growth (and thermalization).
    pub collisions: u64,
    /// Reduced pressure after 50 collisions per grain of mixing (successful targets).
    #[serde(with = "float::option")]
    pub reduced_pressure: Option<f64>,
    /// Collisions per grain per unit time (1/s, thermal speed = 1 diameter/s) during mixing.
    #[serde(with = "float::option")]
    pub collision_rate: Option<f64>,
    /// min over pairs of (distance − σ)/σ of the final state (negative = overlap).
    #[serde(with = "float::option")]
    pub min_gap: Option<f64>,
    /// Error message, if any.
    pub detail: String,
    /// Wall time (s).
    #[serde(with = "float")]
    pub wall: f64,
}

/// One window of the monitored growth.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EdWindow {
    /// Φ at the end of the window.
    #[serde(with = "float")]
    pub phi: f64,
    /// Reduced pressure over the window.
    #[serde(with = "float")]
    pub z: f64,
    /// Collisions per grain per unit time over the window (1/s).
    #[serde(with = "float")]
    pub rate: f64,
    /// Events per unit time (1/s).
    #[serde(with = "float")]
    pub event_rate: f64,
    /// min over listed pairs of (distance − σ)/σ at the end of the window.
    #[serde(with = "float")]
    pub min_gap: f64,
}

/// One network of the moduli map.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModuliPoint {
    /// Fraction of FCC contacts kept.
    pub keep: f64,
    /// z* on the structure (rattlers removed).
    #[serde(with = "float")]
    pub z_star: f64,
    /// Rattlers removed.
    pub rattlers: usize,
    /// Outcome with FloppyPolicy::Remove and CG: "ok" or the error kind.
    pub cg_outcome: String,
    /// CG iterations (max over the six right-hand sides) when it converged.
    pub cg_iterations: Option<usize>,
    /// Floppy modes removed (CG run).
    pub floppy_modes: Option<usize>,
    /// Outcome of the direct solve with FloppyPolicy::Remove.
    pub direct_outcome: String,
    /// Outcome of the direct solve with FloppyPolicy::Error.
    pub strict_outcome: String,
    /// Outcome with the rattler rule off (min_contacts = 0) and FloppyPolicy::Error.
    pub rattlers_in_outcome: String,
    /// Bulk modulus (direct, N/m² for these networks) when it exists.
    #[serde(with = "float::option")]
    pub bulk: Option<f64>,
}
