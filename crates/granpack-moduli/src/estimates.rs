//! What needs no solve: the affine moduli (upper bounds), the paper's Voigt and Reuss estimates
//! (eq. 5–6) and the network statistics that enter them.

use super::*;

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
