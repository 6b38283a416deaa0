//! The options of a computation: solver, ordering, floppy-mode policy, weak and sliding contacts
//! ([`ModuliOptions`]).

use super::*;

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
    pub(crate) fn direction(&self, c: &NetworkContact) -> Option<DVec3> {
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
