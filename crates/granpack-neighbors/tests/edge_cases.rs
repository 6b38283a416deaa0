//! Edge cases of the neighbour list: tiny systems, grains on the cell faces, crowded bins,
//! cells at and below the minimum-image limit, bad values, and the rebuild bound at its edge.

use glam::DVec3;
use granpack_core::{Cell, Rng};
use granpack_neighbors::{NeighborList, brute_force_pairs, check_cell};

const R: f64 = 0.5e-3;
const SKIN: f64 = 0.05e-3;
const CUT: f64 = 2.0 * R + SKIN;

fn linked(skin: f64) -> NeighborList {
    let mut l = NeighborList::new(skin);
    l.set_brute_force_below(0);
    l
}

#[test]
fn empty_and_single_grain() {
    let cell = Cell::cubic(10e-3);
    let mut list = linked(SKIN);
    list.build(&cell, &[], &[]);
    assert!(list.pairs().is_empty());
    list.build(&cell, &[DVec3::splat(1e-3)], &[R]);
    assert!(list.pairs().is_empty());
    assert_eq!(list.rebuild_count(), 2);
    assert!(!list.needs_rebuild(&cell, &[DVec3::splat(1e-3)]));
    assert!(list.needs_rebuild(&cell, &[]), "grain count changed");
}

#[test]
fn two_grains_in_and_out_of_range() {
    let cell = Cell::cubic(10e-3);
    let mut list = linked(SKIN);
    let a = DVec3::new(2e-3, 2e-3, 2e-3);
    for (gap, expected) in [(CUT * 0.999, true), (CUT * 1.001, false)] {
        let b = a + DVec3::new(0.0, gap, 0.0);
        list.build(&cell, &[a, b], &[R, R]);
        assert_eq!(list.pairs() == [[0, 1]], expected, "gap {gap}");
        // order of the arguments does not matter for the pair, only for the indices
        list.build(&cell, &[b, a], &[R, R]);
        assert_eq!(list.pairs() == [[0, 1]], expected);
    }
}

#[test]
fn grains_on_the_faces_pair_through_the_boundary() {
    let l = 10e-3;
    let cell = Cell::cubic(l);
    let eps = 1e-12;
    // exactly at 0 and at L − ε: distance ε through the boundary along every axis
    let p = [
        DVec3::ZERO,
        DVec3::splat(l - eps),
        DVec3::new(0.0, l - eps, l - eps),
        DVec3::new(5e-3, 5e-3, 5e-3),
    ];
    let mut list = linked(SKIN);
    list.build(&cell, &p, &[R; 4]);
    assert_eq!(list.pairs(), &[[0, 1], [0, 2], [1, 2]]);
    assert_eq!(
        list.pairs(),
        brute_force_pairs(&cell, &p, &[R; 4], SKIN).as_slice()
    );
    // positions given at L itself or a hair below 0 are wrapped
    let q = [DVec3::splat(l), DVec3::splat(-1e-18), DVec3::splat(5e-3)];
    list.build(&cell, &q, &[R; 3]);
    assert_eq!(list.pairs(), &[[0, 1]]);
}

#[test]
fn many_grains_in_one_bin() {
    let cell = Cell::new(DVec3::new(20e-3, 30e-3, 25e-3));
    let mut rng = Rng::new(3);
    let centre = DVec3::new(19.9e-3, 0.05e-3, 12e-3); // straddles two faces
    let p: Vec<DVec3> = (0..400)
        .map(|_| {
            cell.wrap(centre + 0.4 * CUT * DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()))
        })
        .collect();
    let mut list = linked(SKIN);
    list.build(&cell, &p, &vec![R; 400]);
    assert_eq!(list.pairs().len(), 400 * 399 / 2, "everyone sees everyone");
    assert_eq!(
        list.pairs(),
        brute_force_pairs(&cell, &p, &vec![R; 400], SKIN).as_slice()
    );
}

#[test]
fn cell_at_and_below_the_minimum_image_limit() {
    let radii = vec![R; 60];
    let mut rng = Rng::new(11);
    for edge_factor in [2.0, 2.0 + 1e-9, 1.999, 1.2, 0.5] {
        let cell = Cell::new(DVec3::new(edge_factor * CUT, 7.0 * CUT, 3.0 * CUT));
        let p: Vec<DVec3> = (0..60)
            .map(|_| DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * cell.lengths)
            .collect();
        let check = check_cell(&cell, &radii, SKIN);
        assert_eq!(
            check.is_ok(),
            edge_factor >= 2.0,
            "{edge_factor}: {check:?}"
        );
        if let Err(msg) = check {
            assert!(
                msg.contains("L_1") && msg.contains("minimum image"),
                "{msg}"
            );
        }
        // build never panics and still returns the minimum-image pairs
        let mut list = linked(SKIN);
        list.build(&cell, &p, &radii);
        assert_eq!(
            list.pairs(),
            brute_force_pairs(&cell, &p, &radii, SKIN).as_slice()
        );
    }
}

#[test]
fn check_cell_names_the_problem() {
    let cell = Cell::cubic(10e-3);
    assert!(check_cell(&cell, &[R, R], SKIN).is_ok());
    assert!(check_cell(&cell, &[], SKIN).is_ok());
    let e = check_cell(&Cell::new(DVec3::new(10e-3, f64::NAN, 1.0)), &[R], SKIN).unwrap_err();
    assert!(e.contains("L_2"), "{e}");
    let e = check_cell(&Cell::new(DVec3::new(10e-3, 10e-3, -1.0)), &[R], SKIN).unwrap_err();
    assert!(e.contains("L_3"), "{e}");
    assert!(check_cell(&cell, &[R], -1e-6).unwrap_err().contains("skin"));
    assert!(
        check_cell(&cell, &[R], f64::INFINITY)
            .unwrap_err()
            .contains("skin")
    );
    let e = check_cell(&cell, &[R, 0.0, R], SKIN).unwrap_err();
    assert!(e.contains("grain 1"), "{e}");
    assert!(
        check_cell(&cell, &[R, f64::NAN], SKIN)
            .unwrap_err()
            .contains("grain 1")
    );
    let e = check_cell(&cell, &[R, 3e-3], SKIN).unwrap_err();
    assert!(e.contains("shorter than twice"), "{e}");
}

#[test]
fn bad_values_do_not_panic() {
    let cell = Cell::cubic(10e-3);
    let mut list = linked(SKIN);
    let p = vec![
        DVec3::splat(1e-3),
        DVec3::new(f64::NAN, 1e-3, 1e-3),
        DVec3::splat(1.5e-3),
        DVec3::splat(f64::INFINITY),
    ];
    list.build(&cell, &p, &[R; 4]);
    assert_eq!(list.pairs(), &[[0, 2]]);
    assert!(
        list.needs_rebuild(&cell, &p),
        "NaN positions ask for a rebuild"
    );
    list.build(&cell, &p[..3], &[R, R, f64::NAN]);
    assert!(list.pairs().is_empty());
    for bad in [Cell::cubic(0.0), Cell::cubic(-1.0), Cell::cubic(f64::NAN)] {
        list.build(&bad, &p, &[R; 4]);
        assert!(list.needs_rebuild(&bad, &p) || list.pairs().is_empty());
    }
    let mut weird = linked(f64::NAN);
    weird.build(&cell, &p, &[R; 4]);
    assert!(weird.pairs().is_empty());
    assert!(weird.needs_rebuild(&cell, &p));
    let mut negative = linked(-10.0);
    negative.build(&cell, &p, &[R; 4]);
    assert!(negative.pairs().is_empty());
}

#[test]
#[should_panic(expected = "same length")]
fn mismatched_lengths_are_a_programming_error() {
    NeighborList::new(SKIN).build(&Cell::cubic(1.0), &[DVec3::ZERO], &[]);
}

#[test]
fn rebuild_bound_is_tight_for_a_head_on_approach() {
    // two grains just outside the cutoff along x, moving towards each other by δ each: they
    // come into contact once 2δ > skin, exactly when the criterion fires.
    let cell = Cell::cubic(10e-3);
    let gap = CUT * (1.0 + 1e-9);
    let a = DVec3::new(4e-3, 5e-3, 5e-3);
    let b = a + DVec3::new(gap, 0.0, 0.0);
    let mut list = NeighborList::new(SKIN);
    list.build(&cell, &[a, b], &[R, R]);
    assert!(list.pairs().is_empty());
    let step = |delta: f64| {
        [
            a + DVec3::new(delta, 0.0, 0.0),
            b - DVec3::new(delta, 0.0, 0.0),
        ]
    };
    assert!(!list.needs_rebuild(&cell, &step(0.499 * SKIN)));
    assert!(list.needs_rebuild(&cell, &step(0.501 * SKIN)));
    assert!(!list.needs_rebuild(&cell, &step(-0.499 * SKIN)));
    // wrapped motion across the boundary is measured with minimum image, not as a jump of L
    let c = DVec3::new(0.01e-3, 5e-3, 5e-3);
    list.build(&cell, &[c, a], &[R, R]);
    let across = cell.wrap(c - DVec3::new(0.02e-3, 0.0, 0.0));
    assert!(across.x > 9e-3);
    assert!(!list.needs_rebuild(&cell, &[across, a]));
}

#[test]
fn rebuild_bound_covers_affine_compression() {
    // A row of grains along x at spacing just above the cutoff, in a cell compressed affinely
    // along x: contact appears when λ · cutoff < 2R, i.e. (1 − λ) cutoff > skin.
    let n = 9;
    let l0 = n as f64 * CUT * (1.0 + 1e-9);
    let cell0 = Cell::new(DVec3::new(l0, 5e-3, 5e-3));
    let p0: Vec<DVec3> = (0..n)
        .map(|k| DVec3::new(k as f64 * l0 / n as f64, 2e-3, 2e-3))
        .collect();
    let radii = vec![R; n];
    let mut list = NeighborList::new(SKIN);
    list.build(&cell0, &p0, &radii);
    assert!(list.pairs().is_empty());
    let shrink_to_contact = SKIN / CUT;
    for (frac, expected) in [(0.99, false), (1.01, true)] {
        let lambda = 1.0 - frac * shrink_to_contact;
        let cell = Cell::new(cell0.lengths * DVec3::new(lambda, 1.0, 1.0));
        let p: Vec<DVec3> = p0
            .iter()
            .map(|r| *r * DVec3::new(lambda, 1.0, 1.0))
            .collect();
        assert_eq!(list.needs_rebuild(&cell, &p), expected, "frac {frac}");
        let contacts = brute_force_pairs(&cell, &p, &radii, 0.0);
        assert_eq!(contacts.is_empty(), !expected, "frac {frac}");
    }
    // expansion is free
    let grown = Cell::new(cell0.lengths * 1.2);
    let p: Vec<DVec3> = p0.iter().map(|r| *r * 1.2).collect();
    assert!(!list.needs_rebuild(&grown, &p));
}

#[test]
fn output_is_deterministic_and_buffers_are_reused() {
    let cell = Cell::new(DVec3::new(12e-3, 9e-3, 30e-3));
    let mut rng = Rng::new(5);
    let p: Vec<DVec3> = (0..2000)
        .map(|_| DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * cell.lengths)
        .collect();
    let radii: Vec<f64> = (0..2000).map(|_| R * (0.8 + 0.4 * rng.uniform())).collect();
    let mut list = NeighborList::new(SKIN);
    list.build(&cell, &p, &radii);
    let first = list.pairs().to_vec();
    let stats = list.stats();
    assert_eq!(stats.grains, 2000);
    assert_eq!(stats.pairs, first.len());
    assert!(stats.bins.iter().all(|&b| b >= 2));
    let (ref_cell, ref_pos) = list.reference().expect("built");
    assert_eq!(ref_cell, cell);
    let mut restarted = NeighborList::new(SKIN);
    assert!(restarted.reference().is_none());
    restarted.build(&ref_cell, ref_pos, &radii);
    assert_eq!(restarted.pairs(), first.as_slice());
    list.build(&cell, &p[..100], &radii[..100]);
    list.build(&cell, &p, &radii);
    assert_eq!(list.pairs(), first.as_slice());
    assert_eq!(list.rebuild_count(), 3);
    assert!(first.windows(2).all(|w| w[0] < w[1]));
    assert!(first.iter().all(|[i, j]| i < j));
}
