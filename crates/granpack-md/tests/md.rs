//! End-to-end tests of the MD driver: energy conservation, stress control, determinism.

use glam::DVec3;
use granpack_core::{Cell, Grains, Material, Rng};
use granpack_md::{MdParams, Simulation, StopReason, StressTarget};

const A: f64 = 1e-3;

/// Random sequential addition of `n` equal grains (diameter A) at packing fraction `phi`.
fn rsa(n: usize, phi: f64, seed: u64) -> (Cell, Vec<DVec3>) {
    let edge = (n as f64 * std::f64::consts::PI / 6.0 * A * A * A / phi).cbrt();
    let cell = Cell::cubic(edge);
    let mut rng = Rng::new(seed);
    let mut pos: Vec<DVec3> = Vec::new();
    while pos.len() < n {
        let p = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * edge;
        if pos.iter().all(|q| cell.branch(*q - p).length() > A) {
            pos.push(p);
        }
    }
    (cell, pos)
}

/// A simple cubic lattice of `k³` grains compressed so that neighbours overlap by `h`.
fn overlapping_lattice(
    k: usize,
    h: f64,
    material: &Material,
    seed: u64,
    speed: f64,
) -> (Cell, Grains) {
    granpack_core::scenes::overlapping_lattice(k, A, h, material, seed, speed)
}

/// Relative energy drift over a fixed simulated time, fixed time step (no re-evaluation
/// changes since the lattice stiffness bounds K_N).
fn energy_drift(dt_factor: f64, material: Material) -> f64 {
    let (cell, g) = overlapping_lattice(5, 2e-7, &material, 3, 0.05);
    let params = MdParams {
        material,
        time_step_factor: dt_factor,
        stiff_force_factor: 400.0,
        ..MdParams::default()
    };
    let mut sim = Simulation::new(cell, g, params, StressTarget::fixed_cell(1e4)).unwrap();
    let e0 = sim.total_energy();
    let t_end = 2e-4;
    let mut max_dev: f64 = 0.0;
    while sim.time() < t_end {
        if let Some(r) = sim.step() {
            panic!("{r:?} at t={}", sim.time());
        }
        max_dev = max_dev.max((sim.total_energy() - e0).abs());
    }
    max_dev / e0
}

#[test]
fn energy_is_conserved_and_drift_scales_as_dt_squared() {
    let m = Material {
        friction: 0.0,
        damping_ratio: 0.0,
        ..Material::default()
    };
    let d1 = energy_drift(0.1, m);
    let d2 = energy_drift(0.05, m);
    println!(
        "frictionless: max relative energy deviation {d1:.3e} (c=0.1), {d2:.3e} (c=0.05), ratio {:.2}",
        d1 / d2
    );
    assert!(d1 < 1e-3, "drift {d1}");
    let ratio = d1 / d2;
    assert!(
        ratio > 3.0 && ratio < 5.5,
        "Verlet energy error should scale as dt^2: ratio {ratio}"
    );
    // Frictional, never sliding: the energy-consistent law may dissipate (the Elata–Berryman
    // rescale removes stored tangential energy on unloading, and opening contacts drop theirs)
    // but must never create energy beyond the integrator's own error.
    let mf = Material {
        friction: 1e3,
        damping_ratio: 0.0,
        ..Material::default()
    };
    let (rise, fall) = energy_excursion(0.05, mf, granpack_md::TangentialUpdate::EnergyConsistent);
    println!("frictional, energy-consistent: max rise {rise:.3e}, max fall {fall:.3e} (relative)");
    assert!(
        rise < 2.0 * d2,
        "energy created: {rise} vs Verlet error {d2}"
    );
    let (rise_p, fall_p) = energy_excursion(0.05, mf, granpack_md::TangentialUpdate::Plain);
    println!("frictional, plain Mindlin: max rise {rise_p:.3e}, max fall {fall_p:.3e} (relative)");
    assert!(
        rise_p > 1e-3,
        "plain Mindlin is expected to create energy in this scene: {rise_p}"
    );
}

/// Largest relative rise and fall of the total energy over the run.
fn energy_excursion(
    dt_factor: f64,
    material: Material,
    law: granpack_md::TangentialUpdate,
) -> (f64, f64) {
    let (cell, g) = overlapping_lattice(5, 2e-7, &material, 3, 0.05);
    let params = MdParams {
        material,
        tangential: law,
        time_step_factor: dt_factor,
        stiff_force_factor: 400.0,
        ..MdParams::default()
    };
    let mut sim = Simulation::new(cell, g, params, StressTarget::fixed_cell(1e4)).unwrap();
    let e0 = sim.total_energy();
    let (mut rise, mut fall): (f64, f64) = (0.0, 0.0);
    while sim.time() < 2e-4 {
        if let Some(r) = sim.step() {
            panic!("{r:?}");
        }
        let e = sim.total_energy();
        rise = rise.max((e - e0) / e0);
        fall = fall.max((e0 - e) / e0);
    }
    (rise, fall)
}

#[test]
fn damping_dissipates_energy() {
    let m = Material {
        friction: 0.3,
        ..Material::default()
    };
    let (cell, g) = overlapping_lattice(4, 1e-7, &m, 5, 0.05);
    let params = MdParams {
        material: m,
        ..MdParams::default()
    };
    let mut sim = Simulation::new(cell, g, params, StressTarget::fixed_cell(1e4)).unwrap();
    let e0 = sim.total_energy();
    let mut last = e0;
    for _ in 0..40 {
        sim.run_steps(100);
        let e = sim.total_energy();
        // Viscous damping and Coulomb sliding only remove energy (small slack for the Verlet error).
        assert!(e < last * (1.0 + 1e-3), "energy rose from {last} to {e}");
        last = e;
    }
    println!("damped: energy {e0:.3e} J -> {last:.3e} J");
    assert!(last < 0.5 * e0, "{last} vs {e0}");
}

fn compress(target: StressTarget, n: usize, seed: u64, friction: f64) -> Simulation {
    let material = Material {
        friction,
        ..Material::default()
    };
    let (cell, pos) = rsa(n, 0.3, seed);
    let g = Grains::at_rest(pos, vec![0.5 * A; n], &material);
    let params = MdParams {
        material,
        max_inertia: 3e-3,
        ..MdParams::default()
    };
    let mut sim = Simulation::new(cell, g, params, target).unwrap();
    let stop = sim.run_to_equilibrium(3_000_000, &mut |_, _| {});
    assert_eq!(stop, StopReason::Equilibrium, "{}", stop.describe());
    sim
}

#[test]
fn frictionless_gas_reaches_isotropic_equilibrium() {
    let p = 1e4;
    let sim = compress(StressTarget::isotropic(p), 150, 1, 0.0);
    let s = sim.stress();
    for a in 0..3 {
        assert!(
            (s.col(a)[a] - p).abs() < 1e-4 * p,
            "axis {a}: {}",
            s.col(a)[a]
        );
    }
    let phi = sim.packing_fraction();
    println!(
        "frictionless N=150: phi = {phi:.4}, steps = {}",
        sim.steps()
    );
    assert!(phi > 0.60 && phi < 0.67, "phi {phi}");
}

#[test]
fn per_axis_targets_give_requested_anisotropic_stress() {
    let t = DVec3::new(1e4, 1.25e4, 1.5e4);
    // Frictional grains: a frictionless packing cannot carry this deviator.
    let sim = compress(StressTarget::per_axis(t), 150, 2, 0.3);
    let s = sim.stress();
    for a in 0..3 {
        assert!(
            (s.col(a)[a] - t[a]).abs() < 1e-4 * 1.25e4,
            "axis {a}: {} vs {}",
            s.col(a)[a],
            t[a]
        );
    }
    // The cell is shorter along the most compressed axis.
    assert!(sim.cell().lengths.z < sim.cell().lengths.x);
}

/// The bit patterns of the components of `v`.
fn bits(v: &[DVec3]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|a| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits()])
        .collect()
}

/// Assert that the grains of `a` and `b` have the same positions, velocities and spins, bit
/// for bit (`what` labels a failure).
fn assert_same_grains(a: &Simulation, b: &Simulation, what: &str) {
    let (ga, gb) = (a.grains(), b.grains());
    assert_eq!(
        bits(&ga.positions),
        bits(&gb.positions),
        "positions, {what}"
    );
    assert_eq!(
        bits(&ga.velocities),
        bits(&gb.velocities),
        "velocities, {what}"
    );
    assert_eq!(bits(&ga.spins), bits(&gb.spins), "spins, {what}");
}

#[test]
fn parallel_forces_equal_serial_bit_for_bit() {
    let m = Material::default();
    let (cell, lattice) = overlapping_lattice(8, 2e-5, &m, 9, 0.01);
    let serial = MdParams {
        material: m,
        parallel_threshold: usize::MAX,
        ..MdParams::default()
    };
    let parallel = MdParams {
        parallel_threshold: 0,
        ..serial
    };
    // Lattice order (neighbours mostly nearby) and a scrambled order (most pairs cross the
    // partitions of the parallel path).
    let n = lattice.len();
    let mut scrambled = lattice.clone();
    scrambled
        .permute(&(0..n).map(|k| (k * 101 + 7) % n).collect::<Vec<_>>())
        .unwrap();
    // Unequal radii (±0.5 %), so that the torques on the two grains of a contact differ.
    let radii: Vec<f64> = (0..n)
        .map(|k| 0.5 * A * (1.0 + 0.001 * (((k * 37) % 11) as f64 - 5.0)))
        .collect();
    let polydisperse = Grains::at_rest(scrambled.positions.clone(), radii, &m);
    for (order, g) in [
        ("lattice", lattice),
        ("scrambled", scrambled),
        ("scrambled polydisperse", polydisperse),
    ] {
        let mut a = Simulation::new(cell, g.clone(), serial, StressTarget::isotropic(2e4)).unwrap();
        a.run_steps(300);
        // Several stress blocks and several threads (1, 2, 3, 5), on explicit pools.
        assert!(a.contact_count() > 1024, "{}", a.contact_count());
        for threads in [1, 2, 3, 5] {
            let tag = format!("{order}, {threads} threads");
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut b =
                Simulation::new(cell, g.clone(), parallel, StressTarget::isotropic(2e4)).unwrap();
            pool.install(|| b.run_steps(300));
            assert_eq!(a.state().grains, b.state().grains, "{tag}");
            // Bit patterns, so that even the sign of a zero must agree.
            assert_eq!(bits(a.forces()), bits(b.forces()), "{tag}");
            assert_eq!(bits(a.torques()), bits(b.torques()), "{tag}");
            assert_eq!(
                bits(&a.grains().velocities),
                bits(&b.grains().velocities),
                "{tag}"
            );
            assert_eq!(bits(&a.grains().spins), bits(&b.grains().spins), "{tag}");
            assert_eq!(a.stress(), b.stress(), "{tag}");
            assert_eq!(a.cell(), b.cell(), "{tag}");
        }
    }
}

/// The parallel path leaves a step's closing kick to the next step's pass and tests the
/// neighbour list on the moved grains in that pass; with grains fast enough to rebuild the
/// list many times, and runs that stop to look (runaway checks, equilibrium checks), every
/// bit must still be the serial path's.
#[test]
fn parallel_runs_with_rebuilds_equal_serial_bit_for_bit() {
    let m = Material::default();
    let (cell, g) = overlapping_lattice(8, 2e-5, &m, 5, 30.0);
    let serial = MdParams {
        material: m,
        parallel_threshold: usize::MAX,
        check_interval: 37,
        ..MdParams::default()
    };
    let parallel = MdParams {
        parallel_threshold: 0,
        ..serial
    };
    let run = |params: MdParams, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut sim =
            Simulation::new(cell, g.clone(), params, StressTarget::isotropic(2e4)).unwrap();
        pool.install(|| {
            sim.run_steps(250);
            sim.run_to_equilibrium(250, &mut |_, _| {});
        });
        sim
    };
    let a = run(serial, 1);
    assert!(a.rebuild_count() > 3, "{}", a.rebuild_count());
    // Parallel, then serial, then parallel again on the same simulation, slow enough that no
    // rebuild makes a new parallel split: the split kept across the serial steps must not
    // reuse its history copies, which those steps have outdated.
    {
        let (cell, g) = overlapping_lattice(8, 2e-5, &m, 5, 0.01);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let mut b =
            Simulation::new(cell, g.clone(), parallel, StressTarget::isotropic(2e4)).unwrap();
        let mut c = Simulation::new(cell, g.clone(), serial, StressTarget::isotropic(2e4)).unwrap();
        let rebuilds = b.rebuild_count();
        pool.install(|| {
            for (k, params) in [parallel, serial, parallel].into_iter().enumerate() {
                // The same calls on both (`set_params` re-evaluates the time step).
                b.set_params(params).unwrap();
                c.set_params(serial).unwrap();
                b.run_steps(40);
                c.run_steps(40);
                assert_same_grains(&b, &c, &format!("leg {k}"));
            }
        });
        assert_eq!(b.rebuild_count(), rebuilds, "no new split between the legs");
    }
    for threads in [2, 3] {
        let b = run(parallel, threads);
        assert_eq!(a.rebuild_count(), b.rebuild_count(), "{threads} threads");
        assert_same_grains(&a, &b, &format!("{threads} threads"));
        assert_eq!(bits(a.forces()), bits(b.forces()), "{threads} threads");
        assert_eq!(a.stress(), b.stress(), "{threads} threads");
        assert_eq!(a.cell(), b.cell(), "{threads} threads");
    }
}

#[test]
fn too_large_time_step_stops_as_instability() {
    let m = Material {
        damping_ratio: 0.0,
        ..Material::default()
    };
    let (cell, g) = overlapping_lattice(4, 2e-5, &m, 4, 0.01);
    let params = MdParams {
        material: m,
        time_step_factor: 1.9,
        stiff_force_factor: 1.0,
        ..MdParams::default()
    };
    let mut sim = Simulation::new(cell, g, params, StressTarget::fixed_cell(1e4)).unwrap();
    let stop = sim.run_steps(100_000);
    assert!(matches!(stop, StopReason::Instability { .. }), "{stop:?}");
}

#[test]
fn bad_parameters_are_refused_with_the_field_name() {
    let m = Material::default();
    let (cell, g) = overlapping_lattice(3, 1e-5, &m, 1, 0.0);
    let bad = MdParams {
        time_step_factor: -1.0,
        ..MdParams::default()
    };
    let e = Simulation::new(cell, g.clone(), bad, StressTarget::isotropic(1e4)).unwrap_err();
    assert!(e.to_string().contains("time_step_factor"), "{e}");
    let e =
        Simulation::new(cell, g, MdParams::default(), StressTarget::isotropic(-1.0)).unwrap_err();
    assert!(e.to_string().contains("pressure"), "{e}");
}

#[test]
fn renumbering_keeps_the_physical_state() {
    let m = Material::default();
    let (cell, g) = overlapping_lattice(6, 2e-5, &m, 11, 0.02);
    let params = MdParams {
        material: m,
        ..MdParams::default()
    };
    let mut a = Simulation::new(cell, g, params, StressTarget::isotropic(2e4)).unwrap();
    a.run_steps(300);
    let n = a.grains().len();
    // A scrambled order (a fixed stride through the grains), then the spatial one.
    let scrambled: Vec<usize> = (0..n).map(|k| (k * 97 + 13) % n).collect();
    for order in [scrambled, a.grains().spatial_order(a.cell(), A)] {
        let mut b = a.clone();
        b.renumber(&order).unwrap();
        let mut new_index = vec![0; n];
        for (k, &i) in order.iter().enumerate() {
            new_index[i] = k;
        }
        // Every contact is there, with the same forces (F_T flips with the pair's orientation).
        let cb = b.contacts();
        assert_eq!(a.contacts().len(), cb.len());
        assert!(cb.iter().any(|c| c.tangential_force != DVec3::ZERO));
        for c in a.contacts() {
            let (i, j) = (new_index[c.i], new_index[c.j]);
            let d = cb
                .iter()
                .find(|d| (d.i, d.j) == (i.min(j), i.max(j)))
                .expect("contact kept");
            let sign = if i < j { 1.0 } else { -1.0 };
            assert!(
                (d.tangential_force - sign * c.tangential_force).length() <= 1e-12 * c.normal_force
            );
            assert!((d.deflection - c.deflection).abs() <= 1e-12 * c.deflection);
        }
        assert!((a.total_energy() - b.total_energy()).abs() <= 1e-12 * a.total_energy());
        // And the motion continues the same, up to the order of the force sums.
        let mut a2 = a.clone();
        a2.run_steps(100);
        b.run_steps(100);
        for (k, &i) in order.iter().enumerate() {
            let gap = a2
                .cell()
                .branch(b.grains().positions[k] - a2.grains().positions[i]);
            assert!(gap.length() < 1e-9 * A, "grain {i}: {gap}");
        }
    }
    let mut b = a.clone();
    assert!(b.renumber(&[0; 3]).is_err());
    let mut twice = vec![0; n];
    twice[1] = 0;
    assert!(b.renumber(&twice).is_err());
}
