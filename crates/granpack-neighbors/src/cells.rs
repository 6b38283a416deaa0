//! The linked-cell pipeline behind [`crate::NeighborList::build`]: the bin grid, the
//! half-stencil search, and the sort of the accepted pairs into `(i, j)` order, on the calling
//! thread or split into rayon tasks (see the crate docs, "Linked cells" and "Parallel build").

use crate::within;
use glam::DVec3;
use granpack_core::Cell;

mod search;
mod sort;
pub(crate) use search::*;
pub(crate) use sort::*;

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
    /// The periodic cell.
    pub cell: Cell,
    pub skin: f64,
    /// Largest cutoff `2 R_max + skin`.
    pub cutoff: f64,
    pub bin_start: &'a [u32],
    pub slots: &'a [Slot],
}

/// Where accepted pairs are written: `put(q, v)` stores pair `v` at local position `q`.
pub(crate) trait Sink {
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

/// One candidate at a time, with the minimum-image fold of [`Cell::distance2_wrapped`] (coarse
/// grids).
#[inline(always)]
fn scan_folded(
    gi: [f64; 4],
    ik: u64,
    g: &Grid,
    cand: &[Slot],
    out: &mut [u64],
    mut q: usize,
) -> usize {
    let (cell, skin) = (g.cell, g.skin);
    let pi = DVec3::new(gi[0], gi[1], gi[2]);
    for c in cand {
        let d2 = cell.distance2_wrapped(pi, DVec3::new(c.p[0], c.p[1], c.p[2]));
        out[q] = c.key | ik;
        q += within(d2, gi[3] + c.p[3] + skin) as usize;
    }
    q
}
