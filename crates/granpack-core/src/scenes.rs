//! Small reference scenes for tests, benchmarks and stability maps.

use crate::{Cell, Grains, Material, Rng};
use glam::DVec3;

/// A simple cubic lattice of `k³` equal grains of `diameter` (m) in a cubic periodic cell,
/// compressed so that neighbours overlap by `overlap` (m), each centre jittered uniformly by
/// ±0.1·`overlap` per axis, with Gaussian velocities of scale `speed` (m/s) per component.
/// Deterministic for a `seed`.
///
/// ```
/// use granpack_core::{Material, scenes::overlapping_lattice};
/// let (cell, g) = overlapping_lattice(3, 1e-3, 1e-6, &Material::default(), 1, 0.0);
/// assert_eq!(g.len(), 27);
/// assert!((cell.lengths.x - 3.0 * (1e-3 - 1e-6)).abs() < 1e-15);
/// ```
pub fn overlapping_lattice(
    k: usize,
    diameter: f64,
    overlap: f64,
    material: &Material,
    seed: u64,
    speed: f64,
) -> (Cell, Grains) {
    let spacing = diameter - overlap;
    let cell = Cell::cubic(spacing * k as f64);
    let mut rng = Rng::new(seed);
    let mut pos = Vec::with_capacity(k * k * k);
    for x in 0..k {
        for y in 0..k {
            for z in 0..k {
                let jitter = DVec3::new(
                    rng.uniform() - 0.5,
                    rng.uniform() - 0.5,
                    rng.uniform() - 0.5,
                ) * (0.2 * overlap);
                pos.push(
                    DVec3::new(x as f64, y as f64, z as f64) * spacing
                        + DVec3::splat(0.5 * spacing)
                        + jitter,
                );
            }
        }
    }
    let n = pos.len();
    let mut g = Grains::at_rest(pos, vec![0.5 * diameter; n], material);
    for v in g.velocities.iter_mut() {
        *v = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * speed;
    }
    (cell, g)
}
