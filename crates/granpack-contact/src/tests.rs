//! Unit and property tests of the contact law. Every reference is analytic (closed-form Hertz
//! and Mindlin expressions, finite differences, quadratures, exact rotations), not a rerun of
//! this code with other inputs.

use super::*;
use glam::DQuat;
use proptest::prelude::*;

const EPS: f64 = f64::EPSILON;

fn glass() -> Material {
    Material::default()
}

fn params(friction: f64, damping_ratio: f64, tangential: TangentialUpdate) -> ContactParams {
    ContactParams {
        friction,
        damping_ratio,
        tangential,
        ..ContactParams::from_material(&glass())
    }
}

/// Analytic K_N = 2E*√(R*h) written out independently of the crate's helpers.
fn analytic_kn(e_star: f64, ri: f64, rj: f64, h: f64) -> f64 {
    let r_star = ri * rj / (ri + rj);
    2.0 * e_star * (r_star * h).sqrt()
}

fn pair_at(n: DVec3, ri: f64, rj: f64, h: f64) -> PairState {
    PairState {
        branch: n * (ri + rj - h),
        radius_i: ri,
        radius_j: rj,
        effective_mass: 1e-6,
        ..PairState::default()
    }
}

fn tangential_part(out: &ContactOutput) -> DVec3 {
    out.force - out.normal_force * out.normal
}

// ---------------------------------------------------------------- Hertz -------------------

#[test]
fn hertz_force_is_paper_eq_1_for_equal_spheres() {
    let m = glass();
    let e_tilde = m.young_modulus / (1.0 - m.poisson_ratio * m.poisson_ratio);
    for &a in &[1e-4_f64, 1e-3, 2e-2] {
        for &x in &[1e-6_f64, 1e-4, 1e-2] {
            let h = x * a;
            let paper = e_tilde * a.sqrt() / 3.0 * h.powf(1.5);
            let f = hertz_force(e_tilde / 2.0, a / 4.0, h);
            assert!(
                (f / paper - 1.0).abs() < 1e-13,
                "a={a} h={h}: {f} vs {paper}"
            );
            // the full law gives the same elastic force for a pair of beads of diameter a
            let out = evaluate(
                &params(0.3, 0.98, TangentialUpdate::EnergyConsistent),
                &pair_at(DVec3::X, a / 2.0, a / 2.0, h),
                1e-8,
                &mut ContactHistory::default(),
            )
            .unwrap();
            // h is recomputed from d = a − h, hence a round-off of order ε a/h
            let tol = 1e-13 + 4.0 * EPS * a / h;
            assert!((out.elastic_normal_force / paper - 1.0).abs() < tol);
            assert!((out.deflection / h - 1.0).abs() < tol);
        }
    }
    assert_eq!(hertz_force(1e9, 1e-3, 0.0), 0.0);
    assert_eq!(hertz_force(1e9, 1e-3, -1e-6), 0.0);
    assert_eq!(hertz_stiffness(1e9, 1e-3, -1e-6), 0.0);
    assert_eq!(hertz_energy(1e9, 1e-3, -1e-6), 0.0);
}

#[test]
fn hertz_stiffness_is_the_derivative_of_the_force() {
    let e_star = glass().effective_modulus();
    for &(r, h) in &[(2.5e-4, 1e-8), (2.5e-4, 1e-6), (1e-3, 3e-5), (1e-5, 1e-7)] {
        let dh = 1e-4 * h;
        let fd = (hertz_force(e_star, r, h + dh) - hertz_force(e_star, r, h - dh)) / (2.0 * dh);
        let k = hertz_stiffness(e_star, r, h);
        // truncation (dh/h)²/16 ≈ 6·10⁻¹⁰, round-off ε h/dh ≈ 2·10⁻¹²
        assert!((k / fd - 1.0).abs() < 1e-8, "r={r} h={h}: K={k} fd={fd}");
        // K_N = (3/2) F_N / h (SPEC §2)
        assert!((k / (1.5 * hertz_force(e_star, r, h) / h) - 1.0).abs() < 1e-14);
    }
}

#[test]
fn hertz_energy_is_the_integral_of_the_force() {
    let e_star = glass().effective_modulus();
    for &(r, h) in &[(2.5e-4, 1e-6), (1e-3, 1e-4), (1e-5, 2e-8)] {
        // composite Simpson, 20000 intervals; the h^{3/2} singularity at 0 limits it to
        // O(N^{-5/2}) ≈ 10⁻¹¹ relative
        let n = 20_000;
        let step = h / n as f64;
        let mut sum = hertz_force(e_star, r, 0.0) + hertz_force(e_star, r, h);
        for k in 1..n {
            let w = if k % 2 == 1 { 4.0 } else { 2.0 };
            sum += w * hertz_force(e_star, r, k as f64 * step);
        }
        let simpson = sum * step / 3.0;
        let u = hertz_energy(e_star, r, h);
        assert!(
            (u / simpson - 1.0).abs() < 1e-9,
            "r={r} h={h}: {u} vs {simpson}"
        );
        // closed form (8/15) E* √R* h^{5/2}
        assert!((u / (8.0 / 15.0 * e_star * r.sqrt() * h.powf(2.5)) - 1.0).abs() < 1e-13);
    }
}

#[test]
fn params_from_glass() {
    let p = ContactParams::from_material(&glass());
    // E* = Ẽ/2 = 70 GPa / (2 (1 − 0.09)), α_T = 2(0.7)/(1.7)
    assert!((p.effective_modulus / (70e9 / (2.0 * 0.91)) - 1.0).abs() < 1e-14);
    assert!((p.stiffness_ratio - 1.4 / 1.7).abs() < 1e-15);
    assert_eq!((p.friction, p.damping_ratio), (0.3, 0.98));
    assert_eq!(p.tangential, TangentialUpdate::EnergyConsistent);
    assert_eq!(p.with_friction(0.0).friction, 0.0);
    assert_eq!(
        p.with_tangential(TangentialUpdate::Plain).tangential,
        TangentialUpdate::Plain
    );
}

#[test]
fn stiffnesses_of_an_unequal_pair() {
    let p = params(0.3, 0.0, TangentialUpdate::EnergyConsistent);
    let (ri, rj, h) = (0.3e-3, 0.7e-3, 2e-6);
    let n = DVec3::new(1.0, -2.0, 0.5).normalize();
    let out = evaluate(
        &p,
        &pair_at(n, ri, rj, h),
        1e-8,
        &mut ContactHistory::default(),
    )
    .unwrap();
    let kn = analytic_kn(p.effective_modulus, ri, rj, h);
    let tol = 1e-13 + 4.0 * EPS * (ri + rj) / h;
    assert!((out.normal_stiffness / kn - 1.0).abs() < tol);
    assert!((out.tangential_stiffness / (p.stiffness_ratio * kn) - 1.0).abs() < tol);
    assert!((out.elastic_normal_force / (2.0 / 3.0 * kn * h) - 1.0).abs() < tol);
    assert!((out.normal - n).length() < 4.0 * EPS);
    // at rest: no damping, no tangential force, the force is F_N n on j
    assert!((out.force - out.normal_force * n).length() < 4.0 * EPS * out.normal_force);
}

#[test]
fn open_contact_returns_none_and_resets_the_history() {
    let p = params(0.3, 0.98, TangentialUpdate::EnergyConsistent);
    let mut hist = ContactHistory {
        tangential_force: DVec3::new(0.0, 1e-3, 0.0),
        deflection: 1e-6,
    };
    let touching = PairState {
        branch: DVec3::X * 1e-3,
        ..pair_at(DVec3::X, 0.5e-3, 0.5e-3, 0.0)
    };
    assert!(
        evaluate(&p, &touching, 1e-8, &mut hist).is_none(),
        "h = 0 is open"
    );
    assert_eq!(hist, ContactHistory::default());
    assert!(hist.is_new());
    let apart = pair_at(DVec3::Y, 0.5e-3, 0.5e-3, -1e-6);
    assert!(evaluate(&p, &apart, 1e-8, &mut hist).is_none());
}

// ------------------------------------------------------ damping, Coulomb, μ = 0 ------------

#[test]
fn viscous_normal_force_is_a_fraction_of_critical_damping() {
    let zeta = 0.98;
    let p = params(0.3, zeta, TangentialUpdate::EnergyConsistent);
    let (ri, rj, h, m_star) = (0.5e-3, 0.4e-3, 1e-6, 3e-7);
    let kn = analytic_kn(p.effective_modulus, ri, rj, h);
    let f_el = 2.0 / 3.0 * kn * h;
    let tol = 1e-12;
    for &h_dot in &[1e-3, 1e-2, -1e-3] {
        // ḣ = −(v_j − v_i)·n: approaching when j moves towards i (−x)
        let pair = PairState {
            relative_velocity: DVec3::new(-h_dot, 0.0, 0.0),
            effective_mass: m_star,
            ..pair_at(DVec3::X, ri, rj, h)
        };
        let out = evaluate(&p, &pair, 1e-8, &mut ContactHistory::default()).unwrap();
        let visc = 2.0 * zeta * (m_star * kn).sqrt() * h_dot;
        assert!(f_el + visc > 0.0, "test case must stay unclipped");
        assert!(((out.normal_force - out.elastic_normal_force) / visc - 1.0).abs() < 1e-10);
        assert!((out.normal_force / (f_el + visc) - 1.0).abs() < tol);
        assert!((out.elastic_normal_force / f_el - 1.0).abs() < tol);
        assert_eq!(out.force, DVec3::new(out.normal_force, 0.0, 0.0));
    }
    // receding fast: the total normal force would be attractive, it is clipped at 0
    let h_dot = -2.0 * f_el / (2.0 * zeta * (m_star * kn).sqrt());
    let pair = PairState {
        relative_velocity: DVec3::new(-h_dot, 0.0, 0.0),
        effective_mass: m_star,
        ..pair_at(DVec3::X, ri, rj, h)
    };
    let out = evaluate(&p, &pair, 1e-8, &mut ContactHistory::default()).unwrap();
    assert_eq!(out.normal_force, 0.0);
    assert_eq!(out.force, DVec3::ZERO);
    assert!(
        (out.elastic_normal_force / f_el - 1.0).abs() < tol,
        "Hertz part still reported"
    );
    // ζ = 0: no damping at all
    let out = evaluate(
        &params(0.3, 0.0, p.tangential),
        &pair,
        1e-8,
        &mut ContactHistory::default(),
    )
    .unwrap();
    assert_eq!(out.normal_force, out.elastic_normal_force);
}

#[test]
fn coulomb_cap_sets_the_tangential_force_to_mu_times_the_elastic_normal_force() {
    let mu = 0.3;
    let p = params(mu, 0.98, TangentialUpdate::EnergyConsistent);
    let n = DVec3::new(0.3, 0.4, -0.5).normalize();
    let t1 = n.any_orthonormal_vector();
    let t2 = n.cross(t1);
    let mut hist = ContactHistory::default();
    let dt = 1e-7;
    // a small slip: below the cap
    let slow = PairState {
        relative_velocity: 1e-6 * t1,
        ..pair_at(n, 0.5e-3, 0.5e-3, 1e-6)
    };
    let out = evaluate(&p, &slow, dt, &mut hist).unwrap();
    assert!(!out.sliding);
    assert!(
        (tangential_part(&out) + out.tangential_stiffness * dt * 1e-6 * t1).length()
            < 1e-9 * out.tangential_stiffness * dt * 1e-6
    );
    // a large slip, turning direction: at the cap, opposing the slip
    for k in 0..10 {
        let dir = (t1 * (0.3 * k as f64).cos() + t2 * (0.3 * k as f64).sin()).normalize();
        let fast = PairState {
            relative_velocity: 10.0 * dir,
            ..slow
        };
        let out = evaluate(&p, &fast, dt, &mut hist).unwrap();
        let ft = hist.tangential_force;
        assert!(out.sliding);
        assert!((ft.length() / (mu * out.elastic_normal_force) - 1.0).abs() < 1e-14);
        assert!(ft.dot(n).abs() < 1e-12 * ft.length());
        assert!(ft.dot(dir) < 0.0, "friction opposes the sliding of j");
        assert!((tangential_part(&out) - ft).length() < 1e-12 * out.normal_force);
    }
}

#[test]
fn zero_friction_gives_exactly_zero_tangential_force_and_torques() {
    let p = params(0.0, 0.98, TangentialUpdate::EnergyConsistent);
    let n = DVec3::new(0.2, -0.9, 0.4).normalize();
    let mut hist = ContactHistory {
        tangential_force: n.any_orthonormal_vector(), // stale force from a frictional stage
        deflection: 2e-6,
    };
    for k in 0..20 {
        let pair = PairState {
            relative_velocity: DVec3::new(1e-2, -3e-2, 2e-2) * (k as f64 - 7.0),
            spin_i: DVec3::new(3.0, 1.0, -2.0),
            spin_j: DVec3::new(-5.0, 2.0, 1.0),
            ..pair_at(n, 0.5e-3, 0.6e-3, 1e-6 * (1.0 + 0.1 * k as f64))
        };
        let out = evaluate(&p, &pair, 1e-7, &mut hist).unwrap();
        assert_eq!(hist.tangential_force, DVec3::ZERO);
        assert_eq!(out.force, out.normal_force * out.normal);
        assert_eq!(out.torque_i, DVec3::ZERO);
        assert_eq!(out.torque_j, DVec3::ZERO);
        assert!(!out.sliding);
        assert!(
            out.tangential_stiffness > 0.0,
            "K_T is still reported for the moduli"
        );
    }
}

#[test]
fn friction_opposes_the_motion_of_the_contact_points() {
    // i spins about +z, n = +x: i's surface point at the contact moves along +y, so j's
    // contact point moves along −y relative to i's. i drags j along +y, and the reaction
    // on i brakes its spin.
    let p = params(0.3, 0.0, TangentialUpdate::EnergyConsistent);
    let (ri, rj, h, omega, dt) = (0.5e-3, 0.4e-3, 1e-6, 10.0, 1e-8);
    let pair = PairState {
        spin_i: DVec3::Z * omega,
        ..pair_at(DVec3::X, ri, rj, h)
    };
    let out = evaluate(&p, &pair, dt, &mut ContactHistory::default()).unwrap();
    let kt = p.stiffness_ratio * analytic_kn(p.effective_modulus, ri, rj, h);
    let expected = kt * dt * (ri - h / 2.0) * omega; // F_T on j along +y
    let ft = tangential_part(&out);
    assert!((ft - DVec3::Y * expected).length() < 1e-10 * expected);
    assert!(out.torque_i.z < 0.0, "the contact brakes the spin of i");
    assert!((out.torque_i.z + (ri - h / 2.0) * expected).abs() < 1e-10 * expected * ri);
    // j receives the same tangential force at its contact point: torque about −z too
    assert!((out.torque_j.z + (rj - h / 2.0) * expected).abs() < 1e-10 * expected * rj);
}

#[test]
fn energy_consistent_rescale_only_when_the_deflection_decreases() {
    for rule in [TangentialUpdate::EnergyConsistent, TangentialUpdate::Plain] {
        let p = params(10.0, 0.0, rule);
        let (ri, rj, dt) = (0.5e-3, 0.5e-3, 1e-7);
        let mut hist = ContactHistory::default();
        let slide = PairState {
            relative_velocity: DVec3::Y * 1e-3,
            ..pair_at(DVec3::X, ri, rj, 2e-6)
        };
        evaluate(&p, &slide, dt, &mut hist).unwrap();
        let f0 = hist.tangential_force;
        let h0 = hist.deflection;
        // unload normally at fixed u_T
        let out = evaluate(&p, &pair_at(DVec3::X, ri, rj, 1e-6), dt, &mut hist).unwrap();
        let ratio = hist.tangential_force.length() / f0.length();
        let expected = match rule {
            TangentialUpdate::EnergyConsistent => (out.deflection / h0).sqrt(),
            TangentialUpdate::Plain => 1.0,
        };
        assert!(
            (ratio - expected).abs() < 1e-14,
            "{rule:?}: {ratio} vs {expected}"
        );
        // reload normally: never rescaled upwards
        let f1 = hist.tangential_force;
        evaluate(&p, &pair_at(DVec3::X, ri, rj, 3e-6), dt, &mut hist).unwrap();
        assert!((hist.tangential_force - f1).length() < 1e-15 * f1.length());
    }
}

// ------------------------------------------------------------- Elata–Berryman --------------

/// Drives one contact through a path in the (h, u_T) plane with a fixed normal and records the
/// work done **on** the contact, `W = Σ [F̄_N Δh − F̄_T·Δu_T]` (trapezoidal rule on the law's
/// own output forces; `F_T` is the force on j and `u_T` the displacement of j relative to i,
/// so `−F_T·Δu_T` is the work received, and `F_N Δh` likewise since `Δd = −Δh`).
struct LoadingPath {
    params: ContactParams,
    hist: ContactHistory,
    n: DVec3,
    t: DVec3,
    radii: (f64, f64),
    dt: f64,
    h: f64,
    u: f64,
    f_n: f64,
    f_t: DVec3,
    work: f64,
    steps: usize,
    sliding: bool,
    k_t: f64,
}

impl LoadingPath {
    fn new(params: ContactParams, h: f64) -> Self {
        let n = DVec3::new(0.36, -0.48, 0.8).normalize();
        let mut path = Self {
            params,
            hist: ContactHistory::default(),
            n,
            t: n.any_orthonormal_vector(),
            radii: (0.5e-3, 0.5e-3),
            dt: 1e-6,
            h,
            u: 0.0,
            f_n: 0.0,
            f_t: DVec3::ZERO,
            work: 0.0,
            steps: 0,
            sliding: false,
            k_t: 0.0,
        };
        let out = path.evaluate(h, DVec3::ZERO);
        path.f_n = out.normal_force;
        path.f_t = tangential_part(&out);
        path
    }

    fn evaluate(&mut self, h: f64, velocity: DVec3) -> ContactOutput {
        let pair = PairState {
            relative_velocity: velocity,
            ..pair_at(self.n, self.radii.0, self.radii.1, h)
        };
        evaluate(&self.params, &pair, self.dt, &mut self.hist).expect("closed contact")
    }

    /// One step to (h, u); with ζ = 0 only the tangential velocity matters.
    fn go(&mut self, h: f64, u: f64) {
        let du = (u - self.u) * self.t;
        let dh = h - self.h;
        let out = self.evaluate(h, (du - dh * self.n) / self.dt);
        let f_t = tangential_part(&out);
        self.work += 0.5 * (self.f_n + out.normal_force) * dh - 0.5 * (self.f_t + f_t).dot(du);
        self.h = h;
        self.u = u;
        self.f_n = out.normal_force;
        self.f_t = f_t;
        self.k_t = out.tangential_stiffness;
        self.sliding |= out.sliding;
        self.steps += 1;
    }
}

/// Lattice of the (h, u) plane: the same lattice point always gives bit-identical h, so the
/// trapezoidal normal work of a closed lattice loop cancels to round-off.
struct Lattice {
    h_lo: f64,
    dh: f64,
    du: f64,
}

impl Lattice {
    fn h(&self, i: i64) -> f64 {
        self.h_lo + self.dh * i as f64
    }
    fn u(&self, j: i64) -> f64 {
        self.du * j as f64
    }
    /// Walk from (i0, j0) to (i1, j1) along h first if `h_first`, one lattice step at a time.
    fn walk(&self, path: &mut LoadingPath, from: (i64, i64), to: (i64, i64)) {
        let (mut i, mut j) = from;
        while i != to.0 {
            i += (to.0 - i).signum();
            path.go(self.h(i), self.u(j));
        }
        while j != to.1 {
            j += (to.1 - j).signum();
            path.go(self.h(i), self.u(j));
        }
    }
}

/// K_T(h) = α_T 2E*√(R*h) for the loading-path geometry.
fn k_t(p: &ContactParams, h: f64) -> f64 {
    p.stiffness_ratio * analytic_kn(p.effective_modulus, 0.5e-3, 0.5e-3, h)
}

#[test]
fn elata_berryman_loops() {
    // beads of 1 mm glass, h1 = 1 µm (h/a = 10⁻³), h2 = 2 µm, U = 0.1 µm; μ = 0.3 is never
    // reached (max |F_T|/F_N ≈ 0.18), checked below.
    let (nh, nu) = (200_i64, 200_i64);
    let (h1, h2, big_u) = (1e-6, 2e-6, 1e-7);
    let lat = Lattice {
        h_lo: h1,
        dh: (h2 - h1) / nh as f64,
        du: big_u / nu as f64,
    };
    println!(
        "Elata–Berryman loops, 1 mm glass beads, h1 = {h1:e} m, h2 = {h2:e} m, U = {big_u:e} m"
    );
    let mut results = Vec::new();
    for rule in [TangentialUpdate::EnergyConsistent, TangentialUpdate::Plain] {
        let p = params(0.3, 0.0, rule);
        let (k1, k2) = (k_t(&p, lat.h(0)), k_t(&p, lat.h(nh)));
        let scale = 0.5 * (k2 - k1) * big_u * big_u; // analytic |net work| of the EB loop

        // (i) elastic loop: load normally at u = 0, load and unload tangentially at h2,
        // unload normally. h never decreases while u ≠ 0: both laws are exactly elastic.
        let mut elastic = LoadingPath::new(p, lat.h(0));
        lat.walk(&mut elastic, (0, 0), (nh, 0));
        let received = elastic.work;
        lat.walk(&mut elastic, (nh, 0), (nh, nu));
        let received_t = elastic.work - received;
        lat.walk(&mut elastic, (nh, nu), (nh, 0));
        lat.walk(&mut elastic, (nh, 0), (0, 0));
        assert!(!elastic.sliding);
        println!(
            "  {rule:?}: elastic loop  W_net = {:+.3e} J  (normal work in {:.3e} J, tangential in {:.3e} J = K_T(h2)U²/2 {:.3e} J)",
            elastic.work,
            received,
            received_t,
            0.5 * k2 * big_u * big_u
        );
        assert!((received_t / (0.5 * k2 * big_u * big_u) - 1.0).abs() < 1e-9);
        assert!(
            elastic.work.abs() < 1e-12 * (received + received_t),
            "{rule:?}: {}",
            elastic.work
        );

        // (ii) Elata & Berryman's loop: load tangentially at h2, unload normally at fixed U
        // (h2 → h1), unload tangentially at h1, reload normally at u = 0.
        let mut eb = LoadingPath::new(p, lat.h(0));
        lat.walk(&mut eb, (0, 0), (nh, 0));
        let w_normal_in = eb.work;
        lat.walk(&mut eb, (nh, 0), (nh, nu));
        lat.walk(&mut eb, (nh, nu), (0, nu));
        lat.walk(&mut eb, (0, nu), (0, 0));
        let w_start = eb.work;
        lat.walk(&mut eb, (0, 0), (nh, 0));
        let w_loop = eb.work - w_normal_in; // the closed loop starting and ending at (h2, 0)
        lat.walk(&mut eb, (nh, 0), (0, 0));
        assert!(!eb.sliding);
        let residual = eb.hist.tangential_force.length();
        println!(
            "  {rule:?}: EB loop       W_net = {:+.4e} J over (h1,0)→(h2,0)→(h2,U)→(h1,U)→(h1,0), loop at h2: {:+.4e} J; (K2−K1)U²/2 = {:.4e} J; residual |F_T| at u=0: {:.3e} N",
            w_start, w_loop, scale, residual
        );
        results.push((w_start, 0.5 * k2 * big_u * big_u));
        match rule {
            TangentialUpdate::EnergyConsistent => {
                // dissipates exactly (K2 − K1) U²/2 and returns to F_T = 0
                assert!((w_start / scale - 1.0).abs() < 1e-6, "{w_start} vs {scale}");
                assert!(residual < 1e-12 * k2 * big_u);
            }
            TangentialUpdate::Plain => {
                // creates (K2 − K1) U²/2 and keeps a residual force (K2 − K1) U at u = 0
                assert!(
                    (w_start / -scale - 1.0).abs() < 1e-6,
                    "{w_start} vs {}",
                    -scale
                );
                assert!((residual / ((k2 - k1) * big_u) - 1.0).abs() < 1e-6);
            }
        }
        assert!(w_loop.signum() == w_start.signum());
    }
    println!(
        "  per loop, relative to the tangential work put in K_T(h2)U²/2: consistent {:+.2} %, plain {:+.2} %",
        100.0 * results[0].0 / results[0].1,
        100.0 * results[1].0 / results[1].1
    );
}

#[test]
fn elata_berryman_smooth_loop() {
    // Half ellipse h = h_m + A cos t, u = B sin t (t: 0 → π, simultaneous changes of h and u,
    // in Elata & Berryman's sense), closed by normal reloading at u = 0. 4000 + 4000 steps;
    // the discretization error of the trapezoidal work is O(N⁻²) of the energies involved.
    let (h_m, amp, big_b, n_arc) = (1.5e-6, 0.5e-6, 1e-7, 4000);
    let mut figures = Vec::new();
    for rule in [TangentialUpdate::EnergyConsistent, TangentialUpdate::Plain] {
        let p = params(0.3, 0.0, rule);
        let mut path = LoadingPath::new(p, h_m + amp);
        for k in 1..=n_arc {
            let t = std::f64::consts::PI * k as f64 / n_arc as f64;
            path.go(h_m + amp * t.cos(), big_b * t.sin());
        }
        let h_lo = path.h;
        for k in 1..=n_arc {
            path.go(h_lo + (h_m + amp - h_lo) * k as f64 / n_arc as f64, 0.0);
        }
        assert!(!path.sliding);
        let scale = 0.5 * k_t(&p, h_m + amp) * big_b * big_b;
        println!(
            "smooth EB loop, {rule:?}: W_net = {:+.4e} J = {:+.4} × K_T(h_max)B²/2",
            path.work,
            path.work / scale
        );
        figures.push(path.work / scale);
    }
    assert!(
        figures[0] > 1e-3,
        "consistent law: net dissipation, got {}",
        figures[0]
    );
    assert!(
        figures[1] < -1e-2,
        "plain law: energy created, got {}",
        figures[1]
    );
}

#[derive(Debug, Clone, Copy)]
enum Move {
    H(i64),
    U(i64),
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    /// Random closed lattice loops (pure normal or pure tangential steps, any order) below the
    /// Coulomb limit: the energy-consistent law never returns more work than it received.
    /// Tolerance: 10⁻¹² of Σ|work per step| (round-off of the sum; the tangential legs are
    /// integrated exactly by the trapezoid rule and the normal legs cancel on the lattice).
    #[test]
    fn energy_consistent_law_never_creates_energy(
        moves in prop::collection::vec(
            prop_oneof![(-1i64..=1).prop_map(Move::H), (-1i64..=1).prop_map(Move::U)], 1..300),
        start in 0i64..=20,
    ) {
        let lat = Lattice { h_lo: 1e-6, dh: 5e-8, du: 1e-8 };
        let p = params(1e3, 0.0, TangentialUpdate::EnergyConsistent);
        let mut path = LoadingPath::new(p, lat.h(start));
        let (mut i, mut j) = (start, 0i64);
        let mut abs_work = 0.0;
        let mut last = 0.0;
        let mut step = |path: &mut LoadingPath, i: i64, j: i64| {
            path.go(lat.h(i), lat.u(j));
            abs_work += (path.work - last).abs();
            last = path.work;
        };
        for m in moves {
            match m {
                Move::H(s) if (0..=40).contains(&(i + s)) && s != 0 => { i += s; step(&mut path, i, j); }
                Move::U(s) if (-30..=30).contains(&(j + s)) && s != 0 => { j += s; step(&mut path, i, j); }
                _ => {}
            }
        }
        while j != 0 { j -= j.signum(); step(&mut path, i, j); }
        while i != start { i += (start - i).signum(); step(&mut path, i, j); }
        prop_assert!(!path.sliding);
        prop_assert!(path.work >= -1e-12 * abs_work, "W = {} (Σ|w| = {})", path.work, abs_work);
        // the bound is W ≥ |F_T|²/(2K_T) left in the contact
        let stored = tangential_energy(path.hist.tangential_force, path.k_t);
        prop_assert!(path.work >= stored - 1e-12 * abs_work, "W = {} < stored {}", path.work, stored);
    }
}

// --------------------------------------------- symmetry, rigid motions, objectivity --------

fn unit(cos_theta: f64, phi: f64) -> DVec3 {
    let s = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    DVec3::new(s * phi.cos(), s * phi.sin(), cos_theta)
}

fn vec3() -> impl Strategy<Value = DVec3> {
    (-1.0..1.0f64, -1.0..1.0f64, -1.0..1.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn direction() -> impl Strategy<Value = DVec3> {
    (-1.0..1.0f64, 0.0..std::f64::consts::TAU).prop_map(|(c, p)| unit(c, p))
}

fn swapped(pair: &PairState) -> PairState {
    PairState {
        branch: -pair.branch,
        radius_i: pair.radius_j,
        radius_j: pair.radius_i,
        effective_mass: pair.effective_mass,
        relative_velocity: -pair.relative_velocity,
        spin_i: pair.spin_j,
        spin_j: pair.spin_i,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Newton's third law under the exchange i ↔ j, and conservation of the pair's angular
    /// momentum: τ_i + τ_j + (r_i − p) × (−f) + (r_j − p) × f = 0 about any point p
    /// (in particular about the contact point). Several steps of random motion, with sliding
    /// and damping; tolerances are a few ε of the magnitudes involved.
    #[test]
    fn newton_third_law_and_angular_momentum(
        ri in 0.2e-3..1e-3f64, rj in 0.2e-3..1e-3f64,
        overlap in 1e-5..1e-2f64,
        n0 in direction(),
        tilts in prop::collection::vec(vec3(), 6),
        vels in prop::collection::vec(vec3(), 6),
        spins in prop::collection::vec((vec3(), vec3()), 6),
        r_i in vec3(), p in vec3(),
        mu in 0.05..1.0f64,
        plain in any::<bool>(),
    ) {
        let rule = if plain { TangentialUpdate::Plain } else { TangentialUpdate::EnergyConsistent };
        let prm = params(mu, 0.98, rule);
        let r_star = ri * rj / (ri + rj);
        let dt = 1e-7;
        let (mut ha, mut hb) = (ContactHistory::default(), ContactHistory::default());
        for k in 0..6 {
            let n = (n0 + 0.05 * tilts[k]).normalize();
            let h = overlap * r_star * (1.0 + 0.3 * tilts[k].x);
            let pair = PairState {
                branch: n * (ri + rj - h),
                radius_i: ri, radius_j: rj,
                effective_mass: 1e-6,
                relative_velocity: 1e-2 * vels[k],
                spin_i: 30.0 * spins[k].0, spin_j: 30.0 * spins[k].1,
            };
            let a = evaluate(&prm, &pair, dt, &mut ha).unwrap();
            let b = evaluate(&prm, &swapped(&pair), dt, &mut hb).unwrap();
            let f = a.force.length();
            prop_assert!((a.force + b.force).length() <= 1e-13 * f);
            prop_assert!((a.torque_i - b.torque_j).length() <= 1e-13 * f * ri);
            prop_assert!((a.torque_j - b.torque_i).length() <= 1e-13 * f * rj);
            prop_assert!((ha.tangential_force + hb.tangential_force).length() <= 1e-13 * f);
            prop_assert_eq!(a.sliding, b.sliding);

            // angular momentum, about an arbitrary point p and about the contact point
            let r_i = 1e-2 * r_i;
            let r_j = r_i + pair.branch;
            let p = 1e-2 * p;
            let l_dot = a.torque_i + a.torque_j + (r_i - p).cross(-a.force) + (r_j - p).cross(a.force);
            let lever = (r_i - p).length() + (r_j - p).length();
            prop_assert!(l_dot.length() <= 32.0 * EPS * f * (lever + ri + rj), "{l_dot:?}");
            let r_c = r_i + (ri - 0.5 * a.deflection) * a.normal;
            let l_dot_c = a.torque_i + a.torque_j + (r_i - r_c).cross(-a.force) + (r_j - r_c).cross(a.force);
            prop_assert!(l_dot_c.length() <= 32.0 * EPS * f * (ri + rj), "{l_dot_c:?}");
        }
    }

    /// A rigid translation (v_i = v_j, zero spins) changes nothing: starting from a new contact
    /// F_T stays exactly zero, and a pre-loaded F_T stays unchanged to round-off.
    #[test]
    fn rigid_translation_gives_no_tangential_force(
        ri in 0.2e-3..1e-3f64, rj in 0.2e-3..1e-3f64, overlap in 1e-5..1e-2f64,
        n in direction(), v in vec3(), preload_angle in 0.0..std::f64::consts::TAU,
    ) {
        let prm = params(0.3, 0.98, TangentialUpdate::EnergyConsistent);
        let h = overlap * ri * rj / (ri + rj);
        let v_i = 0.1 * v;
        let v_j = 0.1 * v;
        let pair = PairState { relative_velocity: v_j - v_i, ..pair_at(n, ri, rj, h) };
        let mut hist = ContactHistory::default();
        for _ in 0..50 {
            let out = evaluate(&prm, &pair, 1e-7, &mut hist).unwrap();
            prop_assert_eq!(hist.tangential_force, DVec3::ZERO);
            prop_assert_eq!(out.torque_i, DVec3::ZERO);
            prop_assert_eq!(out.torque_j, DVec3::ZERO);
        }
        let f_el = hertz_force(prm.effective_modulus, ri * rj / (ri + rj), h);
        // a pre-loaded force below the cap, ⟂ n, in a random direction
        let t1 = n.any_orthonormal_vector();
        let t2 = n.cross(t1);
        let ft0 = 0.2 * f_el * (t1 * preload_angle.cos() + t2 * preload_angle.sin());
        hist.tangential_force = ft0;
        for _ in 0..50 {
            evaluate(&prm, &pair, 1e-7, &mut hist).unwrap();
        }
        prop_assert!((hist.tangential_force - ft0).length() <= 1e-13 * f_el);
    }

    /// A rigid rotation of the pair (v_j − v_i = Ω × r_ij, ω_i = ω_j = Ω, branch rotated by
    /// Ω Δt each step) from a new contact gives no tangential force. The only source is the
    /// round-off of v_c = Ω × r_ij − (ℓ_i + ℓ_j) Ω × n, |δv_c| ≲ 8ε|Ω|d, so the bound is
    /// |F_T| ≤ steps · K_T Δt · 8ε|Ω|d.
    #[test]
    fn rigid_rotation_gives_no_tangential_force(
        ri in 0.2e-3..1e-3f64, rj in 0.2e-3..1e-3f64, overlap in 1e-5..1e-2f64,
        n0 in direction(), axis in direction(), angle_step in 1e-4..1e-2f64,
        v in vec3(),
    ) {
        let prm = params(0.3, 0.98, TangentialUpdate::EnergyConsistent);
        let dt = 1e-6;
        let omega = axis * (angle_step / dt);
        let h = overlap * ri * rj / (ri + rj);
        let q = DQuat::from_scaled_axis(omega * dt);
        let mut branch = n0 * (ri + rj - h);
        let mut hist = ContactHistory::default();
        let steps = 200;
        let mut max_ft: f64 = 0.0;
        let mut kt: f64 = 0.0;
        for _ in 0..steps {
            branch = q * branch;
            let v_i = 0.1 * v; // any common translation on top
            let v_j = v_i + omega.cross(branch);
            let pair = PairState {
                branch, radius_i: ri, radius_j: rj, effective_mass: 1e-6,
                relative_velocity: v_j - v_i, spin_i: omega, spin_j: omega,
            };
            let out = evaluate(&prm, &pair, dt, &mut hist).unwrap();
            max_ft = max_ft.max(hist.tangential_force.length());
            kt = kt.max(out.tangential_stiffness);
            // ζ: ḣ is zero up to round-off as well
            prop_assert!((out.normal_force / out.elastic_normal_force - 1.0).abs() < 1e-9);
        }
        let bound = steps as f64 * kt * dt * 8.0 * EPS * omega.length() * (ri + rj);
        prop_assert!(max_ft <= bound, "max |F_T| = {max_ft:e} > {bound:e}");
    }

    /// Objectivity: a loaded contact (|F_T| = 0.5 μ F_N^el) rotated rigidly over 1000 small
    /// steps keeps |F_T| and stays ⟂ n. Tolerances on |F_T|/|F_T0|: 10⁻¹² plus the round-off
    /// increments of the rigid-rotation test, steps · K_T Δt 8ε|Ω|d / |F_T0|; the
    /// energy-consistent law also rescales by √(h_new/h_old) whenever the round-off of d makes
    /// h decrease by an ulp, which adds at most steps · 4ε d/h. The direction must
    /// be the exactly rotated initial force within Φ·φ (total angle × angle per step: the
    /// first-order frame rotation errs by O(φ²) per step).
    #[test]
    fn tangential_force_is_objective_under_rigid_rotation(
        ri in 0.2e-3..1e-3f64, rj in 0.2e-3..1e-3f64, overlap in 1e-5..1e-2f64,
        n0 in direction(), axis in direction(), angle_step in 1e-4..3e-3f64,
        slip_angle in 0.0..std::f64::consts::TAU,
        plain in any::<bool>(),
    ) {
        let rule = if plain { TangentialUpdate::Plain } else { TangentialUpdate::EnergyConsistent };
        let mu = 0.5;
        let prm = params(mu, 0.0, rule);
        let dt = 1e-6;
        let h = overlap * ri * rj / (ri + rj);
        let mut branch = n0 * (ri + rj - h);
        let mut hist = ContactHistory::default();
        // load tangentially in 10 steps at fixed branch
        let t1 = n0.any_orthonormal_vector();
        let slip_dir = t1 * slip_angle.cos() + n0.cross(t1) * slip_angle.sin();
        let out0 = evaluate(&prm, &pair_at(n0, ri, rj, h), dt, &mut hist).unwrap();
        let u = 0.5 * mu * out0.elastic_normal_force / out0.tangential_stiffness;
        for _ in 0..10 {
            let pair = PairState { relative_velocity: slip_dir * (u / (10.0 * dt)), ..pair_at(n0, ri, rj, h) };
            evaluate(&prm, &pair, dt, &mut hist).unwrap();
        }
        let ft0 = hist.tangential_force;
        let mag0 = ft0.length();
        prop_assert!((mag0 / (0.5 * mu * out0.elastic_normal_force) - 1.0).abs() < 1e-9);

        let omega = axis * (angle_step / dt);
        let q = DQuat::from_scaled_axis(omega * dt);
        let steps = 1000;
        let d = branch.length();
        let kt = out0.tangential_stiffness;
        let tol_mag = 1e-12 + steps as f64 * kt * dt * 8.0 * EPS * omega.length() * d / mag0 + match rule {
            TangentialUpdate::Plain => 0.0,
            TangentialUpdate::EnergyConsistent => steps as f64 * 4.0 * EPS * d / h,
        };
        for _ in 0..steps {
            branch = q * branch;
            let pair = PairState {
                branch, radius_i: ri, radius_j: rj, effective_mass: 1e-6,
                relative_velocity: omega.cross(branch), spin_i: omega, spin_j: omega,
            };
            let out = evaluate(&prm, &pair, dt, &mut hist).unwrap();
            let ft = hist.tangential_force;
            prop_assert!(!out.sliding);
            prop_assert!((ft.length() / mag0 - 1.0).abs() <= tol_mag,
                "|F_T| drift {:e} > {tol_mag:e}", ft.length() / mag0 - 1.0);
            prop_assert!(ft.dot(out.normal).abs() <= 1e-12 * mag0);
        }
        let total = DQuat::from_scaled_axis(omega * dt * steps as f64);
        let exact = total * ft0;
        let phi_total = angle_step * steps as f64;
        let err = (hist.tangential_force - exact).length() / mag0;
        prop_assert!(err <= phi_total * angle_step + tol_mag + 1e-9, "direction error {err:e}");
    }
}

#[test]
fn nan_input_propagates_instead_of_opening_the_contact() {
    let p = params(0.3, 0.98, TangentialUpdate::EnergyConsistent);
    let pair = PairState {
        branch: DVec3::new(f64::NAN, 0.0, 0.0),
        ..pair_at(DVec3::X, 5e-4, 5e-4, 1e-6)
    };
    let out = evaluate(&p, &pair, 1e-8, &mut ContactHistory::default()).expect("not dropped");
    assert!(out.force.is_nan());
}

/// Four random contacts in lanes give the bits of four scalar evaluations: open and closed
/// pairs, new and loaded histories, loading and unloading, sliding and sticking, both
/// tangential rules, with and without damping and friction, and non-finite input.
#[test]
fn four_lanes_equal_four_scalar_evaluations_bit_for_bit() {
    lanes_equal_scalar_evaluations_bit_for_bit::<F64x4>();
}

#[test]
fn eight_lanes_equal_eight_scalar_evaluations_bit_for_bit() {
    lanes_equal_scalar_evaluations_bit_for_bit::<F64x8>();
}

/// Each lane of `T` equals the scalar law on the same input, bit for bit, over random
/// contacts: open, new, carried and sliding, both tangential rules, both lever arms, μ = 0,
/// damping on and off, and NaN.
fn lanes_equal_scalar_evaluations_bit_for_bit<T: Lanes>() {
    use granpack_core::Rng;
    let mut rng = Rng::new(7);
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    let mut checked = [0usize; 4]; // open, new, carried, sliding
    for case in 0..16000 / T::N {
        let friction = [0.0, 0.3, 1e-3][case % 3];
        let damping = [0.0, 0.98][(case / 3) % 2];
        let rule = [TangentialUpdate::EnergyConsistent, TangentialUpdate::Plain][(case / 6) % 2];
        let prm = ContactParams {
            reduced_model: case % 13 != 0,
            lever_arm: [LeverArm::Consistent, LeverArm::Lammps][(case / 12) % 2],
            ..params(friction, damping, rule)
        };
        let dt = 1e-7;
        let mut lanes = LawInput::<T>::default();
        let mut scalar = Vec::new();
        for l in 0..T::N {
            let (ri, rj) = (u(0.3e-3, 0.6e-3), u(0.3e-3, 0.6e-3));
            let h = u(-2e-6, 5e-6);
            let n = DVec3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)).normalize();
            let mut branch = n * (ri + rj - h);
            if case % 97 == 5 && l == 1 {
                branch.x = f64::NAN;
            }
            let v3 = |u: &mut dyn FnMut(f64, f64) -> f64, s: f64| {
                DVec3::new(u(-s, s), u(-s, s), u(-s, s))
            };
            let pair = PairState {
                branch,
                radius_i: ri,
                radius_j: rj,
                effective_mass: 1e-6,
                relative_velocity: v3(&mut u, 1e-2),
                spin_i: v3(&mut u, 10.0),
                spin_j: v3(&mut u, 10.0),
            };
            let k = PairConstants::new(&prm, ri, rj, u(1e-6, 2e-6), u(1e-6, 2e-6));
            let hist = if u(0.0, 1.0) < 0.2 {
                ContactHistory::default()
            } else {
                ContactHistory {
                    tangential_force: v3(&mut u, 1e-3),
                    deflection: h * u(0.9, 1.1),
                }
            };
            let put = |dst: &mut V3<T>, a: DVec3| {
                dst.x.set(l, a.x);
                dst.y.set(l, a.y);
                dst.z.set(l, a.z);
            };
            put(&mut lanes.branch, pair.branch);
            put(&mut lanes.relative_velocity, pair.relative_velocity);
            put(&mut lanes.spin_i, pair.spin_i);
            put(&mut lanes.spin_j, pair.spin_j);
            put(&mut lanes.tangential_force, hist.tangential_force);
            lanes.radius_i.set(l, ri);
            lanes.radius_j.set(l, rj);
            lanes.stiffness_coefficient.set(l, k.stiffness_coefficient);
            lanes.damping_coefficient.set(l, k.damping_coefficient);
            lanes.deflection.set(l, hist.deflection);
            let mut h1 = hist;
            let out = evaluate_with(&prm, &k, &pair, dt, &mut h1);
            scalar.push((out, h1, hist));
        }
        let o = law(&prm, dt, &lanes);
        let get = |a: &V3<T>, l: usize| DVec3::new(a.x.get(l), a.y.get(l), a.z.get(l));
        for (l, (out, h1, h0)) in scalar.iter().enumerate() {
            let bits = |a: DVec3| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits()];
            assert_eq!(T::lane(&o.closed, l), out.is_some(), "case {case} lane {l}");
            let Some(out) = out else {
                checked[0] += 1;
                continue;
            };
            if h0.is_new() {
                checked[1] += 1;
            } else {
                checked[2] += 1;
            }
            if out.sliding {
                checked[3] += 1;
            }
            let f = |x: f64| x.to_bits();
            assert_eq!(
                bits(get(&o.force, l)),
                bits(out.force),
                "case {case} lane {l}"
            );
            assert_eq!(bits(get(&o.torque_i, l)), bits(out.torque_i), "case {case}");
            assert_eq!(bits(get(&o.torque_j, l)), bits(out.torque_j), "case {case}");
            assert_eq!(bits(get(&o.normal, l)), bits(out.normal), "case {case}");
            assert_eq!(bits(get(&o.tangential_force, l)), bits(h1.tangential_force));
            assert_eq!(f(o.deflection.get(l)), f(out.deflection));
            assert_eq!(f(o.normal_force.get(l)), f(out.normal_force));
            assert_eq!(
                f(o.elastic_normal_force.get(l)),
                f(out.elastic_normal_force)
            );
            assert_eq!(f(o.normal_stiffness.get(l)), f(out.normal_stiffness));
            assert_eq!(T::lane(&o.sliding, l), out.sliding);
        }
    }
    assert!(checked.iter().all(|&c| c > 100), "coverage {checked:?}");
}

/// The lever arms of the two conventions, against the closed-form increment of a pure spin:
/// grain j spinning at ω ⟂ n (centres at rest) moves its contact point by `ℓ_v ω × (−n)` per
/// unit time, so a new contact gets `F_T = −K_T Δt ℓ_v (ω × (−n))` with `ℓ_v = R_j − h/2`
/// (consistent) or `R_j` (LAMMPS), and both conventions give the torques `τ = ℓ F_T × n` with
/// `ℓ = R − h/2`. A rigid rotation of the pair loads the LAMMPS contact by `K_T Δt h Ω` per step
/// (the two contact points are `h` apart) and not the consistent one.
#[test]
fn lever_arm_conventions_for_the_velocity_and_the_torques() {
    let (ri, rj, h, dt) = (0.4e-3, 0.6e-3, 2e-6, 1e-7);
    let n = DVec3::new(1.0, 2.0, -0.5).normalize();
    let omega = n.any_orthonormal_vector() * 30.0; // ⟂ n
    let pair = PairState {
        spin_j: omega,
        ..pair_at(n, ri, rj, h)
    };
    for (arm, l_v) in [(LeverArm::Consistent, rj - 0.5 * h), (LeverArm::Lammps, rj)] {
        let prm = params(0.3, 0.0, TangentialUpdate::EnergyConsistent).with_lever_arm(arm);
        let mut hist = ContactHistory::default();
        let out = evaluate(&prm, &pair, dt, &mut hist).unwrap();
        let expected = -out.tangential_stiffness * dt * l_v * omega.cross(-out.normal);
        let ft = hist.tangential_force;
        assert!(
            (ft - expected).length() <= 1e-12 * expected.length(),
            "{arm:?}"
        );
        let lever = ft.cross(out.normal);
        let (li, lj) = (ri - 0.5 * out.deflection, rj - 0.5 * out.deflection);
        assert!((out.torque_i - lever * li).length() <= 1e-14 * lever.length() * li);
        assert!((out.torque_j - lever * lj).length() <= 1e-14 * lever.length() * lj);
    }
    // rigid rotation of the pair at Ω about an axis ⟂ n, one step from a new contact
    let big = DVec3::new(0.0, 0.0, 50.0);
    let m = DVec3::X;
    let rigid = PairState {
        relative_velocity: big.cross(m * (ri + rj - h)),
        spin_i: big,
        spin_j: big,
        ..pair_at(m, ri, rj, h)
    };
    let kt = |p: &ContactParams| {
        let mut hist = ContactHistory::default();
        let out = evaluate(p, &rigid, dt, &mut hist).unwrap();
        (hist.tangential_force, out.tangential_stiffness)
    };
    let base = params(0.3, 0.0, TangentialUpdate::EnergyConsistent);
    let (ft_c, _) = kt(&base);
    let (ft_l, k) = kt(&base.with_lever_arm(LeverArm::Lammps));
    assert!(ft_c.length() <= 1e-12 * k * dt * h * big.length());
    let expected = k * dt * h * big.length();
    assert!(
        (ft_l.length() / expected - 1.0).abs() < 1e-6,
        "{ft_l:?} vs {expected:e}"
    );
}

#[test]
fn lever_arm_names_round_trip_and_old_params_load_with_the_default() {
    for name in LeverArm::NAMES {
        assert_eq!(LeverArm::from_name(name).unwrap().name(), name);
    }
    assert_eq!(LeverArm::from_name("R"), None);
    assert_eq!(LeverArm::default(), LeverArm::Consistent);
    let mut v = serde_json::to_value(ContactParams::from_material(&glass())).unwrap();
    v.as_object_mut().unwrap().remove("lever_arm");
    let old: ContactParams = serde_json::from_value(v).unwrap();
    assert_eq!(old.lever_arm, LeverArm::Consistent);
}
