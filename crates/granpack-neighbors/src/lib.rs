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
//! The cell is cut into coarse bins of edge `≥ c (1 + 10⁻¹⁰)`, `c = 2 R_max + skin` the largest
//! cutoff, and the grains are counting-sorted into bins (one flat array of slots `[x, y, z, R]` +
//! index in bin order, and the start offset of each bin). Two grids:
//!
//! * **Row grid** (every axis has at least 5 coarse bins, the usual case). Each coarse bin is
//!   cut into 4 fine bins along x, so a *row* (fixed y and z bin) is a contiguous run of slots
//!   sorted by fine x bin. A grain is tested against (a) the later slots of its own row up to
//!   `x + c`, and (b) in each of the 4 *forward* neighbour rows — offsets
//!   `(Δy, Δz) ∈ {(+1, 0), (−1, +1), (0, +1), (+1, +1)}` — the grains within
//!   `x ± √(c² − g²)` of it, where `g` is its distance to that row (a row with `g ≥ c` is
//!   skipped). Every window is a contiguous run of slots (split in two at an x face), and every
//!   window is a superset of the grains the cutoff can reach (bounds widened by one fine bin and
//!   by a round-off margin). Each unordered pair of grains is therefore judged exactly once: from
//!   the earlier slot within a row, from the row of which the other is a forward neighbour
//!   otherwise (with at least 5 bins per axis, no row or window meets itself through the
//!   periodic boundary). About 11 candidates per grain at Φ = 0.64 (the 27-bin stencil has 20).
//!   With at least 5 bins per axis the minimum-image shift of every run is known from the bins
//!   alone and is added instead of folding each separation: `(p_j − p_i) + (∓L)` is
//!   bit-identical to the fold's `d ∓ L`.
//! * **Coarse grid** (some axis has fewer than 5 bins: small or flat cells). Each bin is tested
//!   against its own and its 13 forward neighbour bins (neighbouring bins de-duplicated along
//!   axes with fewer than 3 bins), every separation folded.
//!
//! The kernel writes every candidate pair, as one `u64` `id_j << 32 | id_i` into one flat
//! buffer, and advances the output only for accepted ones (branch-free). Its acceptance test is
//! exactly that of [`brute_force_pairs`], with two shortcuts that cannot change the answer: when
//! every radius is `> 0` and `skin ≥ 0` the `cutoff > 0` half is dropped, and when all radii are
//! equal (monodisperse) the common `((R + R) + skin)²` is computed once. The pairs are then
//! counted by first and second index in one flat pass and sorted by two counting passes (by
//! `j`, then stably by `i`; in the parallel build, the same within each task's range of first
//! indices): the output order owes nothing to the order of the search. The number of bins is capped at about `8N` (dilute
//! systems, tiny radii): bigger bins are always correct, only slower. Below a small number of
//! grains ([`DEFAULT_BRUTE_FORCE_BELOW`]) the O(N²) loop is used instead. Once the buffers are
//! warm a rebuild does not allocate.
//!
//! ## Parallel build
//!
//! From [`DEFAULT_PARALLEL_ABOVE`] grains (see [`NeighborList::set_parallel_above`]) a build on
//! a rayon pool with `T > 1` threads runs in up to `T` tasks (at least 512 grains each): (A) wrap
//! and bin the grains, task `c` taking the `c`-th chunk of grain indices and posting each grain
//! to the task that owns its row (rows are split in `T` contiguous ranges); (B) each task
//! counting-sorts its grains into its own range of slots; (C) each task searches its rows and
//! posts each pair to the task that owns its first index (grain indices split in `T` ranges);
//! (D) each task sorts the pairs of its index range into its own range of the output. Since the
//! output is the sorted set of pairs, it is bit-identical whatever the number of threads (tested
//! against the O(N²) reference and the single-threaded build on pools of 1, 2, 3 and 5
//! threads). With one thread the build takes the serial path, with no rayon calls.
//!
//! ## Incidence lists
//!
//! With [`NeighborList::set_track_incidence`], every build also fills, for each grain, the
//! indices of the pairs it belongs to in ascending pair order
//! ([`NeighborList::incident_pairs`], [`NeighborList::incidence`]): a per-grain gather of
//! per-pair forces in that order gives a sum that does not depend on the threading of the
//! caller. [`NeighborList::pair_offsets`] (pairs by first index) comes free with every build.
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
//! The scan keeps `s⁰` from the build and runs branch-free over blocks of 64 grains, rounding
//! with `(x + 1.5·2⁵²) − 1.5·2⁵²` instead of a library `round`. Whenever the bound allows less
//! than half an edge of displacement (always in practice: `check_cell` demands
//! `L ≥ 2 (2 R_max + skin)`), a grain that passes this test has residuals below one half, which
//! are then exactly the minimum images; a block with a failing grain is re-judged grain by
//! grain with `x − round(x)`, so the answer is exactly that of the one-grain-at-a-time criterion
//! (tested, including unwrapped, huge and NaN positions). The scan stops after the first block
//! that holds a grain which moved too far.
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

mod build;
mod cells;
mod rebuild;

use glam::DVec3;
use granpack_core::Cell;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use rebuild::{DisplacementTest, NEEDS_REBUILD_PARALLEL_ABOVE};

/// Below this many grains [`NeighborList::build`] uses the O(N²) loop instead of linked cells
/// (same output; see [`NeighborList::set_brute_force_below`]).
pub const DEFAULT_BRUTE_FORCE_BELOW: usize = 48;

/// From this many grains [`NeighborList::build`] splits its linked-cell search into rayon tasks on
/// the current pool (same output; see [`NeighborList::set_parallel_above`]).
pub const DEFAULT_PARALLEL_ABOVE: usize = 2048;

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
    let wrapped: Vec<DVec3> = positions.iter().map(|r| cell.wrap(*r)).collect();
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
    for i in 0..wrapped.len() {
        let (pi, ri) = (wrapped[i], radii[i]);
        for j in i + 1..wrapped.len() {
            if within(cell.distance2_wrapped(pi, wrapped[j]), ri + radii[j] + skin) {
                pairs.push([i as u32, j as u32]);
            }
        }
    }
}

/// The acceptance test shared by every search path (bit-identical results): distance² below
/// cutoff², and a positive cutoff (so that an accepted pair is always closer than the largest
/// cutoff `2 R_max + skin`).
#[inline(always)]
fn within(d2: f64, cutoff: f64) -> bool {
    (cutoff > 0.0) & (d2 < cutoff * cutoff)
}

/// Diagnostics of the last [`NeighborList::build`] (serializable, e.g. for run records).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct BuildStats {
    /// Number of grains.
    pub grains: usize,
    /// Number of listed pairs.
    pub pairs: usize,
    /// Bins along each axis (`[0, 0, 0]` when the O(N²) loop was used); on a row grid (see
    /// the crate docs) the x count is that of the fine bins, 4 per coarse bin.
    pub bins: [usize; 3],
    /// Largest cutoff `2 R_max + skin` (m).
    pub max_cutoff: f64,
}

/// A Verlet neighbour list with skin, rebuilt by linked cells in a periodic orthorhombic cell.
///
/// All buffers are kept between builds, so once warmed up a rebuild does not allocate (unless
/// the system or the list grows). See the crate docs for the pair convention, the rebuild
/// criterion and the parallel build.
#[derive(Debug, Clone)]
pub struct NeighborList {
    skin: f64,
    brute_force_below: usize,
    parallel_above: usize,
    track_incidence: bool,
    pairs: Vec<[u32; 2]>,
    rebuilds: u64,
    built: bool,
    stats: BuildStats,
    /// Cell lengths at the last build, and their inverses.
    ref_lengths: DVec3,
    inv_ref_lengths: DVec3,
    /// Wrapped positions at the last build.
    ref_positions: Vec<DVec3>,
    /// The same in reduced coordinates, `r⁰ ⊙ (1 / L⁰)` (for `needs_rebuild`).
    ref_reduced: Vec<DVec3>,
    /// `pairs[pair_start[i]..pair_start[i + 1]]` are the pairs whose first index is `i`.
    pair_start: Vec<u32>,
    /// Incidence CSR (when tracked): `incidence[incidence_start[g]..incidence_start[g + 1]]`.
    incidence_start: Vec<u32>,
    incidence: Vec<u32>,
    scratch: cells::Scratch,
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
            parallel_above: DEFAULT_PARALLEL_ABOVE,
            track_incidence: false,
            pairs: Vec::new(),
            rebuilds: 0,
            built: false,
            stats: BuildStats::default(),
            ref_lengths: DVec3::ZERO,
            inv_ref_lengths: DVec3::ZERO,
            ref_positions: Vec::new(),
            ref_reduced: Vec::new(),
            pair_start: Vec::new(),
            incidence_start: Vec::new(),
            incidence: Vec::new(),
            scratch: cells::Scratch::default(),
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

    /// Split a linked-cell build into rayon tasks (on the current pool: [`rayon::ThreadPool::install`]
    /// picks it) when there are at least `n` grains (default [`DEFAULT_PARALLEL_ABOVE`];
    /// `usize::MAX` keeps every build on the calling thread, `0` splits whenever the pool has
    /// more than one thread). The output does not depend on this choice nor on the number of
    /// threads, only the speed.
    pub fn set_parallel_above(&mut self, n: usize) {
        self.parallel_above = n;
    }

    /// Also build, at every [`NeighborList::build`], the per-grain incidence lists returned by
    /// [`NeighborList::incident_pairs`] and [`NeighborList::incidence`] (off by default: it
    /// costs one more pass over the pairs). Takes effect from the next build.
    pub fn set_track_incidence(&mut self, on: bool) {
        self.track_incidence = on;
        if !on {
            self.incidence_start.clear();
            self.incidence.clear();
        }
    }
}

impl NeighborList {
    /// The listed pairs `[i, j]`, `i < j`, sorted by `(i, j)`.
    pub fn pairs(&self) -> &[[u32; 2]] {
        &self.pairs
    }

    /// Offsets of the pairs by first index (length `N + 1`, empty before the first build):
    /// `pairs()[off[i]..off[i + 1]]` are the pairs `[i, j]` of grain `i` with `j > i`, sorted by
    /// `j`. Comes free with every build.
    pub fn pair_offsets(&self) -> &[u32] {
        &self.pair_start
    }

    /// The indices (into [`NeighborList::pairs`]) of the pairs grain `g` belongs to, as first or
    /// second index, in ascending order: first those where `g` is the second index (all below
    /// `pair_offsets()[g]`), then `pair_offsets()[g]..pair_offsets()[g + 1]`. Summing per-pair
    /// quantities over this list gives a result independent of any threading of the caller.
    ///
    /// Empty unless [`NeighborList::set_track_incidence`] was on at the last build; an empty
    /// slice for `g` out of range.
    pub fn incident_pairs(&self, g: usize) -> &[u32] {
        match self.incidence_start.get(g..g + 2) {
            Some(&[a, b]) => &self.incidence[a as usize..b as usize],
            _ => &[],
        }
    }

    /// The whole incidence CSR `(offsets, indices)`: grain `g`'s list of
    /// [`NeighborList::incident_pairs`] is `indices[offsets[g]..offsets[g + 1]]`; `offsets` has
    /// length `N + 1` and `indices` length `2 · pairs().len()` (both empty unless tracked).
    pub fn incidence(&self) -> (&[u32], &[u32]) {
        (&self.incidence_start, &self.incidence)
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

#[cfg(test)]
mod tests {
    use super::*;
    use build::grid_dims;
    use cells::{axis_neighbours, x_ranges};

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
        // a bin edge is at least cutoff · (1 + BIN_MARGIN): three bins of exactly the cutoff
        // are one too many
        let d = grid_dims(DVec3::splat(3.0), 1.0, 10_000);
        assert_eq!(d, [2, 2, 2]);
        let d = grid_dims(DVec3::splat(1.0), 1e-9, 10);
        assert!(d.iter().product::<usize>() <= 47);
        assert_eq!(grid_dims(DVec3::splat(f64::NAN), 1.0, 10), [1, 1, 1]);
        assert_eq!(grid_dims(DVec3::splat(-1.0), 1.0, 10), [1, 1, 1]);
        assert_eq!(grid_dims(DVec3::splat(1.0), f64::INFINITY, 10), [1, 1, 1]);
    }
}
