//! Elastic moduli of an equilibrium state: the bridge from the MD state to `granpack-moduli`.

use crate::measure::Measurements;
use granpack_md::Simulation;
use granpack_moduli::{ModuliError, ModuliOptions, Network, NetworkContact};
use serde::{Deserialize, Serialize};

/// Moduli of one state, with the affine estimate and the paper's bounds (all in Pa).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModuliRecord {
    /// Bulk modulus B = ΔP/Δε_v under isotropic stress increments (stiffness matrix).
    pub bulk_pa: f64,
    /// Shear modulus G, isotropic average of C.
    pub shear_pa: f64,
    /// Full 6×6 stiffness tensor C (Voigt, engineering shear).
    pub stiffness_pa: [[f64; 6]; 6],
    /// Relative spread (max − min)/mean of C11, C22, C33.
    pub anisotropy_normal: f64,
    /// Relative spread of C44, C55, C66.
    pub anisotropy_shear: f64,
    /// Largest relative residual of the solves.
    pub residual: f64,
    /// Affine (no relaxation) bulk modulus from the contact list.
    pub affine_bulk_pa: f64,
    /// Affine shear modulus from the contact list.
    pub affine_shear_pa: f64,
    /// Paper eq. 5: B_Voigt.
    pub bulk_voigt_pa: f64,
    /// Paper: G_Voigt = (6 + 9α_T)/10 B_Voigt.
    pub shear_voigt_pa: f64,
    /// Paper eq. 6: B_Reuss.
    pub bulk_reuss_pa: f64,
    /// Exact zero modes removed (floppy grains).
    pub floppy_modes: usize,
    /// Rattlers removed by the moduli solver.
    pub rattlers: usize,
    /// Unknowns solved for.
    pub dof: usize,
    /// Wall time of the solve (s).
    pub wall_seconds: f64,
}

/// The contact network of a state, as `granpack-moduli` takes it, with the lever arms of the
/// MD law: `ℓ = R − h/2` for each grain (`granpack_contact::lever_arms`), the arms of its
/// contact-point velocity and torques, so that the stiffness matrix is the tangent of the law
/// the state was made with. (A state run with `LeverArm::Lammps` has the radii in the velocity
/// and `R − h/2` in the torques, a tangent that is not symmetric; its network gets the
/// consistent arms too, an `O(h/R)` difference.)
pub fn network(sim: &Simulation) -> Network {
    let g = sim.grains();
    let contacts = sim
        .contacts()
        .into_iter()
        .map(|c| {
            // granpack_contact::lever_arms, with the law's own h
            let half = 0.5 * c.deflection;
            let (arm_i, arm_j) = (g.radii[c.i] - half, g.radii[c.j] - half);
            NetworkContact {
                i: c.i,
                j: c.j,
                shift: c.shift,
                normal: c.normal,
                normal_stiffness: c.normal_stiffness,
                tangential_stiffness: if sim.params().material.friction > 0.0 {
                    c.tangential_stiffness
                } else {
                    0.0
                },
                normal_force: c.normal_force,
                tangential_force: c.tangential_force,
                arm_i: Some(arm_i),
                arm_j: Some(arm_j),
            }
        })
        .collect();
    Network {
        cell_lengths: sim.cell().lengths,
        positions: g.positions.clone(),
        radii: g.radii.clone(),
        contacts,
    }
}

/// Options matching a state's measurements: the same force threshold and rattler rule.
pub fn options_for(sim: &Simulation, frictional_rule: bool) -> ModuliOptions {
    let a = sim.mean_diameter();
    ModuliOptions {
        min_contacts: if frictional_rule { 2 } else { 4 },
        force_threshold: sim.params().tolerances.force * a * a * sim.target().pressure_scale,
        ..ModuliOptions::default()
    }
}

fn spread(v: [f64; 3]) -> f64 {
    let mean = (v[0] + v[1] + v[2]) / 3.0;
    let (lo, hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
            (l.min(x), h.max(x))
        });
    (hi - lo) / mean
}

/// Moduli of a state with the given solver options, plus the affine and paper estimates
/// computed from the state's measurements `m`.
pub fn moduli(
    sim: &Simulation,
    m: &Measurements,
    options: &ModuliOptions,
) -> Result<ModuliRecord, ModuliError> {
    let net = network(sim);
    let r = granpack_moduli::compute(&net, options)?;
    let affine = granpack_moduli::affine_moduli(&net, options);
    let mat = sim.params().material;
    let b = granpack_moduli::paper_bounds(
        m.coordination,
        m.packing_fraction,
        m.measured_pressure_pa,
        mat.plane_modulus(),
        mat.stiffness_ratio(),
        m.force_moment_z1_3,
        m.force_moment_z5_3_tilde,
    );
    let c = r.stiffness;
    Ok(ModuliRecord {
        bulk_pa: r.bulk,
        shear_pa: r.shear,
        stiffness_pa: c,
        anisotropy_normal: spread([c[0][0], c[1][1], c[2][2]]),
        anisotropy_shear: spread([c[3][3], c[4][4], c[5][5]]),
        residual: r.residual,
        affine_bulk_pa: affine.bulk,
        affine_shear_pa: affine.shear,
        bulk_voigt_pa: b.bulk_voigt,
        shear_voigt_pa: b.shear_voigt,
        bulk_reuss_pa: b.bulk_reuss,
        floppy_modes: r.floppy_modes,
        rattlers: r.rattlers,
        dof: r.dof,
        wall_seconds: r.wall_seconds,
    })
}
