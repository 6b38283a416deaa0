//! Bead material.

use crate::{ParamError, check_positive, check_range};
use serde::{Deserialize, Serialize};

/// Elastic and frictional properties of the beads (one material for all grains).
///
/// `Default` is the paper's glass: E = 70 GPa, ν = 0.3, μ = 0.3, and ρ = 2500 kg/m³
/// (the paper is silent on ρ; only time scales depend on it). Normal damping ζ = 0.98 of critical.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Young modulus E (Pa).
    pub young_modulus: f64,
    /// Poisson ratio ν (dimensionless), in (−1, 0.5).
    pub poisson_ratio: f64,
    /// Density ρ (kg/m³).
    pub density: f64,
    /// Coulomb friction coefficient μ (dimensionless, ≥ 0).
    pub friction: f64,
    /// Viscous normal damping as a fraction ζ of the critical damping of a contact (0 ≤ ζ).
    pub damping_ratio: f64,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            young_modulus: 70e9,
            poisson_ratio: 0.3,
            density: 2500.0,
            friction: 0.3,
            damping_ratio: 0.98,
        }
    }
}

impl Material {
    /// Plane modulus Ẽ = E/(1−ν²) (Pa).
    pub fn plane_modulus(&self) -> f64 {
        self.young_modulus / (1.0 - self.poisson_ratio * self.poisson_ratio)
    }

    /// Effective contact modulus E* of two beads of this material: 1/E* = 2(1−ν²)/E, i.e. Ẽ/2 (Pa).
    pub fn effective_modulus(&self) -> f64 {
        0.5 * self.plane_modulus()
    }

    /// Tangential-to-normal stiffness ratio α_T = K_T/K_N = 2(1−ν)/(2−ν) (0.8235 for ν = 0.3).
    pub fn stiffness_ratio(&self) -> f64 {
        2.0 * (1.0 - self.poisson_ratio) / (2.0 - self.poisson_ratio)
    }

    /// Validate every field; the error names the first field out of range.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_positive("young_modulus", self.young_modulus)?;
        if !(self.poisson_ratio.is_finite()
            && self.poisson_ratio > -1.0
            && self.poisson_ratio < 0.5)
        {
            return Err(ParamError::new(
                "poisson_ratio",
                self.poisson_ratio,
                "(-1, 0.5)",
            ));
        }
        check_positive("density", self.density)?;
        check_range("friction", self.friction, 0.0, 1e3)?;
        check_range("damping_ratio", self.damping_ratio, 0.0, 1e3)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glass_defaults() {
        let m = Material::default();
        assert!((m.stiffness_ratio() - 14.0 / 17.0).abs() < 1e-15);
        assert!(m.validate().is_ok());
        let bad = Material {
            poisson_ratio: 0.5,
            ..m
        };
        assert_eq!(bad.validate().unwrap_err().field, "poisson_ratio");
        let bad = Material {
            young_modulus: -1.0,
            ..m
        };
        assert_eq!(bad.validate().unwrap_err().field, "young_modulus");
    }

    #[test]
    fn serde_round_trip_and_unknown_fields() {
        let m = Material::default();
        let s = serde_json::to_string(&m).unwrap();
        assert_eq!(serde_json::from_str::<Material>(&s).unwrap(), m);
        assert!(serde_json::from_str::<Material>(r#"{"young_modulus":1}"#).is_err());
    }
}
