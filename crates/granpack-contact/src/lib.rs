//! # granpack-contact
//!
//! The contact law between two elastic, frictional spheres used by the granpack MD driver
//! (SPEC §2; Agnolin & Roux 2005, eqs. (1)–(2)): Hertz in the normal direction, the simplified
//! Cattaneo–Mindlin–Deresiewicz law in the tangential direction with the energy-consistent
//! update of Elata & Berryman (1996), a Coulomb cap and a viscous normal damping.
//! It is a set of pure, allocation-free functions of (geometry, relative motion, history):
//! it knows nothing of cells, neighbour lists or drivers. The law is written once, generic
//! over the number of contacts evaluated side by side ([`lanes`]): [`evaluate`] runs it on one
//! contact, the MD driver on four (portable and AVX2 builds) or eight (AVX-512) at a time,
//! with the same bits.
//!
//! ## Units and conventions
//!
//! SI throughout: lengths in m, velocities in m/s, spins in rad/s, times in s, forces in N,
//! torques in N·m, stiffnesses in N/m, moduli in Pa, energies in J.
//!
//! * `r_ij = r_j − r_i` is the **branch vector** (minimum image, including the periodic shift),
//!   `d = |r_ij|`, `n = r_ij/d` is the **normal from i to j**, `h = R_i + R_j − d` is the
//!   **deflection** (overlap); the contact is closed while `h > 0`.
//! * Effective radius `R* = R_i R_j/(R_i + R_j)` (`a/4` for equal spheres of diameter `a`),
//!   effective modulus `E*` (`1/E* = (1−ν_i²)/E_i + (1−ν_j²)/E_j`, i.e. `Ẽ/2` for one material).
//! * Normal force (Hertz, [`hertz_force`]): `F_N^el = (4/3) E* √R* h^{3/2}`, which for equal
//!   spheres is the paper's eq. (1) `F_N = (Ẽ√a/3) h^{3/2}`; normal stiffness
//!   `K_N = dF_N^el/dh = 2 E* √(R* h)` ([`hertz_stiffness`]); stored energy `(2/5) F_N^el h`
//!   ([`hertz_energy`]).
//! * Viscous normal damping: `F_N^visc = 2ζ √(m* K_N) ḣ` with `ḣ = −(v_j − v_i)·n`
//!   (positive while approaching). The total `F_N = F_N^el + F_N^visc` is clipped at 0:
//!   a contact never attracts.
//! * **Sign of the forces**: every force returned is the force that **i exerts on j**.
//!   j receives `f = F_N n + F_T`, i receives `−f`. The tangential force `F_T` (the contact
//!   history) therefore opposes the tangential displacement of j's contact point relative
//!   to i's: an increment is `δF_T = −K_T δu_T`.
//! * Tangential stiffness `K_T = α_T K_N`, `α_T = 2(1−ν)/(2−ν)` (paper eq. (2)).
//!
//! ## The tangential update (one call of [`evaluate`])
//!
//! 1. *Objectivity*: the stored `F_T` is carried with the contact frame: projected onto the
//!    plane ⟂ n (`F_T ← F_T − (F_T·n) n`, which tilts it with the change of normal to first
//!    order: it differs from the exact rotation from `n_old` to `n` by `Δn (Δn·F_T)`, second
//!    order, so the previous normal need not be stored), twisted about `n` by the mean spin
//!    (`θ = (Δt/2)(ω_i + ω_j)·n`, first order `F_T ← F_T + θ n × F_T`), and given back its
//!    former magnitude, so that a rigid rotation of the pair leaves `|F_T|` unchanged to
//!    round-off.
//! 2. *Energy consistency* ([`TangentialUpdate::EnergyConsistent`], the default): if the
//!    deflection decreased since the previous step, so that `K_T` decreased, `F_T` is rescaled
//!    by `K_T(h_new)/K_T(h_old) = √(h_new/h_old)`; nothing is done when `K_T` grows. This is
//!    Elata & Berryman's rule (LAMMPS `mindlin_rescale/force`). Without it
//!    ([`TangentialUpdate::Plain`]) a closed loading loop in (h, u_T) can create energy; the
//!    plain law is kept for the stability maps that show this.
//! 3. *Increment*: `F_T ← F_T − K_T(h_new) δu_T`, where `δu_T = Δt (v_c − (v_c·n) n)` and
//!    `v_c = (v_j − v_i) − (ℓ_i ω_i + ℓ_j ω_j) × n` is the velocity of j's contact point
//!    relative to i's (the caller includes the affine cell term in `v_j − v_i`); the arms are
//!    `ℓ = R − h/2` by default, the radii with [`LeverArm::Lammps`] (below).
//! 4. *Coulomb*: if `|F_T| > μ F_N^el`, `F_T ← μ F_N^el F_T/|F_T|` and the contact is
//!    reported as sliding.
//!
//! A new contact (default [`ContactHistory`]) starts from `F_T = 0` with no rotation and no
//! rescale. When `μ = 0` all tangential work is skipped ("model no more than the scene needs"):
//! `F_T` and both torques are exactly zero and the history keeps `F_T = 0`.
//!
//! ## Lever arms: the contact point at `R − h/2`
//!
//! SPEC §2 lets us put the contact point at distance `R` from each centre or at `R − h/2`.
//! granpack uses by default ([`LeverArm::Consistent`]) **`ℓ_i = R_i − h/2`, `ℓ_j = R_j − h/2`**
//! for both the contact-point velocity and the torques, see [`lever_arms`]:
//! then `ℓ_i + ℓ_j = d`, both grains share one contact point `r_c = r_i + ℓ_i n = r_j − ℓ_j n`,
//! and
//! * the torques `τ_i = ℓ_i n × (−f)`, `τ_j = −ℓ_j n × f` conserve the pair's angular momentum
//!   exactly (`τ_i + τ_j + r_ij × f = (d − ℓ_i − ℓ_j) n × f = 0`);
//! * a rigid rotation of the pair (`v_j − v_i = Ω × r_ij`, `ω_i = ω_j = Ω`) gives `v_c = 0`
//!   exactly, hence no tangential force.
//!
//! With arms `R_i`, `R_j` both properties fail at order `h/R` (the two contact points are
//! `h` apart along `n`: a rigid rotation would load the contact by `K_T h Ω Δt` per step and the
//! pair would gain angular momentum at the rate `−h n × F_T`). The difference between the two
//! choices is `O(h/a)`, i.e. about `1/κ` (`3·10⁻⁵` at 10 kPa, `10⁻²` at 100 MPa). A linear
//! response built on this law (the stiffness matrix of SPEC §6) is consistent with it when it
//! uses the same arms, `δ_c = u_j − u_i − ε·r_c − (ℓ_i θ_i + ℓ_j θ_j) × n` (granpack-moduli
//! does, from the per-contact arms of its network).
//!
//! **LAMMPS is not this.** Its `pair granular` (checked in the source of the 29 Sep 2021
//! release that Debian ships, and in the 2023 `GranularModel` rewrite) puts `R − h/2` in the
//! torques (`dist_to_contact = radi − 0.5·delta`) but the full radii in the contact-point
//! velocity (`wr = radi ω_i + radj ω_j`); the older `pair gran/hertz/history` uses the radii
//! for both. [`LeverArm::Lammps`] reproduces `pair granular`: radii in step 3, `R − h/2` in the
//! torques (then a rigid rotation of the pair loads the contact by `K_T h Ω Δt` per step).
//!
//! ## Round-off
//!
//! `h` is recomputed from `|r_ij|` every step, so it carries a round-off of a few `ε d`. The
//! rescale reacts to every decrease of `h`, including these: each costs a relative
//! `≲ ε d/(2h)` of `|F_T|` (10⁻¹¹ at `h/a = 10⁻⁵`), negligible next to physical unloading.
//!
//! ## Example
//!
//! ```
//! use glam::DVec3;
//! use granpack_contact::{
//!     ContactHistory, ContactParams, PairState, effective_radius, evaluate, hertz_force,
//!     hertz_stiffness,
//! };
//! use granpack_core::Material;
//!
//! let params = ContactParams::from_material(&Material::default()); // glass, μ = 0.3
//! let (a, h) = (1e-3, 1e-6); // diameter 1 mm, overlap 1 µm
//! let mass = 2500.0 * std::f64::consts::PI * a * a * a / 6.0;
//! let pair = PairState {
//!     branch: DVec3::new(a - h, 0.0, 0.0),
//!     radius_i: a / 2.0,
//!     radius_j: a / 2.0,
//!     effective_mass: mass / 2.0,
//!     relative_velocity: DVec3::new(0.0, 1e-4, 0.0), // j slides along +y
//!     spin_i: DVec3::ZERO,
//!     spin_j: DVec3::ZERO,
//! };
//! let dt = 1e-8;
//! let mut history = ContactHistory::default(); // a new contact
//! let out = evaluate(&params, &pair, dt, &mut history).expect("h > 0: closed contact");
//!
//! // Hertz, paper eq. (1): F_N = (Ẽ√a/3) h^{3/2}
//! let paper = Material::default().plane_modulus() * a.sqrt() / 3.0 * h.powf(1.5);
//! assert!((out.elastic_normal_force / paper - 1.0).abs() < 1e-12);
//! // h is recomputed from the branch length; with it the helpers agree bit for bit
//! let (e_star, r_star) = (params.effective_modulus, effective_radius(a / 2.0, a / 2.0));
//! assert_eq!(out.elastic_normal_force, hertz_force(e_star, r_star, out.deflection));
//! assert_eq!(out.normal_stiffness, hertz_stiffness(e_star, r_star, out.deflection));
//! // the tangential force that i exerts on j opposes j's sliding: F_T = −K_T δu_T
//! let ft = out.force - out.normal_force * out.normal;
//! assert!((ft.y + out.tangential_stiffness * 1e-4 * dt).abs() < 1e-12 * ft.length());
//! assert_eq!(history.tangential_force, ft);
//!
//! // separate the grains: the contact opens and its history is reset
//! let apart = PairState { branch: DVec3::new(1.1 * a, 0.0, 0.0), ..pair };
//! assert!(evaluate(&params, &apart, dt, &mut history).is_none());
//! assert_eq!(history, ContactHistory::default());
//! ```

use glam::DVec3;
use granpack_core::Material;
use serde::{Deserialize, Serialize};

pub mod lanes;
pub use lanes::{F64x4, F64x8, Lanes, LawInput, LawOutput, Mask4, Mask8, Real, V3, law};

/// How the stored tangential force reacts to a decrease of the tangential stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum TangentialUpdate {
    /// Elata & Berryman (1996): when `K_T` decreases (h decreased since the previous step),
    /// rescale `F_T` by `K_T(h_new)/K_T(h_old)`; never when `K_T` grows. No loading loop below
    /// the Coulomb threshold creates energy. LAMMPS calls it `mindlin_rescale/force`.
    #[default]
    EnergyConsistent,
    /// Plain incremental law `dF_T = −K_T(h) du_T` without rescale (LAMMPS `mindlin`):
    /// can create elastic energy on closed loops; kept to demonstrate that failure.
    Plain,
}

/// Where the law puts the contact point of each grain: the lever arm of the contact-point
/// velocity (step 3 of the tangential update) and of the torques.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum LeverArm {
    /// `ℓ = R − h/2` for both (default): one shared contact point, exact conservation of the
    /// pair's angular momentum, no tangential load from a rigid rotation (see the crate docs).
    #[default]
    Consistent,
    /// LAMMPS `pair granular` (29 Sep 2021): the radii `R_i`, `R_j` in the contact-point
    /// velocity (`wr = radi ω_i + radj ω_j`), `R − h/2` in the torques (`dist_to_contact`), and
    /// the stored tangential force carried to the new contact plane by projection and magnitude
    /// restore only, without the twist by the mean spin about `n` of step 1. Differs from
    /// [`LeverArm::Consistent`] by `O(h/R)` in the rotational part of the increments and by the
    /// twist; kept so that a LAMMPS trajectory can be reproduced (`docs/bench-peers-moving.md`:
    /// with both, a moving, sliding N = 4000 state agrees with LAMMPS to 3·10⁻¹⁰ of the largest
    /// displacement over 300 steps; with the arms alone to 6·10⁻⁷).
    Lammps,
}

impl LeverArm {
    /// The names accepted on the command line, in order: `consistent`, `lammps`.
    pub const NAMES: [&'static str; 2] = ["consistent", "lammps"];

    /// Parse a command-line name (`consistent` or `lammps`); `None` for anything else.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "consistent" => Some(Self::Consistent),
            "lammps" => Some(Self::Lammps),
            _ => None,
        }
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Consistent => "consistent",
            Self::Lammps => "lammps",
        }
    }
}

/// Parameters of the contact law, shared by all contacts of one material.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactParams {
    /// Effective modulus `E*` (Pa): `1/E* = (1−ν_i²)/E_i + (1−ν_j²)/E_j`, `Ẽ/2` for one material.
    pub effective_modulus: f64,
    /// Tangential-to-normal stiffness ratio `α_T = K_T/K_N` (dimensionless), `2(1−ν)/(2−ν)`.
    pub stiffness_ratio: f64,
    /// Coulomb friction coefficient `μ` (dimensionless, ≥ 0). `μ = 0` skips all tangential work.
    pub friction: f64,
    /// Viscous normal damping `ζ` as a fraction of the critical damping of the contact
    /// (dimensionless, ≥ 0); `0` switches the damping off.
    pub damping_ratio: f64,
    /// Tangential update rule (default: energy consistent).
    pub tangential: TangentialUpdate,
    /// Model no more than the scene needs (default `true`): while `μ = 0` the tangential law
    /// is skipped (no history, no torques). `false` runs the full law even at `μ = 0` (it then
    /// gives the same forces, `F_T` capped at 0); kept to measure what the skip saves.
    pub reduced_model: bool,
    /// Lever arms of the contact-point velocity and the torques (default: consistent,
    /// `R − h/2` for both); a state saved before this field existed loads with the default.
    #[serde(default)]
    pub lever_arm: LeverArm,
}

impl ContactParams {
    /// Parameters for two beads of the same material `m`: `E* = Ẽ/2`, `α_T = 2(1−ν)/(2−ν)`,
    /// `μ` and `ζ` from the material, energy-consistent tangential update.
    pub fn from_material(m: &Material) -> Self {
        Self {
            effective_modulus: m.effective_modulus(),
            stiffness_ratio: m.stiffness_ratio(),
            friction: m.friction,
            damping_ratio: m.damping_ratio,
            tangential: TangentialUpdate::EnergyConsistent,
            reduced_model: true,
            lever_arm: LeverArm::Consistent,
        }
    }

    /// True when the tangential law (and hence the torques and the spins) must be evaluated:
    /// `μ > 0`, or the reduced model is switched off.
    #[inline]
    pub fn tangential_active(&self) -> bool {
        self.friction > 0.0 || !self.reduced_model
    }

    /// The same parameters with another friction coefficient `μ` (dimensionless), e.g. for
    /// the μ = 0 (or 0.02) assembly stage followed by μ = 0.3.
    pub fn with_friction(self, friction: f64) -> Self {
        Self { friction, ..self }
    }

    /// The same parameters with another tangential update rule.
    pub fn with_tangential(self, tangential: TangentialUpdate) -> Self {
        Self { tangential, ..self }
    }

    /// The same parameters with another lever-arm convention.
    pub fn with_lever_arm(self, lever_arm: LeverArm) -> Self {
        Self { lever_arm, ..self }
    }
}

/// The per-contact memory carried from one step to the next (32 bytes). `Default` is a new
/// contact.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ContactHistory {
    /// Elastic tangential force `F_T` (N) that i exerts on j, ⟂ the normal of the previous
    /// step; zero while `μ = 0`.
    pub tangential_force: DVec3,
    /// Deflection `h` (m) at the previous step; 0 for a new contact.
    pub deflection: f64,
}

impl ContactHistory {
    /// True for a contact that has not been evaluated yet (no previous deflection): its
    /// tangential force starts from zero, without rotation or rescale.
    #[inline]
    pub fn is_new(&self) -> bool {
        self.deflection <= 0.0
    }
}

/// Geometry and relative motion of a pair of grains at the current step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairState {
    /// Branch vector `r_ij = r_j − r_i` (m), minimum image including the periodic shift.
    pub branch: DVec3,
    /// Radius `R_i` of grain i (m).
    pub radius_i: f64,
    /// Radius `R_j` of grain j (m).
    pub radius_j: f64,
    /// Effective mass `m* = m_i m_j/(m_i + m_j)` (kg); only used by the viscous damping.
    pub effective_mass: f64,
    /// Relative velocity `v_j − v_i` (m/s) of the centres, **including** the affine
    /// relative velocity of the deforming cell (the caller adds it).
    pub relative_velocity: DVec3,
    /// Angular velocity `ω_i` of grain i (rad/s).
    pub spin_i: DVec3,
    /// Angular velocity `ω_j` of grain j (rad/s).
    pub spin_j: DVec3,
}

/// Forces, torques and stiffnesses of a closed contact at the current step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactOutput {
    /// Total force `f = F_N n + F_T` (N) on j; i receives `−f`.
    pub force: DVec3,
    /// Torque (N·m) on i about its centre: `ℓ_i n × (−f)`, `ℓ_i = R_i − h/2`.
    pub torque_i: DVec3,
    /// Torque (N·m) on j about its centre: `−ℓ_j n × f`, `ℓ_j = R_j − h/2`.
    pub torque_j: DVec3,
    /// Unit normal `n` from i to j.
    pub normal: DVec3,
    /// Deflection `h = R_i + R_j − d > 0` (m).
    pub deflection: f64,
    /// Total normal force `F_N = F_N^el + F_N^visc` (N), clipped at 0.
    pub normal_force: f64,
    /// Elastic (Hertz) normal force `F_N^el` (N); the Coulomb threshold is `μ F_N^el`.
    pub elastic_normal_force: f64,
    /// Normal stiffness `K_N = dF_N^el/dh = 2E*√(R* h)` (N/m).
    pub normal_stiffness: f64,
    /// Tangential stiffness `K_T = α_T K_N` (N/m), reported even when `μ = 0`.
    pub tangential_stiffness: f64,
    /// True when the Coulomb cap was active at this step (`|F_T| = μ F_N^el`).
    pub sliding: bool,
}

/// Effective radius `R* = R_i R_j/(R_i + R_j)` (m) of two spheres of radii `R_i`, `R_j` (m).
#[inline]
pub fn effective_radius(radius_i: f64, radius_j: f64) -> f64 {
    radius_i * radius_j / (radius_i + radius_j)
}

/// Lever arms `(ℓ_i, ℓ_j) = (R_i − h/2, R_j − h/2)` (m): distances from the centres of i and j
/// to their common contact point, for radii `R_i`, `R_j` (m) and deflection `h` (m). These are
/// the arms of the torques under both [`LeverArm`] conventions, and of the contact-point
/// velocity under [`LeverArm::Consistent`].
/// `ℓ_i + ℓ_j = d`, which makes the law conserve angular momentum (see the crate docs).
#[inline]
pub fn lever_arms(radius_i: f64, radius_j: f64, deflection: f64) -> (f64, f64) {
    let half = 0.5 * deflection;
    (radius_i - half, radius_j - half)
}

/// Hertz normal force `F_N = (4/3) E* √R* h^{3/2}` (N) for the effective modulus `E*` (Pa),
/// effective radius `R*` (m) and deflection `h` (m); 0 for `h ≤ 0`. Evaluated as
/// `(2/3) K_N h` with [`hertz_stiffness`], exactly as [`evaluate`] does (bit-identical).
#[inline]
pub fn hertz_force(effective_modulus: f64, effective_radius: f64, deflection: f64) -> f64 {
    if deflection > 0.0 {
        (2.0 / 3.0) * hertz_stiffness(effective_modulus, effective_radius, deflection) * deflection
    } else {
        0.0
    }
}

/// Hertz normal stiffness `K_N = dF_N/dh = 2 E* √(R* h)` (N/m) for `E*` (Pa), `R*` (m) and
/// deflection `h` (m); 0 for `h ≤ 0`. Evaluated as `(2 E* √R*) · √h`, the per-pair
/// coefficient of [`PairConstants`] times `√h`, exactly as [`evaluate`] does.
#[inline]
pub fn hertz_stiffness(effective_modulus: f64, effective_radius: f64, deflection: f64) -> f64 {
    if deflection > 0.0 {
        (2.0 * effective_modulus * effective_radius.sqrt()) * deflection.sqrt()
    } else {
        0.0
    }
}

/// Elastic energy stored in a Hertz contact, `∫₀ʰ F_N dh = (2/5) F_N h = (8/15) E* √R* h^{5/2}`
/// (J), for `E*` (Pa), `R*` (m) and deflection `h` (m); 0 for `h ≤ 0`.
#[inline]
pub fn hertz_energy(effective_modulus: f64, effective_radius: f64, deflection: f64) -> f64 {
    0.4 * hertz_force(effective_modulus, effective_radius, deflection) * deflection
}

/// Elastic energy `|F_T|²/(2 K_T)` (J) attributed to a tangential force `F_T` (N) at tangential
/// stiffness `K_T` (N/m); 0 when `K_T ≤ 0`. (With the energy-consistent update this is the
/// tangential part of a state function that no loading loop can increase for free.)
#[inline]
pub fn tangential_energy(tangential_force: DVec3, tangential_stiffness: f64) -> f64 {
    if tangential_stiffness > 0.0 {
        0.5 * tangential_force.length_squared() / tangential_stiffness
    } else {
        0.0
    }
}

/// The per-pair constants of the law, which depend only on the two grains and the material:
/// a driver computes them once per neighbour-list build instead of at every step (two
/// divisions and a square root saved per contact and step).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PairConstants {
    /// `2 E* √R*` (N/m^{3/2}): `K_N = stiffness_coefficient · √h`.
    pub stiffness_coefficient: f64,
    /// `√(m* · 2E*√R*)` (kg^{1/2} N^{1/2} m^{-3/4}): the viscous normal force is
    /// `2ζ · damping_coefficient · h^{1/4} · ḣ = 2ζ √(m* K_N) ḣ`.
    pub damping_coefficient: f64,
}

impl PairConstants {
    /// Constants for grains of radii `R_i`, `R_j` (m) and masses `m_i`, `m_j` (kg).
    #[inline]
    pub fn new(
        params: &ContactParams,
        radius_i: f64,
        radius_j: f64,
        mass_i: f64,
        mass_j: f64,
    ) -> Self {
        Self::from_effective(
            params,
            effective_radius(radius_i, radius_j),
            mass_i * mass_j / (mass_i + mass_j),
        )
    }

    /// Constants from the effective radius `R*` (m) and effective mass `m*` (kg).
    #[inline]
    pub fn from_effective(
        params: &ContactParams,
        effective_radius: f64,
        effective_mass: f64,
    ) -> Self {
        let stiffness_coefficient = 2.0 * params.effective_modulus * effective_radius.sqrt();
        Self {
            stiffness_coefficient,
            damping_coefficient: (effective_mass * stiffness_coefficient).sqrt(),
        }
    }
}

/// Evaluate the contact law for one pair over one time step `dt` (s) and update its `history`.
///
/// Returns `None` when the contact is open (`h ≤ 0`); the history is then reset to
/// [`ContactHistory::default`] and the caller should drop it. Otherwise returns the forces,
/// torques and stiffnesses of the step and stores the new `F_T`, `n` and `h` in `history`.
/// See the crate docs for the conventions and the four stages of the tangential update.
/// Coincident centres (`d = 0`) use the normal `+z`.
/// Non-finite input is not hidden: a NaN branch gives NaN forces, for the caller to detect.
/// This computes the [`PairConstants`] of the pair and calls [`evaluate_with`].
#[inline]
pub fn evaluate(
    params: &ContactParams,
    pair: &PairState,
    dt: f64,
    history: &mut ContactHistory,
) -> Option<ContactOutput> {
    let constants = PairConstants::from_effective(
        params,
        effective_radius(pair.radius_i, pair.radius_j),
        pair.effective_mass,
    );
    evaluate_with(params, &constants, pair, dt, history)
}

/// [`evaluate`] with precomputed [`PairConstants`] (the driver's hot path; `pair.effective_mass`
/// is not read). The same arithmetic as [`evaluate`], bit for bit.
#[inline(always)]
pub fn evaluate_with(
    params: &ContactParams,
    constants: &PairConstants,
    pair: &PairState,
    dt: f64,
    history: &mut ContactHistory,
) -> Option<ContactOutput> {
    let v = |a: DVec3| V3::new(a.x, a.y, a.z);
    let input = LawInput {
        branch: v(pair.branch),
        radius_i: pair.radius_i,
        radius_j: pair.radius_j,
        relative_velocity: v(pair.relative_velocity),
        spin_i: v(pair.spin_i),
        spin_j: v(pair.spin_j),
        stiffness_coefficient: constants.stiffness_coefficient,
        damping_coefficient: constants.damping_coefficient,
        tangential_force: v(history.tangential_force),
        deflection: history.deflection,
    };
    let o = law(params, dt, &input);
    if !o.closed {
        *history = ContactHistory::default();
        return None;
    }
    let d = |a: V3<f64>| DVec3::new(a.x, a.y, a.z);
    history.tangential_force = d(o.tangential_force);
    history.deflection = o.deflection;
    Some(ContactOutput {
        force: d(o.force),
        torque_i: d(o.torque_i),
        torque_j: d(o.torque_j),
        normal: d(o.normal),
        deflection: o.deflection,
        normal_force: o.normal_force,
        elastic_normal_force: o.elastic_normal_force,
        normal_stiffness: o.normal_stiffness,
        tangential_stiffness: o.tangential_stiffness,
        sliding: o.sliding,
    })
}

#[cfg(test)]
mod tests;
