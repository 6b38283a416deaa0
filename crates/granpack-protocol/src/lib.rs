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
//! ## Choices where SPEC is silent
//! - The gas is grown to Φ0 = 0.45 by Lubachevsky–Stillinger event-driven dynamics
//!   (`granpack-ed`); random sequential addition remains available for low Φ0.
//! - Assembly from the gas uses a larger inertia cap than the quasi-static cycle
//!   ([`AssemblyParams::assembly_inertia`], default 10⁻³; the cycle uses 10⁻⁴ while loading
//!   and 10⁻⁵ while unloading, see [`CycleParams`]).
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

mod cycle;
pub mod dynamic;
mod elastic;
mod ensemble;
pub mod jammed;
pub mod jobs;
mod measure;

pub use cycle::{
    Branch, CycleParams, CycleRecord, DEFAULT_RATE_CAP, LOADING_MAX_INERTIA, ModuliWhen,
    UNLOADING_MAX_INERTIA, run_cycle, run_cycle_with,
};
pub use ensemble::{
    EnsembleDir, EnsembleParams, JobEvent, JobProgress, JobSpec, SampleResult, ensemble_jobs,
    mean_rms, run_ensemble, run_ensemble_in,
};
pub use jammed::{JammedParams, JammedReport, jammed_state};
pub use jobs::{JobDir, StageControl, StageStart, Uninterrupted};

pub use elastic::{ModuliRecord, moduli, network, options_for};
pub use measure::{MOBILIZATION_BINS, Measurements, backbone, measure};

use glam::DVec3;
use granpack_core::{Cell, Grains, ParamError, Rng, check_positive, check_range};
use granpack_md::{MdError, MdParams, Residuals, Simulation, StopReason, StressTarget};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// The four assembly procedures of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Protocol {
    /// Perfect lubrication during assembly (μ0 = 0), then μ = 0.3.
    A,
    /// Imperfect lubrication (μ0 = 0.02), then μ = 0.3.
    B,
    /// "Vibrated": an A state dilated by λ, mixed by event-driven dynamics, recompressed with μ = 0.3.
    C,
    /// Direct compression with μ = 0.3.
    D,
}

impl std::str::FromStr for Protocol {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        match s.trim() {
            "A" | "a" => Ok(Protocol::A),
            "B" | "b" => Ok(Protocol::B),
            "C" | "c" => Ok(Protocol::C),
            "D" | "d" => Ok(Protocol::D),
            other => Err(ParamError::new("protocol", other, "one of A, B, C, D")),
        }
    }
}

impl std::fmt::Display for Protocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{self:?}")
    }
}

/// How the initial gas is made.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GasMethod {
    /// Lubachevsky–Stillinger growth with the event-driven collider (the paper's 0.45 gas).
    Growth,
    /// Random sequential addition (cannot reach beyond ≈ 0.38; kept for tests and comparison).
    RandomSequentialAddition,
}

/// What the grains of the gas carry into the soft-sphere compression.
///
/// The event-driven gas ([`GasMethod::Growth`]) ends with Maxwellian-like velocities at an
/// arbitrary scale (thermal speed one diameter per second, [`granpack_ed::reference_kt`]),
/// which means nothing for the granular material. [`GasVelocities::Thermal`] therefore keeps
/// their directions and relative sizes but rescales all of them by one common factor, so that
/// the granular temperature T (k T = (2/3) E_kin / N, translational) gives the gas at Φ0 the
/// hard-sphere pressure `n k T Z_CS(Φ0) = pressure_ratio · P` (n = N/V, Z_CS the
/// Carnahan–Starling factor): with `pressure_ratio = 1` the gas starts in mechanical balance
/// with the confining pressure, k T ≈ 0.124 P a³ at Φ0 = 0.45 (thermal speed √(kT/m) ≈
/// 0.49 √(P/ρ), about 1 m/s for glass at 10 kPa). Spins start at zero (the hard spheres are
/// smooth).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GasVelocities {
    /// Grains at rest: the event-driven velocities are discarded (the default).
    AtRest,
    /// The event-driven velocities, rescaled so that the gas's hard-sphere pressure is
    /// `pressure_ratio` × P (see the type's docs). Needs [`GasMethod::Growth`].
    Thermal {
        /// Hard-sphere pressure of the gas over the confining pressure P, in (0, 100]
        /// (1 = in balance with P).
        pressure_ratio: f64,
    },
}

impl GasVelocities {
    /// The granular temperature k T (J) that gives a gas of `grains` grains in `volume` (m³)
    /// at packing fraction `phi` the hard-sphere pressure `pressure_ratio · pressure`
    /// (Carnahan–Starling); `None` for [`GasVelocities::AtRest`].
    pub fn temperature(&self, grains: usize, volume: f64, phi: f64, pressure: f64) -> Option<f64> {
        match *self {
            GasVelocities::AtRest => None,
            GasVelocities::Thermal { pressure_ratio } => {
                let n = grains as f64 / volume;
                Some(pressure_ratio * pressure / (n * granpack_ed::carnahan_starling(phi)))
            }
        }
    }
}

/// Parameters of an assembly run; `Default` = the paper (except N, which the caller sets).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AssemblyParams {
    /// Number of grains N (≥ 2).
    pub grains: usize,
    /// Seed of the run's random stream.
    pub seed: u64,
    /// Grain diameter a (m); monodisperse as in the paper.
    pub diameter: f64,
    /// Confining pressure of the assembled state (Pa).
    pub pressure: f64,
    /// Packing fraction of the initial gas.
    pub gas_packing_fraction: f64,
    /// How the gas is made.
    pub gas_method: GasMethod,
    /// Friction coefficient after assembly (and during assembly for C and D).
    pub friction: f64,
    /// Friction during assembly for B.
    pub lubricated_friction: f64,
    /// Inertia-number cap while compressing the gas.
    pub assembly_inertia: f64,
    /// What the gas's grains carry into the compression (default: at rest).
    pub gas_velocities: GasVelocities,
    /// Normal damping ratio ζ of the contacts while the gas is compressed (protocols A, B, D
    /// and the A state of C; not C's recompression), in [0, 1000]; the state is then
    /// re-equilibrated with `md.material.damping_ratio`, which every later stage uses
    /// (default: none, i.e. `md.material.damping_ratio` = 0.98 throughout).
    pub assembly_damping_ratio: Option<f64>,
    /// Protocol C: dilation factor λ of the A state (coordinates and cell).
    pub dilation: f64,
    /// Protocol C: mean collisions per grain of the event-driven mixing.
    pub mixing_collisions: f64,
    /// Step budget of each equilibration stage.
    pub max_steps: u64,
    /// MD parameters (material, time step, tolerances, ...); `md.material.friction` is set by
    /// the protocol stage by stage.
    pub md: MdParams,
}

impl Default for AssemblyParams {
    fn default() -> Self {
        Self {
            grains: 4000,
            seed: 1,
            diameter: 1e-3,
            pressure: 1e4,
            gas_packing_fraction: 0.45,
            gas_method: GasMethod::Growth,
            friction: 0.3,
            lubricated_friction: 0.02,
            assembly_inertia: 1e-3,
            gas_velocities: GasVelocities::AtRest,
            assembly_damping_ratio: None,
            dilation: 1.005,
            mixing_collisions: 50.0,
            max_steps: 20_000_000,
            md: MdParams::default(),
        }
    }
}

impl AssemblyParams {
    /// Validate every field; the error names the field and its allowed range.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.grains < 2 || self.grains > 50_000_000 {
            return Err(ParamError::new("grains", self.grains, "[2, 50000000]"));
        }
        check_positive("diameter", self.diameter)?;
        check_positive("pressure", self.pressure)?;
        let max_gas = match self.gas_method {
            GasMethod::Growth => 0.70,
            GasMethod::RandomSequentialAddition => 0.35,
        };
        check_range(
            "gas_packing_fraction",
            self.gas_packing_fraction,
            1e-3,
            max_gas,
        )?;
        check_range("friction", self.friction, 0.0, 10.0)?;
        check_range("lubricated_friction", self.lubricated_friction, 0.0, 10.0)?;
        check_range("assembly_inertia", self.assembly_inertia, 1e-7, 1.0)?;
        if let GasVelocities::Thermal { pressure_ratio } = self.gas_velocities {
            if !(pressure_ratio > 0.0 && pressure_ratio <= 100.0) {
                return Err(ParamError::new(
                    "gas_velocities.pressure_ratio",
                    pressure_ratio,
                    "(0, 100]",
                ));
            }
            if self.gas_method != GasMethod::Growth {
                return Err(ParamError::new(
                    "gas_velocities",
                    "thermal",
                    "at_rest unless gas_method = growth (only the event-driven gas has velocities)",
                ));
            }
        }
        if let Some(zeta) = self.assembly_damping_ratio {
            check_range("assembly_damping_ratio", zeta, 0.0, 1e3)?;
        }
        check_range("dilation", self.dilation, 1.0, 2.0)?;
        check_range("mixing_collisions", self.mixing_collisions, 0.0, 1e6)?;
        if self.max_steps == 0 {
            return Err(ParamError::new("max_steps", 0, ">= 1"));
        }
        self.md.validate()
    }
}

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
    /// The gas could not be made.
    #[error("gas: {0}")]
    Gas(String),
    /// Writing a result (checkpoint, record) failed.
    #[error("output: {0}")]
    Output(String),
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
    pub stop_reason: String,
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
    /// Whether its contacts were formed with friction (rattler rule).
    pub frictional_rule: bool,
    /// The random stream after assembly (saved in the checkpoint).
    pub rng: Rng,
}

/// Make the initial gas: positions in a cubic cell; grains at rest, or with the event-driven
/// velocities rescaled to the granular temperature of [`AssemblyParams::gas_velocities`].
pub fn gas(params: &AssemblyParams, rng: &mut Rng) -> Result<(Cell, Grains), ProtocolError> {
    params.validate()?;
    let n = params.grains;
    let a = params.diameter;
    let radii = vec![0.5 * a; n];
    let grains_at = |pos: Vec<DVec3>| Grains::at_rest(pos, radii.clone(), &params.md.material);
    match params.gas_method {
        GasMethod::Growth => {
            let g = grains_at(vec![DVec3::ZERO; n]);
            let gas = granpack_ed::grow_gas(&g.radii, &g.masses, params.gas_packing_fraction, rng)
                .map_err(|e| ProtocolError::Gas(e.to_string()))?;
            let mut grains = grains_at(gas.positions);
            let phi = params.gas_packing_fraction;
            let volume = gas.cell.volume();
            if let Some(kt) = params
                .gas_velocities
                .temperature(n, volume, phi, params.pressure)
            {
                let kt_ed = granular_temperature(&grains.masses, &gas.velocities);
                if !(kt_ed.is_finite() && kt_ed > 0.0) {
                    return Err(ProtocolError::Gas(format!(
                        "the event-driven gas has no kinetic energy to rescale (k T = {kt_ed:e} J)"
                    )));
                }
                let scale = (kt / kt_ed).sqrt();
                grains.velocities = gas.velocities.iter().map(|v| *v * scale).collect();
            }
            Ok((gas.cell, grains))
        }
        GasMethod::RandomSequentialAddition => {
            let (cell, pos) = random_sequential_addition(n, a, params.gas_packing_fraction, rng)?;
            Ok((cell, grains_at(pos)))
        }
    }
}

/// Granular temperature k T = (2/3) E_kin / N (J) of translational `velocities`.
pub fn granular_temperature(masses: &[f64], velocities: &[DVec3]) -> f64 {
    let ke: f64 = masses
        .iter()
        .zip(velocities)
        .map(|(m, v)| 0.5 * m * v.length_squared())
        .sum();
    2.0 / 3.0 * ke / masses.len().max(1) as f64
}

/// Random sequential addition of `n` grains of diameter `a` in a cubic cell at packing
/// fraction `phi` (use only for φ ≲ 0.35; linked cells make it O(N)).
pub fn random_sequential_addition(
    n: usize,
    a: f64,
    phi: f64,
    rng: &mut Rng,
) -> Result<(Cell, Vec<DVec3>), ProtocolError> {
    let edge = (n as f64 * std::f64::consts::PI / 6.0 * a * a * a / phi).cbrt();
    let cell = Cell::cubic(edge);
    let bins = ((edge / a).floor() as usize).max(1);
    let bin_len = edge / bins as f64;
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); bins * bins * bins];
    let mut pos: Vec<DVec3> = Vec::with_capacity(n);
    let budget = 2000 * n as u64 + 100_000;
    let mut tries = 0u64;
    let bin_of = |p: DVec3| {
        let b = |x: f64| ((x / bin_len) as usize).min(bins - 1);
        (b(p.x), b(p.y), b(p.z))
    };
    while pos.len() < n {
        tries += 1;
        if tries > budget {
            return Err(ProtocolError::Gas(format!(
                "random sequential addition placed only {} of {n} grains at packing fraction {phi}",
                pos.len()
            )));
        }
        let p = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * edge;
        let (bx, by, bz) = bin_of(p);
        let mut free = true;
        let span = if bins >= 3 { 1i64 } else { 0 };
        'search: for dx in -span..=span {
            for dy in -span..=span {
                for dz in -span..=span {
                    let w = |b: usize, d: i64| ((b as i64 + d).rem_euclid(bins as i64)) as usize;
                    let cellidx = (w(bx, dx) * bins + w(by, dy)) * bins + w(bz, dz);
                    let list = if bins >= 3 { &grid[cellidx] } else { &grid[0] };
                    for &q in list {
                        if cell.branch(pos[q as usize] - p).length_squared() < a * a {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
        }
        if free {
            let idx = if bins >= 3 {
                (bx * bins + by) * bins + bz
            } else {
                0
            };
            grid[idx].push(pos.len() as u32);
            pos.push(p);
        }
    }
    Ok((cell, pos))
}

/// Run a stage to equilibrium, reporting progress; an error if it does not get there.
pub fn equilibrate(
    sim: &mut Simulation,
    stage: &str,
    max_steps: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(u64, f64), ProtocolError> {
    equilibrate_with(sim, stage, max_steps, &mut Uninterrupted, progress)
}

/// Equilibrium checks between two polls of [`StageControl::stop_requested`]. The check is a pure
/// function of the state, so where the loop is cut does not change the trajectory (only the
/// check at a cut is evaluated twice); 20 checks are 1000 steps with the default cadence, about
/// a second at N = 4000.
const CHECKS_PER_POLL: u64 = 20;

/// [`equilibrate`] under a [`StageControl`]: the stage may be skipped (finished before), continued
/// from a checkpoint taken inside it, or suspended at an equilibrium check when a stop is
/// requested (then `Err(ProtocolError::Interrupted)`). The check cadence counts from the stage's
/// start (`stage_start_steps`), so a continued stage checks at the same steps as an
/// uninterrupted one and ends bit-identically.
pub fn equilibrate_with(
    sim: &mut Simulation,
    stage: &str,
    max_steps: u64,
    control: &mut dyn StageControl,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(u64, f64), ProtocolError> {
    let start = Instant::now();
    let (s0, wall0) = match control.begin(stage, sim)? {
        StageStart::Fresh => (sim.steps(), 0.0),
        StageStart::Continue {
            stage_start_steps,
            wall_seconds,
        } => (stage_start_steps, wall_seconds),
        StageStart::Finished {
            steps,
            wall_seconds,
        } => return Ok((steps, wall_seconds)),
    };
    let poll = CHECKS_PER_POLL * sim.params().check_interval;
    loop {
        let done = sim.steps() - s0;
        let segment = poll.min(max_steps.saturating_sub(done));
        let stop = sim.run_to_equilibrium(segment, &mut |s, r| {
            progress(&Progress {
                stage,
                steps: s.steps() - s0,
                pressure: s.pressure(),
                target: s.target().pressure_scale,
                packing_fraction: s.packing_fraction(),
                residuals: *r,
                wall_seconds: wall0 + start.elapsed().as_secs_f64(),
            })
        });
        let wall = wall0 + start.elapsed().as_secs_f64();
        match stop {
            StopReason::Equilibrium => {
                let steps = sim.steps() - s0;
                control.finish(stage, sim, steps, wall)?;
                return Ok((steps, wall));
            }
            StopReason::StepBudget { .. } if sim.steps() - s0 < max_steps => {
                if control.stop_requested() {
                    control.suspend(stage, sim, s0, wall)?;
                    return Err(ProtocolError::Interrupted {
                        stage: stage.to_string(),
                    });
                }
            }
            reason => {
                return Err(ProtocolError::NoEquilibrium {
                    stage: stage.to_string(),
                    reason,
                });
            }
        }
    }
}

/// Assemble a sample with `protocol` at `params.pressure`.
pub fn assemble(
    protocol: Protocol,
    params: &AssemblyParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Assembled, ProtocolError> {
    assemble_with(protocol, params, &mut Uninterrupted, progress)
}

/// [`assemble`] with its MD stages under a [`StageControl`] (resumable, interruptible).
pub fn assemble_with(
    protocol: Protocol,
    params: &AssemblyParams,
    control: &mut dyn StageControl,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Assembled, ProtocolError> {
    params.validate()?;
    let start = Instant::now();
    let mut rng = Rng::stream(params.seed, protocol as u64);
    if protocol == Protocol::C {
        let a = assemble_with(Protocol::A, params, control, progress)?;
        let mut c = vibrate_with(&a.sim, params, &mut rng, control, progress)?;
        c.record.total_steps += a.record.total_steps;
        c.record.wall_seconds = start.elapsed().as_secs_f64();
        return Ok(c);
    }
    let (cell, grains) = gas(params, &mut rng)?;
    let mu0 = match protocol {
        Protocol::A => 0.0,
        Protocol::B => params.lubricated_friction,
        Protocol::C | Protocol::D => params.friction,
    };
    let mut md = params.md;
    md.material.friction = mu0;
    md.max_inertia = params.assembly_inertia;
    let zeta = params.md.material.damping_ratio;
    let assembly_zeta = params.assembly_damping_ratio.unwrap_or(zeta);
    md.material.damping_ratio = assembly_zeta;
    let mut sim = Simulation::new(cell, grains, md, StressTarget::isotropic(params.pressure))?;
    // Grain labels carry no meaning: renumber once in Morton order (see the crate docs).
    sim.sort_spatially();
    let stage = format!("{protocol}: compress gas, mu={mu0}");
    let (mut steps, _) = equilibrate_with(&mut sim, &stage, params.max_steps, control, progress)?;
    let mut total = steps;
    if mu0 != params.friction {
        sim.set_friction(params.friction)?;
        let stage = format!("{protocol}: set mu={}", params.friction);
        let (s, _) = equilibrate_with(&mut sim, &stage, params.max_steps, control, progress)?;
        steps = s;
        total += s;
    }
    if assembly_zeta != zeta {
        // Later stages (and the state's parameters) carry the material's damping.
        sim.set_damping_ratio(zeta)?;
        let stage = format!("{protocol}: set damping ratio {zeta}");
        let (s, _) = equilibrate(&mut sim, &stage, params.max_steps, progress)?;
        steps = s;
        total += s;
    }
    let frictional_rule = mu0 > 0.0;
    let record = make_record(
        protocol,
        params,
        &sim,
        frictional_rule,
        steps,
        total,
        start.elapsed().as_secs_f64(),
    );
    Ok(Assembled {
        sim,
        record,
        frictional_rule,
        rng,
    })
}

/// Protocol C from an equilibrated A state: scale coordinates and cell by λ
/// ([`AssemblyParams::dilation`], every contact opens), draw Maxwellian velocities, mix with
/// the elastic event-driven collider until [`AssemblyParams::mixing_collisions`] collisions per
/// grain, then compress with μ = [`AssemblyParams::friction`] to equilibrium at
/// [`AssemblyParams::pressure`].
///
/// "Strongly dissipative collisions" (paper) means here: the grains start the compression at
/// rest (the hard-sphere velocities are discarded) and every contact carries the viscous normal
/// damping at ζ = `md.material.damping_ratio` (0.98 of critical by default), for which a binary
/// Hertz collision is nearly perfectly inelastic.
pub fn vibrate(
    a_state: &Simulation,
    params: &AssemblyParams,
    rng: &mut Rng,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Assembled, ProtocolError> {
    vibrate_with(a_state, params, rng, &mut Uninterrupted, progress)
}

/// [`vibrate`] with its MD stage under a [`StageControl`] (resumable, interruptible).
pub fn vibrate_with(
    a_state: &Simulation,
    params: &AssemblyParams,
    rng: &mut Rng,
    control: &mut dyn StageControl,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Assembled, ProtocolError> {
    params.validate()?;
    let start = Instant::now();
    let lambda = params.dilation;
    let g = a_state.grains();
    let cell = Cell::new(a_state.cell().lengths * lambda);
    let positions: Vec<DVec3> = g.positions.iter().map(|p| cell.wrap(*p * lambda)).collect();
    let kt = granpack_ed::reference_kt(&g.radii, &g.masses);
    let velocities = granpack_ed::maxwellian(&g.masses, kt, rng);
    let mixed = granpack_ed::mix(
        &cell,
        &positions,
        &g.radii,
        &g.masses,
        &velocities,
        params.mixing_collisions,
    )
    .map_err(|e| ProtocolError::Gas(format!("event-driven mixing: {e}")))?;
    let grains = Grains::at_rest(mixed.positions, g.radii.clone(), &params.md.material);
    let mut md = params.md;
    md.material.friction = params.friction;
    md.max_inertia = params.assembly_inertia;
    let mut sim = Simulation::new(
        mixed.cell,
        grains,
        md,
        StressTarget::isotropic(params.pressure),
    )?;
    // The mixing moved the grains away from the A state's order: renumber again.
    sim.sort_spatially();
    let (steps, _) = equilibrate_with(
        &mut sim,
        "C: dissipative compression, mu=0.3",
        params.max_steps,
        control,
        progress,
    )?;
    let record = make_record(
        Protocol::C,
        params,
        &sim,
        true,
        steps,
        steps,
        start.elapsed().as_secs_f64(),
    );
    Ok(Assembled {
        sim,
        record,
        frictional_rule: true,
        rng: rng.clone(),
    })
}

/// Build the record of an equilibrium state.
pub fn make_record(
    protocol: Protocol,
    params: &AssemblyParams,
    sim: &Simulation,
    frictional_rule: bool,
    steps: u64,
    total_steps: u64,
    wall_seconds: f64,
) -> Record {
    let residuals = sim.residuals();
    let stop = match residuals.worst(&sim.params().tolerances) {
        None => "equilibrium".to_string(),
        Some(_) => "step_budget".to_string(),
    };
    Record {
        protocol,
        grains: sim.grains().len(),
        seed: params.seed,
        pressure_pa: sim.target().pressure_scale,
        friction: sim.params().material.friction,
        measurements: measure(sim, frictional_rule),
        steps,
        total_steps,
        wall_seconds,
        stop_reason: stop,
        residuals,
    }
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
