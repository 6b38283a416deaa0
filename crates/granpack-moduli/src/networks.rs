//! Synthetic contact networks for tests, examples and benchmarks.

use crate::{Network, NetworkContact};
use glam::{DVec3, IVec3};
use granpack_core::Cell;

/// Positions of an FCC crystal of `cells³` conventional cells of side `a_cell`.
fn fcc_positions(cells: usize, a_cell: f64) -> Vec<DVec3> {
    let basis = [
        DVec3::ZERO,
        DVec3::new(0.5, 0.5, 0.0),
        DVec3::new(0.5, 0.0, 0.5),
        DVec3::new(0.0, 0.5, 0.5),
    ];
    let mut pos = Vec::with_capacity(4 * cells.pow(3));
    for x in 0..cells {
        for y in 0..cells {
            for z in 0..cells {
                let o = DVec3::new(x as f64, y as f64, z as f64);
                for b in basis {
                    pos.push((o + b) * a_cell);
                }
            }
        }
    }
    pos
}

/// Nearest-neighbour pairs of the perfect FCC lattice `(i, j, shift)` with `i < j` or a
/// self-image, for `cells ≥ 2` (every pair once).
fn fcc_pairs(pos: &[DVec3], l: f64, d0: f64) -> Vec<(usize, usize, IVec3)> {
    let mut out = Vec::new();
    let n = pos.len();
    let cell = Cell::cubic(l);
    for i in 0..n {
        for j in i + 1..n {
            let (r, shift) = cell.minimum_image(pos[j] - pos[i]);
            if (r.length() - d0).abs() < 1e-6 * d0 {
                out.push((i, j, shift));
            }
        }
    }
    out
}

/// A perfect FCC crystal of `4 cells³` equal Hertz–Mindlin spheres of diameter `diameter`, all
/// contacts with deflection `deflection`: `F_N = (Ẽ√a/3) h^{3/2}`, `K_N = (Ẽ√a/2) h^{1/2}`,
/// `K_T = α_T K_N`, nearest-neighbour distance `a − h` (reference/README.md). Needs `cells ≥ 2`.
pub fn fcc_hertz_mindlin(
    cells: usize,
    diameter: f64,
    deflection: f64,
    plane_modulus: f64,
    stiffness_ratio: f64,
) -> Network {
    assert!(
        cells >= 2,
        "fcc_hertz_mindlin needs at least 2 cells per side"
    );
    let d0 = diameter - deflection;
    let a_cell = std::f64::consts::SQRT_2 * d0;
    let l = cells as f64 * a_cell;
    let pos = fcc_positions(cells, a_cell);
    let fnorm = plane_modulus * diameter.sqrt() / 3.0 * deflection.powf(1.5);
    let kn = plane_modulus * diameter.sqrt() / 2.0 * deflection.sqrt();
    let contacts = fcc_pairs(&pos, l, d0)
        .into_iter()
        .map(|(i, j, shift)| {
            let r = pos[j] - pos[i] - shift.as_dvec3() * l;
            NetworkContact {
                i,
                j,
                shift,
                normal: r.normalize(),
                normal_stiffness: kn,
                tangential_stiffness: stiffness_ratio * kn,
                normal_force: fnorm,
                tangential_force: DVec3::ZERO,
                arm_i: None,
                arm_j: None,
            }
        })
        .collect();
    Network {
        cell_lengths: DVec3::splat(l),
        radii: vec![0.5 * diameter; pos.len()],
        positions: pos,
        contacts,
    }
}

/// Tiny deterministic generator (splitmix64) so that the networks need no RNG dependency.
pub(crate) struct SplitMix(u64);

impl SplitMix {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed ^ 0x5DEE_CE66_D1CE_4E5B)
    }
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A disordered frictional network on FCC topology: `4 cells³` grains of diameter 1 mm jittered
/// by up to `jitter` diameters, each nearest-neighbour contact kept with probability
/// `keep_fraction`, random normal forces (Hertz-like stiffness `K_N ∝ F_N^{1/3}`, ~10⁵–10⁶ N/m),
/// `K_T = 0.8235 K_N` and tangential forces up to 0.3 F_N. Normals follow the jittered branch
/// vectors. Not an equilibrium state (the forces are random): meant for solver tests and
/// benchmarks, where only the stiffness structure matters.
pub fn jittered_fcc(cells: usize, seed: u64, jitter: f64, keep_fraction: f64) -> Network {
    assert!(cells >= 2, "jittered_fcc needs at least 2 cells per side");
    let diameter = 1e-3;
    let a_cell = std::f64::consts::SQRT_2 * diameter;
    let l = cells as f64 * a_cell;
    let mut rng = SplitMix::new(seed);
    let perfect = fcc_positions(cells, a_cell);
    let pairs = fcc_pairs(&perfect, l, diameter);
    let pos: Vec<DVec3> = perfect
        .iter()
        .map(|p| {
            let d = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 2.0 - 1.0;
            *p + d * jitter * diameter
        })
        .collect();
    let f0 = 1e-2;
    let k0 = 4e5;
    let mut contacts = Vec::new();
    for (i, j, shift) in pairs {
        if rng.uniform() >= keep_fraction {
            continue;
        }
        let r = pos[j] - pos[i] - shift.as_dvec3() * l;
        let n = r.normalize();
        let fnorm = f0 * (0.05 + 1.95 * rng.uniform());
        let kn = k0 * (fnorm / f0).cbrt();
        // Random tangential direction.
        let t = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 2.0 - 1.0;
        let t = t - n * t.dot(n);
        let ft = if t.length() > 1e-12 {
            t.normalize() * 0.3 * fnorm * rng.uniform()
        } else {
            DVec3::ZERO
        };
        contacts.push(NetworkContact {
            i,
            j,
            shift,
            normal: n,
            normal_stiffness: kn,
            tangential_stiffness: 0.8235 * kn,
            normal_force: fnorm,
            tangential_force: ft,
            arm_i: None,
            arm_j: None,
        });
    }
    Network {
        cell_lengths: DVec3::splat(l),
        radii: vec![0.5 * diameter; pos.len()],
        positions: pos,
        contacts,
    }
}
