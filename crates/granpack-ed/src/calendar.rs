//! The event calendar: a complete 4-ary tournament tree over the grains' next-event times.
//!
//! Every grain owns exactly one leaf holding the time of its next scheduled event; each internal
//! node holds the earliest of its four children. Rescheduling a grain rewrites its leaf and the
//! `log4 N` nodes above it (no allocation, no stale entries, branch-light; the four children of
//! a node are contiguous, one cache line); the earliest event is always at the root. Ties
//! resolve towards the lower grain index (the leftmost leaf), so runs are deterministic: the
//! root is the same (time, grain) as the binary tree's of earlier versions.

/// Children per node.
const ARITY: usize = 4;

/// Tournament tree of `(time, grain)` pairs.
#[derive(Debug, Clone)]
pub(crate) struct Calendar {
    /// Index of the first leaf; node p has children `ARITY p + 1 ..= ARITY p + ARITY`, the root
    /// is node 0, and storage index = node index + `PAD` (so that sibling groups are aligned).
    first_leaf: usize,
    /// Node times.
    time: Vec<f64>,
    /// Grain index of the earliest event below each node.
    who: Vec<u32>,
}

/// Storage offset: sibling groups start at storage indices divisible by `ARITY`.
const PAD: usize = ARITY - 1;

impl Calendar {
    /// A calendar for `n` grains, every event at `+∞`.
    pub(crate) fn new(n: usize) -> Self {
        let mut leaves = 1;
        let mut first_leaf = 0;
        while leaves < n.max(2) {
            first_leaf += leaves;
            leaves *= ARITY;
        }
        let nodes = first_leaf + leaves;
        let mut who = vec![0u32; nodes + PAD];
        for i in 0..leaves {
            who[PAD + first_leaf + i] = i as u32;
        }
        for p in (0..first_leaf).rev() {
            who[PAD + p] = who[PAD + ARITY * p + 1];
        }
        Self {
            first_leaf,
            time: vec![f64::INFINITY; nodes + PAD],
            who,
        }
    }

    /// Schedule grain `i`'s next event at time `t` (replacing the previous one).
    #[inline]
    pub(crate) fn set(&mut self, i: usize, t: f64) {
        let mut k = self.first_leaf + i;
        self.time[PAD + k] = t;
        while k > 0 {
            let parent = (k - 1) / ARITY;
            let g = PAD + ARITY * parent + 1;
            let (time, who) = (&self.time[g..g + ARITY], &self.who[g..g + ARITY]);
            // Leftmost minimum of the four, branch-free (the outcomes are unpredictable):
            // the right one of a pair wins only if strictly earlier.
            let a = usize::from(time[1] < time[0]);
            let b = 2 + usize::from(time[3] < time[2]);
            let pick = if time[b] < time[a] { b } else { a };
            let (tp, wp) = (time[pick], who[pick]);
            let q = PAD + parent;
            // Unchanged node: nothing above it changes either.
            if tp.to_bits() == self.time[q].to_bits() && wp == self.who[q] {
                break;
            }
            self.time[q] = tp;
            self.who[q] = wp;
            k = parent;
        }
    }

    /// The earliest event: `(time, grain)`.
    #[inline]
    pub(crate) fn first(&self) -> (f64, usize) {
        (self.time[PAD], self.who[PAD] as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use granpack_core::Rng;

    #[test]
    fn root_is_the_minimum_against_brute_force() {
        let n = 37;
        let mut c = Calendar::new(n);
        let mut t = vec![f64::INFINITY; n];
        let mut rng = Rng::new(5);
        for _ in 0..2000 {
            let i = rng.below(n as u64) as usize;
            // Coarse times: many exact ties.
            let v = (rng.uniform() * 8.0).floor();
            t[i] = v;
            c.set(i, v);
            let (tm, im) = c.first();
            let best = t.iter().cloned().fold(f64::INFINITY, f64::min);
            assert_eq!(tm, best);
            assert_eq!(t[im], best);
            // Ties go to the lowest grain index.
            assert_eq!(im, t.iter().position(|x| *x == best).unwrap());
        }
    }
}
