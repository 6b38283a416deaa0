//! Spatial sorting during a run (`MdParams::spatial_sort`): the grains are renumbered in Morton
//! order at neighbour rebuilds, keep their labels, and move as in a run that never sorts (up
//! to the order of the force sums); restarts and thread counts still give the same bits.

use glam::DVec3;
use granpack_core::{Cell, Grains, Material};
use granpack_md::{MdParams, Simulation, SpatialSort, StressTarget};

const A: f64 = 1e-3;

/// A fast-moving, overlapping lattice: the neighbour list is rebuilt every few tens of steps.
fn moving_lattice() -> (Cell, Grains) {
    granpack_core::scenes::overlapping_lattice(8, A, 2e-5, &Material::default(), 5, 30.0)
}

fn sim(spatial_sort: SpatialSort, parallel_threshold: usize) -> Simulation {
    let (cell, g) = moving_lattice();
    let params = MdParams {
        spatial_sort,
        parallel_threshold,
        ..MdParams::default()
    };
    Simulation::new(cell, g, params, StressTarget::isotropic(2e4)).unwrap()
}

const EVERY_50: SpatialSort = SpatialSort::AtRebuild { interval: 50 };

#[test]
fn sorting_at_rebuilds_keeps_labels_and_motion() {
    let mut plain = sim(SpatialSort::Never, usize::MAX);
    let mut sorted = sim(EVERY_50, usize::MAX);
    let n = plain.grains().len();
    let mut sorts = 0;
    let mut last = 0;
    for _ in 0..1000 {
        plain.step();
        sorted.step();
        if sorted.sort_count() != sorts {
            // At least the interval after the last sort (or the start).
            let at = sorted.sorted_at_step();
            assert!(at - last >= 50, "sort at step {at} after one at {last}");
            assert_eq!(
                at,
                sorted.steps() - 1,
                "a sort at a step that was not this one"
            );
            last = at;
            sorts += 1;
            // Right after a sort the grains are in Morton order of their current positions.
            let g = sorted.grains();
            let order = g.spatial_order(sorted.cell(), sorted.mean_diameter());
            assert!(
                order.iter().enumerate().all(|(k, &i)| k == i),
                "step {last}"
            );
        }
    }
    assert!(
        sorts >= 3,
        "{sorts} sorts, {} rebuilds",
        sorted.rebuild_count()
    );
    assert_eq!(plain.sorted_at_step(), 0);
    let (gp, gs) = (plain.grains(), sorted.grains());
    // The labels are a permutation of the original indices (the never-sorted run's order) …
    let mut labels = gs.ids.clone();
    labels.sort_unstable();
    assert!(labels.iter().enumerate().all(|(k, &l)| l as usize == k));
    assert_ne!(gs.ids, gp.ids, "no renumbering happened");
    // … and each label's grain moved as in the run that kept its order, to round-off (the
    // force sums add the same terms in another order).
    let start = moving_lattice().1;
    let travel = (0..n)
        .map(|i| {
            plain
                .cell()
                .branch(gp.positions[i] - start.positions[i])
                .length()
        })
        .fold(0.0, f64::max);
    assert!(travel > 0.1 * A, "the grains barely moved ({travel:e} m)");
    for (k, &label) in gs.ids.iter().enumerate() {
        let i = label as usize;
        let gap = plain
            .cell()
            .branch(gs.positions[k] - gp.positions[i])
            .length();
        assert!(gap < 1e-9 * A, "grain {i}: {gap:e} m");
        assert!((gs.velocities[k] - gp.velocities[i]).length() < 1e-6 * gp.velocities[i].length());
        assert_eq!(gs.radii[k], gp.radii[i]);
    }
    let (ep, es) = (plain.total_energy(), sorted.total_energy());
    assert!((ep - es).abs() < 1e-9 * ep, "{ep} against {es}");
}

/// The bit patterns of the components of `v`.
fn bits(v: &[DVec3]) -> Vec<[u64; 3]> {
    v.iter()
        .map(|a| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits()])
        .collect()
}

#[test]
fn sorting_runs_restart_and_thread_bit_for_bit() {
    let mut whole = sim(EVERY_50, usize::MAX);
    whole.run_steps(400);
    assert!(whole.sorted_at_step() > 200, "{}", whole.sorted_at_step());
    // Stopped at step 180, saved and restored: the sorts after it fall where they did.
    let mut first = sim(EVERY_50, usize::MAX);
    first.run_steps(180);
    let saved = first.state().clone();
    let mut resumed = Simulation::from_state(saved).unwrap();
    resumed.run_steps(220);
    assert_eq!(resumed.sorted_at_step(), whole.sorted_at_step());
    assert_eq!(resumed.state(), whole.state(), "resumed");
    // Two and three threads.
    for threads in [2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut par = sim(EVERY_50, 0);
        pool.install(|| par.run_steps(400));
        assert_eq!(par.grains().ids, whole.grains().ids, "{threads} threads");
        assert_eq!(
            bits(&par.grains().positions),
            bits(&whole.grains().positions)
        );
        assert_eq!(
            bits(&par.grains().velocities),
            bits(&whole.grains().velocities)
        );
        assert_eq!(
            bits(par.forces()),
            bits(whole.forces()),
            "{threads} threads"
        );
        assert_eq!(par.stress(), whole.stress(), "{threads} threads");
    }
}

#[test]
fn a_zero_interval_is_refused_naming_the_field() {
    let (cell, g) = moving_lattice();
    let params = MdParams {
        spatial_sort: SpatialSort::AtRebuild { interval: 0 },
        ..MdParams::default()
    };
    let e = Simulation::new(cell, g, params, StressTarget::isotropic(2e4)).unwrap_err();
    assert!(e.to_string().contains("spatial_sort.interval"), "{e}");
}
