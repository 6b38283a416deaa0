//! The parallel force path. Each thread takes a contiguous range of pairs (whole blocks of
//! [`STRESS_BLOCK`]) and the grains those pairs start from, and adds its pairs' forces to its
//! own grains directly, as the serial loop does. The few pairs with a side on another thread's
//! grains (cross pairs: across the boundary of two ranges) are evaluated, at the start of the
//! task of each thread that needs them, on that thread's copies of their histories, into one
//! slot each; a grain adds the slots of the cross pairs that come before its thread's range,
//! then its own pairs, then the cross pairs after the range.
//!
//! Bit-identical to the serial path for any thread count: every grain receives the same terms
//! in ascending pair order (the serial loop's order), every block's stress is summed by the
//! same kernel over the same pairs, and the kernel's result for a pair is a function of the
//! pair's inputs only, so the early evaluation of a cross pair gives what its block's kernel
//! gives it again (the one that writes its history). In Morton order on two threads the cross
//! pairs are 9 % of the pairs of the jammed N = 4000 state and 4 % at N = 32 000, against the
//! one slot per pair that a gather of all pairs writes and reads back
//! (`docs/md-performance.md`).

use super::{
    BlockSum, ContactHistory, DVec3, ForceInputs, Isa, PairConstants, PairForce, PairOut, PairRun,
    STRESS_BLOCK, Sink, Slots, run_block,
};
use rayon::prelude::*;

/// The split of the pairs and grains over the threads, made at each neighbour rebuild (and on
/// a change of the thread count), with the cross pairs' scratch.
#[derive(Debug, Clone)]
pub(in crate::sim) struct Partition {
    /// The thread count it was made for (the pool's, before clamping to the blocks).
    requested: usize,
    /// Pair range of thread t: `pair_bounds[t]..pair_bounds[t + 1]`, whole blocks.
    pair_bounds: Vec<usize>,
    /// Grain range of thread t: `grain_bounds[t]..grain_bounds[t + 1]`.
    grain_bounds: Vec<usize>,
    /// Per thread, the (grain, cross pair, slot) terms its grains take before its range,
    /// ascending by pair for each grain, and those after its range; the slot indexes the
    /// thread's [`CrossSet`].
    before: Vec<Vec<(u32, u32, u32)>>,
    after: Vec<Vec<(u32, u32, u32)>>,
    /// Per thread, the cross pairs its grains need.
    cross: Vec<CrossSet>,
    /// Whether the cross sets' copies equal the current histories and outputs.
    copies_fresh: bool,
}

/// The cross pairs one thread needs, evaluated by it on its own copies of their histories and
/// outputs into its own slots. The evaluation leaves in each copy what the pair's block then
/// writes into the pair's own history (the same function of the same inputs), so the copies
/// stay equal to the histories from one evaluation to the next and are taken only when they
/// may not be: after the split is made and after [`Partition::invalidate_copies`].
#[derive(Debug, Clone, Default)]
struct CrossSet {
    /// The pairs (indices, ascending), their grains and constants.
    index: Vec<u32>,
    pairs: Vec<[u32; 2]>,
    constants: Vec<PairConstants>,
    histories: Vec<ContactHistory>,
    outputs: Vec<PairOut>,
    slots: Vec<PairForce>,
}

impl Partition {
    /// The split of `pairs` (sorted by first grain, with `constants` and the neighbour list's
    /// `incidence`: each grain's pairs, ascending) of `n` grains over `threads` threads.
    pub(super) fn new(
        threads: usize,
        n: usize,
        pairs: &[[u32; 2]],
        constants: &[PairConstants],
        incidence: (&[u32], &[u32]),
    ) -> Self {
        let np = pairs.len();
        let blocks = np.div_ceil(STRESS_BLOCK);
        let t_count = threads.clamp(1, blocks.max(1));
        // The grain bound at pair p (0 < p < np): a grain whose pairs straddle the boundary
        // stays with the earlier thread.
        let grain_at = |p: usize| {
            let i = pairs[p][0] as usize;
            if pairs[p - 1][0] as usize == i {
                i + 1
            } else {
                i
            }
        };
        // Each thread's share of the work of a step: its pairs, at GRAIN_COST pairs each its
        // grains (the per-grain passes run on the same ranges), and the cross pairs it
        // evaluates. Pairs are stored with their lower-numbered grain, so the early grains
        // have more pairs each than the late ones, and a thread needs the cross pairs of the
        // ranges before its own: equal pair counts would give the last threads more work.
        let cost =
            |k: usize| k * STRESS_BLOCK + (GRAIN_COST * grain_at(k * STRESS_BLOCK) as f64) as usize;
        let split = |extra: &[usize]| {
            let total = np + (GRAIN_COST * n as f64) as usize + extra.iter().sum::<usize>();
            let mut pair_bounds = vec![0];
            let mut grain_bounds = vec![0];
            let mut k = 0;
            for t in 1..t_count {
                // Threads before t take their share less the cross pairs they evaluate.
                let target = (total * t / t_count).saturating_sub(extra[..t].iter().sum());
                // The block boundary after the last one whose cost stays below the target,
                // and before the blocks the later threads need (1 ≤ k ≤ blocks − (t_count − t)).
                k += 1;
                while k + (t_count - t) < blocks && cost(k + 1) <= target {
                    k += 1;
                }
                let p = k * STRESS_BLOCK;
                grain_bounds.push(grain_at(p).max(grain_bounds[t - 1]));
                pair_bounds.push(p);
            }
            pair_bounds.push(np);
            grain_bounds.push(n.max(grain_bounds[t_count - 1]));
            (pair_bounds, grain_bounds)
        };
        // The terms each thread's grains take from pairs outside its range.
        let (start, list) = incidence;
        let terms = |pair_bounds: &[usize], grain_bounds: &[usize]| {
            let mut before = vec![Vec::new(); t_count];
            let mut after = vec![Vec::new(); t_count];
            for t in 0..t_count {
                let (p0, p1) = (pair_bounds[t], pair_bounds[t + 1]);
                for g in grain_bounds[t]..grain_bounds[t + 1] {
                    for &p in &list[start[g] as usize..start[g + 1] as usize] {
                        let side: &mut Vec<(u32, u32, u32)> = if (p as usize) < p0 {
                            &mut before[t]
                        } else if (p as usize) >= p1 {
                            &mut after[t]
                        } else {
                            continue;
                        };
                        side.push((g as u32, p, 0));
                    }
                }
            }
            (before, after)
        };
        // The cross pairs of each thread: the distinct pairs of its terms.
        let needed = |before: &[Vec<(u32, u32, u32)>], after: &[Vec<(u32, u32, u32)>], t: usize| {
            let mut v: Vec<u32> = before[t].iter().chain(&after[t]).map(|x| x.1).collect();
            v.sort_unstable();
            v.dedup();
            v
        };
        // Split on pairs and grains, count the cross pairs each thread then needs, and split
        // again with them (moving a boundary by a few blocks hardly changes them).
        let (pb, gb) = split(&vec![0; t_count]);
        let (b0, a0) = terms(&pb, &gb);
        let extra: Vec<usize> = (0..t_count).map(|t| needed(&b0, &a0, t).len()).collect();
        let (pair_bounds, grain_bounds) = split(&extra);
        let (mut before, mut after) = terms(&pair_bounds, &grain_bounds);
        let mut cross = Vec::with_capacity(t_count);
        for t in 0..t_count {
            let index = needed(&before, &after, t);
            let slot = |p: u32| index.binary_search(&p).expect("a needed pair") as u32;
            for term in before[t].iter_mut().chain(after[t].iter_mut()) {
                term.2 = slot(term.1);
            }
            let m = index.len();
            cross.push(CrossSet {
                pairs: index.iter().map(|&p| pairs[p as usize]).collect(),
                constants: index.iter().map(|&p| constants[p as usize]).collect(),
                histories: vec![ContactHistory::default(); m],
                outputs: vec![PairOut::default(); m],
                slots: vec![PairForce::OPEN; m],
                index,
            });
        }
        Self {
            requested: threads,
            pair_bounds,
            grain_bounds,
            before,
            after,
            cross,
            copies_fresh: false,
        }
    }

    /// The histories or outputs were changed outside this split's evaluation (a force
    /// evaluation whose histories were put back, the serial loop): the next evaluation copies
    /// them again.
    pub(in crate::sim) fn invalidate_copies(&mut self) {
        self.copies_fresh = false;
    }

    /// The grain bounds of the threads' ranges: thread t's grains are
    /// `grain_bounds()[t]..grain_bounds()[t + 1]`.
    pub(in crate::sim) fn grain_bounds(&self) -> &[usize] {
        &self.grain_bounds
    }

    /// Whether this split was made for `threads` threads.
    pub(in crate::sim) fn is_for(&self, threads: usize) -> bool {
        self.requested == threads
    }

    /// Evaluate every pair of `run` (all the pairs): histories and outputs updated, `forces` and
    /// `torques` (per grain) set (cleared first unless `cleared` says they are zero),
    /// `block_sums` (per block) filled; the same bits as the serial path.
    pub(super) fn evaluate(
        &mut self,
        isa: Isa,
        inputs: &ForceInputs,
        run: PairRun,
        block_sums: &mut [BlockSum],
        forces: &mut [DVec3],
        torques: &mut [DVec3],
        cleared: bool,
    ) {
        let PairRun {
            pairs,
            constants,
            histories,
            outputs,
        } = run;
        // The cross sets' copies of the histories, when they may differ from them.
        if !self.copies_fresh {
            for set in &mut self.cross {
                for (x, &p) in set.index.iter().enumerate() {
                    set.histories[x] = histories[p as usize];
                    set.outputs[x] = outputs[p as usize];
                }
            }
            self.copies_fresh = true;
        }
        debug_assert!(self.cross.iter().all(|set| {
            set.index.iter().enumerate().all(|(x, &p)| {
                same_bits(
                    (&set.histories[x], &set.outputs[x]),
                    (&histories[p as usize], &outputs[p as usize]),
                )
            })
        }));
        // Each thread its cross set and its range: its pieces of every per-pair and per-grain
        // array.
        let t_count = self.pair_bounds.len() - 1;
        let mut pieces = Vec::with_capacity(t_count);
        let (mut h_rest, mut o_rest, mut b_rest) = (histories, outputs, block_sums);
        let (mut f_rest, mut t_rest) = (forces, torques);
        let mut sets = self.cross.iter_mut();
        for t in 0..t_count {
            let (p0, p1) = (self.pair_bounds[t], self.pair_bounds[t + 1]);
            let (g0, g1) = (self.grain_bounds[t], self.grain_bounds[t + 1]);
            let (h, hr) = h_rest.split_at_mut(p1 - p0);
            let (o, or) = o_rest.split_at_mut(p1 - p0);
            let (b, br) = b_rest.split_at_mut((p1 - p0).div_ceil(STRESS_BLOCK));
            let (f, fr) = f_rest.split_at_mut(g1 - g0);
            let (tq, tr) = t_rest.split_at_mut(g1 - g0);
            (h_rest, o_rest, b_rest, f_rest, t_rest) = (hr, or, br, fr, tr);
            let own = PairRun::new(&pairs[p0..p1], &constants[p0..p1], h, o);
            let set = sets.next().expect("one cross set per thread");
            pieces.push((t, own, b, f, tq, set));
        }
        let shared = Shared { isa, inputs, pairs };
        let (before, after, grain_bounds) = (&self.before, &self.after, &self.grain_bounds);
        pieces.into_par_iter().for_each(|(t, own, b, f, tq, set)| {
            let mine = Mine {
                first: grain_bounds[t],
                before: &before[t],
                after: &after[t],
            };
            if !cleared {
                f.fill(DVec3::ZERO);
                tq.fill(DVec3::ZERO);
            }
            thread(&shared, mine, set, own, b, f, tq)
        });
    }
}

/// The cost of a grain's per-grain passes (kicks, drift, rebuild test) in a step, in pairs of
/// the force loop: 1.25 µs per 100 grains against 3.1–3.4 µs per 100 pairs (serial step of
/// the jammed N = 4000 and 32 000 states, 2026-12-18).
const GRAIN_COST: f64 = 0.4;

/// A thread's grains (from `first` on) and the terms they take from other ranges.
struct Mine<'a> {
    first: usize,
    before: &'a [(u32, u32, u32)],
    after: &'a [(u32, u32, u32)],
}

/// One thread's part (its cross set, its pairs `own`, their blocks' sums, its grains' forces
/// and torques): the cross pairs it needs, on its copies, then its grains' forces from the
/// cross pairs before its range, its blocks, and the cross pairs after its range.
fn thread(
    shared: &Shared,
    mine: Mine,
    set: &mut CrossSet,
    own: PairRun,
    block_sums: &mut [BlockSum],
    forces: &mut [DVec3],
    torques: &mut [DVec3],
) {
    {
        let CrossSet {
            pairs,
            constants,
            histories,
            outputs,
            slots,
            ..
        } = &mut *set;
        slots.fill(PairForce::OPEN);
        let run = PairRun::new(pairs, constants, histories, outputs);
        for (block, slots) in run.blocks().zip(slots.chunks_mut(STRESS_BLOCK)) {
            // The blocks' sums are not kept: the stress comes from the pairs' own blocks.
            run_block(shared.isa, shared.inputs, block, &mut Slots { slots });
        }
    }
    let rot = shared.inputs.rot;
    add_cross(
        set,
        mine.before,
        shared.pairs,
        rot,
        mine.first,
        forces,
        torques,
    );
    let mut sink = Owned {
        forces: &mut *forces,
        torques: &mut *torques,
        first: mine.first,
        rot,
    };
    for (block, sum) in own.blocks().zip(block_sums.iter_mut()) {
        *sum = run_block(shared.isa, shared.inputs, block, &mut sink);
    }
    add_cross(
        set,
        mine.after,
        shared.pairs,
        rot,
        mine.first,
        forces,
        torques,
    );
}

/// Add the slots of the cross terms `terms` ((grain, pair, slot), in order) to the forces and
/// torques of the grains from `g0` on, as the serial loop adds each pair's force and torque to
/// that grain. An open pair's slot holds −0, which changes no sum, except in the subtraction
/// on the first grain (−(−0) would turn a −0 sum into +0), which therefore looks at whether
/// the pair is closed.
fn add_cross(
    set: &CrossSet,
    terms: &[(u32, u32, u32)],
    pairs: &[[u32; 2]],
    rot: bool,
    g0: usize,
    forces: &mut [DVec3],
    torques: &mut [DVec3],
) {
    for &(g, p, x) in terms {
        let (g, p, x) = (g as usize, p as usize, x as usize);
        let (f, tq) = (&mut forces[g - g0], &mut torques[g - g0]);
        let slot = &set.slots[x];
        if pairs[p][1] as usize == g {
            *f += slot.force;
            if rot {
                *tq += slot.torque_j;
            }
        } else {
            if set.outputs[x].active {
                *f -= slot.force;
            }
            if rot {
                *tq += slot.torque_i;
            }
        }
    }
}

/// What every thread reads: the build, the inputs and all the pairs.
struct Shared<'a, 'b> {
    isa: Isa,
    inputs: &'a ForceInputs<'b>,
    pairs: &'a [[u32; 2]],
}

/// A thread's sink: the contributions to its own grains (from `first` on), added at once as
/// the serial loop adds them; the sides on other threads' grains come through the cross slots.
struct Owned<'a> {
    forces: &'a mut [DVec3],
    torques: &'a mut [DVec3],
    first: usize,
    rot: bool,
}

impl Sink for Owned<'_> {
    #[inline(always)]
    fn put(&mut self, _local: usize, p: [u32; 2], c: &super::Contribution) {
        let (i, j) = (
            (p[0] as usize).wrapping_sub(self.first),
            (p[1] as usize).wrapping_sub(self.first),
        );
        let n = self.forces.len();
        let torques = &mut self.torques[..n];
        if i < n {
            self.forces[i] -= c.force;
            if self.rot {
                torques[i] += c.torque_i;
            }
        }
        if j < n {
            self.forces[j] += c.force;
            if self.rot {
                torques[j] += c.torque_j;
            }
        }
    }
    #[inline(always)]
    fn opened(&mut self, _local: usize) {}
    #[inline(always)]
    fn prefetch(&self, with: super::Prefetch, grain: usize) {
        // Another thread's grain is out of both slices (its side goes through the cross slots).
        let local = grain.wrapping_sub(self.first);
        with.element(self.forces, local);
        if self.rot {
            with.element(self.torques, local);
        }
    }
}

/// Whether two (history, output) pairs hold the same bits (NaN included).
fn same_bits(a: (&ContactHistory, &PairOut), b: (&ContactHistory, &PairOut)) -> bool {
    let f = |(h, o): (&ContactHistory, &PairOut)| {
        (
            [
                h.tangential_force.x,
                h.tangential_force.y,
                h.tangential_force.z,
                h.deflection,
                o.normal_force,
            ]
            .map(f64::to_bits),
            o.active,
            o.sliding,
        )
    };
    f(a) == f(b)
}
