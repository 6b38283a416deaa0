//! Collisions per CPU-second of the elastic collider at N = 4000, single thread, in the two
//! scenes of issue 17 item 3:
//!
//! - `phi_0.45`: the paper's gas, as `granpack hard-spheres --grains 4000 --phi 0.45` makes it
//!   (default growth), with fresh Maxwellian velocities;
//! - `c_mixing`: protocol C's mixing state — a nearly jammed state (Lubachevsky–Stillinger
//!   growth at rate 0.03 until the reduced pressure exceeds 10³, Φ ≈ 0.634, standing in for
//!   the jammed A state, which this crate cannot build) with cell and positions dilated by
//!   1.005, and Maxwellian velocities, mixed with the default collider parameters as
//!   `granpack_ed::mix` does. (`examples/trajectory.rs xyz` runs the real A state.)
//!
//! Each iteration processes 100 000 collisions. The time criterion reports is the CPU time of
//! this process (`iter_custom` with /proc/self/schedstat on Linux, wall clock elsewhere), so
//! its throughput is collisions per CPU-second: the machine is shared.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::DVec3;
use granpack_core::{Cell, Rng};
use granpack_ed::{Collider, ColliderParams, JamParams, grow_gas, jam, maxwellian, reference_kt};
use std::time::{Duration, Instant};

/// CPU time of this process (`granpack_core::cpu`); `None` where it cannot be read.
fn cpu() -> Option<Duration> {
    granpack_core::cpu::process_cpu_seconds().map(Duration::from_secs_f64)
}

/// The dilated nearly jammed state: (cell, positions, radii).
fn c_mixing_state(radii: &[f64], masses: &[f64]) -> (Cell, Vec<DVec3>, Vec<f64>) {
    let c = jam(radii, masses, &JamParams::default(), &mut Rng::new(2)).expect("jam");
    let cell = Cell::new(c.cell().lengths * 1.005);
    let pos = c
        .positions()
        .iter()
        .map(|p| cell.wrap(*p * 1.005))
        .collect();
    (cell, pos, c.radii())
}

fn bench(c: &mut Criterion) {
    let n = 4000;
    let radii = vec![0.5e-3; n];
    let masses = vec![1.3e-6; n];
    let mut group = c.benchmark_group("ed_collisions_per_cpu_second_n4000");
    group.sample_size(10);
    let batch = 100_000u64;
    group.throughput(Throughput::Elements(batch));
    let gas = grow_gas(&radii, &masses, 0.45, &mut Rng::new(1)).expect("growth");
    let dense = c_mixing_state(&radii, &masses);
    let scenes = [
        ("phi_0.45", (gas.cell, gas.positions, radii.clone())),
        ("c_mixing", dense),
    ];
    for (name, (cell, pos, rad)) in scenes {
        let kt = reference_kt(&rad, &masses);
        let vel = maxwellian(&masses, kt, &mut Rng::new(3));
        let mut col =
            Collider::new(&cell, &pos, &rad, &masses, &vel, &ColliderParams::default()).unwrap();
        eprintln!(
            "{name}: Φ = {:.4}, shell δ = {:.3} diameters",
            col.packing_fraction(),
            col.shell() / (2.0 * rad[0])
        );
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let (c0, w0) = (cpu(), Instant::now());
                for _ in 0..iters {
                    let target = col.collisions() + batch;
                    col.run(target, f64::INFINITY, u64::MAX);
                }
                match (c0, cpu()) {
                    (Some(a), Some(b)) => b - a,
                    _ => w0.elapsed(),
                }
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
