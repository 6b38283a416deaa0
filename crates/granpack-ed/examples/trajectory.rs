//! Fingerprints and speed of the collider's trajectories, for bit-identity checks between two
//! builds (the reference is the other build's output; nothing is pinned by hand) and for
//! collisions per CPU-second.
//!
//! ```text
//! cargo run --release -p granpack-ed --example trajectory -- gas N PHI K SEED [OUT.xyz]
//!     grow_gas to PHI (default parameters, diameter 1 mm), then mix K collisions per grain;
//!     the grown gas is written to OUT.xyz if given (for `xyz OUT.xyz 1 K SEED`)
//! cargo run --release -p granpack-ed --example trajectory -- xyz FILE DILATION K SEED
//!     mix K collisions per grain from the state of an extended-XYZ file (`granpack export
//!     --format xyz`; positions and radii) with cell and positions multiplied by DILATION and
//!     Maxwellian velocities drawn with SEED: protocol C's mixing (DILATION = 1.005)
//! cargo run --release -p granpack-ed --example trajectory -- lsjam N K SEED
//!     a nearly jammed state (`granpack_ed::jam`: Lubachevsky–Stillinger growth until Z > 1e3), dilated
//!     by 1.005 and mixed K collisions per grain like protocol C's A state
//! ```
//!
//! Each stage prints `hash <stage> <fnv-64>` over the bit patterns of the final positions,
//! velocities, time, virial pressure, collision count and per-grain collision counts (events
//! and rebuilds are printed but not hashed: they may change without changing the trajectory),
//! and the mixing's collisions per CPU-second (CPU time of this process).
use glam::DVec3;
use granpack_core::{Cell, Rng};
use granpack_ed::*;

/// CPU time (s) of this single-threaded example; NaN where it cannot be read.
fn cpu() -> f64 {
    granpack_core::cpu::thread_cpu_seconds().unwrap_or(f64::NAN)
}

struct Fnv(u64);
impl Fnv {
    fn add(&mut self, x: u64) {
        for b in x.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x100_0000_01b3);
        }
    }
    fn vec(&mut self, v: DVec3) {
        self.add(v.x.to_bits());
        self.add(v.y.to_bits());
        self.add(v.z.to_bits());
    }
}

fn print(stage: &str, s: &GasState, cpu_seconds: f64) {
    let r = &s.report;
    let mut h = Fnv(0xcbf2_9ce4_8422_2325);
    for p in &s.positions {
        h.vec(*p);
    }
    for v in &s.velocities {
        h.vec(*v);
    }
    h.add(r.time.to_bits());
    h.add(r.reduced_pressure.to_bits());
    h.add(r.collisions);
    for c in &r.grain_collisions {
        h.add(u64::from(*c));
    }
    println!(
        "hash {stage} {:016x} collisions {} | events {} rebuilds {} cpu {:.3} s: {:.4} M collisions per CPU-second",
        h.0,
        r.collisions,
        r.events,
        r.rebuilds,
        cpu_seconds,
        r.collisions as f64 / cpu_seconds * 1e-6
    );
}

fn arg<T: std::str::FromStr>(a: &[String], k: usize, what: &str) -> T {
    a.get(k)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("argument {k} ({what}) missing or malformed"))
}

const DENSITY: f64 = 2500.0;
fn mass(r: f64) -> f64 {
    DENSITY * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
}

fn mix_dilated(cell: &Cell, pos: &[DVec3], radii: &[f64], dil: f64, k: f64, seed: u64) {
    let cell = Cell::new(cell.lengths * dil);
    let pos: Vec<DVec3> = pos.iter().map(|p| cell.wrap(*p * dil)).collect();
    let masses: Vec<f64> = radii.iter().map(|r| mass(*r)).collect();
    let kt = reference_kt(radii, &masses);
    let vel = maxwellian(&masses, kt, &mut Rng::new(seed));
    let c0 = cpu();
    let m = mix(&cell, &pos, radii, &masses, &vel, k).expect("mix");
    print("mix", &m, cpu() - c0);
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    match a.get(1).map(String::as_str) {
        Some("gas") => {
            let (n, phi, k, seed): (usize, f64, f64, u64) = (
                arg(&a, 2, "N"),
                arg(&a, 3, "PHI"),
                arg(&a, 4, "K"),
                arg(&a, 5, "SEED"),
            );
            let radii = vec![0.5e-3; n];
            let masses = vec![mass(0.5e-3); n];
            let c0 = cpu();
            let g = grow_gas(&radii, &masses, phi, &mut Rng::new(seed)).expect("grow");
            print("grow", &g, cpu() - c0);
            if let Some(out) = a.get(6) {
                let c = g.cell.lengths;
                let mut t = format!(
                    "{n}\nLattice=\"{:e} 0 0 0 {:e} 0 0 0 {:e}\" Properties=species:S:1:pos:R:3:radius:R:1\n",
                    c.x, c.y, c.z
                );
                for (p, r) in g.positions.iter().zip(&radii) {
                    t += &format!("X {:e} {:e} {:e} {:e}\n", p.x, p.y, p.z, r);
                }
                std::fs::write(out, t).expect("write OUT.xyz");
            }
            let c0 = cpu();
            let m = mix(&g.cell, &g.positions, &radii, &masses, &g.velocities, k).expect("mix");
            print("mix", &m, cpu() - c0);
        }
        Some("xyz") => {
            let file: String = arg(&a, 2, "FILE");
            let (dil, k, seed): (f64, f64, u64) =
                (arg(&a, 3, "DILATION"), arg(&a, 4, "K"), arg(&a, 5, "SEED"));
            let text = std::fs::read_to_string(&file).expect("read FILE");
            let mut lines = text.lines();
            let n: usize = lines.next().and_then(|l| l.trim().parse().ok()).expect("N");
            let header = lines.next().expect("header");
            let lat = header
                .split("Lattice=\"")
                .nth(1)
                .and_then(|s| s.split('"').next())
                .expect("Lattice");
            let m: Vec<f64> = lat.split_whitespace().map(|x| x.parse().unwrap()).collect();
            let cell = Cell::new(DVec3::new(m[0], m[4], m[8]));
            let (mut pos, mut radii) = (Vec::with_capacity(n), Vec::with_capacity(n));
            for l in lines.take(n) {
                let f: Vec<f64> = l
                    .split_whitespace()
                    .skip(1)
                    .take(4)
                    .map(|x| x.parse().unwrap())
                    .collect();
                pos.push(DVec3::new(f[0], f[1], f[2]));
                radii.push(f[3]);
            }
            mix_dilated(&cell, &pos, &radii, dil, k, seed);
        }
        Some("lsjam") => {
            let (n, k, seed): (usize, f64, u64) =
                (arg(&a, 2, "N"), arg(&a, 3, "K"), arg(&a, 4, "SEED"));
            let small = vec![0.5e-3; n];
            let masses = vec![mass(0.5e-3); n];
            let c = jam(&small, &masses, &JamParams::default(), &mut Rng::new(seed)).expect("jam");
            println!(
                "lsjam: Φ = {:.5}, {} collisions",
                c.packing_fraction(),
                c.collisions()
            );
            let radii = c.radii();
            mix_dilated(c.cell(), &c.positions(), &radii, 1.005, k, seed + 1);
        }
        _ => eprintln!(
            "usage: trajectory gas N PHI K SEED | xyz FILE DILATION K SEED | lsjam N K SEED"
        ),
    }
}
