//! Block-Jacobi preconditioned conjugate gradient on the reduced grain matrix, run on the six
//! right-hand sides at once (six independent recurrences sharing each sparse product).

use crate::reduce::Reduction;
use faer::sparse::SparseColMat;

/// `y = A x` for a symmetric matrix stored in full (both triangles) in compressed columns.
pub(crate) fn spmv(a: &SparseColMat<usize, f64>, x: &[f64], y: &mut [f64]) {
    let a = a.as_ref();
    let sym = a.symbolic();
    let col_ptr = sym.col_ptr();
    let row_idx = sym.row_idx();
    let val = a.val();
    y.iter_mut().for_each(|v| *v = 0.0);
    for j in 0..x.len() {
        let xj = x[j];
        if xj == 0.0 {
            continue;
        }
        for t in col_ptr[j]..col_ptr[j + 1] {
            y[row_idx[t]] += val[t] * xj;
        }
    }
}

const W: usize = 6;

/// Compressed rows of the symmetric matrix (the CSC of a symmetric matrix read as CSR).
struct Rows {
    ptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
}

impl Rows {
    fn new(a: &SparseColMat<usize, f64>) -> Self {
        let a = a.as_ref();
        let sym = a.symbolic();
        Self {
            ptr: sym.col_ptr().to_vec(),
            col: sym.row_idx().iter().map(|&r| r as u32).collect(),
            val: a.val().to_vec(),
        }
    }

    /// `Y = A X` for row-major `n × 6` blocks, rows split over `threads` scoped threads
    /// (deterministic: every row is summed in the same order whatever the thread count).
    fn mul(&self, x: &[f64], y: &mut [f64], threads: usize) {
        let n = self.ptr.len() - 1;
        let rows = |first: usize, out: &mut [f64]| {
            for (t, yr) in out.chunks_exact_mut(W).enumerate() {
                let i = first + t;
                let mut acc = [0.0; W];
                for s in self.ptr[i]..self.ptr[i + 1] {
                    let v = self.val[s];
                    let c = W * self.col[s] as usize;
                    let xr = &x[c..c + W];
                    for k in 0..W {
                        acc[k] += v * xr[k];
                    }
                }
                yr.copy_from_slice(&acc);
            }
        };
        if threads <= 1 || n < 4096 {
            rows(0, y);
            return;
        }
        let chunk = n.div_ceil(threads);
        std::thread::scope(|scope| {
            for (c, out) in y.chunks_mut(W * chunk).enumerate() {
                let rows = &rows;
                scope.spawn(move || rows(c * chunk, out));
            }
        });
    }
}

/// Flat block-diagonal preconditioner.
struct Precond {
    blocks: Vec<(usize, usize, usize)>, // (offset, k, start in data)
    data: Vec<f64>,
}

impl Precond {
    fn new(red: &Reduction) -> Self {
        let mut blocks = Vec::with_capacity(red.units.len());
        let mut data = Vec::new();
        for u in &red.units {
            blocks.push((u.offset, u.k, data.len()));
            for a in 0..u.k {
                for b in 0..u.k {
                    data.push(u.precond[(a, b)]);
                }
            }
        }
        Self { blocks, data }
    }

    fn apply(&self, r: &[f64], z: &mut [f64]) {
        for &(o, k, s) in &self.blocks {
            for a in 0..k {
                let mut acc = [0.0; W];
                for b in 0..k {
                    let m = self.data[s + a * k + b];
                    let rr = &r[W * (o + b)..W * (o + b) + W];
                    for c in 0..W {
                        acc[c] += m * rr[c];
                    }
                }
                z[W * (o + a)..W * (o + a) + W].copy_from_slice(&acc);
            }
        }
    }
}

/// Solve `A X = B` for the six columns of the row-major `n × 6` matrix `b`; returns
/// `(X row-major, largest iteration count, largest true relative residual)`.
pub(crate) fn pcg6(
    a: &SparseColMat<usize, f64>,
    red: &Reduction,
    b: &[f64],
    tolerance: f64,
    max_iterations: usize,
) -> (Vec<f64>, usize, f64) {
    let pre = Precond::new(red);
    pcg6_with(
        a,
        &mut |r: &[f64], z: &mut [f64]| pre.apply(r, z),
        b,
        tolerance,
        max_iterations,
    )
}

/// [`pcg6`] with any symmetric positive definite preconditioner `z = M⁻¹ r` on row-major
/// `n × 6` blocks.
pub(crate) fn pcg6_with(
    a: &SparseColMat<usize, f64>,
    precond: &mut dyn FnMut(&[f64], &mut [f64]),
    b: &[f64],
    tolerance: f64,
    max_iterations: usize,
) -> (Vec<f64>, usize, f64) {
    let n = b.len() / W;
    let rows = Rows::new(a);
    let threads = std::thread::available_parallelism()
        .map_or(1, |t| t.get())
        .min(8);
    let col_dot = |x: &[f64], y: &[f64]| {
        let mut s = [0.0; W];
        for i in 0..n {
            for k in 0..W {
                s[k] += x[W * i + k] * y[W * i + k];
            }
        }
        s
    };
    let bnorm = col_dot(b, b).map(f64::sqrt);
    let mut x = vec![0.0; n * W];
    let mut r = b.to_vec();
    let mut z = vec![0.0; n * W];
    precond(&r, &mut z);
    let mut p = z.clone();
    let mut ap = vec![0.0; n * W];
    let mut rz = col_dot(&r, &z);
    let mut active = [true; W];
    let mut iters = [0usize; W];
    for k in 0..W {
        if bnorm[k] == 0.0 {
            active[k] = false;
        }
    }
    let mut it = 0;
    while it < max_iterations && active.iter().any(|&a| a) {
        rows.mul(&p, &mut ap, threads);
        let pap = col_dot(&p, &ap);
        let mut alpha = [0.0; W];
        for k in 0..W {
            if active[k] {
                if pap[k] > 0.0 && pap[k].is_finite() {
                    alpha[k] = rz[k] / pap[k];
                } else {
                    active[k] = false;
                }
            }
        }
        for i in 0..n {
            for k in 0..W {
                x[W * i + k] += alpha[k] * p[W * i + k];
                r[W * i + k] -= alpha[k] * ap[W * i + k];
            }
        }
        it += 1;
        let rr = col_dot(&r, &r);
        for k in 0..W {
            if active[k] {
                iters[k] = it;
                if rr[k].sqrt() <= tolerance * bnorm[k] {
                    active[k] = false;
                }
            }
        }
        precond(&r, &mut z);
        let rz_new = col_dot(&r, &z);
        let mut beta = [0.0; W];
        for k in 0..W {
            if active[k] {
                beta[k] = rz_new[k] / rz[k];
                rz[k] = rz_new[k];
            }
        }
        for i in 0..n {
            for k in 0..W {
                if active[k] {
                    p[W * i + k] = z[W * i + k] + beta[k] * p[W * i + k];
                } else {
                    p[W * i + k] = 0.0;
                }
            }
        }
    }
    // True residuals.
    rows.mul(&x, &mut ap, threads);
    let mut worst: f64 = 0.0;
    for k in 0..W {
        if bnorm[k] > 0.0 {
            let s: f64 = (0..n).map(|i| (b[W * i + k] - ap[W * i + k]).powi(2)).sum();
            worst = worst.max(s.sqrt() / bnorm[k]);
        }
    }
    (x, iters.into_iter().max().unwrap_or(0), worst)
}
