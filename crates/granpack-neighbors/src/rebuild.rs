//! [`NeighborList::needs_rebuild`]: the rebuild criterion under motion and cell shrink, scanned
//! branch-free in blocks (crate docs, "Rebuild criterion").

use super::*;

impl NeighborList {
    /// True when some pair not in the list might now be in contact (`distance < R_i + R_j`),
    /// for the cell `cell` and the positions `positions` (wrapped by the caller).
    ///
    /// Returns `true` when `2 u_max + max(0, max_α(1 − L_α/L⁰_α)) (2 R_max + skin)` exceeds the
    /// skin, where `u_max` is the largest non-affine displacement since the last build measured
    /// in reduced coordinates with minimum image (see the crate docs for the derivation). Also
    /// `true` before the first build, when the number of grains changed, or on NaN input.
    /// O(N), never allocates; the scan is branch-free over blocks of grains and stops after
    /// the first block that holds a grain which moved too far (the answer does not depend on
    /// where it stops). Above [`NEEDS_REBUILD_PARALLEL_ABOVE`] grains the blocks are scanned
    /// by rayon tasks (same answer).
    pub fn needs_rebuild(&self, cell: &Cell, positions: &[DVec3]) -> bool {
        let Some(test) = self.displacement_test(cell, positions.len()) else {
            return true;
        };
        if positions.len() >= NEEDS_REBUILD_PARALLEL_ABOVE && rayon::current_num_threads() > 1 {
            positions
                .par_chunks(4 * NEEDS_REBUILD_BLOCK)
                .enumerate()
                .any(|(k, p)| test.any_moved(4 * NEEDS_REBUILD_BLOCK * k, p))
        } else {
            test.any_moved(0, positions)
        }
    }

    /// The grain-by-grain part of [`NeighborList::needs_rebuild`] for `n` grains in `cell`, to
    /// be run on pieces of the grains (by a pass that has just moved them, say): `None` when
    /// the answer is a rebuild without looking at the grains (before the first build, a
    /// changed grain count, a shrink that uses up the skin, NaN in the cell); otherwise
    /// `needs_rebuild(cell, positions)` is whether [`DisplacementTest::any_moved`] is true for
    /// some piece of `positions`.
    pub fn displacement_test(&self, cell: &Cell, n: usize) -> Option<DisplacementTest<'_>> {
        if !self.built || n != self.ref_positions.len() {
            return None;
        }
        let l = cell.lengths;
        let l0 = self.ref_lengths;
        let ratio = l / l0;
        if !(ratio.is_finite() && ratio.min_element() > 0.0) {
            return None;
        }
        let shrink = (1.0 - ratio.min_element()).max(0.0);
        let cutoff = self.stats.max_cutoff;
        let margin = 64.0 * f64::EPSILON * (l.max_element() + cutoff.abs());
        let allowed = 0.5 * (self.skin - shrink * cutoff - margin);
        // NaN anywhere (cell, skin) means rebuild.
        if allowed.is_nan() || allowed < 0.0 {
            return None;
        }
        Some(DisplacementTest {
            moved: Displacement {
                l,
                inv_l: 1.0 / l,
                allowed2: allowed * allowed,
            },
            // The fast test is exact when no admissible displacement reaches half an edge.
            blocks: allowed < 0.5 * l.min_element(),
            refs: &self.ref_reduced,
        })
    }
}

/// The displacement test of [`NeighborList::needs_rebuild`] for one cell, on pieces of the
/// grains ([`NeighborList::displacement_test`]).
#[derive(Clone, Copy)]
pub struct DisplacementTest<'a> {
    moved: Displacement,
    /// The branch-free block test first (else the exact test for every grain).
    blocks: bool,
    /// The grains' reduced positions at the last build.
    refs: &'a [DVec3],
}

impl DisplacementTest<'_> {
    /// Whether some grain of `positions`, the grains `first..first + positions.len()`, moved
    /// too far since the last build. Panics if those are not grains of the list.
    pub fn any_moved(&self, first: usize, positions: &[DVec3]) -> bool {
        let refs = &self.refs[first..first + positions.len()];
        let moved = self.moved;
        if !self.blocks {
            return positions
                .iter()
                .zip(refs)
                .any(|(r, s0)| moved.exceeds_exact(*r, *s0));
        }
        positions
            .chunks(NEEDS_REBUILD_BLOCK)
            .zip(refs.chunks(NEEDS_REBUILD_BLOCK))
            .any(|(p, s)| {
                !moved.block_within(p, s)
                    && p.iter().zip(s).any(|(r, s0)| moved.exceeds_exact(*r, *s0))
            })
    }
}

/// Grains per block of the scan of [`NeighborList::needs_rebuild`].
pub(crate) const NEEDS_REBUILD_BLOCK: usize = 64;

/// Above this many grains [`NeighborList::needs_rebuild`] scans its blocks with rayon tasks.
pub const NEEDS_REBUILD_PARALLEL_ABOVE: usize = 1 << 15;

/// The displacement test of [`NeighborList::needs_rebuild`] for one cell.
#[derive(Clone, Copy)]
pub(crate) struct Displacement {
    pub(crate) l: DVec3,
    pub(crate) inv_l: DVec3,
    pub(crate) allowed2: f64,
}

impl Displacement {
    /// Exact test of one grain: `|L ⊙ (Δs − round(Δs))|² > allowed²` or NaN.
    #[inline]
    pub(crate) fn exceeds_exact(&self, r: DVec3, s0: DVec3) -> bool {
        let ds = r * self.inv_l - s0;
        let u = self.l
            * DVec3::new(
                Cell::reduced_image(ds.x),
                Cell::reduced_image(ds.y),
                Cell::reduced_image(ds.z),
            );
        let u2 = u.length_squared();
        u2 > self.allowed2 || u2.is_nan()
    }

    /// Branch-free test of a block: true when every grain has `|u|² ≤ allowed²` with the
    /// magic-number rounding. When `allowed < L_min / 2` this implies the exact test passes for
    /// every grain (the residuals are then below one half, so they are the minimum images,
    /// computed exactly); a block that fails is re-judged with the exact test.
    #[inline]
    pub(crate) fn block_within(&self, p: &[DVec3], s: &[DVec3]) -> bool {
        let (l, inv_l, allowed2) = (self.l, self.inv_l, self.allowed2);
        let mut ok = true;
        for (r, s0) in p.iter().zip(s) {
            let dx = r.x * inv_l.x - s0.x;
            let dy = r.y * inv_l.y - s0.y;
            let dz = r.z * inv_l.z - s0.z;
            let ux = l.x * (dx - Cell::round_magic(dx));
            let uy = l.y * (dy - Cell::round_magic(dy));
            let uz = l.z * (dz - Cell::round_magic(dz));
            ok &= ux * ux + uy * uy + uz * uz <= allowed2;
        }
        ok
    }
}
