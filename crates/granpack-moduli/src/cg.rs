//! Block-Jacobi preconditioned conjugate gradient on the reduced grain matrix.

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

fn apply_precond(red: &Reduction, r: &[f64], z: &mut [f64]) {
    for u in &red.units {
        let o = u.offset;
        for a in 0..u.k {
            let mut s = 0.0;
            for b in 0..u.k {
                s += u.precond[(a, b)] * r[o + b];
            }
            z[o + a] = s;
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solve `A x = b`; returns `(x, iterations, relative residual ‖b − A x‖/‖b‖)`.
pub(crate) fn pcg(
    a: &SparseColMat<usize, f64>,
    red: &Reduction,
    b: &[f64],
    tolerance: f64,
    max_iterations: usize,
) -> (Vec<f64>, usize, f64) {
    let n = b.len();
    let bnorm = dot(b, b).sqrt();
    let mut x = vec![0.0; n];
    if bnorm == 0.0 {
        return (x, 0, 0.0);
    }
    let mut r = b.to_vec();
    let mut z = vec![0.0; n];
    apply_precond(red, &r, &mut z);
    let mut p = z.clone();
    let mut ap = vec![0.0; n];
    let mut rz = dot(&r, &z);
    let mut it = 0;
    let mut rel = 1.0;
    while it < max_iterations {
        spmv(a, &p, &mut ap);
        let pap = dot(&p, &ap);
        if pap <= 0.0 || !pap.is_finite() {
            break;
        }
        let alpha = rz / pap;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        it += 1;
        rel = dot(&r, &r).sqrt() / bnorm;
        if rel <= tolerance {
            break;
        }
        apply_precond(red, &r, &mut z);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    // True residual.
    spmv(a, &x, &mut ap);
    let true_rel = (0..n).map(|i| (b[i] - ap[i]).powi(2)).sum::<f64>().sqrt() / bnorm;
    let _ = rel;
    (x, it, true_rel)
}
