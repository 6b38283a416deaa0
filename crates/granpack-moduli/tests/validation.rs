//! Validation against references independent of the code.

mod common;

use common::{dense_stiffness, rel_diff};
use granpack_moduli::networks::{fcc_hertz_mindlin, jittered_fcc};
use granpack_moduli::{
    DVec3, FloppyPolicy, IVec3, ModuliError, ModuliOptions, Network, NetworkContact, Ordering,
    Solver, affine_moduli, compute, paper_bounds, statistics,
};

const E: f64 = 70e9;
const NU: f64 = 0.3;
const A: f64 = 1e-3;

fn plane_modulus() -> f64 {
    E / (1.0 - NU * NU)
}
fn alpha_t() -> f64 {
    2.0 * (1.0 - NU) / (2.0 - NU)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// (a) FCC crystal of Hertz–Mindlin spheres: reference/fcc-hertz-mindlin-moduli.csv.
#[test]
fn fcc_matches_closed_form_reference() {
    let csv = include_str!("data/fcc-hertz-mindlin-moduli.csv");
    let mut rows = 0;
    for line in csv.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.trim().parse().unwrap()).collect();
        let (p, h_over_a, fnorm, kn, c11, c12, c44, bulk, shear) =
            (v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8]);
        let h = h_over_a * A;
        for cells in [2, 3] {
            let net = fcc_hertz_mindlin(cells, A, h, plane_modulus(), alpha_t());
            assert_eq!(net.contacts.len(), 6 * net.positions.len());
            let c0 = &net.contacts[0];
            assert!(rel(c0.normal_force, fnorm) < 1e-9);
            assert!(rel(c0.normal_stiffness, kn) < 1e-9);
            let s = net.contact_stress();
            assert!(rel(s[0], p) < 1e-9, "pressure {} vs {p}", s[0]);
            for solver in [
                Solver::Direct {
                    ordering: Ordering::Amd,
                },
                Solver::Direct {
                    ordering: Ordering::Geometric,
                },
            ] {
                let o = ModuliOptions {
                    solver,
                    ..Default::default()
                };
                let m = compute(&net, &o).unwrap();
                let c = m.stiffness;
                for a in 0..3 {
                    assert!(rel(c[a][a], c11) < 1e-9, "C11 {} vs {c11}", c[a][a]);
                    assert!(
                        rel(c[a + 3][a + 3], c44) < 1e-9,
                        "C44 {} vs {c44}",
                        c[a + 3][a + 3]
                    );
                }
                assert!(
                    rel(c[0][1], c12) < 1e-9
                        && rel(c[0][2], c12) < 1e-9
                        && rel(c[1][2], c12) < 1e-9
                );
                println!(
                    "FCC P={p:e} cells={cells} {solver:?}: rel err C11 {:.1e} C12 {:.1e} C44 {:.1e} B {:.1e} G {:.1e}",
                    rel(c[0][0], c11),
                    rel(c[0][1], c12),
                    rel(c[3][3], c44),
                    rel(m.bulk, bulk),
                    rel(m.shear, shear)
                );
                assert!(rel(m.bulk, bulk) < 1e-9, "B {} vs {bulk}", m.bulk);
                // Tighter: the README's closed form evaluated here (no CSV rounding).
                let d0 = A - h;
                let kn_c = plane_modulus() * A.sqrt() / 2.0 * h.sqrt();
                let kt_c = alpha_t() * kn_c;
                let c11_c = 2f64.sqrt() * (kn_c + kt_c) / d0;
                let c12_c = (kn_c - kt_c) / (2f64.sqrt() * d0);
                let c44_c = (kn_c + kt_c) / (2f64.sqrt() * d0);
                assert!(
                    rel(c[0][0], c11_c) < 1e-12
                        && rel(c[1][2], c12_c) < 1e-12
                        && rel(c[4][4], c44_c) < 1e-12
                );
                assert!(rel(m.bulk, (c11_c + 2.0 * c12_c) / 3.0) < 1e-12);
                assert!(rel(m.shear, (c11_c - c12_c + 3.0 * c44_c) / 5.0) < 1e-12);
                assert!(rel(m.shear, shear) < 1e-9, "G {} vs {shear}", m.shear);
                assert!(rel(m.shear / m.bulk, (6.0 + 9.0 * alpha_t()) / 10.0) < 1e-12);
                assert_eq!(m.rattlers, 0);
                assert_eq!(m.floppy_modes, 0);
                assert!(m.residual < 1e-12);
                assert!(m.anisotropy.axial_spread < 1e-12 && m.anisotropy.shear_spread < 1e-12);
                // Relaxed = affine.
                let aff = affine_moduli(&net, &o);
                assert!(rel_diff(&c, &aff.stiffness) < 1e-12);
            }
            // Paper's Voigt formula: agrees to O(h/a); z = 12, Z(1/3) = 1.
            let st = statistics(&net, &ModuliOptions::default());
            assert!((st.coordination - 12.0).abs() < 1e-12);
            assert!((st.z_one_third - 1.0).abs() < 1e-12);
            let b = st.paper_bounds(plane_modulus());
            assert!(
                rel(b.bulk_voigt, bulk) < 3.0 * h_over_a,
                "{} vs {bulk}",
                b.bulk_voigt
            );
            assert!(rel(b.shear_voigt, shear) < 3.0 * h_over_a);
            // F_T = 0, Z(5/3) = 1: Reuss equals Voigt.
            assert!(rel(b.bulk_reuss, b.bulk_voigt) < 1e-12);
        }
        rows += 1;
    }
    assert_eq!(rows, 5);
}

/// Frictionless FCC: rotations are exact zero modes (removed), G/B = 6/10.
#[test]
fn frictionless_fcc_removes_rotations() {
    let net = fcc_hertz_mindlin(2, A, 1e-5 * A, plane_modulus(), 0.0);
    let o = ModuliOptions {
        min_contacts: 4,
        ..Default::default()
    };
    let m = compute(&net, &o).unwrap();
    assert_eq!(m.floppy_modes, 3 * 32);
    assert!(rel(m.shear / m.bulk, 0.6) < 1e-12);
    assert_eq!(m.dof, 3 * 31 + 6);
}

fn min_degree_ok(net: &Network, min: usize) -> bool {
    let mut deg = vec![0; net.positions.len()];
    for c in &net.contacts {
        deg[c.i] += 1;
        deg[c.j] += 1;
    }
    deg.iter().all(|&d| d >= min)
}

/// (b) Small random network: sparse result equals a dense faer solve.
#[test]
fn sparse_matches_dense_on_random_networks() {
    let mut checked = 0;
    for seed in 0..20 {
        let net = jittered_fcc(2, seed, 0.05, 0.7);
        if !min_degree_ok(&net, 3) {
            continue;
        }
        for geometric in [false, true] {
            for solver in [
                Solver::Direct {
                    ordering: Ordering::Amd,
                },
                Solver::Direct {
                    ordering: Ordering::Geometric,
                },
                Solver::ConjugateGradient {
                    tolerance: 1e-14,
                    max_iterations: 5000,
                },
            ] {
                let o = ModuliOptions {
                    geometric_terms: geometric,
                    solver,
                    ..Default::default()
                };
                let m = compute(&net, &o).unwrap();
                assert_eq!(m.floppy_modes, 0);
                let grains: Vec<usize> = (0..net.positions.len()).collect();
                let d = dense_stiffness(&net, &grains, m.pinned_grain.unwrap(), geometric);
                let err = rel_diff(&m.stiffness, &d);
                println!("sparse vs dense seed {seed} geometric {geometric} {solver:?}: {err:.2e}");
                let tol = if matches!(solver, Solver::ConjugateGradient { .. }) {
                    1e-9
                } else {
                    1e-10
                };
                assert!(
                    err < tol,
                    "seed {seed} geometric {geometric} {solver:?}: {err:e}"
                );
                if let Solver::ConjugateGradient { .. } = solver {
                    assert!(m.iterations.unwrap() > 0);
                }
            }
        }
        checked += 1;
        if checked == 3 {
            break;
        }
    }
    assert!(checked >= 2);
}

/// Keep only the contacts of `g` listed in `keep` (indices into the contacts touching `g`).
fn restrict_grain(net: &mut Network, g: usize, keep: &[usize]) {
    let mut t = 0;
    net.contacts.retain(|c| {
        if c.i == g || c.j == g {
            let k = keep.contains(&t);
            t += 1;
            k
        } else {
            true
        }
    });
}

/// (c) A grain held by two contacts spins about the line through them: the mode is found,
/// removed exactly (moduli equal the dense pseudo-inverse solve), or refused on request.
#[test]
fn floppy_two_contact_grain_is_detected_and_removed() {
    let mut net = jittered_fcc(2, 3, 0.05, 0.85);
    restrict_grain(&mut net, 5, &[0, 3]);
    let m = compute(&net, &ModuliOptions::default()).unwrap();
    assert_eq!(m.floppy_modes, 1);
    assert_eq!(m.floppy_grains, vec![5]);
    let grains: Vec<usize> = (0..net.positions.len()).collect();
    let d = dense_stiffness(&net, &grains, m.pinned_grain.unwrap(), false);
    assert!(
        rel_diff(&m.stiffness, &d) < 1e-10,
        "{:e}",
        rel_diff(&m.stiffness, &d)
    );
    let strict = ModuliOptions {
        floppy: FloppyPolicy::Error,
        ..Default::default()
    };
    match compute(&net, &strict) {
        Err(ModuliError::FloppyModes { modes, grains, .. }) => {
            assert_eq!(modes, 1);
            assert_eq!(grains, vec![5]);
        }
        other => panic!("expected FloppyModes, got {other:?}"),
    }
}

/// Two adjacent two-contact grains (a chain that can swing): 3 zero modes, removed exactly.
#[test]
fn swinging_chain_is_removed_exactly() {
    let mut net = jittered_fcc(2, 4, 0.05, 0.9);
    // Find a contact a–b and keep for each of a, b that contact plus one other.
    let c0 = net.contacts.iter().find(|c| c.i != c.j).copied().unwrap();
    let (a, b) = (c0.i, c0.j);
    let mut kept_a = 0;
    let mut kept_b = 0;
    net.contacts.retain(|c| {
        let ab = (c.i == a && c.j == b) || (c.i == b && c.j == a);
        if ab {
            return c.shift == c0.shift && c.i == c0.i;
        }
        let touches_a = c.i == a || c.j == a;
        let touches_b = c.i == b || c.j == b;
        if touches_a {
            kept_a += 1;
            return kept_a == 1;
        }
        if touches_b {
            kept_b += 1;
            return kept_b == 1;
        }
        true
    });
    let m = compute(&net, &ModuliOptions::default()).unwrap();
    assert_eq!(m.floppy_modes, 3, "{:?}", m.floppy_grains);
    let grains: Vec<usize> = (0..net.positions.len()).collect();
    let d = dense_stiffness(&net, &grains, m.pinned_grain.unwrap(), false);
    assert!(
        rel_diff(&m.stiffness, &d) < 1e-10,
        "{:e}",
        rel_diff(&m.stiffness, &d)
    );
}

/// (c) A rattler left in (rattler rule disabled) is detected as local zero modes.
#[test]
fn rattler_left_in_is_detected() {
    let mut net = jittered_fcc(2, 5, 0.05, 0.85);
    restrict_grain(&mut net, 7, &[2]);
    // Default rule removes it.
    let m = compute(&net, &ModuliOptions::default()).unwrap();
    assert_eq!(m.rattlers, 1);
    assert_eq!(m.floppy_modes, 0);
    // Rattler rule off: the one-contact grain has 3 zero modes (rotations about its contact).
    let off = ModuliOptions {
        min_contacts: 0,
        ..Default::default()
    };
    let m2 = compute(&net, &off).unwrap();
    assert_eq!(m2.rattlers, 0);
    assert_eq!(m2.floppy_modes, 3);
    assert_eq!(m2.floppy_grains, vec![7]);
    assert!(rel_diff(&m2.stiffness, &m.stiffness) < 1e-10);
    let strict = ModuliOptions {
        min_contacts: 0,
        floppy: FloppyPolicy::Error,
        ..Default::default()
    };
    assert!(matches!(
        compute(&net, &strict),
        Err(ModuliError::FloppyModes { .. })
    ));
}

/// (c) A non-local mechanism (a rigid tetrahedron of grains floating free) is not hidden by
/// the factorization: the probe solve detects it; it is reported and solved around exactly.
#[test]
fn floating_cluster_is_detected() {
    let mut net = jittered_fcc(2, 6, 0.05, 0.85);
    let base = net.positions.len();
    let centre = net.cell_lengths * 0.5;
    let d = A;
    let tet = [
        DVec3::new(1.0, 1.0, 1.0),
        DVec3::new(1.0, -1.0, -1.0),
        DVec3::new(-1.0, 1.0, -1.0),
        DVec3::new(-1.0, -1.0, 1.0),
    ];
    let scale = d / (2.0 * 2f64.sqrt());
    for t in tet {
        net.positions.push(centre + t * scale);
        net.radii.push(0.5 * d);
    }
    for i in 0..4 {
        for j in i + 1..4 {
            let r = net.positions[base + j] - net.positions[base + i];
            net.contacts.push(NetworkContact {
                i: base + i,
                j: base + j,
                shift: IVec3::ZERO,
                normal: r.normalize(),
                normal_stiffness: 4e5,
                tangential_stiffness: 3e5,
                normal_force: 1e-2,
                tangential_force: DVec3::ZERO,
                arm_i: None,
                arm_j: None,
            });
        }
    }
    // Reference: the same network without the floating cluster (which follows any strain
    // for free, so it adds nothing to the relaxed moduli).
    let mut without = net.clone();
    without.positions.truncate(base);
    without.radii.truncate(base);
    without.contacts.retain(|c| c.i < base && c.j < base);
    let reference = compute(&without, &ModuliOptions::default()).unwrap();
    assert!(!reference.nonlocal_mechanisms);
    for ordering in [Ordering::Amd, Ordering::Geometric] {
        let o = ModuliOptions {
            solver: Solver::Direct { ordering },
            ..Default::default()
        };
        let m = compute(&net, &o).unwrap();
        assert!(m.nonlocal_mechanisms, "the mechanism must be reported");
        let err = rel_diff(&m.stiffness, &reference.stiffness);
        println!("floating cluster: moduli vs network without it {err:.2e}");
        assert!(err < 1e-9, "{err:e}");
        let strict = ModuliOptions {
            floppy: FloppyPolicy::Error,
            ..o
        };
        match compute(&net, &strict) {
            Err(ModuliError::FloppyModes { detail, .. }) => {
                assert!(detail.contains("mechanism"), "{detail}")
            }
            other => panic!("expected FloppyModes, got {other:?}"),
        }
    }
}

/// Simple cubic, frictionless, one grain per cell: no shear rigidity.
#[test]
fn no_rigidity_is_an_error() {
    let l = A * (1.0 - 1e-4);
    let mut contacts = Vec::new();
    for a in 0..3 {
        let mut s = IVec3::ZERO;
        s[a] = -1;
        let mut n = DVec3::ZERO;
        n[a] = 1.0;
        contacts.push(NetworkContact {
            i: 0,
            j: 0,
            shift: s,
            normal: n,
            normal_stiffness: 1e5,
            tangential_stiffness: 0.0,
            normal_force: 1e-3,
            tangential_force: DVec3::ZERO,
            arm_i: None,
            arm_j: None,
        });
    }
    let net = Network {
        cell_lengths: DVec3::splat(l),
        positions: vec![DVec3::ZERO],
        radii: vec![0.5 * A],
        contacts,
    };
    match compute(
        &net,
        &ModuliOptions {
            min_contacts: 4,
            ..Default::default()
        },
    ) {
        Err(ModuliError::NoRigidity { direction, .. }) => {
            // The soft direction is a shear.
            assert!(
                direction[..3].iter().all(|v| v.abs() < 1e-9),
                "{direction:?}"
            );
        }
        other => panic!("expected NoRigidity, got {other:?}"),
    }
    // No force-carrying contact at all.
    let mut empty = net.clone();
    for c in empty.contacts.iter_mut() {
        c.normal_force = 0.0;
    }
    assert!(matches!(
        compute(&empty, &ModuliOptions::default()),
        Err(ModuliError::NoRigidity { .. })
    ));
}

#[test]
fn invalid_networks_are_refused() {
    let mut net = jittered_fcc(2, 1, 0.05, 0.8);
    net.contacts[0].j = 1000;
    assert!(matches!(
        compute(&net, &ModuliOptions::default()),
        Err(ModuliError::InvalidNetwork(_))
    ));
    let mut net = jittered_fcc(2, 1, 0.05, 0.8);
    net.radii.pop();
    assert!(matches!(
        compute(&net, &ModuliOptions::default()),
        Err(ModuliError::InvalidNetwork(_))
    ));
    let mut net = jittered_fcc(2, 1, 0.05, 0.8);
    net.contacts[3].normal_stiffness = f64::NAN;
    assert!(matches!(
        compute(&net, &ModuliOptions::default()),
        Err(ModuliError::InvalidNetwork(_))
    ));
}

/// (d, API) Affine moduli bound the relaxed ones; the paper's formulas are wired as documented.
#[test]
fn affine_moduli_bound_relaxed_moduli() {
    for seed in 0..4 {
        let net = jittered_fcc(3, seed, 0.05, 0.7);
        let o = ModuliOptions::default();
        let m = compute(&net, &o).unwrap();
        let a = affine_moduli(&net, &o);
        assert!(m.bulk <= a.bulk * (1.0 + 1e-12), "{} {}", m.bulk, a.bulk);
        assert!(m.shear <= a.shear * (1.0 + 1e-12));
        assert!(a.bulk <= a.bulk_strain_controlled * (1.0 + 1e-12));
        assert!(
            m.shear < 0.99 * a.shear,
            "disorder must relax the shear modulus"
        );
    }
    // Formula check by hand: z Φ Ẽ/(3π) = 1 → pre = ½ P^{1/3}.
    let zphi = 3.0 * std::f64::consts::PI;
    let b = paper_bounds(zphi, 1.0, 8.0, 1.0, 0.5, 1.1, 1.25);
    assert!((b.bulk_voigt - 0.5 * 2.0 * 1.1).abs() < 1e-12);
    assert!((b.shear_voigt - (6.0 + 4.5) / 10.0 * b.bulk_voigt).abs() < 1e-12);
    assert!((b.bulk_reuss - 0.5 * 2.0 / 1.25).abs() < 1e-12);
}

/// Direct (both orderings) and CG agree on a larger network; report the geometric terms' effect.
#[test]
fn solvers_agree_and_geometric_terms_are_small() {
    let net = jittered_fcc(4, 11, 0.05, 0.7);
    let direct = compute(&net, &ModuliOptions::default()).unwrap();
    let geo = compute(
        &net,
        &ModuliOptions {
            solver: Solver::Direct {
                ordering: Ordering::Geometric,
            },
            ..Default::default()
        },
    )
    .unwrap();
    assert!(rel_diff(&geo.stiffness, &direct.stiffness) < 1e-11);
    let cg = compute(
        &net,
        &ModuliOptions {
            solver: Solver::ConjugateGradient {
                tolerance: 1e-12,
                max_iterations: 10_000,
            },
            ..Default::default()
        },
    )
    .unwrap();
    assert!(rel_diff(&cg.stiffness, &direct.stiffness) < 1e-8);
    assert!(cg.iterations.unwrap() > 10);
    // CG with an impossible budget reports non-convergence.
    let r = compute(
        &net,
        &ModuliOptions {
            solver: Solver::ConjugateGradient {
                tolerance: 1e-14,
                max_iterations: 3,
            },
            ..Default::default()
        },
    );
    assert!(matches!(
        r,
        Err(ModuliError::NotConverged { iterations: 3, .. })
    ));
    let with_geo = compute(
        &net,
        &ModuliOptions {
            geometric_terms: true,
            ..Default::default()
        },
    )
    .unwrap();
    let db = with_geo.bulk / direct.bulk - 1.0;
    let dg = with_geo.shear / direct.shear - 1.0;
    println!(
        "jittered FCC N={}: B {:.6e} G {:.6e}; geometric terms change B by {:+.3e}, G by {:+.3e} (F_N/(K_N a) ~ 2.5e-5)",
        net.positions.len(),
        direct.bulk,
        direct.shear,
        db,
        dg
    );
    assert!(db.abs() < 0.2 && dg.abs() < 0.5);
    // FCC Hertz at 10 kPa: geometric terms are O(h/a) ~ 3e-5.
    let fcc = fcc_hertz_mindlin(2, A, 2.668891720e-5 * A, plane_modulus(), alpha_t());
    let m0 = compute(&fcc, &ModuliOptions::default()).unwrap();
    let m1 = compute(
        &fcc,
        &ModuliOptions {
            geometric_terms: true,
            ..Default::default()
        },
    )
    .unwrap();
    let db = m1.bulk / m0.bulk - 1.0;
    let dg = m1.shear / m0.shear - 1.0;
    println!("FCC Hertz-Mindlin 10 kPa: geometric terms change B by {db:+.3e}, G by {dg:+.3e}");
    assert!(db.abs() < 1e-3 && dg.abs() < 1e-3);
}

/// Simple cubic 2×2×2, frictionless: planes slide freely (non-local mechanisms) and nothing
/// resists shear, so the answer is NoRigidity, not numbers.
#[test]
fn sliding_planes_without_shear_rigidity_are_refused() {
    let d = A * (1.0 - 1e-4);
    let mut positions = Vec::new();
    for x in 0..2 {
        for y in 0..2 {
            for z in 0..2 {
                positions.push(DVec3::new(x as f64, y as f64, z as f64) * d);
            }
        }
    }
    let idx = |x: i32, y: i32, z: i32| {
        ((x.rem_euclid(2)) * 4 + (y.rem_euclid(2)) * 2 + z.rem_euclid(2)) as usize
    };
    let mut contacts = Vec::new();
    for x in 0..2 {
        for y in 0..2 {
            for z in 0..2 {
                for a in 0..3 {
                    let mut p = [x, y, z];
                    p[a] += 1;
                    let mut shift = IVec3::ZERO;
                    if p[a] == 2 {
                        shift[a] = -1;
                    }
                    let mut n = DVec3::ZERO;
                    n[a] = 1.0;
                    contacts.push(NetworkContact {
                        i: idx(x, y, z),
                        j: idx(p[0], p[1], p[2]),
                        shift,
                        normal: n,
                        normal_stiffness: 1e5,
                        tangential_stiffness: 0.0,
                        normal_force: 1e-3,
                        tangential_force: DVec3::ZERO,
                        arm_i: None,
                        arm_j: None,
                    });
                }
            }
        }
    }
    let net = Network {
        cell_lengths: DVec3::splat(2.0 * d),
        positions,
        radii: vec![0.5 * A; 8],
        contacts,
    };
    // Branches must match the positions: check one.
    assert!((net.branch(&net.contacts[0]).length() - d).abs() < 1e-15);
    let r = compute(
        &net,
        &ModuliOptions {
            min_contacts: 4,
            ..Default::default()
        },
    );
    assert!(matches!(r, Err(ModuliError::NoRigidity { .. })), "{r:?}");
}
