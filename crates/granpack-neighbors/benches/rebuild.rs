//! Cost of one neighbour-list rebuild in a dense packing (Φ ≈ 0.64, radius 0.5 mm, skin 0.05 mm),
//! N = 4000 and N = 32000, on 1 and 2 threads (explicit rayon pools, same run, so that the ratio
//! is meaningful on a loaded machine), and of the rebuild test that runs every MD step.
//!
//! The configuration is a jittered FCC lattice scaled to Φ = 0.64 (nearest neighbours at
//! ≈ 1.05 mm, i.e. right at the cutoff), with grain indices shuffled so that index order is
//! unrelated to space, as after assembly from a gas (see `benches/common/mod.rs`; the same scene
//! is written for LAMMPS by `examples/lammps_scene.rs`).
//!
//! `build/serial` forces the single-threaded path (`set_parallel_above(usize::MAX)`),
//! `build/threads1` and `build/threads2` run the default list in a 1- and a 2-thread pool.
//! `build_polydisperse` is the same scene with radii in `[0.45, 0.5] mm` (the general kernel).

#[path = "common/mod.rs"]
mod common;

use common::{SKIN, fcc};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use granpack_core::Rng;
use granpack_neighbors::NeighborList;
use std::hint::black_box;
use std::time::Duration;

fn rebuild(c: &mut Criterion) {
    let pools: Vec<rayon::ThreadPool> = [1, 2]
        .iter()
        .map(|&t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .expect("pool")
        })
        .collect();
    let mut group = c.benchmark_group("neighbor_rebuild");
    group.measurement_time(Duration::from_secs(4));
    for k in [10, 20] {
        let (cell, positions, radii) = fcc(k, 42);
        let n = positions.len();
        let mut rng = Rng::new(7);
        let poly: Vec<f64> = radii
            .iter()
            .map(|r| r * (0.9 + 0.1 * rng.uniform()))
            .collect();
        group.throughput(Throughput::Elements(n as u64));

        let mut list = NeighborList::new(SKIN);
        list.set_parallel_above(usize::MAX);
        list.build(&cell, &positions, &radii); // warm up the buffers
        group.bench_with_input(BenchmarkId::new("build/serial", n), &n, |b, _| {
            b.iter(|| {
                list.build(black_box(&cell), black_box(&positions), black_box(&radii));
                black_box(list.pairs().len())
            })
        });
        for (t, pool) in pools.iter().enumerate() {
            let mut list = NeighborList::new(SKIN);
            pool.install(|| list.build(&cell, &positions, &radii));
            let id = format!("build/threads{}", t + 1);
            group.bench_with_input(BenchmarkId::new(id, n), &n, |b, _| {
                pool.install(|| {
                    b.iter(|| {
                        list.build(black_box(&cell), black_box(&positions), black_box(&radii));
                        black_box(list.pairs().len())
                    })
                })
            });
        }
        let mut plist = NeighborList::new(SKIN);
        plist.set_parallel_above(usize::MAX);
        plist.build(&cell, &positions, &poly);
        group.bench_with_input(
            BenchmarkId::new("build_polydisperse/serial", n),
            &n,
            |b, _| {
                b.iter(|| {
                    plist.build(black_box(&cell), black_box(&positions), black_box(&poly));
                    black_box(plist.pairs().len())
                })
            },
        );
        for (t, pool) in pools.iter().enumerate() {
            let id = format!("needs_rebuild/threads{}", t + 1);
            group.bench_with_input(BenchmarkId::new(id, n), &n, |b, _| {
                pool.install(|| {
                    b.iter(|| {
                        black_box(list.needs_rebuild(black_box(&cell), black_box(&positions)))
                    })
                })
            });
        }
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
