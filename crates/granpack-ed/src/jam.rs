//! A nearly jammed hard-sphere packing by Lubachevsky–Stillinger growth: the stand-in for the
//! dense states the collider meets in protocol C (the benchmark's C mixing state and the
//! trajectory example's `lsjam` mode share it).

use crate::{Collider, ColliderParams, EdError, Halt, grow_gas, reference_kt};
use granpack_core::Rng;

/// Parameters of [`jam`]; `Default` is the state the benchmark and the docs use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JamParams {
    /// Packing fraction of the gas the growth starts from (default: 0.45).
    pub start_phi: f64,
    /// Packing fraction the grains would fill at full size, never reached: it sets the radii's
    /// start scale `(start_phi / full_phi)^(1/3)` (default: 0.66).
    pub full_phi: f64,
    /// Growth rate of the radii, in units of the first grain's thermal speed `√(kT/m)` over its
    /// diameter in the starting gas (default: 0.03).
    pub growth_rate: f64,
    /// The growth stops once the reduced pressure `Z = PV/(NkT)` of a window of N collisions
    /// exceeds this (default: 10³).
    pub max_reduced_pressure: f64,
}

impl Default for JamParams {
    fn default() -> Self {
        Self {
            start_phi: 0.45,
            full_phi: 0.66,
            growth_rate: 0.03,
            max_reduced_pressure: 1e3,
        }
    }
}

/// Grow grains of final radii `radii / s0` (`s0 = (start_phi / full_phi)^(1/3)`; `radii` are
/// the radii of the starting gas, m) and masses `masses` (kg) from a gas at `start_phi` (seeded
/// by `rng`), window by window of N collisions, rescaling the velocities to the reference
/// temperature after each, until the window's reduced pressure exceeds
/// `max_reduced_pressure` (or the radii reach full size). Returns the collider, synchronized,
/// with its grains at the radii reached.
pub fn jam(
    radii: &[f64],
    masses: &[f64],
    params: &JamParams,
    rng: &mut Rng,
) -> Result<Collider, EdError> {
    let n = radii.len();
    let s0 = (params.start_phi / params.full_phi).cbrt();
    let full: Vec<f64> = radii.iter().map(|r| r / s0).collect();
    let g = grow_gas(radii, masses, params.start_phi, rng)?;
    let mut c = Collider::with_growth(
        &g.cell,
        &g.positions,
        &full,
        masses,
        &g.velocities,
        &ColliderParams::default(),
        s0,
        0.0,
    )?;
    let kt = reference_kt(radii, masses);
    let rate = params.growth_rate * (kt / masses[0]).sqrt() / (2.0 * radii[0]);
    c.set_growth(s0, rate);
    let target_ke = 1.5 * n as f64 * kt;
    loop {
        let (t0, v0, ke0) = (c.time(), c.virial(), c.kinetic_energy());
        let t_end = c.time() + (1.0 - c.scale()) / rate;
        let h = c.run(c.collisions() + n as u64, t_end, u64::MAX);
        let kt_win = (ke0 + c.kinetic_energy()) / (3.0 * n as f64);
        let z = 1.0 + (c.virial() - v0) / (3.0 * n as f64 * kt_win * (c.time() - t0));
        c.synchronize();
        c.scale_velocities((target_ke / c.kinetic_energy()).sqrt());
        if z > params.max_reduced_pressure || h == Halt::Time {
            return Ok(c);
        }
        let s = c.scale();
        c.set_growth(s, rate);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jam_reaches_a_dense_state_well_above_the_freezing_point() {
        let n = 200;
        let radii = vec![0.5e-3; n];
        let masses = vec![1.3e-6; n];
        let c = jam(&radii, &masses, &JamParams::default(), &mut Rng::new(2)).unwrap();
        let phi = c.packing_fraction();
        // Z > 10³ lies far up the glassy branch: above random loose packing, below the
        // full-size fraction that the growth never reaches.
        assert!(phi > 0.6 && phi < 0.66, "Φ = {phi}");
        assert!(c.scale() < 1.0);
    }
}
