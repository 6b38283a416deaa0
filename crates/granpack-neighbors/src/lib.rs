//! # granpack-neighbors
//!
//! Neighbour search for the MD driver: a Verlet list of grain pairs built with a linked-cell
//! (cell-list) search in granpack's periodic orthorhombic [`Cell`], plus the criterion that tells
//! the driver when the list must be rebuilt while the grains move *and the cell deforms*.
//! The crate knows nothing of contacts or forces: it only answers "which pairs might touch".
//!
//! ## Conventions
//!
//! * Units are SI (m). `skin` is an absolute distance (m), typically a few percent of a diameter.
//! * A pair `(i, j)` is listed when `i < j` and the **minimum-image** distance of the two
//!   centres is strictly below its cutoff `R_i + R_j + skin`. The list is sorted
//!   lexicographically by `(i, j)`; grain indices are `u32`. The output is a pure function of
//!   `(cell, positions, radii, skin)`: it does not depend on the search strategy (linked cells or
//!   the O(N²) loop for small systems), on the history of the buffers, or on anything else.
//! * Positions are wrapped into `[0, L_α)` by [`NeighborList::build`] before use (positions
//!   already inside are kept as they are, others go through [`Cell::wrap`]);
//!   [`brute_force_pairs`] does the same, so both see bit-identical coordinates and give
//!   bit-identical lists.
//! * **Validity of the minimum image.** A pair list can only describe each pair once, with the
//!   image the driver picks by minimum image. That is complete only when no pair can be within
//!   its cutoff through two different images, i.e. when every edge satisfies
//!   `L_α ≥ 2 · (2 R_max + skin)`. [`check_cell`] tests this (and the sanity of radii, skin and
//!   lengths) and returns an error message instead of panicking; drivers call it on input and
//!   whenever the cell has shrunk. `build` never panics on such input: in a too-small cell it
//!   still returns exactly the minimum-image pairs defined above (which then miss the contacts
//!   through a second image — that is what the check is for).
//!
//! ## Linked cells
//!
//! The cell is cut into `n_x × n_y × n_z` bins of edge `≥ (2 R_max + skin)(1 + 10⁻¹⁰)` and the
//! grains are counting-sorted into them (flat arrays: bin start offsets, then positions, radii and
//! indices in bin order), so that a grain meets only the grains of its own and the 26 surrounding
//! bins (periodically). Each unordered pair of grains is examined once, from the lower-indexed of
//! its two bins (or in its own bin, once): along an axis with fewer than 3 bins the neighbouring
//! bins are de-duplicated, so nothing is visited twice and nothing is missed (with one or two
//! bins every bin is a neighbour). Accepted pairs, stored as `[min, max]`, are then
//! counting-sorted by `i` and each grain's few partners sorted by `j`: the output order owes
//! nothing to the order of the search. On grids of at least 5 bins per axis the minimum-image
//! shift of every run of candidate slots is known from the bins alone and is added instead of
//! folding each separation (bit-identical result, fewer operations). The number of bins is
//! capped at about `2N` (dilute systems, tiny radii): bigger bins are always correct, only
//! slower. Below a small number of grains ([`DEFAULT_BRUTE_FORCE_BELOW`]) the O(N²) loop is used
//! instead. Single-threaded; once the buffers are warm a rebuild does not allocate.
//!
//! ## Rebuild criterion
//!
//! At `build` the list stores the cell lengths `L⁰` and the wrapped positions `r⁰_i`
//! (reduced coordinates `s⁰_i = r⁰_i / L⁰`). Later, with cell `L` and positions `r_i`
//! (reduced `s_i = r_i / L`), [`NeighborList::needs_rebuild`] computes the non-affine
//! displacement of every grain in reduced coordinates with the minimum image,
//! `Δs_i = s_i − s⁰_i − round(s_i − s⁰_i)`, `u_i = L ⊙ Δs_i`, and the largest affine shrink
//! `ε = max(0, max_α (1 − L_α / L⁰_α))`. For any pair and image, the separation now is
//! `d = (L/L⁰) ⊙ d⁰ + u_j − u_i`, so `|d| ≥ (1 − ε) |d⁰| − 2 u_max`. A pair left out of the
//! list had `|d⁰| ≥ R_i + R_j + skin` for every image, hence
//! `|d| ≥ R_i + R_j + skin − ε (2 R_max + skin) − 2 u_max`: it cannot touch (`|d| < R_i + R_j`)
//! as long as
//!
//! ```text
//! 2 u_max + ε · (2 R_max + skin) ≤ skin.
//! ```
//!
//! `needs_rebuild` returns `true` as soon as this bound exceeds the skin (minus a round-off
//! margin of `64 ε_machine (L_max + 2 R_max + skin)`). Without strain it is the classic rule
//! "some grain moved more than skin/2". Cell *expansion* never brings pairs closer, so only the
//! shrink counts. Assumptions: the radii are those of the last build, and between two calls no
//! grain moves by half a cell edge (true when it is called every step, since it fires after
//! skin/2).
//!
//! ## Example
//!
//! ```
//! use glam::DVec3;
//! use granpack_core::Cell;
//! use granpack_neighbors::{brute_force_pairs, check_cell, NeighborList};
//!
//! let cell = Cell::new(DVec3::new(10e-3, 10e-3, 12e-3));
//! // three grains of radius 0.5 mm; 0 and 1 touch through the periodic boundary along x
//! let positions = [
//!     DVec3::new(0.2e-3, 5e-3, 5e-3),
//!     DVec3::new(9.3e-3, 5e-3, 5e-3),
//!     DVec3::new(5e-3, 5e-3, 5e-3),
//! ];
//! let radii = [0.5e-3; 3];
//! let skin = 0.05e-3;
//! check_cell(&cell, &radii, skin).expect("cell large enough for minimum image");
//!
//! let mut list = NeighborList::new(skin);
//! list.build(&cell, &positions, &radii);
//! assert_eq!(list.pairs(), &[[0, 1]]);
//! assert_eq!(list.pairs(), brute_force_pairs(&cell, &positions, &radii, skin).as_slice());
//!
//! // a small move (< skin/2) keeps the list valid, a larger one does not
//! let mut moved = positions;
//! moved[2].x += 0.02e-3;
//! assert!(!list.needs_rebuild(&cell, &moved));
//! moved[2].x += 0.01e-3;
//! assert!(list.needs_rebuild(&cell, &moved));
//! // an affine compression of the cell by 1 % along x keeps it valid (1 % of the 1.05 mm
//! // cutoff is below the skin), one by 5 % does not
//! for (shrink, expected) in [(0.99, false), (0.95, true)] {
//!     let factor = DVec3::new(shrink, 1.0, 1.0);
//!     let squeezed = Cell::new(cell.lengths * factor);
//!     let affine: Vec<DVec3> = positions.iter().map(|r| *r * factor).collect();
//!     assert_eq!(list.needs_rebuild(&squeezed, &affine), expected);
//! }
//! assert_eq!(list.rebuild_count(), 1);
//! ```

use glam::DVec3;
use granpack_core::Cell;
use serde::{Deserialize, Serialize};

/// Below this many grains [`NeighborList::build`] uses the O(N²) loop instead of linked cells
/// (same output; see [`NeighborList::set_brute_force_below`]).
pub const DEFAULT_BRUTE_FORCE_BELOW: usize = 48;

/// Relative margin by which a bin edge exceeds the largest cutoff, so that round-off in the
/// bin assignment can never put two grains closer than the cutoff into non-adjacent bins.
const BIN_MARGIN: f64 = 1e-10;

/// Check that `cell`, `radii` and `skin` are usable for a neighbour list with minimum image.
///
/// Requirements, each reported with the offending value when violated:
/// * every edge length `L_α` finite and `> 0`;
/// * `skin` finite and `≥ 0`;
/// * every radius finite and `> 0`;
/// * at most `u32::MAX` grains (pairs store `u32` indices);
/// * `L_α ≥ 2 (2 R_max + skin)` for each axis, so that no pair is within its cutoff through two
///   periodic images (and no grain overlaps its own image) — the minimum-image convention used
///   by the list and the contact law is then complete.
///
/// The MD driver calls it on input and again whenever the cell has shrunk; it never panics.
pub fn check_cell(cell: &Cell, radii: &[f64], skin: f64) -> Result<(), String> {
    for a in 0..3 {
        let l = cell.lengths[a];
        if !(l.is_finite() && l > 0.0) {
            return Err(format!(
                "cell edge L_{} = {l} m must be finite and > 0",
                a + 1
            ));
        }
    }
    if !(skin.is_finite() && skin >= 0.0) {
        return Err(format!("neighbour skin = {skin} m must be finite and >= 0"));
    }
    if let Some((i, r)) = radii
        .iter()
        .enumerate()
        .find(|(_, r)| !(r.is_finite() && **r > 0.0))
    {
        return Err(format!(
            "radius of grain {i} = {r} m must be finite and > 0"
        ));
    }
    if radii.len() > u32::MAX as usize {
        return Err(format!(
            "{} grains: at most {} are supported",
            radii.len(),
            u32::MAX
        ));
    }
    let cutoff = max_cutoff(radii, skin);
    for a in 0..3 {
        let l = cell.lengths[a];
        if l < 2.0 * cutoff {
            return Err(format!(
                "cell edge L_{} = {l} m is shorter than twice the largest neighbour cutoff \
                 2 (2 R_max + skin) = {} m: the minimum image would miss contacts through a \
                 second periodic image (use a larger cell or more grains)",
                a + 1,
                2.0 * cutoff
            ));
        }
    }
    Ok(())
}

/// Largest pair cutoff `2 R_max + skin` (m) for `radii` and `skin` (NaN radii are ignored;
/// `skin` alone when there are no grains).
pub fn max_cutoff(radii: &[f64], skin: f64) -> f64 {
    let r_max = radii.iter().copied().fold(0.0_f64, f64::max);
    r_max + r_max + skin
}

/// Reference O(N²) search: all pairs `i < j` whose minimum-image distance is `< R_i + R_j + skin`,
/// sorted by `(i, j)`, exactly as [`NeighborList::build`] returns them.
///
/// Positions are wrapped into the cell first. Meant for tests and tiny systems.
///
/// # Panics
///
/// If `positions` and `radii` differ in length (a programming error, not user input).
pub fn brute_force_pairs(
    cell: &Cell,
    positions: &[DVec3],
    radii: &[f64],
    skin: f64,
) -> Vec<[u32; 2]> {
    assert_eq!(
        positions.len(),
        radii.len(),
        "positions and radii must have the same length"
    );
    let wrapped: Vec<DVec3> = positions.iter().map(|r| wrap(cell, *r)).collect();
    let mut pairs = Vec::new();
    brute_force_into(cell, &wrapped, radii, skin, &mut pairs);
    pairs
}

/// O(N²) loop over wrapped positions, appending to `pairs` (already in sorted order).
fn brute_force_into(
    cell: &Cell,
    wrapped: &[DVec3],
    radii: &[f64],
    skin: f64,
    pairs: &mut Vec<[u32; 2]>,
) {
    let l = cell.lengths;
    let half = 0.5 * l;
    for i in 0..wrapped.len() {
        let (pi, ri) = (wrapped[i], radii[i]);
        for j in i + 1..wrapped.len() {
            if within(min_image_d2(pi, wrapped[j], l, half), ri + radii[j] + skin) {
                pairs.push([i as u32, j as u32]);
            }
        }
    }
}

/// [`Cell::wrap`] with a fast path for positions already inside `[0, L)` (returned unchanged).
/// Shared by every search path so that all see the same coordinates.
#[inline]
fn wrap(cell: &Cell, r: DVec3) -> DVec3 {
    let l = cell.lengths;
    let inside = r.x >= 0.0 && r.x < l.x && r.y >= 0.0 && r.y < l.y && r.z >= 0.0 && r.z < l.z;
    if inside { r } else { cell.wrap(r) }
}

/// Squared minimum-image distance between two positions wrapped into `[0, L)`: their difference
/// lies in `(−L, L)`, so one conditional shift per axis gives the minimum image (no `round`,
/// which is a library call on baseline x86-64).
#[inline(always)]
fn min_image_d2(pi: DVec3, pj: DVec3, l: DVec3, half: DVec3) -> f64 {
    let d = pj - pi;
    let x = fold(d.x, l.x, half.x);
    let y = fold(d.y, l.y, half.y);
    let z = fold(d.z, l.z, half.z);
    x * x + y * y + z * z
}

#[inline(always)]
fn fold(d: f64, l: f64, half: f64) -> f64 {
    // two selects (no branches); for |d| < L at most one of them shifts
    let d = if d > half { d - l } else { d };
    if d < -half { d + l } else { d }
}

/// The acceptance test shared by every search path (bit-identical results): distance² below
/// cutoff², and a positive cutoff (so that an accepted pair is always closer than the largest
/// cutoff `2 R_max + skin`).
#[inline(always)]
fn within(d2: f64, cutoff: f64) -> bool {
    (cutoff > 0.0) & (d2 < cutoff * cutoff)
}

/// A grain as stored in bin order: wrapped position and radius (32 bytes).
#[derive(Debug, Clone, Copy, Default)]
struct Binned {
    pos: DVec3,
    radius: f64,
}

/// Diagnostics of the last [`NeighborList::build`] (serializable, e.g. for run records).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct BuildStats {
    /// Number of grains.
    pub grains: usize,
    /// Number of listed pairs.
    pub pairs: usize,
    /// Bins along each axis (`[0, 0, 0]` when the O(N²) loop was used).
    pub bins: [usize; 3],
    /// Largest cutoff `2 R_max + skin` (m).
    pub max_cutoff: f64,
}

/// A Verlet neighbour list with skin, rebuilt by linked cells in a periodic orthorhombic cell.
///
/// All buffers are kept between builds, so once warmed up a rebuild does not allocate (unless
/// the system or the list grows). See the crate docs for the pair convention and the rebuild
/// criterion.
#[derive(Debug, Clone)]
pub struct NeighborList {
    skin: f64,
    brute_force_below: usize,
    pairs: Vec<[u32; 2]>,
    rebuilds: u64,
    built: bool,
    stats: BuildStats,
    /// Cell lengths at the last build.
    ref_lengths: DVec3,
    /// Wrapped positions at the last build.
    ref_positions: Vec<DVec3>,
    /// `bin_start[b]..bin_start[b + 1]` are the slots of bin `b` in `binned` / `binned_index`.
    bin_start: Vec<u32>,
    /// Flat bin index of each grain.
    grain_bin: Vec<u32>,
    /// Wrapped positions and radii in bin order.
    binned: Vec<Binned>,
    /// Grain index of each slot of `binned`.
    binned_index: Vec<u32>,
    /// Unsorted accepted pairs (a scratch buffer; only a prefix is meaningful).
    raw: Vec<[u32; 2]>,
    /// Per-grain pair counts / offsets for the final counting sort.
    pair_count: Vec<u32>,
}

impl NeighborList {
    /// An empty list with Verlet `skin` (m): pairs are kept up to `R_i + R_j + skin`.
    ///
    /// `skin` should be finite and `≥ 0` (validate user input with [`check_cell`]); a zero skin
    /// is allowed but makes [`NeighborList::needs_rebuild`] fire on any motion.
    pub fn new(skin: f64) -> Self {
        Self {
            skin,
            brute_force_below: DEFAULT_BRUTE_FORCE_BELOW,
            pairs: Vec::new(),
            rebuilds: 0,
            built: false,
            stats: BuildStats::default(),
            ref_lengths: DVec3::ZERO,
            ref_positions: Vec::new(),
            bin_start: Vec::new(),
            grain_bin: Vec::new(),
            binned: Vec::new(),
            binned_index: Vec::new(),
            raw: Vec::new(),
            pair_count: Vec::new(),
        }
    }

    /// The Verlet skin (m).
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Use the O(N²) loop instead of linked cells when there are fewer than `n` grains
    /// (default [`DEFAULT_BRUTE_FORCE_BELOW`]; `0` forces linked cells always). The output does
    /// not depend on this choice, only the speed.
    pub fn set_brute_force_below(&mut self, n: usize) {
        self.brute_force_below = n;
    }

    /// Rebuild from scratch: all pairs `i < j` whose minimum-image distance is
    /// `< R_i + R_j + skin`, sorted by `(i, j)`. Positions are wrapped into the cell; the cell
    /// lengths and wrapped positions are remembered for [`NeighborList::needs_rebuild`].
    ///
    /// Never panics on bad values (NaN, a cell too small for the minimum image: see
    /// [`check_cell`]); a grain with a NaN coordinate or radius is simply in no pair.
    ///
    /// # Panics
    ///
    /// If `positions` and `radii` differ in length (a programming error, not user input).
    pub fn build(&mut self, cell: &Cell, positions: &[DVec3], radii: &[f64]) {
        assert_eq!(
            positions.len(),
            radii.len(),
            "positions and radii must have the same length"
        );
        let n = positions.len();
        self.rebuilds += 1;
        self.built = true;
        self.ref_lengths = cell.lengths;
        self.ref_positions.clear();
        self.ref_positions
            .extend(positions.iter().map(|r| wrap(cell, *r)));
        self.pairs.clear();
        let cutoff = max_cutoff(radii, self.skin);
        self.stats = BuildStats {
            grains: n,
            pairs: 0,
            bins: [0; 3],
            max_cutoff: cutoff,
        };

        // No positive cutoff: `within` accepts nothing. NaN cutoff cannot happen (NaN radii are
        // ignored by the max) unless the skin is NaN, and then nothing is accepted either.
        if n < 2 || cutoff.is_nan() || cutoff <= 0.0 {
            return;
        }
        if n < self.brute_force_below {
            brute_force_into(cell, &self.ref_positions, radii, self.skin, &mut self.pairs);
        } else {
            self.build_linked_cells(cell, radii, cutoff);
        }
        self.stats.pairs = self.pairs.len();
    }

    fn build_linked_cells(&mut self, cell: &Cell, radii: &[f64], cutoff: f64) {
        let n = self.ref_positions.len();
        let dims = grid_dims(cell.lengths, cutoff, n);
        self.stats.bins = dims;
        let [nx, ny, nz] = dims;
        let nbins = nx * ny * nz;
        // Bin index from a wrapped coordinate: floor(x n / L), clamped (NaN and negative
        // lengths map to bin 0 through the saturating cast).
        let scale = DVec3::new(nx as f64, ny as f64, nz as f64) / cell.lengths;

        // 1. Counting sort of the grains into bins.
        self.bin_start.clear();
        self.bin_start.resize(nbins + 1, 0);
        self.grain_bin.clear();
        for p in &self.ref_positions {
            let s = *p * scale;
            let bx = (s.x as usize).min(nx - 1);
            let by = (s.y as usize).min(ny - 1);
            let bz = (s.z as usize).min(nz - 1);
            let fb = bx + nx * (by + ny * bz);
            self.grain_bin.push(fb as u32);
            self.bin_start[fb + 1] += 1;
        }
        for b in 0..nbins {
            self.bin_start[b + 1] += self.bin_start[b];
        }
        self.binned.clear();
        self.binned.resize(n, Binned::default());
        self.binned_index.clear();
        self.binned_index.resize(n, 0);
        // Fill using bin_start[b] as the cursor of bin b (it ends as the start of b + 1), then
        // shift back.
        for (i, &fb) in self.grain_bin.iter().enumerate() {
            let fb = fb as usize;
            let slot = self.bin_start[fb] as usize;
            self.bin_start[fb] += 1;
            self.binned[slot] = Binned {
                pos: self.ref_positions[i],
                radius: radii[i],
            };
            self.binned_index[slot] = i as u32;
        }
        for b in (1..=nbins).rev() {
            self.bin_start[b] = self.bin_start[b - 1];
        }
        self.bin_start[0] = 0;

        // 2. Candidate pairs, bin by bin, each unordered pair of grains met once: the rest of
        // the own bin, the neighbour bins of the own row with a larger x index, and the whole
        // neighbour rows with a larger row index (bins of a row are contiguous in the sorted
        // arrays, so a row is at most two runs of slots). Neighbour bins are de-duplicated
        // along axes with fewer than 3 bins, so every unordered pair of distinct neighbour bins
        // is visited from its lower-indexed bin only. Accepted pairs are written branch-free as
        // [min, max] into `raw`.
        //
        // Minimum image: with at least 5 bins along every axis, a neighbour bin reached across
        // the periodic boundary always holds grains farther than 3L/5 along that axis and any
        // other neighbour grain is closer than 2L/5, so the fold of `min_image_d2` is known per
        // run of slots: the kernel adds that run's image shift (`d + (∓L)` is bit-identical to
        // the fold's `d ∓ L`). Smaller grids use the fold itself.
        let l = cell.lengths;
        let half = 0.5 * l;
        let skin = self.skin;
        // Locals (not fields of `self`) so that the hot loop keeps them in registers.
        let bin_start: &[u32] = &self.bin_start;
        let binned: &[Binned] = &self.binned;
        let index: &[u32] = &self.binned_index;
        let mut raw = std::mem::take(&mut self.raw);
        let mut m = 0usize;
        let shifted = nx >= 5 && ny >= 5 && nz >= 5;
        // interior bins (no wrap): the 13 forward bins are 5 fixed runs of slots
        let forward_rows = [nx, nx * (ny - 1), nx * ny, nx * (ny + 1)];
        let mut runs = [Run::default(); 18];
        let slots = |b0: usize, b1: usize, shift: DVec3| Run {
            k0: bin_start[b0] as usize,
            k1: bin_start[b1] as usize,
            shift,
        };
        for bz in 0..nz {
            let (zs, nzs) = axis_neighbours(bz, nz);
            for by in 0..ny {
                let (ys, nys) = axis_neighbours(by, ny);
                let row = by + ny * bz;
                let interior_row = shifted && by >= 1 && by + 1 < ny && bz >= 1 && bz + 1 < nz;
                for bx in 0..nx {
                    let b = bx + nx * row;
                    let (s0, s1) = (bin_start[b] as usize, bin_start[b + 1] as usize);
                    if s0 == s1 {
                        continue;
                    }
                    let mut nr = 0;
                    if interior_row && bx >= 1 && bx + 1 < nx {
                        runs[0] = slots(b + 1, b + 2, DVec3::ZERO);
                        for (q, off) in forward_rows.iter().enumerate() {
                            runs[q + 1] = slots(b + off - 1, b + off + 2, DVec3::ZERO);
                        }
                        nr = 5;
                    } else {
                        let (xs, nxs) = axis_neighbours(bx, nx);
                        for &x2 in &xs[..nxs] {
                            if x2 > bx {
                                let b2 = x2 + nx * row;
                                let sx = image_shift(bx, x2, nx, l.x);
                                runs[nr] = slots(b2, b2 + 1, DVec3::new(sx, 0.0, 0.0));
                                nr += 1;
                            }
                        }
                        let (xr, nxr) = x_ranges(bx, nx);
                        for &z2 in &zs[..nzs] {
                            let sz = image_shift(bz, z2, nz, l.z);
                            for &y2 in &ys[..nys] {
                                let row2 = y2 + ny * z2;
                                if row2 <= row {
                                    continue;
                                }
                                let sy = image_shift(by, y2, ny, l.y);
                                for &(lo, hi) in &xr[..nxr] {
                                    let sx = image_shift(bx, lo, nx, l.x);
                                    let shift = DVec3::new(sx, sy, sz);
                                    runs[nr] = slots(lo + nx * row2, hi + nx * row2, shift);
                                    nr += 1;
                                }
                            }
                        }
                    }
                    let runs = &runs[..nr];
                    let total: usize = runs.iter().map(|r| r.k1 - r.k0).sum();
                    for k in s0..s1 {
                        // room for every candidate of this grain (written before being judged)
                        let need = m + (s1 - k) + total;
                        if raw.len() < need {
                            raw.resize(need.max(2 * raw.len()), [0, 0]);
                        }
                        let (gi, ik) = (binned[k], index[k]);
                        let own = Run {
                            k0: k + 1,
                            k1: s1,
                            shift: DVec3::ZERO,
                        };
                        for r in std::iter::once(&own).chain(runs) {
                            let cand = &binned[r.k0..r.k1];
                            let idx = &index[r.k0..r.k1];
                            m = if shifted {
                                scan_shifted(gi, ik, cand, idx, r.shift, skin, &mut raw, m)
                            } else {
                                scan_folded(gi, ik, cand, idx, l, half, skin, &mut raw, m)
                            };
                        }
                    }
                }
            }
        }

        // 3. Counting sort of the pairs by i, then each grain's few partners by j.
        let counts = &mut self.pair_count;
        counts.clear();
        counts.resize(n + 1, 0);
        let raw_pairs = &raw[..m];
        for p in raw_pairs {
            counts[p[0] as usize + 1] += 1;
        }
        for i in 0..n {
            counts[i + 1] += counts[i];
        }
        let pairs = &mut self.pairs;
        pairs.resize(m, [0, 0]);
        for p in raw_pairs {
            let c = &mut counts[p[0] as usize];
            pairs[*c as usize] = *p;
            *c += 1;
        }
        // now counts[i] is the end of grain i's segment, i.e. the start of grain i + 1's
        let mut start = 0;
        for &end in &counts[..n] {
            let end = end as usize;
            if end - start > 1 {
                pairs[start..end].sort_unstable_by_key(|p| p[1]);
            }
            start = end;
        }
        self.raw = raw;
    }

    /// True when some pair not in the list might now be in contact (`distance < R_i + R_j`),
    /// for the cell `cell` and the positions `positions` (wrapped by the caller).
    ///
    /// Returns `true` when `2 u_max + max(0, max_α(1 − L_α/L⁰_α)) (2 R_max + skin)` exceeds the
    /// skin, where `u_max` is the largest non-affine displacement since the last build measured
    /// in reduced coordinates with minimum image (see the crate docs for the derivation). Also
    /// `true` before the first build, when the number of grains changed, or on NaN input.
    /// O(N), stops at the first grain that moved too far, never allocates.
    pub fn needs_rebuild(&self, cell: &Cell, positions: &[DVec3]) -> bool {
        if !self.built || positions.len() != self.ref_positions.len() {
            return true;
        }
        let l = cell.lengths;
        let l0 = self.ref_lengths;
        let ratio = l / l0;
        if !(ratio.is_finite() && ratio.min_element() > 0.0) {
            return true;
        }
        let shrink = (1.0 - ratio.min_element()).max(0.0);
        let cutoff = self.stats.max_cutoff;
        let margin = 64.0 * f64::EPSILON * (l.max_element() + cutoff.abs());
        let allowed = 0.5 * (self.skin - shrink * cutoff - margin);
        // NaN anywhere (cell, skin) means rebuild.
        if allowed.is_nan() || allowed < 0.0 {
            return true;
        }
        let allowed2 = allowed * allowed;
        let inv_l = 1.0 / l;
        let inv_l0 = 1.0 / l0;
        for (r, r0) in positions.iter().zip(&self.ref_positions) {
            let ds = *r * inv_l - *r0 * inv_l0;
            let u = l * DVec3::new(reduce(ds.x), reduce(ds.y), reduce(ds.z));
            let u2 = u.length_squared();
            if u2 > allowed2 || u2.is_nan() {
                return true;
            }
        }
        false
    }

    /// The listed pairs `[i, j]`, `i < j`, sorted by `(i, j)`.
    pub fn pairs(&self) -> &[[u32; 2]] {
        &self.pairs
    }

    /// Number of calls to [`NeighborList::build`] so far.
    pub fn rebuild_count(&self) -> u64 {
        self.rebuilds
    }

    /// Diagnostics of the last build (grains, pairs, bins, largest cutoff).
    pub fn stats(&self) -> BuildStats {
        self.stats
    }

    /// The state [`NeighborList::needs_rebuild`] measures from: the cell of the last build and
    /// the positions as wrapped then (`None` before the first build). Rebuilding from exactly
    /// these (e.g. after a restart) reproduces the list and the criterion bit for bit.
    pub fn reference(&self) -> Option<(Cell, &[DVec3])> {
        self.built
            .then(|| (Cell::new(self.ref_lengths), self.ref_positions.as_slice()))
    }
}

/// A run of consecutive slots `k0..k1` of the sorted arrays, with the periodic image shift to
/// add to the separations of its grains (used on grids with at least 5 bins per axis).
#[derive(Debug, Clone, Copy, Default)]
struct Run {
    k0: usize,
    k1: usize,
    shift: DVec3,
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

/// Test grain `gi` (index `ik`) against the candidates `cand` (indices `idx`), writing every
/// candidate pair as `[min, max]` at `out[m]` and advancing `m` only for accepted ones
/// (branch-free). Separations are `(p_j − p_i) + shift`, the known minimum-image shift of the run.
#[inline(always)]
fn scan_shifted(
    gi: Binned,
    ik: u32,
    cand: &[Binned],
    idx: &[u32],
    shift: DVec3,
    skin: f64,
    out: &mut [[u32; 2]],
    mut m: usize,
) -> usize {
    for (g, &j) in cand.iter().zip(idx) {
        let d = (g.pos - gi.pos) + shift;
        let d2 = d.x * d.x + d.y * d.y + d.z * d.z;
        out[m] = [ik.min(j), ik.max(j)];
        m += within(d2, gi.radius + g.radius + skin) as usize;
    }
    m
}

/// As [`scan_shifted`], with the minimum-image fold of [`min_image_d2`] (small grids).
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
    for (g, &j) in cand.iter().zip(idx) {
        let d2 = min_image_d2(gi.pos, g.pos, l, half);
        out[m] = [ik.min(j), ik.max(j)];
        m += within(d2, gi.radius + g.radius + skin) as usize;
    }
    m
}

/// Minimum image of a reduced displacement: `x − round(x)`, with a fast path for `|x| ≤ 1.5`
/// (always the case for positions wrapped into the cell).
#[inline(always)]
fn reduce(x: f64) -> f64 {
    let y = if x > 0.5 {
        x - 1.0
    } else if x < -0.5 {
        x + 1.0
    } else {
        x
    };
    if y.abs() <= 0.5 { y } else { x - x.round() }
}

/// Bins per axis: as many as fit with an edge `≥ cutoff (1 + BIN_MARGIN)`, at least one, and at
/// most about `2N + 27` bins in total (bigger bins stay correct).
fn grid_dims(lengths: DVec3, cutoff: f64, n: usize) -> [usize; 3] {
    let limit = (2 * n + 27) as f64;
    let mut d = [1.0_f64; 3];
    for a in 0..3 {
        let k = (lengths[a] / (cutoff * (1.0 + BIN_MARGIN))).floor();
        // NaN, negative or zero lengths give one bin; the cap also keeps the product finite.
        d[a] = if k >= 1.0 { k.min(limit) } else { 1.0 };
    }
    let total = d[0] * d[1] * d[2];
    if total > limit {
        let f = (limit / total).cbrt();
        for x in &mut d {
            *x = (*x * f).floor().max(1.0);
        }
    }
    [d[0] as usize, d[1] as usize, d[2] as usize]
}

/// Distinct neighbour bins (b − 1, b, b + 1 periodically) along an axis with `n` bins.
#[inline(always)]
fn axis_neighbours(b: usize, n: usize) -> ([usize; 3], usize) {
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
fn x_ranges(b: usize, n: usize) -> ([(usize, usize); 2], usize) {
    match n {
        1 | 2 => ([(0, n), (0, 0)], 1),
        _ if b == 0 => ([(0, 2), (n - 1, n)], 2),
        _ if b + 1 == n => ([(0, 1), (n - 2, n)], 2),
        _ => ([(b - 1, b + 2), (0, 0)], 1),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fold_matches_core_minimum_image() {
        let cell = Cell::new(DVec3::new(1.0, 2.0, 3.5));
        let pts = [0.0, 1e-12, 0.1, 0.49, 0.5, 0.51, 0.9, 0.999_999];
        for &a in &pts {
            for &b in &pts {
                let pi = DVec3::new(a, 2.0 * b, 3.5 * a) * 0.999_999;
                let pj = DVec3::new(b, 2.0 * a, 3.5 * b) * 0.999_999;
                let d2 = min_image_d2(pi, pj, cell.lengths, 0.5 * cell.lengths);
                let core = cell.branch(pj - pi).length_squared();
                assert!((d2 - core).abs() <= 1e-12, "{a} {b}: {d2} vs {core}");
            }
        }
    }

    #[test]
    fn reduce_is_minimum_image() {
        for x in [-2.7, -1.2, -0.6, -0.5, -0.2, 0.0, 0.3, 0.5, 0.7, 1.4, 3.6] {
            let y = reduce(x);
            assert!(y.abs() <= 0.5 + 1e-15, "{x} -> {y}");
            assert!(((x - y) - (x - y).round()).abs() < 1e-12);
        }
    }

    #[test]
    fn neighbour_bins_are_distinct_and_cover() {
        for n in 1..6 {
            for b in 0..n {
                let (ax, k) = axis_neighbours(b, n);
                let mut v: Vec<usize> = ax[..k].to_vec();
                v.sort();
                v.dedup();
                assert_eq!(v.len(), k);
                let want: Vec<usize> = {
                    let mut w = vec![(b + n - 1) % n, b, (b + 1) % n];
                    w.sort();
                    w.dedup();
                    w
                };
                assert_eq!(v, want);
                let (xr, kx) = x_ranges(b, n);
                let mut xs: Vec<usize> = xr[..kx].iter().flat_map(|&(lo, hi)| lo..hi).collect();
                xs.sort();
                assert_eq!(xs, want, "n={n} b={b}");
            }
        }
    }

    #[test]
    fn grid_respects_cutoff_and_cap() {
        let d = grid_dims(DVec3::new(10.0, 3.0, 2.9999), 1.0, 10_000);
        assert_eq!(d, [9, 2, 2]);
        // a bin edge is never below the cutoff
        let d = grid_dims(DVec3::splat(3.0), 1.0, 10_000);
        assert_eq!(d, [2, 2, 2]);
        let d = grid_dims(DVec3::splat(1.0), 1e-9, 10);
        assert!(d.iter().product::<usize>() <= 47);
        assert_eq!(grid_dims(DVec3::splat(f64::NAN), 1.0, 10), [1, 1, 1]);
        assert_eq!(grid_dims(DVec3::splat(-1.0), 1.0, 10), [1, 1, 1]);
        assert_eq!(grid_dims(DVec3::splat(1.0), f64::INFINITY, 10), [1, 1, 1]);
    }
}
