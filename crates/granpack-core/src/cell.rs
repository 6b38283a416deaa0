//! The periodic orthorhombic cell.

use glam::{DVec3, IVec3};
use serde::{Deserialize, Serialize};

/// Integer periodic image shift of a pair: the branch vector of a pair is
/// `r_j − r_i − shift ⊙ L` (component-wise product with the cell lengths).
pub type ImageShift = IVec3;

/// An orthorhombic cell, periodic along its three axes, with edge lengths `lengths` (m).
///
/// Positions live in `[0, L_α)` along each axis. The cell deforms only by changing its edge
/// lengths (no shear of the cell itself: shear moduli come from the stiffness matrix).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Edge lengths L_1, L_2, L_3 (m).
    pub lengths: DVec3,
}

impl Cell {
    /// A cell with edge lengths `lengths` (m).
    pub fn new(lengths: DVec3) -> Self {
        Self { lengths }
    }

    /// A cubic cell of edge `edge` (m).
    pub fn cubic(edge: f64) -> Self {
        Self {
            lengths: DVec3::splat(edge),
        }
    }

    /// Volume L_1 L_2 L_3 (m³).
    pub fn volume(&self) -> f64 {
        self.lengths.x * self.lengths.y * self.lengths.z
    }

    /// Area of the face normal to axis `axis` (0, 1 or 2), in m².
    pub fn face_area(&self, axis: usize) -> f64 {
        self.volume() / self.lengths[axis]
    }

    /// Minimum-image version of a separation `d = r_j − r_i` (m): returns the branch vector
    /// `d − shift ⊙ L` with each component in `[−L/2, L/2]`, and the integer `shift`.
    #[inline]
    pub fn minimum_image(&self, d: DVec3) -> (DVec3, ImageShift) {
        let s = (d / self.lengths).round();
        (
            d - s * self.lengths,
            IVec3::new(s.x as i32, s.y as i32, s.z as i32),
        )
    }

    /// Minimum-image branch vector only (see [`Cell::minimum_image`]).
    #[inline]
    pub fn branch(&self, d: DVec3) -> DVec3 {
        d - (d / self.lengths).round() * self.lengths
    }

    /// Minimum-image branch vector of `d = r_j − r_i` for two positions that are both wrapped
    /// into the primary cell (so each component of `d` lies in `(−L, L)`): one conditional
    /// shift per axis, written as two selects (no branches, no division or rounding). Equal to
    /// [`Cell::branch`] under that precondition (up to the choice at exactly ±L/2).
    #[inline(always)]
    pub fn branch_wrapped(&self, d: DVec3) -> DVec3 {
        let l = self.lengths;
        let half = 0.5 * l;
        DVec3::new(
            fold_axis(d.x, l.x, half.x),
            fold_axis(d.y, l.y, half.y),
            fold_axis(d.z, l.z, half.z),
        )
    }

    /// Squared minimum-image distance `|branch_wrapped(pj − pi)|²` (m²) between two positions
    /// wrapped into the primary cell: the squared length of [`Cell::branch_wrapped`], bit for bit.
    #[inline(always)]
    pub fn distance2_wrapped(&self, pi: DVec3, pj: DVec3) -> f64 {
        let l = self.lengths;
        let half = 0.5 * l;
        let d = pj - pi;
        let x = fold_axis(d.x, l.x, half.x);
        let y = fold_axis(d.y, l.y, half.y);
        let z = fold_axis(d.z, l.z, half.z);
        x * x + y * y + z * z
    }

    /// Minimum image of a displacement `x` in reduced coordinates (units of the edge length):
    /// `x − round(x)`, with a fast path for `|x| ≤ 1.5` (always the case for two positions
    /// wrapped into the cell).
    #[inline(always)]
    pub fn reduced_image(x: f64) -> f64 {
        let y = if x > 0.5 {
            x - 1.0
        } else if x < -0.5 {
            x + 1.0
        } else {
            x
        };
        if y.abs() <= 0.5 { y } else { x - x.round() }
    }

    /// `x` rounded to the nearest integer (ties to even) by the magic number
    /// [`ROUND_MAGIC`], without a library call; exact for `|x| ≤ 2⁵¹` in round-to-nearest
    /// arithmetic. Used where a block of reduced displacements is folded branch-free.
    #[inline(always)]
    pub fn round_magic(x: f64) -> f64 {
        (x + ROUND_MAGIC) - ROUND_MAGIC
    }

    /// Minimum-image branch vector of `d` (like [`Cell::branch`]) from the precomputed inverse
    /// edge lengths `inv` = 1/L: `d − k ⊙ L` with `k = d ⊙ inv` rounded to the nearest integer
    /// (ties to even) by adding and subtracting 1.5 · 2⁵² — no division, no libm call and no
    /// branch (SSE2 has no rounding instruction, and branches on the image would mispredict).
    /// Valid for |d_α| L_α⁻¹ < 2⁵¹; the event-driven collider's minimum image.
    #[inline(always)]
    pub fn branch_by_inverse(&self, d: DVec3, inv: DVec3) -> DVec3 {
        let q = d * inv;
        let k = (q + DVec3::splat(ROUND_MAGIC)) - DVec3::splat(ROUND_MAGIC);
        d - k * self.lengths
    }

    /// Wrap a position into the primary cell `[0, L)`; positions at most one period outside
    /// (the case of every MD step) take a compare-and-add path, others the general one.
    #[inline]
    pub fn wrap(&self, r: DVec3) -> DVec3 {
        let l = self.lengths;
        let mut w = r;
        let mut near = true;
        for a in 0..3 {
            if w[a] < 0.0 {
                w[a] += l[a];
            } else if w[a] >= l[a] {
                w[a] -= l[a];
            }
            near &= w[a] >= 0.0 && w[a] < l[a];
        }
        if near { w } else { self.wrap_far(r) }
    }

    #[inline(never)]
    fn wrap_far(&self, r: DVec3) -> DVec3 {
        let mut w = r - (r / self.lengths).floor() * self.lengths;
        // floor can return L itself for tiny negative inputs through round-off.
        for a in 0..3 {
            if w[a] >= self.lengths[a] {
                w[a] -= self.lengths[a];
            }
            if w[a] < 0.0 {
                w[a] = 0.0;
            }
        }
        w
    }

    /// Branch vector `r_j − r_i − shift ⊙ L` for an explicit image shift.
    #[inline]
    pub fn branch_with_shift(&self, ri: DVec3, rj: DVec3, shift: ImageShift) -> DVec3 {
        rj - ri - shift.as_dvec3() * self.lengths
    }
}

/// `2⁵² + 2⁵¹`: for `|x| ≤ 2⁵¹`, `(x + C) − C` is `x` rounded to the nearest integer (ties to
/// even) in round-to-nearest arithmetic (see [`Cell::round_magic`]).
pub const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// One axis of [`Cell::distance2_wrapped`]: `d` in `(−L, L)` folded into `[−L/2, L/2]`.
/// One axis of the minimum image of `d ∈ (−L, L)`: two selects (no branches). After `d > L/2`
/// is shifted, `d − L` is exact (Sterbenz) and ≥ −L/2, so the second select never undoes the
/// first: the same result as `if d > L/2 { d − L } else if d < −L/2 { d + L } else { d }`.
#[inline(always)]
fn fold_axis(d: f64, l: f64, half: f64) -> f64 {
    let d = if d > half { d - l } else { d };
    if d < -half { d + l } else { d }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn minimum_image_is_shortest() {
        let c = Cell::new(DVec3::new(1.0, 2.0, 3.0));
        let d = DVec3::new(0.9, -1.5, 1.4);
        let (b, s) = c.minimum_image(d);
        assert!((b - DVec3::new(-0.1, 0.5, 1.4)).length() < 1e-12);
        assert_eq!(s, IVec3::new(1, -1, 0));
        assert!((c.branch_with_shift(DVec3::ZERO, d, s) - b).length() < 1e-15);
    }

    #[test]
    fn branch_by_inverse_is_the_minimum_image() {
        let c = Cell::new(DVec3::new(1.0, 2.0, 3.0));
        let inv = DVec3::ONE / c.lengths;
        let d = DVec3::new(0.9, -1.5, 4.4);
        let b = c.branch_by_inverse(d, inv);
        assert!((b - DVec3::new(-0.1, 0.5, 1.4)).length() < 1e-12);
        // Exactly half a period: rounds to even (0 and 2 periods), unlike `round`.
        let h = c.branch_by_inverse(DVec3::new(0.5, 3.0, 0.0), inv);
        assert_eq!(h, DVec3::new(0.5, -1.0, 0.0));
    }

    #[test]
    fn branch_wrapped_equals_branch_for_wrapped_positions() {
        let c = Cell::new(DVec3::new(1.0, 2.0, 3.0));
        let mut x = 0.123_f64;
        for _ in 0..10_000 {
            // Deterministic pseudo-random positions in the cell.
            let mut next = || {
                x = (x * 9301.0 + 49297.0) % 233280.0;
                x / 233280.0
            };
            let ri = DVec3::new(next(), next() * 2.0, next() * 3.0);
            let rj = DVec3::new(next(), next() * 2.0, next() * 3.0);
            let d = rj - ri;
            assert!((c.branch_wrapped(d) - c.branch(d)).length() < 1e-12);
        }
    }

    #[test]
    fn distance2_wrapped_is_the_squared_branch_wrapped() {
        let c = Cell::new(DVec3::new(1.0, 2.0, 3.5));
        let pts = [0.0, 1e-12, 0.1, 0.25, 0.49, 0.5, 0.51, 0.75, 0.9, 0.999_999];
        for &a in &pts {
            for &b in &pts {
                let pi = DVec3::new(a, 2.0 * b, 3.5 * a);
                let pj = DVec3::new(b, 2.0 * a, 3.5 * b);
                let d2 = c.distance2_wrapped(pi, pj);
                // bit for bit the squared length of the compare-and-select branch vector
                assert_eq!(
                    d2.to_bits(),
                    c.branch_wrapped(pj - pi).length_squared().to_bits()
                );
                // and the division-and-rounding minimum image up to round-off
                let exact = c.branch(pj - pi).length_squared();
                assert!((d2 - exact).abs() <= 1e-12, "{a} {b}: {d2} vs {exact}");
            }
        }
    }

    #[test]
    fn reduced_image_is_the_minimum_image() {
        for x in [-2.7, -1.2, -0.6, -0.5, -0.2, 0.0, 0.3, 0.5, 0.7, 1.4, 3.6] {
            let y = Cell::reduced_image(x);
            assert!(y.abs() <= 0.5 + 1e-15, "{x} -> {y}");
            assert!(((x - y) - (x - y).round()).abs() < 1e-12, "{x} -> {y}");
        }
        for x in [-3.5, -2.5, -1.5, -0.5, 0.5, 1.5, 2.5, 7.25, -1e6 - 0.3] {
            assert_eq!(Cell::round_magic(x), x.round_ties_even(), "{x}");
        }
    }

    #[test]
    fn wrap_stays_inside() {
        let c = Cell::cubic(1.0);
        for x in [-1e-17, -0.3, 1.0, 2.5, 1.0 - 1e-17, -7.2, 1e6, 0.0] {
            let w = c.wrap(DVec3::splat(x));
            assert!(w.x >= 0.0 && w.x < 1.0, "{x} -> {}", w.x);
        }
    }
}
