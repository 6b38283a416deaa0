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
mod estimates;
mod network;
pub mod networks;
mod options;
mod ordering;
mod reduce;
mod results;
mod solve;
mod structure;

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

pub use estimates::{NetworkStatistics, affine_moduli, paper_bounds, statistics};
pub use network::{Network, NetworkContact};
pub use options::{FloppyPolicy, ModuliOptions, Ordering, SlidingContacts, Solver, WeakContacts};
pub use results::{AffineModuli, Anisotropy, Bounds, Moduli, ModuliError, Timings};
use solve::*;
pub use structure::backbone;
use structure::*;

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
