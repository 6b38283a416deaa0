//! Exact removal of local zero modes and of the global translation.
//!
//! The grains are grouped into *units*: a single grain, or a connected cluster of grains with
//! exactly two contacts (a chain that can swing). For each unit the diagonal block `D_U` of the
//! stiffness matrix (neighbours held fixed) is diagonalised. An eigenvector `v` with `v·D_U·v = 0`
//! is supported on the unit, so `v·K·v = 0` and, `K` being positive semi-definite, `K v = 0`: it is
//! an exact zero mode of the whole network (a grain held by two contacts spinning about the line
//! through its contact points, the rotations of a frictionless grain, a swinging chain...). The
//! unit's dofs are replaced by their coordinates on the kept eigenvectors; this removes the zero
//! modes exactly and changes no strain response. One well-connected grain has its translation
//! pinned, which removes the three uniform translations of the periodic network.

use crate::assembly::Assembled;
use crate::dense::{M6, sym_eigen};
use faer::Mat;

/// A group of grains whose dofs are expressed on a common basis.
pub(crate) struct Unit {
    /// `6s × k` orthonormal basis of the kept dofs; `None` means the identity (a single grain,
    /// nothing removed).
    pub basis: Option<Mat<f64>>,
    pub k: usize,
    pub offset: usize,
    /// Inverse of the unit's diagonal block in the reduced basis (block-Jacobi preconditioner).
    pub precond: Mat<f64>,
}

pub(crate) struct Reduction {
    pub units: Vec<Unit>,
    /// `(unit, position of the grain in the unit)` for every structure grain.
    pub unit_of: Vec<(usize, usize)>,
    /// Number of exact zero modes removed (pinned translations excluded).
    pub floppy_modes: usize,
    /// Structure grains that carry at least one removed zero mode.
    pub floppy_grains: Vec<usize>,
    pub pinned: Option<usize>,
    pub n_reduced: usize,
}

/// Largest cluster of two-contact grains analysed as one unit.
const MAX_CLUSTER: usize = 64;

pub(crate) fn reduce(
    asm: &Assembled,
    degree: &[usize],
    frictional: &[bool],
    neighbours: &[Vec<usize>],
    null_tolerance: f64,
) -> Reduction {
    let n = asm.diag.len();
    // Clusters of frictional two-contact grains.
    let mut unit_id = vec![usize::MAX; n];
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let candidate = |g: usize| degree[g] == 2 && frictional[g];
    for g in 0..n {
        if unit_id[g] != usize::MAX {
            continue;
        }
        let id = groups.len();
        if candidate(g) {
            let mut comp = vec![g];
            unit_id[g] = id;
            let mut head = 0;
            while head < comp.len() {
                let a = comp[head];
                head += 1;
                for &b in &neighbours[a] {
                    if unit_id[b] == usize::MAX && candidate(b) {
                        unit_id[b] = id;
                        comp.push(b);
                    }
                }
            }
            if comp.len() > MAX_CLUSTER {
                // Too large to analyse densely: fall back to single grains (a remaining
                // mechanism is then caught by the solve checks).
                for &a in &comp {
                    unit_id[a] = groups.len();
                    groups.push(vec![a]);
                }
            } else {
                groups.push(comp);
            }
        } else {
            unit_id[g] = id;
            groups.push(vec![g]);
        }
    }
    let mut unit_of = vec![(0usize, 0usize); n];
    for (u, grains) in groups.iter().enumerate() {
        for (pos, &g) in grains.iter().enumerate() {
            unit_of[g] = (u, pos);
        }
    }
    // Diagonal blocks of the units.
    let mut dmats: Vec<Mat<f64>> = groups
        .iter()
        .map(|grains| {
            let s = grains.len();
            let mut d = Mat::<f64>::zeros(6 * s, 6 * s);
            for (pos, &g) in grains.iter().enumerate() {
                put(&mut d, 6 * pos, 6 * pos, &asm.diag[g], false);
            }
            d
        })
        .collect();
    for (p, q, b) in &asm.offdiag {
        let (up, pp) = unit_of[*p];
        let (uq, pq) = unit_of[*q];
        if up == uq {
            put(&mut dmats[up], 6 * pp, 6 * pq, b, false);
            put(&mut dmats[up], 6 * pq, 6 * pp, b, true);
        }
    }
    // Eigen-decompositions.
    let eig: Vec<(Vec<f64>, Mat<f64>)> = dmats.iter().map(sym_eigen).collect();
    let scale_of = |vals: &[f64]| vals.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let kept_scaled = |vals: &[f64], scale: f64| -> Vec<usize> {
        (0..vals.len())
            .filter(|&i| scale > 0.0 && vals[i] > null_tolerance * scale)
            .collect()
    };
    let kept = |vals: &[f64]| kept_scaled(vals, scale_of(vals));
    // Pinned grain: the best-connected single-grain unit whose zero modes (if any) do not
    // involve translation.
    let mut pinned: Option<usize> = None;
    for (u, grains) in groups.iter().enumerate() {
        if grains.len() != 1 {
            continue;
        }
        let g = grains[0];
        let (vals, vecs) = &eig[u];
        let keep = kept(vals);
        let translation_free = (0..6)
            .filter(|i| !keep.contains(i))
            .all(|i| (0..3).map(|r| vecs[(r, i)] * vecs[(r, i)]).sum::<f64>() < 1e-12);
        if translation_free && pinned.is_none_or(|p| degree[g] > degree[p]) {
            pinned = Some(g);
        }
    }
    let mut units = Vec::with_capacity(groups.len());
    let mut floppy_modes = 0;
    let mut floppy_grains = Vec::new();
    let mut offset = 0;
    for (u, grains) in groups.into_iter().enumerate() {
        let s = grains.len();
        let is_pinned = s == 1 && pinned == Some(grains[0]);
        let (basis, k, precond) = if is_pinned {
            // Restrict to the rotations.
            let d = &dmats[u];
            let dw = Mat::from_fn(3, 3, |a, b| d[(3 + a, 3 + b)]);
            let (vals, vecs) = sym_eigen(&dw);
            // Relative to the whole block's scale (the rotation block alone may be round-off).
            let keep = kept_scaled(&vals, scale_of(&eig[u].0));
            // Zero modes of the full block were translation-free, so they show up here.
            let m = 3 - keep.len();
            if m > 0 {
                floppy_modes += m;
                floppy_grains.push(grains[0]);
            }
            let basis = Mat::from_fn(6, keep.len(), |r, c| {
                if r < 3 { 0.0 } else { vecs[(r - 3, keep[c])] }
            });
            let pre = Mat::from_fn(keep.len(), keep.len(), |a, b| {
                if a == b { 1.0 / vals[keep[a]] } else { 0.0 }
            });
            (Some(basis), keep.len(), pre)
        } else {
            let (vals, vecs) = &eig[u];
            let keep = kept(vals);
            let m = 6 * s - keep.len();
            if m > 0 {
                floppy_modes += m;
                floppy_grains.extend(grains.iter().copied());
            }
            if s == 1 && m == 0 {
                // Identity basis; preconditioner = D^{-1} = V Λ^{-1} Vᵀ.
                let pre = Mat::from_fn(6, 6, |a, b| {
                    (0..6).map(|i| vecs[(a, i)] * vecs[(b, i)] / vals[i]).sum()
                });
                (None, 6, pre)
            } else {
                let basis = Mat::from_fn(6 * s, keep.len(), |r, c| vecs[(r, keep[c])]);
                let pre = Mat::from_fn(keep.len(), keep.len(), |a, b| {
                    if a == b { 1.0 / vals[keep[a]] } else { 0.0 }
                });
                (Some(basis), keep.len(), pre)
            }
        };
        units.push(Unit {
            basis,
            k,
            offset,
            precond,
        });
        offset += k;
    }
    Reduction {
        units,
        unit_of,
        floppy_modes,
        floppy_grains,
        pinned,
        n_reduced: offset,
    }
}

fn put(d: &mut Mat<f64>, r0: usize, c0: usize, b: &M6, transpose: bool) {
    for a in 0..6 {
        for c in 0..6 {
            let v = if transpose { b[c][a] } else { b[a][c] };
            d[(r0 + a, c0 + c)] += v;
        }
    }
}

impl Reduction {
    /// `Q_U[rows of grain]ᵀ · B · Q_V[rows of grain']` as a dense `k_U × k_V` matrix (or the
    /// block itself for identity bases). `B` is 6×`cols` with `cols` = 6.
    pub(crate) fn project(&self, p: usize, q: usize, b: &M6) -> Mat<f64> {
        let (up, pp) = self.unit_of[p];
        let (uq, pq) = self.unit_of[q];
        let left = self.units[up].basis.as_ref();
        let right = self.units[uq].basis.as_ref();
        let kl = self.units[up].k;
        let kr = self.units[uq].k;
        // t = B Q_right (6 × kr)
        let t = Mat::from_fn(6, kr, |a, c| match right {
            None => b[a][c],
            Some(qr) => (0..6).map(|s| b[a][s] * qr[(6 * pq + s, c)]).sum(),
        });
        match left {
            None => t,
            Some(ql) => Mat::from_fn(kl, kr, |r, c| {
                (0..6).map(|s| ql[(6 * pp + s, r)] * t[(s, c)]).sum()
            }),
        }
    }

    /// `Q_U[rows of grain]ᵀ · C` for a grain–strain coupling block (k_U × 6).
    pub(crate) fn project_left(&self, p: usize, c: &M6) -> Mat<f64> {
        let (up, pp) = self.unit_of[p];
        match self.units[up].basis.as_ref() {
            None => Mat::from_fn(6, 6, |a, b| c[a][b]),
            Some(ql) => Mat::from_fn(self.units[up].k, 6, |r, col| {
                (0..6).map(|s| ql[(6 * pp + s, r)] * c[s][col]).sum()
            }),
        }
    }
}
