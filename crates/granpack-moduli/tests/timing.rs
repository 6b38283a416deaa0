//! Timing report at N = 4000 (run with `cargo test --release -p granpack-moduli --test timing -- --ignored --nocapture`).

use granpack_moduli::networks::jittered_fcc;
use granpack_moduli::{ModuliOptions, Ordering, Solver, compute};

#[test]
#[ignore = "timing report, run in release"]
fn timing_report_n4000() {
    for keep in [0.8, 0.55] {
        let net = jittered_fcc(10, 1, 0.05, keep);
        for (name, solver) in [
            (
                "AMD",
                Solver::Direct {
                    ordering: Ordering::Amd,
                },
            ),
            (
                "geometric ND",
                Solver::Direct {
                    ordering: Ordering::Geometric,
                },
            ),
            (
                "CG 1e-10",
                Solver::ConjugateGradient {
                    tolerance: 1e-10,
                    max_iterations: 50_000,
                },
            ),
            (
                "CG 1e-6",
                Solver::ConjugateGradient {
                    tolerance: 1e-6,
                    max_iterations: 50_000,
                },
            ),
        ] {
            let o = ModuliOptions {
                solver,
                ..Default::default()
            };
            let mut best = f64::INFINITY;
            let mut last = None;
            for _ in 0..2 {
                let m = compute(&net, &o).unwrap();
                best = best.min(m.wall_seconds);
                last = Some(m);
            }
            let m = last.unwrap();
            println!(
                "keep {keep} z*={:.2} dof {} {name}: best {:.3} s (assembly {:.3}, symbolic {:.3}, numeric {:.3}, solve {:.3}) nnz(L) {:?} iters {:?} residual {:.1e} B {:.6e} G {:.6e} floppy {}",
                2.0 * m.contacts as f64 / m.grains as f64,
                m.dof,
                best,
                m.timings.assembly,
                m.timings.symbolic,
                m.timings.factorization,
                m.timings.solve,
                m.factor_nonzeros,
                m.iterations,
                m.residual,
                m.bulk,
                m.shear,
                m.floppy_modes
            );
        }
    }
}
