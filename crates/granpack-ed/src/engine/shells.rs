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
        let d = self
            .cell
            .branch_by_inverse(self.center[j].c - self.center[i].c, self.inv_len);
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
            let d = self
                .cell
                .branch_by_inverse(self.g[j].r - self.g[i].r, self.inv_len)
                .length();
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
        self.back = vec![0; n * self.cap];
        for &(i, j) in &pairs {
            self.push_pair(i as usize, j as usize);
        }
        Ok(())
    }

    /// Append j to i's list and i to j's (in that order), with their back-pointers.
    #[inline]
    pub(crate) fn push_pair(&mut self, i: usize, j: usize) {
        let (li, lj) = (self.nb_len[i] as usize, self.nb_len[j] as usize);
        if li == self.cap || lj == self.cap {
            self.grow_lists();
        }
        let cap = self.cap;
        self.nb[i * cap + li] = j as u32;
        self.back[i * cap + li] = lj as u32;
        self.nb_len[i] = li as u32 + 1;
        self.nb[j * cap + lj] = i as u32;
        self.back[j * cap + lj] = li as u32;
        self.nb_len[j] = lj as u32 + 1;
    }

    #[cold]
    pub(crate) fn grow_lists(&mut self) {
        let n = self.g.len();
        let cap = 2 * self.cap;
        let mut nb = vec![0u32; n * cap];
        let mut back = vec![0u32; n * cap];
        for i in 0..n {
            let l = self.nb_len[i] as usize;
            let (new, old) = (i * cap..i * cap + l, i * self.cap..i * self.cap + l);
            nb[new.clone()].copy_from_slice(&self.nb[old.clone()]);
            back[new].copy_from_slice(&self.back[old]);
        }
        self.nb = nb;
        self.back = back;
        self.cap = cap;
    }

    /// Remove grain i from the list of its k-th neighbour j: the last entry of j's list moves
    /// into i's place (swap-remove) and the back-pointer of the moved pair is updated.
    #[inline]
    pub(crate) fn remove_from_partner(&mut self, i: usize, k: usize) {
        let cap = self.cap;
        let j = self.nb[i * cap + k] as usize;
        let at = self.back[i * cap + k] as usize;
        debug_assert_eq!(
            self.nb[j * cap + at] as usize,
            i,
            "neighbour lists out of symmetry"
        );
        let last = self.nb_len[j] as usize - 1;
        let moved = self.nb[j * cap + last] as usize;
        let moved_at = self.back[j * cap + last] as usize;
        self.nb[j * cap + at] = moved as u32;
        self.back[j * cap + at] = moved_at as u32;
        self.back[moved * cap + moved_at] = at as u32;
        self.nb_len[j] = last as u32;
    }
}
