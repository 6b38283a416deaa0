//! The linked-cell pipeline behind [`crate::NeighborList::build`]: binning, the half-stencil
//! search, and the sort of the accepted pairs into `(i, j)` order, serial or split into rayon
//! tasks (see the crate docs, "Linked cells" and "Parallel build").

use crate::{min_image_d2, within};
use glam::DVec3;
use rayon::prelude::*;

/// Most rayon tasks a build is split into (the per-task scratch is kept between builds).
pub(crate) const MAX_TASKS: usize = 64;

/// Fewest grains per task of a parallel build (smaller tasks cost more than they save).
pub(crate) const MIN_GRAINS_PER_TASK: usize = 512;

/// A grain as stored in bin order: wrapped position and radius `[x, y, z, R]` (32 bytes).
pub(crate) type Binned = [f64; 4];

/// Scratch buffers of the linked-cell build, kept between builds so that a warm rebuild does not
/// allocate. Cloning a list gives it fresh (empty) scratch: nothing in here outlives a build.
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    /// `bin_start[b]..bin_start[b + 1]` are the slots of bin `b` in `binned` / `index`.
    pub bin_start: Vec<u32>,
    /// Flat bin index of each grain (serial build).
    pub grain_bin: Vec<u32>,
    /// Wrapped positions and radii in bin order.
    pub binned: Vec<Binned>,
    /// Grain index of each slot of `binned`.
    pub index: Vec<u32>,
    /// Per-grain cursors of the counting sort of the pairs.
    pub cursor: Vec<u32>,
    /// Parallel build, `[c · T + t]`: `[grain, bin]` of the grains of grain chunk `c` whose bin
    /// belongs to task `t`.
    pub outboxes: Vec<Vec<[u32; 2]>>,
    /// Parallel build, per task: bin cursors of its local counting sort.
    pub hists: Vec<Vec<u32>>,
    /// Accepted pairs `[a, b]` (unordered) of each task's search, a prefix of each buffer.
    pub raws: Vec<Vec<[u32; 2]>>,
    /// Parallel build, `[t · T + u]`: pairs `[min, max]` found by task `t` whose first index
    /// lies in the index range of task `u`.
    pub buckets: Vec<Vec<[u32; 2]>>,
}

impl Clone for Scratch {
    fn clone(&self) -> Self {
        Self::default()
    }
}

/// Split `s` at the increasing offsets `bounds` (`bounds[0] = 0`, last = `s.len()`) into
/// `bounds.len() − 1` consecutive slices, without allocating (unused entries are empty).
pub(crate) fn split_at_bounds<'a, T>(mut s: &'a mut [T], bounds: &[usize]) -> [&'a mut [T]; MAX_TASKS] {
    let mut out: [&'a mut [T]; MAX_TASKS] = std::array::from_fn(|_| Default::default());
    for (k, w) in bounds.windows(2).enumerate() {
        let (head, tail) = std::mem::take(&mut s).split_at_mut(w[1] - w[0]);
        out[k] = head;
        s = tail;
    }
    out
}

/// A monotone map of `0..n` onto `0..tasks` in nearly equal consecutive ranges, by a
/// multiplication (no division per item).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Ranges {
    mul: u64,
    last: usize,
}

impl Ranges {
    pub fn new(n: usize, tasks: usize) -> Self {
        Self {
            mul: ((tasks as u64) << 32) / (n.max(1) as u64),
            last: tasks - 1,
        }
    }

    /// The range of item `x` (`x < n ≤ u32::MAX`).
    #[inline(always)]
    pub fn of(&self, x: usize) -> usize {
        (((x as u64 * self.mul) >> 32) as usize).min(self.last)
    }

    /// `bounds[t]` = first item of range `t`, `bounds[tasks] = n` (length `tasks + 1`).
    pub fn bounds(&self, n: usize, out: &mut [usize]) {
        for (t, b) in out.iter_mut().enumerate() {
            // first x with of(x) >= t (monotone, so a binary search)
            let (mut lo, mut hi) = (0usize, n);
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if self.of(mid) < t { lo = mid + 1 } else { hi = mid }
            }
            *b = lo;
        }
        if let Some(b) = out.last_mut() {
            *b = n;
        }
    }
}

/// The bin grid and the grains sorted into it, as read by the search.
pub(crate) struct Grid<'a> {
    pub dims: [usize; 3],
    pub l: DVec3,
    pub half: DVec3,
    pub skin: f64,
    /// Every axis has at least 5 bins: the image shift of each run of slots is known from the
    /// bins (see the crate docs); otherwise every separation goes through the fold.
    pub shifted: bool,
    pub bin_start: &'a [u32],
    pub binned: &'a [Binned],
    pub index: &'a [u32],
}

/// A run of consecutive slots `k0..k1` of the sorted arrays, with the periodic image shift to
/// add to the separations of its grains.
#[derive(Debug, Clone, Copy, Default)]
struct Run {
    k0: usize,
    k1: usize,
    shift: [f64; 3],
    /// The shift is zero: the kernel skips the additions (`x + 0 = x` but for the sign of a
    /// zero, which the square does not see).
    plain: bool,
}

/// Search the bins `b_lo..b_hi`: every pair with at least one grain in these bins whose other
/// grain is in a neighbour bin of higher index (or the same bin) is judged once; accepted pairs
/// `[a, b]` (unordered) are written to `raw[..m]`, `m` returned. `raw` only grows.
pub(crate) fn search(g: &Grid, b_lo: usize, b_hi: usize, raw: &mut Vec<[u32; 2]>) -> usize {
    let [nx, ny, nz] = g.dims;
    if b_lo >= b_hi {
        return 0;
    }
    let (l, half, skin) = (g.l, g.half, g.skin);
    let (bin_start, binned, index) = (g.bin_start, g.binned, g.index);
    let shifted = g.shifted;
    let mut m = 0usize;
    // interior bins (no wrap): the 13 forward bins are 5 fixed runs of slots
    let forward_rows = [nx, nx * ny.saturating_sub(1), nx * ny, nx * (ny + 1)];
    let mut runs = [Run::default(); 18];
    let slots = |b0: usize, b1: usize, shift: [f64; 3]| Run {
        k0: bin_start[b0] as usize,
        k1: bin_start[b1] as usize,
        shift,
        plain: shift == [0.0; 3],
    };
    let (mut bx, mut by, mut bz) = (b_lo % nx, (b_lo / nx) % ny, b_lo / (nx * ny));
    for b in b_lo..b_hi {
        let (s0, s1) = (bin_start[b] as usize, bin_start[b + 1] as usize);
        if s0 < s1 {
            let mut nr = 0;
            let interior = shifted
                && bx >= 1
                && bx + 1 < nx
                && by >= 1
                && by + 1 < ny
                && bz >= 1
                && bz + 1 < nz;
            if interior {
                runs[0] = slots(b + 1, b + 2, [0.0; 3]);
                for (q, off) in forward_rows.iter().enumerate() {
                    runs[q + 1] = slots(b + off - 1, b + off + 2, [0.0; 3]);
                }
                nr = 5;
            } else {
                let row = by + ny * bz;
                let (zs, nzs) = axis_neighbours(bz, nz);
                let (ys, nys) = axis_neighbours(by, ny);
                let (xs, nxs) = axis_neighbours(bx, nx);
                let sh = |b: usize, b2: usize, n: usize, l: f64| {
                    if shifted { image_shift(b, b2, n, l) } else { 0.0 }
                };
                for &x2 in &xs[..nxs] {
                    if x2 > bx {
                        let b2 = x2 + nx * row;
                        runs[nr] = slots(b2, b2 + 1, [sh(bx, x2, nx, l.x), 0.0, 0.0]);
                        nr += 1;
                    }
                }
                let (xr, nxr) = x_ranges(bx, nx);
                for &z2 in &zs[..nzs] {
                    let sz = sh(bz, z2, nz, l.z);
                    for &y2 in &ys[..nys] {
                        let row2 = y2 + ny * z2;
                        if row2 <= row {
                            continue;
                        }
                        let sy = sh(by, y2, ny, l.y);
                        for &(lo, hi) in &xr[..nxr] {
                            let sx = sh(bx, lo, nx, l.x);
                            runs[nr] = slots(lo + nx * row2, hi + nx * row2, [sx, sy, sz]);
                            nr += 1;
                        }
                    }
                }
            }
            let runs = &runs[..nr];
            let total: usize = runs.iter().map(|r| r.k1 - r.k0).sum();
            let cnt = s1 - s0;
            // room for every candidate of this bin (written before being judged)
            let need = m + cnt * (cnt - 1) / 2 + cnt * total;
            if raw.len() < need {
                raw.resize(need.max(2 * raw.len()), [0, 0]);
            }
            let out = raw.as_mut_slice();
            for k in s0..s1 {
                let (gi, ik) = (binned[k], index[k]);
                let (own, own_idx) = (&binned[k + 1..s1], &index[k + 1..s1]);
                if shifted {
                    m = scan_plain(gi, ik, own, own_idx, skin, out, m);
                    for r in runs {
                        let (cand, idx) = (&binned[r.k0..r.k1], &index[r.k0..r.k1]);
                        m = if r.plain {
                            scan_plain(gi, ik, cand, idx, skin, out, m)
                        } else {
                            scan_shifted(gi, ik, cand, idx, r.shift, skin, out, m)
                        };
                    }
                } else {
                    m = scan_folded(gi, ik, own, own_idx, l, half, skin, out, m);
                    for r in runs {
                        let (cand, idx) = (&binned[r.k0..r.k1], &index[r.k0..r.k1]);
                        m = scan_folded(gi, ik, cand, idx, l, half, skin, out, m);
                    }
                }
            }
        }
        bx += 1;
        if bx == nx {
            bx = 0;
            by += 1;
            if by == ny {
                by = 0;
                bz += 1;
            }
        }
    }
    m
}

/// Test grain `gi` (index `ik`) against the candidates `cand` (indices `idx`), writing every
/// candidate pair as `[ik, j]` at `out[m]` and advancing `m` only for accepted ones
/// (branch-free). Separations are `p_j − p_i`, no image shift.
#[inline(always)]
fn scan_plain(
    gi: Binned,
    ik: u32,
    cand: &[Binned],
    idx: &[u32],
    skin: f64,
    out: &mut [[u32; 2]],
    mut m: usize,
) -> usize {
    let idx = &idx[..cand.len()];
    for (c, &j) in cand.iter().zip(idx) {
        let dx = c[0] - gi[0];
        let dy = c[1] - gi[1];
        let dz = c[2] - gi[2];
        let d2 = dx * dx + dy * dy + dz * dz;
        out[m] = [ik, j];
        m += within(d2, gi[3] + c[3] + skin) as usize;
    }
    m
}

/// As [`scan_plain`] with separations `(p_j − p_i) + shift`, the known minimum-image shift of
/// the run (`d + (∓L)` is bit-identical to the fold's `d ∓ L`).
#[inline(always)]
fn scan_shifted(
    gi: Binned,
    ik: u32,
    cand: &[Binned],
    idx: &[u32],
    shift: [f64; 3],
    skin: f64,
    out: &mut [[u32; 2]],
    mut m: usize,
) -> usize {
    let idx = &idx[..cand.len()];
    for (c, &j) in cand.iter().zip(idx) {
        let dx = (c[0] - gi[0]) + shift[0];
        let dy = (c[1] - gi[1]) + shift[1];
        let dz = (c[2] - gi[2]) + shift[2];
        let d2 = dx * dx + dy * dy + dz * dz;
        out[m] = [ik, j];
        m += within(d2, gi[3] + c[3] + skin) as usize;
    }
    m
}

/// As [`scan_plain`], with the minimum-image fold of [`min_image_d2`] (small grids).
#[inline(always)]
fn scan_folded(
    gi: Binned,
    ik: u32,
    cand: &[Binned],
    idx: &[u32],
    l: DVec3,
    half: DVec3,
    skin: f64,
    out: &mut [[u32; 2]],
    mut m: usize,
) -> usize {
    let idx = &idx[..cand.len()];
    let pi = DVec3::new(gi[0], gi[1], gi[2]);
    for (c, &j) in cand.iter().zip(idx) {
        let d2 = min_image_d2(pi, DVec3::new(c[0], c[1], c[2]), l, half);
        out[m] = [ik, j];
        m += within(d2, gi[3] + c[3] + skin) as usize;
    }
    m
}

/// Image shift (0 or ∓L) that the minimum-image fold applies to a grain of bin `b2` seen from
/// bin `b` along an axis of `n ≥ 5` bins of total length `l`, for neighbour bins (`b2` within
/// one bin of `b`, periodically; for the x runs `b2` is the first bin of the run).
#[inline(always)]
fn image_shift(b: usize, b2: usize, n: usize, l: f64) -> f64 {
    if b == 0 && b2 + 1 == n {
        -l // the neighbour sits near L, seen from near 0: d ≈ L − ..., folded to d − L
    } else if b + 1 == n && b2 == 0 {
        l
    } else {
        0.0
    }
}

/// Distinct neighbour bins (b − 1, b, b + 1 periodically) along an axis with `n` bins.
#[inline(always)]
pub(crate) fn axis_neighbours(b: usize, n: usize) -> ([usize; 3], usize) {
    match n {
        1 => ([0, 0, 0], 1),
        2 => ([0, 1, 0], 2),
        _ => (
            [
                if b == 0 { n - 1 } else { b - 1 },
                b,
                if b + 1 == n { 0 } else { b + 1 },
            ],
            3,
        ),
    }
}

/// The same along x, as at most two contiguous ranges `[lo, hi)` of bins (bins of a row are
/// contiguous in the sorted arrays, so each range is one contiguous run of grains).
#[inline(always)]
pub(crate) fn x_ranges(b: usize, n: usize) -> ([(usize, usize); 2], usize) {
    match n {
        1 | 2 => ([(0, n), (0, 0)], 1),
        _ if b == 0 => ([(0, 2), (n - 1, n)], 2),
        _ if b + 1 == n => ([(0, 1), (n - 2, n)], 2),
        _ => ([(b - 1, b + 2), (0, 0)], 1),
    }
}

/// Counting sort of the pairs whose first index lies in `lo..lo + starts.len()` into `out`
/// (which receives exactly those pairs, `out[0]` being global slot `base`), sorted by `(i, j)`.
///
/// `sources` yields the slices holding these pairs, as `[a, b]` in either order. On return
/// `starts[i − lo]` is the global offset of grain `i`'s first pair and `cursor[i − lo]` the end.
pub(crate) fn sort_range<'s>(
    sources: impl Iterator<Item = &'s [[u32; 2]]> + Clone,
    lo: usize,
    base: usize,
    starts: &mut [u32],
    cursor: &mut [u32],
    out: &mut [[u32; 2]],
) {
    starts.fill(0);
    for src in sources.clone() {
        for p in src {
            starts[p[0].min(p[1]) as usize - lo] += 1;
        }
    }
    let mut running = base as u32;
    for s in starts.iter_mut() {
        let c = *s;
        *s = running;
        running += c;
    }
    cursor.copy_from_slice(starts);
    for src in sources {
        for p in src {
            let (i, j) = (p[0].min(p[1]), p[0].max(p[1]));
            let c = &mut cursor[i as usize - lo];
            out[*c as usize - base] = [i, j];
            *c += 1;
        }
    }
    for (&s, &e) in starts.iter().zip(cursor.iter()) {
        let seg = &mut out[s as usize - base..e as usize - base];
        sort_by_second(seg);
    }
}

/// Sort a grain's partners by `j` (insertion sort for the usual handful, else the library).
#[inline(always)]
fn sort_by_second(seg: &mut [[u32; 2]]) {
    if seg.len() > 24 {
        seg.sort_unstable_by_key(|p| p[1]);
        return;
    }
    for a in 1..seg.len() {
        let x = seg[a];
        let mut b = a;
        while b > 0 && seg[b - 1][1] > x[1] {
            seg[b] = seg[b - 1];
            b -= 1;
        }
        seg[b] = x;
    }
}
