//! Elata–Berryman: the work done on one contact around closed loops of the (h, u_T) plane, on a
//! lattice (exact cancellation of the normal work) and along a smooth loop.

use super::*;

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
pub(crate) enum Move {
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
