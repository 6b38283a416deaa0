//! Scenes shared by the rebuild bench and the callgrind example: jittered FCC at Φ = 0.64
//! (radius 0.5 mm, skin 0.05 mm), nearest neighbours at ≈ 1.05 mm, i.e. right at the cutoff,
//! with grain indices shuffled so that index order is unrelated to space, as after assembly
//! from a gas.

#![allow(dead_code)] // each user takes what it needs

use glam::DVec3;
use granpack_core::{Cell, Rng};

/// Grain radius (m).
pub const RADIUS: f64 = 0.5e-3;
/// Verlet skin (m), 5 % of a diameter as in the MD driver.
pub const SKIN: f64 = 0.05e-3;
const PHI: f64 = 0.64;

/// `4 k³` grains on a jittered FCC lattice at packing fraction `PHI`, in random index order.
pub fn fcc(k: usize, seed: u64) -> (Cell, Vec<DVec3>, Vec<f64>) {
    let a = 2.0 * RADIUS;
    // Φ = 4 (π/6) a³ / A³ for the cubic lattice constant A
    let lattice = a * (4.0 * std::f64::consts::PI / 6.0 / PHI).cbrt();
    let cell = Cell::cubic(k as f64 * lattice);
    let basis = [
        DVec3::ZERO,
        DVec3::new(0.5, 0.5, 0.0),
        DVec3::new(0.5, 0.0, 0.5),
        DVec3::new(0.0, 0.5, 0.5),
    ];
    let mut rng = Rng::new(seed);
    let mut positions = Vec::with_capacity(4 * k * k * k);
    for x in 0..k {
        for y in 0..k {
            for z in 0..k {
                for b in &basis {
                    let jitter = 0.03
                        * a
                        * DVec3::new(
                            rng.uniform() - 0.5,
                            rng.uniform() - 0.5,
                            rng.uniform() - 0.5,
                        );
                    let r = (DVec3::new(x as f64, y as f64, z as f64) + *b) * lattice + jitter;
                    positions.push(cell.wrap(r));
                }
            }
        }
    }
    // Fisher–Yates shuffle
    for i in (1..positions.len()).rev() {
        let j = rng.below(i as u64 + 1) as usize;
        positions.swap(i, j);
    }
    let radii = vec![RADIUS; positions.len()];
    (cell, positions, radii)
}
