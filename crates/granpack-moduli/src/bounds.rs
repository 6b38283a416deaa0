//! Exact bounds on the bulk modulus from the contact list, the compliance average of the shear
//! modulus and the non-affinity of the relaxed displacement field.
//!
//! Everything here is computed on the structure [`crate::compute`] solves ([`Backbone`]: the
//! same force threshold, rattler rule and contacts) with the same contact stiffnesses `K_N`,
//! `K_T`, so the inequalities below compare like with like. The paper's closed forms (eqs. 5–6,
//! [`crate::paper_bounds`]) are approximations of these: they take every branch length equal to
//! the diameter `a` and use the rigid-limit identity `⟨F_N⟩ = π a² P/(zΦ)` (eq. 4), both off by
//! `O(h/a)` (about 2 % at 100 MPa), so they can cross `B`. The bounds here cannot: `B_aff`
//! exactly, `B_R` exactly for the stress the backbone carries (see below for what that means
//! when that stress keeps a residual shear part).
//!
//! # Upper bound: the affine field
//!
//! The affine displacement `u_i = −ε·r_i` with no rotation is kinematically admissible, and the
//! relaxed energy is the minimum over all fluctuations, so `½ V ε·C·ε ≤ ½ ε·K_εε·ε` for every
//! strain: `C_aff = K_εε / V ⪰ C`. Hence `S_aff = C_aff⁻¹ ⪯ S = C⁻¹` and the stress-controlled
//! bulk moduli satisfy `B = 1/(1·S·1) ≤ 1/(1·S_aff·1) = B_aff` ([`crate::AffineModuli::bulk`]),
//! exactly, as does the strain-controlled one `1·C·1/9 ≤ 1·C_aff·1/9`. `C_aff` is taken from the
//! strain block of the very matrix that is solved (geometric terms included when they are on).
//!
//! # Lower bound: the scaled-force trial field (minimum complementary energy)
//!
//! For contact force increments `δf_c` that are *statically admissible* — every grain balanced in
//! force and torque, and `(1/V) Σ_c δf_c ⊗ r_c = Δσ` — the complementary energy
//! `½ Σ_c δf_c·K_c⁻¹·δf_c` is at least the true one, `½ V Δσ·S·Δσ` (Fenchel–Young on every
//! contact, `½ δ·K·δ + ½ f·K⁻¹·f ≥ f·δ`, summed, with the work of balanced forces reducing to
//! `V Δσ·ε`, then the Legendre transform of `½ V ε·C·ε`). The equilibrium forces themselves
//! balance every grain, so `δf_c = λ f_c` is admissible and produces `Δσ = λ σ_c`, where
//! `σ_c = (1/V) Σ_c f_c ⊗ r_c` is the stress carried by the backbone contacts. With
//! `W = Σ_c (F_N²/K_N + |F_T|²/K_T)` this gives, for every λ,
//!
//! `σ_c·S·σ_c ≤ W / V`   (Voigt dot products, engineering shear strains).
//!
//! * If `σ_c = P·1` exactly, `σ_c·S·σ_c = P²/B` and `B ≥ B_R = V P²/W` with `P = tr σ_c / 3`
//!   ([`ExactBounds::bulk_reuss`]).
//! * A real state is not exactly isotropic. The MD's orthorhombic cell controls the diagonal
//!   stresses (to the stress tolerance, 10⁻⁴ P) but not the shear stresses, which keep residuals
//!   of a few per cent of P in small samples (measured: |σ_c − P·1|/|P·1| = 3.2·10⁻² for an
//!   A packing of 200 grains at 10 kPa). Writing `σ_c = P (1 + d)` with `d` deviatoric, the
//!   rigorous statement is about the modulus along the stress actually carried,
//!   `B_σ = P²/(σ_c·S·σ_c) ≥ B_R` ([`ExactBounds::bulk_stress_direction`]). `B_σ` differs from
//!   `B` through `2·1·S·d + d·S·d` in the compliance: the first term vanishes when `S·1 ∝ 1`
//!   (isotropic or cubic `S`), so `|B_σ − B|/B` is of order `|d|` times the anisotropy of `S`
//!   plus `|d|²`. Measured in the short cycles of `tests/packings.rs` (200 grains, 10 and
//!   31.6 kPa): `|d|` = 1–3 % (A), 7–9 % (B), 5–7 % (C), 10–11 % (D); `|B_σ − B|/B` up to
//!   0.13 % (A), 0.7 % (B), 1.4 % (C), 4 % (D), against gaps `(B − B_R)/B` of 3–14 %.
//!   `B_R ≤ B` itself is therefore exact only up to that term (it held in every state, with
//!   the smallest margin 2.9 %); `B_R ≤ B_σ` is exact. Both numbers and
//!   [`ExactBounds::stress_anisotropy`] are recorded so this can be checked; the residual shear
//!   stress falls with the sample size (about as `N^{-1/2}`).
//! * Admissibility needs the trial field to balance every grain in the solver's own equations.
//!   Forces balance to the MD's equilibrium tolerance (10⁻⁴ a² P per grain;
//!   [`ExactBounds::force_imbalance`] records the largest net force of the field over ⟨F_N⟩).
//!   Torques balance with the MD's lever arms `R − h/2`; while the solver's rotation columns
//!   use `R`, the trial field's torques are off in the solver's equations by `(h/2) n × F_T`
//!   per contact (relative size `O(h/a · |F_T|/F_N)`, ≈ 10⁻³ at 100 MPa); the bound is exact
//!   for the solver once its columns use the MD's arms (issue 12 item 8).
//! * Contacts with `K_T = 0` must carry no tangential force (a frictionless contact cannot take
//!   a tangential increment): otherwise `W` is infinite and `B_R = 0`.
//!
//! For the FCC crystal under isotropic load every contact carries the same normal force and the
//! affine field is in equilibrium, so the affine force increments are `K_N ε a` along every
//! normal, proportional to the forces: the trial field *is* the solution, and
//! `B_R = B = B_aff = 2√2 K_N / (3 d0)` (d0 = a − h; the test uses
//! `reference/fcc-hertz-mindlin-moduli.csv`). In a disordered packing the force increments are
//! not proportional to the forces and both inequalities are strict (A, 200 grains, 10 kPa:
//! B_R = 0.868 B, B_aff = 1.049 B; D: 0.941 B and 1.166 B).
//!
//! # Non-affinity
//!
//! Under a macroscopic strain `ε` the relaxed displacement of grain `i` is `−ε·r_i + ũ_i(ε)`,
//! where the fluctuation `ũ = −K_qq⁻¹ K_qε ε` is what the solver computes for its six unit-strain
//! columns ([`Relaxation`]). [`NonAffinity`] is `⟨|ũ_i − ⟨ũ⟩|²⟩ / (e² a²)` over the backbone
//! grains (`a` their mean diameter; the uniform translation, fixed by pinning, is removed) for
//! the isotropic strain `ε = e·1` and, averaged, for the three simple shears of engineering
//! strain `γ = e`. It is 0 for the FCC crystal (every grain is a centre of inversion, so the
//! affine field is already in equilibrium). Measured at N = 200, 10–31.6 kPa (isotropic /
//! shear): A 0.09–0.11 / 0.04–0.05, B 0.09–0.11 / 0.04–0.05, C 0.46–0.69 / 0.34–0.54,
//! D 0.8–2.0 / 0.4–1.9: C and D, the poorly coordinated packings, are the least affine (the
//! paper: "the largest level of strain fluctuations").

use crate::dense::{M6, Z6, inverse6};
use crate::reduce::Reduction;
use crate::{AffineModuli, Network, Structure, bulk_from_compliance, shear_average};
use faer::Mat;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// The force-carrying structure: which grains are rattlers and which contacts are kept, in the
/// input network's numbering ([`crate::backbone`]).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Backbone {
    /// `rattler[i]`: grain `i` has too few force-carrying contacts (recursively).
    pub rattler: Vec<bool>,
    /// Indices into `Network::contacts` of the force-carrying contacts between non-rattlers.
    pub contacts: Vec<usize>,
}

impl Backbone {
    /// Input indices of the rattlers, ascending.
    pub fn rattler_indices(&self) -> Vec<usize> {
        (0..self.rattler.len())
            .filter(|&i| self.rattler[i])
            .collect()
    }
}

/// The exact bounds of the module docs (Pa unless stated).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ExactBounds {
    /// `B_R = V P² / Σ_c (F_N²/K_N + |F_T|²/K_T)`, `P = tr σ_c / 3`: the exact lower bound for
    /// an isotropic carried stress (0 if a contact with `K_T = 0` carries a tangential force).
    pub bulk_reuss: f64,
    /// `B_σ = P² / (σ_c·S·σ_c)`: the modulus along the stress actually carried, `≥ bulk_reuss`
    /// rigorously; equal to `B` when `σ_c` is isotropic.
    pub bulk_stress_direction: f64,
    /// The affine upper bound `B_aff` ([`crate::AffineModuli::bulk`]).
    pub bulk_affine: f64,
    /// Stress carried by the backbone contacts `σ_c = (1/V) Σ f ⊗ r` (Voigt, compression
    /// positive).
    pub stress: [f64; 6],
    /// `|σ_c − P·1| / |P·1|` (Frobenius norms).
    pub stress_anisotropy: f64,
    /// Largest net force of the trial field on a backbone grain, over ⟨F_N⟩.
    pub force_imbalance: f64,
}

/// Non-affinity of the relaxed displacement field (module docs); dimensionless.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct NonAffinity {
    /// `⟨|ũ − ⟨ũ⟩|²⟩ / (e² a²)` for the isotropic strain `ε = e·1`.
    pub isotropic: f64,
    /// The same, averaged over the three simple shears `γ_23`, `γ_13`, `γ_12` = `e`.
    pub shear: f64,
}

/// The relaxed fluctuation field of the six unit Voigt strains (engineering shear).
#[derive(Debug, Clone)]
pub struct Relaxation {
    /// Input index of each backbone grain.
    pub grains: Vec<usize>,
    /// `translations[k][g]`: fluctuating translation `ũ` of backbone grain `g` per unit strain
    /// component `k` (m); the grain moves by `−ε·r + Σ_k ε_k translations[k]`. The pinned
    /// grain has `ũ = 0`; exact zero modes carry no displacement.
    pub translations: [Vec<DVec3>; 6],
}

impl Relaxation {
    /// Fluctuating translations for the Voigt strain `strain`.
    pub fn field(&self, strain: [f64; 6]) -> Vec<DVec3> {
        (0..self.grains.len())
            .map(|g| (0..6).map(|k| self.translations[k][g] * strain[k]).sum())
            .collect()
    }
}

/// The fluctuation field `ũ = −X ε` from the reduced solution `X` (`K_qq X = K_qε`).
pub(crate) fn relaxation(red: &Reduction, st: &Structure, x: &Mat<f64>) -> Relaxation {
    let m = st.grains.len();
    let translations = std::array::from_fn(|k| {
        (0..m)
            .map(|g| {
                let (u, pos) = red.unit_of[g];
                let unit = &red.units[u];
                let v = |s: usize| -> f64 {
                    match &unit.basis {
                        None => x[(unit.offset + s, k)],
                        Some(q) => (0..unit.k)
                            .map(|c| q[(6 * pos + s, c)] * x[(unit.offset + c, k)])
                            .sum(),
                    }
                };
                -DVec3::new(v(0), v(1), v(2))
            })
            .collect()
    });
    Relaxation {
        grains: st.grains.clone(),
        translations,
    }
}

/// Affine moduli from the strain block `K_εε` of the matrix and the cell volume.
pub(crate) fn affine_of(kee: &M6, volume: f64) -> AffineModuli {
    let mut c = Z6;
    for a in 0..6 {
        for b in 0..6 {
            c[a][b] = kee[a][b] / volume;
        }
    }
    let bulk = inverse6(&c)
        .map(|s| bulk_from_compliance(&s))
        .unwrap_or(0.0);
    let mut sum = 0.0;
    for row in c.iter().take(3) {
        for v in row.iter().take(3) {
            sum += v;
        }
    }
    AffineModuli {
        stiffness: c,
        bulk,
        shear: shear_average(&c),
        bulk_strain_controlled: sum / 9.0,
    }
}

/// Reuss-type isotropic shear average of a compliance tensor (engineering shear):
/// `15 / [4(S11+S22+S33) − 4(S12+S13+S23) + 3(S44+S55+S66)]`.
pub fn shear_from_compliance(s: &M6) -> f64 {
    let axial = s[0][0] + s[1][1] + s[2][2];
    let off = s[0][1] + s[0][2] + s[1][2];
    let shear = s[3][3] + s[4][4] + s[5][5];
    15.0 / (4.0 * axial - 4.0 * off + 3.0 * shear)
}

/// The scaled-force bound on the structure `st` with compliance `compliance` (module docs).
pub(crate) fn exact(st: &Structure, volume: f64, compliance: &M6, bulk_affine: f64) -> ExactBounds {
    let mut w = 0.0;
    let mut admissible = true;
    let mut s = [[0.0; 3]; 3];
    let mut net = vec![DVec3::ZERO; st.grains.len()];
    let mut force_sum = 0.0;
    for c in &st.contacts {
        if c.kn > 0.0 {
            w += c.fn_ * c.fn_ / c.kn;
        } else if c.fn_ != 0.0 {
            admissible = false;
        }
        let t2 = c.ft.length_squared();
        if c.kt > 0.0 {
            w += t2 / c.kt;
        } else if t2 > 0.0 {
            admissible = false;
        }
        let f = c.normal * c.fn_ + c.ft;
        let (fa, ra) = (f.to_array(), c.branch.to_array());
        for (a, row) in s.iter_mut().enumerate() {
            for (b, v) in row.iter_mut().enumerate() {
                *v += fa[a] * ra[b];
            }
        }
        // f is the force exerted by p on q.
        net[c.q] += f;
        net[c.p] -= f;
        force_sum += c.fn_;
    }
    let stress = [
        s[0][0] / volume,
        s[1][1] / volume,
        s[2][2] / volume,
        0.5 * (s[1][2] + s[2][1]) / volume,
        0.5 * (s[0][2] + s[2][0]) / volume,
        0.5 * (s[0][1] + s[1][0]) / volume,
    ];
    let p = (stress[0] + stress[1] + stress[2]) / 3.0;
    let bulk_reuss = if admissible && w > 0.0 {
        volume * p * p / w
    } else {
        0.0
    };
    let mut ssq = 0.0;
    for a in 0..6 {
        for b in 0..6 {
            ssq += stress[a] * compliance[a][b] * stress[b];
        }
    }
    let dev2: f64 = (0..3).map(|a| (stress[a] - p).powi(2)).sum::<f64>()
        + 2.0 * (3..6).map(|a| stress[a] * stress[a]).sum::<f64>();
    let mean_force = force_sum / st.contacts.len().max(1) as f64;
    let imbalance = net.iter().map(|f| f.length()).fold(0.0, f64::max);
    ExactBounds {
        bulk_reuss,
        bulk_stress_direction: if ssq > 0.0 { p * p / ssq } else { 0.0 },
        bulk_affine,
        stress,
        stress_anisotropy: if p != 0.0 {
            (dev2 / (3.0 * p * p)).sqrt()
        } else {
            0.0
        },
        force_imbalance: if mean_force > 0.0 {
            imbalance / mean_force
        } else {
            0.0
        },
    }
}

/// Non-affinity of the relaxed field (module docs).
pub(crate) fn non_affinity(relax: &Relaxation, network: &Network) -> NonAffinity {
    let m = relax.grains.len();
    if m == 0 {
        return NonAffinity::default();
    }
    let a = 2.0 * relax.grains.iter().map(|&g| network.radii[g]).sum::<f64>() / m as f64;
    let spread = |u: &[DVec3]| {
        let mean = u.iter().copied().sum::<DVec3>() / m as f64;
        u.iter().map(|v| (*v - mean).length_squared()).sum::<f64>() / m as f64 / (a * a)
    };
    let iso = relax.field([1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
    let shear = (3..6).map(|k| spread(&relax.translations[k])).sum::<f64>() / 3.0;
    NonAffinity {
        isotropic: spread(&iso),
        shear,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The compliance average of an isotropic tensor is its shear modulus, and for a cubic
    /// tensor it lies below the stiffness average (Reuss ≤ Voigt), equal only when isotropic.
    #[test]
    fn compliance_shear_average_of_isotropic_and_cubic_tensors() {
        let stiff = |c11: f64, c12: f64, c44: f64| {
            let mut c = Z6;
            for a in 0..3 {
                for b in 0..3 {
                    c[a][b] = if a == b { c11 } else { c12 };
                }
                c[3 + a][3 + a] = c44;
            }
            c
        };
        // Isotropic: λ = 1.3 GPa, G = 0.7 GPa.
        let (lambda, g) = (1.3e9, 0.7e9);
        let c = stiff(lambda + 2.0 * g, lambda, g);
        let s = inverse6(&c).unwrap();
        assert!((shear_from_compliance(&s) - g).abs() < 1e-12 * g);
        assert!((shear_average(&c) - g).abs() < 1e-12 * g);
        // Cubic (the FCC Hertz–Mindlin tensor shape): Reuss average strictly below Voigt.
        let c = stiff(5.12e8, 2.48e7, 2.56e8);
        let s = inverse6(&c).unwrap();
        let (gr, gv) = (shear_from_compliance(&s), shear_average(&c));
        // Closed forms for cubic symmetry: G_V = (C11 − C12 + 3 C44)/5,
        // G_R = 5 (C11 − C12) C44 / [4 C44 + 3 (C11 − C12)].
        let d = 5.12e8 - 2.48e7;
        assert!((gv - (d + 3.0 * 2.56e8) / 5.0).abs() < 1e-9 * gv);
        assert!((gr - 5.0 * d * 2.56e8 / (4.0 * 2.56e8 + 3.0 * d)).abs() < 1e-9 * gr);
        assert!(gr < gv);
    }

    use crate::networks::{fcc_hertz_mindlin, jittered_fcc};
    use crate::{ModuliOptions, compute, compute_with_field};

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// FCC under isotropic load (reference/fcc-hertz-mindlin-moduli.csv, closed form): the
    /// scaled-force trial field is the solution, so B_R = B = B_aff = the reference B; the
    /// compliance shear average is the cubic Reuss formula of the reference C; the relaxed
    /// field is affine (non-affinity 0 for both strains).
    #[test]
    fn fcc_bounds_coincide_with_the_closed_form() {
        let (e, nu, a) = (70e9, 0.3, 1e-3);
        let plane = e / (1.0 - nu * nu);
        let alpha_t = 2.0 * (1.0 - nu) / (2.0 - nu);
        let csv = include_str!("../tests/data/fcc-hertz-mindlin-moduli.csv");
        let mut rows = 0;
        for line in csv.lines().skip(1) {
            let v: Vec<f64> = line.split(',').map(|x| x.trim().parse().unwrap()).collect();
            let (h, c11, c12, c44, bulk) = (v[1] * a, v[4], v[5], v[6], v[7]);
            let net = fcc_hertz_mindlin(2, a, h, plane, alpha_t);
            let m = compute(&net, &ModuliOptions::default()).unwrap();
            let b = m.exact_bounds;
            assert!(rel(m.bulk, bulk) < 1e-9, "B {} vs {bulk}", m.bulk);
            assert!(
                rel(b.bulk_reuss, bulk) < 1e-9,
                "B_R {} vs {bulk}",
                b.bulk_reuss
            );
            assert!(
                rel(b.bulk_affine, bulk) < 1e-9,
                "B_aff {} vs {bulk}",
                b.bulk_affine
            );
            assert!(rel(m.affine.bulk, bulk) < 1e-9);
            assert!(rel(b.bulk_stress_direction, bulk) < 1e-9);
            assert!(
                b.stress_anisotropy < 1e-12 && b.force_imbalance < 1e-12,
                "{b:?}"
            );
            let d = c11 - c12;
            let g_reuss = 5.0 * d * c44 / (4.0 * c44 + 3.0 * d);
            assert!(rel(m.shear_compliance, g_reuss) < 1e-9);
            assert!(m.shear_compliance < m.shear);
            let na = m.non_affinity;
            assert!(na.isotropic < 1e-20 && na.shear < 1e-20, "{na:?}");
            rows += 1;
        }
        assert_eq!(rows, 5);
    }

    /// A frictionless disordered network (jittered FCC, K_T = 0, F_T = 0, where rotations play
    /// no part, so the check below needs no lever arm): the returned field balances every grain
    /// under the stress-controlled isotropic increment and carries exactly that stress; with
    /// the network's forces replaced by that balanced field, the scaled-force trial field is
    /// the solution and B_R equals B, while for the original (unbalanced, random) forces it
    /// does not.
    #[test]
    fn relaxed_field_balances_grains_and_its_forces_saturate_the_reuss_bound() {
        for seed in [1, 2, 3] {
            let mut net = jittered_fcc(2, seed, 0.05, 0.8);
            for c in net.contacts.iter_mut() {
                c.tangential_stiffness = 0.0;
                c.tangential_force = DVec3::ZERO;
            }
            let o = ModuliOptions {
                min_contacts: 4,
                force_threshold: f64::NEG_INFINITY,
                ..ModuliOptions::default()
            };
            let (m, relax) = compute_with_field(&net, &o).unwrap();
            assert_eq!(m.backbone.contacts.len(), net.contacts.len());
            assert!(m.non_affinity.isotropic > 1e-4 && m.non_affinity.shear > 1e-4);
            // Strain response to Δσ = 1 Pa isotropic; ũ for that strain.
            let s = m.compliance;
            let strain: [f64; 6] = std::array::from_fn(|a| s[a][0] + s[a][1] + s[a][2]);
            let u = relax.field(strain);
            let mut slot = vec![usize::MAX; net.positions.len()];
            for (g, &i) in relax.grains.iter().enumerate() {
                slot[i] = g;
            }
            let eps = |r: DVec3| {
                DVec3::new(
                    strain[0] * r.x + 0.5 * strain[5] * r.y + 0.5 * strain[4] * r.z,
                    0.5 * strain[5] * r.x + strain[1] * r.y + 0.5 * strain[3] * r.z,
                    0.5 * strain[4] * r.x + 0.5 * strain[3] * r.y + strain[2] * r.z,
                )
            };
            let mut net_force = vec![DVec3::ZERO; net.positions.len()];
            let mut sigma = [[0.0; 3]; 3];
            let mut forces = Vec::new();
            for c in &net.contacts {
                let r = net.branch(c);
                let d = u[slot[c.j]] - u[slot[c.i]] - eps(r);
                // Compression positive: an approach (d·n < 0) raises F_N.
                let df = -c.normal_stiffness * d.dot(c.normal);
                net_force[c.j] += c.normal * df;
                net_force[c.i] -= c.normal * df;
                let (fa, ra) = ((c.normal * df).to_array(), r.to_array());
                for x in 0..3 {
                    for y in 0..3 {
                        sigma[x][y] += fa[x] * ra[y] / net.volume();
                    }
                }
                forces.push(df);
            }
            let scale = forces.iter().map(|f| f.abs()).sum::<f64>() / forces.len() as f64;
            let worst = net_force.iter().map(|f| f.length()).fold(0.0, f64::max);
            assert!(
                worst < 1e-9 * scale,
                "seed {seed}: imbalance {worst:e} of {scale:e}"
            );
            for x in 0..3 {
                for y in 0..3 {
                    let want = if x == y { 1.0 } else { 0.0 };
                    assert!(
                        (sigma[x][y] - want).abs() < 1e-9,
                        "σ{x}{y} = {}",
                        sigma[x][y]
                    );
                }
            }
            // The random forces of the network are not balanced: the bound is not saturated.
            assert!(rel(m.exact_bounds.bulk_reuss, m.bulk) > 1e-3);
            // Forces = the balanced solution field: B_R = B_σ = B.
            for (c, f) in net.contacts.iter_mut().zip(&forces) {
                c.normal_force = *f;
            }
            let m2 = compute(&net, &o).unwrap();
            assert!(rel(m2.bulk, m.bulk) < 1e-12);
            let b = m2.exact_bounds;
            assert!(
                b.force_imbalance < 1e-9 && b.stress_anisotropy < 1e-9,
                "{b:?}"
            );
            assert!(
                rel(b.bulk_reuss, m.bulk) < 1e-9,
                "B_R {} vs B {}",
                b.bulk_reuss,
                m.bulk
            );
            assert!(rel(b.bulk_stress_direction, m.bulk) < 1e-9);
            assert!(m.bulk < b.bulk_affine);
        }
    }
}
