//! Cost of one neighbour-list rebuild in a dense packing (Φ ≈ 0.64, radius 0.5 mm, skin 0.05 mm),
//! N = 4000 and N = 32000, and of the rebuild test that runs every MD step.
//!
//! The configuration is a jittered FCC lattice scaled to Φ = 0.64 (nearest neighbours at
//! ≈ 1.05 mm, i.e. right at the cutoff), with grain indices shuffled so that index order is
//! unrelated to space, as after assembly from a gas.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec3;
use granpack_core::{Cell, Rng};
use granpack_neighbors::NeighborList;
use std::hint::black_box;

const RADIUS: f64 = 0.5e-3;
const SKIN: f64 = 0.05e-3;
const PHI: f64 = 0.64;

/// `4 k³` grains on a jittered FCC lattice at packing fraction `PHI`, in random index order.
fn fcc(k: usize, seed: u64) -> (Cell, Vec<DVec3>, Vec<f64>) {
    let a = 2.0 * RADIUS;
    // Φ = 4 (π/6) a³ / A³ for the cubic lattice constant A
    let lattice = a * (4.0 * std::f64::consts::PI / 6.0 / PHI).cbrt();
    let cell = Cell::cubic(k as f64 * lattice);
    let basis = [
        DVec3::ZERO,
        DVec3::new(0.5, 0.5, 0.0),
        DVec3::new(0.5, 0.0, 0.5),
        DVec3::new(0.0, 0.5, 0.5),
    ];
    let mut rng = Rng::new(seed);
    let mut positions = Vec::with_capacity(4 * k * k * k);
    for x in 0..k {
        for y in 0..k {
            for z in 0..k {
                for b in &basis {
                    let jitter = 0.03
                        * a
                        * DVec3::new(
                            rng.uniform() - 0.5,
                            rng.uniform() - 0.5,
                            rng.uniform() - 0.5,
                        );
                    let r = (DVec3::new(x as f64, y as f64, z as f64) + *b) * lattice + jitter;
                    positions.push(cell.wrap(r));
                }
            }
        }
    }
    // Fisher–Yates shuffle
    for i in (1..positions.len()).rev() {
        let j = rng.below(i as u64 + 1) as usize;
        positions.swap(i, j);
    }
    let radii = vec![RADIUS; positions.len()];
    (cell, positions, radii)
}

fn rebuild(c: &mut Criterion) {
    let mut group = c.benchmark_group("neighbor_rebuild");
    for k in [10, 20] {
        let (cell, positions, radii) = fcc(k, 42);
        let n = positions.len();
        let mut list = NeighborList::new(SKIN);
        list.build(&cell, &positions, &radii); // warm up the buffers
        group.throughput(Throughput::Elements(n as u64));
        group.bench_with_input(BenchmarkId::new("build", n), &n, |b, _| {
            b.iter(|| {
                list.build(black_box(&cell), black_box(&positions), black_box(&radii));
                black_box(list.pairs().len())
            })
        });
        group.bench_with_input(BenchmarkId::new("needs_rebuild", n), &n, |b, _| {
            b.iter(|| black_box(list.needs_rebuild(black_box(&cell), black_box(&positions))))
        });
        let stats = list.stats();
        eprintln!(
            "N = {n}: {} pairs ({:.2} per grain), bins {:?}",
            stats.pairs,
            stats.pairs as f64 / n as f64,
            stats.bins
        );
    }
    group.finish();
}

criterion_group!(benches, rebuild);
criterion_main!(benches);
