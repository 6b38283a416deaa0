//! The event-driven engine: ballistic flights, elastic collisions, neighbour shells.

use crate::EdError;
use crate::calendar::Calendar;
use glam::DVec3;
use granpack_core::Cell;

mod events;
mod shells;

/// Marker in the partner slot: the grain's next event is a neighbour-shell exit.
const EXIT: u32 = u32::MAX;

/// One grain, laid out in one 64-byte cache line: position `r` at the grain's own time `t`,
/// velocity `v`, and the radius at full size (`rad`; the actual radius is `rad · s(t)`).
#[repr(C, align(64))]
#[derive(Debug, Clone, Copy)]
struct Grain {
    r: DVec3,
    t: f64,
    v: DVec3,
    rad: f64,
}

/// A grain's neighbour-list centre `c` (its position at the last rebuild) and its full radius,
/// in one half cache line.
#[repr(C, align(32))]
#[derive(Debug, Clone, Copy)]
struct Centre {
    c: DVec3,
    rad: f64,
}

/// Tunable numerical parameters of a [`Collider`] (they change speed, never results beyond
/// round-off).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ColliderParams {
    /// Half-width δ of the neighbour shell, as a fraction of the mean diameter. A grain's
    /// neighbour list holds every grain whose list centre lies within `σ_ij + 2δ` of its own;
    /// the list is rebuilt when the grain strays more than δ from its centre. `None` (default)
    /// picks it from the packing fraction at full size ([`auto_shell`]).
    pub shell: Option<f64>,
    /// Overlap accepted in the starting state, as a fraction of the contact distance `σ_ij`.
    /// Pairs that overlap less than this are treated as touching (an approaching one collides
    /// at once, a receding one is left alone).
    pub overlap_tolerance: f64,
}

impl Default for ColliderParams {
    fn default() -> Self {
        Self {
            shell: None,
            overlap_tolerance: 1e-9,
        }
    }
}

/// The default neighbour-shell half-width δ, as a fraction of the mean diameter, at packing
/// fraction `phi`: a few mean free paths `ℓ = σ / (6√2 Φ g(σ))` (Carnahan–Starling g), kept
/// within [0.05, 0.5]. Measured optimum at N = 4000 (speed only; results do not depend on it).
pub fn auto_shell(phi: f64) -> f64 {
    let g = (1.0 - 0.5 * phi) / (1.0 - phi).powi(3);
    let mfp = 1.0 / (6.0 * std::f64::consts::SQRT_2 * phi.max(1e-6) * g);
    (AUTO_SHELL_MFP * mfp).clamp(0.05, 0.5)
}

/// Shell width in mean free paths chosen by [`auto_shell`].
const AUTO_SHELL_MFP: f64 = 4.0;

/// Why [`Collider::run`] returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Halt {
    /// The requested total number of collisions was reached.
    Collisions,
    /// The stop time was reached (every event up to it has been processed).
    Time,
    /// The event budget ran out.
    Budget,
    /// No event will ever happen (no relative motion).
    NoEvents,
}

/// Exact event-driven dynamics of hard spheres in a periodic orthorhombic cell.
///
/// Grains fly ballistically between instantaneous elastic collisions. Each grain carries its own
/// time (positions are advanced lazily), has exactly one scheduled next event (a collision with a
/// given partner, or the exit from its neighbour shell) in a tournament-tree calendar, and a
/// collision counter that invalidates stale predictions lazily. Radii may grow linearly in time
/// (Lubachevsky–Stillinger): radius `R_i s(t)` with `s(t) = s_ref + ṡ (t − t_ref) ≤ 1`.
///
/// The event loop does not allocate, except in two cold paths: when a neighbour list outgrows
/// its capacity (the capacity then doubles, a bounded number of times) and when more than 128
/// grains lie within the cutoff of one grain (extreme size ratios).
#[derive(Debug, Clone)]
pub struct Collider {
    cell: Cell,
    len: DVec3,
    /// 1/L per axis.
    inv_len: DVec3,
    g: Vec<Grain>,
    mass: Vec<f64>,
    inv_mass: Vec<f64>,
    count: Vec<u32>,
    partner: Vec<u32>,
    pcount: Vec<u32>,
    /// Runner-up of the last full prediction: (absolute time, partner or EXIT or NONE, its
    /// counter). Used when the best prediction turns out stale.
    second: Vec<(f64, u32, u32)>,
    cal: Calendar,
    now: f64,
    s_ref: f64,
    t_ref: f64,
    rate: f64,
    delta: f64,
    /// List centres with the grains' full radii (what the candidate search reads, together).
    center: Vec<Centre>,
    nb: Vec<u32>,
    nb_len: Vec<u32>,
    /// Back-pointers, laid out like `nb`: entry k of grain i's list is grain j = nb[i·cap + k]
    /// and i sits at position back[i·cap + k] of j's list (removal in O(1)).
    back: Vec<u32>,
    cap: usize,
    brute: bool,
    dims: [usize; 3],
    head: Vec<u32>,
    next: Vec<u32>,
    prev: Vec<u32>,
    home: Vec<u32>,
    collisions: u64,
    events: u64,
    rebuilds: u64,
    virial: f64,
}

const NIL: u32 = u32::MAX;
/// Neighbours whose pair times are computed together in `predict`.
const LANES: usize = 4;
/// Marker in the runner-up slot: nothing usable.
const NONE: u32 = u32::MAX - 1;

/// Time until a pair at separation `d` (j relative to i), relative velocity `v`, contact
/// distance `sig` growing at `sigp`, first touches, from the cancellation-free root
/// `t = f0 / (−b + √(b² − a f0))` of `f0 + 2 b t + a t² = 0` with `f0 = d² − σ²`,
/// `b = d·v − σσ'`, `a = v² − σ'²`. Overlapping pairs that approach collide at once (0);
/// receding ones never (∞).
#[inline(always)]
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) fn pair_time(d: DVec3, v: DVec3, sig: f64, sigp: f64) -> f64 {
    let b = d.dot(v) - sig * sigp;
    let a = v.dot(v) - sigp * sigp;
    if b >= 0.0 && a >= 0.0 {
        return f64::INFINITY;
    }
    let f0 = d.dot(d) - sig * sig;
    if f0 <= 0.0 {
        return if b < 0.0 { 0.0 } else { f64::INFINITY };
    }
    let disc = b * b - a * f0;
    if disc < 0.0 {
        return f64::INFINITY;
    }
    f0 / (disc.sqrt() - b)
}

/// [`pair_time`] without data-dependent branches, as the bit pattern of the (non-negative)
/// time: the same result for every input where [`pair_time`] is finite or +∞ (a NaN from the
/// measure-zero case `f0 = +0, b ≥ 0` sorts above +∞ and is never chosen).
///
/// Conditions are read from sign bits and combined with masks: comparisons here have
/// unpredictable outcomes and the compiler would turn them into branches.
#[inline(always)]
fn pair_time_bits<const GROW: bool>(d: DVec3, v: DVec3, sig: f64, sigp: f64) -> u64 {
    // Without growth σ' = 0 and these are bit-for-bit the same as the general expressions.
    let (b, a) = if GROW {
        (d.dot(v) - sig * sigp, v.dot(v) - sigp * sigp)
    } else {
        (d.dot(v), v.dot(v))
    };
    let f0 = d.dot(d) - sig * sig;
    let disc = b * b - a * f0;
    let root = f0 / (disc.max(0.0).sqrt() - b);
    let neg = |x: f64| x.to_bits() >> 63; // 1 if x < 0 (or −0)
    let (sf0, sb, sa, sd) = (neg(f0), neg(b), neg(a), neg(disc));
    // hit: f0 ≥ 0, approaching (b < 0 or a < 0), real root. now: overlapping and b < 0.
    let hit = (1 - sf0) & (sb | sa) & (1 - sd);
    let now = sf0 & sb;
    let m_hit = hit.wrapping_neg();
    let m_now = now.wrapping_neg();
    ((root.to_bits() & m_hit) | (f64::INFINITY.to_bits() & !m_hit)) & !m_now
}

impl Collider {
    /// A collider for the given state at time 0 with radius scale `s = 1` and no growth.
    ///
    /// `positions` may lie anywhere (they are wrapped into the cell); `radii` (m), `masses` (kg)
    /// strictly positive; `velocities` (m/s) finite. The state is refused with
    /// [`EdError::Overlap`] if any pair overlaps by more than `params.overlap_tolerance` of its
    /// contact distance.
    pub fn new(
        cell: &Cell,
        positions: &[DVec3],
        radii: &[f64],
        masses: &[f64],
        velocities: &[DVec3],
        params: &ColliderParams,
    ) -> Result<Self, EdError> {
        Self::with_growth(cell, positions, radii, masses, velocities, params, 1.0, 0.0)
    }

    /// As [`Collider::new`], with radii `R_i · scale` growing as `R_i (scale + rate t)` until
    /// [`Collider::set_growth`] changes it. `radii` are the full-size radii (`scale = 1`); the
    /// caller must stop the growth before the scale exceeds 1 (neighbour shells are sized for
    /// full-size grains).
    #[allow(clippy::too_many_arguments)]
    pub fn with_growth(
        cell: &Cell,
        positions: &[DVec3],
        radii: &[f64],
        masses: &[f64],
        velocities: &[DVec3],
        params: &ColliderParams,
        scale: f64,
        rate: f64,
    ) -> Result<Self, EdError> {
        let n = positions.len();
        validate_inputs(cell, positions, radii, masses, velocities)?;
        if !(scale.is_finite() && (0.0..=1.0).contains(&scale) && rate.is_finite() && rate >= 0.0) {
            return Err(EdError::InvalidInput(format!(
                "radius scale {scale} must be in [0, 1] and growth rate {rate} finite and ≥ 0"
            )));
        }
        if params.shell.is_some_and(|x| !(x.is_finite() && x > 0.0))
            || !(params.overlap_tolerance.is_finite() && params.overlap_tolerance >= 0.0)
        {
            return Err(EdError::InvalidInput(format!(
                "bad collider parameters {params:?}"
            )));
        }
        let len = cell.lengths;
        let rmax = radii.iter().cloned().fold(0.0, f64::max);
        let mean_d = 2.0 * radii.iter().sum::<f64>() / n as f64;
        let lmin = len.min_element();
        // Minimum image must be unambiguous for every listed pair: L ≥ 2 (2 R_max + 2δ).
        let room = 0.5 * (0.5 * lmin - 2.0 * rmax);
        if room <= 1e-6 * rmax {
            return Err(EdError::CellTooSmall {
                edge: lmin,
                needed: 4.0 * rmax,
            });
        }
        let phi_full = radii.iter().map(|r| r.powi(3)).sum::<f64>() * 4.0 / 3.0
            * std::f64::consts::PI
            / cell.volume();
        let shell = params.shell.unwrap_or_else(|| auto_shell(phi_full));
        let delta = (shell * mean_d).min(0.99 * room);
        let cut = 2.0 * rmax + 2.0 * delta;
        let dims = [
            ((len.x / cut).floor() as usize).max(1),
            ((len.y / cut).floor() as usize).max(1),
            ((len.z / cut).floor() as usize).max(1),
        ];
        let brute = dims.iter().any(|&d| d < 3);
        let ncells = if brute {
            1
        } else {
            dims[0] * dims[1] * dims[2]
        };
        let mut g = Vec::with_capacity(n);
        for i in 0..n {
            let p = positions[i];
            let r = cell.wrap(p);
            g.push(Grain {
                r,
                t: 0.0,
                v: velocities[i],
                rad: radii[i],
            });
        }
        let mut c = Self {
            cell: *cell,
            len,
            inv_len: DVec3::ONE / len,
            center: g.iter().map(|x| Centre { c: x.r, rad: x.rad }).collect(),
            g,
            mass: masses.to_vec(),
            inv_mass: masses.iter().map(|m| 1.0 / m).collect(),
            count: vec![0; n],
            partner: vec![EXIT; n],
            pcount: vec![0; n],
            second: vec![(f64::INFINITY, NONE, 0); n],
            cal: Calendar::new(n),
            now: 0.0,
            s_ref: scale,
            t_ref: 0.0,
            rate,
            delta,
            nb: Vec::new(),
            nb_len: vec![0; n],
            back: Vec::new(),
            cap: 0,
            brute,
            dims,
            head: vec![NIL; ncells],
            next: vec![NIL; n],
            prev: vec![NIL; n],
            home: vec![0; n],
            collisions: 0,
            events: 0,
            rebuilds: 0,
            virial: 0.0,
        };
        for i in 0..n {
            let h = c.cell_of(c.center[i].c);
            c.insert(i, h);
        }
        c.build_all_lists(params.overlap_tolerance)?;
        c.predict_all();
        Ok(c)
    }
}

/// [`Collider::run`]'s event loop as a `pulp` operation: `pulp::Arch::dispatch` runs it in
/// the build for the widest instruction set this CPU has (x86-64-v3, i.e. AVX2 with its
/// companions, or v4 where available; the generic build elsewhere), chosen at run time without
/// any `unsafe` here. The loop is inlined into each build, whose pair-time blocks then use
/// 4-wide packed arithmetic. Every lane performs the same IEEE operations as the generic build:
/// Rust never contracts `a * b + c` into a fused multiply-add, even where the target enables
/// FMA, so trajectories are bit-identical on every CPU
/// (`tests::avx2_and_generic_event_loops_agree_bit_for_bit`).
struct EventLoop<'a> {
    collider: &'a mut Collider,
    max_collisions: u64,
    t_stop: f64,
    max_events: u64,
}

impl pulp::WithSimd for EventLoop<'_> {
    type Output = Halt;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> Halt {
        self.collider
            .run_impl(self.max_collisions, self.t_stop, self.max_events)
    }
}

impl Collider {
    /// Process events until the total number of collisions reaches `max_collisions`, the next
    /// event lies after `t_stop`, or `max_events` events have been processed in this call.
    /// On [`Halt::Time`] the current time becomes `t_stop`.
    pub fn run(&mut self, max_collisions: u64, t_stop: f64, max_events: u64) -> Halt {
        pulp::Arch::new().dispatch(EventLoop {
            collider: self,
            max_collisions,
            t_stop,
            max_events,
        })
    }

    #[inline(always)]
    fn run_impl(&mut self, max_collisions: u64, t_stop: f64, max_events: u64) -> Halt {
        let mut budget = max_events;
        loop {
            if self.collisions >= max_collisions {
                return Halt::Collisions;
            }
            if budget == 0 {
                return Halt::Budget;
            }
            let (t, i) = self.cal.first();
            if t > t_stop {
                if t_stop.is_finite() {
                    self.now = t_stop;
                    return Halt::Time;
                }
                return Halt::NoEvents;
            }
            budget -= 1;
            self.events += 1;
            debug_assert!(t >= self.now, "time ran backwards: {t} < {}", self.now);
            self.now = t;
            let p = self.partner[i];
            if p == EXIT {
                self.rebuild(i);
                self.predict(i);
            } else if self.count[p as usize] == self.pcount[i] {
                let j = p as usize;
                self.collide(i, j);
                self.predict(i);
                self.predict(j);
            } else {
                self.repredict_stale(i);
            }
        }
    }

    /// Bring every grain to the current time (wrapped into the cell).
    pub fn synchronize(&mut self) {
        for i in 0..self.g.len() {
            self.advance(i);
        }
    }

    /// Synchronize, then set the radius scale to `scale` (≤ 1) and its growth rate to `rate`
    /// (1/s), and reschedule every grain.
    pub fn set_growth(&mut self, scale: f64, rate: f64) {
        self.synchronize();
        self.s_ref = scale;
        self.t_ref = self.now;
        self.rate = rate;
        self.predict_all();
    }

    /// Synchronize, multiply every velocity by `factor`, and reschedule every grain.
    pub fn scale_velocities(&mut self, factor: f64) {
        self.synchronize();
        for gr in &mut self.g {
            gr.v *= factor;
        }
        self.predict_all();
    }

    /// Current simulation time (s).
    pub fn time(&self) -> f64 {
        self.now
    }
    /// Current radius scale s (actual radius = full radius · s).
    pub fn scale(&self) -> f64 {
        self.scale_at(self.now)
    }
    /// Current radius growth rate ds/dt (1/s).
    pub fn growth_rate(&self) -> f64 {
        self.rate
    }
    /// Number of grains.
    pub fn len(&self) -> usize {
        self.g.len()
    }
    /// True if there are no grains (never, for a constructed collider).
    pub fn is_empty(&self) -> bool {
        self.g.is_empty()
    }
    /// The periodic cell.
    pub fn cell(&self) -> &Cell {
        &self.cell
    }
    /// Total collisions processed since construction.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }
    /// Total events (collisions, stale predictions, shell exits) processed since construction.
    pub fn events(&self) -> u64 {
        self.events
    }
    /// Total neighbour-list rebuilds (shell exits) since construction.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }
    /// Σ σ_ij |Δp_ij| over all collisions since construction (kg m²/s): the collision virial.
    pub fn virial(&self) -> f64 {
        self.virial
    }
    /// Collisions of each grain since construction.
    pub fn grain_collisions(&self) -> &[u32] {
        &self.count
    }
    /// Absolute neighbour-shell half-width δ (m) actually used.
    pub fn shell(&self) -> f64 {
        self.delta
    }

    /// Positions at the current time, wrapped into `[0, L)` (does not modify the state).
    pub fn positions(&self) -> Vec<DVec3> {
        self.g
            .iter()
            .map(|gr| self.cell.wrap(gr.r + gr.v * (self.now - gr.t)))
            .collect()
    }
    /// Velocities (m/s).
    pub fn velocities(&self) -> Vec<DVec3> {
        self.g.iter().map(|gr| gr.v).collect()
    }
    /// Current radii `R_i s(t)` (m).
    pub fn radii(&self) -> Vec<f64> {
        let s = self.scale();
        self.g.iter().map(|gr| gr.rad * s).collect()
    }
    /// Masses (kg).
    pub fn masses(&self) -> &[f64] {
        &self.mass
    }
    /// Total kinetic energy Σ ½ m v² (J).
    pub fn kinetic_energy(&self) -> f64 {
        self.g
            .iter()
            .zip(&self.mass)
            .map(|(gr, m)| 0.5 * m * gr.v.length_squared())
            .sum()
    }
    /// Total momentum Σ m v (kg m/s).
    pub fn momentum(&self) -> DVec3 {
        self.g.iter().zip(&self.mass).map(|(gr, m)| gr.v * *m).sum()
    }
    /// Packing fraction at the current radius scale.
    pub fn packing_fraction(&self) -> f64 {
        let s = self.scale();
        let vs: f64 = self.g.iter().map(|gr| (gr.rad * s).powi(3)).sum::<f64>() * 4.0 / 3.0
            * std::f64::consts::PI;
        vs / self.cell.volume()
    }

    /// Largest overlap at the current time, relative to the contact distance, over the pairs
    /// in the neighbour lists (which contain every pair that can touch). Negative when no pair
    /// touches: then it is minus the smallest relative gap.
    pub fn max_overlap(&self) -> f64 {
        let pos = self.positions();
        let s = self.scale();
        let mut worst = f64::NEG_INFINITY;
        for i in 0..self.g.len() {
            let base = i * self.cap;
            for &j in &self.nb[base..base + self.nb_len[i] as usize] {
                let j = j as usize;
                let d = self
                    .cell
                    .branch_by_inverse(pos[j] - pos[i], self.inv_len)
                    .length();
                let sig = (self.g[i].rad + self.g[j].rad) * s;
                worst = worst.max((sig - d) / sig);
            }
        }
        worst
    }
}

pub(crate) fn validate_inputs(
    cell: &Cell,
    positions: &[DVec3],
    radii: &[f64],
    masses: &[f64],
    velocities: &[DVec3],
) -> Result<(), EdError> {
    let n = positions.len();
    if n < 2 {
        return Err(EdError::InvalidInput(format!(
            "need at least 2 grains, got {n}"
        )));
    }
    if n > (u32::MAX / 2) as usize {
        return Err(EdError::InvalidInput(format!("too many grains ({n})")));
    }
    if radii.len() != n || masses.len() != n || velocities.len() != n {
        return Err(EdError::InvalidInput(format!(
            "length mismatch: {n} positions, {} radii, {} masses, {} velocities",
            radii.len(),
            masses.len(),
            velocities.len()
        )));
    }
    let l = cell.lengths;
    if !(l.is_finite() && l.min_element() > 0.0) {
        return Err(EdError::InvalidInput(format!(
            "cell lengths {l} must be finite and > 0"
        )));
    }
    for i in 0..n {
        if !positions[i].is_finite() {
            return Err(EdError::InvalidInput(format!(
                "grain {i}: position {} is not finite",
                positions[i]
            )));
        }
        if !velocities[i].is_finite() {
            return Err(EdError::InvalidInput(format!(
                "grain {i}: velocity {} is not finite",
                velocities[i]
            )));
        }
        if !(radii[i].is_finite() && radii[i] > 0.0) {
            return Err(EdError::InvalidInput(format!(
                "grain {i}: radius {} must be finite and > 0",
                radii[i]
            )));
        }
        if !(masses[i].is_finite() && masses[i] > 0.0) {
            return Err(EdError::InvalidInput(format!(
                "grain {i}: mass {} must be finite and > 0",
                masses[i]
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn head_on_pair_time_and_grazing() {
        // Two unit-diameter spheres 3 apart approaching at relative speed 1: touch at t = 2.
        let t = pair_time(
            DVec3::new(3.0, 0.0, 0.0),
            DVec3::new(-1.0, 0.0, 0.0),
            1.0,
            0.0,
        );
        assert!((t - 2.0).abs() < 1e-15);
        // Grazing: impact parameter σ(1 − ε). Whatever the time, the pair must be in contact
        // then (distance = σ to round-off).
        let eps = 1e-12;
        let d = DVec3::new(10.0, 1.0 - eps, 0.0);
        let v = DVec3::new(-1.0, 0.0, 0.0);
        let t = pair_time(d, v, 1.0, 0.0);
        assert!(((d + v * t).length() - 1.0).abs() < 1e-13, "{t}");
        // Nearly touching, approaching: gap h = 2^-40; the root t = h must be accurate (the
        // textbook root (−b − √(b² − a f0))/a loses ~1e-4 of it to cancellation).
        let h = (2.0f64).powi(-40);
        let t = pair_time(DVec3::new(1.0 + h, 0.0, 0.0), v, 1.0, 0.0);
        assert!((t / h - 1.0).abs() < 1e-10, "{}", t / h - 1.0);
        // Miss.
        assert!(
            pair_time(
                DVec3::new(10.0, 1.0 + 1e-12, 0.0),
                DVec3::new(-1.0, 0.0, 0.0),
                1.0,
                0.0
            )
            .is_infinite()
        );
        // Overlapping: approaching collides now, receding never.
        assert_eq!(
            pair_time(
                DVec3::new(0.99, 0.0, 0.0),
                DVec3::new(-1.0, 0.0, 0.0),
                1.0,
                0.0
            ),
            0.0
        );
        assert!(
            pair_time(
                DVec3::new(0.99, 0.0, 0.0),
                DVec3::new(1.0, 0.0, 0.0),
                1.0,
                0.0
            )
            .is_infinite()
        );
        // Growth: a pair at rest at distance 2 with σ = 1 growing at 0.5 touches at t = 2.
        let t = pair_time(DVec3::new(2.0, 0.0, 0.0), DVec3::ZERO, 1.0, 0.5);
        assert!((t - 2.0).abs() < 1e-15);
    }

    /// The build of the event loop that `run` dispatches to (`pulp`: x86-64-v3 with AVX2 on
    /// this project's CPUs) and the generic one give bit-identical trajectories, with and
    /// without growth (on a CPU without AVX2 both are the generic loop).
    #[test]
    fn avx2_and_generic_event_loops_agree_bit_for_bit() {
        let n = 300;
        let radii: Vec<f64> = (0..n).map(|i| 0.5 + 0.1 * (i % 3) as f64).collect();
        let masses: Vec<f64> = radii.iter().map(|r| r * r * r).collect();
        let gas = crate::grow_gas(&radii, &masses, 0.4, &mut granpack_core::Rng::new(4)).unwrap();
        for (scale, rate) in [(1.0, 0.0), (0.97, 1e-3)] {
            let make = || {
                Collider::with_growth(
                    &gas.cell,
                    &gas.positions,
                    &radii,
                    &masses,
                    &gas.velocities,
                    &ColliderParams::default(),
                    scale,
                    rate,
                )
                .unwrap()
            };
            let (mut a, mut b) = (make(), make());
            let target = 20 * n as u64;
            a.run(target, 25.0, u64::MAX);
            b.run_impl(target, 25.0, u64::MAX);
            assert_eq!(a.collisions(), b.collisions());
            assert!(a.collisions() > 0);
            assert_eq!(a.time().to_bits(), b.time().to_bits());
            assert_eq!(a.virial().to_bits(), b.virial().to_bits());
            let bits = |c: &Collider| -> Vec<u64> {
                c.positions()
                    .iter()
                    .chain(&c.velocities())
                    .flat_map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()])
                    .collect()
            };
            assert_eq!(bits(&a), bits(&b));
        }
    }

    #[test]
    fn positions_outside_the_cell_are_wrapped_in() {
        let cell = Cell::cubic(10.0);
        let pos = [
            DVec3::new(-0.25, 10.0, 33.25),
            DVec3::new(5.0, -15.5, -1e-18),
        ];
        let c = Collider::new(
            &cell,
            &pos,
            &[0.5, 0.5],
            &[1.0, 1.0],
            &[DVec3::ZERO, DVec3::ZERO],
            &ColliderParams::default(),
        )
        .unwrap();
        let got = c.positions();
        let want = [DVec3::new(9.75, 0.0, 3.25), DVec3::new(5.0, 4.5, 0.0)];
        for (g, w) in got.iter().zip(want) {
            assert!((*g - w).abs().max_element() < 1e-12, "{g} vs {w}");
            assert!(g.min_element() >= 0.0 && g.max_element() < 10.0);
        }
    }
}
