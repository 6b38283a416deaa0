//! Exactness tests of the collider against conservation laws, brute-force geometry and kinetic
//! theory (none of the reference values comes from this code).

use glam::DVec3;
use granpack_core::{Cell, Rng};
use granpack_ed::*;

/// Largest pair overlap relative to the contact distance, by brute force over all O(N²) pairs
/// (minimum image). Negative: no pair touches.
fn brute_force_overlap(cell: &Cell, pos: &[DVec3], radii: &[f64]) -> f64 {
    let mut worst = f64::NEG_INFINITY;
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            let d = cell.branch(pos[j] - pos[i]).length();
            let sig = radii[i] + radii[j];
            worst = worst.max((sig - d) / sig);
        }
    }
    worst
}

fn mono(n: usize) -> (Vec<f64>, Vec<f64>) {
    (vec![0.5e-3; n], vec![1.3e-6; n])
}

#[test]
fn head_on_collision_of_unequal_masses_is_exact() {
    // 1D elastic collision: v1' = ((m1 − m2) v1 + 2 m2 v2)/(m1 + m2), etc.
    let cell = Cell::cubic(10.0);
    let pos = [DVec3::new(2.0, 5.0, 5.0), DVec3::new(6.0, 5.0, 5.0)];
    let (m1, m2) = (1.0, 3.0);
    let vel = [DVec3::new(1.0, 0.0, 0.0), DVec3::new(-0.5, 0.0, 0.0)];
    let mut c = Collider::new(
        &cell,
        &pos,
        &[0.5, 0.5],
        &[m1, m2],
        &vel,
        &ColliderParams::default(),
    )
    .unwrap();
    assert_eq!(c.run(1, f64::INFINITY, 1_000_000), Halt::Collisions);
    // Gap 3 closed at relative speed 1.5: t = 2.
    assert!((c.time() - 2.0).abs() < 1e-14, "{}", c.time());
    let v = c.velocities();
    let v1 = ((m1 - m2) * 1.0 + 2.0 * m2 * -0.5) / (m1 + m2);
    let v2 = ((m2 - m1) * -0.5 + 2.0 * m1 * 1.0) / (m1 + m2);
    assert!(
        (v[0].x - v1).abs() < 1e-15 && (v[1].x - v2).abs() < 1e-15,
        "{v:?}"
    );
    // Through the periodic boundary: the same pair placed across x = 0.
    let pos = [DVec3::new(9.5, 5.0, 5.0), DVec3::new(3.5, 5.0, 5.0)];
    let mut c = Collider::new(
        &cell,
        &pos,
        &[0.5, 0.5],
        &[m1, m2],
        &vel,
        &ColliderParams::default(),
    )
    .unwrap();
    c.run(1, f64::INFINITY, 1_000_000);
    assert!((c.time() - 2.0).abs() < 1e-14, "{}", c.time());
}

#[test]
fn overlapping_start_is_refused_naming_the_pair() {
    let cell = Cell::cubic(10.0);
    let pos = [
        DVec3::new(1.0, 1.0, 1.0),
        DVec3::new(5.0, 5.0, 5.0),
        DVec3::new(5.9, 5.0, 5.0),
    ];
    let err = mix(&cell, &pos, &[0.5; 3], &[1.0; 3], &[DVec3::X; 3], 1.0).unwrap_err();
    match err {
        EdError::Overlap { i, j, relative, .. } => {
            assert_eq!((i, j), (1, 2));
            assert!((relative - 0.1).abs() < 1e-12);
        }
        e => panic!("{e}"),
    }
    assert!(err.to_string().contains("grains 1 and 2 overlap"));
}

#[test]
fn motionless_state_is_an_error_not_a_hang() {
    let cell = Cell::cubic(10.0);
    let pos = [DVec3::new(1.0, 1.0, 1.0), DVec3::new(5.0, 5.0, 5.0)];
    // At rest, or moving together: no collision can ever happen.
    for v in [DVec3::ZERO, DVec3::new(1.0, 0.3, 0.1)] {
        let err = mix(&cell, &pos, &[0.5; 2], &[1.0; 2], &[v; 2], 5.0).unwrap_err();
        assert!(matches!(err, EdError::NoCollisions(_)), "{err}");
    }
}

#[test]
fn kinetic_energy_and_momentum_conserved_over_a_million_collisions() {
    let n = 500;
    let (radii, masses) = (
        (0..n)
            .map(|i| 0.5e-3 * (1.0 + 0.3 * (i % 3) as f64))
            .collect::<Vec<_>>(),
        (0..n)
            .map(|i| 1.3e-6 * (1.0 + 0.5 * (i % 4) as f64))
            .collect::<Vec<_>>(),
    );
    let gas = grow_gas(&radii, &masses, 0.4, &mut Rng::new(3)).unwrap();
    // Give it a net momentum so that its conservation is not trivially "zero stays zero".
    let vel: Vec<DVec3> = gas
        .velocities
        .iter()
        .map(|v| *v + DVec3::new(1e-3, -2e-3, 0.5e-3))
        .collect();
    let mut c = Collider::new(
        &gas.cell,
        &gas.positions,
        &radii,
        &masses,
        &vel,
        &ColliderParams::default(),
    )
    .unwrap();
    let (e0, p0) = (c.kinetic_energy(), c.momentum());
    let pscale: f64 = vel.iter().zip(&masses).map(|(v, m)| v.length() * m).sum();
    assert_eq!(c.run(1_000_000, f64::INFINITY, u64::MAX), Halt::Collisions);
    let (e1, p1) = (c.kinetic_energy(), c.momentum());
    let de = (e1 / e0 - 1.0).abs();
    let dp = (p1 - p0).length() / pscale;
    println!("after 1e6 collisions: |ΔE|/E = {de:e}, |ΔP|/Σ|p| = {dp:e}");
    assert!(de < 1e-12, "energy drift {de:e}");
    assert!(dp < 1e-12, "momentum drift {dp:e}");
}

#[test]
fn no_overlap_after_a_million_collisions_at_phi_060() {
    let n = 500;
    let (radii, masses) = mono(n);
    let gas = grow_gas(&radii, &masses, 0.60, &mut Rng::new(11)).unwrap();
    assert!((gas.report.packing_fraction - 0.60).abs() < 1e-12);
    let start = brute_force_overlap(&gas.cell, &gas.positions, &radii);
    assert!(start < 1e-10, "overlap after growth {start:e}");
    let mut c = Collider::new(
        &gas.cell,
        &gas.positions,
        &radii,
        &masses,
        &gas.velocities,
        &ColliderParams::default(),
    )
    .unwrap();
    let mut last = c.time();
    for k in 1..=10 {
        c.run(k * 100_000, f64::INFINITY, u64::MAX);
        assert!(c.time() >= last && c.time().is_finite());
        last = c.time();
    }
    assert_eq!(c.collisions(), 1_000_000);
    let ov = brute_force_overlap(c.cell(), &c.positions(), &radii);
    println!("max relative overlap after 1e6 collisions at Φ = 0.60: {ov:e}");
    assert!(ov < 1e-10, "overlap {ov:e}");
    assert!(c.max_overlap() < 1e-10);
}

#[test]
fn collision_rate_matches_enskog_at_low_density() {
    // Γ = 4 n σ² g(σ) √(π kT/m), g from Carnahan–Starling: exact for equilibrium hard spheres
    // given the exact contact value, which CS gives to ≪ 1 % at Φ = 0.05.
    let (n, phi) = (2000, 0.05);
    let (radii, masses) = mono(n);
    let gas = grow_gas(&radii, &masses, phi, &mut Rng::new(5)).unwrap();
    let run = mix(
        &gas.cell,
        &gas.positions,
        &radii,
        &masses,
        &gas.velocities,
        300.0,
    )
    .unwrap();
    let r = &run.report;
    let density = n as f64 / gas.cell.volume();
    let gamma_ref = enskog_collision_rate(density, 1e-3, contact_value(phi), r.kt, masses[0]);
    let gamma = 1.0 / r.mean_free_time;
    let err = gamma / gamma_ref - 1.0;
    println!(
        "Φ = {phi}: Γ = {gamma:.5} /s, Enskog {gamma_ref:.5} /s, error {:+.3} %",
        100.0 * err
    );
    assert!(
        err.abs() < 0.02,
        "collision rate off by {:.2} %",
        100.0 * err
    );
}

fn adversarial_state() -> (Cell, Vec<DVec3>, Vec<f64>, Vec<f64>, Vec<DVec3>) {
    let sigma = 1.0;
    let l = 8.0;
    let cell = Cell::cubic(l);
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    // A row of exactly touching grains, the first at x = 0 (a full ring of 8 would be a
    // jammed 1D chain that can only collide forever at t = 0).
    for k in 0..7 {
        pos.push(DVec3::new(k as f64 * sigma, 0.0, 0.0));
        vel.push(DVec3::new(if k % 2 == 0 { 1.0 } else { -1.0 }, 0.0, 0.0));
    }
    // A grain placed at x = L exactly (must wrap to 0) touching one at y = L − σ.
    pos.push(DVec3::new(l, 3.0, 3.0));
    vel.push(DVec3::new(0.0, 1.0, 0.0));
    pos.push(DVec3::new(0.0, 4.0, 3.0));
    vel.push(DVec3::new(0.0, -1.0, 0.0));
    // Grazing pairs: impact parameter exactly σ, and σ(1 ± 1e-15).
    for (k, b) in [1.0, 1.0 - 1e-15, 1.0 + 1e-15].into_iter().enumerate() {
        let z = 5.0 + k as f64 * 1.01;
        pos.push(DVec3::new(2.0, 5.5, z));
        vel.push(DVec3::new(1.0, 0.0, 0.0));
        pos.push(DVec3::new(6.0, 5.5 + b * sigma, z));
        vel.push(DVec3::new(-1.0, 0.0, 0.0));
    }
    // Touching pairs at rest and receding, on the cell faces.
    pos.push(DVec3::new(3.0, 6.5, 0.0));
    vel.push(DVec3::ZERO);
    pos.push(DVec3::new(3.0, 6.5, l - sigma));
    vel.push(DVec3::new(0.0, 0.0, -0.5));
    let n = pos.len();
    (cell, pos, vec![0.5 * sigma; n], vec![1.0; n], vel)
}

#[test]
fn adversarial_start_runs_cleanly() {
    let (cell, pos, radii, masses, vel) = adversarial_state();
    let mut c = Collider::new(
        &cell,
        &pos,
        &radii,
        &masses,
        &vel,
        &ColliderParams::default(),
    )
    .unwrap();
    for p in c.positions() {
        assert!(
            (0.0..8.0).contains(&p.x) && (0.0..8.0).contains(&p.y) && (0.0..8.0).contains(&p.z),
            "{p}"
        );
    }
    let e0 = c.kinetic_energy();
    let mut last = 0.0;
    for k in 1..=200 {
        c.run(k * 500, f64::INFINITY, 10_000_000);
        assert!(c.time() >= last, "time ran backwards");
        last = c.time();
        let ov = brute_force_overlap(c.cell(), &c.positions(), &radii);
        assert!(
            ov < 1e-10,
            "overlap {ov:e} after {} collisions",
            c.collisions()
        );
    }
    assert!(c.collisions() > 10_000);
    // Round-off: at most ~ε per collision, ~12 000 collisions per grain here.
    let de = (c.kinetic_energy() / e0 - 1.0).abs();
    assert!(
        de < 1e-16 * c.collisions() as f64,
        "energy drift {de:e} over {} collisions",
        c.collisions()
    );
    // And through the public mixing entry point.
    let out = mix(&cell, &pos, &radii, &masses, &vel, 100.0).unwrap();
    assert!(out.report.time > 0.0 && out.report.collisions_per_grain >= 100.0);
}

#[test]
fn growth_reaches_060_and_refuses_074() {
    let n = 300;
    let (radii, masses) = mono(n);
    let gas = grow_gas(&radii, &masses, 0.60, &mut Rng::new(2)).unwrap();
    assert!((gas.report.packing_fraction - 0.60).abs() < 1e-12);
    assert!(brute_force_overlap(&gas.cell, &gas.positions, &radii) < 1e-10);
    assert!(gas.report.momentum.length() < 1e-18);
    let kt = reference_kt(&radii, &masses);
    assert!((gas.report.kt / kt - 1.0).abs() < 1e-12);
    let err = grow_gas(&radii, &masses, 0.74, &mut Rng::new(2)).unwrap_err();
    match &err {
        EdError::TargetUnreachable {
            reached, target, ..
        } => {
            assert!(
                *reached < 0.74 && *reached > 0.5 && *target == 0.74,
                "{err}"
            );
        }
        e => panic!("{e}"),
    }
    println!("{err}");
}

#[test]
fn deterministic_for_a_seed() {
    let (radii, masses) = mono(200);
    let a = grow_gas(&radii, &masses, 0.45, &mut Rng::new(9)).unwrap();
    let b = grow_gas(&radii, &masses, 0.45, &mut Rng::new(9)).unwrap();
    assert_eq!(a.positions, b.positions);
    assert_eq!(a.velocities, b.velocities);
    let c = grow_gas(&radii, &masses, 0.45, &mut Rng::new(10)).unwrap();
    assert_ne!(a.positions, c.positions);
}

#[test]
fn small_cell_is_refused() {
    let (radii, masses) = mono(3);
    assert!(matches!(
        grow_gas(&radii, &masses, 0.45, &mut Rng::new(1)),
        Err(EdError::CellTooSmall { .. })
    ));
}

mod props {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(16))]
        /// Random polydisperse gases: no overlap, energy and momentum conserved, time advances.
        #[test]
        fn random_gases_stay_valid(seed in 0u64..1000, n in 8usize..120, phi in 0.05f64..0.5, poly in 0.0f64..0.5) {
            let mut rng = granpack_core::Rng::new(seed);
            let radii: Vec<f64> = (0..n).map(|_| 1.0 + poly * rng.uniform()).collect();
            let masses: Vec<f64> = radii.iter().map(|r| r.powi(3)).collect();
            let gas = match grow_gas(&radii, &masses, phi, &mut rng) {
                Ok(g) => g,
                Err(EdError::CellTooSmall { .. }) => return Ok(()),
                Err(e) => panic!("{e}"),
            };
            prop_assert!(brute_force_overlap(&gas.cell, &gas.positions, &radii) < 1e-10);
            let out = mix(&gas.cell, &gas.positions, &radii, &masses, &gas.velocities, 40.0).unwrap();
            let r = &out.report;
            prop_assert!(brute_force_overlap(&out.cell, &out.positions, &radii) < 1e-10);
            prop_assert!((r.kinetic_energy / gas.report.kinetic_energy - 1.0).abs() < 1e-12);
            prop_assert!(r.momentum.length() < 1e-9 * r.kinetic_energy.sqrt());
            prop_assert!(r.time > 0.0);
            prop_assert!(r.reduced_pressure > 1.0);
        }
    }
}
