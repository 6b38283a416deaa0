//! Shared helpers for the integration tests: an independent dense reference solver.
#![allow(dead_code)]

use faer::{Mat, Side};
use granpack_moduli::{DVec3, Network};

/// `ε·r` from a Voigt strain with engineering shear (written independently of the crate).
fn strain_times(r: DVec3, k: usize) -> DVec3 {
    // Tensor of unit Voigt strain k.
    let mut e = [[0.0; 3]; 3];
    match k {
        0 => e[0][0] = 1.0,
        1 => e[1][1] = 1.0,
        2 => e[2][2] = 1.0,
        3 => {
            e[1][2] = 0.5;
            e[2][1] = 0.5
        }
        4 => {
            e[0][2] = 0.5;
            e[2][0] = 0.5
        }
        _ => {
            e[0][1] = 0.5;
            e[1][0] = 0.5
        }
    }
    let r = r.to_array();
    DVec3::new(
        e[0][0] * r[0] + e[0][1] * r[1] + e[0][2] * r[2],
        e[1][0] * r[0] + e[1][1] * r[1] + e[1][2] * r[2],
        e[2][0] * r[0] + e[2][1] * r[1] + e[2][2] * r[2],
    )
}

/// Dense reference: full matrix over `[u_g, θ_g for every grain in `grains`; ε]` built from
/// `δ = u_j − u_i − ε·r − (R_i θ_i + R_j θ_j) × n`, one grain's translation pinned, solved by an
/// eigen pseudo-inverse (so floppy modes orthogonal to the load are harmless). Returns `C` (Pa).
/// Only contacts with `F_N > 0` between grains of `grains` are used.
pub fn dense_stiffness(
    net: &Network,
    grains: &[usize],
    pinned: usize,
    geometric: bool,
) -> [[f64; 6]; 6] {
    let n = net.positions.len();
    let mut idx = vec![usize::MAX; n];
    for (k, &g) in grains.iter().enumerate() {
        idx[g] = k;
    }
    let m = grains.len();
    let nd = 6 * m + 6;
    let mut k_full = Mat::<f64>::zeros(nd, nd);
    for c in &net.contacts {
        if c.normal_force <= 0.0 || idx[c.i] == usize::MAX || idx[c.j] == usize::MAX {
            continue;
        }
        let (p, q) = (idx[c.i], idx[c.j]);
        let r = net.branch(c);
        let nrm = c.normal;
        // B: 3 × nd, column by column via unit dof vectors.
        let mut b = Mat::<f64>::zeros(3, nd);
        let mut bc = Mat::<f64>::zeros(3, nd); // centres only (geometric term)
        for a in 0..3 {
            let mut e = DVec3::ZERO;
            e[a] = 1.0;
            for s in 0..3 {
                b[(s, 6 * p + a)] -= e[s];
                b[(s, 6 * q + a)] += e[s];
                bc[(s, 6 * p + a)] -= e[s];
                bc[(s, 6 * q + a)] += e[s];
            }
            let ti = -(e * net.radii[c.i]).cross(nrm);
            let tj = -(e * net.radii[c.j]).cross(nrm);
            for s in 0..3 {
                b[(s, 6 * p + 3 + a)] += ti[s];
                b[(s, 6 * q + 3 + a)] += tj[s];
            }
        }
        for k in 0..6 {
            let d = -strain_times(r, k);
            for s in 0..3 {
                b[(s, 6 * m + k)] += d[s];
                bc[(s, 6 * m + k)] += d[s];
            }
        }
        let kc = Mat::from_fn(3, 3, |a, s| {
            let nn = nrm[a] * nrm[s];
            c.normal_stiffness * nn + c.tangential_stiffness * (if a == s { 1.0 } else { 0.0 } - nn)
        });
        let contrib = b.transpose() * &kc * &b;
        k_full += contrib;
        if geometric {
            let l = r.length();
            let ft = c.tangential_force;
            let g = Mat::from_fn(3, 3, |a, s| {
                let pr = if a == s { 1.0 } else { 0.0 } - nrm[a] * nrm[s];
                -(c.normal_force * pr - 0.5 * (nrm[a] * ft[s] + ft[a] * nrm[s])) / l
            });
            let contrib = bc.transpose() * &g * &bc;
            k_full += contrib;
        }
    }
    // Pin the translation of `pinned`.
    let pp = idx[pinned];
    let keep: Vec<usize> = (0..nd)
        .filter(|&d| !(d >= 6 * pp && d < 6 * pp + 3))
        .collect();
    let nk = keep.len();
    // Jacobi scaling for conditioning: K̂ = D^{-1/2} K D^{-1/2}.
    let dsc: Vec<f64> = keep
        .iter()
        .map(|&d| {
            let v = k_full[(d, d)];
            if v > 0.0 { 1.0 / v.sqrt() } else { 1.0 }
        })
        .collect();
    let kr = Mat::from_fn(nk, nk, |a, b| k_full[(keep[a], keep[b])] * dsc[a] * dsc[b]);
    let eig = kr.self_adjoint_eigen(Side::Lower).unwrap();
    let s = eig.S().column_vector();
    let u = eig.U();
    let smax = (0..nk).map(|i| s[i].abs()).fold(0.0, f64::max);
    let v = net.volume();
    // Compliance columns: ε for Δσ = e_k.
    let mut compliance = [[0.0; 6]; 6];
    for k in 0..6 {
        let rhs_row = nk - 6 + k; // ε dofs are the last six kept
        let bval = v * dsc[rhs_row];
        let mut x = vec![0.0; nk];
        for i in 0..nk {
            if s[i] > 1e-11 * smax {
                let coef = u[(rhs_row, i)] * bval / s[i];
                for a in 0..nk {
                    x[a] += u[(a, i)] * coef;
                }
            }
        }
        for a in 0..6 {
            compliance[a][k] = x[nk - 6 + a] * dsc[nk - 6 + a];
        }
    }
    let cm = Mat::from_fn(6, 6, |a, b| compliance[a][b]);
    use faer::linalg::solvers::DenseSolveCore;
    let inv = cm.partial_piv_lu().inverse();
    std::array::from_fn(|a| std::array::from_fn(|b| inv[(a, b)]))
}

/// Largest `|a − b|` over the largest `|b|`.
pub fn rel_diff(a: &[[f64; 6]; 6], b: &[[f64; 6]; 6]) -> f64 {
    let mut num: f64 = 0.0;
    let mut den: f64 = 0.0;
    for i in 0..6 {
        for j in 0..6 {
            num = num.max((a[i][j] - b[i][j]).abs());
            den = den.max(b[i][j].abs());
        }
    }
    num / den
}
