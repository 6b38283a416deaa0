//! Moduli solve on a jittered FCC network with defects, N = 4000 grains (≈ 24 000 dof):
//! direct solver with AMD and geometric nested-dissection orderings, and block-Jacobi CG.

use criterion::{Criterion, criterion_group, criterion_main};
use granpack_moduli::networks::jittered_fcc;
use granpack_moduli::{ModuliOptions, Ordering, Solver, compute};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    // 10³ FCC cells = 4000 grains, 20 % of the contacts removed (z ≈ 9.6).
    let net = jittered_fcc(10, 1, 0.05, 0.8);
    let mut g = c.benchmark_group("moduli_n4000");
    g.sample_size(10);
    for (name, solver) in [
        (
            "direct_amd",
            Solver::Direct {
                ordering: Ordering::Amd,
            },
        ),
        (
            "direct_geometric",
            Solver::Direct {
                ordering: Ordering::Geometric,
            },
        ),
        (
            "cg_block_jacobi_1e-10",
            Solver::ConjugateGradient {
                tolerance: 1e-10,
                max_iterations: 20_000,
            },
        ),
    ] {
        let o = ModuliOptions {
            solver,
            ..Default::default()
        };
        g.bench_function(name, |b| b.iter(|| compute(black_box(&net), &o).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
