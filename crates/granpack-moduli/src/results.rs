//! The outputs of a computation ([`Moduli`], [`AffineModuli`], [`Bounds`], [`Anisotropy`],
//! [`Timings`]) and its errors ([`ModuliError`]).

use super::*;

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
    pub(crate) fn of(c: &M6) -> Self {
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
