//! The stiffness matrix of `granpack-moduli` is the tangent of the MD's own contact law.
//!
//! Reference: central finite differences through the MD driver. From a dense periodic cluster
//! (a jittered, polydisperse FCC crystal of 32 frictional glass beads, every grain with 12
//! contacts of unequal overlaps and unequal arms `R − h/2`), one MD step imposes a tiny motion —
//! random grain displacements, random grain rotations, or a cell strain — with the velocities
//! set so that the half-step velocities of the step are exactly that motion over Δt. The
//! change of every grain's net force and torque and of the contact stress, `(after(+δ) −
//! after(−δ))/2`, is compared with [`stiffness_action`] on the network of the starting state.
//!
//! The contacts are fresh (`F_T = 0`, as after an import), so that the MD's tangential increment
//! is exactly `−K_T δu_T` (no rescale, no carried force, no Coulomb cap) and the only geometric
//! (prestress) term of the law is `F_N δn`, which the matrix holds exactly with
//! `geometric_terms`; damping is off. The matrix's strain rows are the contact stress at frozen
//! branch vectors, so the MD side is summed over the same frozen branches (`StiffnessAction`).
//! Two overlaps: `h/a = 3·10⁻⁵` (the mean overlap of glass at 10 kPa) and `1.2·10⁻²` (100 MPa).
//! Agreement to 10⁻⁶ relative is required, and the same matrix with the arms at `R` (the rule
//! before) must miss by more than 10× that — the test can fail.

use granpack::core::{Cell, DVec3, Grains, Material, Rng};
use granpack::md::{MdParams, Simulation, StressTarget};
use granpack::moduli::{ModuliOptions, Network, StiffnessAction, stiffness_action};

const TOL: f64 = 1e-6;

/// A 2×2×2 FCC crystal of diameter ≈ `a`, nominal overlap `h0`, positions and radii jittered by
/// ±0.1 h0 (all 384 contacts stay closed, overlaps between ≈ 0.5 h0 and 1.5 h0).
fn cluster(h0_over_a: f64, seed: u64) -> Simulation {
    let a = 1e-3;
    let h0 = h0_over_a * a;
    let b = std::f64::consts::SQRT_2 * (a - h0); // nearest-neighbour distance a − h0
    let mut rng = Rng::new(seed);
    let mut jitter = |s: f64| s * (2.0 * rng.uniform() - 1.0);
    let mut pos = Vec::new();
    let mut radii = Vec::new();
    let basis = [
        [0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0],
        [0.5, 0.0, 0.5],
        [0.0, 0.5, 0.5],
    ];
    for x in 0..2 {
        for y in 0..2 {
            for z in 0..2 {
                for o in basis {
                    let p = DVec3::new(x as f64 + o[0], y as f64 + o[1], z as f64 + o[2]) * b;
                    let d = 0.1 * h0;
                    pos.push(p + DVec3::new(jitter(d), jitter(d), jitter(d)));
                    radii.push(0.5 * a + jitter(d));
                }
            }
        }
    }
    let material = Material {
        damping_ratio: 0.0,
        ..Material::default() // glass, μ = 0.3
    };
    let grains = Grains::at_rest(pos, radii, &material);
    let params = MdParams {
        material,
        ..MdParams::default()
    };
    let sim = Simulation::new(
        Cell::cubic(2.0 * b),
        grains,
        params,
        StressTarget::fixed_cell(1e4),
    )
    .unwrap();
    assert_eq!(sim.contact_count(), 32 * 6, "every FCC contact closed");
    sim
}

/// A tiny motion: grain displacements (m), rotations (rad) and the diagonal cell strain
/// (compression positive).
#[derive(Clone)]
struct Motion {
    u: Vec<DVec3>,
    theta: Vec<DVec3>,
    strain: DVec3,
}

/// Net forces, torques and the frozen-branch contact stress (Voigt, Pa) after one MD step that
/// makes the motion `sign · m`.
fn md_after(base: &Simulation, m: &Motion, sign: f64) -> (Vec<DVec3>, Vec<DVec3>, [f64; 6]) {
    let dt = base.dt();
    let mut state = base.state().clone();
    let g = &mut state.grains;
    for k in 0..g.len() {
        // the step's half kick adds F Δt/(2m): start from minus that, so that the half-step
        // velocity, which moves the grain and drives the law's tangential increment, is u/Δt
        g.velocities[k] = sign * m.u[k] / dt - base.forces()[k] * (0.5 * dt / g.masses[k]);
        g.spins[k] = sign * m.theta[k] / dt - base.torques()[k] * (0.5 * dt / g.inertia[k]);
    }
    state.strain_rate = sign * m.strain / dt;
    let mut sim = Simulation::from_state(state).unwrap();
    assert!(sim.step().is_none());
    assert_eq!(sim.rebuild_count(), base.rebuild_count());
    let before = base.contacts();
    let after = sim.contacts();
    assert_eq!(before.len(), after.len(), "no contact opened or closed");
    let v = base.cell().volume();
    let mut s = [0.0; 6];
    for (c0, c) in before.iter().zip(&after) {
        assert_eq!((c0.i, c0.j), (c.i, c.j));
        assert!(!c.sliding);
        let f = c.normal_force * c.normal + c.tangential_force;
        let r = c0.branch;
        let sym = |p: f64, q: f64, x: f64, y: f64| 0.5 * (p * y + q * x);
        s[0] += f.x * r.x / v;
        s[1] += f.y * r.y / v;
        s[2] += f.z * r.z / v;
        s[3] += sym(f.y, f.z, r.y, r.z) / v;
        s[4] += sym(f.x, f.z, r.x, r.z) / v;
        s[5] += sym(f.x, f.y, r.x, r.y) / v;
    }
    (sim.forces().to_vec(), sim.torques().to_vec(), s)
}

/// Largest difference over the largest entry, for forces, torques and stress separately.
fn errors(md: &StiffnessAction, k: &StiffnessAction) -> [f64; 3] {
    let rel = |a: &[DVec3], b: &[DVec3]| {
        let scale = b.iter().map(|x| x.abs().max_element()).fold(0.0, f64::max);
        let diff = a
            .iter()
            .zip(b)
            .map(|(x, y)| (*x - *y).abs().max_element())
            .fold(0.0, f64::max);
        if scale > 0.0 { diff / scale } else { diff }
    };
    let scale = k.stress.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let ds = md
        .stress
        .iter()
        .zip(&k.stress)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    [
        rel(&md.forces, &k.forces),
        rel(&md.torques, &k.torques),
        if scale > 0.0 { ds / scale } else { ds },
    ]
}

/// The MD's central difference for the motion `m`.
fn md_response(base: &Simulation, m: &Motion) -> StiffnessAction {
    let (fp, tp, sp) = md_after(base, m, 1.0);
    let (fm, tm, sm) = md_after(base, m, -1.0);
    let half = |a: &[DVec3], b: &[DVec3]| -> Vec<DVec3> {
        a.iter().zip(b).map(|(x, y)| 0.5 * (*x - *y)).collect()
    };
    StiffnessAction {
        forces: half(&fp, &fm),
        torques: half(&tp, &tm),
        stress: std::array::from_fn(|k| 0.5 * (sp[k] - sm[k])),
    }
}

fn matrix_response(net: &Network, m: &Motion) -> StiffnessAction {
    let options = ModuliOptions {
        geometric_terms: true,
        ..ModuliOptions::default()
    };
    let e = [m.strain.x, m.strain.y, m.strain.z, 0.0, 0.0, 0.0];
    stiffness_action(net, &options, &m.u, &m.theta, e).unwrap()
}

fn check(h0_over_a: f64, seed: u64) {
    let base = cluster(h0_over_a, seed);
    let net = granpack::protocol::network(&base);
    // the same network with the arms at R (what the matrix used before)
    let mut net_r = net.clone();
    for c in &mut net_r.contacts {
        c.arm_i = None;
        c.arm_j = None;
    }
    let n = base.grains().len();
    let a = base.mean_diameter();
    let h0 = h0_over_a * a;
    let eta = 3e-4; // motion amplitude / overlap: truncation (δ/h)² ≈ 1e-7
    let mut rng = Rng::new(seed + 100);
    let mut rand3 = |s: f64| {
        DVec3::new(
            2.0 * rng.uniform() - 1.0,
            2.0 * rng.uniform() - 1.0,
            2.0 * rng.uniform() - 1.0,
        ) * s
    };
    let zero = vec![DVec3::ZERO; n];
    let displacements: Vec<DVec3> = (0..n).map(|_| rand3(eta * h0)).collect();
    let rotations: Vec<DVec3> = (0..n).map(|_| rand3(eta * h0 / (0.5 * a))).collect();
    let cases = [
        (
            "grain displacements",
            Motion {
                u: displacements,
                theta: zero.clone(),
                strain: DVec3::ZERO,
            },
        ),
        (
            "grain rotations",
            Motion {
                u: zero.clone(),
                theta: rotations,
                strain: DVec3::ZERO,
            },
        ),
        (
            "cell strain",
            Motion {
                u: zero.clone(),
                theta: zero,
                strain: rand3(eta * h0 / a),
            },
        ),
    ];
    for (name, m) in &cases {
        let md = md_response(&base, m);
        let err = errors(&md, &matrix_response(&net, m));
        let err_r = errors(&md, &matrix_response(&net_r, m));
        eprintln!(
            "h/a = {h0_over_a:e}, {name}: |MD − K x|/|K x| forces {:.1e} torques {:.1e} stress {:.1e}; \
             with arms R: {:.1e} {:.1e} {:.1e}",
            err[0], err[1], err[2], err_r[0], err_r[1], err_r[2]
        );
        for (what, e) in ["forces", "torques", "stress"].iter().zip(err) {
            assert!(
                e < TOL,
                "h/a = {h0_over_a:e}, {name}: {what} differ by {e:e}"
            );
        }
        if *name == "grain rotations" {
            // the arms matter for rotations: the R matrix misses every row by ≈ h/(2R)
            let worst = err_r.iter().cloned().fold(f64::INFINITY, f64::min);
            assert!(
                worst > 10.0 * TOL,
                "h/a = {h0_over_a:e}: arms R should miss by > 10 TOL, got {err_r:?}"
            );
        }
    }
}

#[test]
fn stiffness_matrix_is_the_tangent_of_the_md_law_at_10_kpa_overlaps() {
    check(3e-5, 1);
}

#[test]
fn stiffness_matrix_is_the_tangent_of_the_md_law_at_100_mpa_overlaps() {
    check(1.2e-2, 2);
}
