//! The contact law written once for any number of contacts at a time.
//!
//! [`law`] is generic over a [`Real`]: `f64` (one contact, what [`crate::evaluate_with`] runs),
//! [`F64x4`] or [`F64x8`] (four or eight contacts side by side, what the MD driver runs in its
//! AVX2 and AVX-512 builds). Every branch of the law is a `select` between lanes, and each
//! lane does exactly the IEEE operations of the scalar version in the same order (Rust never
//! fuses or reorders floating-point operations), so a lane gives the same bits as `f64` on the
//! same input, whatever instruction set the compiler vectorises it for. The tests check this
//! bit for bit on random contacts, for both widths.

use crate::{ContactParams, LeverArm, TangentialUpdate};
use std::ops::{Add, Mul, Neg, Sub};

/// A floating-point type the law can run on: one `f64`, or several in lanes.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    /// Per-lane truth values.
    type Mask: Copy;
    /// All lanes equal to `x`.
    fn splat(x: f64) -> Self;
    /// Lane-wise division.
    fn div(self, other: Self) -> Self;
    /// Lane-wise square root.
    fn sqrt(self) -> Self;
    /// Lane-wise `f64::max` (a NaN lane takes the other operand).
    fn max(self, other: Self) -> Self;
    /// Lane-wise `self < other`.
    fn lt(self, other: Self) -> Self::Mask;
    /// Lane-wise `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// Lane-wise `self <= other`.
    fn le(self, other: Self) -> Self::Mask;
    /// Lane-wise `a && b`.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// Lane-wise `!a`.
    fn not(a: Self::Mask) -> Self::Mask;
    /// Lane-wise `if mask { a } else { b }`.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn div(self, other: Self) -> Self {
        self / other
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn max(self, other: Self) -> Self {
        f64::max(self, other)
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
    #[inline(always)]
    fn and(a: bool, b: bool) -> bool {
        a && b
    }
    #[inline(always)]
    fn not(a: bool) -> bool {
        !a
    }
    #[inline(always)]
    fn select(mask: bool, a: Self, b: Self) -> Self {
        if mask { a } else { b }
    }
}

#[inline(always)]
fn mask(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

/// A [`Real`] made of several `f64` lanes, with its masks as bit patterns (all bits set where
/// true), so that selects compile to bitwise blends.
pub trait Lanes: Real + Default {
    /// Number of lanes.
    const N: usize;
    /// Lane `l`.
    fn get(&self, l: usize) -> f64;
    /// Set lane `l` to `v`.
    fn set(&mut self, l: usize, v: f64);
    /// True where lane `l` of mask `m` is set.
    fn lane(m: &Self::Mask, l: usize) -> bool;
}

macro_rules! lanes_type {
    ($name:ident, $mask:ident, $n:expr, $align:literal, $doc:expr, $mask_doc:expr) => {
        #[doc = $doc]
        #[derive(Debug, Clone, Copy, PartialEq)]
        #[repr(C, align($align))]
        pub struct $name(pub [f64; $n]);

        impl Default for $name {
            #[inline(always)]
            fn default() -> Self {
                Self([0.0; $n])
            }
        }

        #[doc = $mask_doc]
        pub type $mask = [u64; $n];

        impl Add for $name {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                Self(std::array::from_fn(|l| self.0[l] + o.0[l]))
            }
        }

        impl Sub for $name {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                Self(std::array::from_fn(|l| self.0[l] - o.0[l]))
            }
        }

        impl Mul for $name {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                Self(std::array::from_fn(|l| self.0[l] * o.0[l]))
            }
        }

        impl Neg for $name {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                Self(std::array::from_fn(|l| -self.0[l]))
            }
        }

        impl Real for $name {
            type Mask = $mask;
            #[inline(always)]
            fn splat(x: f64) -> Self {
                Self([x; $n])
            }
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                Self(std::array::from_fn(|l| self.0[l] / o.0[l]))
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                Self(std::array::from_fn(|l| self.0[l].sqrt()))
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                Self(std::array::from_fn(|l| self.0[l].max(o.0[l])))
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $mask {
                std::array::from_fn(|l| mask(self.0[l] < o.0[l]))
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $mask {
                std::array::from_fn(|l| mask(self.0[l] > o.0[l]))
            }
            #[inline(always)]
            fn le(self, o: Self) -> $mask {
                std::array::from_fn(|l| mask(self.0[l] <= o.0[l]))
            }
            #[inline(always)]
            fn and(a: $mask, b: $mask) -> $mask {
                std::array::from_fn(|l| a[l] & b[l])
            }
            #[inline(always)]
            fn not(a: $mask) -> $mask {
                std::array::from_fn(|l| !a[l])
            }
            #[inline(always)]
            fn select(m: $mask, a: Self, b: Self) -> Self {
                Self(std::array::from_fn(|l| {
                    f64::from_bits((a.0[l].to_bits() & m[l]) | (b.0[l].to_bits() & !m[l]))
                }))
            }
        }

        impl Lanes for $name {
            const N: usize = $n;
            #[inline(always)]
            fn get(&self, l: usize) -> f64 {
                self.0[l]
            }
            #[inline(always)]
            fn set(&mut self, l: usize, v: f64) {
                self.0[l] = v;
            }
            #[inline(always)]
            fn lane(m: &$mask, l: usize) -> bool {
                m[l] != 0
            }
        }
    };
}

lanes_type!(
    F64x4,
    Mask4,
    4,
    32,
    "Four `f64` lanes (the width of an AVX2 register).",
    "Lane masks of [`F64x4`]: all bits set (true) or clear (false) per lane."
);
lanes_type!(
    F64x8,
    Mask8,
    8,
    64,
    "Eight `f64` lanes (the width of an AVX-512 register).",
    "Lane masks of [`F64x8`]: all bits set (true) or clear (false) per lane."
);

/// A 3-vector of [`Real`]s. Its dot and cross products associate exactly as glam's `DVec3`
/// (`(x x' + y y') + z z'`, `y z' − y' z`, …), so `V3<f64>` reproduces glam bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct V3<T> {
    /// x component.
    pub x: T,
    /// y component.
    pub y: T,
    /// z component.
    pub z: T,
}

impl<T: Real> V3<T> {
    /// A vector from its components.
    #[inline(always)]
    pub fn new(x: T, y: T, z: T) -> Self {
        Self { x, y, z }
    }
    /// `(x x' + y y') + z z'`.
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        (self.x * o.x) + (self.y * o.y) + (self.z * o.z)
    }
    /// `self × o`, as glam evaluates it.
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        Self {
            x: self.y * o.z - o.y * self.z,
            y: self.z * o.x - o.z * self.x,
            z: self.x * o.y - o.x * self.y,
        }
    }
    /// Each component times `s`.
    #[inline(always)]
    pub fn scale(self, s: T) -> Self {
        Self {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
    /// Lane-wise `if mask { a } else { b }`.
    #[inline(always)]
    pub fn select(mask: T::Mask, a: Self, b: Self) -> Self {
        Self {
            x: T::select(mask, a.x, b.x),
            y: T::select(mask, a.y, b.y),
            z: T::select(mask, a.z, b.z),
        }
    }
    /// All components zero.
    #[inline(always)]
    pub fn zero() -> Self {
        Self::new(T::splat(0.0), T::splat(0.0), T::splat(0.0))
    }
}

impl<T: Real> Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<T: Real> Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

/// Input of [`law`] for each lane (SI units as in [`crate::PairState`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct LawInput<T> {
    /// Branch vector r_j − r_i (m).
    pub branch: V3<T>,
    /// R_i (m).
    pub radius_i: T,
    /// R_j (m).
    pub radius_j: T,
    /// v_j − v_i including the affine cell term (m/s).
    pub relative_velocity: V3<T>,
    /// ω_i (rad/s).
    pub spin_i: V3<T>,
    /// ω_j (rad/s).
    pub spin_j: V3<T>,
    /// `2E*√R*` of [`crate::PairConstants`].
    pub stiffness_coefficient: T,
    /// `√(m* 2E*√R*)` of [`crate::PairConstants`].
    pub damping_coefficient: T,
    /// Stored F_T (N) of the history.
    pub tangential_force: V3<T>,
    /// Stored deflection (m) of the history (≤ 0: new contact).
    pub deflection: T,
}

/// Output of [`law`] for each lane; meaningful where `closed` is true.
#[derive(Debug, Clone, Copy)]
pub struct LawOutput<T: Real> {
    /// The contact is closed (h > 0, or non-finite input, which is not hidden).
    pub closed: T::Mask,
    /// Coulomb cap reached.
    pub sliding: T::Mask,
    /// Total force on j (N).
    pub force: V3<T>,
    /// Torque on i (N m).
    pub torque_i: V3<T>,
    /// Torque on j (N m).
    pub torque_j: V3<T>,
    /// Unit normal.
    pub normal: V3<T>,
    /// Deflection h (m).
    pub deflection: T,
    /// Total normal force F_N (N).
    pub normal_force: T,
    /// Elastic normal force (N).
    pub elastic_normal_force: T,
    /// K_N (N/m).
    pub normal_stiffness: T,
    /// K_T (N/m).
    pub tangential_stiffness: T,
    /// New F_T (N) to store in the history.
    pub tangential_force: V3<T>,
}

/// The contact law of [`crate::evaluate_with`] on every lane of `x` over one step `dt` (s).
#[inline(always)]
pub fn law<T: Real>(params: &ContactParams, dt: f64, x: &LawInput<T>) -> LawOutput<T> {
    let zero = T::splat(0.0);
    let radius_sum = x.radius_i + x.radius_j;
    let d2 = x.branch.dot(x.branch);
    // open when d² ≥ (R_i + R_j)² or h ≤ 0; NaN input stays "closed" (and NaN)
    let reach2 = radius_sum * radius_sum;
    let d = d2.sqrt();
    let h = radius_sum - d;
    let closed = T::and(
        T::not(T::le(reach2, d2)), // !(d2 >= reach2)
        T::not(T::le(h, zero)),
    );
    let inv_d = T::splat(1.0).div(d);
    let n = V3::select(
        T::gt(d, zero),
        x.branch.scale(inv_d),
        V3::new(zero, zero, T::splat(1.0)),
    );

    // Normal part: K_N = (2E*√R*)·√h and F_N^el = (2/3) K_N h.
    let sqrt_h = h.sqrt();
    let kn = x.stiffness_coefficient * sqrt_h;
    let f_el = T::splat(2.0 / 3.0) * kn * h;
    let kt = T::splat(params.stiffness_ratio) * kn;
    let f_n = if params.damping_ratio > 0.0 {
        // 2ζ √(m* K_N) ḣ with √(m* K_N) = damping_coefficient · h^{1/4}
        let h_dot = -x.relative_velocity.dot(n);
        let f_visc =
            T::splat(2.0 * params.damping_ratio) * x.damping_coefficient * sqrt_h.sqrt() * h_dot;
        (f_el + f_visc).max(zero)
    } else {
        f_el
    };

    let mut force = n.scale(f_n);
    let mut torque_i = V3::zero();
    let mut torque_j = V3::zero();
    let mut ft_new = V3::zero();
    let mut sliding = T::lt(zero, zero); // all false
    if params.tangential_active() {
        // 1. carry the stored force with the contact frame (objectivity) and
        // 2. rescale it when K_T decreased (Elata–Berryman).
        let old = x.tangential_force;
        let old2 = old.dot(old);
        // LAMMPS's `pair granular` carries the stored force by projection only (no twist).
        let twist = match params.lever_arm {
            LeverArm::Consistent => T::splat(0.5 * dt) * (x.spin_i + x.spin_j).dot(n),
            LeverArm::Lammps => zero,
        };
        let rot = (old - n.scale(old.dot(n))) + n.cross(old).scale(twist);
        let rot2 = rot.dot(rot);
        // restore |F_T|, and multiply by K_T(h)/K_T(h_old) = √(h/h_old) when the stiffness
        // decreased: one division and one square root for both
        let plain = old2.div(rot2);
        let scale2 = if params.tangential == TangentialUpdate::EnergyConsistent {
            let rescaled = (old2 * h).div(rot2 * x.deflection);
            T::select(T::lt(h, x.deflection), rescaled, plain)
        } else {
            plain
        };
        let carried = T::and(
            T::not(T::le(x.deflection, zero)),
            T::and(T::gt(old2, zero), T::gt(rot2, zero)),
        );
        let mut ft = V3::select(carried, rot.scale(scale2.sqrt()), V3::zero());
        // 3. increment by the tangential displacement of j's contact point relative to i's.
        //    The torques use the arms ℓ = R − h/2; the contact-point velocity uses them too
        //    (consistent) or the radii (LAMMPS `pair granular`).
        let half = T::splat(0.5) * h;
        let (arm_i, arm_j) = (x.radius_i - half, x.radius_j - half);
        let (vel_i, vel_j) = match params.lever_arm {
            LeverArm::Consistent => (arm_i, arm_j),
            LeverArm::Lammps => (x.radius_i, x.radius_j),
        };
        let v_c = x.relative_velocity - (x.spin_i.scale(vel_i) + x.spin_j.scale(vel_j)).cross(n);
        let du_t = (v_c - n.scale(v_c.dot(n))).scale(T::splat(dt));
        ft = ft - du_t.scale(kt);
        // 4. Coulomb cap.
        let limit = T::splat(params.friction) * f_el;
        let ft2 = ft.dot(ft);
        sliding = T::gt(ft2, limit * limit);
        ft = V3::select(sliding, ft.scale(limit.div(ft2.sqrt())), ft);
        force = force + ft;
        // τ_i = ℓ_i f × n and τ_j = ℓ_j f × n; only F_T contributes.
        let lever = ft.cross(n);
        torque_i = lever.scale(arm_i);
        torque_j = lever.scale(arm_j);
        ft_new = ft;
    }
    LawOutput {
        closed,
        sliding,
        force,
        torque_i,
        torque_j,
        normal: n,
        deflection: h,
        normal_force: f_n,
        elastic_normal_force: f_el,
        normal_stiffness: kn,
        tangential_stiffness: kt,
        tangential_force: ft_new,
    }
}
