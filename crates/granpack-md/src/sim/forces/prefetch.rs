//! Software prefetch of the far grain of a pair some pairs ahead of the force loop.
//!
//! The pairs are ordered by their first grain, whose records the loop reads in sequence (the
//! hardware prefetcher follows them); the second grain's records are read where the pair list
//! sends the loop, which in Morton order is mostly near but, across the curve's jumps, anywhere
//! in the arrays. Above the last-level cache those reads wait on memory, and a plain load
//! issued early cannot hide them (it holds its place in the reorder buffer until it arrives);
//! a prefetch instruction retires at once. It changes no value, so every result is the same
//! bit for bit with or without it.

/// Pairs between the one whose far grain is prefetched and the one being evaluated: about a
/// memory latency of the loop's work, and as good as 8, 32 or 64 at N = 10⁶ (the measurements:
/// `docs/md-performance.md`, "Prefetch of the far grain").
pub(super) const AHEAD: usize = 16;

/// A prefetch instruction, where the CPU has one (`prefetcht0`, baseline on x86-64) and the
/// safe wrapper of `pulp` provides it; elsewhere it does nothing.
#[derive(Debug, Clone, Copy)]
pub(super) struct Prefetch {
    #[cfg(target_arch = "x86_64")]
    sse: Option<pulp::core_arch::x86::Sse>,
}

impl Prefetch {
    /// The prefetch of this CPU.
    pub(super) fn detect() -> Self {
        Self {
            #[cfg(target_arch = "x86_64")]
            sse: pulp::core_arch::x86::Sse::try_new(),
        }
    }

    /// Bring the cache line holding the start of `slice[index]` towards the core (nothing if
    /// `index` is out of bounds: only an address inside the slice is formed).
    #[inline(always)]
    pub(super) fn element<T>(self, slice: &[T], index: usize) {
        #[cfg(target_arch = "x86_64")]
        if let (Some(sse), Some(item)) = (self.sse, slice.get(index)) {
            use std::arch::x86_64::_MM_HINT_T0;
            sse._mm_prefetch::<_MM_HINT_T0>(std::ptr::from_ref(item).cast::<i8>());
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (slice, index);
    }
}
