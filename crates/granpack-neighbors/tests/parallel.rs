//! The parallel build: bit-identical to the O(N²) reference and to the single-threaded build for
//! any thread count (explicit rayon pools of 1, 2, 3 and 5 threads), on dense and dilute
//! scenes, polydisperse or not, in cubic, flat and small cells; and the incidence CSR checked
//! against a brute-force construction.

use glam::DVec3;
use granpack_core::{Cell, Rng};
use granpack_neighbors::{NeighborList, brute_force_pairs};
use proptest::prelude::*;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// `n` grains uniform in a cell of edges `factors · 1 mm`, radii `0.5 mm · [1 − spread, 1]`
/// (monodisperse for spread 0), some of them snapped onto the cell faces or just outside.
fn scene(seed: u64, n: usize, factors: [f64; 3], spread: f64) -> (Cell, Vec<DVec3>, Vec<f64>) {
    let mut rng = Rng::new(seed);
    let cell = Cell::new(DVec3::new(factors[0], factors[1], factors[2]) * 1e-3);
    let l = cell.lengths;
    let positions = (0..n)
        .map(|_| {
            let mut p = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * l;
            match rng.below(16) {
                0 => p.x = 0.0,
                1 => p.y = l.y * (1.0 - f64::EPSILON),
                2 => p.z = -1e-18,
                3 => p.x = l.x,
                _ => {}
            }
            p
        })
        .collect();
    let radii = (0..n)
        .map(|_| 0.5e-3 * (1.0 - spread * rng.uniform()))
        .collect();
    (cell, positions, radii)
}

/// Build with `threads` threads, splitting from `parallel_above` grains.
fn build_with(
    threads: usize,
    parallel_above: usize,
    cell: &Cell,
    p: &[DVec3],
    r: &[f64],
    skin: f64,
) -> NeighborList {
    let mut list = NeighborList::new(skin);
    list.set_parallel_above(parallel_above);
    list.set_track_incidence(true);
    pool(threads).install(|| list.build(cell, p, r));
    list
}

/// The incidence CSR from its definition: for each grain, the indices of the pairs it belongs
/// to, in ascending order.
fn brute_incidence(pairs: &[[u32; 2]], n: usize) -> Vec<Vec<u32>> {
    let mut inc = vec![Vec::new(); n];
    for (k, p) in pairs.iter().enumerate() {
        inc[p[0] as usize].push(k as u32);
        inc[p[1] as usize].push(k as u32);
    }
    inc
}

fn check_all(cell: &Cell, p: &[DVec3], r: &[f64], skin: f64) {
    let want = brute_force_pairs(cell, p, r, skin);
    let serial = build_with(1, usize::MAX, cell, p, r, skin);
    assert_eq!(serial.pairs(), want.as_slice(), "serial build");
    let inc = brute_incidence(&want, p.len());
    for threads in [1, 2, 3, 5] {
        let list = build_with(threads, 0, cell, p, r, skin);
        assert_eq!(list.pairs(), want.as_slice(), "{threads} threads");
        assert_eq!(
            list.pair_offsets(),
            serial.pair_offsets(),
            "{threads} threads"
        );
        assert_eq!(list.stats(), serial.stats());
        assert_eq!(list.reference().unwrap().1, serial.reference().unwrap().1);
        for (g, want_g) in inc.iter().enumerate() {
            assert_eq!(list.incident_pairs(g), want_g.as_slice(), "grain {g}");
        }
        let (off, idx) = list.incidence();
        assert_eq!(off.len(), p.len() + 1);
        assert_eq!(idx.len(), 2 * want.len());
    }
}

#[test]
fn dense_cube_any_thread_count() {
    // about 0.55 packing fraction, ~4 pairs per grain
    let (cell, p, r) = scene(1, 3000, [12.6, 12.6, 12.6], 0.0);
    check_all(&cell, &p, &r, 0.05e-3);
}

#[test]
fn polydisperse_flat_and_elongated_cells() {
    let (cell, p, r) = scene(2, 2500, [30.0, 18.0, 4.5], 0.4);
    check_all(&cell, &p, &r, 0.1e-3);
    let (cell, p, r) = scene(3, 2500, [60.0, 5.3, 5.3], 0.2);
    check_all(&cell, &p, &r, 0.02e-3);
}

#[test]
fn dilute_and_crowded() {
    let (cell, p, r) = scene(4, 1500, [80.0, 80.0, 80.0], 0.1);
    check_all(&cell, &p, &r, 0.05e-3);
    // everything in a few bins: long rows, many pairs per grain
    let (cell, mut p, r) = scene(5, 1200, [12.0, 12.0, 12.0], 0.0);
    for q in p.iter_mut().take(600) {
        *q *= 0.15;
    }
    check_all(&cell, &p, &r, 0.05e-3);
}

#[test]
fn parallel_rebuilds_reuse_buffers() {
    let (cell, p, r) = scene(6, 4000, [14.0, 14.0, 14.0], 0.0);
    let want = brute_force_pairs(&cell, &p, &r, 0.05e-3);
    let mut list = NeighborList::new(0.05e-3);
    list.set_parallel_above(0);
    let two = pool(2);
    for k in 0..3 {
        // alternate sizes and thread counts on the same list
        let n = if k == 1 { 700 } else { p.len() };
        two.install(|| list.build(&cell, &p[..n], &r[..n]));
        let expect = if k == 1 {
            brute_force_pairs(&cell, &p[..n], &r[..n], 0.05e-3)
        } else {
            want.clone()
        };
        assert_eq!(list.pairs(), expect.as_slice());
    }
    pool(1).install(|| list.build(&cell, &p, &r));
    assert_eq!(list.pairs(), want.as_slice());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn random_scenes_equal_reference_for_1_and_2_threads(
        seed in any::<u64>(),
        n in 600usize..2500,
        fx in 5.0..25.0f64,
        fy in 5.0..25.0f64,
        fz in 2.0..25.0f64,
        spread in prop_oneof![Just(0.0), 0.0..0.6f64],
        skin in 0.0..0.3e-3f64,
    ) {
        let (cell, p, r) = scene(seed, n, [fx, fy, fz], spread);
        let want = brute_force_pairs(&cell, &p, &r, skin);
        for threads in [1, 2] {
            let list = build_with(threads, 0, &cell, &p, &r, skin);
            prop_assert_eq!(list.pairs(), want.as_slice());
        }
    }
}

#[test]
fn needs_rebuild_same_answer_on_any_pool() {
    // above NEEDS_REBUILD_PARALLEL_ABOVE, so the 2-thread pool scans blocks in parallel
    let n = granpack_neighbors::NEEDS_REBUILD_PARALLEL_ABOVE + 1234;
    let (cell, p, r) = scene(9, n, [40.0, 40.0, 40.0], 0.0);
    let skin = 0.05e-3;
    let mut list = NeighborList::new(skin);
    list.build(&cell, &p, &r);
    let p0 = list.reference().unwrap().1.to_vec();
    let (one, two) = (pool(1), pool(2));
    for (k, step) in [
        (0, 0.0),
        (n - 1, 0.6),
        (n / 2, 0.49),
        (7, 0.51),
        (n / 3, f64::NAN),
    ] {
        let mut moved = p0.clone();
        moved[k].x += step * skin;
        let a = one.install(|| list.needs_rebuild(&cell, &moved));
        let b = two.install(|| list.needs_rebuild(&cell, &moved));
        assert_eq!(a, b, "grain {k} moved by {step} skin");
        let expected = step.is_nan() || step.abs() >= 0.5;
        assert_eq!(a, expected, "grain {k} moved by {step} skin");
    }
}
