//! Elastic moduli of a granular packing from the stiffness matrix of its contact network.
//!
//! This is the paper's central measurement (Agnolin & Roux 2005: "Elastic constants are measured
//! on building the stiffness matrix associated with the contact network at equilibrium"). The
//! input is a plain [`Network`]: grain positions and radii, the orthorhombic periodic cell, and
//! per contact the grain pair, the periodic image shift, the normal, the stiffnesses `K_N`, `K_T`
//! and the forces `F_N`, `F_T`. Nothing of the MD driver leaks in, and faer stays inside.
//!
//! # Conventions (SPEC §6)
//!
//! * Units: SI throughout (m, N, N/m, Pa); any consistent unit system works, the moduli come out
//!   in force/length².
//! * Compression is positive for stresses and strains. Strains and stresses use Voigt notation in
//!   the order 11, 22, 33, 23, 13, 12 with **engineering shear strains** `γ_23 = 2ε_23` etc., so
//!   that the work is `Σ_a σ_a ε_a` and `C44` is the shear modulus of an isotropic material.
//! * Unknowns: translations `u_i` and rotations `θ_i` of every grain of the force-carrying
//!   structure plus the six strain components `ε` (affine displacement `−ε·r`). Internally the
//!   rotations are scaled to `w_i = R_i θ_i` (a length) for conditioning.
//! * Contact `c` from `i` to `j`: branch `r_c = r_j − r_i − shift⊙L`, normal `n` from `i` to `j`,
//!   relative displacement of the contact point of `j` with respect to that of `i`
//!   `δ_c = u_j − u_i − ε·r_c − (ℓ_i θ_i + ℓ_j θ_j) × n`, energy `½ δ_c·K_c·δ_c` with
//!   `K_c = K_N n⊗n + K_T (1 − n⊗n)`. Sliding is ignored (linear response) unless
//!   [`ModuliOptions::sliding`] says otherwise ([`SlidingContacts`], `docs/dynamic-moduli.md`). The lever arms
//!   `ℓ_i`, `ℓ_j` are the contact's ([`NetworkContact::arm_i`]): for a network of the MD driver
//!   the MD law's `R − h/2`, so that the matrix is the tangent of the law the packing was made
//!   with (`tests/lever_arms.rs` checks it against finite differences through the MD driver);
//!   the radii when a network records none.
//!
//!   The measured effect of the arms on B and G is in *Lever arms and weak contacts* below.
//! * A stress increment `Δσ` is applied by minimising `Σ_c ½ δ_c·K_c·δ_c − V Δσ·ε` (Voigt dot
//!   product with engineering shear: this is the factor 2 on the off-diagonal strain components),
//!   i.e. `K [u; θ; ε] = [0; 0; V Δσ]`. Eliminating the grains gives the strain Schur complement
//!   `S = K_εε − K_εq K_qq⁻¹ K_qε` and the stiffness tensor `C = S / V`; the compliance is
//!   `V S⁻¹`.
//! * Stress from contacts: `σ = (1/V) Σ_c f_c ⊗ r_c`, `f_c = F_N n + F_T` the force by `i` on `j`.
//!
//! # Force-carrying structure and zero modes
//!
//! 1. Contacts with `F_N ≤ force_threshold` are not force-carrying; rattlers are removed
//!    recursively with [`granpack_core::rattlers`] (fewer than `min_contacts` force-carrying
//!    contacts: 2 with friction, 4 without), the rule of the records. Weak contacts between two
//!    grains of the backbone stay in the matrix as springs by default ([`WeakContacts`]).
//!    [`backbone`] is the one definition of the force-carrying structure shared with the state
//!    measurements of `granpack-protocol`; [`Moduli::backbone`] returns it.
//! 2. Local zero modes are removed **exactly**: the diagonal block of each grain (or of each
//!    connected cluster of frictional two-contact grains) with its neighbours held fixed is
//!    diagonalised; a null vector of that block is an exact null vector of the whole matrix
//!    (the spin of a two-contact grain about the line through its contact points, the swing of
//!    a two-contact chain, the rotations of frictionless grains, a rattler left in). The unit's
//!    dofs are re-expressed on the kept eigenvectors. The count is reported in
//!    [`Moduli::floppy_modes`]; with [`FloppyPolicy::Error`] any such mode is an error instead.
//! 3. The three uniform translations are removed by **pinning** the translation of the
//!    best-connected grain (exact: the load has no translational component, so no strain or
//!    force changes).
//! 4. Anything left (a non-local mechanism, a disconnected cluster) is **detected, not hidden**:
//!    faer's sparse Cholesky stops only on non-positive pivots, so the direct solver also solves
//!    for a pseudo-random probe right-hand side. A singular matrix cannot fit a random vector,
//!    so its relative residual is `O(n^{-1/2})` instead of round-off. When the factorization
//!    fails or the probe residual exceeds [`ModuliOptions::singularity_tolerance`], a non-local
//!    mechanism is present: with [`FloppyPolicy::Error`] this is [`ModuliError::FloppyModes`];
//!    by default the matrix is factorized again shifted, `K + 10⁻⁹ diag(K)`, and that factor
//!    preconditions CG on `K` itself, which converges on the range of `K` (the mechanisms are
//!    null vectors orthogonal to the load, so the strain response is exact) and
//!    [`Moduli::nonlocal_mechanisms`] is set. If the load has a component on a mechanism (it
//!    deforms the cell), CG cannot converge and the result is [`ModuliError::NoRigidity`].
//! 5. A matrix singular on the strain dofs (no macroscopic rigidity: `S` has an eigenvalue below
//!    `1e-8` of the largest eigenvalue of `K_εε`) gives [`ModuliError::NoRigidity`].
//!
//! # Lever arms and weak contacts
//!
//! **Arms.** The MD law (`granpack-contact`) puts the contact point at `ℓ = R − h/2` from each
//! centre, for the contact-point velocity and the torques; the matrix uses the same arms,
//! recorded per contact by the MD bridge (`granpack_protocol::network`), so that `K` is the
//! tangent of the MD law: `tests/lever_arms.rs` checks `K [u; θ; ε]` ([`stiffness_action`])
//! against central finite differences through the MD driver to 10⁻⁶ at the overlaps of 10 kPa
//! and 100 MPa, where the arms `R` miss by `h/2R` (3·10⁻⁵ and 6·10⁻³). The geometric terms act on
//! the centres only; their lever-arm and twist parts (`δℓ F_T × n`, `ℓ F_T × δn`, the spin
//! twist of `F_T`), which vanish with the tangential forces, are not modelled.
//!
//! Measured effect of the arms (`examples/lever_arm_moduli.rs`: protocol A, N = 300, seed 1,
//! the states of one compression cycle, imported with fresh contacts, default options of the
//! records; relative change of B and G when the arms are put at `R` instead of `R − h/2`):
//!
//! | state | P (Pa) | B (Pa) | G (Pa) | ΔB/B, arms R | ΔG/G, arms R |
//! |---|---|---|---|---|---|
//! | loading | 10⁴ | 9.472·10⁷ | 9.395·10⁷ | −2.1·10⁻⁷ | −6.2·10⁻⁶ |
//! | loading | 10⁶ | 4.659·10⁸ | 4.916·10⁸ | −2.0·10⁻⁶ | −4.9·10⁻⁵ |
//! | loading | 10⁸ | 2.446·10⁹ | 2.859·10⁹ | −2.4·10⁻⁵ | −7.9·10⁻⁴ |
//! | unloading | 10⁶ | 4.359·10⁸ | 4.055·10⁸ | −3.5·10⁻⁶ | −1.4·10⁻⁴ |
//! | unloading | 10⁴ | 6.862·10⁷ | 3.882·10⁷ | −3.2·10⁻⁷ | −1.3·10⁻⁵ |
//!
//! With the arms at `R` a rotation moves the contact points by `Rθ` instead of `(R − h/2)θ`, so
//! the rotations relax the tangential displacements more cheaply than the MD law allows, which
//! lowers G by `O(h/a)` (the issue's independent model found −6·10⁻⁶, −1.3·10⁻⁴, −1.7·10⁻³ on
//! other states); B, whose response has little rotation, moves 30× less. None of these states has a contact at or below the force
//! threshold between backbone grains, so the weak-contact rule below changes nothing there.
//!
//! **Weak contacts.** The force threshold (SPEC: `10⁻⁴ a²P`) decides which contacts carry force
//! and hence the backbone, as in the records. It is not a stiffness rule: a Hertz contact at that
//! force still has `K_N ∝ F^{1/3}` ≈ 5 % of a mean contact's. Dropping such contacts between two
//! backbone grains removed stiffness for no reason, so by default they are kept as springs with
//! their own `K_N`, `K_T` ([`WeakContacts::Keep`]); the threshold then removes no stiffness from
//! the backbone, and the backbone is the records' (same rattler set, same force-carrying
//! contact count in [`statistics`]). [`WeakContacts::Drop`] keeps the former rule.
//!
//! # Bounds, averages and the relaxed field
//!
//! [`Moduli`] also carries what is computed on the same structure and matrix ([`bounds`] has
//! the derivations): the affine moduli from the strain block `K_εε` (exact upper bounds,
//! [`Moduli::affine`]); the exact lower bound on `B` from the scaled-force trial field
//! ([`Moduli::exact_bounds`]); the compliance (Reuss-type) average of the shear modulus
//! ([`Moduli::shear_compliance`]); and the non-affinity of the relaxed displacement field
//! ([`Moduli::non_affinity`]). [`compute_with_field`] also returns that field ([`Relaxation`]).
//!
//! # Solvers
//!
//! [`Solver::Direct`]: faer supernodal sparse Cholesky of the reduced grain matrix, one
//! factorization, seven right-hand sides (six strain columns plus the probe), one step of
//! iterative refinement. Orderings: faer's AMD or a geometric nested dissection built from the
//! grain positions ([`Ordering`]). [`Solver::ConjugateGradient`]: block-Jacobi (one block per
//! unit) preconditioned CG with a relative tolerance; the iteration count is reported (the
//! six right-hand sides run as six recurrences sharing each sparse product).
//!
//! Measured (release, 2 cores shared with other builds, load ≈ 5, so ±50 % noise;
//! `benches/solve.rs` and `examples/timing.rs`), jittered FCC networks of N = 4000 grains
//! (≈ 24 000 dof):
//!
//! | network | AMD | geometric ND | CG 1e-10 | CG 1e-6 |
//! |---|---|---|---|---|
//! | 20 % contacts removed, z* = 9.6 | 5–8 s, nnz(L) 53 M | 3–7 s, nnz(L) 48 M | 1–2 s, 209 it. | 0.7–1.2 s, 128 it. |
//! | 45 % removed, z* = 6.7 | 3.5–4.4 s, nnz(L) 30 M | 4.1–4.3 s, nnz(L) 37 M | 1–2 s, 311 it. | 0.8–2 s, 247 it. |
//!
//! Neither ordering wins everywhere, so the default [`Ordering::Auto`] runs both symbolic
//! analyses (~0.1 s each) and keeps the smaller factor. 3D periodic separators make the direct
//! solve cost grow like N²; CG is the fast option, the direct solve the accurate one
//! (residual ≈ 1e-15) and the one that checks for hidden mechanisms.
//!
//! # Example
//!
//! An FCC crystal of 2×2×2 unit cells of Hertz–Mindlin glass beads: the relaxed moduli equal the
//! affine ones and `G/B = (6 + 9 α_T)/10`.
//!
//! ```
//! use granpack_moduli::{compute, affine_moduli, ModuliOptions, networks::fcc_hertz_mindlin};
//! let alpha_t = 2.0 * (1.0 - 0.3) / (2.0 - 0.3);
//! let e_plane = 70e9 / (1.0 - 0.3 * 0.3);
//! let net = fcc_hertz_mindlin(2, 1e-3, 2.668891720e-8, e_plane, alpha_t);
//! let m = compute(&net, &ModuliOptions::default()).unwrap();
//! assert_eq!(m.grains, 32);
//! assert!((m.shear / m.bulk - (6.0 + 9.0 * alpha_t) / 10.0).abs() < 1e-9);
//! let affine = affine_moduli(&net, &ModuliOptions::default());
//! assert!((m.bulk - affine.bulk).abs() < 1e-9 * affine.bulk);
//! assert!(m.residual < 1e-12);
//! ```

mod action;
mod assembly;
pub mod bounds;
mod cg;
mod dense;
pub mod networks;
mod ordering;
mod reduce;

pub use action::{StiffnessAction, stiffness_action};
use assembly::{StructContact, assemble};
pub use bounds::{Backbone, ExactBounds, NonAffinity, Relaxation};
use dense::{M6, Z6, inverse6, m6_to_mat, sym_eigen, symmetrize6};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{SymmetricOrdering, factorize_symbolic_cholesky};
use faer::sparse::{SparseColMat, Triplet};
use faer::{Conj, Mat, Side};
pub use glam::{DVec3, IVec3};
use reduce::Reduction;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// A contact network: the input of every computation in this crate.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Network {
    /// Edge lengths `L` of the orthorhombic periodic cell (m).
    pub cell_lengths: DVec3,
    /// Grain centres (m); any periodic image is fine, the contacts carry the image shift.
    pub positions: Vec<DVec3>,
    /// Grain radii (m); they scale the rotation unknowns (`w = Rθ`) and are the lever arms of a
    /// contact that records none ([`NetworkContact::arm_i`]).
    pub radii: Vec<f64>,
    /// The contacts.
    pub contacts: Vec<NetworkContact>,
}

/// One contact between grains `i` and `j` (`i == j` is allowed: a grain touching its own image).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct NetworkContact {
    /// First grain.
    pub i: usize,
    /// Second grain.
    pub j: usize,
    /// Periodic image shift: the branch vector is `r_j − r_i − shift⊙L`.
    pub shift: IVec3,
    /// Unit normal from `i` to `j`.
    pub normal: DVec3,
    /// Normal stiffness `K_N` (N/m).
    pub normal_stiffness: f64,
    /// Tangential stiffness `K_T` (N/m); 0 for a frictionless contact.
    pub tangential_stiffness: f64,
    /// Normal force `F_N` (N, > 0 in compression).
    pub normal_force: f64,
    /// Tangential force `F_T` exerted by `i` on `j` (N, perpendicular to the normal).
    pub tangential_force: DVec3,
    /// Lever arm `ℓ_i` (m): distance from the centre of `i` to the contact point, the arm of
    /// `θ_i` in the contact-point displacement and of the torque on `i`. The MD law's is
    /// `R_i − h/2` (`granpack_contact::lever_arms`), which the MD bridge records. `None`
    /// (default; networks written before arms were recorded, hand-built networks): `R_i`.
    #[serde(default)]
    pub arm_i: Option<f64>,
    /// Lever arm `ℓ_j` (m) of grain `j`, as [`NetworkContact::arm_i`]; `None`: `R_j`.
    #[serde(default)]
    pub arm_j: Option<f64>,
}

impl NetworkContact {
    /// The lever arms `(ℓ_i, ℓ_j)` (m) of this contact in `network`: the recorded ones, or the
    /// radii when none is recorded.
    pub fn arms(&self, network: &Network) -> (f64, f64) {
        (
            self.arm_i.unwrap_or(network.radii[self.i]),
            self.arm_j.unwrap_or(network.radii[self.j]),
        )
    }
}

/// Fill-reducing ordering for the direct solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Ordering {
    /// Run the symbolic analysis with both orderings and keep the one with the smaller
    /// Cholesky factor (default; the symbolic step costs ~0.1 s at N = 4000, the numeric one
    /// seconds). [`Moduli::ordering`] reports the one used.
    #[default]
    Auto,
    /// faer's approximate minimum degree.
    Amd,
    /// Geometric nested dissection: recursive coordinate bisection of the grains in the cell.
    Geometric,
}

/// Linear solver for the six unit stress increments.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Solver {
    /// Sparse Cholesky (faer), with a fill-reducing ordering.
    Direct {
        /// The ordering.
        ordering: Ordering,
    },
    /// Block-Jacobi preconditioned conjugate gradient.
    ConjugateGradient {
        /// Relative residual `‖b − K x‖/‖b‖` at which to stop.
        tolerance: f64,
        /// Iteration cap per right-hand side.
        max_iterations: usize,
    },
}

impl Default for Solver {
    fn default() -> Self {
        Solver::Direct {
            ordering: Ordering::default(),
        }
    }
}

/// What to do with exact local zero modes (floppy grains, rattlers left in).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum FloppyPolicy {
    /// Remove them exactly and report their number (default).
    #[default]
    Remove,
    /// Return [`ModuliError::FloppyModes`] if any is found.
    Error,
}

/// What the stiffness matrix does with a contact below the force threshold whose two grains
/// are on the backbone (see *Lever arms and weak contacts* in the crate docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum WeakContacts {
    /// Keep it as a spring with its own `K_N`, `K_T` (default): the threshold then decides the
    /// backbone (the rattler set, as in the records) and removes no stiffness from it.
    #[default]
    Keep,
    /// Drop it (the rule before weak contacts were kept): lowers the moduli by the stiffness
    /// of the dropped contacts.
    Drop,
}

/// How the stiffness matrix treats contacts at the Coulomb limit `|F_T| = μ F_N`.
///
/// A contact at the limit responds elastically when the increment unloads it (turns `F_T`
/// back into the cone) and slides when it pushes `F_T` further along its direction, so its
/// linear response depends on the sign of the increment; a symmetric stiffness matrix can only
/// hold one of the two. `docs/dynamic-moduli.md` compares both with the MD response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SlidingContacts {
    /// Every contact is elastic, `K_T (1 − n⊗n)` in the whole tangent plane, whatever its
    /// mobilization (default; the paper's matrix, and what a wave or an unloading sees).
    #[default]
    Elastic,
    /// Contacts with `|F_T| ≥ mobilization · friction · F_N` slide: their tangential stiffness
    /// vanishes along the sliding direction `t = F_T/|F_T|` and stays `K_T` perpendicular to it
    /// in the tangent plane, `K_c = K_N n⊗n + K_T (1 − n⊗n − t⊗t)`. This is the tangent of the
    /// radial-return Coulomb cap of the MD law for an increment that keeps the contact
    /// sliding, without its non-symmetric term `μ K_N t⊗n` (the sliding force follows
    /// `μ F_N`), which a symmetric matrix cannot hold.
    Sliding {
        /// Friction coefficient μ of the contacts (dimensionless, ≥ 0).
        friction: f64,
        /// Mobilization `|F_T|/(μ F_N)` from which a contact counts as sliding
        /// (dimensionless, in (0, 1]).
        mobilization: f64,
    },
}

impl SlidingContacts {
    /// Check the fields of [`SlidingContacts::Sliding`]; the error names the field.
    pub fn validate(&self) -> Result<(), granpack_core::ParamError> {
        if let SlidingContacts::Sliding {
            friction,
            mobilization,
        } = *self
        {
            granpack_core::check_range("sliding.friction", friction, 0.0, 1e6)?;
            if !(mobilization > 0.0 && mobilization <= 1.0) {
                return Err(granpack_core::ParamError::new(
                    "sliding.mobilization",
                    mobilization,
                    "(0, 1]",
                ));
            }
        }
        Ok(())
    }

    /// The sliding direction `t` of a contact treated as sliding, `None` for an elastic one.
    fn direction(&self, c: &NetworkContact) -> Option<DVec3> {
        match *self {
            SlidingContacts::Elastic => None,
            SlidingContacts::Sliding {
                friction,
                mobilization,
            } => {
                let ft = c.tangential_force.length();
                let cap = friction * c.normal_force;
                (c.tangential_stiffness > 0.0 && ft > 0.0 && ft >= mobilization * cap)
                    .then(|| c.tangential_force / ft)
            }
        }
    }
}

/// Options of [`compute`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ModuliOptions {
    /// Include the geometric (prestress) terms: the change of direction of `F_N n + F_T` as the
    /// branch vector rotates, `−(1/ℓ)[F_N (1 − n⊗n) − ½(n⊗F_T + F_T⊗n)]` on the relative
    /// displacement of the centres (affine part included), symmetrized; lever-arm and twist
    /// terms of the rotations are neglected. Off by default (the paper's moduli have none).
    /// Measured effect: 0 on B and −1.2·10⁻⁵ on G for the FCC crystal at 10 kPa (O(h/a));
    /// −(0.2–3)·10⁻³ on B and G for disordered networks at z* ≈ 5.3–6. Limitation: prestress
    /// gives mechanisms a small negative curvature, so local zero modes are removed when their
    /// eigenvalue is ≤ `null_tolerance` (negative included), and a network with non-local
    /// mechanisms makes the matrix indefinite and yields [`ModuliError::FloppyModes`].
    pub geometric_terms: bool,
    /// Linear solver.
    pub solver: Solver,
    /// Rattler rule: a grain needs at least this many force-carrying contacts (2 with friction,
    /// 4 without; SPEC §6).
    pub min_contacts: usize,
    /// Contacts with `F_N ≤ force_threshold` (N) are not force-carrying (SPEC: 10⁻⁴ a² P): they
    /// do not count in the rattler rule, so the backbone is the record's. What happens to their
    /// stiffness is [`ModuliOptions::weak_contacts`].
    pub force_threshold: f64,
    /// Contacts at or below `force_threshold` between two backbone grains (default: kept as
    /// springs with their own stiffness, which the threshold would otherwise remove: a Hertz
    /// contact at `10⁻⁴ a²P` still has ≈ 5 % of a mean contact's `K_N`).
    #[serde(default)]
    pub weak_contacts: WeakContacts,
    /// Handling of exact local zero modes.
    pub floppy: FloppyPolicy,
    /// Relative eigenvalue below which a unit's eigenvector is a zero mode.
    pub null_tolerance: f64,
    /// Largest acceptable relative residual of the probe and strain solves (direct solver).
    pub singularity_tolerance: f64,
    /// Contacts at the Coulomb limit (default: [`SlidingContacts::Elastic`]).
    #[serde(default)]
    pub sliding: SlidingContacts,
}

impl Default for ModuliOptions {
    fn default() -> Self {
        Self {
            geometric_terms: false,
            solver: Solver::default(),
            min_contacts: 2,
            force_threshold: 0.0,
            weak_contacts: WeakContacts::Keep,
            floppy: FloppyPolicy::Remove,
            null_tolerance: 1e-9,
            singularity_tolerance: 1e-6,
            sliding: SlidingContacts::Elastic,
        }
    }
}

/// Spread of the diagonal terms of `C` (0 for cubic or isotropic symmetry).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Anisotropy {
    /// `C11, C22, C33` (Pa).
    pub axial: [f64; 3],
    /// `C44, C55, C66` (Pa).
    pub shear: [f64; 3],
    /// `(max − min)/mean` of the axial terms.
    pub axial_spread: f64,
    /// `(max − min)/mean` of the shear terms.
    pub shear_spread: f64,
    /// `(max − min)/mean` of `C23, C13, C12`.
    pub off_diagonal_spread: f64,
    /// Largest `|C_ab|` coupling a normal to a shear component, over the mean axial term.
    pub normal_shear_coupling: f64,
    /// Zener-like ratio `2 ⟨C44⟩ / (⟨C11⟩ − ⟨C12⟩)` (1 for isotropy).
    pub zener: f64,
}

impl Anisotropy {
    fn of(c: &M6) -> Self {
        let spread = |v: [f64; 3]| {
            let mean = (v[0] + v[1] + v[2]) / 3.0;
            let max = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let min = v.iter().cloned().fold(f64::INFINITY, f64::min);
            if mean != 0.0 {
                (max - min) / mean.abs()
            } else {
                0.0
            }
        };
        let axial = [c[0][0], c[1][1], c[2][2]];
        let shear = [c[3][3], c[4][4], c[5][5]];
        let off = [c[1][2], c[0][2], c[0][1]];
        let mean = |v: [f64; 3]| (v[0] + v[1] + v[2]) / 3.0;
        let mut coupling: f64 = 0.0;
        for a in 0..3 {
            for b in 3..6 {
                coupling = coupling.max(c[a][b].abs());
            }
        }
        Self {
            axial,
            shear,
            axial_spread: spread(axial),
            shear_spread: spread(shear),
            off_diagonal_spread: spread(off),
            normal_shear_coupling: coupling / mean(axial).abs().max(f64::MIN_POSITIVE),
            zener: 2.0 * mean(shear) / (mean(axial) - mean(off)),
        }
    }
}

/// Wall-clock split of a [`compute`] call (s).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Timings {
    /// Structure extraction, assembly, zero-mode reduction and sparse matrix build.
    pub assembly: f64,
    /// Ordering and symbolic factorization (direct solver).
    pub symbolic: f64,
    /// Numeric factorization (direct solver).
    pub factorization: f64,
    /// Triangular solves / CG iterations, refinement and residuals.
    pub solve: f64,
}

/// Result of [`compute`].
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Moduli {
    /// Stiffness tensor `C` (Pa, Voigt, engineering shear): `Δσ = C Δε`.
    pub stiffness: [[f64; 6]; 6],
    /// Compliance `C⁻¹` (1/Pa).
    pub compliance: [[f64; 6]; 6],
    /// Bulk modulus for isotropic stress loading, `ΔP/Δε_v = 1/Σ_{a,b≤3} compliance_ab` (Pa).
    pub bulk: f64,
    /// Isotropic shear average `[(C11+C22+C33) − (C12+C13+C23) + 3(C44+C55+C66)]/15` (Pa).
    pub shear: f64,
    /// Reuss-type shear average from the compliance `S = C⁻¹` (engineering shear):
    /// `15 / [4(S11+S22+S33) − 4(S12+S13+S23) + 3(S44+S55+S66)]` (Pa); equals [`Moduli::shear`]
    /// for an isotropic tensor, at most it otherwise.
    #[serde(default)]
    pub shear_compliance: f64,
    /// Affine moduli from the strain block `K_εε` of the very matrix solved (same backbone,
    /// stiffnesses and geometric-terms setting): exact upper bounds of `bulk` and `shear`.
    #[serde(default)]
    pub affine: AffineModuli,
    /// Exact lower bound on `bulk` from the scaled-force trial field ([`bounds`]).
    #[serde(default)]
    pub exact_bounds: ExactBounds,
    /// Non-affinity of the relaxed displacement field ([`bounds::NonAffinity`]).
    #[serde(default)]
    pub non_affinity: NonAffinity,
    /// The force-carrying structure solved (rattler flags, contacts kept); not serialized.
    #[serde(skip)]
    pub backbone: Backbone,
    /// Anisotropy of `C`.
    pub anisotropy: Anisotropy,
    /// Largest relative residual `‖b − K x‖/‖b‖` of the six strain solves.
    pub residual: f64,
    /// Relative residual of the direct solver's random probe (`None` for CG).
    pub probe_residual: Option<f64>,
    /// Grains removed as rattlers (no force-carrying contact or too few).
    pub rattlers: usize,
    /// Exact zero modes removed (see the crate docs), the pinned translations excluded.
    pub floppy_modes: usize,
    /// Indices (in the input network) of the grains carrying those modes.
    pub floppy_grains: Vec<usize>,
    /// CG iterations (largest over the six right-hand sides); `None` for the direct solver.
    pub iterations: Option<usize>,
    /// `true` when the direct solver found non-local mechanisms (zero modes spread over several
    /// grains, not coupled to the strain) and solved through the shifted factorization
    /// `K + 10⁻⁹ diag(K)` used as the preconditioner of CG on `K` (their number is not counted).
    pub nonlocal_mechanisms: bool,
    /// Input index of the grain whose translation was pinned.
    pub pinned_grain: Option<usize>,
    /// Unknowns of the solved system: reduced grain dofs + 6 strains.
    pub dof: usize,
    /// Grains of the force-carrying structure.
    pub grains: usize,
    /// Force-carrying contacts between structure grains (the records' backbone contacts).
    pub contacts: usize,
    /// Contacts at or below the force threshold between structure grains kept in the matrix as
    /// springs ([`WeakContacts::Keep`]; 0 with [`WeakContacts::Drop`]).
    #[serde(default)]
    pub weak_contacts: usize,
    /// Cell volume (m³).
    pub volume: f64,
    /// Ordering used (direct solver; never `Auto`).
    pub ordering: Option<Ordering>,
    /// Non-zeros of the Cholesky factor (direct solver).
    pub factor_nonzeros: Option<usize>,
    /// Total wall time (s).
    pub wall_seconds: f64,
    /// Split of the wall time.
    pub timings: Timings,
}

/// Affine (Voigt-type) moduli: the strain block of the stiffness matrix alone, no relaxation.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct AffineModuli {
    /// Affine stiffness `K_εε / V` (Pa, Voigt).
    pub stiffness: [[f64; 6]; 6],
    /// Bulk modulus with the same definition as [`Moduli::bulk`] (stress-controlled
    /// isotropic loading on the affine tensor), an upper bound of [`Moduli::bulk`].
    pub bulk: f64,
    /// Shear average with the formula of [`Moduli::shear`]; an upper bound of it.
    pub shear: f64,
    /// Strain-controlled bulk `Σ_{a,b≤3} C_ab / 9` (≥ `bulk`, equal for cubic symmetry).
    pub bulk_strain_controlled: f64,
}

/// The paper's estimates (eq. 5–6).
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Bounds {
    /// `B_Voigt = ½ (zΦẼ/(3π))^{2/3} P^{1/3} Z(1/3)`.
    pub bulk_voigt: f64,
    /// `G_Voigt = (6 + 9α_T)/10 · B_Voigt`.
    pub shear_voigt: f64,
    /// `B_Reuss = ½ (zΦẼ/(3π))^{2/3} P^{1/3} / Z̃(5/3)`.
    pub bulk_reuss: f64,
}

/// Errors of [`compute`].
#[derive(Debug, thiserror::Error)]
pub enum ModuliError {
    /// The strain block is singular: the structure does not resist some macroscopic strain.
    #[error(
        "no rigidity: the stiffness is singular on the strain degrees of freedom (smallest/largest eigenvalue {ratio:.3e}, strain direction {direction:?}, {grains} structure grains, {contacts} contacts)"
    )]
    NoRigidity {
        /// Smallest eigenvalue of the strain Schur complement over the largest of `K_εε`.
        ratio: f64,
        /// Voigt strain direction of that eigenvalue.
        direction: [f64; 6],
        /// Structure grains.
        grains: usize,
        /// Structure contacts.
        contacts: usize,
    },
    /// Zero modes were found that are not removed (policy [`FloppyPolicy::Error`]) or cannot be
    /// removed exactly (a non-local mechanism).
    #[error("floppy modes: {modes} local zero mode(s) on grains {grains:?}; {detail}")]
    FloppyModes {
        /// Local zero modes found (may be 0 when a non-local mechanism was detected).
        modes: usize,
        /// Input indices of the grains carrying the local modes (first 20).
        grains: Vec<usize>,
        /// What was detected.
        detail: String,
    },
    /// CG did not reach the tolerance.
    #[error(
        "conjugate gradient did not converge: residual {residual:.3e} after {iterations} iterations"
    )]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// Relative residual reached.
        residual: f64,
    },
    /// Malformed input.
    #[error("invalid network: {0}")]
    InvalidNetwork(String),
    /// An option is out of range (e.g. [`ModuliOptions::sliding`]).
    #[error(transparent)]
    Param(#[from] granpack_core::ParamError),
    /// Failure inside faer that is not a pivot problem.
    #[error("linear algebra failure: {0}")]
    LinearAlgebra(String),
}

impl Network {
    /// Cell volume `L1 L2 L3`.
    pub fn volume(&self) -> f64 {
        self.cell_lengths.x * self.cell_lengths.y * self.cell_lengths.z
    }

    /// Branch vector `r_j − r_i − shift⊙L` of a contact.
    pub fn branch(&self, c: &NetworkContact) -> DVec3 {
        self.positions[c.j] - self.positions[c.i] - c.shift.as_dvec3() * self.cell_lengths
    }

    /// Check sizes, indices and finiteness.
    pub fn validate(&self) -> Result<(), ModuliError> {
        let bad = |s: String| Err(ModuliError::InvalidNetwork(s));
        let l = self.cell_lengths;
        if !(l.x > 0.0 && l.y > 0.0 && l.z > 0.0 && l.is_finite()) {
            return bad(format!(
                "cell_lengths must be positive and finite, got {l:?}"
            ));
        }
        if self.positions.len() != self.radii.len() {
            return bad(format!(
                "{} positions but {} radii",
                self.positions.len(),
                self.radii.len()
            ));
        }
        if let Some(g) = self.positions.iter().position(|p| !p.is_finite()) {
            return bad(format!("position of grain {g} is not finite"));
        }
        if let Some(g) = self.radii.iter().position(|r| !(*r > 0.0 && r.is_finite())) {
            return bad(format!("radius of grain {g} must be positive and finite"));
        }
        let n = self.positions.len();
        for (k, c) in self.contacts.iter().enumerate() {
            if c.i >= n || c.j >= n {
                return bad(format!(
                    "contact {k} refers to grain {}/{} of {n}",
                    c.i, c.j
                ));
            }
            let unit = (c.normal.length() - 1.0).abs() < 1e-6;
            if !unit {
                return bad(format!("contact {k}: normal is not a unit vector"));
            }
            if !(c.normal_stiffness >= 0.0 && c.normal_stiffness.is_finite()) {
                return bad(format!(
                    "contact {k}: normal_stiffness must be >= 0 and finite"
                ));
            }
            if !(c.tangential_stiffness >= 0.0 && c.tangential_stiffness.is_finite()) {
                return bad(format!(
                    "contact {k}: tangential_stiffness must be >= 0 and finite"
                ));
            }
            if !c.normal_force.is_finite() || !c.tangential_force.is_finite() {
                return bad(format!("contact {k}: forces must be finite"));
            }
            for (name, arm) in [("arm_i", c.arm_i), ("arm_j", c.arm_j)] {
                if let Some(l) = arm
                    && !(l > 0.0 && l.is_finite())
                {
                    return bad(format!("contact {k}: {name} must be positive and finite"));
                }
            }
            if c.i == c.j && c.shift == IVec3::ZERO {
                return bad(format!(
                    "contact {k}: grain {} touches itself with no shift",
                    c.i
                ));
            }
        }
        Ok(())
    }

    /// Stress from the contacts, `σ = (1/V) Σ f ⊗ r_c` (compression positive, Voigt order,
    /// symmetrized), over all contacts of the network.
    pub fn contact_stress(&self) -> [f64; 6] {
        let mut s = [[0.0; 3]; 3];
        for c in &self.contacts {
            let f = (c.normal * c.normal_force + c.tangential_force).to_array();
            let r = self.branch(c).to_array();
            for a in 0..3 {
                for b in 0..3 {
                    s[a][b] += f[a] * r[b];
                }
            }
        }
        let v = self.volume();
        [
            s[0][0] / v,
            s[1][1] / v,
            s[2][2] / v,
            0.5 * (s[1][2] + s[2][1]) / v,
            0.5 * (s[0][2] + s[2][0]) / v,
            0.5 * (s[0][1] + s[1][0]) / v,
        ]
    }
}

/// The force-carrying structure.
struct Structure {
    /// Input index of each structure grain.
    grains: Vec<usize>,
    contacts: Vec<StructContact>,
    /// Rattler flags and kept contacts, in the input's numbering.
    backbone: Backbone,
    rattlers: usize,
    degree: Vec<usize>,
    frictional: Vec<bool>,
    neighbours: Vec<Vec<usize>>,
}

/// The force-carrying structure of `network` under `options`: contacts with
/// `F_N > force_threshold`, then recursive rattler removal ([`granpack_core::rattlers`]) with
/// `min_contacts`. This is the one definition of the backbone: [`compute`], [`affine_moduli`],
/// [`statistics`] and the state measurements of `granpack-protocol` all call it.
pub fn backbone(network: &Network, options: &ModuliOptions) -> Backbone {
    let n = network.positions.len();
    let carrying: Vec<usize> = (0..network.contacts.len())
        .filter(|&k| network.contacts[k].normal_force > options.force_threshold)
        .collect();
    let pairs: Vec<(usize, usize)> = carrying
        .iter()
        .map(|&k| (network.contacts[k].i, network.contacts[k].j))
        .collect();
    let rattler = granpack_core::rattlers(n, &pairs, options.min_contacts);
    let contacts = carrying
        .into_iter()
        .filter(|&k| !rattler[network.contacts[k].i] && !rattler[network.contacts[k].j])
        .collect();
    Backbone { rattler, contacts }
}

fn structure(network: &Network, options: &ModuliOptions) -> Structure {
    let n = network.positions.len();
    let is_carrying = |c: &NetworkContact| c.normal_force > options.force_threshold;
    let bb = backbone(network, options);
    let rattler = &bb.rattler;
    let mut index = vec![usize::MAX; n];
    let mut grains = Vec::new();
    for g in 0..n {
        if !rattler[g] {
            index[g] = grains.len();
            grains.push(g);
        }
    }
    let m = grains.len();
    let mut contacts = Vec::new();
    let mut degree = vec![0; m];
    let mut frictional = vec![false; m];
    let mut neighbours = vec![Vec::new(); m];
    for c in &network.contacts {
        let carrying = is_carrying(c);
        if rattler[c.i]
            || rattler[c.j]
            || (!carrying && options.weak_contacts == WeakContacts::Drop)
        {
            continue;
        }
        let (p, q) = (index[c.i], index[c.j]);
        degree[p] += 1;
        degree[q] += 1;
        if c.tangential_stiffness > 0.0 {
            frictional[p] = true;
            frictional[q] = true;
        }
        if p != q {
            neighbours[p].push(q);
            neighbours[q].push(p);
        }
        let (arm_i, arm_j) = c.arms(network);
        contacts.push(StructContact {
            p,
            q,
            arm_ratio_p: arm_i / network.radii[c.i],
            arm_ratio_q: arm_j / network.radii[c.j],
            branch: network.branch(c),
            normal: c.normal,
            kn: c.normal_stiffness,
            kt: c.tangential_stiffness,
            fn_: c.normal_force,
            ft: c.tangential_force,
            carrying,
            slide: options.sliding.direction(c).unwrap_or(DVec3::ZERO),
        });
    }
    for nb in neighbours.iter_mut() {
        nb.sort_unstable();
        nb.dedup();
    }
    Structure {
        grains,
        contacts,
        backbone: bb,
        rattlers: n - m,
        degree,
        frictional,
        neighbours,
    }
}

/// Reduced grain matrix (full symmetric storage) and reduced grain–strain coupling.
fn reduced_system(
    asm: &assembly::Assembled,
    red: &Reduction,
) -> Result<(SparseColMat<usize, f64>, Mat<f64>), ModuliError> {
    let nr = red.n_reduced;
    let mut trips: Vec<Triplet<usize, usize, f64>> = Vec::new();
    let mut emit = |p: usize, q: usize, b: &M6, mirror: bool| {
        let r = red.project(p, q, b);
        let ou = red.units[red.unit_of[p].0].offset;
        let ov = red.units[red.unit_of[q].0].offset;
        for a in 0..r.nrows() {
            for c in 0..r.ncols() {
                let v = r[(a, c)];
                if v != 0.0 {
                    trips.push(Triplet::new(ou + a, ov + c, v));
                    if mirror {
                        trips.push(Triplet::new(ov + c, ou + a, v));
                    }
                }
            }
        }
    };
    for (p, b) in asm.diag.iter().enumerate() {
        emit(p, p, b, false);
    }
    for (p, q, b) in &asm.offdiag {
        emit(*p, *q, b, true);
    }
    let a = SparseColMat::try_new_from_triplets(nr, nr, &trips)
        .map_err(|e| ModuliError::LinearAlgebra(format!("{e:?}")))?;
    let mut kqe = Mat::<f64>::zeros(nr, 6);
    for (p, c) in asm.coupling.iter().enumerate() {
        let r = red.project_left(p, c);
        let o = red.units[red.unit_of[p].0].offset;
        for a in 0..r.nrows() {
            for b in 0..6 {
                kqe[(o + a, b)] += r[(a, b)];
            }
        }
    }
    Ok((a, kqe))
}

fn residuals(a: &SparseColMat<usize, f64>, x: &Mat<f64>, b: &Mat<f64>) -> (Mat<f64>, Vec<f64>) {
    let n = b.nrows();
    let mut r = Mat::<f64>::zeros(n, b.ncols());
    let mut rel = Vec::with_capacity(b.ncols());
    let mut ax = vec![0.0; n];
    for k in 0..b.ncols() {
        let xk: Vec<f64> = (0..n).map(|i| x[(i, k)]).collect();
        cg::spmv(a, &xk, &mut ax);
        let mut num = 0.0;
        let mut den = 0.0;
        for i in 0..n {
            let v = b[(i, k)] - ax[i];
            r[(i, k)] = v;
            num += v * v;
            den += b[(i, k)] * b[(i, k)];
        }
        rel.push(if den > 0.0 { (num / den).sqrt() } else { 0.0 });
    }
    (r, rel)
}

/// Deterministic pseudo-random numbers in [−1, 1) (splitmix64).
fn probe_vector(n: usize) -> Vec<f64> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    (0..n)
        .map(|_| {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

struct SolveOutput {
    x: Mat<f64>,
    residual: f64,
    probe_residual: Option<f64>,
    iterations: Option<usize>,
    factor_nonzeros: Option<usize>,
    ordering: Option<Ordering>,
    mechanisms: bool,
    symbolic: f64,
    factorization: f64,
    solve: f64,
}

fn floppy_error(red: &Reduction, st: &Structure, detail: String) -> ModuliError {
    ModuliError::FloppyModes {
        modes: red.floppy_modes,
        grains: red
            .floppy_grains
            .iter()
            .take(20)
            .map(|&g| st.grains[g])
            .collect(),
        detail,
    }
}

fn dof_permutation(red: &Reduction, st: &Structure, network: &Network) -> Vec<usize> {
    let pos: Vec<DVec3> = st
        .grains
        .iter()
        .map(|&g| {
            let l = network.cell_lengths;
            let p = network.positions[g];
            p - (p / l).floor() * l
        })
        .collect();
    let order = ordering::nested_dissection(&pos, &st.neighbours);
    let mut done = vec![false; red.units.len()];
    let mut perm = Vec::with_capacity(red.n_reduced);
    for g in order {
        let u = red.unit_of[g].0;
        if !done[u] {
            done[u] = true;
            let unit = &red.units[u];
            perm.extend(unit.offset..unit.offset + unit.k);
        }
    }
    perm
}

fn solve_direct(
    a: &SparseColMat<usize, f64>,
    kqe: &Mat<f64>,
    red: &Reduction,
    st: &Structure,
    network: &Network,
    ordering: Ordering,
    options: &ModuliOptions,
) -> Result<SolveOutput, ModuliError> {
    let n = a.nrows();
    let t0 = Instant::now();
    let symbolic_for = |ordering: Ordering| {
        let perm_storage;
        let ord = match ordering {
            Ordering::Geometric => {
                let fwd = dof_permutation(red, st, network);
                let mut inv = vec![0usize; n];
                for (new, &old) in fwd.iter().enumerate() {
                    inv[old] = new;
                }
                perm_storage = faer::perm::Perm::new_checked(
                    fwd.into_boxed_slice(),
                    inv.into_boxed_slice(),
                    n,
                );
                SymmetricOrdering::Custom(perm_storage.as_ref())
            }
            _ => SymmetricOrdering::Amd,
        };
        factorize_symbolic_cholesky(a.symbolic(), Side::Lower, ord, Default::default())
            .map_err(|e| ModuliError::LinearAlgebra(format!("{e:?}")))
    };
    let (symbolic, used) = match ordering {
        Ordering::Auto => {
            let amd = symbolic_for(Ordering::Amd)?;
            let geo = symbolic_for(Ordering::Geometric)?;
            if geo.len_val() < amd.len_val() {
                (geo, Ordering::Geometric)
            } else {
                (amd, Ordering::Amd)
            }
        }
        o => (symbolic_for(o)?, o),
    };
    let t1 = Instant::now();
    let par = faer::get_global_parallelism();
    let mut values = vec![0.0f64; symbolic.len_val()];
    let mut mem =
        MemBuffer::new(symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default()));
    let plain = symbolic
        .factorize_numeric_llt(
            &mut values,
            a.as_ref(),
            Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map(|_| ())
        .map_err(|e| format!("the grain stiffness matrix is not positive definite ({e:?})"));
    let t2 = Instant::now();
    let mut factorization = (t2 - t1).as_secs_f64();
    let mut solve_mem = MemBuffer::new(symbolic.solve_in_place_scratch::<f64>(7, par));
    let mechanism: String;
    if let Err(msg) = plain {
        mechanism = msg;
    } else {
        let llt = faer::sparse::linalg::cholesky::LltRef::new(&symbolic, &values);
        // Right-hand sides: the six strain columns and the probe.
        let probe = probe_vector(n);
        let b = Mat::from_fn(n, 7, |i, k| if k < 6 { kqe[(i, k)] } else { probe[i] });
        let mut x = b.clone();
        llt.solve_in_place_with_conj(Conj::No, x.as_mut(), par, MemStack::new(&mut solve_mem));
        // One step of iterative refinement.
        let (mut r, _) = residuals(a, &x, &b);
        llt.solve_in_place_with_conj(Conj::No, r.as_mut(), par, MemStack::new(&mut solve_mem));
        for k in 0..7 {
            for i in 0..n {
                x[(i, k)] += r[(i, k)];
            }
        }
        let (_, rel) = residuals(a, &x, &b);
        let residual = rel[..6].iter().cloned().fold(0.0, f64::max);
        let probe_residual = rel[6];
        let regular = probe_residual <= options.singularity_tolerance
            && residual <= options.singularity_tolerance;
        if regular {
            return Ok(SolveOutput {
                x: Mat::from_fn(n, 6, |i, k| x[(i, k)]),
                residual,
                probe_residual: Some(probe_residual),
                iterations: None,
                factor_nonzeros: Some(symbolic.len_val()),
                ordering: Some(used),
                mechanisms: false,
                symbolic: (t1 - t0).as_secs_f64(),
                factorization,
                solve: t2.elapsed().as_secs_f64(),
            });
        }
        mechanism = format!(
            "the factorized grain matrix is numerically singular (probe residual {probe_residual:.3e}, strain residual {residual:.3e})"
        );
    }
    // A non-local mechanism (or a disconnected cluster) remains.
    let msg = mechanism;
    if options.floppy == FloppyPolicy::Error {
        return Err(floppy_error(
            red,
            st,
            format!("{msg}: a non-local mechanism remains"),
        ));
    }
    // Shifted factorization M = K + τ diag(K) as the preconditioner of CG on K itself: the
    // mechanisms are exact null vectors orthogonal to the load, CG converges on the range and
    // the strain response is exact; if the load is not in the range, a mechanism deforms the
    // cell and there is no rigidity.
    let t3 = Instant::now();
    let tau = 1e-9;
    let mut shifted = a.clone();
    {
        let (sym, val) = shifted.parts_mut();
        let col_ptr = sym.col_ptr();
        let row_idx = sym.row_idx();
        for j in 0..n {
            for t in col_ptr[j]..col_ptr[j + 1] {
                if row_idx[t] == j {
                    val[t] *= 1.0 + tau;
                }
            }
        }
    }
    symbolic
        .factorize_numeric_llt(
            &mut values,
            shifted.as_ref(),
            Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .map_err(|e| {
            floppy_error(
                red,
                st,
                format!("{msg}; the shifted matrix K + τ diag(K) is not positive definite either ({e:?})"),
            )
        })?;
    factorization += t3.elapsed().as_secs_f64();
    let llt = faer::sparse::linalg::cholesky::LltRef::new(&symbolic, &values);
    let t4 = Instant::now();
    let mut tmp = Mat::<f64>::zeros(n, 6);
    let mut precond = |r: &[f64], z: &mut [f64]| {
        for i in 0..n {
            for k in 0..6 {
                tmp[(i, k)] = r[6 * i + k];
            }
        }
        llt.solve_in_place_with_conj(Conj::No, tmp.as_mut(), par, MemStack::new(&mut solve_mem));
        for i in 0..n {
            for k in 0..6 {
                z[6 * i + k] = tmp[(i, k)];
            }
        }
    };
    let b: Vec<f64> = (0..n * 6).map(|t| kqe[(t / 6, t % 6)]).collect();
    let (xv, _iterations, residual) = cg::pcg6_with(a, &mut precond, &b, 1e-14, 300);
    if residual > options.singularity_tolerance {
        return Err(ModuliError::NoRigidity {
            ratio: 0.0,
            direction: [0.0; 6],
            grains: st.grains.len(),
            contacts: st.contacts.len(),
        });
    }
    Ok(SolveOutput {
        x: Mat::from_fn(n, 6, |i, k| xv[6 * i + k]),
        residual,
        probe_residual: None,
        iterations: None,
        factor_nonzeros: Some(symbolic.len_val()),
        ordering: Some(used),
        mechanisms: true,
        symbolic: (t1 - t0).as_secs_f64(),
        factorization,
        solve: t4.elapsed().as_secs_f64(),
    })
}

fn solve_cg(
    a: &SparseColMat<usize, f64>,
    kqe: &Mat<f64>,
    red: &Reduction,
    tolerance: f64,
    max_iterations: usize,
) -> Result<SolveOutput, ModuliError> {
    let n = a.nrows();
    let t0 = Instant::now();
    let b: Vec<f64> = (0..n * 6).map(|t| kqe[(t / 6, t % 6)]).collect();
    let (xv, iterations, residual) = cg::pcg6(a, red, &b, tolerance, max_iterations);
    let x = Mat::from_fn(n, 6, |i, k| xv[6 * i + k]);
    let converged = residual <= tolerance.max(1e-15) * 10.0;
    if !converged {
        return Err(ModuliError::NotConverged {
            iterations,
            residual,
        });
    }
    Ok(SolveOutput {
        x,
        residual,
        probe_residual: None,
        iterations: Some(iterations),
        factor_nonzeros: None,
        ordering: None,
        mechanisms: false,
        symbolic: 0.0,
        factorization: 0.0,
        solve: t0.elapsed().as_secs_f64(),
    })
}

/// Bulk modulus for isotropic stress loading from a compliance tensor.
fn bulk_from_compliance(s: &M6) -> f64 {
    let mut sum = 0.0;
    for a in 0..3 {
        for b in 0..3 {
            sum += s[a][b];
        }
    }
    1.0 / sum
}

/// Isotropic shear average of a stiffness tensor.
fn shear_average(c: &M6) -> f64 {
    ((c[0][0] + c[1][1] + c[2][2]) - (c[0][1] + c[0][2] + c[1][2])
        + 3.0 * (c[3][3] + c[4][4] + c[5][5]))
        / 15.0
}

/// Elastic moduli of the force-carrying structure of `network` (see the crate docs).
pub fn compute(network: &Network, options: &ModuliOptions) -> Result<Moduli, ModuliError> {
    compute_with_field(network, options).map(|(m, _)| m)
}

/// [`compute`], also returning the relaxed displacement field of the six unit strains.
pub fn compute_with_field(
    network: &Network,
    options: &ModuliOptions,
) -> Result<(Moduli, Relaxation), ModuliError> {
    let start = Instant::now();
    network.validate()?;
    options.sliding.validate()?;
    let st = structure(network, options);
    if st.contacts.is_empty() {
        return Err(ModuliError::NoRigidity {
            ratio: 0.0,
            direction: [0.0; 6],
            grains: 0,
            contacts: 0,
        });
    }
    let n = st.grains.len();
    let asm = assemble(n, &st.contacts, options.geometric_terms);
    let red = reduce::reduce(
        &asm,
        &st.degree,
        &st.frictional,
        &st.neighbours,
        options.null_tolerance,
    );
    if options.floppy == FloppyPolicy::Error && red.floppy_modes > 0 {
        return Err(floppy_error(
            &red,
            &st,
            "local zero modes present and FloppyPolicy::Error requested".into(),
        ));
    }
    let (a, kqe) = reduced_system(&asm, &red)?;
    let assembly_time = start.elapsed().as_secs_f64();
    let nr = red.n_reduced;
    let out = if nr == 0 {
        SolveOutput {
            x: Mat::zeros(0, 6),
            residual: 0.0,
            probe_residual: None,
            iterations: None,
            factor_nonzeros: None,
            ordering: None,
            mechanisms: false,
            symbolic: 0.0,
            factorization: 0.0,
            solve: 0.0,
        }
    } else {
        match options.solver {
            Solver::Direct { ordering } => {
                solve_direct(&a, &kqe, &red, &st, network, ordering, options)?
            }
            Solver::ConjugateGradient {
                tolerance,
                max_iterations,
            } => solve_cg(&a, &kqe, &red, tolerance, max_iterations)?,
        }
    };
    // Strain Schur complement S = K_εε − K_εq X.
    let mut s = asm.kee;
    for p in 0..6 {
        for q in 0..6 {
            let mut acc = 0.0;
            for i in 0..nr {
                acc += kqe[(i, p)] * out.x[(i, q)];
            }
            s[p][q] -= acc;
        }
    }
    let s = symmetrize6(&s);
    // Rigidity check.
    let (kee_vals, _) = sym_eigen(&m6_to_mat(&asm.kee));
    let kee_max = kee_vals.iter().cloned().fold(0.0, f64::max);
    let (s_vals, s_vecs) = sym_eigen(&m6_to_mat(&s));
    let ratio = if kee_max > 0.0 {
        s_vals[0] / kee_max
    } else {
        0.0
    };
    let rigid = ratio > 1e-8;
    if !rigid {
        return Err(ModuliError::NoRigidity {
            ratio,
            direction: std::array::from_fn(|a| s_vecs[(a, 0)]),
            grains: n,
            contacts: st.contacts.len(),
        });
    }
    let volume = network.volume();
    let mut c = Z6;
    for a in 0..6 {
        for b in 0..6 {
            c[a][b] = s[a][b] / volume;
        }
    }
    let compliance = inverse6(&c).ok_or(ModuliError::NoRigidity {
        ratio,
        direction: [0.0; 6],
        grains: n,
        contacts: st.contacts.len(),
    })?;
    let compliance = symmetrize6(&compliance);
    let relaxation = bounds::relaxation(&red, &st, &out.x);
    let affine = bounds::affine_of(&asm.kee, volume);
    let exact_bounds = bounds::exact(&st, volume, &compliance, affine.bulk);
    let non_affinity = bounds::non_affinity(&relaxation, network);
    let moduli = Moduli {
        stiffness: c,
        compliance,
        bulk: bulk_from_compliance(&compliance),
        shear: shear_average(&c),
        shear_compliance: bounds::shear_from_compliance(&compliance),
        affine,
        exact_bounds,
        non_affinity,
        backbone: st.backbone.clone(),
        anisotropy: Anisotropy::of(&c),
        residual: out.residual,
        probe_residual: out.probe_residual,
        rattlers: st.rattlers,
        floppy_modes: red.floppy_modes,
        floppy_grains: red.floppy_grains.iter().map(|&g| st.grains[g]).collect(),
        iterations: out.iterations,
        pinned_grain: red.pinned.map(|g| st.grains[g]),
        nonlocal_mechanisms: out.mechanisms,
        dof: nr + 6,
        grains: n,
        contacts: st.contacts.iter().filter(|c| c.carrying).count(),
        weak_contacts: st.contacts.iter().filter(|c| !c.carrying).count(),
        volume,
        ordering: out.ordering,
        factor_nonzeros: out.factor_nonzeros,
        wall_seconds: start.elapsed().as_secs_f64(),
        timings: Timings {
            assembly: assembly_time,
            symbolic: out.symbolic,
            factorization: out.factorization,
            solve: out.solve,
        },
    };
    Ok((moduli, relaxation))
}

/// Affine (Voigt-type) moduli of the structure [`compute`] solves (same [`backbone`], contact
/// stiffnesses and [`ModuliOptions::geometric_terms`] setting): `C_aff = K_εε / V`, the strain
/// block of the very stiffness matrix, i.e. the energy of the affine displacement field
/// `−ε·r_i` with no grain rotation. That field is kinematically admissible, so relaxation can
/// only lower the energy: `C_aff − C` is positive semi-definite and `bulk`, `shear` and
/// `bulk_strain_controlled` bound [`compute`]'s values from above exactly. [`Moduli::affine`]
/// holds the same numbers, taken from the solved matrix itself.
pub fn affine_moduli(network: &Network, options: &ModuliOptions) -> AffineModuli {
    let st = structure(network, options);
    let asm = assemble(st.grains.len(), &st.contacts, options.geometric_terms);
    bounds::affine_of(&asm.kee, network.volume())
}

/// The paper's Voigt and Reuss estimates (eq. 5–6) from the total coordination number `z`,
/// the packing fraction `Φ`, the pressure `P`, the plane modulus `Ẽ = E/(1 − ν²)`, the stiffness
/// ratio `α_T = K_T/K_N` and the reduced moments `Z(1/3)` and `Z̃(5/3)`.
pub fn paper_bounds(
    coordination_z: f64,
    packing_fraction: f64,
    pressure: f64,
    plane_modulus: f64,
    stiffness_ratio: f64,
    z_one_third: f64,
    z_tilde_five_thirds: f64,
) -> Bounds {
    let pre = 0.5
        * (coordination_z * packing_fraction * plane_modulus / (3.0 * std::f64::consts::PI))
            .powf(2.0 / 3.0)
        * pressure.cbrt();
    let bulk_voigt = pre * z_one_third;
    Bounds {
        bulk_voigt,
        shear_voigt: (6.0 + 9.0 * stiffness_ratio) / 10.0 * bulk_voigt,
        bulk_reuss: pre / z_tilde_five_thirds,
    }
}

/// The structural quantities that enter [`paper_bounds`], measured on a network.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct NetworkStatistics {
    /// Grains of the network.
    pub grains: usize,
    /// Rattlers removed.
    pub rattlers: usize,
    /// Force-carrying contacts of the structure `N_c*`.
    pub contacts: usize,
    /// Rattler fraction `f0`.
    pub rattler_fraction: f64,
    /// `z* = 2 N_c*/N*` on the structure.
    pub coordination_structure: f64,
    /// Total coordination `z = z*(1 − f0) = 2 N_c*/N`.
    pub coordination: f64,
    /// Solid fraction `Σ (4/3)πR³ / V`.
    pub packing_fraction: f64,
    /// Pressure `tr σ / 3` from [`Network::contact_stress`] (Pa).
    pub pressure: f64,
    /// `⟨F_N⟩` over the structure contacts (N).
    pub mean_normal_force: f64,
    /// `Z(1/3)`.
    pub z_one_third: f64,
    /// `Z(2)`.
    pub z_two: f64,
    /// `Z(5/3)`.
    pub z_five_thirds: f64,
    /// `Z̃(5/3) = ⟨F_N^{5/3}(1 + r_TN²/α_T)⟩/⟨F_N⟩^{5/3}` with `α_T = K_T/K_N` per contact.
    pub z_tilde_five_thirds: f64,
    /// Mean `K_T/K_N` over the structure contacts.
    pub stiffness_ratio: f64,
}

impl NetworkStatistics {
    /// [`paper_bounds`] with these statistics and the beads' plane modulus `Ẽ`.
    pub fn paper_bounds(&self, plane_modulus: f64) -> Bounds {
        paper_bounds(
            self.coordination,
            self.packing_fraction,
            self.pressure,
            plane_modulus,
            self.stiffness_ratio,
            self.z_one_third,
            self.z_tilde_five_thirds,
        )
    }
}

/// Measure the [`NetworkStatistics`] of a network with the contact selection and rattler rule
/// of `options`, so that `statistics(net, o).paper_bounds(Ẽ)` brackets `compute(net, o)`.
pub fn statistics(network: &Network, options: &ModuliOptions) -> NetworkStatistics {
    let mut st = structure(network, options);
    // the statistics describe the force-carrying contacts (those of the record's z), also when
    // weak contacts are kept as springs in the matrix
    st.contacts.retain(|c| c.carrying);
    let n = network.positions.len();
    let nc = st.contacts.len();
    let nf = nc.max(1) as f64;
    let mean = st.contacts.iter().map(|c| c.fn_).sum::<f64>() / nf;
    let moment = |alpha: f64| {
        st.contacts.iter().map(|c| c.fn_.powf(alpha)).sum::<f64>() / nf / mean.powf(alpha)
    };
    let tilde = st
        .contacts
        .iter()
        .map(|c| {
            let w = if c.kt > 0.0 && c.kn > 0.0 {
                let r = c.ft.length() / c.fn_;
                1.0 + r * r / (c.kt / c.kn)
            } else {
                1.0
            };
            c.fn_.powf(5.0 / 3.0) * w
        })
        .sum::<f64>()
        / nf
        / mean.powf(5.0 / 3.0);
    let ratio = st
        .contacts
        .iter()
        .map(|c| if c.kn > 0.0 { c.kt / c.kn } else { 0.0 })
        .sum::<f64>()
        / nf;
    let s = network.contact_stress();
    let solid: f64 = network
        .radii
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
        .sum();
    let m = st.grains.len();
    NetworkStatistics {
        grains: n,
        rattlers: st.rattlers,
        contacts: nc,
        rattler_fraction: st.rattlers as f64 / n.max(1) as f64,
        coordination_structure: 2.0 * nc as f64 / m.max(1) as f64,
        coordination: 2.0 * nc as f64 / n.max(1) as f64,
        packing_fraction: solid / network.volume(),
        pressure: (s[0] + s[1] + s[2]) / 3.0,
        mean_normal_force: mean,
        z_one_third: moment(1.0 / 3.0),
        z_two: moment(2.0),
        z_five_thirds: moment(5.0 / 3.0),
        z_tilde_five_thirds: tilde,
        stiffness_ratio: ratio,
    }
}
