//! Grain state as flat arrays.

use crate::{Cell, Material};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// State of N spherical grains, structure of arrays (index = grain id).
///
/// Positions are wrapped into the primary cell; `velocities` are the *fluctuating* velocities
/// (the affine part due to the cell deformation is carried by the cell, SPEC §3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Grains {
    /// Centre positions (m), each component in `[0, L_α)`.
    pub positions: Vec<DVec3>,
    /// Fluctuating translational velocities (m/s).
    pub velocities: Vec<DVec3>,
    /// Angular velocities (rad/s).
    pub spins: Vec<DVec3>,
    /// Radii R_i (m).
    pub radii: Vec<f64>,
    /// Masses m_i (kg).
    pub masses: Vec<f64>,
    /// Moments of inertia I_i = (2/5) m_i R_i² (kg m²).
    pub inertia: Vec<f64>,
}

impl Grains {
    /// Grains at rest at `positions` with `radii`, masses from the `material` density.
    pub fn at_rest(positions: Vec<DVec3>, radii: Vec<f64>, material: &Material) -> Self {
        let n = positions.len();
        assert_eq!(
            n,
            radii.len(),
            "positions and radii must have the same length"
        );
        let masses: Vec<f64> = radii
            .iter()
            .map(|r| material.density * 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
            .collect();
        let inertia = masses
            .iter()
            .zip(&radii)
            .map(|(m, r)| 0.4 * m * r * r)
            .collect();
        Self {
            positions,
            velocities: vec![DVec3::ZERO; n],
            spins: vec![DVec3::ZERO; n],
            radii,
            masses,
            inertia,
        }
    }

    /// Number of grains.
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// True if there are no grains.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Total solid volume Σ (4/3) π R_i³ (m³).
    pub fn solid_volume(&self) -> f64 {
        self.radii
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
            .sum()
    }

    /// Packing fraction Φ = solid volume / cell volume.
    pub fn packing_fraction(&self, cell: &Cell) -> f64 {
        self.solid_volume() / cell.volume()
    }

    /// Mean diameter ⟨2R⟩ (m).
    pub fn mean_diameter(&self) -> f64 {
        2.0 * self.radii.iter().sum::<f64>() / self.len().max(1) as f64
    }

    /// Mean mass ⟨m⟩ (kg).
    pub fn mean_mass(&self) -> f64 {
        self.masses.iter().sum::<f64>() / self.len().max(1) as f64
    }

    /// Translational + rotational kinetic energy of the fluctuating motion (J).
    pub fn kinetic_energy(&self) -> f64 {
        let mut e = 0.0;
        for i in 0..self.len() {
            e += 0.5 * self.masses[i] * self.velocities[i].length_squared()
                + 0.5 * self.inertia[i] * self.spins[i].length_squared();
        }
        e
    }

    /// Total momentum Σ m_i v_i (kg m/s).
    pub fn momentum(&self) -> DVec3 {
        self.velocities
            .iter()
            .zip(&self.masses)
            .map(|(v, m)| *v * *m)
            .sum()
    }

    /// Check that every array has length N and every number is finite; the error says what.
    pub fn check_consistent(&self) -> Result<(), String> {
        let n = self.len();
        if self.velocities.len() != n
            || self.spins.len() != n
            || self.radii.len() != n
            || self.masses.len() != n
            || self.inertia.len() != n
        {
            return Err("grain arrays have different lengths".into());
        }
        for i in 0..n {
            if !(self.positions[i].is_finite()
                && self.velocities[i].is_finite()
                && self.spins[i].is_finite())
            {
                return Err(format!(
                    "grain {i} has a non-finite position, velocity or spin"
                ));
            }
            if !(self.radii[i] > 0.0 && self.masses[i] > 0.0 && self.inertia[i] > 0.0) {
                return Err(format!(
                    "grain {i} has a non-positive radius, mass or inertia"
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn masses_and_fraction() {
        let g = Grains::at_rest(
            vec![DVec3::ZERO, DVec3::ONE],
            vec![0.5e-3, 0.5e-3],
            &Material::default(),
        );
        let m = 2500.0 * std::f64::consts::PI / 6.0 * 1e-9;
        assert!((g.masses[0] - m).abs() < 1e-20);
        let cell = Cell::cubic(1e-2);
        assert!(
            (g.packing_fraction(&cell) - 2.0 * std::f64::consts::PI / 6.0 * 1e-9 / 1e-6).abs()
                < 1e-15
        );
        assert!(g.check_consistent().is_ok());
    }
}
