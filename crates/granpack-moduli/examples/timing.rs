//! Timing report at N = 4000 and a low-coordination report (CG iterations near isostaticity):
//! `cargo run --release -p granpack-moduli --example timing`.

use granpack_moduli::networks::jittered_fcc;
use granpack_moduli::{ModuliOptions, Ordering, Solver, compute};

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

fn low_coordination_report() {
    for keep in [0.5, 0.45, 0.4, 0.35] {
        for seed in 0..3 {
            let net = jittered_fcc(5, seed, 0.05, keep);
            let d = compute(&net, &ModuliOptions::default());
            let cg = compute(
                &net,
                &ModuliOptions {
                    solver: Solver::ConjugateGradient {
                        tolerance: 1e-10,
                        max_iterations: 100_000,
                    },
                    ..Default::default()
                },
            );
            let geo = compute(
                &net,
                &ModuliOptions {
                    geometric_terms: true,
                    ..Default::default()
                },
            );
            if let (Ok(m), Ok(g)) = (&d, &geo) {
                println!(
                    "keep {keep} seed {seed}: geometric terms dB/B {:+.2e} dG/G {:+.2e}",
                    g.bulk / m.bulk - 1.0,
                    g.shear / m.shear - 1.0
                );
            } else if let Err(e) = &geo {
                println!(
                    "keep {keep} seed {seed}: with geometric terms: {}",
                    &e.to_string()[..e.to_string().len().min(160)]
                );
            }
            match (&d, &cg) {
                (Ok(m), Ok(c)) => println!(
                    "keep {keep} seed {seed}: z*={:.2} rattlers {} floppy {} nonlocal {} B {:.4e} G {:.4e} CG iters {:?} |dG|/G {:.1e}",
                    2.0 * m.contacts as f64 / m.grains as f64,
                    m.rattlers,
                    m.floppy_modes,
                    m.nonlocal_mechanisms,
                    m.bulk,
                    m.shear,
                    c.iterations,
                    (c.shear - m.shear).abs() / m.shear
                ),
                _ => println!(
                    "keep {keep} seed {seed}: direct {:?} | CG {:?}",
                    d.as_ref().map(|m| m.shear).map_err(|e| e.to_string()),
                    cg.as_ref().map(|m| m.shear).map_err(|e| e.to_string())
                ),
            }
        }
    }
}

fn main() {
    timing_report_n4000();
    low_coordination_report();
}
