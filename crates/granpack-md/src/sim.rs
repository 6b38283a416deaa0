//! The simulation: state, step, cell control, forces, equilibrium runs.

use crate::equilibrium::{Residuals, StopReason};
use crate::{MdError, MdParams};
use glam::{DMat3, DVec3, IVec3};
use granpack_contact::{
    ContactHistory, ContactParams, F64x4, F64x8, Lanes, LawInput, PairConstants, V3,
    hertz_stiffness, law,
};
#[cfg(test)]
use granpack_contact::{PairState, evaluate_with};
use granpack_core::{Cell, Grains, ParamError};
use granpack_neighbors::NeighborList;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Steps between two re-evaluations of the time step (fixed cadence, for bit-exact restarts).
pub const DT_INTERVAL: u64 = 100;

/// Largest deflection `h/(R_i + R_j)` before a run is stopped as unstable (dimensionless).
pub const MAX_OVERLAP: f64 = 0.05;

/// Stability limit of the time step: a run stops as unstable when
/// `Δt √(K_N,max/m_min) > TIME_STEP_LIMIT / (1 + ζ)` for the stiffest current contact
/// (dimensionless; ζ the normal damping ratio). Set from the stability map
/// (`docs/stability/STABILITY.md`): without damping the energy is conserved to 10⁻³ up to
/// c_Δt = 0.5 and silently wrong (errors of 70–90 %, no blow-up) at 0.6–0.8; with ζ = 0.98 it
/// is good up to 0.2, rises by 3 % at 0.3 and blows up from 0.4. The default c_Δt = 0.1 is far
/// inside; the guard catches a large `time_step_factor` or `fixed_time_step`.
pub const TIME_STEP_LIMIT: f64 = 0.5;

/// Pairs per block of the stress sum: the contact stress is summed block by block, then over
/// blocks in order, on one thread or many, so that it is bit-identical for any thread count.
const STRESS_BLOCK: usize = 512;

/// What the cell is asked to do, axis by axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StressTarget {
    /// Target normal stresses σ_target,αα (Pa, compression positive) on controlled axes.
    pub stress: DVec3,
    /// Which axes are stress-controlled; the others deform at `strain_rate`.
    pub controlled: [bool; 3],
    /// Imposed strain rates (1/s, compression positive) on axes that are not controlled.
    pub strain_rate: DVec3,
    /// Pressure scale P (Pa) for the reduced tolerances, the inertia cap and the time step.
    pub pressure_scale: f64,
}

impl StressTarget {
    /// Isotropic stress control `σ_target = P·1`.
    pub fn isotropic(pressure: f64) -> Self {
        Self {
            stress: DVec3::splat(pressure),
            controlled: [true; 3],
            strain_rate: DVec3::ZERO,
            pressure_scale: pressure,
        }
    }

    /// Per-axis stress targets (triaxial states); the pressure scale is their mean.
    pub fn per_axis(stress: DVec3) -> Self {
        Self {
            stress,
            controlled: [true; 3],
            strain_rate: DVec3::ZERO,
            pressure_scale: (stress.x + stress.y + stress.z) / 3.0,
        }
    }

    /// A fixed cell (no axis controlled, zero strain rate); `pressure_scale` (Pa) still sets
    /// the reduced units and the time step.
    pub fn fixed_cell(pressure_scale: f64) -> Self {
        Self {
            stress: DVec3::ZERO,
            controlled: [false; 3],
            strain_rate: DVec3::ZERO,
            pressure_scale,
        }
    }

    fn validate(&self) -> Result<(), ParamError> {
        granpack_core::check_positive("pressure", self.pressure_scale)?;
        for a in 0..3 {
            if self.controlled[a] {
                granpack_core::check_positive("stress target", self.stress[a])?;
            } else if !self.strain_rate[a].is_finite() {
                return Err(ParamError::new(
                    "strain_rate",
                    self.strain_rate[a],
                    "finite",
                ));
            }
        }
        Ok(())
    }
}

/// Per-contact results of the last force evaluation (one slot per neighbour pair) that cannot
/// be recomputed from the positions and the history: everything else (branch, deflection,
/// stiffnesses, elastic force) is recomputed on demand with the same arithmetic, bit for bit.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
struct PairOut {
    /// Total normal force F_N (N), elastic + viscous, at the last evaluation.
    normal_force: f64,
    /// Contact closed (h > 0) at the last evaluation.
    active: bool,
    /// Coulomb cap reached at the last evaluation.
    sliding: bool,
}

/// What one closed contact contributes at one step (scratch of the parallel path).
#[derive(Debug, Clone, Copy, Default)]
struct PairForce {
    force: DVec3,
    torque_i: DVec3,
    torque_j: DVec3,
}

impl PairForce {
    /// The slot of an open pair: −0, the one value whose addition changes no bit of any sum
    /// (x + (−0) = x, also for x = −0), so the gather adds it without looking.
    const OPEN: PairForce = PairForce {
        force: DVec3::splat(-0.0),
        torque_i: DVec3::splat(-0.0),
        torque_j: DVec3::splat(-0.0),
    };
}

/// Partial sums of one block of pairs.
#[derive(Debug, Clone, Copy)]
struct BlockSum {
    /// Σ f ⊗ r over the block (N m).
    sigma: DMat3,
    /// max(h − MAX_OVERLAP (R_i + R_j)) over the block's contacts (m).
    overlap_excess: f64,
}

impl Default for BlockSum {
    fn default() -> Self {
        Self {
            sigma: DMat3::ZERO,
            overlap_excess: f64::NEG_INFINITY,
        }
    }
}

impl BlockSum {
    #[inline]
    fn merge(&mut self, other: &BlockSum) {
        self.sigma += other.sigma;
        self.overlap_excess = self.overlap_excess.max(other.overlap_excess);
    }
}

/// Number of partial stress sums per block ([`StressLanes`]): the widest lane count.
const STRESS_LANES: usize = MAX_LANES;

/// The contact stress of one block as [`STRESS_LANES`] interleaved partial sums: the block's
/// candidates (pairs within reach, in ascending pair order) are numbered c = 0, 1, 2, … as
/// they enter the lanes, and contact c adds f ⊗ r to sum c mod 8 (an open candidate adds −0,
/// which changes no sum); the sums are then added in order, `((s₀ + s₁) + …) + s₇`. The 8-lane
/// build keeps the eight sums in the lanes of one vector; the 4-lane build in two, used by
/// alternate batches. The numbering depends only on the block's pairs, so the result is the
/// same in every build and on any thread count, and the products and sums run a whole batch
/// of contacts at a time.
#[derive(Debug, Clone, Copy)]
struct StressLanes<T> {
    /// Partial sums of f_a r_b, entry `3 b + a` (the column-major order of `DMat3`), in
    /// `STRESS_LANES / T::N` copies.
    sigma: [[T; 9]; 2],
    /// Partial maxima of h − MAX_OVERLAP (R_i + R_j).
    excess: [T; 2],
    /// Batches added so far.
    batches: usize,
}

impl<T: Lanes> Default for StressLanes<T> {
    fn default() -> Self {
        Self {
            sigma: [[T::splat(0.0); 9]; 2],
            excess: [T::splat(f64::NEG_INFINITY); 2],
            batches: 0,
        }
    }
}

impl<T: Lanes> StressLanes<T> {
    /// Add one batch: lane l of `product` (and of `excess`) to partial sum (batch · N + l) mod 8.
    #[inline(always)]
    fn add(&mut self, product: [T; 9], excess: T) {
        let copy = self.batches % (STRESS_LANES / T::N);
        self.batches += 1;
        let sums = &mut self.sigma[copy];
        for k in 0..9 {
            sums[k] = sums[k] + product[k];
        }
        self.excess[copy] = self.excess[copy].max(excess);
    }

    /// The block's sums.
    #[inline(always)]
    fn total(&self) -> BlockSum {
        let copies = STRESS_LANES / T::N;
        let lane = |c: usize| (c / T::N, c % T::N);
        let s = |k: usize| {
            let (c0, l0) = lane(0);
            let mut v = self.sigma[c0][k].get(l0);
            for c in 1..STRESS_LANES {
                let (ci, li) = lane(c);
                v += self.sigma[ci][k].get(li);
            }
            v
        };
        let mut e = f64::NEG_INFINITY;
        for c in 0..copies * T::N {
            let (ci, li) = lane(c);
            e = e.max(self.excess[ci].get(li));
        }
        BlockSum {
            sigma: DMat3::from_cols_array(&std::array::from_fn(s)),
            overlap_excess: e,
        }
    }
}

/// Read-only inputs of the force loop.
struct ForceInputs<'a> {
    cell: Cell,
    positions: &'a [DVec3],
    velocities: &'a [DVec3],
    spins: &'a [DVec3],
    radii: &'a [f64],
    params: ContactParams,
    rate: DVec3,
    rot: bool,
    dt: f64,
}

/// One closed contact at this step.
struct Contribution {
    force: DVec3,
    torque_i: DVec3,
    torque_j: DVec3,
}

impl<'a> ForceInputs<'a> {
    /// The inputs of one force evaluation over `dt` (s) for grains `g` in `cell`, deforming at
    /// `rate` (1/s), with the contact law `params`.
    fn new(g: &'a Grains, cell: Cell, rate: DVec3, params: ContactParams, dt: f64) -> Self {
        Self {
            cell,
            positions: &g.positions,
            velocities: &g.velocities,
            spins: &g.spins,
            radii: &g.radii,
            params,
            rate,
            rot: params.tangential_active(),
            dt,
        }
    }

    /// Evaluate pair `pair` (constants `k`) with the scalar law, updating its history and output
    /// slot: the reference that the lane kernel [`process_block`] is tested against. `None`:
    /// out of reach (not a candidate of the lanes); `Some(None)`: a candidate the law finds
    /// open; `Some(Some(contact))`: closed, with its branch, deflection and R_i + R_j.
    #[cfg(test)]
    fn pair(
        &self,
        pair: [u32; 2],
        k: &PairConstants,
        hist: &mut ContactHistory,
        out: &mut PairOut,
    ) -> Option<Option<(Contribution, DVec3, f64, f64)>> {
        let (i, j) = (pair[0] as usize, pair[1] as usize);
        let branch = self
            .cell
            .branch_wrapped(self.positions[j] - self.positions[i]);
        let (ri, rj) = (self.radii[i], self.radii[j]);
        let reach = ri + rj;
        if branch.length_squared() >= reach * reach {
            // An inactive pair's history is already the default (the invariant of this loop).
            if out.active {
                *hist = ContactHistory::default();
                *out = PairOut::default();
            }
            return None;
        }
        let ps = PairState {
            branch,
            radius_i: ri,
            radius_j: rj,
            effective_mass: 0.0, // in the pair constants
            relative_velocity: self.velocities[j] - self.velocities[i] - self.rate * branch,
            spin_i: if self.rot { self.spins[i] } else { DVec3::ZERO },
            spin_j: if self.rot { self.spins[j] } else { DVec3::ZERO },
        };
        match evaluate_with(&self.params, k, &ps, self.dt, hist) {
            Some(c) => {
                *out = PairOut {
                    normal_force: c.normal_force,
                    active: true,
                    sliding: c.sliding,
                };
                Some(Some((
                    Contribution {
                        force: c.force,
                        torque_i: c.torque_i,
                        torque_j: c.torque_j,
                    },
                    branch,
                    c.deflection,
                    reach,
                )))
            }
            None => {
                *out = PairOut::default();
                Some(None)
            }
        }
    }
}

/// One contact of the current state, as measurements and the moduli need it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactView {
    /// First grain.
    pub i: usize,
    /// Second grain.
    pub j: usize,
    /// Image shift: `branch = r_j − r_i − shift ⊙ L`.
    pub shift: IVec3,
    /// Branch vector r_ij (m).
    pub branch: DVec3,
    /// Unit normal from i to j.
    pub normal: DVec3,
    /// Deflection h (m).
    pub deflection: f64,
    /// Total normal force F_N (N), elastic + viscous, ≥ 0.
    pub normal_force: f64,
    /// Elastic (Hertz) normal force (N).
    pub elastic_normal_force: f64,
    /// Elastic tangential force exerted by i on j (N).
    pub tangential_force: DVec3,
    /// Normal stiffness K_N (N/m).
    pub normal_stiffness: f64,
    /// Tangential stiffness K_T (N/m).
    pub tangential_stiffness: f64,
    /// Coulomb cap reached at the last step.
    pub sliding: bool,
}

/// Where [`process_block`] sends each closed contact.
trait Sink {
    /// Contact `local` (index in the block) between grains `pair` contributes `c`.
    fn put(&mut self, local: usize, pair: [u32; 2], c: &Contribution);
    /// Pair `local`, closed at the last evaluation, is open now.
    fn opened(&mut self, local: usize);
}

/// Serial path: add each contribution to both grains at once.
struct Scatter<'a> {
    forces: &'a mut [DVec3],
    torques: &'a mut [DVec3],
    rot: bool,
}

impl Sink for Scatter<'_> {
    #[inline(always)]
    fn put(&mut self, _local: usize, p: [u32; 2], c: &Contribution) {
        let (i, j) = (p[0] as usize, p[1] as usize);
        self.forces[i] -= c.force;
        self.forces[j] += c.force;
        if self.rot {
            // Cut to the forces' length: the bounds checks above cover these indices too.
            let torques = &mut self.torques[..self.forces.len()];
            torques[i] += c.torque_i;
            torques[j] += c.torque_j;
        }
    }
    #[inline(always)]
    fn opened(&mut self, _local: usize) {}
}

/// Parallel path: store each contribution in its pair's slot, for the per-grain gather.
struct Slots<'a> {
    slots: &'a mut [PairForce],
}

impl Sink for Slots<'_> {
    #[inline(always)]
    fn put(&mut self, local: usize, _p: [u32; 2], c: &Contribution) {
        self.slots[local] = PairForce {
            force: c.force,
            torque_i: c.torque_i,
            torque_j: c.torque_j,
        };
    }
    #[inline(always)]
    fn opened(&mut self, local: usize) {
        self.slots[local] = PairForce::OPEN;
    }
}

/// One block of at most [`STRESS_BLOCK`] pairs: find the closed ones (pairs out of reach only
/// reset their history), evaluate them `T::N` at a time with the lane law, send each to
/// `sink` in ascending pair order and return the block's partial sums. The lanes do the
/// scalar law's operations bit for bit (`granpack_contact::lanes`), so the result does not
/// depend on how the contacts are grouped or on the instruction set.
#[inline(always)]
fn process_block<T: Lanes, S: Sink>(
    inputs: &ForceInputs,
    pairs: &[[u32; 2]],
    constants: &[PairConstants],
    histories: &mut [ContactHistory],
    outputs: &mut [PairOut],
    sink: &mut S,
) -> BlockSum {
    let mut part = StressLanes::<T>::default();
    // Every per-grain (per-pair) slice cut to one length, so that one bounds check per index
    // covers them all (the compiler merges the identical comparisons).
    let n = inputs.positions.len();
    let (positions, radii) = (inputs.positions, &inputs.radii[..n]);
    let (velocities, spins) = (&inputs.velocities[..n], &inputs.spins[..n]);
    let np = pairs.len();
    let (constants, histories, outputs) =
        (&constants[..np], &mut histories[..np], &mut outputs[..np]);
    // Lanes are filled with closed candidates as they are found and evaluated T::N at a time;
    // lanes past `count` in the last batch hold stale data that is never read back.
    let mut x = LawInput::<T>::default();
    let mut lane_pair = [0usize; MAX_LANES];
    let mut count = 0;
    for (k, p) in pairs.iter().enumerate() {
        let (i, j) = (p[0] as usize, p[1] as usize);
        let b = inputs.cell.branch_wrapped(positions[j] - positions[i]);
        let (ri, rj) = (radii[i], radii[j]);
        let reach = ri + rj;
        if b.length_squared() >= reach * reach {
            // An inactive pair's history is already the default (the invariant of this loop).
            if outputs[k].active {
                histories[k] = ContactHistory::default();
                outputs[k] = PairOut::default();
                sink.opened(k);
            }
            continue;
        }
        let l = count;
        let rv = velocities[j] - velocities[i] - inputs.rate * b;
        put(&mut x.branch, l, b);
        put(&mut x.relative_velocity, l, rv);
        if inputs.rot {
            put(&mut x.spin_i, l, spins[i]);
            put(&mut x.spin_j, l, spins[j]);
        }
        let hist = &histories[k];
        put(&mut x.tangential_force, l, hist.tangential_force);
        x.deflection.set(l, hist.deflection);
        x.radius_i.set(l, ri);
        x.radius_j.set(l, rj);
        x.stiffness_coefficient
            .set(l, constants[k].stiffness_coefficient);
        x.damping_coefficient
            .set(l, constants[k].damping_coefficient);
        lane_pair[l] = k;
        count += 1;
        if count == T::N {
            flush(
                inputs, &x, &lane_pair, count, pairs, histories, outputs, sink, &mut part,
            );
            count = 0;
        }
    }
    if count > 0 {
        flush(
            inputs, &x, &lane_pair, count, pairs, histories, outputs, sink, &mut part,
        );
    }
    part.total()
}

/// The widest lane type (lanes of [`F64x8`]).
const MAX_LANES: usize = F64x8::N;

/// Evaluate the first `count` lanes of `x` (pairs `lane_pair`) and hand them on in order.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn flush<T: Lanes, S: Sink>(
    inputs: &ForceInputs,
    x: &LawInput<T>,
    lane_pair: &[usize; MAX_LANES],
    count: usize,
    pairs: &[[u32; 2]],
    histories: &mut [ContactHistory],
    outputs: &mut [PairOut],
    sink: &mut S,
    part: &mut StressLanes<T>,
) {
    let o = law(&inputs.params, inputs.dt, x);
    // Lanes past `count` hold stale data: they and the open lanes add −0 (and −∞ to the
    // maximum), which changes no partial sum.
    let mut index = T::default();
    for l in 0..T::N {
        index.set(l, l as f64);
    }
    let take = T::and(o.closed, T::lt(index, T::splat(count as f64)));
    let (f, b) = (&o.force, &x.branch);
    let product = [
        f.x * b.x,
        f.y * b.x,
        f.z * b.x,
        f.x * b.y,
        f.y * b.y,
        f.z * b.y,
        f.x * b.z,
        f.y * b.z,
        f.z * b.z,
    ]
    .map(|p| T::select(take, p, T::splat(-0.0)));
    let excess = o.deflection - T::splat(MAX_OVERLAP) * (x.radius_i + x.radius_j);
    part.add(
        product,
        T::select(take, excess, T::splat(f64::NEG_INFINITY)),
    );
    for l in 0..count {
        let k = lane_pair[l];
        if !T::lane(&o.closed, l) {
            histories[k] = ContactHistory::default();
            outputs[k] = PairOut::default();
            sink.opened(k);
            continue;
        }
        let h = o.deflection.get(l);
        histories[k] = ContactHistory {
            tangential_force: get(&o.tangential_force, l),
            deflection: h,
        };
        outputs[k] = PairOut {
            normal_force: o.normal_force.get(l),
            active: true,
            sliding: T::lane(&o.sliding, l),
        };
        let c = Contribution {
            force: get(&o.force, l),
            torque_i: get(&o.torque_i, l),
            torque_j: get(&o.torque_j, l),
        };
        sink.put(k, pairs[k], &c);
    }
}

#[inline(always)]
fn put<T: Lanes>(v: &mut V3<T>, lane: usize, a: DVec3) {
    v.x.set(lane, a.x);
    v.y.set(lane, a.y);
    v.z.set(lane, a.z);
}

#[inline(always)]
fn get<T: Lanes>(v: &V3<T>, lane: usize) -> DVec3 {
    DVec3::new(v.x.get(lane), v.y.get(lane), v.z.get(lane))
}

/// The instruction set the force loop is built for (chosen at run time; every choice gives the
/// same bits, because the lanes do the scalar law's IEEE operations). Ordered by width: a CPU
/// that runs one runs those before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Isa {
    /// Four lanes, for whatever the target compiles to.
    Portable,
    /// Four lanes in one AVX2 register.
    Avx2,
    /// Eight lanes in one AVX-512 register.
    Avx512,
}

impl Isa {
    /// The widest build this CPU runs.
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("avx2")
            {
                return Isa::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }

    /// Every build this CPU runs (for the tests).
    #[cfg(test)]
    fn available() -> Vec<Self> {
        let best = Self::detect();
        [Isa::Portable, Isa::Avx2, Isa::Avx512]
            .into_iter()
            .filter(|&i| i <= best)
            .collect()
    }
}

/// The instruction set the force loop runs on this CPU: `"avx512"` (eight lanes), `"avx2"`
/// (four lanes) or `"portable"` (four lanes, whatever the target compiles them to). Every
/// build gives the same bits.
pub fn force_loop_isa() -> &'static str {
    match Isa::detect() {
        Isa::Avx512 => "avx512",
        Isa::Avx2 => "avx2",
        Isa::Portable => "portable",
    }
}

/// [`process_block`] compiled for AVX2, where four lanes fill one register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn process_block_avx2<S: Sink>(
    inputs: &ForceInputs,
    pairs: &[[u32; 2]],
    constants: &[PairConstants],
    histories: &mut [ContactHistory],
    outputs: &mut [PairOut],
    sink: &mut S,
) -> BlockSum {
    process_block::<F64x4, S>(inputs, pairs, constants, histories, outputs, sink)
}

/// [`process_block`] compiled for AVX-512, where eight lanes fill one register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx2")]
fn process_block_avx512<S: Sink>(
    inputs: &ForceInputs,
    pairs: &[[u32; 2]],
    constants: &[PairConstants],
    histories: &mut [ContactHistory],
    outputs: &mut [PairOut],
    sink: &mut S,
) -> BlockSum {
    process_block::<F64x8, S>(inputs, pairs, constants, histories, outputs, sink)
}

/// [`process_block`] in the build for `isa` (which [`Isa::detect`] found on this CPU).
#[allow(unsafe_code)]
#[inline(always)]
fn run_block<S: Sink>(
    isa: Isa,
    inputs: &ForceInputs,
    pairs: &[[u32; 2]],
    constants: &[PairConstants],
    histories: &mut [ContactHistory],
    outputs: &mut [PairOut],
    sink: &mut S,
) -> BlockSum {
    #[cfg(target_arch = "x86_64")]
    match isa {
        // SAFETY: `isa` is `Avx512` only when `Isa::detect` found AVX-512F, AVX-512DQ and AVX2
        // on this CPU, and `Avx2` only when it found AVX2: the one requirement of these
        // `#[target_feature]` functions.
        Isa::Avx512 => {
            return unsafe {
                process_block_avx512(inputs, pairs, constants, histories, outputs, sink)
            };
        }
        Isa::Avx2 => {
            return unsafe {
                process_block_avx2(inputs, pairs, constants, histories, outputs, sink)
            };
        }
        Isa::Portable => {}
    }
    let _ = isa;
    process_block::<F64x4, S>(inputs, pairs, constants, histories, outputs, sink)
}

/// Everything needed to continue a run bit-exactly (what a checkpoint stores).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulationState {
    /// Run parameters.
    pub params: MdParams,
    /// Cell.
    pub cell: Cell,
    /// Grains.
    pub grains: Grains,
    /// Cell control target.
    pub target: StressTarget,
    /// Cell strain rate ε̇ (1/s, compression positive).
    pub strain_rate: DVec3,
    /// Cell strain acceleration ε̈ from the last force evaluation (1/s²).
    pub strain_accel: DVec3,
    /// Simulated time (s).
    pub time: f64,
    /// Steps done.
    pub steps: u64,
    /// Current time step (s).
    pub dt: f64,
    /// Neighbour pairs (i < j, sorted).
    pairs: Vec<[u32; 2]>,
    /// Tangential histories, one per pair.
    histories: Vec<ContactHistory>,
    /// Last per-pair outputs.
    outputs: Vec<PairOut>,
    /// Net contact force per grain (N).
    forces: Vec<DVec3>,
    /// Net contact torque per grain (N m).
    torques: Vec<DVec3>,
    /// Measured stress tensor (Pa).
    stress: DMat3,
    /// Positions and cell at the last neighbour build.
    reference_positions: Vec<DVec3>,
    reference_cell: Cell,
    /// max over contacts of h − MAX_OVERLAP (R_i + R_j) at the last evaluation (m).
    overlap_excess: f64,
    /// Kinetic energy threshold for the runaway detector (J).
    runaway_energy: f64,
    /// Δt √(K_N,max/m_min) with the stiffest contact at the last Δt evaluation.
    time_step_ratio: f64,
}

/// A periodic stress-controlled MD simulation.
#[derive(Debug, Clone)]
pub struct Simulation {
    s: SimulationState,
    contact: ContactParams,
    nlist: NeighborList,
    /// Per-pair constants of the law (from radii, masses, E*), one per pair.
    constants: Vec<PairConstants>,
    /// Scratch of the parallel force path: one slot per pair, [`PairForce::OPEN`] for every
    /// pair open at the last evaluation when `slots_hold_open` (a serial evaluation does not
    /// keep the slots, and clears the flag).
    pair_forces: Vec<PairForce>,
    slots_hold_open: bool,
    block_sums: Vec<BlockSum>,
    /// The instruction set of the force loop's build (same bits for each).
    isa: Isa,
    /// 1/m_i (1/kg) and 1/I_i (1/(kg m²)) per grain.
    inv_mass: Vec<f64>,
    inv_inertia: Vec<f64>,
    /// Spare buffers for the history merge at a rebuild.
    spare_histories: Vec<ContactHistory>,
    spare_outputs: Vec<PairOut>,
    mean_diameter: f64,
    mean_mass: f64,
    min_mass: f64,
    total_mass: f64,
}

impl Simulation {
    /// Start a simulation; validates parameters and state, builds the neighbour list and
    /// evaluates the initial forces (without advancing tangential histories).
    pub fn new(
        cell: Cell,
        mut grains: Grains,
        params: MdParams,
        target: StressTarget,
    ) -> Result<Self, MdError> {
        params.validate()?;
        target.validate()?;
        grains.check_consistent().map_err(MdError::InvalidState)?;
        if grains.len() < 2 {
            return Err(ParamError::new("grains", grains.len(), ">= 2").into());
        }
        if !(cell.lengths.is_finite() && cell.lengths.min_element() > 0.0) {
            return Err(ParamError::new("cell.lengths", cell.lengths, "finite and > 0").into());
        }
        for p in grains.positions.iter_mut() {
            *p = cell.wrap(*p);
        }
        let n = grains.len();
        let state = SimulationState {
            params,
            cell,
            grains,
            target,
            strain_rate: DVec3::ZERO,
            strain_accel: DVec3::ZERO,
            time: 0.0,
            steps: 0,
            dt: 0.0,
            pairs: Vec::new(),
            histories: Vec::new(),
            outputs: Vec::new(),
            forces: vec![DVec3::ZERO; n],
            torques: vec![DVec3::ZERO; n],
            stress: DMat3::ZERO,
            reference_positions: Vec::new(),
            reference_cell: cell,
            overlap_excess: f64::NEG_INFINITY,
            runaway_energy: 0.0,
            time_step_ratio: 0.0,
        };
        let mut sim = Self::from_parts(state)?;
        sim.rebuild_neighbors();
        sim.compute_forces(0.0, None);
        sim.s.strain_accel = sim.cell_acceleration();
        sim.update_time_step();
        sim.reset_runaway();
        Ok(sim)
    }

    fn from_parts(s: SimulationState) -> Result<Self, MdError> {
        let g = &s.grains;
        let max_r = g.radii.iter().cloned().fold(0.0, f64::max);
        let mean_diameter = g.mean_diameter();
        let skin = s.params.skin_fraction * mean_diameter;
        let need = 2.0 * (2.0 * max_r + skin);
        if s.cell.lengths.min_element() <= need {
            return Err(MdError::CellTooSmall(format!(
                "edge {:.3e} m must exceed twice the largest cutoff, {:.3e} m",
                s.cell.lengths.min_element(),
                need
            )));
        }
        let contact = s.params.contact_params();
        Ok(Self {
            // The parallel gather reads the list's per-grain incidence (`NeighborList::incidence`).
            nlist: {
                let mut list = NeighborList::new(skin);
                list.set_track_incidence(true);
                list
            },
            constants: Vec::new(),
            pair_forces: Vec::new(),
            slots_hold_open: false,
            block_sums: Vec::new(),
            spare_histories: Vec::new(),
            spare_outputs: Vec::new(),
            isa: Isa::detect(),
            inv_mass: g.masses.iter().map(|m| 1.0 / m).collect(),
            inv_inertia: g.inertia.iter().map(|m| 1.0 / m).collect(),
            mean_diameter,
            mean_mass: g.mean_mass(),
            min_mass: g.masses.iter().cloned().fold(f64::INFINITY, f64::min),
            total_mass: g.masses.iter().sum(),
            contact,
            s,
        })
    }

    /// Restore from a saved state; the neighbour list is rebuilt from the positions of its
    /// last build, so the run continues bit-exactly.
    pub fn from_state(state: SimulationState) -> Result<Self, MdError> {
        state.params.validate()?;
        state.target.validate()?;
        state
            .grains
            .check_consistent()
            .map_err(MdError::InvalidState)?;
        let n = state.grains.len();
        let np = state.pairs.len();
        if state.forces.len() != n
            || state.torques.len() != n
            || state.reference_positions.len() != n
            || state.histories.len() != np
            || state.outputs.len() != np
        {
            return Err(MdError::InvalidState(
                "saved arrays have inconsistent lengths".into(),
            ));
        }
        let mut sim = Self::from_parts(state)?;
        sim.nlist.build(
            &sim.s.reference_cell,
            &sim.s.reference_positions,
            &sim.s.grains.radii,
        );
        if sim.nlist.pairs() != sim.s.pairs.as_slice() {
            return Err(MdError::InvalidState(
                "saved neighbour list does not match its reference positions".into(),
            ));
        }
        sim.refresh_pair_data();
        Ok(sim)
    }

    /// Renumber the grains: grain `order[k]` becomes grain k (`order` must be a permutation of
    /// `0..N`; the error names what is wrong). The physical state is unchanged: every array that
    /// is indexed by grain moves with it, and each contact keeps its tangential history (with its
    /// sign flipped when the pair's orientation i < j flips). The neighbour list is rebuilt, so
    /// later steps add the same forces in another order and differ from the un-renumbered run at
    /// round-off level.
    ///
    /// With [`Grains::spatial_order`] this puts grains that touch at nearby indices, which makes
    /// the force loop's memory access local: see [`Simulation::sort_spatially`].
    pub fn renumber(&mut self, order: &[usize]) -> Result<(), MdError> {
        let n = self.s.grains.len();
        self.s
            .grains
            .permute(order)
            .map_err(|e| MdError::InvalidState(format!("renumber: {e}")))?;
        // `order` was checked by `Grains::permute`.
        for v in [
            &mut self.s.forces,
            &mut self.s.torques,
            &mut self.s.reference_positions,
        ] {
            granpack_core::permute(v, order);
        }
        granpack_core::permute(&mut self.inv_mass, order);
        granpack_core::permute(&mut self.inv_inertia, order);
        let mut new_index = vec![0u32; n];
        for (k, &i) in order.iter().enumerate() {
            new_index[i] = k as u32;
        }
        let mut remapped: Vec<([u32; 2], ContactHistory, PairOut)> = self
            .s
            .pairs
            .iter()
            .zip(&self.s.histories)
            .zip(&self.s.outputs)
            .map(|((p, h), o)| {
                let (a, b) = (new_index[p[0] as usize], new_index[p[1] as usize]);
                if a < b {
                    ([a, b], *h, *o)
                } else {
                    // F_T is the force exerted by the first grain on the second.
                    let flipped = ContactHistory {
                        tangential_force: -h.tangential_force,
                        deflection: h.deflection,
                    };
                    ([b, a], flipped, *o)
                }
            })
            .collect();
        remapped.sort_unstable_by_key(|r| r.0);
        self.s.pairs = remapped.iter().map(|r| r.0).collect();
        self.s.histories = remapped.iter().map(|r| r.1).collect();
        self.s.outputs = remapped.iter().map(|r| r.2).collect();
        self.rebuild_neighbors();
        Ok(())
    }

    /// Renumber the grains in [`Grains::spatial_order`] over bins of one mean diameter (see
    /// [`Simulation::renumber`]) and return the order used: grain k is the former grain
    /// `order[k]`. At N = 4000 to 32000 this makes the MD step faster (`cargo xtask
    /// bench-peers`); LAMMPS sorts its atoms the same way by default.
    pub fn sort_spatially(&mut self) -> Vec<usize> {
        let order = self
            .s
            .grains
            .spatial_order(&self.s.cell, self.mean_diameter);
        self.renumber(&order)
            .expect("spatial_order returns a permutation");
        order
    }

    /// The full state (for checkpoints).
    pub fn state(&self) -> &SimulationState {
        &self.s
    }

    /// Cell.
    pub fn cell(&self) -> &Cell {
        &self.s.cell
    }

    /// Grains.
    pub fn grains(&self) -> &Grains {
        &self.s.grains
    }

    /// Parameters.
    pub fn params(&self) -> &MdParams {
        &self.s.params
    }

    /// Current cell target.
    pub fn target(&self) -> &StressTarget {
        &self.s.target
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.s.time
    }

    /// Steps done since the start.
    pub fn steps(&self) -> u64 {
        self.s.steps
    }

    /// Current time step (s).
    pub fn dt(&self) -> f64 {
        self.s.dt
    }

    /// Cell strain rate ε̇ (1/s, compression positive).
    pub fn strain_rate(&self) -> DVec3 {
        self.s.strain_rate
    }

    /// Measured stress tensor σ (Pa, compression positive): contact + kinetic parts.
    pub fn stress(&self) -> DMat3 {
        self.s.stress
    }

    /// Mean pressure tr σ / 3 (Pa).
    pub fn pressure(&self) -> f64 {
        (self.s.stress.x_axis.x + self.s.stress.y_axis.y + self.s.stress.z_axis.z) / 3.0
    }

    /// Packing fraction.
    pub fn packing_fraction(&self) -> f64 {
        self.s.grains.packing_fraction(&self.s.cell)
    }

    /// Mean grain diameter a (m).
    pub fn mean_diameter(&self) -> f64 {
        self.mean_diameter
    }

    /// Net contact forces per grain (N).
    pub fn forces(&self) -> &[DVec3] {
        &self.s.forces
    }

    /// Net contact torques per grain (N m).
    pub fn torques(&self) -> &[DVec3] {
        &self.s.torques
    }

    /// Number of neighbour-list rebuilds since this object was created.
    pub fn rebuild_count(&self) -> u64 {
        self.nlist.rebuild_count()
    }

    /// Largest deflection relative to the pair's radius sum, h/(R_i + R_j), at the last step
    /// (0 without contacts).
    pub fn max_overlap(&self) -> f64 {
        let r = &self.s.grains.radii;
        let mut worst: f64 = 0.0;
        for ((p, o), hist) in self
            .s
            .pairs
            .iter()
            .zip(&self.s.outputs)
            .zip(&self.s.histories)
        {
            if o.active {
                worst = worst.max(hist.deflection / (r[p[0] as usize] + r[p[1] as usize]));
            }
        }
        worst
    }

    /// Normal stiffness K_N (N/m) of pair `p` at deflection `h` (m): the expression of the law.
    #[inline]
    fn normal_stiffness(&self, p: usize, h: f64) -> f64 {
        self.constants[p].stiffness_coefficient * h.sqrt()
    }

    /// Change the cell target (e.g. a new pressure stage); the cell acceleration, the time step
    /// and the runaway detector are re-evaluated. When the target changes the strain rate of an
    /// axis it does not control, the forces are re-evaluated too (the affine velocity −ε̇·r
    /// enters the contacts' relative velocity, hence the viscous normal force and the
    /// tangential increment); see [`Simulation::set_params`].
    pub fn set_target(&mut self, target: StressTarget) -> Result<(), MdError> {
        target.validate()?;
        self.s.target = target;
        let before = self.s.strain_rate;
        for a in 0..3 {
            if !target.controlled[a] {
                self.s.strain_rate[a] = target.strain_rate[a];
            }
        }
        if self.s.strain_rate != before {
            self.reevaluate_forces();
        } else {
            self.s.strain_accel = self.cell_acceleration();
        }
        self.update_time_step();
        self.reset_runaway();
        Ok(())
    }

    /// Change the friction coefficient μ (e.g. 0 during assembly A, then 0.3); the forces are
    /// re-evaluated under the new law (see [`Simulation::set_params`]).
    pub fn set_friction(&mut self, friction: f64) -> Result<(), MdError> {
        granpack_core::check_range("friction", friction, 0.0, 1e3)?;
        self.s.params.material.friction = friction;
        self.adopt_contact_law();
        Ok(())
    }

    /// Change the normal damping ratio ζ; the forces are re-evaluated under the new law (see
    /// [`Simulation::set_params`]).
    pub fn set_damping_ratio(&mut self, zeta: f64) -> Result<(), MdError> {
        granpack_core::check_range("damping_ratio", zeta, 0.0, 1e3)?;
        self.s.params.material.damping_ratio = zeta;
        self.adopt_contact_law();
        Ok(())
    }

    /// Replace the parameters (e.g. the numerics of a new stage); validated, and the time step
    /// is re-evaluated.
    ///
    /// When the contact law changes (material, μ, ζ, tangential update, reduced model), the
    /// forces, torques, stress and cell acceleration are re-evaluated under the new law from
    /// the current positions, velocities, cell strain rate and contact histories, without
    /// advancing the histories (as LAMMPS's set-up force computation does), so that the next
    /// half kick uses forces of the new law: the run then continues exactly as one restarted
    /// from a checkpoint of the same state with the new parameters and freshly evaluated
    /// forces. A change that leaves the law alone (caps, tolerances, time step, threads) keeps
    /// the stored forces, which are already the law's, and the run's bits.
    pub fn set_params(&mut self, params: MdParams) -> Result<(), MdError> {
        params.validate()?;
        self.s.params = params;
        self.adopt_contact_law();
        self.update_time_step();
        Ok(())
    }

    /// Take the contact law of `self.s.params`; if it differs from the current one, rebuild the
    /// pair constants and re-evaluate the forces.
    fn adopt_contact_law(&mut self) {
        let law = self.s.params.contact_params();
        if law != self.contact {
            self.contact = law;
            self.refresh_pair_data();
            self.reevaluate_forces();
        }
    }

    /// The set-up force evaluation: forces, torques, per-pair outputs, stress and cell
    /// acceleration from the current state under the current law, the contact histories left
    /// as they are (a Δt = 0 evaluation would still re-project and re-cap the stored tangential
    /// forces, so they are put back bit for bit).
    fn reevaluate_forces(&mut self) {
        let mut kept = std::mem::take(&mut self.spare_histories);
        kept.clone_from(&self.s.histories);
        self.compute_forces(0.0, None);
        self.spare_histories = std::mem::replace(&mut self.s.histories, kept);
        self.s.strain_accel = self.cell_acceleration();
    }

    /// Set all velocities and spins to zero (and the cell strain rate on controlled axes).
    /// The stored forces are kept, as in a quench inside a run: their viscous part, from the
    /// former velocities, acts in the next half kick (unlike a parameter change, see
    /// [`Simulation::set_params`]).
    pub fn freeze(&mut self) {
        self.s
            .grains
            .velocities
            .iter_mut()
            .for_each(|v| *v = DVec3::ZERO);
        self.s
            .grains
            .spins
            .iter_mut()
            .for_each(|v| *v = DVec3::ZERO);
        for a in 0..3 {
            if self.s.target.controlled[a] {
                self.s.strain_rate[a] = 0.0;
            }
        }
    }

    fn reset_runaway(&mut self) {
        let p = self.s.target.pressure_scale;
        let a3 = self.mean_diameter.powi(3);
        let n = self.s.grains.len() as f64;
        self.s.runaway_energy = (100.0 * self.s.grains.kinetic_energy()).max(n * p * a3);
    }

    /// Time step Δt = c_Δt √(m_min / K_N,max) (s); see the crate docs for K_N,max.
    pub fn time_step(&self) -> f64 {
        self.time_step_and_ratio().0
    }

    /// The Δt rule, and Δt √(K_N,max/m_min) for the stiffest *current* contact (0 without
    /// contacts), which the stability guard compares with [`TIME_STEP_LIMIT`].
    fn time_step_and_ratio(&self) -> (f64, f64) {
        let mut k_now: f64 = 0.0;
        for (p, (o, hist)) in self.s.outputs.iter().zip(&self.s.histories).enumerate() {
            if o.active {
                k_now = k_now.max(self.normal_stiffness(p, hist.deflection));
            }
        }
        let dt = if let Some(dt) = self.s.params.fixed_time_step {
            dt
        } else {
            let p = self.s.target.pressure_scale;
            let a = self.mean_diameter;
            // Mean force π a² P/(z Φ) with z Φ ≈ 6·0.6 (a loose, low-coordination estimate).
            let f_expected =
                self.s.params.stiff_force_factor * std::f64::consts::PI * a * a * p / 3.6;
            let e_star = self.contact.effective_modulus;
            let r_star = a / 4.0;
            // Invert Hertz: F = (4/3) E* √R* h^{3/2}.
            let h = (f_expected / (4.0 / 3.0 * e_star * r_star.sqrt())).powf(2.0 / 3.0);
            let k_max = hertz_stiffness(e_star, r_star, h).max(k_now);
            self.s.params.time_step_factor * (self.min_mass / k_max).sqrt()
        };
        (dt, dt * (k_now / self.min_mass).sqrt())
    }

    fn update_time_step(&mut self) {
        let (dt, ratio) = self.time_step_and_ratio();
        self.s.dt = dt;
        self.s.time_step_ratio = ratio;
    }

    /// The largest stable Δt √(K_N,max/m_min) for the current damping (dimensionless).
    fn time_step_limit(&self) -> f64 {
        TIME_STEP_LIMIT / (1.0 + self.contact.damping_ratio)
    }

    fn rotations(&self) -> bool {
        self.contact.tangential_active()
    }

    fn strain_rate_cap(&self) -> f64 {
        let p = self.s.target.pressure_scale;
        granpack_core::strain_rate_for_inertia(
            self.s.params.max_inertia,
            self.mean_mass,
            self.mean_diameter,
            p,
        )
    }

    fn cell_mass(&self, axis: usize) -> f64 {
        self.s.params.cell_mass_factor * self.total_mass * self.s.cell.lengths[axis]
    }

    fn cell_acceleration(&self) -> DVec3 {
        let mut acc = DVec3::ZERO;
        let t_ref = (self.mean_mass / (self.mean_diameter * self.s.target.pressure_scale)).sqrt();
        for a in 0..3 {
            if self.s.target.controlled[a] {
                let sigma = self.s.stress.col(a)[a];
                let f = (self.s.target.stress[a] - sigma) * self.s.cell.face_area(a);
                acc[a] = f / self.cell_mass(a)
                    - self.s.params.cell_damping * self.s.strain_rate[a] / t_ref;
            }
        }
        acc
    }

    /// Half kick of the cell, the strain rate of each controlled axis then capped at
    /// `strain_rate_cap()` times the [`crate::RateCap`] factor of the axis's current stress error.
    fn kick_cell(&mut self, half_dt: f64) {
        let cap = self.strain_rate_cap();
        let p = self.s.target.pressure_scale;
        let rule = self.s.params.rate_cap;
        for a in 0..3 {
            if self.s.target.controlled[a] {
                let error = (self.s.target.stress[a] - self.s.stress.col(a)[a]).abs() / p;
                let cap = cap * rule.factor(error, self.s.params.max_inertia);
                let r = self.s.strain_rate[a] + half_dt * self.s.strain_accel[a];
                self.s.strain_rate[a] = r.clamp(-cap, cap);
            }
        }
    }

    /// Advance one velocity-Verlet step. Returns `Some` if an instability was detected.
    pub fn step(&mut self) -> Option<StopReason> {
        let dt = self.s.dt;
        let h = 0.5 * dt;
        let rot = self.rotations();
        let parallel = self.s.pairs.len() >= self.s.params.parallel_threshold;
        // The cell's half kick does not depend on the grains, so it comes first and the grains'
        // half kick and drift (fluctuating motion, then the affine deformation) share one pass.
        self.kick_cell(h);
        let scale = DVec3::ONE - self.s.strain_rate * dt;
        let new_cell = Cell::new(self.s.cell.lengths * scale);
        {
            let g = &mut self.s.grains;
            let kick_drift = |(((r, v), f), im): (((&mut DVec3, &mut DVec3), &DVec3), &f64)| {
                *v += *f * (h * *im);
                *r = new_cell.wrap((*r + *v * dt) * scale);
            };
            let spin_kick = |((w, t), ii): ((&mut DVec3, &DVec3), &f64)| {
                *w += *t * (h * *ii);
            };
            if parallel {
                // One pass over the grains: translation, then (with rotations) spin.
                let translation = g
                    .positions
                    .par_iter_mut()
                    .zip(g.velocities.par_iter_mut())
                    .zip(self.s.forces.par_iter())
                    .zip(self.inv_mass.par_iter());
                if rot {
                    translation
                        .zip(
                            g.spins
                                .par_iter_mut()
                                .zip(self.s.torques.par_iter())
                                .zip(self.inv_inertia.par_iter()),
                        )
                        .with_min_len(1024)
                        .for_each(|(a, b)| {
                            kick_drift(a);
                            spin_kick(b);
                        });
                } else {
                    translation.with_min_len(1024).for_each(kick_drift);
                }
            } else {
                let translation = g
                    .positions
                    .iter_mut()
                    .zip(g.velocities.iter_mut())
                    .zip(self.s.forces.iter())
                    .zip(self.inv_mass.iter());
                if rot {
                    // One pass, as the parallel path (each grain's own updates, same bits).
                    translation
                        .zip(
                            g.spins
                                .iter_mut()
                                .zip(self.s.torques.iter())
                                .zip(self.inv_inertia.iter()),
                        )
                        .for_each(|(a, b)| {
                            kick_drift(a);
                            spin_kick(b);
                        });
                } else {
                    translation.for_each(kick_drift);
                }
            }
        }
        self.s.cell = new_cell;
        self.s.time += dt;
        if self
            .nlist
            .needs_rebuild(&self.s.cell, &self.s.grains.positions)
        {
            self.rebuild_neighbors();
        }
        self.compute_forces(dt, Some(h));
        self.s.strain_accel = self.cell_acceleration();
        self.kick_cell(h);
        self.s.steps += 1;
        if self.s.steps.is_multiple_of(DT_INTERVAL) {
            self.update_time_step();
        }
        self.instability()
    }

    fn instability(&self) -> Option<StopReason> {
        let st = &self.s.stress;
        let finite = st.x_axis.is_finite()
            && st.y_axis.is_finite()
            && st.z_axis.is_finite()
            && self.s.cell.lengths.is_finite();
        if !finite {
            return Some(StopReason::Instability {
                detail: "non-finite stress or cell (NaN)".into(),
            });
        }
        // (1 + 1e-12): Δt √(K/m) of the Δt rule at exactly the limit is not refused for a
        // rounding error.
        if self.s.time_step_ratio > self.time_step_limit() * (1.0 + 1e-12) {
            return Some(StopReason::Instability {
                detail: format!(
                    "time step {:.3e} s is {:.3} sqrt(m_min/K_N,max) for the stiffest contact, \
                     beyond the stability limit {TIME_STEP_LIMIT}/(1 + damping ratio) = {:.3}",
                    self.s.dt,
                    self.s.time_step_ratio,
                    self.time_step_limit()
                ),
            });
        }
        if self.s.overlap_excess > 0.0 {
            return Some(StopReason::Instability {
                detail: format!(
                    "overlap {:.3} of a diameter exceeds {MAX_OVERLAP}",
                    self.max_overlap()
                ),
            });
        }
        None
    }

    fn runaway(&self) -> Option<StopReason> {
        let ke = self.s.grains.kinetic_energy();
        if !ke.is_finite() || ke > self.s.runaway_energy {
            return Some(StopReason::Instability {
                detail: format!(
                    "runaway kinetic energy {ke:.3e} J > {:.3e} J",
                    self.s.runaway_energy
                ),
            });
        }
        None
    }

    /// Run exactly `steps` steps (or fewer if unstable).
    pub fn run_steps(&mut self, steps: u64) -> StopReason {
        for k in 0..steps {
            if let Some(r) = self.step() {
                return r;
            }
            if (k + 1) % self.s.params.check_interval == 0
                && let Some(r) = self.runaway()
            {
                return r;
            }
        }
        StopReason::StepsDone
    }

    /// Run until the four equilibrium criteria hold, the budget of `max_steps` is spent, or an
    /// instability stops the run. `progress` is called at every equilibrium check.
    pub fn run_to_equilibrium(
        &mut self,
        max_steps: u64,
        progress: &mut dyn FnMut(&Simulation, &Residuals),
    ) -> StopReason {
        let tol = self.s.params.tolerances;
        let interval = self.s.params.check_interval;
        let mut done = 0u64;
        loop {
            let r = self.residuals();
            progress(self, &r);
            match r.worst(&tol) {
                None => return StopReason::Equilibrium,
                Some((criterion, value, tolerance)) if done >= max_steps => {
                    return StopReason::StepBudget {
                        criterion,
                        value,
                        tolerance,
                    };
                }
                _ => {}
            }
            let chunk = interval.min(max_steps - done).max(1);
            for _ in 0..chunk {
                if let Some(r) = self.step() {
                    return r;
                }
            }
            done += chunk;
            if let Some(r) = self.runaway() {
                return r;
            }
        }
    }

    /// The equilibrium residuals of the current state (SPEC §4). Rattlers are excluded from
    /// all four: a rattler carries no force, and one that spins or drifts freely in its cage
    /// (no contact, so nothing damps it) does not disturb the mechanical equilibrium of the
    /// force-carrying structure. The kinetic criterion counts the *translational* kinetic energy
    /// of non-rattlers, divided by N (the stated equivalent of SPEC §4): rotational equilibrium is
    /// the torque criterion's job, and a grain held by two frictional contacts can spin freely
    /// about the line through them (a floppy mode: no force, no torque, and nothing in the
    /// paper's model damps it), so its spin would otherwise block equilibrium forever. The
    /// rotational part is still reported in [`Residuals::rotational_kinetic`].
    pub fn residuals(&self) -> Residuals {
        let p = self.s.target.pressure_scale;
        let a = self.mean_diameter;
        let tol = self.s.params.tolerances;
        let rattler = self.rattlers(tol.force * a * a * p);
        let mut fmax: f64 = 0.0;
        let mut tmax: f64 = 0.0;
        let (mut kinetic, mut rotational) = (0.0, 0.0);
        let g = &self.s.grains;
        for i in 0..g.len() {
            if !rattler[i] {
                fmax = fmax.max(self.s.forces[i].length());
                tmax = tmax.max(self.s.torques[i].length());
                kinetic += 0.5 * g.masses[i] * g.velocities[i].length_squared();
                rotational += 0.5 * g.inertia[i] * g.spins[i].length_squared();
            }
        }
        let mut smax: f64 = 0.0;
        for ax in 0..3 {
            if self.s.target.controlled[ax] {
                smax = smax.max((self.s.stress.col(ax)[ax] - self.s.target.stress[ax]).abs());
            }
        }
        let n = self.s.grains.len() as f64;
        Residuals {
            force: fmax / (a * a * p),
            torque: tmax / (a * a * a * p),
            stress: smax / p,
            kinetic: kinetic / n / (p * a * a * a),
            rotational_kinetic: rotational / n / (p * a * a * a),
        }
    }

    /// Rattlers: grains left without enough force-carrying contacts (normal force above
    /// `force_threshold`, N) after recursive removal; 2 contacts with friction, 4 without.
    pub fn rattlers(&self, force_threshold: f64) -> Vec<bool> {
        let pairs: Vec<(usize, usize)> = self
            .s
            .pairs
            .iter()
            .zip(&self.s.outputs)
            .filter(|(_, o)| o.active && o.normal_force > force_threshold)
            .map(|(p, _)| (p[0] as usize, p[1] as usize))
            .collect();
        let min = if self.contact.friction > 0.0 { 2 } else { 4 };
        granpack_core::rattlers(self.s.grains.len(), &pairs, min)
    }

    /// Number of contacts (pairs with h > 0) at the last evaluation.
    pub fn contact_count(&self) -> usize {
        self.s.outputs.iter().filter(|o| o.active).count()
    }

    /// The contacts (h > 0) of the current state.
    pub fn contacts(&self) -> Vec<ContactView> {
        let cell = &self.s.cell;
        let pos = &self.s.grains.positions;
        let alpha = self.contact.stiffness_ratio;
        self.s
            .pairs
            .iter()
            .zip(&self.s.outputs)
            .zip(&self.s.histories)
            .enumerate()
            .filter(|(_, ((_, o), _))| o.active)
            .map(|(k, ((p, o), hist))| {
                let (i, j) = (p[0] as usize, p[1] as usize);
                let (_, shift) = cell.minimum_image(pos[j] - pos[i]);
                let h = hist.deflection;
                let kn = self.normal_stiffness(k, h);
                let branch = cell.branch_wrapped(pos[j] - pos[i]);
                ContactView {
                    i,
                    j,
                    shift,
                    branch,
                    // n = r_ij / d, as the law computes it
                    normal: branch * (1.0 / branch.length()),
                    deflection: h,
                    normal_force: o.normal_force,
                    elastic_normal_force: (2.0 / 3.0) * kn * h,
                    tangential_force: hist.tangential_force,
                    normal_stiffness: kn,
                    tangential_stiffness: alpha * kn,
                    sliding: o.sliding,
                }
            })
            .collect()
    }

    /// Total energy: kinetic (fluctuating) + Hertz elastic + tangential elastic
    /// (|F_T|²/(2K_T)) (J). Meaningful without damping and with a fixed cell.
    pub fn total_energy(&self) -> f64 {
        let mut e = self.s.grains.kinetic_energy();
        let alpha = self.contact.stiffness_ratio;
        for (k, (o, hist)) in self.s.outputs.iter().zip(&self.s.histories).enumerate() {
            if o.active {
                let h = hist.deflection;
                let kn = self.normal_stiffness(k, h);
                e += 0.4 * ((2.0 / 3.0) * kn * h) * h;
                let kt = alpha * kn;
                if kt > 0.0 {
                    e += hist.tangential_force.length_squared() / (2.0 * kt);
                }
            }
        }
        e
    }

    fn rebuild_neighbors(&mut self) {
        // The list builds on the rayon pool only when the force loop does (same threshold).
        self.nlist
            .set_parallel_above(if self.s.pairs.len() >= self.s.params.parallel_threshold {
                granpack_neighbors::DEFAULT_PARALLEL_ABOVE
            } else {
                usize::MAX
            });
        self.nlist
            .build(&self.s.cell, &self.s.grains.positions, &self.s.grains.radii);
        let new_pairs = self.nlist.pairs();
        // Merge the histories of pairs present in both lists (both sorted by (i, j)), into the
        // spare buffers (no allocation once they are warm).
        let mut new_hist = std::mem::take(&mut self.spare_histories);
        let mut new_out = std::mem::take(&mut self.spare_outputs);
        new_hist.clear();
        new_hist.resize(new_pairs.len(), ContactHistory::default());
        new_out.clear();
        new_out.resize(new_pairs.len(), PairOut::default());
        let (mut a, mut b) = (0usize, 0usize);
        while a < self.s.pairs.len() && b < new_pairs.len() {
            match self.s.pairs[a].cmp(&new_pairs[b]) {
                std::cmp::Ordering::Less => a += 1,
                std::cmp::Ordering::Greater => b += 1,
                std::cmp::Ordering::Equal => {
                    new_hist[b] = self.s.histories[a];
                    new_out[b] = self.s.outputs[a];
                    a += 1;
                    b += 1;
                }
            }
        }
        self.s.pairs.clear();
        self.s.pairs.extend_from_slice(new_pairs);
        self.spare_histories = std::mem::replace(&mut self.s.histories, new_hist);
        self.spare_outputs = std::mem::replace(&mut self.s.outputs, new_out);
        self.s
            .reference_positions
            .clone_from(&self.s.grains.positions);
        self.s.reference_cell = self.s.cell;
        self.refresh_pair_data();
    }

    /// Recompute what is derived from the pair list: the pair constants and the scratch sizes.
    fn refresh_pair_data(&mut self) {
        let g = &self.s.grains;
        let params = self.contact;
        self.constants.clear();
        self.constants.extend(self.s.pairs.iter().map(|p| {
            let (i, j) = (p[0] as usize, p[1] as usize);
            PairConstants::new(&params, g.radii[i], g.radii[j], g.masses[i], g.masses[j])
        }));
        self.pair_forces.clear();
        self.pair_forces.resize(self.s.pairs.len(), PairForce::OPEN);
        self.slots_hold_open = true;
        self.block_sums.resize(
            self.s.pairs.len().div_ceil(STRESS_BLOCK),
            BlockSum::default(),
        );
    }

    /// Evaluate all contact forces; `dt` is the tangential increment interval (0 at start). With
    /// `kick = Some(h)`, the velocities and spins then take their closing half kick over `h`
    /// (s) from the new forces and torques.
    ///
    /// Serial path: one fused loop evaluates each pair and adds its force to both grains.
    /// Parallel path: the pairs are evaluated in parallel into one slot each, then every grain
    /// gathers its pairs in ascending order (and takes its kick in the same pass). Both add the
    /// same terms in the same order, so the forces are bit-identical for any thread count; the
    /// stress is summed per block of [`STRESS_BLOCK`] pairs, then over blocks in order, in both
    /// paths, with the kinetic term from the velocities before the kick.
    fn compute_forces(&mut self, dt: f64, kick: Option<f64>) {
        let parallel = self.s.pairs.len() >= self.s.params.parallel_threshold;
        let mut total = BlockSum::default();
        {
            let g = &self.s.grains;
            let inputs = ForceInputs::new(g, self.s.cell, self.s.strain_rate, self.contact, dt);
            let pairs = &self.s.pairs;
            let constants = &self.constants;
            let histories = &mut self.s.histories;
            let outputs = &mut self.s.outputs;
            let isa = self.isa;
            if parallel {
                if !self.slots_hold_open {
                    for (slot, out) in self.pair_forces.iter_mut().zip(outputs.iter()) {
                        if !out.active {
                            *slot = PairForce::OPEN;
                        }
                    }
                    self.slots_hold_open = true;
                }
                pairs
                    .par_chunks(STRESS_BLOCK)
                    .zip(constants.par_chunks(STRESS_BLOCK))
                    .zip(histories.par_chunks_mut(STRESS_BLOCK))
                    .zip(outputs.par_chunks_mut(STRESS_BLOCK))
                    .zip(self.pair_forces.par_chunks_mut(STRESS_BLOCK))
                    .zip(self.block_sums.par_iter_mut())
                    .for_each(|(((((pc, kc), hc), oc), fc), sum)| {
                        *sum = run_block(isa, &inputs, pc, kc, hc, oc, &mut Slots { slots: fc });
                    });
                for b in &self.block_sums {
                    total.merge(b);
                }
            } else {
                self.slots_hold_open = false;
                let forces = &mut self.s.forces;
                let torques = &mut self.s.torques;
                forces.iter_mut().for_each(|f| *f = DVec3::ZERO);
                torques.iter_mut().for_each(|t| *t = DVec3::ZERO);
                let mut sink = Scatter {
                    forces,
                    torques,
                    rot: inputs.rot,
                };
                for (((pc, kc), hc), oc) in pairs
                    .chunks(STRESS_BLOCK)
                    .zip(constants.chunks(STRESS_BLOCK))
                    .zip(histories.chunks_mut(STRESS_BLOCK))
                    .zip(outputs.chunks_mut(STRESS_BLOCK))
                {
                    let part = run_block(isa, &inputs, pc, kc, hc, oc, &mut sink);
                    total.merge(&part);
                }
            }
        }
        let g = &mut self.s.grains;
        let mut sigma = total.sigma;
        let rot = self.contact.tangential_active();
        let (forces, torques) = (&mut self.s.forces, &mut self.s.torques);
        match kick {
            // Serial with a kick: the kinetic term (velocities before the kick) and the kick
            // share one pass over the grains, in the same grain order as the plain sum.
            Some(h) if !parallel => {
                let kinetic_kick = |sigma: &mut DMat3, v: &mut DVec3, m: f64, f: DVec3, im: f64| {
                    *sigma += outer(*v * m, *v);
                    *v += f * (h * im);
                };
                let grains = g
                    .velocities
                    .iter_mut()
                    .zip(&g.masses)
                    .zip(forces.iter().zip(&self.inv_mass));
                if rot {
                    // The spin kick in the same pass (each grain's own update, same bits).
                    for (((v, m), (f, im)), (w, (t, ii))) in grains.zip(
                        g.spins
                            .iter_mut()
                            .zip(torques.iter().zip(&self.inv_inertia)),
                    ) {
                        kinetic_kick(&mut sigma, v, *m, *f, *im);
                        *w += *t * (h * *ii);
                    }
                } else {
                    for ((v, m), (f, im)) in grains {
                        kinetic_kick(&mut sigma, v, *m, *f, *im);
                    }
                }
            }
            _ => {
                for (v, m) in g.velocities.iter().zip(&g.masses) {
                    sigma += outer(*v * *m, *v);
                }
            }
        }
        self.s.stress = sigma * (1.0 / self.s.cell.volume());
        self.s.overlap_excess = total.overlap_excess;
        if parallel {
            let gather = Gather {
                incidence: self.nlist.incidence(),
                pair_offsets: self.nlist.pair_offsets(),
                outputs: &self.s.outputs,
                slots: &self.pair_forces,
                rot,
            };
            let (inv_mass, inv_inertia) = (&self.inv_mass, &self.inv_inertia);
            match kick {
                Some(h) => forces
                    .par_iter_mut()
                    .zip(torques.par_iter_mut())
                    .zip(g.velocities.par_iter_mut())
                    .zip(g.spins.par_iter_mut())
                    .enumerate()
                    .with_min_len(256)
                    .for_each(|(k, (((f, t), v), w))| {
                        (*f, *t) = gather.grain(k);
                        *v += *f * (h * inv_mass[k]);
                        if rot {
                            *w += *t * (h * inv_inertia[k]);
                        }
                    }),
                None => forces
                    .par_iter_mut()
                    .zip(torques.par_iter_mut())
                    .enumerate()
                    .with_min_len(256)
                    .for_each(|(k, (f, t))| (*f, *t) = gather.grain(k)),
            }
        }
    }
}

/// The parallel path's per-grain sum of its pairs' slots, in the serial loop's order.
struct Gather<'a> {
    /// The neighbour list's incidence CSR `(offsets, pair indices)`: for grain k, its pairs
    /// (m, k) in ascending order, then its own range (k, j).
    incidence: (&'a [u32], &'a [u32]),
    /// The neighbour list's offsets of the pairs (k, j) by first grain.
    pair_offsets: &'a [u32],
    outputs: &'a [PairOut],
    slots: &'a [PairForce],
    rot: bool,
}

impl Gather<'_> {
    /// Force and torque on grain `k`: its pairs (m, k) in ascending order, then (k, j). The slot
    /// of an open pair holds −0 ([`PairForce::OPEN`]), which changes no sum, so only the
    /// subtraction of the force on the first grain (where −(−0) would turn a −0 sum into +0)
    /// looks at whether the pair is closed.
    #[inline(always)]
    fn grain(&self, k: usize) -> (DVec3, DVec3) {
        let mut f = DVec3::ZERO;
        let mut t = DVec3::ZERO;
        let (start, pairs) = self.incidence;
        let outgoing = self.pair_offsets[k] as usize..self.pair_offsets[k + 1] as usize;
        let all = &pairs[start[k] as usize..start[k + 1] as usize];
        for &p in &all[..all.len() - outgoing.len()] {
            let slot = &self.slots[p as usize];
            f += slot.force;
            if self.rot {
                t += slot.torque_j;
            }
        }
        for (slot, out) in self.slots[outgoing.clone()]
            .iter()
            .zip(&self.outputs[outgoing])
        {
            f = keep_if(out.active, f - slot.force, f);
            if self.rot {
                t += slot.torque_i;
            }
        }
        (f, t)
    }
}

/// `if keep { a } else { b }`, per component (selects, not a branch on the data).
#[inline(always)]
fn keep_if(keep: bool, a: DVec3, b: DVec3) -> DVec3 {
    DVec3::select(glam::BVec3::splat(keep), a, b)
}

#[inline]
fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use granpack_core::Material;

    impl Simulation {
        /// The force loop with the scalar law, one pair at a time (the reference).
        fn reference_forces(&mut self, dt: f64) {
            let g = &self.s.grains;
            let inputs = ForceInputs::new(g, self.s.cell, self.s.strain_rate, self.contact, dt);
            let forces = &mut self.s.forces;
            let torques = &mut self.s.torques;
            forces.iter_mut().for_each(|f| *f = DVec3::ZERO);
            torques.iter_mut().for_each(|t| *t = DVec3::ZERO);
            let mut sink = Scatter {
                forces,
                torques,
                rot: inputs.rot,
            };
            let mut total = BlockSum::default();
            for (b, (((pc, kc), hc), oc)) in self
                .s
                .pairs
                .chunks(STRESS_BLOCK)
                .zip(self.constants.chunks(STRESS_BLOCK))
                .zip(self.s.histories.chunks_mut(STRESS_BLOCK))
                .zip(self.s.outputs.chunks_mut(STRESS_BLOCK))
                .enumerate()
            {
                let _ = b;
                // Candidate c of the block adds to partial sum c mod 8 (`StressLanes`).
                let mut sums = [DMat3::ZERO; STRESS_LANES];
                let mut excess = f64::NEG_INFINITY;
                let mut candidate = 0;
                for (k, (((p, kk), hist), out)) in pc
                    .iter()
                    .zip(kc)
                    .zip(hc.iter_mut())
                    .zip(oc.iter_mut())
                    .enumerate()
                {
                    let Some(closed) = inputs.pair(*p, kk, hist, out) else {
                        continue;
                    };
                    if let Some((c, branch, h, reach)) = closed {
                        sink.put(k, *p, &c);
                        sums[candidate % STRESS_LANES] += outer(c.force, branch);
                        excess = excess.max(h - MAX_OVERLAP * reach);
                    }
                    candidate += 1;
                }
                total.merge(&BlockSum {
                    sigma: sums[1..].iter().fold(sums[0], |a, b| a + *b),
                    overlap_excess: excess,
                });
            }
            let mut sigma = total.sigma;
            for i in 0..g.len() {
                sigma += outer(g.velocities[i] * g.masses[i], g.velocities[i]);
            }
            self.s.stress = sigma * (1.0 / self.s.cell.volume());
            self.s.overlap_excess = total.overlap_excess;
        }
    }

    /// The lane kernel (each build this CPU runs: portable, AVX2, AVX-512) gives the
    /// bits of the scalar law applied pair by pair, on a loaded frictional state (sliding and
    /// sticking contacts, opening and closing pairs, damping on), serial and parallel.
    #[test]
    fn lane_kernel_equals_the_scalar_law_bit_for_bit() {
        let m = Material {
            friction: 0.02,
            ..Material::default()
        };
        let (cell, g) = granpack_core::scenes::overlapping_lattice(7, 1e-3, 2e-6, &m, 3, 0.2);
        let params = MdParams {
            material: m,
            parallel_threshold: usize::MAX,
            ..MdParams::default()
        };
        let mut sim = Simulation::new(cell, g, params, StressTarget::isotropic(3e4)).unwrap();
        sim.run_steps(100);
        let dt = sim.dt();
        let mut reference = sim.clone();
        reference.reference_forces(dt);
        let sliding = reference.s.outputs.iter().filter(|o| o.sliding).count();
        let active = reference.contact_count();
        assert!(
            sliding > 10 && active > 500,
            "sliding {sliding}, active {active}"
        );
        let builds = Isa::available();
        eprintln!("instruction sets tested: {builds:?}");
        for (isa, threshold) in builds.into_iter().flat_map(|i| [(i, usize::MAX), (i, 0)]) {
            let mut other = sim.clone();
            other.isa = isa;
            other.s.params.parallel_threshold = threshold;
            other.compute_forces(dt, None);
            let tag = format!("{isa:?}, threshold {threshold}");
            assert_eq!(other.s.forces, reference.s.forces, "{tag}");
            assert_eq!(other.s.torques, reference.s.torques, "{tag}");
            assert_eq!(other.s.histories, reference.s.histories, "{tag}");
            assert_eq!(other.s.outputs, reference.s.outputs, "{tag}");
            assert_eq!(other.s.stress, reference.s.stress, "{tag}");
        }
    }
}
