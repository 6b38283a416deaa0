//! The parameters of an assembly: the protocol (A–D), the gas method and velocities, and
//! [`AssemblyParams`] with its validation.

use super::*;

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

/// How the frictionless (μ = 0) compression of the assembly (protocol A, and the A state of
/// C) relaxes to equilibrium. Both end on the same equilibrium criteria
/// (`md.tolerances`); see `docs/relaxation.md` for what each costs.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Relaxation {
    /// Plain damped MD: contact damping and the cell's stress controller (default).
    #[default]
    Damped,
    /// The same MD with the FIRE rule on the velocities after every step
    /// ([`granpack_md::fire`]).
    Fire(granpack_md::FireParams),
}

impl Relaxation {
    /// `true` for the default ([`Relaxation::Damped`]); the field is then left out of the
    /// serialized parameters, so that manifests written before it existed stay byte-identical.
    pub fn is_damped(&self) -> bool {
        *self == Relaxation::Damped
    }
}

impl std::str::FromStr for Relaxation {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        match s.trim() {
            "damped" => Ok(Relaxation::Damped),
            "fire" => Ok(Relaxation::Fire(granpack_md::FireParams::default())),
            other => Err(ParamError::new(
                "frictionless_relaxation",
                other,
                "one of damped, fire",
            )),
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
    /// Inertia-number cap I_max while compressing the gas (dimensionless; allowed range
    /// [`granpack_md::MAX_INERTIA_RANGE`] = [10⁻⁹, 1]; default: [`ASSEMBLY_MAX_INERTIA`] =
    /// 10⁻³).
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
    /// Protocol C: inertia-number cap I_max of the dissipative recompression of the mixed
    /// state (dimensionless; allowed range [`granpack_md::MAX_INERTIA_RANGE`] = [10⁻⁹, 1];
    /// default: [`RECOMPRESSION_MAX_INERTIA`] = 10⁻⁴). Separate from `assembly_inertia`
    /// because the two converge at different caps (`docs/physics.md`, §6).
    pub recompression_inertia: f64,
    /// Step budget of each equilibration stage.
    pub max_steps: u64,
    /// How the frictionless (μ = 0) compression relaxes (default: [`Relaxation::Damped`];
    /// not serialized when default).
    #[serde(default, skip_serializing_if = "Relaxation::is_damped")]
    pub frictionless_relaxation: Relaxation,
    /// MD parameters (material, time step, tolerances, ...); `md.material.friction` is set by
    /// the protocol stage by stage.
    pub md: MdParams,
}

/// Default inertia-number cap I_max while the gas is compressed (dimensionless): 10⁻³ (the
/// cycle re-checks the assembled state at its own cap, [`crate::CycleParams::max_inertia`]).
/// Also the compression cap of the benchmark fixture
/// ([`crate::jammed::JammedParams::max_inertia`]).
pub const ASSEMBLY_MAX_INERTIA: f64 = 1e-3;

/// Default inertia-number cap I_max of protocol C's recompression (dimensionless): 10⁻⁴, the
/// paper's quasi-static bound, where most of the rate dependence of C's z* and f0 is gone (at
/// 10⁻³ they are not converged; `docs/physics.md`, §6).
pub const RECOMPRESSION_MAX_INERTIA: f64 = 1e-4;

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
            assembly_inertia: ASSEMBLY_MAX_INERTIA,
            gas_velocities: GasVelocities::AtRest,
            assembly_damping_ratio: None,
            dilation: 1.005,
            mixing_collisions: 50.0,
            recompression_inertia: RECOMPRESSION_MAX_INERTIA,
            max_steps: 20_000_000,
            frictionless_relaxation: Relaxation::Damped,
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
        granpack_md::check_max_inertia("assembly_inertia", self.assembly_inertia)?;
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
        granpack_md::check_max_inertia("recompression_inertia", self.recompression_inertia)?;
        if self.max_steps == 0 {
            return Err(ParamError::new("max_steps", 0, ">= 1"));
        }
        if let Relaxation::Fire(fire) = &self.frictionless_relaxation {
            fire.validate()?;
        }
        self.md.validate()
    }
}
