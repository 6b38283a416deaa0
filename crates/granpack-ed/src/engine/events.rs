//! Event prediction and processing: lazy flights, the pair times of growing spheres, elastic
//! collisions and the rebuild of a grain's shell when it leaves it.

use super::*;
use std::hint::select_unpredictable;

/// Keep the earliest and the runner-up of the pair times seen so far (times as bit patterns,
/// which order like the non-negative times; a strictly earlier time wins, so ties go to the
/// first in list order), without data-dependent branches.
#[inline(always)]
fn rank(best: &mut u64, who: &mut u32, t2: &mut u64, who2: &mut u32, t: u64, j: u32) {
    let (lt1, lt2) = (t < *best, t < *t2);
    *who2 = select_unpredictable(lt1, *who, select_unpredictable(lt2, j, *who2));
    *who = select_unpredictable(lt1, j, *who);
    *t2 = (*t2).min(t.max(*best));
    *best = (*best).min(t);
}

impl Collider {
    /// Radius scale s at time t.
    #[inline(always)]
    pub(crate) fn scale_at(&self, t: f64) -> f64 {
        self.s_ref + self.rate * (t - self.t_ref)
    }

    #[inline(always)]
    pub(crate) fn advance(&mut self, i: usize) {
        let now = self.now;
        let gi = self.g[i];
        // Displacements between two events of a grain stay within its shell (< L), where
        // `Cell::wrap` takes one compare-and-add per axis.
        self.g[i].r = self.cell.wrap(gi.r + gi.v * (now - gi.t));
        self.g[i].t = now;
    }

    /// Predict grain i's next event from the current time and schedule it.
    #[inline]
    pub(crate) fn predict(&mut self, i: usize) {
        if self.rate == 0.0 {
            self.predict_impl::<false>(i)
        } else {
            self.predict_impl::<true>(i)
        }
    }

    #[inline(always)]
    pub(crate) fn predict_impl<const GROW: bool>(&mut self, i: usize) {
        let now = self.now;
        let gi = self.g[i];
        let ri = gi.r + gi.v * (now - gi.t);
        let inv_len = self.inv_len;
        // Shell exit: |p + v τ| = δ with p the offset from the list centre.
        let p = self.cell.branch_by_inverse(ri - self.center[i].c, inv_len);
        let room = self.delta * self.delta - p.length_squared();
        let best = if room <= 0.0 {
            0.0
        } else {
            let pv = p.dot(gi.v);
            let den = pv + (pv * pv + gi.v.length_squared() * room).sqrt();
            if den > 0.0 { room / den } else { f64::INFINITY }
        };
        let mut who = EXIT;
        // Times ≥ 0 (and +∞) order like their bit patterns: integer min/compare, no branches.
        let mut best = best.to_bits();
        let mut t2 = f64::INFINITY.to_bits();
        let mut who2 = NONE;
        let s = self.scale_at(now);
        let rate = self.rate;
        let base = i * self.cap;
        let l = self.nb_len[i] as usize;
        let list = &self.nb[base..base + l];
        // Pair times in blocks of LANES neighbours, lane by lane with the same operations as
        // `pair_time_bits` (so that the compiler can use packed SSE2 arithmetic: the packed
        // square root and division round exactly like the scalar ones), then chosen in list
        // order exactly as one by one.
        let mut blocks = list.chunks_exact(LANES);
        for js in blocks.by_ref() {
            let ts = self.block_times::<GROW>(js, now, ri, gi.v, gi.rad, s, rate);
            for (&j, &t) in js.iter().zip(&ts) {
                rank(&mut best, &mut who, &mut t2, &mut who2, t, j);
            }
        }
        for &j in blocks.remainder() {
            let gj = &self.g[j as usize];
            let d = self
                .cell
                .branch_by_inverse(gj.r + gj.v * (now - gj.t) - ri, inv_len);
            let rs = gi.rad + gj.rad;
            let t = pair_time_bits::<GROW>(d, gj.v - gi.v, rs * s, rs * rate);
            rank(&mut best, &mut who, &mut t2, &mut who2, t, j);
        }
        let (best, t2) = (f64::from_bits(best), f64::from_bits(t2));
        self.partner[i] = who;
        if who != EXIT {
            self.pcount[i] = self.count[who as usize];
        }
        let c2 = if who2 < NONE {
            self.count[who2 as usize]
        } else {
            0
        };
        self.second[i] = (now + t2, who2, c2);
        self.cal.set(i, now + best);
    }

    /// [`pair_time_bits`] of grain i (position `ri` at `now`, velocity `vi`, full radius
    /// `radi`) with each grain of `js`, computed lane by lane: every lane performs exactly the
    /// scalar sequence of IEEE operations (no fused multiply-add: Rust never contracts).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn block_times<const GROW: bool>(
        &self,
        js: &[u32],
        now: f64,
        ri: DVec3,
        vi: DVec3,
        radi: f64,
        s: f64,
        rate: f64,
    ) -> [u64; LANES] {
        let inv = self.inv_len;
        let mut x = [[0.0f64; LANES]; 8];
        for (k, &j) in js.iter().enumerate() {
            let gj = &self.g[j as usize];
            x[0][k] = gj.r.x;
            x[1][k] = gj.r.y;
            x[2][k] = gj.r.z;
            x[3][k] = gj.t;
            x[4][k] = gj.v.x;
            x[5][k] = gj.v.y;
            x[6][k] = gj.v.z;
            x[7][k] = gj.rad;
        }
        let mut out = [0u64; LANES];
        let mut root = [0.0f64; LANES];
        let mut f0s = [0.0f64; LANES];
        let mut bs = [0.0f64; LANES];
        let mut as_ = [0.0f64; LANES];
        let mut discs = [0.0f64; LANES];
        for k in 0..LANES {
            let dt = now - x[3][k];
            let (vx, vy, vz) = (x[4][k], x[5][k], x[6][k]);
            let dx0 = (x[0][k] + vx * dt) - ri.x;
            let dy0 = (x[1][k] + vy * dt) - ri.y;
            let dz0 = (x[2][k] + vz * dt) - ri.z;
            let d = self.cell.branch_by_inverse(DVec3::new(dx0, dy0, dz0), inv);
            let (dx, dy, dz) = (d.x, d.y, d.z);
            let (ux, uy, uz) = (vx - vi.x, vy - vi.y, vz - vi.z);
            let rs = radi + x[7][k];
            let sig = rs * s;
            let sigp = rs * rate;
            let dv = dx * ux + dy * uy + dz * uz;
            let vv = ux * ux + uy * uy + uz * uz;
            let (b, a) = if GROW {
                (dv - sig * sigp, vv - sigp * sigp)
            } else {
                (dv, vv)
            };
            let f0 = (dx * dx + dy * dy + dz * dz) - sig * sig;
            let disc = b * b - a * f0;
            root[k] = f0 / (disc.max(0.0).sqrt() - b);
            f0s[k] = f0;
            bs[k] = b;
            as_[k] = a;
            discs[k] = disc;
        }
        for k in 0..LANES {
            // All-ones if the sign bit is set (x < 0 or −0), by an arithmetic shift: masks
            // rather than comparisons, which the compiler would turn into branches.
            let m = |x: f64| ((x.to_bits() as i64) >> 63) as u64;
            let (mf0, mb, ma, md) = (m(f0s[k]), m(bs[k]), m(as_[k]), m(discs[k]));
            let m_hit = !mf0 & (mb | ma) & !md;
            let m_now = mf0 & mb;
            out[k] = ((root[k].to_bits() & m_hit) | (f64::INFINITY.to_bits() & !m_hit)) & !m_now;
        }
        out
    }

    /// Grain i's best prediction went stale: fall back on the runner-up of its last full
    /// prediction if that is still valid (every other pair owned by i was predicted later, and
    /// pairs whose partner moved since are owned by that partner), else predict afresh.
    #[inline(always)]
    pub(crate) fn repredict_stale(&mut self, i: usize) {
        let (t2, who2, c2) = self.second[i];
        if who2 == EXIT || (who2 < NONE && self.count[who2 as usize] == c2) {
            self.partner[i] = who2;
            self.pcount[i] = c2;
            self.second[i] = (f64::INFINITY, NONE, 0);
            self.cal.set(i, t2);
        } else {
            self.predict(i);
        }
    }

    pub(crate) fn predict_all(&mut self) {
        for i in 0..self.g.len() {
            self.predict(i);
        }
    }

    #[inline]
    pub(crate) fn collide(&mut self, i: usize, j: usize) {
        self.advance(i);
        self.advance(j);
        let (gi, gj) = (self.g[i], self.g[j]);
        let d = self.cell.branch_by_inverse(gj.r - gi.r, self.inv_len);
        let rs = gi.rad + gj.rad;
        let sig = rs * self.scale_at(self.now);
        let sigp = rs * self.rate;
        let n = d / d.length();
        let u = (gj.v - gi.v).dot(n);
        let (wi, wj) = (self.inv_mass[i], self.inv_mass[j]);
        // Elastic in the frame of the growing surfaces: u' − σ' = −(u − σ').
        let imp = (2.0 * (sigp - u) / (wi + wj)).max(0.0);
        self.g[i].v = gi.v - n * (imp * wi);
        self.g[j].v = gj.v + n * (imp * wj);
        self.count[i] = self.count[i].wrapping_add(1);
        self.count[j] = self.count[j].wrapping_add(1);
        self.collisions += 1;
        self.virial += sig * imp;
    }

    #[inline]
    pub(crate) fn rebuild(&mut self, i: usize) {
        self.advance(i);
        self.rebuilds += 1;
        self.center[i].c = self.g[i].r;
        let h = self.cell_of(self.center[i].c);
        if h != self.home[i] {
            self.unlink(i);
            self.insert(i, h);
        }
        for k in 0..self.nb_len[i] as usize {
            self.remove_from_partner(i, k);
        }
        self.nb_len[i] = 0;
        // Candidates are gathered first (the cell walk borrows self immutably).
        let ci = self.center[i].c;
        let ri = self.g[i].rad + 2.0 * self.delta;
        let inv_len = self.inv_len;
        let mut found = [0u32; 128];
        let mut nf = 0usize;
        let mut overflow = false;
        self.for_candidates(i, |j| {
            if nf == found.len() {
                overflow = true;
                return;
            }
            let cj = self.center[j];
            let d = self.cell.branch_by_inverse(cj.c - ci, inv_len);
            let cut = ri + cj.rad;
            // Branch-free append: write always, advance only when inside the cutoff.
            found[nf] = j as u32;
            nf += usize::from(d.length_squared() < cut * cut);
        });
        if overflow {
            self.rebuild_slow(i);
            return;
        }
        for &j in &found[..nf] {
            self.push_pair(i, j as usize);
        }
    }

    #[cold]
    pub(crate) fn rebuild_slow(&mut self, i: usize) {
        let mut found = Vec::new();
        self.for_candidates(i, |j| {
            if self.listed(i, j) {
                found.push(j as u32);
            }
        });
        for j in found {
            self.push_pair(i, j as usize);
        }
    }
}
