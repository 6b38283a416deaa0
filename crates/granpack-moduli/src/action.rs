//! The stiffness matrix applied to a given motion: what the assembled matrix predicts for the
//! change of every grain's net contact force and torque and of the contact stress. This is the
//! matrix [`crate::compute`] solves, before any reduction, so comparing it with the change
//! that the MD law computes for the same small motion checks the matrix itself (the arms, the
//! maps, the strain columns, the geometric terms); `tests/lever_arms.rs` does this through the
//! MD driver.

use crate::assembly::assemble;
use crate::{ModuliError, ModuliOptions, Network, structure};
use glam::DVec3;

/// The increments that the stiffness matrix predicts for a small motion (first order).
#[derive(Debug, Clone, PartialEq)]
pub struct StiffnessAction {
    /// Change of the net contact force on each grain of the network (N); zero for the grains
    /// outside the force-carrying structure (rattlers).
    pub forces: Vec<DVec3>,
    /// Change of the net contact torque on each grain about its centre (N·m).
    pub torques: Vec<DVec3>,
    /// Change of `(1/V) Σ_c E(r_c)ᵀ f_c` (Pa, Voigt order 11, 22, 33, 23, 13, 12, compression
    /// positive): the contact stress with the branch vectors and the volume held at their
    /// initial values, i.e. `(1/V) Σ_c δf_c ⊗ r_c` symmetrized. (The full change of the stress
    /// also has `(1/V) Σ_c f_c ⊗ δr_c − σ δV/V`, which the matrix does not hold.)
    pub stress: [f64; 6],
}

/// Apply the stiffness matrix of `network` (structure, contact stiffnesses, lever arms and,
/// with [`ModuliOptions::geometric_terms`], the prestress terms, exactly as [`crate::compute`]
/// assembles them) to the motion made of grain displacements `displacements` (m), grain
/// rotations `rotations` (rad, small) and the homogeneous strain `strain` (Voigt, engineering
/// shear, compression positive: the affine displacement is `−ε·r`).
pub fn stiffness_action(
    network: &Network,
    options: &ModuliOptions,
    displacements: &[DVec3],
    rotations: &[DVec3],
    strain: [f64; 6],
) -> Result<StiffnessAction, ModuliError> {
    network.validate()?;
    let n = network.positions.len();
    if displacements.len() != n || rotations.len() != n {
        return Err(ModuliError::InvalidNetwork(format!(
            "{} displacements and {} rotations for {n} grains",
            displacements.len(),
            rotations.len()
        )));
    }
    let st = structure(network, options);
    let asm = assemble(st.grains.len(), &st.contacts, options.geometric_terms);
    // the unknowns per structure grain: u and w = R θ
    let x: Vec<[f64; 6]> = st
        .grains
        .iter()
        .map(|&g| {
            let (u, w) = (displacements[g], rotations[g] * network.radii[g]);
            [u.x, u.y, u.z, w.x, w.y, w.z]
        })
        .collect();
    let mul = |m: &[[f64; 6]; 6], v: &[f64; 6], y: &mut [f64; 6]| {
        for a in 0..6 {
            for b in 0..6 {
                y[a] += m[a][b] * v[b];
            }
        }
    };
    let mul_t = |m: &[[f64; 6]; 6], v: &[f64; 6], y: &mut [f64; 6]| {
        for a in 0..6 {
            for b in 0..6 {
                y[b] += m[a][b] * v[a];
            }
        }
    };
    let mut y = vec![[0.0; 6]; st.grains.len()];
    let mut y_strain = [0.0; 6];
    for (p, d) in asm.diag.iter().enumerate() {
        mul(d, &x[p], &mut y[p]);
        mul(&asm.coupling[p], &strain, &mut y[p]);
        mul_t(&asm.coupling[p], &x[p], &mut y_strain);
    }
    for (p, q, b) in &asm.offdiag {
        let (p, q) = (*p, *q);
        let mut yp = [0.0; 6];
        let mut yq = [0.0; 6];
        mul(b, &x[q], &mut yp);
        mul_t(b, &x[p], &mut yq);
        for a in 0..6 {
            y[p][a] += yp[a];
            y[q][a] += yq[a];
        }
    }
    mul(&asm.kee, &strain, &mut y_strain);
    // K x is the gradient of the energy: the generalized forces change by −K x (forces, and
    // torques = R × the w-rows); the strain rows are V δσ at frozen branches.
    let mut forces = vec![DVec3::ZERO; n];
    let mut torques = vec![DVec3::ZERO; n];
    for (p, &g) in st.grains.iter().enumerate() {
        forces[g] = -DVec3::new(y[p][0], y[p][1], y[p][2]);
        torques[g] = -network.radii[g] * DVec3::new(y[p][3], y[p][4], y[p][5]);
    }
    let v = network.volume();
    Ok(StiffnessAction {
        forces,
        torques,
        stress: y_strain.map(|s| s / v),
    })
}
