//! The neighbour shells of the collider: the cell grid, the candidate search and the per-grain
//! neighbour lists (built, grown and pruned as grains move).

use super::*;

impl Collider {
    pub(crate) fn cell_of(&self, p: DVec3) -> u32 {
        if self.brute {
            return 0;
        }
        let f = |x: f64, l: f64, d: usize| (((x / l) * d as f64) as usize).min(d - 1);
        let (a, b, c) = (
            f(p.x, self.len.x, self.dims[0]),
            f(p.y, self.len.y, self.dims[1]),
            f(p.z, self.len.z, self.dims[2]),
        );
        ((a * self.dims[1] + b) * self.dims[2] + c) as u32
    }

    pub(crate) fn insert(&mut self, i: usize, h: u32) {
        self.home[i] = h;
        let old = self.head[h as usize];
        self.next[i] = old;
        self.prev[i] = NIL;
        if old != NIL {
            self.prev[old as usize] = i as u32;
        }
        self.head[h as usize] = i as u32;
    }

    pub(crate) fn unlink(&mut self, i: usize) {
        let (p, nx) = (self.prev[i], self.next[i]);
        if p != NIL {
            self.next[p as usize] = nx;
        } else {
            self.head[self.home[i] as usize] = nx;
        }
        if nx != NIL {
            self.prev[nx as usize] = p;
        }
    }

    /// Calls `f(j)` for every grain j ≠ i whose list centre is in a cell neighbouring i's.
    #[inline]
    pub(crate) fn for_candidates(&self, i: usize, mut f: impl FnMut(usize)) {
        if self.brute {
            for j in 0..self.g.len() {
                if j != i {
                    f(j);
                }
            }
            return;
        }
        let h = self.home[i] as usize;
        let [dx, dy, dz] = self.dims;
        let (a, b, c) = (h / (dy * dz), (h / dz) % dy, h % dz);
        for oa in [dx - 1, 0, 1] {
            let aa = (a + oa) % dx;
            for ob in [dy - 1, 0, 1] {
                let bb = (b + ob) % dy;
                for oc in [dz - 1, 0, 1] {
                    let cc = (c + oc) % dz;
                    let mut j = self.head[(aa * dy + bb) * dz + cc];
                    while j != NIL {
                        if j as usize != i {
                            f(j as usize);
                        }
                        j = self.next[j as usize];
                    }
                }
            }
        }
    }

    pub(crate) fn listed(&self, i: usize, j: usize) -> bool {
        let d = min_image(self.center[j] - self.center[i], self.len, self.inv_len);
        let cut = self.g[i].rad + self.g[j].rad + 2.0 * self.delta;
        d.length_squared() < cut * cut
    }

    pub(crate) fn build_all_lists(&mut self, tol: f64) -> Result<(), EdError> {
        let n = self.g.len();
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        for i in 0..n {
            self.for_candidates(i, |j| {
                if j > i && self.listed(i, j) {
                    pairs.push((i as u32, j as u32));
                }
            });
        }
        // Overlap check on every pair within reach, before anything moves.
        let s = self.s_ref;
        let mut worst: Option<(usize, usize, f64, f64)> = None;
        for &(i, j) in &pairs {
            let (i, j) = (i as usize, j as usize);
            let d = min_image(self.g[j].r - self.g[i].r, self.len, self.inv_len).length();
            let sig = (self.g[i].rad + self.g[j].rad) * s;
            if d < sig * (1.0 - tol) && worst.is_none_or(|w| sig - d > w.3 - w.2) {
                worst = Some((i, j, d, sig));
            }
        }
        if let Some((i, j, d, sig)) = worst {
            return Err(EdError::Overlap {
                i,
                j,
                distance: d,
                contact: sig,
                relative: (sig - d) / sig,
            });
        }
        let mut deg = vec![0u32; n];
        for &(i, j) in &pairs {
            deg[i as usize] += 1;
            deg[j as usize] += 1;
        }
        let maxdeg = deg.iter().cloned().max().unwrap_or(0) as usize;
        self.cap = (maxdeg + maxdeg / 2 + 8).max(16);
        self.nb = vec![0; n * self.cap];
        for &(i, j) in &pairs {
            self.push_nb(i as usize, j);
            self.push_nb(j as usize, i);
        }
        Ok(())
    }

    #[inline]
    pub(crate) fn push_nb(&mut self, i: usize, j: u32) {
        let l = self.nb_len[i] as usize;
        if l == self.cap {
            self.grow_lists();
        }
        self.nb[i * self.cap + l] = j;
        self.nb_len[i] = l as u32 + 1;
    }

    #[cold]
    pub(crate) fn grow_lists(&mut self) {
        let n = self.g.len();
        let cap = 2 * self.cap;
        let mut nb = vec![0u32; n * cap];
        for i in 0..n {
            let l = self.nb_len[i] as usize;
            nb[i * cap..i * cap + l].copy_from_slice(&self.nb[i * self.cap..i * self.cap + l]);
        }
        self.nb = nb;
        self.cap = cap;
    }

    pub(crate) fn remove_nb(&mut self, j: usize, i: u32) {
        let base = j * self.cap;
        let l = self.nb_len[j] as usize;
        let list = &mut self.nb[base..base + l];
        // Branch-free search (the position is unpredictable); lists are short.
        let mut at = usize::MAX;
        for (k, &x) in list.iter().enumerate() {
            at = if x == i { k } else { at };
        }
        debug_assert!(at != usize::MAX, "neighbour lists out of symmetry");
        if at != usize::MAX {
            list[at] = list[l - 1];
            self.nb_len[j] = l as u32 - 1;
        }
    }
}
