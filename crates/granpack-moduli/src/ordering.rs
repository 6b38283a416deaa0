//! Geometric nested dissection: recursive coordinate bisection of the grains in the periodic
//! cell, separators numbered last.

use glam::DVec3;

const LEAF: usize = 48;

/// Order the grains: recursive bisection at the median along the longest extent of the current
/// subset; the separator is the smaller of the two boundary layers (grains of one half touching
/// the other half, periodic wrap-around contacts included), numbered after both halves.
pub(crate) fn nested_dissection(positions: &[DVec3], neighbours: &[Vec<usize>]) -> Vec<usize> {
    let n = positions.len();
    let mut stamp = vec![(0u32, 0u8); n];
    let mut counter = 0u32;
    let mut out = Vec::with_capacity(n);
    let mut grains: Vec<usize> = (0..n).collect();
    recurse(
        &mut grains,
        positions,
        neighbours,
        &mut stamp,
        &mut counter,
        &mut out,
    );
    out
}

fn recurse(
    grains: &mut [usize],
    positions: &[DVec3],
    neighbours: &[Vec<usize>],
    stamp: &mut [(u32, u8)],
    counter: &mut u32,
    out: &mut Vec<usize>,
) {
    if grains.len() <= LEAF {
        out.extend_from_slice(grains);
        return;
    }
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    for &g in grains.iter() {
        lo = lo.min(positions[g]);
        hi = hi.max(positions[g]);
    }
    let ext = hi - lo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = grains.len() / 2;
    grains.select_nth_unstable_by(mid, |&a, &b| {
        positions[a][axis].total_cmp(&positions[b][axis])
    });
    *counter += 1;
    let c = *counter;
    for (t, &g) in grains.iter().enumerate() {
        stamp[g] = (c, if t < mid { 1 } else { 2 });
    }
    let touches = |g: usize, other: u8, stamp: &[(u32, u8)]| {
        neighbours[g]
            .iter()
            .any(|&h| stamp[h].0 == c && stamp[h].1 == other)
    };
    let bound_a = grains[..mid]
        .iter()
        .filter(|&&g| touches(g, 2, stamp))
        .count();
    let bound_b = grains[mid..]
        .iter()
        .filter(|&&g| touches(g, 1, stamp))
        .count();
    let (sep_side, other) = if bound_a <= bound_b {
        (1u8, 2u8)
    } else {
        (2, 1)
    };
    let mut sep = Vec::new();
    let mut a = Vec::with_capacity(mid);
    let mut b = Vec::with_capacity(grains.len() - mid);
    for &g in grains.iter() {
        let side = stamp[g].1;
        if side == sep_side && touches(g, other, stamp) {
            sep.push(g);
        } else if side == 1 {
            a.push(g);
        } else {
            b.push(g);
        }
    }
    recurse(&mut a, positions, neighbours, stamp, counter, out);
    recurse(&mut b, positions, neighbours, stamp, counter, out);
    out.extend_from_slice(&sep);
}
