//! One MD step (forces + integration + bookkeeping) on a jammed periodic packing, at 10 kPa
//! and at 1 MPa, on 1 thread and on 2 threads; throughput in grain-steps. Also the neighbour
//! rebuild on the same states: `NeighborList::build` alone, and `Simulation::from_state` (which
//! is a build plus O(N) validation; `cargo xtask bench-peers` times rebuilds that way).
//!
//! `cargo bench --bench md_step` uses N = 4000 (the paper's size). Under `cargo test
//! --all-targets` (test mode, no `--bench` flag) it uses N = 300 so that CI stays fast.
//!
//! The step is run the way `granpack step` runs it: fixed cell (`StressTarget::fixed_cell`),
//! the state's own Δt rule and damping (ζ = 0.98), serial force loop on 1 thread
//! (`parallel_threshold = usize::MAX`), parallel force loop on a rayon pool of T threads
//! (`parallel_threshold = 0`), no equilibrium checks.
//!
//! States come from `granpack::protocol::jammed` (event-driven gas near jamming, frictionless
//! compression, μ = 0.3), cached as checkpoints in `target/bench-states/` under the builder's
//! cache key (N, P, seed, builder version, parameter hash); an entry that does not decode
//! (e.g. an older checkpoint format) or has another key is rebuilt.

use criterion::{Criterion, Throughput};
use granpack::io::{Checkpoint, read_checkpoint, write_checkpoint};
use granpack::md::{Simulation, StressTarget};
use granpack::neighbors::NeighborList;
use granpack::protocol::jammed::{CacheOutcome, JammedParams, jammed_cached};
use std::path::PathBuf;
use std::time::Instant;

fn jammed(n: usize, pressure: f64) -> Simulation {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-states");
    let params = JammedParams::new(n, pressure, 1);
    let start = Instant::now();
    let (sim, report, outcome) = jammed_cached(
        &params,
        &dir,
        &|p| read_checkpoint(p).ok().map(|c| (c.state, c.meta)),
        &|p, j| {
            std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
            write_checkpoint(
                p,
                &Checkpoint {
                    state: j.sim.state().clone(),
                    rng: j.rng.clone(),
                    meta: j.report.to_meta(),
                },
            )
            .map_err(|e| e.to_string())
        },
        &mut |_| {},
    )
    .expect("jammed benchmark state");
    eprintln!(
        "md_step: state N={n} P={pressure:e} Pa ({}, {:.1} s): Φ={:.4} z={:.3} contacts={} \
         residuals F={:.1e} S={:.1e}; built in {:.1} s",
        match outcome {
            CacheOutcome::Hit => "cached",
            CacheOutcome::Built => "built",
            CacheOutcome::BuiltNotStored => "built, not cached",
        },
        start.elapsed().as_secs_f64(),
        report.packing_fraction,
        report.coordination,
        report.contacts,
        report.residuals.force,
        report.residuals.stress,
        report.total_seconds,
    );
    sim
}

fn main() {
    let full = std::env::args().any(|a| a == "--bench");
    let n = if full { 4000 } else { 300 };
    let mut c = Criterion::default().configure_from_args();
    for pressure in [1e4, 1e6] {
        let mut base = jammed(n, pressure);
        base.set_target(StressTarget::fixed_cell(pressure)).unwrap();
        for t in [1usize, 2] {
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
        let g = base.grains();
        let skin = base.params().skin_fraction * base.mean_diameter();
        let mut group = c.benchmark_group(format!("neighbor_build/N{n}/P{pressure:.0e}"));
        group.throughput(Throughput::Elements(n as u64));
        let mut list = NeighborList::new(skin);
        group.bench_function("NeighborList::build", |b| {
            b.iter(|| list.build(base.cell(), &g.positions, &g.radii))
        });
        let state = base.state().clone();
        group.bench_function("Simulation::from_state", |b| {
            b.iter_batched(
                || state.clone(),
                |s| Simulation::from_state(s).unwrap(),
                criterion::BatchSize::LargeInput,
            )
        });
        group.finish();
    }
    c.final_summary();
}
