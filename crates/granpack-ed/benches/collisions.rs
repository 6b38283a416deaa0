//! Collisions per second of the elastic collider at N = 4000, single thread, at Φ = 0.45 (the
//! paper's gas) and Φ = 0.63 (a dense glassy state grown quickly, as after protocol C's
//! dilation of a jammed state). Each iteration processes 100 000 collisions; criterion
//! reports the time per iteration (throughput in elements = collisions).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use granpack_core::Rng;
use granpack_ed::{Collider, ColliderParams, GrowParams, grow_gas_with};

fn bench(c: &mut Criterion) {
    let n = 4000;
    let radii = vec![0.5e-3; n];
    let masses = vec![1.3e-6; n];
    let mut group = c.benchmark_group("ed_collisions_n4000");
    group.sample_size(10);
    let batch = 100_000u64;
    group.throughput(Throughput::Elements(batch));
    for (phi, rate) in [(0.45, 0.05), (0.63, 0.03)] {
        let params = GrowParams {
            growth_rate: rate,
            ..Default::default()
        };
        let gas = grow_gas_with(&radii, &masses, phi, &params, &mut Rng::new(1)).expect("growth");
        let mut col = Collider::new(
            &gas.cell,
            &gas.positions,
            &radii,
            &masses,
            &gas.velocities,
            &ColliderParams::default(),
        )
        .unwrap();
        // Warm up past any transient of the start.
        col.run(20 * n as u64, f64::INFINITY, u64::MAX);
        group.bench_function(format!("phi_{phi}"), |b| {
            b.iter(|| {
                let target = col.collisions() + batch;
                col.run(target, f64::INFINITY, u64::MAX)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
