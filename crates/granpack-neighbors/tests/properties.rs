//! Property tests: the linked-cell list equals the O(N²) reference exactly, and the rebuild
//! criterion never lets a contact escape the list.

use glam::DVec3;
use granpack_core::{Cell, Rng};
use granpack_neighbors::{NeighborList, brute_force_pairs, max_cutoff};
use proptest::prelude::*;

/// A random scene: radii in `[r_lo, r_hi]`, cell edges `factor_α · (2 R_max + skin)`, positions
/// uniform, with some grains snapped onto awkward places (0, L − ε, slightly outside the cell,
/// bin boundaries, a clump).
fn scene(
    seed: u64,
    n: usize,
    r_lo: f64,
    spread: f64,
    skin_frac: f64,
    factors: [f64; 3],
) -> (Cell, Vec<DVec3>, Vec<f64>, f64) {
    let mut rng = Rng::new(seed);
    let r_hi = r_lo * (1.0 + spread);
    let radii: Vec<f64> = (0..n)
        .map(|_| r_lo + (r_hi - r_lo) * rng.uniform())
        .collect();
    let skin = skin_frac * r_lo;
    let cutoff = 2.0 * r_hi + skin;
    let lengths = DVec3::new(factors[0], factors[1], factors[2]) * cutoff;
    let cell = Cell::new(lengths);
    let clump = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * lengths;
    let positions = (0..n)
        .map(|_| {
            let mode = rng.below(20);
            let mut p = DVec3::ZERO;
            for a in 0..3 {
                let l = lengths[a];
                p[a] = match (mode, rng.below(6)) {
                    // awkward coordinates along some axes
                    (0, 0) => 0.0,
                    (0, 1) => l * (1.0 - f64::EPSILON),
                    (0, 2) => -1e-17,
                    (0, 3) => l,
                    (0, _) => {
                        // a bin boundary of the grid the list might use
                        let nb = (l / cutoff).floor().max(1.0);
                        (rng.below(nb as u64 + 1) as f64) * l / nb
                    }
                    // a clump: many grains in one bin
                    (1 | 2, _) => clump[a] + 0.3 * cutoff * (rng.uniform() - 0.5),
                    _ => l * rng.uniform(),
                };
            }
            p
        })
        .collect();
    (cell, positions, radii, skin)
}

fn factor() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => 2.0..2.3f64,   // near the minimum-image limit: 2 bins
        3 => 2.0..12.0f64,  // general, strongly non-cubic combinations
        1 => 0.3..2.0f64,   // too small for the minimum image: still equal to the reference
        1 => 2.95..3.1f64,  // 2 or 3 bins
    ]
}

/// Independent check with the core's `Cell::branch`: every pair that is clearly inside (outside)
/// its cutoff is (is not) listed. Pairs within round-off of the cutoff are not judged.
fn check_against_core(
    cell: &Cell,
    positions: &[DVec3],
    radii: &[f64],
    skin: f64,
    pairs: &[[u32; 2]],
) {
    let wrapped: Vec<DVec3> = positions.iter().map(|p| cell.wrap(*p)).collect();
    let mut k = 0;
    for i in 0..wrapped.len() {
        for j in i + 1..wrapped.len() {
            let d = cell.branch(wrapped[j] - wrapped[i]).length();
            let c = radii[i] + radii[j] + skin;
            let listed = k < pairs.len() && pairs[k] == [i as u32, j as u32];
            if listed {
                k += 1;
            }
            if (d - c).abs() > 1e-9 * c {
                assert_eq!(listed, d < c, "pair ({i}, {j}): d = {d}, cutoff = {c}");
            }
        }
    }
    assert_eq!(k, pairs.len(), "list not sorted or has pairs outside i < j");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn linked_cells_equal_brute_force(
        seed in any::<u64>(),
        n in 0usize..300,
        r_lo in 1e-4..1.0f64,
        spread in prop_oneof![Just(0.0), 0.0..1.5f64],
        skin_frac in prop_oneof![Just(0.0), 0.0..0.5f64, 0.5..3.0f64],
        fx in factor(), fy in factor(), fz in factor(),
    ) {
        let (cell, positions, radii, skin) = scene(seed, n, r_lo, spread, skin_frac, [fx, fy, fz]);
        let reference = brute_force_pairs(&cell, &positions, &radii, skin);
        let mut list = NeighborList::new(skin);
        list.set_brute_force_below(0);
        list.build(&cell, &positions, &radii);
        prop_assert_eq!(list.pairs(), reference.as_slice());
        // default strategy (O(N²) below the threshold) gives the same list
        let mut default = NeighborList::new(skin);
        default.build(&cell, &positions, &radii);
        prop_assert_eq!(default.pairs(), reference.as_slice());
        check_against_core(&cell, &positions, &radii, skin, list.pairs());
        // rebuilding in the same buffers after a different scene gives the same list again
        let (c2, p2, r2, _) = scene(seed ^ 1, n / 2 + 3, r_lo, spread, skin_frac, [fz, fx, fy]);
        list.build(&c2, &p2, &r2);
        list.build(&cell, &positions, &radii);
        prop_assert_eq!(list.pairs(), reference.as_slice());
    }

    #[test]
    fn large_grids_equal_brute_force(
        seed in any::<u64>(),
        n in 0usize..1500,
        r_lo in 1e-4..1.0f64,
        spread in prop_oneof![Just(0.0), 0.0..0.5f64],
        skin_frac in 0.0..0.5f64,
        // at least 5 bins per axis: the path with per-run image shifts
        fx in 4.9..10.0f64, fy in 4.9..10.0f64, fz in 4.9..10.0f64,
    ) {
        let (cell, positions, radii, skin) = scene(seed, n, r_lo, spread, skin_frac, [fx, fy, fz]);
        let reference = brute_force_pairs(&cell, &positions, &radii, skin);
        let mut list = NeighborList::new(skin);
        list.set_brute_force_below(0);
        list.build(&cell, &positions, &radii);
        prop_assert_eq!(list.pairs(), reference.as_slice());
        check_against_core(&cell, &positions, &radii, skin, list.pairs());
    }

    #[test]
    fn no_contact_escapes_when_no_rebuild_is_requested(
        seed in any::<u64>(),
        n in 2usize..300,
        r_lo in 1e-4..1.0f64,
        spread in prop_oneof![Just(0.0), 0.0..1.0f64],
        skin_frac in 0.02..0.6f64,
        fx in 2.0..8.0f64, fy in 2.0..8.0f64, fz in 2.0..8.0f64,
        move_frac in 0.0..1.3f64,
        strain_frac in prop_oneof![Just(0.0), 0.0..1.5f64],
        twins in any::<bool>(),
    ) {
        let (cell0, mut p0, radii, skin) = scene(seed, n, r_lo, spread, skin_frac, [fx, fy, fz]);
        if twins {
            // every odd grain just outside the cutoff of the previous one, in a random
            // direction: the hardest case for the criterion
            let mut rng = Rng::new(seed.wrapping_add(3));
            for k in (1..n).step_by(2) {
                let dir = DVec3::new(rng.normal(), rng.normal(), rng.normal());
                let dir = dir.normalize_or(DVec3::X);
                let c = radii[k - 1] + radii[k] + skin;
                p0[k] = cell0.wrap(p0[k - 1] + dir * c * (1.0 + 1e-6));
            }
        }
        let mut list = NeighborList::new(skin);
        list.set_brute_force_below(0);
        list.build(&cell0, &p0, &radii);
        let p0: Vec<DVec3> = p0.iter().map(|p| cell0.wrap(*p)).collect();

        // random small strain of the cell (either sign per axis), positions follow affinely
        let mut rng = Rng::new(seed.wrapping_add(7));
        let eps_scale = strain_frac * skin / max_cutoff(&radii, skin);
        let ratio = DVec3::new(
            1.0 + eps_scale * (2.0 * rng.uniform() - 1.0),
            1.0 + eps_scale * (2.0 * rng.uniform() - 1.0),
            1.0 + eps_scale * (2.0 * rng.uniform() - 1.0),
        );
        let cell = Cell::new(cell0.lengths * ratio);
        // plus random displacements of magnitude up to move_frac · skin/2
        let mut max_move = 0.0_f64;
        let moved: Vec<DVec3> = p0
            .iter()
            .map(|p| {
                let dir = DVec3::new(rng.normal(), rng.normal(), rng.normal()).normalize_or_zero();
                let m = move_frac * 0.5 * skin * rng.uniform();
                max_move = max_move.max(m);
                cell.wrap(*p * ratio + dir * m)
            })
            .collect();

        let rebuild = list.needs_rebuild(&cell, &moved);
        if !rebuild {
            let contacts = brute_force_pairs(&cell, &moved, &radii, 0.0);
            for c in &contacts {
                let listed = list.pairs().binary_search(c).is_ok();
                prop_assert!(listed, "contact {:?} not in the list", c);
            }
        }
        // without strain the criterion is exactly "someone moved more than skin/2"
        if strain_frac == 0.0 && max_move > 0.5 * skin * (1.0 + 1e-9) {
            prop_assert!(rebuild);
        }
        if strain_frac == 0.0 && max_move < 0.5 * skin * (1.0 - 1e-9) {
            prop_assert!(!rebuild);
        }
    }
}

/// The rebuild criterion as first written (one grain at a time, `round` for the minimum image):
/// the reference the blocked, branch-free [`NeighborList::needs_rebuild`] must agree with.
fn needs_rebuild_reference(list: &NeighborList, cell: &Cell, positions: &[DVec3]) -> bool {
    let Some((cell0, p0)) = list.reference() else {
        return true;
    };
    if positions.len() != p0.len() {
        return true;
    }
    let (l, l0) = (cell.lengths, cell0.lengths);
    let ratio = l / l0;
    if !(ratio.is_finite() && ratio.min_element() > 0.0) {
        return true;
    }
    let shrink = (1.0 - ratio.min_element()).max(0.0);
    let cutoff = list.stats().max_cutoff;
    let margin = 64.0 * f64::EPSILON * (l.max_element() + cutoff.abs());
    let allowed = 0.5 * (list.skin() - shrink * cutoff - margin);
    if allowed.is_nan() || allowed < 0.0 {
        return true;
    }
    let (inv_l, inv_l0) = (1.0 / l, 1.0 / l0);
    positions.iter().zip(p0).any(|(r, r0)| {
        let ds = *r * inv_l - *r0 * inv_l0;
        let u = l * DVec3::new(
            ds.x - ds.x.round(),
            ds.y - ds.y.round(),
            ds.z - ds.z.round(),
        );
        let u2 = u.length_squared();
        u2 > allowed * allowed || u2.is_nan()
    })
}

proptest! {
    #[test]
    fn needs_rebuild_equals_the_one_grain_at_a_time_criterion(
        seed in any::<u64>(),
        n in 1usize..400,
        skin_frac in prop_oneof![Just(0.0), 0.0..3.0f64],
        move_frac in prop_oneof![0.0..1.2f64, 0.99..1.01f64],
        strain in prop_oneof![Just(0.0), -0.05..0.05f64],
        wild in 0u32..8,
    ) {
        let (cell0, p0, radii, skin) = scene(seed, n, 1e-3, 0.3, skin_frac, [5.0, 6.0, 7.0]);
        let mut list = NeighborList::new(skin);
        list.build(&cell0, &p0, &radii);
        let mut rng = Rng::new(seed ^ 0x5eed);
        let cell = Cell::new(cell0.lengths * (1.0 + strain));
        let mut moved: Vec<DVec3> = list
            .reference()
            .unwrap()
            .1
            .iter()
            .map(|p| {
                let dir = DVec3::new(rng.normal(), rng.normal(), rng.normal()).normalize_or_zero();
                cell.wrap(*p * (1.0 + strain) + dir * move_frac * 0.5 * skin * rng.uniform())
            })
            .collect();
        // now and then a grain not wrapped, far away, exactly half a cell off, or NaN
        if n > 0 {
            let k = rng.below(n as u64) as usize;
            let l = cell.lengths;
            match wild {
                1 => moved[k] += l * 3.0,
                2 => moved[k] += l * 0.5,
                3 => moved[k] += DVec3::splat(1e17),
                4 => moved[k].y = f64::NAN,
                5 => moved[k] -= l * 1e5,
                _ => {}
            }
        }
        prop_assert_eq!(
            list.needs_rebuild(&cell, &moved),
            needs_rebuild_reference(&list, &cell, &moved)
        );
    }
}
