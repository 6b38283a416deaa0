//! The half-stencil search of the linked cells: the row grid (contiguous windows along x, known
//! image shifts) and the coarse grid (13 forward neighbour bins, every separation folded).

use super::*;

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
pub(crate) struct Row<'a> {
    pub(crate) bs: &'a [u32],
    pub(crate) sy: f64,
    pub(crate) sz: f64,
    pub(crate) shifted: bool,
}

/// The geometry of the row grid shared by every grain of a search.
pub(crate) struct RowGeom {
    pub(crate) nx: usize,
    pub(crate) lx: f64,
    /// Fine bins per unit length along x.
    pub(crate) sx: f64,
    /// Trimming radius (the largest cutoff plus a round-off margin) and its square.
    pub(crate) ct: f64,
    pub(crate) ct2: f64,
    pub(crate) skin: f64,
    /// The common squared cutoff in `MONO` mode.
    pub(crate) c2: f64,
}

/// `2⁵²`: for `0 ≤ v < 2³¹`, the low 32 bits of `(v + 2⁵²)` are `v` rounded to the nearest
/// integer (a conversion without the saturation code of `as`).
pub(crate) const TWO52: f64 = 4_503_599_627_370_496.0;

impl RowGeom {
    /// `v` rounded to an integer for `0 ≤ v < 2³¹` (callers only use it as a bound, widened by
    /// one fine bin, so the rounding direction does not matter).
    #[inline(always)]
    pub(crate) fn round(v: f64) -> isize {
        (v + TWO52).to_bits() as u32 as isize
    }

    /// A fine bin `≤ floor(x · sx)` for `x` in `(−L, 2L)` (one below at most), possibly negative.
    #[inline(always)]
    pub(crate) fn fine_lo(&self, x: f64) -> isize {
        Self::round((x + self.lx) * self.sx) - 1 - self.nx as isize
    }

    /// A fine bin `≥ floor(x · sx) + 1` for `x` in `(−L, 2L)` (one above at most), possibly
    /// `> n_x`.
    #[inline(always)]
    pub(crate) fn fine_hi(&self, x: f64) -> isize {
        Self::round((x + self.lx) * self.sx) + 1 - self.nx as isize
    }
}

/// Scan the candidates of grain `gi` in one row within fine bins `lo..hi` (`−n_x ≤ lo < hi ≤
/// 2 n_x`, `hi − lo ≤ n_x`), splitting at the x faces with the image shift there.
#[inline(always)]
pub(crate) fn scan_window<S: Sink + ?Sized, const MODE: u8>(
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
pub(crate) fn scan_grain<S: Sink + ?Sized, const MODE: u8>(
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
pub(crate) fn search_rows<const MODE: u8>(
    g: &Grid,
    c2: f64,
    r_lo: usize,
    r_hi: usize,
    raw: &mut Vec<u64>,
) -> usize {
    let [nx, ny, nz] = g.dims.dims;
    let l = g.cell.lengths;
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
pub(crate) fn search_coarse(g: &Grid, b_lo: usize, b_hi: usize, raw: &mut Vec<u64>) -> usize {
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
