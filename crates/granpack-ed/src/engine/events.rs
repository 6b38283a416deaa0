//! Event prediction and processing: lazy flights, the pair times of growing spheres, elastic
//! collisions and the rebuild of a grain's shell when it leaves it.

use super::*;

impl Collider {
    /// Radius scale s at time t.
    #[inline(always)]
    pub(crate) fn scale_at(&self, t: f64) -> f64 {
        self.s_ref + self.rate * (t - self.t_ref)
    }

    #[inline(always)]
    pub(crate) fn advance(&mut self, i: usize) {
        let now = self.now;
        let gi = &mut self.g[i];
        let r = gi.r + gi.v * (now - gi.t);
        gi.r = DVec3::new(
            wrap1(r.x, self.len.x),
            wrap1(r.y, self.len.y),
            wrap1(r.z, self.len.z),
        );
        gi.t = now;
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
        let (len, inv_len) = (self.len, self.inv_len);
        // Shell exit: |p + v τ| = δ with p the offset from the list centre.
        let p = min_image(ri - self.center[i], len, inv_len);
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
        for &j in &self.nb[base..base + l] {
            let gj = &self.g[j as usize];
            let d = min_image(gj.r + gj.v * (now - gj.t) - ri, len, inv_len);
            let rs = gi.rad + gj.rad;
            let t = pair_time_bits::<GROW>(d, gj.v - gi.v, rs * s, rs * rate);
            let (lt1, lt2) = (t < best, t < t2);
            let m1 = u32::from(lt1).wrapping_neg();
            let m2 = u32::from(lt2 & !lt1).wrapping_neg();
            who2 = (who & m1) | (j & m2) | (who2 & !(m1 | m2));
            who = (j & m1) | (who & !m1);
            t2 = t2.min(t.max(best));
            best = best.min(t);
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

    /// Grain i's best prediction went stale: fall back on the runner-up of its last full
    /// prediction if that is still valid (every other pair owned by i was predicted later, and
    /// pairs whose partner moved since are owned by that partner), else predict afresh.
    #[inline]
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

    pub(crate) fn collide(&mut self, i: usize, j: usize) {
        self.advance(i);
        self.advance(j);
        let (gi, gj) = (self.g[i], self.g[j]);
        let d = min_image(gj.r - gi.r, self.len, self.inv_len);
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

    pub(crate) fn rebuild(&mut self, i: usize) {
        self.advance(i);
        self.rebuilds += 1;
        self.center[i] = self.g[i].r;
        let h = self.cell_of(self.center[i]);
        if h != self.home[i] {
            self.unlink(i);
            self.insert(i, h);
        }
        let base = i * self.cap;
        for k in 0..self.nb_len[i] as usize {
            let j = self.nb[base + k] as usize;
            self.remove_nb(j, i as u32);
        }
        self.nb_len[i] = 0;
        // Candidates are gathered first (the cell walk borrows self immutably).
        let ci = self.center[i];
        let ri = self.g[i].rad + 2.0 * self.delta;
        let (len, inv_len) = (self.len, self.inv_len);
        let mut found = [0u32; 128];
        let mut nf = 0usize;
        let mut overflow = false;
        self.for_candidates(i, |j| {
            if nf == found.len() {
                overflow = true;
                return;
            }
            let d = min_image(self.center[j] - ci, len, inv_len);
            let cut = ri + self.g[j].rad;
            // Branch-free append: write always, advance only when inside the cutoff.
            found[nf] = j as u32;
            nf += usize::from(d.length_squared() < cut * cut);
        });
        if overflow {
            self.rebuild_slow(i);
            return;
        }
        for &j in &found[..nf] {
            self.push_nb(i, j);
            self.push_nb(j as usize, i as u32);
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
            self.push_nb(i, j);
            self.push_nb(j as usize, i as u32);
        }
    }
}
