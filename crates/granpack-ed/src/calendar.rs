//! The event calendar: a complete binary tournament tree over the grains' next-event times.
//!
//! Every grain owns exactly one leaf holding the time of its next scheduled event; each internal
//! node holds the earlier of its two children. Rescheduling a grain rewrites its leaf and the
//! `log2 N` nodes above it (no allocation, no stale entries, branch-light); the earliest event is
//! always at the root. Ties resolve towards the lower grain index, so runs are deterministic.

/// Tournament tree of `(time, grain)` pairs.
#[derive(Debug, Clone)]
pub(crate) struct Calendar {
    /// Number of leaves (a power of two ≥ number of grains).
    leaves: usize,
    /// Node times; node 1 is the root, leaves are `leaves..2*leaves`.
    time: Vec<f64>,
    /// Grain index of the earliest event below each node.
    who: Vec<u32>,
}

impl Calendar {
    /// A calendar for `n` grains, every event at `+∞`.
    pub(crate) fn new(n: usize) -> Self {
        let leaves = n.max(2).next_power_of_two();
        let mut who = vec![0u32; 2 * leaves];
        for i in 0..leaves {
            who[leaves + i] = i as u32;
        }
        for k in (1..leaves).rev() {
            who[k] = who[2 * k];
        }
        Self {
            leaves,
            time: vec![f64::INFINITY; 2 * leaves],
            who,
        }
    }

    /// Schedule grain `i`'s next event at time `t` (replacing the previous one).
    #[inline]
    pub(crate) fn set(&mut self, i: usize, t: f64) {
        // Indices are masked with `len − 1` (len a power of two): always in bounds, so the
        // compiler drops the bounds checks from this hot loop.
        let mask = self.time.len() - 1;
        debug_assert!(self.time.len().is_power_of_two() && self.who.len() == self.time.len());
        let time = &mut self.time[..=mask];
        let who = &mut self.who[..=mask];
        let mut k = (self.leaves + i) & mask;
        time[k] = t;
        while k > 1 {
            let left = k & !1;
            // Branch-free: the comparison outcome is unpredictable.
            let pick = (left + usize::from(time[(left + 1) & mask] < time[left & mask])) & mask;
            let parent = (k >> 1) & mask;
            let (tp, wp) = (time[pick], who[pick]);
            // Unchanged node: nothing above it changes either.
            if tp.to_bits() == time[parent].to_bits() && wp == who[parent] {
                break;
            }
            time[parent] = tp;
            who[parent] = wp;
            k = parent;
        }
    }

    /// The earliest event: `(time, grain)`.
    #[inline]
    pub(crate) fn first(&self) -> (f64, usize) {
        (self.time[1], self.who[1] as usize)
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
            let v = rng.uniform();
            t[i] = v;
            c.set(i, v);
            let (tm, im) = c.first();
            let best = t.iter().cloned().fold(f64::INFINITY, f64::min);
            assert_eq!(tm, best);
            assert_eq!(t[im], best);
        }
    }
}
