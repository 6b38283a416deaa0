//! Small dense helpers: 3×6 contact maps, 6×6 blocks, symmetric eigen-decompositions.

use faer::{Mat, Side};

/// A 6×6 block (row-major).
pub(crate) type M6 = [[f64; 6]; 6];
/// A 3×6 map from the six dofs of one node (grain or strain) to a contact displacement.
pub(crate) type A36 = [[f64; 6]; 3];
/// A 3×3 matrix (row-major).
pub(crate) type M3 = [[f64; 3]; 3];

pub(crate) const Z6: M6 = [[0.0; 6]; 6];

/// `A_p^T K A_q` added into `out`.
pub(crate) fn add_atka(out: &mut M6, ap: &A36, k: &M3, aq: &A36) {
    // t = K A_q (3×6)
    let mut t = [[0.0; 6]; 3];
    for r in 0..3 {
        for c in 0..6 {
            t[r][c] = k[r][0] * aq[0][c] + k[r][1] * aq[1][c] + k[r][2] * aq[2][c];
        }
    }
    for a in 0..6 {
        for b in 0..6 {
            out[a][b] += ap[0][a] * t[0][b] + ap[1][a] * t[1][b] + ap[2][a] * t[2][b];
        }
    }
}

/// Symmetric eigen-decomposition of a dense matrix: eigenvalues ascending, eigenvectors in columns.
pub(crate) fn sym_eigen(m: &Mat<f64>) -> (Vec<f64>, Mat<f64>) {
    let n = m.nrows();
    if n == 0 {
        return (Vec::new(), Mat::zeros(0, 0));
    }
    let e = m
        .self_adjoint_eigen(Side::Lower)
        .expect("symmetric eigen-decomposition of a small finite matrix");
    let s = e.S().column_vector();
    let vals = (0..n).map(|i| s[i]).collect();
    (vals, e.U().to_owned())
}

/// Inverse of a symmetric positive definite 6×6 matrix by Gauss–Jordan with partial pivoting.
/// Returns `None` when a pivot vanishes.
pub(crate) fn inverse6(m: &M6) -> Option<M6> {
    let mut a = *m;
    let mut inv = Z6;
    for (i, row) in inv.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for col in 0..6 {
        let mut p = col;
        for r in col + 1..6 {
            if a[r][col].abs() > a[p][col].abs() {
                p = r;
            }
        }
        if a[p][col] == 0.0 || !a[p][col].is_finite() {
            return None;
        }
        a.swap(col, p);
        inv.swap(col, p);
        let d = 1.0 / a[col][col];
        for c in 0..6 {
            a[col][c] *= d;
            inv[col][c] *= d;
        }
        for r in 0..6 {
            if r != col {
                let f = a[r][col];
                if f != 0.0 {
                    for c in 0..6 {
                        a[r][c] -= f * a[col][c];
                        inv[r][c] -= f * inv[col][c];
                    }
                }
            }
        }
    }
    Some(inv)
}

pub(crate) fn m6_to_mat(m: &M6) -> Mat<f64> {
    Mat::from_fn(6, 6, |i, j| m[i][j])
}

pub(crate) fn symmetrize6(m: &M6) -> M6 {
    let mut s = Z6;
    for a in 0..6 {
        for b in 0..6 {
            s[a][b] = 0.5 * (m[a][b] + m[b][a]);
        }
    }
    s
}
