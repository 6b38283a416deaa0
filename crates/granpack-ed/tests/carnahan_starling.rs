//! The collision-virial pressure of the equilibrium hard-sphere fluid against the
//! Carnahan–Starling equation of state (reference README), within 1 % at Φ = 0.20–0.45.
//!
//! N = 2000 grains, 20 collisions per grain discarded after growth and thermalization, then
//! 10 blocks of 100 collisions per grain (10⁶ collisions per density). The standard error of
//! the mean from the block spread is printed beside the deviation; CS itself lies a few tenths
//! of a per cent below the exact virial series at these densities, so a deviation of that size
//! is the physics, not a bias of the collider (measured values: docs/collider.md).

use granpack_core::Rng;
use granpack_ed::*;

#[test]
fn reduced_pressure_matches_carnahan_starling() {
    let n = 2000;
    let radii = vec![0.5e-3; n];
    let masses = vec![1.3e-6; n];
    for (k, phi) in [0.20, 0.30, 0.40, 0.45].into_iter().enumerate() {
        let gas = grow_gas(&radii, &masses, phi, &mut Rng::stream(2024, k as u64)).unwrap();
        let mut c = Collider::new(
            &gas.cell,
            &gas.positions,
            &radii,
            &masses,
            &gas.velocities,
            &ColliderParams::default(),
        )
        .unwrap();
        let per_grain = |x: f64| (x * n as f64 / 2.0) as u64;
        c.run(per_grain(20.0), f64::INFINITY, u64::MAX);
        let kt = 2.0 / 3.0 * c.kinetic_energy() / n as f64;
        let (t0, v0) = (c.time(), c.virial());
        let mut blocks = Vec::new();
        for b in 1..=10 {
            let (tb, vb) = (c.time(), c.virial());
            c.run(per_grain(20.0 + 100.0 * b as f64), f64::INFINITY, u64::MAX);
            blocks.push(1.0 + (c.virial() - vb) / (3.0 * n as f64 * kt * (c.time() - tb)));
        }
        let z = 1.0 + (c.virial() - v0) / (3.0 * n as f64 * kt * (c.time() - t0));
        let mean = blocks.iter().sum::<f64>() / blocks.len() as f64;
        let var =
            blocks.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (blocks.len() - 1) as f64;
        let stderr = (var / blocks.len() as f64).sqrt() / z;
        let zcs = carnahan_starling(phi);
        let err = z / zcs - 1.0;
        println!(
            "Φ = {phi}: Z = {z:.4}, Z_CS = {zcs:.4}, error {:+.3} %, standard error {:.3} %",
            100.0 * err,
            100.0 * stderr
        );
        assert!(
            err.abs() < 0.01,
            "Φ = {phi}: Z = {z} vs CS {zcs} ({:+.2} %)",
            100.0 * err
        );
        // Energy is conserved through all of it.
        assert!((2.0 / 3.0 * c.kinetic_energy() / n as f64 / kt - 1.0).abs() < 1e-11);
    }
}
