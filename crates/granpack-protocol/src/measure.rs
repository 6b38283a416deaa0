//! Measurements on an equilibrium state (SPEC §6).

use crate::RattlerRule;
use crate::elastic::{network, options_for};
use granpack_md::Simulation;
use granpack_moduli::Backbone;
use serde::{Deserialize, Serialize};

/// Number of bins of the friction-mobilization histogram of r_TN/μ over [0, 1].
pub const MOBILIZATION_BINS: usize = 20;

/// Geometric and force measurements of one state (SPEC §6). Forces in N, pressures in Pa.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Measurements {
    /// Mean pressure tr σ/3 (Pa), measured.
    pub measured_pressure_pa: f64,
    /// Packing fraction Φ.
    pub packing_fraction: f64,
    /// Total coordination z = 2 N_c*/N = z*(1 − f0).
    pub coordination: f64,
    /// Backbone coordination z* = 2 N_c*/N* on the force-carrying structure.
    pub backbone_coordination: f64,
    /// Rattler fraction f0 (fraction of grains, not percent).
    pub rattler_fraction: f64,
    /// Minimum contacts per grain in the rattler rule used (2 frictional, 4 frictionless).
    pub rattler_min_contacts: usize,
    /// Force-carrying contacts N_c*.
    pub force_contacts: usize,
    /// Mean normal force ⟨F_N⟩ over force-carrying contacts (N).
    pub mean_normal_force_n: f64,
    /// π a² P/(z Φ) (N): must equal ⟨F_N⟩ (paper eq. 4) up to the spread of branch lengths.
    pub mean_normal_force_identity_n: f64,
    /// Z(1/3) = ⟨F^{1/3}⟩/⟨F⟩^{1/3}.
    pub force_moment_z1_3: f64,
    /// Z(2) = ⟨F²⟩/⟨F⟩².
    pub force_moment_z2: f64,
    /// Z(5/3).
    pub force_moment_z5_3: f64,
    /// Z̃(5/3) with (1 + r_TN²/α_T) weights (paper eq. 8).
    pub force_moment_z5_3_tilde: f64,
    /// Fraction of force-carrying contacts with r_TN/μ > 0.98 (0 when μ = 0).
    pub sliding_fraction: f64,
    /// Mean of r_TN/μ over force-carrying contacts (0 when μ = 0).
    pub mean_mobilization: f64,
    /// Histogram of r_TN/μ in [`MOBILIZATION_BINS`] bins over [0, 1] (fractions of contacts).
    pub mobilization_histogram: Vec<f64>,
    /// Stiffness number κ = (Ẽ/P)^{2/3} at the measured pressure.
    pub stiffness_number: f64,
    /// Largest deflection over diameter, max h/a.
    pub max_deflection: f64,
    /// Mean deflection over diameter ⟨h⟩/a.
    pub mean_deflection: f64,
    /// Measured stress diagonal (Pa).
    pub stress_diagonal_pa: [f64; 3],
}

/// The force-carrying structure of a state under a rattler rule ([`RattlerRule`], or a `bool`:
/// `true` is frictional, 2 contacts, else 4): contacts with F_N above the simulation's force tolerance × a² P, then recursive
/// rattler removal. This is `granpack_moduli::backbone` with [`options_for`]'s threshold and rule,
/// the very function the moduli solver uses, so a record and its moduli computed with the same
/// rule share one backbone. Contact indices refer to `sim.contacts()`.
pub fn backbone(sim: &Simulation, rule: impl Into<RattlerRule>) -> Backbone {
    granpack_moduli::backbone(&network(sim), &options_for(sim, rule))
}

/// Measure a state. `rule` selects the rattler rule ([`RattlerRule`], or a `bool`: `true` is
/// frictional, 2 contacts, else 4),
/// to be set from the friction its contacts were formed with; the force-carrying structure is
/// [`backbone`].
pub fn measure(sim: &Simulation, rule: impl Into<RattlerRule>) -> Measurements {
    let rule = rule.into();
    let a = sim.mean_diameter();
    let min_contacts = options_for(sim, rule).min_contacts;
    let contacts = sim.contacts();
    let n = sim.grains().len();
    let structure = backbone(sim, rule);
    let backbone: Vec<_> = structure.contacts.iter().map(|&k| &contacts[k]).collect();
    let n_rattlers = structure.rattler.iter().filter(|&&r| r).count();
    let n_star = n - n_rattlers;
    let nc = backbone.len();
    let z_star = if n_star > 0 {
        2.0 * nc as f64 / n_star as f64
    } else {
        0.0
    };
    let f0 = n_rattlers as f64 / n as f64;
    let z = z_star * (1.0 - f0);
    let s = sim.stress();
    let pressure = (s.x_axis.x + s.y_axis.y + s.z_axis.z) / 3.0;
    let phi = sim.packing_fraction();
    let material = sim.params().material;
    let alpha_t = material.stiffness_ratio();
    let mu = material.friction;
    let count = nc.max(1) as f64;
    let mean_f = backbone.iter().map(|c| c.normal_force).sum::<f64>() / count;
    let moment = |alpha: f64| {
        backbone
            .iter()
            .map(|c| c.normal_force.powf(alpha))
            .sum::<f64>()
            / count
            / mean_f.powf(alpha)
    };
    let tilde = backbone
        .iter()
        .map(|c| {
            let r = c.tangential_force.length() / c.normal_force;
            c.normal_force.powf(5.0 / 3.0) * (1.0 + r * r / alpha_t)
        })
        .sum::<f64>()
        / count
        / mean_f.powf(5.0 / 3.0);
    let mut hist = vec![0.0; MOBILIZATION_BINS];
    let (mut sliding, mut mob_sum) = (0usize, 0.0);
    if mu > 0.0 {
        for c in &backbone {
            let m = (c.tangential_force.length()
                / (mu * c.elastic_normal_force.max(f64::MIN_POSITIVE)))
            .min(1.0);
            mob_sum += m;
            if m > 0.98 {
                sliding += 1;
            }
            let b = ((m * MOBILIZATION_BINS as f64) as usize).min(MOBILIZATION_BINS - 1);
            hist[b] += 1.0 / count;
        }
    }
    let max_h = contacts.iter().map(|c| c.deflection).fold(0.0, f64::max) / a;
    let mean_h = backbone.iter().map(|c| c.deflection).sum::<f64>() / count / a;
    Measurements {
        measured_pressure_pa: pressure,
        packing_fraction: phi,
        coordination: z,
        backbone_coordination: z_star,
        rattler_fraction: f0,
        rattler_min_contacts: min_contacts,
        force_contacts: nc,
        mean_normal_force_n: mean_f,
        mean_normal_force_identity_n: std::f64::consts::PI * a * a * pressure / (z * phi),
        force_moment_z1_3: moment(1.0 / 3.0),
        force_moment_z2: moment(2.0),
        force_moment_z5_3: moment(5.0 / 3.0),
        force_moment_z5_3_tilde: tilde,
        sliding_fraction: sliding as f64 / count,
        mean_mobilization: mob_sum / count,
        mobilization_histogram: hist,
        stiffness_number: granpack_core::stiffness_number(material.plane_modulus(), pressure),
        max_deflection: max_h,
        mean_deflection: mean_h,
        stress_diagonal_pa: [s.x_axis.x, s.y_axis.y, s.z_axis.z],
    }
}
