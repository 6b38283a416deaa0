//! The event-driven hard-sphere gas of `granpack hard-spheres` and Python's `hard_spheres`:
//! N equal grains (the paper's 1 mm glass beads) grown to Φ by Lubachevsky–Stillinger growth,
//! then K collisions per grain. One home for the set-up, so both front ends run the same gas.

use granpack_core::{Material, Rng};
use granpack_ed::{EdError, GasState};

/// Diameter of the grains (m): the paper's 1 mm glass beads.
pub const HARD_SPHERE_DIAMETER: f64 = 1e-3;

/// Fewest grains at packing fraction `phi` for which the periodic cell exceeds two diameters
/// (`N (π/6) / Φ > 8`, the condition of the event-driven neighbour shells).
pub fn hard_spheres_min_grains(phi: f64) -> usize {
    (8.0 * phi * 6.0 / std::f64::consts::PI).floor() as usize + 1
}

/// Grow `grains` equal hard spheres of diameter [`HARD_SPHERE_DIAMETER`] (density of the
/// default [`Material`]) to `phi` from the stream of `seed`, then run `collisions_per_grain`
/// collisions per grain; returns the grown gas and the mixed run. The inputs are validated by the caller (each front end names its own
/// fields); the event-driven engine refuses what it cannot run with an [`EdError`].
pub fn hard_spheres(
    grains: usize,
    phi: f64,
    collisions_per_grain: f64,
    seed: u64,
) -> Result<(GasState, GasState), EdError> {
    let d = HARD_SPHERE_DIAMETER;
    let mass = Material::default().density * std::f64::consts::PI / 6.0 * d.powi(3);
    let radii = vec![0.5 * d; grains];
    let masses = vec![mass; grains];
    let mut rng = Rng::new(seed);
    let gas = granpack_ed::grow_gas(&radii, &masses, phi, &mut rng)?;
    let run = granpack_ed::mix(
        &gas.cell,
        &gas.positions,
        &radii,
        &masses,
        &gas.velocities,
        collisions_per_grain,
    )?;
    Ok((gas, run))
}
