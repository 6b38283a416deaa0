//! A fixed amount of neighbour-list work for instruction counting (noise-free on a loaded
//! machine), and a timing mode:
//!
//! ```text
//! cargo build --release -p granpack-neighbors --example callgrind
//! valgrind --tool=callgrind target/release/examples/callgrind build 10 20
//! valgrind --tool=callgrind target/release/examples/callgrind needs 10 200
//! valgrind --tool=callgrind target/release/examples/callgrind build target/bench-peers/N4000-P1e4/state.data 20
//! ```
//!
//! Arguments: `build | needs | time | cold`, the scene, repetitions, and optionally `sorted`.
//! The scene is the FCC size `k` (N = 4 k³: 10 → 4000, 20 → 32000) or the path of a LAMMPS
//! data file (e.g. a jammed state exported by `cargo xtask bench-peers`), whose grains are
//! renumbered in spatial Morton order with `sorted`. One untimed warm-up build comes first;
//! subtract a run with 0 repetitions to isolate the loop. `time` times each build from warm
//! buffers, `cold` each build of a new list, and both print the minimum and the median (the
//! minimum is the least disturbed by other jobs on a loaded machine); they run in the current
//! rayon pool (`RAYON_NUM_THREADS=1` for one thread).

#[path = "../benches/common/mod.rs"]
mod common;

use granpack_neighbors::NeighborList;
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map(String::as_str).unwrap_or("build");
    let scene = args.get(2).map(String::as_str).unwrap_or("10");
    let reps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    let sorted = args.get(4).map(String::as_str) == Some("sorted");
    let (cell, positions, radii) = match scene.parse::<usize>() {
        Ok(k) => common::fcc(k, 42),
        Err(_) => match common::lammps_data(scene, sorted) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(2);
            }
        },
    };
    let skin = common::SKIN;
    let mut list = NeighborList::new(skin);
    list.build(&cell, &positions, &radii);
    let mut acc = 0usize;
    if what == "time" || what == "cold" {
        let mut t: Vec<f64> = (0..reps)
            .map(|_| {
                let t0 = std::time::Instant::now();
                if what == "cold" {
                    let mut fresh = NeighborList::new(skin);
                    fresh.build(black_box(&cell), black_box(&positions), black_box(&radii));
                    acc += fresh.pairs().len();
                } else {
                    list.build(black_box(&cell), black_box(&positions), black_box(&radii));
                    acc += list.pairs().len();
                }
                t0.elapsed().as_secs_f64()
            })
            .collect();
        t.sort_by(f64::total_cmp);
        let n = positions.len() as f64;
        println!(
            "{what} N = {n}: min {:.1} µs, median {:.1} µs ({:.3} / {:.3} µs per grain), \
             threads {}, pairs {}",
            t[0] * 1e6,
            t[t.len() / 2] * 1e6,
            t[0] * 1e6 / n,
            t[t.len() / 2] * 1e6 / n,
            rayon::current_num_threads(),
            list.pairs().len()
        );
        return;
    }
    for _ in 0..reps {
        match what {
            "needs" => acc += list.needs_rebuild(black_box(&cell), black_box(&positions)) as usize,
            _ => {
                list.build(black_box(&cell), black_box(&positions), black_box(&radii));
                acc += list.pairs().len();
            }
        }
    }
    println!("{what} N = {} reps = {reps}: {acc}", positions.len());
}
