//! Bit-exact restart from a checkpoint, and refusal of damaged files.

use glam::DVec3;
use granpack_core::{Cell, Grains, Material, Rng};
use granpack_io::{Checkpoint, IoError, read_checkpoint, write_checkpoint};
use granpack_md::{MdParams, Simulation, StressTarget};

fn sample() -> Simulation {
    // A loose jittered simple cubic lattice of fast frictional grains under stress control:
    // grains fly, collide (building tangential histories) and cross the skin.
    let a = 1e-3;
    let k = 5;
    let spacing = 1.1 * a;
    let cell = Cell::cubic(spacing * k as f64);
    let mut rng = Rng::new(11);
    let mut pos = Vec::new();
    for x in 0..k {
        for y in 0..k {
            for z in 0..k {
                let j = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) - 0.5;
                pos.push((DVec3::new(x as f64, y as f64, z as f64) + 0.5) * spacing + j * 0.05 * a);
            }
        }
    }
    let m = Material::default();
    let n = pos.len();
    let mut g = Grains::at_rest(pos, vec![0.5 * a; n], &m);
    for v in g.velocities.iter_mut() {
        *v = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.5;
    }
    let params = MdParams {
        material: m,
        max_inertia: 1e-2,
        check_interval: 7,
        ..MdParams::default()
    };
    Simulation::new(cell, g, params, StressTarget::isotropic(5e4)).unwrap()
}

#[test]
fn restart_is_bit_exact() {
    let k = 450; // crosses several time-step re-evaluations and neighbour rebuilds
    let mut straight = sample();
    assert_eq!(
        straight.run_steps(2 * k),
        granpack_md::StopReason::StepsDone
    );

    let mut first = sample();
    assert_eq!(first.run_steps(k), granpack_md::StopReason::StepsDone);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.ckpt");
    let ckpt = Checkpoint {
        state: first.state().clone(),
        rng: Rng::new(5),
        meta: Default::default(),
    };
    write_checkpoint(&path, &ckpt).unwrap();
    drop(first);
    let back = read_checkpoint(&path).unwrap();
    assert_eq!(back, ckpt);
    let mut resumed = Simulation::from_state(back.state).unwrap();
    resumed.run_steps(k);

    assert!(
        straight.contact_count() > 0,
        "test should carry contact histories across the restart"
    );
    assert!(
        straight.rebuild_count() > 1,
        "test should cross neighbour rebuilds"
    );
    assert_eq!(resumed.state().grains, straight.state().grains);
    assert_eq!(resumed.state(), straight.state());
}

#[test]
fn damaged_checkpoints_are_refused() {
    let sim = sample();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("state.ckpt");
    let ckpt = Checkpoint {
        state: sim.state().clone(),
        rng: Rng::new(1),
        meta: Default::default(),
    };
    write_checkpoint(&path, &ckpt).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    // Flip one payload byte.
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let e = read_checkpoint(&path).unwrap_err();
    assert!(matches!(e, IoError::Corrupted { .. }), "{e}");
    // Truncate.
    bytes[mid] ^= 0x40;
    std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
    assert!(matches!(
        read_checkpoint(&path).unwrap_err(),
        IoError::Corrupted { .. }
    ));
    // Wrong version.
    bytes[8] = 99;
    std::fs::write(&path, &bytes).unwrap();
    let e = read_checkpoint(&path).unwrap_err();
    assert!(e.to_string().contains("version 99"), "{e}");
    // Missing file.
    assert!(matches!(
        read_checkpoint(&dir.path().join("nope")).unwrap_err(),
        IoError::Os { .. }
    ));
}
