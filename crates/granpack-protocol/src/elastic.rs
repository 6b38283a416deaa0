//! Elastic moduli of an equilibrium state: the bridge from the MD state to `granpack-moduli`.

use crate::RattlerRule;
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
    /// Affine (no relaxation) bulk modulus from the contact list: the exact upper bound
    /// B ≤ B_aff, from the strain block of the matrix solved (same backbone and stiffnesses;
    /// `granpack_moduli::bounds`).
    pub affine_bulk_pa: f64,
    /// Affine shear modulus from the contact list (exact upper bound of `shear_pa`).
    pub affine_shear_pa: f64,
    /// Exact lower bound B_R = V P²/Σ_c (F_N²/K_N + |F_T|²/K_T) on the solver's backbone
    /// (scaled-force trial field, minimum complementary energy; `granpack_moduli::bounds`).
    #[serde(default)]
    pub bulk_reuss_exact_pa: f64,
    /// B_σ = P²/(σ_c·S·σ_c), the modulus along the stress the backbone actually carries:
    /// B_σ ≥ `bulk_reuss_exact_pa` rigorously, and B_σ = B when that stress is isotropic.
    #[serde(default)]
    pub bulk_stress_direction_pa: f64,
    /// |σ_c − P·1|/|P·1| of the backbone contact stress σ_c (what separates B_σ from B: the
    /// residual shear stress, which the orthorhombic cell does not control).
    #[serde(default)]
    pub backbone_stress_anisotropy: f64,
    /// Largest net force of the scaled-force trial field on a grain, over ⟨F_N⟩ (its
    /// departure from static admissibility: the MD's equilibrium residual).
    #[serde(default)]
    pub reuss_force_imbalance: f64,
    /// Shear modulus from the compliance S = C⁻¹ (Reuss-type average, engineering shear):
    /// 15/[4(S11+S22+S33) − 4(S12+S13+S23) + 3(S44+S55+S66)] ≤ `shear_pa`.
    #[serde(default)]
    pub shear_compliance_pa: f64,
    /// P-wave speed V_P = √((B + 4G/3)/ρ*), ρ* = ρΦ, with B = `bulk_pa`, G = `shear_pa` (m/s).
    #[serde(default)]
    pub p_wave_speed_m_s: f64,
    /// S-wave speed V_S = √(G/ρ*) (m/s).
    #[serde(default)]
    pub s_wave_speed_m_s: f64,
    /// Non-affinity ⟨|ũ − ⟨ũ⟩|²⟩/(ε² a²) of the relaxed fluctuation field for a unit isotropic
    /// strain (`granpack_moduli::bounds`; 0 for an FCC crystal).
    #[serde(default)]
    pub non_affinity_isotropic: f64,
    /// The same for a unit simple shear (engineering γ = 1), averaged over the three planes.
    #[serde(default)]
    pub non_affinity_shear: f64,
    /// Force-carrying contacts of the moduli solver's backbone (equals the record's N_c*).
    #[serde(default)]
    pub backbone_contacts: usize,
    /// Grains the moduli solver removed as rattlers, ascending (the record's rattler set).
    #[serde(default)]
    pub rattler_grains: Vec<usize>,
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

/// Options matching a state's measurements: the same force threshold and rattler rule (a
/// [`RattlerRule`], or a `bool`: `true` is frictional).
pub fn options_for(sim: &Simulation, rule: impl Into<RattlerRule>) -> ModuliOptions {
    let a = sim.mean_diameter();
    ModuliOptions {
        min_contacts: rule.into().min_contacts(),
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

/// Moduli of a state with the given solver options, plus the exact bounds, the paper's
/// estimates (computed from the state's measurements `m`), the wave speeds and the
/// non-affinity. `options` should come from [`options_for`] with the rattler rule `m` was
/// measured with, so that the solver's backbone is the record's ([`crate::measure::backbone`]).
/// Wave speeds use the effective density ρ* = ρΦ with Φ = `m.packing_fraction` and
/// ρ the beads' density.
pub fn moduli(
    sim: &Simulation,
    m: &Measurements,
    options: &ModuliOptions,
) -> Result<ModuliRecord, ModuliError> {
    let net = network(sim);
    let r = granpack_moduli::compute(&net, options)?;
    let mat = sim.params().material;
    let density = mat.density * m.packing_fraction;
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
        affine_bulk_pa: r.affine.bulk,
        affine_shear_pa: r.affine.shear,
        bulk_reuss_exact_pa: r.exact_bounds.bulk_reuss,
        bulk_stress_direction_pa: r.exact_bounds.bulk_stress_direction,
        backbone_stress_anisotropy: r.exact_bounds.stress_anisotropy,
        reuss_force_imbalance: r.exact_bounds.force_imbalance,
        shear_compliance_pa: r.shear_compliance,
        p_wave_speed_m_s: ((r.bulk + 4.0 * r.shear / 3.0) / density).sqrt(),
        s_wave_speed_m_s: (r.shear / density).sqrt(),
        non_affinity_isotropic: r.non_affinity.isotropic,
        non_affinity_shear: r.non_affinity.shear,
        backbone_contacts: r.contacts,
        rattler_grains: r.backbone.rattler_indices(),
        bulk_voigt_pa: b.bulk_voigt,
        shear_voigt_pa: b.shear_voigt,
        bulk_reuss_pa: b.bulk_reuss,
        floppy_modes: r.floppy_modes,
        rattlers: r.rattlers,
        dof: r.dof,
        wall_seconds: r.wall_seconds,
    })
}
