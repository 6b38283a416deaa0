//! The sort of the accepted pairs into `(i, j)` order: two counting passes (by `j`, then stably
//! by `i`), over the whole list or one task's range of first indices.

use super::*;

/// The accepted pairs of a search, each stored as `id_j << 32 | id_i` (in either order).
pub(crate) struct Found<'a> {
    pub raw: &'a [u64],
}

/// A set of pairs that can be walked (twice) by [`sort_range`].
pub(crate) trait Pairs {
    /// Call `f(i, j)` with `i < j` for every pair, in any order.
    fn each(&self, f: impl FnMut(u32, u32));
}

impl Pairs for Found<'_> {
    #[inline(always)]
    fn each(&self, mut f: impl FnMut(u32, u32)) {
        for &v in self.raw {
            let [i, j] = unpack(v);
            f(i, j);
        }
    }
}

/// The pairs `[i, j]` found by every task whose first index belongs to task `u`.
pub(crate) struct Buckets<'a> {
    /// `[t · tasks + u]`
    pub all: &'a [Vec<[u32; 2]>],
    pub tasks: usize,
    pub u: usize,
}

impl Pairs for Buckets<'_> {
    #[inline(always)]
    fn each(&self, mut f: impl FnMut(u32, u32)) {
        for t in 0..self.tasks {
            for p in &self.all[t * self.tasks + self.u] {
                f(p[0], p[1]);
            }
        }
    }
}

/// Sort the pairs whose first index lies in `lo..lo + starts.len()` into `out` (which receives
/// exactly those pairs, `out[0]` being global slot `base`) by `(i, j)`, as [`sort_lsd`] does:
/// counts by `i` and by `j` (every `j` lies in `lo..lo + by_j.len()`), a scatter by `j` into
/// `tmp`, then a stable scatter by `i`. `pairs` holds exactly these pairs, in any order. On
/// return `starts[i − lo]` is the global offset of grain `i`'s first pair.
#[inline(never)]
pub(crate) fn sort_range(
    pairs: &impl Pairs,
    lo: usize,
    base: usize,
    starts: &mut [u32],
    cursor: &mut [u32],
    by_j: &mut [u32],
    tmp: &mut [[u32; 2]],
    out: &mut [[u32; 2]],
) {
    starts.fill(0);
    by_j.fill(0);
    pairs.each(|i, j| {
        starts[i as usize - lo] += 1;
        by_j[j as usize - lo] += 1;
    });
    let mut running = base as u32;
    for (s, c) in starts.iter_mut().zip(cursor.iter_mut()) {
        let n = *s;
        *s = running;
        *c = running;
        running += n;
    }
    let mut run = 0u32;
    for c in by_j.iter_mut() {
        let n = *c;
        *c = run;
        run += n;
    }
    pairs.each(|i, j| {
        let c = &mut by_j[j as usize - lo];
        tmp[*c as usize] = [i, j];
        *c += 1;
    });
    for &p in tmp.iter() {
        let c = &mut cursor[p[0] as usize - lo];
        out[*c as usize - base] = p;
        *c += 1;
    }
}

/// The serial sort of the pairs `found` into `out` by `(i, j)`, branch-free: the pairs are
/// counted by first index (`starts`, zeroed, turned into the offsets of each grain's pairs) and
/// by second index (`by_j`, zeroed, then used as cursors), scattered by `j` into `tmp`, then
/// stably by `i`.
#[inline(never)]
pub(crate) fn sort_lsd(
    found: &Found,
    starts: &mut [u32],
    cursor: &mut [u32],
    by_j: &mut [u32],
    tmp: &mut [[u32; 2]],
    out: &mut [[u32; 2]],
) {
    found.each(|i, j| {
        starts[i as usize] += 1;
        by_j[j as usize] += 1;
    });
    let mut run = 0u32;
    for (s, c) in starts.iter_mut().zip(cursor.iter_mut()) {
        let n = *s;
        *s = run;
        *c = run;
        run += n;
    }
    let mut run = 0u32;
    for c in by_j.iter_mut() {
        let n = *c;
        *c = run;
        run += n;
    }
    found.each(|i, j| {
        let c = &mut by_j[j as usize];
        tmp[*c as usize] = [i, j];
        *c += 1;
    });
    for &p in tmp.iter() {
        let c = &mut cursor[p[0] as usize];
        out[*c as usize] = p;
        *c += 1;
    }
}
