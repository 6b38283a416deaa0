//! A fixed amount of neighbour-list work for instruction counting (noise-free on a loaded
//! machine):
//!
//! ```text
//! cargo build --release -p granpack-neighbors --example callgrind
//! valgrind --tool=callgrind target/release/examples/callgrind build 10 20
//! valgrind --tool=callgrind target/release/examples/callgrind needs 10 200
//! ```
//!
//! Arguments: `build | needs | time`, the FCC size `k` (N = 4 k³: 10 → 4000, 20 → 32000),
//! repetitions. One untimed warm-up build comes first; subtract a run with 0 repetitions to
//! isolate the loop. `time` times each build and prints the minimum and the median (the minimum
//! is the least disturbed by other jobs on a loaded machine); it runs in the current rayon pool
//! (`RAYON_NUM_THREADS=1` for one thread).

#[path = "../benches/common/mod.rs"]
mod common;

use granpack_neighbors::NeighborList;
use std::hint::black_box;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map(String::as_str).unwrap_or("build");
    let k: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let reps: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(10);
    let (cell, positions, radii) = common::fcc(k, 42);
    let mut list = NeighborList::new(common::SKIN);
    list.build(&cell, &positions, &radii);
    let mut acc = 0usize;
    if what == "time" {
        let mut t: Vec<f64> = (0..reps)
            .map(|_| {
                let t0 = std::time::Instant::now();
                list.build(black_box(&cell), black_box(&positions), black_box(&radii));
                let dt = t0.elapsed().as_secs_f64();
                acc += list.pairs().len();
                dt
            })
            .collect();
        t.sort_by(f64::total_cmp);
        let n = positions.len() as f64;
        println!(
            "build N = {n}: min {:.1} µs, median {:.1} µs ({:.3} / {:.3} µs per grain), threads {}",
            t[0] * 1e6,
            t[t.len() / 2] * 1e6,
            t[0] * 1e6 / n,
            t[t.len() / 2] * 1e6 / n,
            rayon::current_num_threads()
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
