//! The input: a contact network ([`Network`], [`NetworkContact`]), its validation and its
//! geometry (volume, branch vectors, stress).

use super::*;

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
