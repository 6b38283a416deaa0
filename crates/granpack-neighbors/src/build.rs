//! [`NeighborList::build`]: wrapping the reference positions, the O(N²) path for small systems,
//! the serial and the parallel linked-cell builds (the pipeline itself is in `cells`), the pair
//! offsets and the incidence lists (crate docs, "Linked cells", "Parallel build", "Incidence
//! lists").

use super::*;

impl NeighborList {
    /// Rebuild from scratch: all pairs `i < j` whose minimum-image distance is
    /// `< R_i + R_j + skin`, sorted by `(i, j)`. Positions are wrapped into the cell; the cell
    /// lengths and wrapped positions are remembered for [`NeighborList::needs_rebuild`].
    ///
    /// Never panics on bad values (NaN, a cell too small for the minimum image: see
    /// [`check_cell`]); a grain with a NaN coordinate or radius is simply in no pair.
    ///
    /// # Panics
    ///
    /// If `positions` and `radii` differ in length (a programming error, not user input).
    pub fn build(&mut self, cell: &Cell, positions: &[DVec3], radii: &[f64]) {
        assert_eq!(
            positions.len(),
            radii.len(),
            "positions and radii must have the same length"
        );
        let n = positions.len();
        self.rebuilds += 1;
        self.built = true;
        self.ref_lengths = cell.lengths;
        self.inv_ref_lengths = 1.0 / cell.lengths;
        let cutoff = max_cutoff(radii, self.skin);
        // every pair cutoff is then > 0, and the kernels skip that half of `within`; with one
        // radius for all, every pair has the same cutoff
        let positive = self.skin >= 0.0 && radii.iter().fold(true, |ok, &r| ok & (r > 0.0));
        let judge = match radii.first() {
            Some(&r0) if positive && radii.iter().all(|&r| r == r0) => {
                let c = r0 + r0 + self.skin;
                cells::Judge::Mono(c * c)
            }
            _ if positive => cells::Judge::Positive,
            _ => cells::Judge::General,
        };
        self.stats = BuildStats {
            grains: n,
            pairs: 0,
            bins: [0; 3],
            max_cutoff: cutoff,
        };
        // No positive cutoff: `within` accepts nothing. NaN cutoff cannot happen (NaN radii are
        // ignored by the max) unless the skin is NaN, and then nothing is accepted either.
        let searchable = n >= 2 && !cutoff.is_nan() && cutoff > 0.0;
        let linked = searchable && n >= self.brute_force_below;
        let tasks = if linked && n >= self.parallel_above && n <= u32::MAX as usize {
            rayon::current_num_threads()
                .min(cells::MAX_TASKS)
                .min(n / cells::MIN_GRAINS_PER_TASK)
                .max(1)
        } else {
            1
        };
        if linked && tasks > 1 {
            self.build_parallel(cell, positions, radii, cutoff, judge, tasks);
        } else if linked {
            self.build_serial(cell, positions, radii, cutoff, judge);
        } else {
            self.wrap_reference(cell, positions);
            {
                self.pairs.clear();
                if searchable {
                    brute_force_into(cell, &self.ref_positions, radii, self.skin, &mut self.pairs);
                }
                offsets_of_sorted(&self.pairs, n, &mut self.pair_start);
            }
        }
        self.stats.pairs = self.pairs.len();
        if self.track_incidence {
            self.build_incidence();
        }
    }

    /// Wrapped and reduced reference positions, on the calling thread.
    pub(crate) fn wrap_reference(&mut self, cell: &Cell, positions: &[DVec3]) {
        let inv = self.inv_ref_lengths;
        let n = positions.len();
        self.ref_positions.resize(n, DVec3::ZERO);
        self.ref_reduced.resize(n, DVec3::ZERO);
        for (r, (w, s)) in positions
            .iter()
            .zip(self.ref_positions.iter_mut().zip(&mut self.ref_reduced))
        {
            *w = cell.wrap(*r);
            *s = *w * inv;
        }
    }

    /// Linked cells on the calling thread.
    pub(crate) fn build_serial(
        &mut self,
        cell: &Cell,
        positions: &[DVec3],
        radii: &[f64],
        cutoff: f64,
        judge: cells::Judge,
    ) {
        let n = positions.len();
        let dims = cells::Dims::new(grid_dims(cell.lengths, cutoff, n));
        self.stats.bins = dims.dims;
        let nbins = dims.count();
        let scale = dims.scale(cell.lengths);
        let inv = self.inv_ref_lengths;
        let cells::Scratch {
            bin_start,
            grain_bin,
            slots,
            cursor,
            by_j,
            tmp,
            raws,
            ..
        } = &mut self.scratch;

        // 1. Wrap and reduce the positions, bin them, and counting-sort them into bins.
        bin_start.clear();
        bin_start.resize(nbins + 1, 0);
        grain_bin.resize(n, 0);
        self.ref_positions.resize(n, DVec3::ZERO);
        self.ref_reduced.resize(n, DVec3::ZERO);
        for ((r, fb), (w, s)) in positions
            .iter()
            .zip(grain_bin.iter_mut())
            .zip(self.ref_positions.iter_mut().zip(&mut self.ref_reduced))
        {
            *w = cell.wrap(*r);
            *s = *w * inv;
            let b = dims.bin_of(*w, scale);
            *fb = b as u32;
            bin_start[b + 1] += 1;
        }
        let mut acc = 0;
        for c in bin_start.iter_mut() {
            acc += *c;
            *c = acc;
        }
        cursor.clear();
        cursor.extend_from_slice(&bin_start[..nbins]);
        slots.resize(n, cells::Slot::default());
        for (i, (&fb, (p, &r))) in grain_bin
            .iter()
            .zip(self.ref_positions.iter().zip(radii))
            .enumerate()
        {
            let c = &mut cursor[fb as usize];
            slots[*c as usize] = cells::Slot::new([p.x, p.y, p.z, r], i as u32);
            *c += 1;
        }

        // 2. Candidate pairs, bin by bin (see `cells::search`).
        if raws.is_empty() {
            raws.push(Vec::new());
        }
        let grid = cells::Grid {
            dims,
            cell: *cell,
            skin: self.skin,
            cutoff,
            bin_start,
            slots,
        };
        let m = cells::search(&grid, 0, nbins, &mut raws[0], judge);

        // 3. Two counting sorts of the pairs: by j, then (stably) by i.
        self.pair_start.clear();
        self.pair_start.resize(n + 1, 0);
        by_j.clear();
        by_j.resize(n, 0);
        let found = cells::Found { raw: &raws[0][..m] };
        self.pairs.resize(m, [0, 0]);
        tmp.resize(m, [0, 0]);
        cursor.resize(n, 0);
        cells::sort_lsd(
            &found,
            &mut self.pair_start[..n],
            &mut cursor[..n],
            by_j,
            tmp,
            &mut self.pairs,
        );
        self.pair_start[n] = m as u32;
    }

    /// Linked cells split into `tasks ≥ 2` rayon tasks (see the crate docs, "Parallel build").
    pub(crate) fn build_parallel(
        &mut self,
        cell: &Cell,
        positions: &[DVec3],
        radii: &[f64],
        cutoff: f64,
        judge: cells::Judge,
        tasks: usize,
    ) {
        let tt = tasks;
        let n = positions.len();
        let dims = cells::Dims::new(grid_dims(cell.lengths, cutoff, n));
        self.stats.bins = dims.dims;
        let [nx, ny, nz] = dims.dims;
        let nbins = dims.count();
        let scale = dims.scale(cell.lengths);
        let inv = self.inv_ref_lengths;
        let cells::Scratch {
            bin_start,
            slots,
            cursor,
            outboxes,
            hists,
            raws,
            buckets,
            tmps,
            ..
        } = &mut self.scratch;
        if outboxes.len() < tt * tt {
            outboxes.resize_with(tt * tt, Vec::new);
            buckets.resize_with(tt * tt, Vec::new);
        }
        if raws.len() < tt {
            raws.resize_with(tt, Vec::new);
            hists.resize_with(tt, Vec::new);
            tmps.resize_with(tt, Vec::new);
        }
        // Task t owns the rows (by, bz) of `rows.of(row) == t`, a contiguous range of bins.
        let rows = cells::Ranges::new(ny * nz, tt);
        let mut bin_bounds = [0usize; cells::MAX_TASKS + 1];
        rows.bounds(ny * nz, &mut bin_bounds[..=tt]);
        for b in &mut bin_bounds[..=tt] {
            *b *= nx;
        }

        // A. Wrap, reduce and bin the grains, chunk c of grains on task c; each grain goes to
        // the outbox of the task that owns its bin.
        let chunk = n.div_ceil(tt);
        let chunks = n.div_ceil(chunk);
        self.ref_positions.resize(n, DVec3::ZERO);
        self.ref_reduced.resize(n, DVec3::ZERO);
        positions
            .par_chunks(chunk)
            .zip(self.ref_positions.par_chunks_mut(chunk))
            .zip(self.ref_reduced.par_chunks_mut(chunk))
            .zip(outboxes[..chunks * tt].par_chunks_mut(tt))
            .enumerate()
            .for_each(|(c, (((p, rp), rr), ob))| {
                for o in ob.iter_mut() {
                    o.clear();
                }
                for (k, (r, (rp, rr))) in p.iter().zip(rp.iter_mut().zip(rr)).enumerate() {
                    let w = cell.wrap(*r);
                    *rp = w;
                    *rr = w * inv;
                    let fb = dims.bin_of(w, scale);
                    let t = rows.of(fb / nx);
                    ob[t].push([(c * chunk + k) as u32, fb as u32]);
                }
            });

        // B. Each task counting-sorts its grains into its bins, in its range of slots.
        let mut slot_bounds = [0usize; cells::MAX_TASKS + 1];
        for t in 0..tt {
            let cnt: usize = (0..chunks).map(|c| outboxes[c * tt + t].len()).sum();
            slot_bounds[t + 1] = slot_bounds[t] + cnt;
        }
        bin_start.resize(nbins + 1, 0);
        slots.resize(n, cells::Slot::default());
        {
            let ref_positions = &self.ref_positions;
            let outboxes = &*outboxes;
            let mut bs = cells::split_at_bounds(&mut bin_start[..nbins], &bin_bounds[..=tt]);
            let mut sl = cells::split_at_bounds(&mut slots[..], &slot_bounds[..=tt]);
            bs[..tt]
                .par_iter_mut()
                .zip(sl[..tt].par_iter_mut())
                .zip(hists[..tt].par_iter_mut())
                .enumerate()
                .for_each(|(t, ((bs, sl), h))| {
                    let (blo, nb, base) = (bin_bounds[t], bs.len(), slot_bounds[t]);
                    h.clear();
                    h.resize(nb + 1, 0);
                    let inbox = (0..chunks).map(|c| outboxes[c * tt + t].as_slice());
                    for src in inbox.clone() {
                        for &[_, fb] in src {
                            h[fb as usize - blo + 1] += 1;
                        }
                    }
                    for k in 0..nb {
                        h[k + 1] += h[k];
                        bs[k] = base as u32 + h[k];
                    }
                    for src in inbox {
                        for &[i, fb] in src {
                            let s = &mut h[fb as usize - blo];
                            let slot = *s as usize;
                            *s += 1;
                            let p = ref_positions[i as usize];
                            sl[slot] = cells::Slot::new([p.x, p.y, p.z, radii[i as usize]], i);
                        }
                    }
                });
        }
        bin_start[nbins] = n as u32;

        // C. Each task searches its bins; its pairs go, as [min, max], to the bucket of the
        // task that owns the first index.
        let owners = cells::Ranges::new(n, tt);
        {
            let grid = cells::Grid {
                dims,
                cell: *cell,
                skin: self.skin,
                cutoff,
                bin_start,
                slots,
            };
            raws[..tt]
                .par_iter_mut()
                .zip(buckets[..tt * tt].par_chunks_mut(tt))
                .enumerate()
                .for_each(|(t, (raw, bk))| {
                    let m = cells::search(&grid, bin_bounds[t], bin_bounds[t + 1], raw, judge);
                    for b in bk.iter_mut() {
                        b.clear();
                    }
                    let found = cells::Found { raw: &raw[..m] };
                    cells::Pairs::each(&found, |i, j| bk[owners.of(i as usize)].push([i, j]));
                });
        }

        // D. Each task counting-sorts the pairs of its range of first indices into its range
        // of the output.
        let mut grain_bounds = [0usize; cells::MAX_TASKS + 1];
        owners.bounds(n, &mut grain_bounds[..=tt]);
        let mut pair_bounds = [0usize; cells::MAX_TASKS + 1];
        for u in 0..tt {
            let cnt: usize = (0..tt).map(|t| buckets[t * tt + u].len()).sum();
            pair_bounds[u + 1] = pair_bounds[u] + cnt;
        }
        let m = pair_bounds[tt];
        self.pairs.resize(m, [0, 0]);
        self.pair_start.resize(n + 1, 0);
        cursor.resize(n, 0);
        {
            let buckets = &*buckets;
            let mut ps = cells::split_at_bounds(&mut self.pair_start[..n], &grain_bounds[..=tt]);
            let mut cs = cells::split_at_bounds(&mut cursor[..n], &grain_bounds[..=tt]);
            let mut os = cells::split_at_bounds(&mut self.pairs[..], &pair_bounds[..=tt]);
            ps[..tt]
                .par_iter_mut()
                .zip(cs[..tt].par_iter_mut())
                .zip(os[..tt].par_iter_mut())
                .zip(hists[..tt].par_iter_mut())
                .zip(tmps[..tt].par_iter_mut())
                .enumerate()
                .for_each(|(u, ((((ps, cs), os), by_j), tmp))| {
                    let all = cells::Buckets {
                        all: buckets,
                        tasks: tt,
                        u,
                    };
                    let lo = grain_bounds[u];
                    // every second index lies in lo..n
                    by_j.resize(n - lo, 0);
                    tmp.resize(os.len(), [0, 0]);
                    cells::sort_range(&all, lo, pair_bounds[u], ps, cs, by_j, tmp, os);
                });
        }
        self.pair_start[n] = m as u32;
    }

    /// The incidence CSR from the sorted pairs: each pair index is appended to the lists of
    /// both its grains, in ascending order of pair index.
    pub(crate) fn build_incidence(&mut self) {
        let n = self.stats.grains;
        let start = &mut self.incidence_start;
        start.clear();
        start.resize(n + 1, 0);
        for p in &self.pairs {
            start[p[0] as usize + 1] += 1;
            start[p[1] as usize + 1] += 1;
        }
        for g in 0..n {
            start[g + 1] += start[g];
        }
        let cursor = &mut self.scratch.cursor;
        cursor.clear();
        cursor.extend_from_slice(&start[..n]);
        self.incidence.resize(2 * self.pairs.len(), 0);
        for (k, p) in self.pairs.iter().enumerate() {
            for g in *p {
                let c = &mut cursor[g as usize];
                self.incidence[*c as usize] = k as u32;
                *c += 1;
            }
        }
    }
}

/// `off[i]..off[i + 1]`: the pairs of first index `i` in a list sorted by `(i, j)`.
pub(crate) fn offsets_of_sorted(pairs: &[[u32; 2]], n: usize, off: &mut Vec<u32>) {
    off.clear();
    off.resize(n + 1, 0);
    for p in pairs {
        off[p[0] as usize + 1] += 1;
    }
    for i in 0..n {
        off[i + 1] += off[i];
    }
}

/// Bins per axis: as many as fit with an edge `≥ cutoff (1 + BIN_MARGIN)`, at least one, and at
/// most about `2N + 27` bins in total (bigger bins stay correct).
pub(crate) fn grid_dims(lengths: DVec3, cutoff: f64, n: usize) -> [usize; 3] {
    let limit = (2 * n + 27) as f64;
    let mut d = [1.0_f64; 3];
    for a in 0..3 {
        let k = (lengths[a] / (cutoff * (1.0 + BIN_MARGIN))).floor();
        // NaN, negative or zero lengths give one bin; the cap also keeps the product finite.
        d[a] = if k >= 1.0 { k.min(limit) } else { 1.0 };
    }
    let total = d[0] * d[1] * d[2];
    if total > limit {
        let f = (limit / total).cbrt();
        for x in &mut d {
            *x = (*x * f).floor().max(1.0);
        }
    }
    [d[0] as usize, d[1] as usize, d[2] as usize]
}
