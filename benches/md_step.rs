//! One MD step (forces + integration + bookkeeping) on a jammed periodic packing, at 10 kPa
//! and at 1 MPa, single thread and all threads; throughput in grain-steps.
//!
//! `cargo bench --bench md_step` uses N = 4000 (the paper's size). Under `cargo test
//! --all-targets` (test mode, no `--bench` flag) it uses N = 300 so that CI stays fast.
//! Jammed states are built once (frictionless fast compression, then μ = 0.3 and
//! re-equilibration) and cached in `target/bench-states/`.

use criterion::{Criterion, Throughput};
use granpack::core::Rng;
use granpack::io::{Checkpoint, read_checkpoint, write_checkpoint};
use granpack::md::{Simulation, StressTarget};
use granpack::protocol::{AssemblyParams, equilibrate, gas};
use std::path::PathBuf;

fn jammed(n: usize, pressure: f64) -> Simulation {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-states");
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join(format!("jammed-n{n}-p{pressure:e}-v2.ckpt"));
    if let Ok(c) = read_checkpoint(&path)
        && let Ok(sim) = Simulation::from_state(c.state)
    {
        return sim;
    }
    let params = AssemblyParams {
        grains: n,
        seed: 42,
        pressure: 1e4,
        assembly_inertia: 1e-3,
        ..AssemblyParams::default()
    };
    let mut rng = Rng::new(42);
    let (cell, grains) = gas(&params, &mut rng).unwrap();
    let mut md = params.md;
    md.material.friction = 0.0;
    md.max_inertia = 1e-3; // 1e-2 makes the stress control oscillate (docs/stability)
    md.tolerances.force = 1e-3;
    md.tolerances.stress = 1e-3;
    md.tolerances.kinetic = 1e-6;
    let mut sim = Simulation::new(cell, grains, md, StressTarget::isotropic(1e4)).unwrap();
    equilibrate(&mut sim, "bench: compress", 50_000_000, &mut |_| {}).unwrap();
    sim.set_friction(0.3).unwrap();
    if pressure != 1e4 {
        sim.set_target(StressTarget::isotropic(pressure)).unwrap();
        equilibrate(&mut sim, "bench: raise pressure", 50_000_000, &mut |_| {}).unwrap();
    }
    let _ = write_checkpoint(
        &path,
        &Checkpoint {
            state: sim.state().clone(),
            rng,
            meta: Default::default(),
        },
    );
    sim
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let n = if full { 4000 } else { 300 };
    let mut c = Criterion::default().configure_from_args();
    for pressure in [1e4, 1e6] {
        let base = jammed(n, pressure);
        let threads = std::thread::available_parallelism()
            .map(|t| t.get())
            .unwrap_or(1);
        for t in [1usize, threads] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap();
            let mut sim = base.clone();
            let mut p = *sim.params();
            p.parallel_threshold = if t == 1 { usize::MAX } else { 0 };
            sim.set_params(p).unwrap();
            let mut group = c.benchmark_group(format!("md_step/N{n}/P{pressure:.0e}"));
            group.throughput(Throughput::Elements(n as u64));
            group.bench_function(format!("threads{t}"), |b| {
                pool.install(|| {
                    b.iter(|| {
                        sim.step();
                    })
                })
            });
            group.finish();
        }
    }
    c.final_summary();
}
