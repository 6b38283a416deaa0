//! The linked-cell pipeline behind [`crate::NeighborList::build`]: the bin grid, the
//! half-stencil search, and the sort of the accepted pairs into `(i, j)` order, on the calling
//! thread or split into rayon tasks (see the crate docs, "Linked cells" and "Parallel build").

use crate::{min_image_d2, within};
use glam::DVec3;

/// Most rayon tasks a build is split into (the per-task scratch is kept between builds).
pub(crate) const MAX_TASKS: usize = 64;

/// Fewest grains per task of a parallel build (smaller tasks cost more than they save).
pub(crate) const MIN_GRAINS_PER_TASK: usize = 512;

/// Fine bins per coarse bin along x on the row grid (see [`Grid`]).
pub(crate) const FINE: usize = 4;

/// A grain as stored in bin order: wrapped position and radius `[x, y, z, R]`, and its index
/// in the high half of `key` (`id << 32`), so that a candidate pair is stored as one `u64`
/// `key_j | id_i` (see [`Found`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Slot {
    pub p: [f64; 4],
    pub key: u64,
}

impl Slot {
    pub fn new(p: [f64; 4], id: u32) -> Self {
        Self {
            p,
            key: (id as u64) << 32,
        }
    }
}

/// The two grain indices of a stored candidate pair `id_j << 32 | id_i`, as `[min, max]`.
#[inline(always)]
pub(crate) fn unpack(v: u64) -> [u32; 2] {
    let (a, b) = (v as u32, (v >> 32) as u32);
    [a.min(b), a.max(b)]
}

/// Scratch buffers of the linked-cell build, kept between builds so that a warm rebuild does not
/// allocate. Cloning a list gives it fresh (empty) scratch: nothing in here outlives a build.
#[derive(Debug, Default)]
pub(crate) struct Scratch {
    /// `bin_start[b]..bin_start[b + 1]` are the slots of bin `b` in `slots`.
    pub bin_start: Vec<u32>,
    /// Flat bin index of each grain (serial build).
    pub grain_bin: Vec<u32>,
    /// The grains in bin order.
    pub slots: Vec<Slot>,
    /// Per-grain cursors of the counting sort of the pairs.
    pub cursor: Vec<u32>,
    /// Serial build: pair counts (then cursors) by second index, and the pairs sorted by it.
    pub by_j: Vec<u32>,
    pub tmp: Vec<[u32; 2]>,
    /// Parallel build, `[c · T + t]`: `[grain, bin]` of the grains of grain chunk `c` whose bin
    /// belongs to task `t`.
    pub outboxes: Vec<Vec<[u32; 2]>>,
    /// Parallel build, per task: bin cursors of its local counting sort, then its counts by
    /// second index in the sort of its pairs.
    pub hists: Vec<Vec<u32>>,
    /// Accepted pairs of each task's search (see [`Found`]).
    pub raws: Vec<Vec<u64>>,
    /// Parallel build, `[t · T + u]`: pairs `[min, max]` found by task `t` whose first index
    /// lies in the index range of task `u`.
    pub buckets: Vec<Vec<[u32; 2]>>,
    /// Parallel build, per task: the pairs of its index range sorted by second index.
    pub tmps: Vec<Vec<[u32; 2]>>,
}

impl Clone for Scratch {
    fn clone(&self) -> Self {
        Self::default()
    }
}

/// Split `s` at the increasing offsets `bounds` (`bounds[0] = 0`, last = `s.len()`) into
/// `bounds.len() − 1` consecutive slices, without allocating (unused entries are empty).
pub(crate) fn split_at_bounds<'a, T>(
    mut s: &'a mut [T],
    bounds: &[usize],
) -> [&'a mut [T]; MAX_TASKS] {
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

    /// `out[t]` = first item of range `t`, `out[tasks] = n` (`out` has length `tasks + 1`).
    pub fn bounds(&self, n: usize, out: &mut [usize]) {
        for (t, b) in out.iter_mut().enumerate() {
            // first x with of(x) >= t (monotone, so a binary search)
            let (mut lo, mut hi) = (0usize, n);
            while lo < hi {
                let mid = lo + (hi - lo) / 2;
                if self.of(mid) < t {
                    lo = mid + 1
                } else {
                    hi = mid
                }
            }
            *b = lo;
        }
        if let Some(b) = out.last_mut() {
            *b = n;
        }
    }
}

/// The bin grid: `dims = [n_x, n_y, n_z]` bins, x fastest.
///
/// * Row grid (`rows == true`, every coarse axis has at least 5 bins): the coarse bins of edge
///   `≥ cutoff` along x are cut into [`FINE`] fine bins, so `dims[0] = FINE · n_x`; a row
///   (fixed y and z bin) is a contiguous run of slots sorted by fine x bin. A grain meets the
///   rest of its own row up to `FINE` fine bins ahead and, in each of the 4 forward neighbour
///   rows, the grains within `FINE` fine bins of its own: 5 contiguous runs of slots (6 or 7
///   near the x faces), each with the minimum-image shift that the fold would apply.
/// * Coarse grid (otherwise): bins of edge `≥ cutoff` and the 26-neighbour stencil, every
///   separation folded.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Dims {
    pub dims: [usize; 3],
    pub rows: bool,
}

impl Dims {
    pub fn new(coarse: [usize; 3]) -> Self {
        if coarse.iter().all(|&n| n >= 5) {
            Self {
                dims: [FINE * coarse[0], coarse[1], coarse[2]],
                rows: true,
            }
        } else {
            Self {
                dims: coarse,
                rows: false,
            }
        }
    }

    pub fn count(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Bins per unit length along each axis.
    pub fn scale(&self, lengths: DVec3) -> DVec3 {
        let [nx, ny, nz] = self.dims;
        DVec3::new(nx as f64, ny as f64, nz as f64) / lengths
    }

    /// Flat bin of a wrapped position: `floor(x n / L)` per axis, clamped (NaN and negative
    /// lengths map to bin 0 through the saturating cast).
    #[inline(always)]
    pub fn bin_of(&self, p: DVec3, scale: DVec3) -> usize {
        let [nx, ny, nz] = self.dims;
        let s = p * scale;
        bin_1d(s.x, nx) + nx * (bin_1d(s.y, ny) + ny * bin_1d(s.z, nz))
    }
}

/// `floor(s)` clamped to `0..n` (NaN and negative values give 0), by a 32-bit conversion
/// (cheaper than a saturating conversion to `usize`); `n ≤ i32::MAX`.
#[inline(always)]
pub(crate) fn bin_1d(s: f64, n: usize) -> usize {
    (s as i32).clamp(0, n as i32 - 1) as usize
}

/// The bin grid and the grains sorted into it, as read by the search.
pub(crate) struct Grid<'a> {
    pub dims: Dims,
    pub l: DVec3,
    pub half: DVec3,
    pub skin: f64,
    /// Largest cutoff `2 R_max + skin`.
    pub cutoff: f64,
    pub bin_start: &'a [u32],
    pub slots: &'a [Slot],
}

/// Where accepted pairs are written: `put(q, v)` stores pair `v` at local position `q`.
trait Sink {
    fn put(&mut self, q: usize, v: u64);
}

/// Window size of the fast sink (partners of one grain never exceed it in practice; a grain
/// with more candidates uses the checked sink).
const WINDOW: usize = 1 << 14;

impl Sink for [u64; WINDOW] {
    #[inline(always)]
    fn put(&mut self, q: usize, j: u64) {
        // q < WINDOW by construction; the mask only lets the compiler drop the bounds check
        self[q & (WINDOW - 1)] = j;
    }
}

impl Sink for [u64] {
    #[inline(always)]
    fn put(&mut self, q: usize, j: u64) {
        self[q] = j;
    }
}

/// Search modes (see [`Judge`]).
const GENERAL: u8 = 0;
const POSITIVE: u8 = 1;
const MONO: u8 = 2;

/// The acceptance test of [`within`] for a pair of radii `ri`, `rj`: with `POSITIVE` every
/// cutoff is known to be positive (all radii `> 0`, `skin ≥ 0`), so the `cutoff > 0` half is
/// skipped; with `MONO` every cutoff is the same and its square `c2` is given (same answer).
#[inline(always)]
fn judge<const MODE: u8>(d2: f64, ri: f64, rj: f64, skin: f64, c2: f64) -> bool {
    match MODE {
        MONO => d2 < c2,
        POSITIVE => {
            let c = ri + rj + skin;
            d2 < c * c
        }
        _ => within(d2, ri + rj + skin),
    }
}

/// How a search judges a candidate: `Mono(c²)` when every grain has the same radius `R` and
/// `c = (R + R) + skin > 0` (the same value the general test computes for every pair), else the
/// general test with or without its positivity check.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Judge {
    Mono(f64),
    Positive,
    General,
}

/// Test grain `gi` against the candidates `cand`: each candidate index is written at `out[q]`
/// and `q` advanced only for accepted ones (branch-free). Separations are `(p_j − p_i) + shift`
/// with `SHIFT` (the known minimum-image shift of the run: `d + (∓L)` is bit-identical to the
/// fold's `d ∓ L`), `p_j − p_i` without.
#[inline(always)]
fn scan<S: Sink + ?Sized, const MODE: u8, const SHIFT: bool>(
    gi: [f64; 4],
    ik: u64,
    cand: &[Slot],
    shift: [f64; 3],
    skin: f64,
    c2: f64,
    out: &mut S,
    mut q: usize,
) -> usize {
    for c in cand {
        let c4 = c.p;
        let (mut dx, mut dy, mut dz) = (c4[0] - gi[0], c4[1] - gi[1], c4[2] - gi[2]);
        if SHIFT {
            dx += shift[0];
            dy += shift[1];
            dz += shift[2];
        }
        let d2 = dx * dx + dy * dy + dz * dz;
        out.put(q, c.key | ik);
        q += judge::<MODE>(d2, gi[3], c4[3], skin, c2) as usize;
    }
    q
}

/// One candidate at a time, with the minimum-image fold of [`min_image_d2`] (coarse grids).
#[inline(always)]
fn scan_folded(
    gi: [f64; 4],
    ik: u64,
    g: &Grid,
    cand: &[Slot],
    out: &mut [u64],
    mut q: usize,
) -> usize {
    let (l, half, skin) = (g.l, g.half, g.skin);
    let pi = DVec3::new(gi[0], gi[1], gi[2]);
    for c in cand {
        let d2 = min_image_d2(pi, DVec3::new(c.p[0], c.p[1], c.p[2]), l, half);
        out[q] = c.key | ik;
        q += within(d2, gi[3] + c.p[3] + skin) as usize;
    }
    q
}

/// The accepted pairs of a search, each stored as `id_j << 32 | id_i` (in either order).
pub(crate) struct Found<'a> {
    pub raw: &'a [u64],
}

/// A set of pairs that can be walked (twice) by [`sort_range`].
pub(crate) trait Pairs {
    /// Call `f(i, j)` with `i < j` for every pair, in any order.
    fn each(&self, f: impl FnMut(u32, u32));
}

impl Pairs for Found<'_> {
    #[inline(always)]
    fn each(&self, mut f: impl FnMut(u32, u32)) {
        for &v in self.raw {
            let [i, j] = unpack(v);
            f(i, j);
        }
    }
}

/// The pairs `[i, j]` found by every task whose first index belongs to task `u`.
pub(crate) struct Buckets<'a> {
    /// `[t · tasks + u]`
    pub all: &'a [Vec<[u32; 2]>],
    pub tasks: usize,
    pub u: usize,
}

impl Pairs for Buckets<'_> {
    #[inline(always)]
    fn each(&self, mut f: impl FnMut(u32, u32)) {
        for t in 0..self.tasks {
            for p in &self.all[t * self.tasks + self.u] {
                f(p[0], p[1]);
            }
        }
    }
}

/// Search the bins `b_lo..b_hi` (whole rows on a row grid): every pair with one grain in
/// these bins and the other in a forward neighbour bin (or the same bin, later slot) is judged
/// once; the accepted pairs are written to `raw[..m]` (`raw` only grows), and `m` returned.
pub(crate) fn search(
    g: &Grid,
    b_lo: usize,
    b_hi: usize,
    raw: &mut Vec<u64>,
    judge: Judge,
) -> usize {
    if b_lo >= b_hi {
        return 0;
    }
    if g.dims.rows {
        let nx = g.dims.dims[0];
        let (r_lo, r_hi) = (b_lo / nx, b_hi / nx);
        match judge {
            Judge::Mono(c2) => search_rows::<MONO>(g, c2, r_lo, r_hi, raw),
            Judge::Positive => search_rows::<POSITIVE>(g, 0.0, r_lo, r_hi, raw),
            Judge::General => search_rows::<GENERAL>(g, 0.0, r_lo, r_hi, raw),
        }
    } else {
        search_coarse(g, b_lo, b_hi, raw)
    }
}

/// A forward neighbour row of the current row: its bin starts and image shifts along y and z.
#[derive(Debug, Clone, Copy)]
struct Row<'a> {
    bs: &'a [u32],
    sy: f64,
    sz: f64,
    shifted: bool,
}

/// The geometry of the row grid shared by every grain of a search.
struct RowGeom {
    nx: usize,
    lx: f64,
    /// Fine bins per unit length along x.
    sx: f64,
    /// Trimming radius (the largest cutoff plus a round-off margin) and its square.
    ct: f64,
    ct2: f64,
    skin: f64,
    /// The common squared cutoff in `MONO` mode.
    c2: f64,
}

/// `2⁵²`: for `0 ≤ v < 2³¹`, the low 32 bits of `(v + 2⁵²)` are `v` rounded to the nearest
/// integer (a conversion without the saturation code of `as`).
const TWO52: f64 = 4_503_599_627_370_496.0;

impl RowGeom {
    /// `v` rounded to an integer for `0 ≤ v < 2³¹` (callers only use it as a bound, widened by
    /// one fine bin, so the rounding direction does not matter).
    #[inline(always)]
    fn round(v: f64) -> isize {
        (v + TWO52).to_bits() as u32 as isize
    }

    /// A fine bin `≤ floor(x · sx)` for `x` in `(−L, 2L)` (one below at most), possibly negative.
    #[inline(always)]
    fn fine_lo(&self, x: f64) -> isize {
        Self::round((x + self.lx) * self.sx) - 1 - self.nx as isize
    }

    /// A fine bin `≥ floor(x · sx) + 1` for `x` in `(−L, 2L)` (one above at most), possibly
    /// `> n_x`.
    #[inline(always)]
    fn fine_hi(&self, x: f64) -> isize {
        Self::round((x + self.lx) * self.sx) + 1 - self.nx as isize
    }
}

/// Scan the candidates of grain `gi` in one row within fine bins `lo..hi` (`−n_x ≤ lo < hi ≤
/// 2 n_x`, `hi − lo ≤ n_x`), splitting at the x faces with the image shift there.
#[inline(always)]
fn scan_window<S: Sink + ?Sized, const MODE: u8>(
    gi: [f64; 4],
    ik: u64,
    slots: &[Slot],
    bs: &[u32],
    geo: &RowGeom,
    lo: isize,
    hi: isize,
    sy: f64,
    sz: f64,
    shifted: bool,
    out: &mut S,
    mut q: usize,
) -> usize {
    let n = geo.nx as isize;
    let run = |a: isize, b: isize| &slots[bs[a as usize] as usize..bs[b as usize] as usize];
    if lo >= 0 && hi <= n {
        let cand = run(lo, hi);
        return if shifted {
            scan::<S, MODE, true>(gi, ik, cand, [0.0, sy, sz], geo.skin, geo.c2, out, q)
        } else {
            scan::<S, MODE, false>(gi, ik, cand, [0.0; 3], geo.skin, geo.c2, out, q)
        };
    }
    let (mid_lo, mid_hi) = (lo.max(0), hi.min(n));
    if mid_lo < mid_hi {
        let cand = run(mid_lo, mid_hi);
        q = if shifted {
            scan::<S, MODE, true>(gi, ik, cand, [0.0, sy, sz], geo.skin, geo.c2, out, q)
        } else {
            scan::<S, MODE, false>(gi, ik, cand, [0.0; 3], geo.skin, geo.c2, out, q)
        };
    }
    if lo < 0 {
        // seen from near 0, the grains near L: d ≈ L − …, folded to d − L
        let cand = run(lo + n, n);
        q = scan::<S, MODE, true>(gi, ik, cand, [-geo.lx, sy, sz], geo.skin, geo.c2, out, q);
    } else if hi > n {
        let cand = run(0, hi - n);
        q = scan::<S, MODE, true>(gi, ik, cand, [geo.lx, sy, sz], geo.skin, geo.c2, out, q);
    }
    q
}

/// The candidates of the grain in slot `s` of a row: the rest of its own row up to the cutoff
/// ahead (`own`: the row's bin starts, `s1` its end), then, in each forward row not farther
/// than the cutoff, the fine bins within `±√(ct² − gap²)` along x (widened by one fine bin).
///
/// The position is finite and wrapped into `[0, L)`, and the windows stay within the ranges
/// [`scan_window`] accepts: `ct ≤ L/5` and `n_x ≥ 20` on a row grid.
#[inline(always)]
fn scan_grain<S: Sink + ?Sized, const MODE: u8>(
    g: &Grid,
    geo: &RowGeom,
    s: usize,
    own: &[u32],
    rows: &[Row; 4],
    gaps: ([f64; 2], f64),
    out: &mut S,
    mut q: usize,
) -> usize {
    let slots = g.slots;
    let gi = slots[s].p;
    let ik = slots[s].key >> 32;
    let n = geo.nx as isize;
    // own row: the slots after s up to x + ct, then across the x face
    let hi = geo.fine_hi(gi[0] + geo.ct);
    let end = own[hi.min(n) as usize] as usize;
    q = scan::<S, MODE, false>(
        gi,
        ik,
        &slots[s + 1..end],
        [0.0; 3],
        geo.skin,
        geo.c2,
        out,
        q,
    );
    if hi > n {
        let cand = &slots[own[0] as usize..own[(hi - n) as usize] as usize];
        q = scan::<S, MODE, true>(gi, ik, cand, [geo.lx, 0.0, 0.0], geo.skin, geo.c2, out, q);
    }
    // squared distances to the faces of the own bin (a face distance slightly negative by
    // round-off is harmless: the gap only ever shrinks)
    let ([y0, y1], z1) = gaps;
    let (gy_lo, gy_hi, gz_hi) = (gi[1] - y0, y1 - gi[1], z1 - gi[2]);
    let (gy_lo2, gy_hi2, gz_hi2) = (gy_lo * gy_lo, gy_hi * gy_hi, gz_hi * gz_hi);
    // forward rows (dy, dz): (+1, 0), (−1, +1), (0, +1), (+1, +1): the four windows first
    // (independent square roots, overlapped), then the scans
    let gap2 = [gy_hi2, gy_lo2 + gz_hi2, gz_hi2, gy_hi2 + gz_hi2];
    let (mut rem, mut lo, mut hi) = ([0.0; 4], [0isize; 4], [0isize; 4]);
    for k in 0..4 {
        rem[k] = geo.ct2 - gap2[k];
        let w = rem[k].max(0.0).sqrt();
        lo[k] = geo.fine_lo(gi[0] - w);
        hi[k] = geo.fine_hi(gi[0] + w);
    }
    for k in 0..4 {
        if rem[k] <= 0.0 {
            continue;
        }
        let r = &rows[k];
        q = scan_window::<S, MODE>(
            gi, ik, slots, r.bs, geo, lo[k], hi[k], r.sy, r.sz, r.shifted, out, q,
        );
    }
    q
}

/// The search on a row grid, rows `r_lo..r_hi` (see [`Dims`]).
#[inline(never)]
fn search_rows<const MODE: u8>(
    g: &Grid,
    c2: f64,
    r_lo: usize,
    r_hi: usize,
    raw: &mut Vec<u64>,
) -> usize {
    let [nx, ny, nz] = g.dims.dims;
    let l = g.l;
    let bin_start = g.bin_start;
    let (hy, hz) = (l.y / ny as f64, l.z / nz as f64);
    // a neighbour row is skipped, and the x windows are cut, with this radius: the largest
    // cutoff plus a margin for the round-off of the binning
    let ct = g.cutoff * (1.0 + 1e-9) + 16.0 * f64::EPSILON * l.max_element();
    let geo = RowGeom {
        nx,
        lx: l.x,
        sx: nx as f64 / l.x,
        ct,
        ct2: ct * ct,
        skin: g.skin,
        c2,
    };
    let mut m0 = 0usize; // start of the current window in `raw`
    let mut q = 0usize; // partners written in the current window
    if raw.len() < WINDOW {
        raw.resize(WINDOW, 0);
    }
    for row in r_lo..r_hi {
        let (by, bz) = (row % ny, row / ny);
        let base = nx * row;
        let own = &bin_start[base..=base + nx];
        let (s0, s1) = (own[0] as usize, own[nx] as usize);
        if s0 == s1 {
            continue;
        }
        // forward rows (dy, dz): (+1, 0), (−1, +1), (0, +1), (+1, +1)
        let up_y = if by + 1 == ny { 0 } else { by + 1 };
        let dn_y = if by == 0 { ny - 1 } else { by - 1 };
        let up_z = if bz + 1 == nz { 0 } else { bz + 1 };
        let sy_up = if by + 1 == ny { l.y } else { 0.0 };
        let sy_dn = if by == 0 { -l.y } else { 0.0 };
        let sz_up = if bz + 1 == nz { l.z } else { 0.0 };
        let mk = |y2: usize, z2: usize, sy: f64, sz: f64| {
            let b = nx * (y2 + ny * z2);
            Row {
                bs: &bin_start[b..=b + nx],
                sy,
                sz,
                shifted: sy != 0.0 || sz != 0.0,
            }
        };
        let rows = [
            mk(up_y, bz, sy_up, 0.0),
            mk(dn_y, up_z, sy_dn, sz_up),
            mk(by, up_z, 0.0, sz_up),
            mk(up_y, up_z, sy_up, sz_up),
        ];
        // every candidate of a grain of this row lies in these 5 rows
        let bound = (s1 - s0)
            + rows
                .iter()
                .map(|r| (r.bs[nx] - r.bs[0]) as usize)
                .sum::<usize>();
        let y0 = by as f64 * hy;
        let gaps = ([y0, y0 + hy], (bz + 1) as f64 * hz);
        for s in s0..s1 {
            let p = g.slots[s].p;
            if p[0].is_nan() || p[1].is_nan() || p[2].is_nan() {
                // in no pair (NaN is never within a cutoff): nothing to write
                continue;
            }
            if q + bound > WINDOW {
                m0 += q;
                q = 0;
            }
            let end = m0 + bound.max(WINDOW);
            if raw.len() < end {
                raw.resize(end.max(2 * raw.len()), 0);
            }
            if bound <= WINDOW {
                let win: &mut [u64; WINDOW] = (&mut raw[m0..m0 + WINDOW])
                    .try_into()
                    .expect("window of WINDOW slots");
                q = scan_grain::<_, MODE>(g, &geo, s, own, &rows, gaps, win, q);
            } else {
                q = scan_grain::<_, MODE>(g, &geo, s, own, &rows, gaps, &mut raw[m0..end], q);
            }
        }
    }
    m0 + q
}

/// The search on a coarse grid (fewer than 5 bins along some axis): whole neighbour bins,
/// every separation folded by minimum image. Neighbour bins are de-duplicated along axes with
/// fewer than 3 bins, so every unordered pair of distinct neighbour bins is visited from its
/// lower-indexed bin only.
fn search_coarse(g: &Grid, b_lo: usize, b_hi: usize, raw: &mut Vec<u64>) -> usize {
    let [nx, ny, nz] = g.dims.dims;
    let bin_start = g.bin_start;
    let mut m = 0usize;
    let mut runs = [(0usize, 0usize); 18];
    let (mut bx, mut by, mut bz) = (b_lo % nx, (b_lo / nx) % ny, b_lo / (nx * ny));
    for b in b_lo..b_hi {
        let (s0, s1) = (bin_start[b] as usize, bin_start[b + 1] as usize);
        if s0 < s1 {
            let row = by + ny * bz;
            let (zs, nzs) = axis_neighbours(bz, nz);
            let (ys, nys) = axis_neighbours(by, ny);
            let (xs, nxs) = axis_neighbours(bx, nx);
            let mut nr = 0;
            for &x2 in &xs[..nxs] {
                if x2 > bx {
                    let b2 = x2 + nx * row;
                    runs[nr] = (bin_start[b2] as usize, bin_start[b2 + 1] as usize);
                    nr += 1;
                }
            }
            let (xr, nxr) = x_ranges(bx, nx);
            for &z2 in &zs[..nzs] {
                for &y2 in &ys[..nys] {
                    let row2 = y2 + ny * z2;
                    if row2 <= row {
                        continue;
                    }
                    for &(lo, hi) in &xr[..nxr] {
                        runs[nr] = (
                            bin_start[lo + nx * row2] as usize,
                            bin_start[hi + nx * row2] as usize,
                        );
                        nr += 1;
                    }
                }
            }
            let runs = &runs[..nr];
            let total: usize = runs.iter().map(|r| r.1 - r.0).sum();
            let cnt = s1 - s0;
            // room for every candidate of this bin (written before being judged)
            let need = m + cnt * (cnt - 1) / 2 + cnt * total;
            if raw.len() < need {
                raw.resize(need.max(2 * raw.len()), 0);
            }
            let out = raw.as_mut_slice();
            for k in s0..s1 {
                let (gi, ik) = (g.slots[k].p, g.slots[k].key >> 32);
                m = scan_folded(gi, ik, g, &g.slots[k + 1..s1], out, m);
                for &(k0, k1) in runs {
                    m = scan_folded(gi, ik, g, &g.slots[k0..k1], out, m);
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

/// Sort the pairs whose first index lies in `lo..lo + starts.len()` into `out` (which receives
/// exactly those pairs, `out[0]` being global slot `base`) by `(i, j)`, as [`sort_lsd`] does:
/// counts by `i` and by `j` (every `j` lies in `lo..lo + by_j.len()`), a scatter by `j` into
/// `tmp`, then a stable scatter by `i`. `pairs` holds exactly these pairs, in any order. On
/// return `starts[i − lo]` is the global offset of grain `i`'s first pair.
#[inline(never)]
pub(crate) fn sort_range(
    pairs: &impl Pairs,
    lo: usize,
    base: usize,
    starts: &mut [u32],
    cursor: &mut [u32],
    by_j: &mut [u32],
    tmp: &mut [[u32; 2]],
    out: &mut [[u32; 2]],
) {
    starts.fill(0);
    by_j.fill(0);
    pairs.each(|i, j| {
        starts[i as usize - lo] += 1;
        by_j[j as usize - lo] += 1;
    });
    let mut running = base as u32;
    for (s, c) in starts.iter_mut().zip(cursor.iter_mut()) {
        let n = *s;
        *s = running;
        *c = running;
        running += n;
    }
    let mut run = 0u32;
    for c in by_j.iter_mut() {
        let n = *c;
        *c = run;
        run += n;
    }
    pairs.each(|i, j| {
        let c = &mut by_j[j as usize - lo];
        tmp[*c as usize] = [i, j];
        *c += 1;
    });
    for &p in tmp.iter() {
        let c = &mut cursor[p[0] as usize - lo];
        out[*c as usize - base] = p;
        *c += 1;
    }
}

/// The serial sort of the pairs `found` into `out` by `(i, j)`, branch-free: the pairs are
/// counted by first index (`starts`, zeroed, turned into the offsets of each grain's pairs) and
/// by second index (`by_j`, zeroed, then used as cursors), scattered by `j` into `tmp`, then
/// stably by `i`.
#[inline(never)]
pub(crate) fn sort_lsd(
    found: &Found,
    starts: &mut [u32],
    cursor: &mut [u32],
    by_j: &mut [u32],
    tmp: &mut [[u32; 2]],
    out: &mut [[u32; 2]],
) {
    found.each(|i, j| {
        starts[i as usize] += 1;
        by_j[j as usize] += 1;
    });
    let mut run = 0u32;
    for (s, c) in starts.iter_mut().zip(cursor.iter_mut()) {
        let n = *s;
        *s = run;
        *c = run;
        run += n;
    }
    let mut run = 0u32;
    for c in by_j.iter_mut() {
        let n = *c;
        *c = run;
        run += n;
    }
    found.each(|i, j| {
        let c = &mut by_j[j as usize];
        tmp[*c as usize] = [i, j];
        *c += 1;
    });
    for &p in tmp.iter() {
        let c = &mut cursor[p[0] as usize];
        out[*c as usize] = p;
        *c += 1;
    }
}
