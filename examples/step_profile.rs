//! K plain MD steps on a cached jammed benchmark state, for instruction counts under
//! `valgrind --tool=callgrind` (wall times on a shared machine are too noisy to compare).
//!
//! `cargo build --release --example step_profile`, then
//! `valgrind --tool=callgrind target/release/examples/step_profile N P K` for K = K1 and K2:
//! the difference of the two totals over (K2 − K1) N is the cost of one grain-step. The state
//! is the one `cargo bench --bench md_step` uses (`target/bench-states/`, built when missing),
//! stepped the same way: fixed cell, serial force loop, the state's own Δt rule and damping.
//! Prints a hash of the final positions, velocities, spins, forces and torques (bit patterns),
//! to check that a change of the force loop leaves the trajectory unchanged.

use granpack::io::{Checkpoint, read_checkpoint, write_checkpoint};
use granpack::md::{Simulation, StressTarget};
use granpack::protocol::jammed::{JammedParams, jammed_cached};
use std::hash::{Hash, Hasher};
use std::path::PathBuf;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: step_profile N PRESSURE STEPS [stress]";
    let n: usize = args.get(1).and_then(|a| a.parse().ok()).expect(usage);
    let pressure: f64 = args.get(2).and_then(|a| a.parse().ok()).expect(usage);
    let steps: u64 = args.get(3).and_then(|a| a.parse().ok()).expect(usage);
    let stress_controlled = args.get(4).is_some_and(|a| a == "stress");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-states");
    let params = JammedParams::new(n, pressure, 1);
    let (mut sim, _, _) = jammed_cached(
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
    if !stress_controlled {
        sim.set_target(StressTarget::fixed_cell(pressure)).unwrap();
    }
    let mut p = *sim.params();
    p.parallel_threshold = usize::MAX;
    sim.set_params(p).unwrap();
    let mut s: Simulation = sim;
    for _ in 0..steps {
        s.step();
    }
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let g = s.grains();
    for v in [
        &g.positions,
        &g.velocities,
        &g.spins,
        &s.forces().to_vec(),
        &s.torques().to_vec(),
    ] {
        for a in v.iter() {
            [a.x.to_bits(), a.y.to_bits(), a.z.to_bits()].hash(&mut h);
        }
    }
    let st = s.stress();
    for c in [st.x_axis, st.y_axis, st.z_axis] {
        [c.x.to_bits(), c.y.to_bits(), c.z.to_bits()].hash(&mut h);
    }
    s.cell().lengths.x.to_bits().hash(&mut h);
    println!(
        "N={} steps={} contacts={} rebuilds={} hash={:016x}",
        g.len(),
        steps,
        s.contact_count(),
        s.rebuild_count(),
        h.finish()
    );
}
