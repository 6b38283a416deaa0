//! Block assembly of the stiffness matrix over grains (6 dofs each: `u`, `w = Rθ`) and the
//! 6 strain components.

use crate::dense::{A36, M3, M6, Z6, add_atka};
use glam::DVec3;

/// One force-carrying contact re-indexed on the structure's grains.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StructContact {
    pub p: usize,
    pub q: usize,
    /// `ℓ_i/R_i` and `ℓ_j/R_j`: the rotation unknowns are `w = Rθ`, so the arm enters the
    /// contact-point displacement as `(ℓ/R) w × n`.
    pub arm_ratio_p: f64,
    pub arm_ratio_q: f64,
    pub branch: DVec3,
    pub normal: DVec3,
    pub kn: f64,
    pub kt: f64,
    pub fn_: f64,
    pub ft: DVec3,
    /// `F_N` above the force threshold (a weak contact kept as a spring has `false`).
    pub carrying: bool,
    /// Sliding direction of a contact treated as sliding ([`crate::SlidingContacts`]), else 0.
    pub slide: DVec3,
}

impl StructContact {
    /// The contact stiffness, less `K_T t⊗t` along the sliding direction `t` of a sliding one.
    pub fn stiffness(&self) -> M3 {
        let mut k = contact_stiffness(self.normal, self.kn, self.kt);
        let t = self.slide.to_array();
        for a in 0..3 {
            for b in 0..3 {
                k[a][b] -= self.kt * t[a] * t[b];
            }
        }
        k
    }
}

/// Grain-level blocks of the (unreduced) stiffness matrix.
pub(crate) struct Assembled {
    /// Diagonal 6×6 blocks, one per structure grain.
    pub diag: Vec<M6>,
    /// Strictly upper blocks `(p, q, K_pq)` with `p < q`, sorted and merged.
    pub offdiag: Vec<(usize, usize, M6)>,
    /// Grain–strain coupling blocks `K_{p,ε}` (rows: grain dofs, columns: strain).
    pub coupling: Vec<M6>,
    /// Strain–strain block (the affine stiffness times the volume).
    pub kee: M6,
}

/// `E(r)`: `ε·r` as a linear map of the Voigt strain (engineering shear, order 11,22,33,23,13,12).
pub(crate) fn strain_map(r: DVec3) -> A36 {
    [
        [r.x, 0.0, 0.0, 0.0, 0.5 * r.z, 0.5 * r.y],
        [0.0, r.y, 0.0, 0.5 * r.z, 0.0, 0.5 * r.x],
        [0.0, 0.0, r.z, 0.5 * r.y, 0.5 * r.x, 0.0],
    ]
}

fn neg(a: &A36) -> A36 {
    let mut b = *a;
    for row in b.iter_mut() {
        for v in row.iter_mut() {
            *v = -*v;
        }
    }
    b
}

/// Contact stiffness `K_N n⊗n + K_T (1 − n⊗n)`.
pub(crate) fn contact_stiffness(n: DVec3, kn: f64, kt: f64) -> M3 {
    let nv = n.to_array();
    let mut k = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            let nn = nv[a] * nv[b];
            k[a][b] = kn * nn + kt * (if a == b { 1.0 } else { 0.0 } - nn);
        }
    }
    k
}

/// Symmetrized geometric (prestress) stiffness acting on the relative displacement of the
/// centres: `−(1/ℓ) [F_N (1 − n⊗n) − ½ (n⊗F_T + F_T⊗n)]`.
pub(crate) fn geometric_stiffness(n: DVec3, length: f64, fn_: f64, ft: DVec3) -> M3 {
    let nv = n.to_array();
    let tv = ft.to_array();
    let mut g = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in 0..3 {
            let p = if a == b { 1.0 } else { 0.0 } - nv[a] * nv[b];
            g[a][b] = -(fn_ * p - 0.5 * (nv[a] * tv[b] + tv[a] * nv[b])) / length;
        }
    }
    g
}

/// Maps of one contact: (grain p, grain q, strain), each with the elastic map (on the
/// contact-point displacement `δ_c = u_q − u_p − ε·r − (ℓ_p θ_p + ℓ_q θ_q) × n`) and the
/// geometric map (on the centres' displacement).
fn contact_maps(c: &StructContact) -> [(Node, A36, A36); 3] {
    let n = c.normal;
    // N w = n × w ; −(ℓ_p θ_p + ℓ_q θ_q) × n = n × ((ℓ_p/R_p) w_p + (ℓ_q/R_q) w_q).
    let nx = [[0.0, -n.z, n.y], [n.z, 0.0, -n.x], [-n.y, n.x, 0.0]];
    let mut ai = [[0.0; 6]; 3];
    let mut aj = [[0.0; 6]; 3];
    let mut gi = [[0.0; 6]; 3];
    let mut gj = [[0.0; 6]; 3];
    for r in 0..3 {
        ai[r][r] = -1.0;
        aj[r][r] = 1.0;
        gi[r][r] = -1.0;
        gj[r][r] = 1.0;
        for s in 0..3 {
            ai[r][3 + s] = c.arm_ratio_p * nx[r][s];
            aj[r][3 + s] = c.arm_ratio_q * nx[r][s];
        }
    }
    let ae = neg(&strain_map(c.branch));
    [
        (Node::Grain(c.p), ai, gi),
        (Node::Grain(c.q), aj, gj),
        (Node::Strain, ae, ae),
    ]
}

#[derive(Clone, Copy, PartialEq)]
enum Node {
    Grain(usize),
    Strain,
}

/// Assemble the grain-level blocks.
pub(crate) fn assemble(n_grains: usize, contacts: &[StructContact], geometric: bool) -> Assembled {
    let mut diag = vec![Z6; n_grains];
    let mut coupling = vec![Z6; n_grains];
    let mut kee = Z6;
    let mut off: Vec<(usize, usize, M6)> = Vec::with_capacity(contacts.len());
    for c in contacts {
        let k = c.stiffness();
        let g = if geometric {
            Some(geometric_stiffness(
                c.normal,
                c.branch.length(),
                c.fn_,
                c.ft,
            ))
        } else {
            None
        };
        let maps = contact_maps(c);
        let mut pair_pq: Option<M6> = None;
        for (x, ax, gx) in &maps {
            for (y, ay, gy) in &maps {
                let want = match (x, y) {
                    (Node::Grain(a), Node::Grain(b)) => a <= b,
                    (Node::Grain(_), Node::Strain) => true,
                    (Node::Strain, Node::Strain) => true,
                    (Node::Strain, Node::Grain(_)) => false,
                };
                if !want {
                    continue;
                }
                let mut blk = Z6;
                add_atka(&mut blk, ax, &k, ay);
                if let Some(g) = &g {
                    add_atka(&mut blk, gx, g, gy);
                }
                match (x, y) {
                    (Node::Grain(a), Node::Grain(b)) if a == b => add6(&mut diag[*a], &blk),
                    (Node::Grain(a), Node::Grain(b)) => {
                        debug_assert!(a < b);
                        match &mut pair_pq {
                            Some(acc) => add6(acc, &blk),
                            None => pair_pq = Some(blk),
                        }
                    }
                    (Node::Grain(a), Node::Strain) => add6(&mut coupling[*a], &blk),
                    _ => add6(&mut kee, &blk),
                }
            }
        }
        if let Some(blk) = pair_pq {
            // The block was built with the map order (p, q); store it as (min, max).
            if c.p < c.q {
                off.push((c.p, c.q, blk));
            } else {
                off.push((c.q, c.p, blk));
            }
        }
    }
    // The loop above only produced (a, b) with a < b as grain indices, i.e. already the
    // (min, max) orientation: when p > q the (Grain(q), Grain(p)) term was the one kept.
    off.sort_unstable_by_key(|&(p, q, _)| (p, q));
    let mut merged: Vec<(usize, usize, M6)> = Vec::with_capacity(off.len());
    for (p, q, b) in off {
        match merged.last_mut() {
            Some((lp, lq, lb)) if *lp == p && *lq == q => add6(lb, &b),
            _ => merged.push((p, q, b)),
        }
    }
    Assembled {
        diag,
        offdiag: merged,
        coupling,
        kee,
    }
}

pub(crate) fn add6(acc: &mut M6, b: &M6) {
    for a in 0..6 {
        for c in 0..6 {
            acc[a][c] += b[a][c];
        }
    }
}
