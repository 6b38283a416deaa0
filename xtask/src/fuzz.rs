//! `cargo xtask fuzz`: the readers' fuzz harness (`granpack_io::fuzz`) at length — checkpoints,
//! LAMMPS data and dump, extended XYZ, the JSON records of a job directory (`cycle.json`,
//! `record.json`) and scene files (`scene.toml`) — with a report of cases per reader, outcomes, the largest allocation and
//! the slowest case. Exit status 1 if any case panics, hangs, allocates beyond the bound or
//! gives an error that names neither a line nor a field; each failure is printed with the
//! command that reruns it alone (`--seed S --case K`).

use anyhow::{Result, bail};
use granpack_io::fuzz::{self, CountingAlloc};
use granpack_protocol::{AssemblyParams, Branch, CycleRecord, Protocol, Record};
use std::time::Duration;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Arguments of `cargo xtask fuzz`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Number of cases, spread round robin over the readers.
    #[arg(long, default_value_t = 100_000)]
    pub cases: u64,
    /// Seed of the cases (case K's input comes from `Rng::stream(seed, K)`).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run only case K (to reproduce a failure).
    #[arg(long)]
    pub case: Option<u64>,
    /// Time limit per case in seconds (a case over it is a hang).
    #[arg(long, default_value_t = 10.0)]
    pub time_limit: f64,
}

fn records() -> (Vec<u8>, Vec<u8>) {
    let sim = fuzz::sample_simulation(4, 3);
    let params = AssemblyParams::default();
    let record: Record = granpack_protocol::make_record(
        Protocol::A,
        &params,
        &sim,
        granpack_protocol::RattlerRule::Frictional,
        30,
        30,
        0.5,
    );
    let cycle: Vec<CycleRecord> = (0..2)
        .map(|index| CycleRecord {
            index,
            branch: Branch::Ascending,
            record: record.clone(),
            moduli: None,
            moduli_error: Some("no rigid backbone".into()),
        })
        .collect();
    (
        serde_json::to_vec_pretty(&record).expect("plain data"),
        serde_json::to_vec_pretty(&cycle).expect("plain data"),
    )
}

/// Run the task.
pub fn main(a: Args) -> Result<()> {
    if !(a.time_limit.is_finite() && a.time_limit > 0.0) {
        bail!("--time-limit: {} must be > 0", a.time_limit);
    }
    let mut targets = fuzz::default_io_targets();
    let (record, cycle) = records();
    targets.push(fuzz::json_target::<Record>("record.json", vec![record]));
    targets.push(fuzz::json_target::<Vec<CycleRecord>>(
        "cycle.json",
        vec![cycle],
    ));
    targets.push(granpack_scene::fuzz::target());
    for t in &targets {
        for v in &t.valid {
            if let Err(e) = (t.read)(v) {
                bail!("{}: a valid file is refused: {e}", t.name);
            }
        }
    }
    let total = a.case.map_or(a.cases, |_| 1);
    eprintln!(
        "fuzz: {total} case(s), seed {}, {} readers, {} s per case at most",
        a.seed,
        targets.len(),
        a.time_limit
    );
    let r = fuzz::run(
        &targets,
        a.seed,
        a.cases,
        a.case,
        Duration::from_secs_f64(a.time_limit),
        &mut |done| {
            if done % 10_000 == 0 {
                eprintln!("  {done} / {total}");
            }
        },
    );
    println!(
        "| reader | cases | accepted | refused (located error) | failed | largest allocation (input) | slowest case |"
    );
    println!("|---|---:|---:|---:|---:|---|---|");
    for (name, s) in &r.targets {
        println!(
            "| {name} | {} | {} | {} | {} | {} B ({} B) | {:.2} ms (case {}) |",
            s.cases,
            s.accepted,
            s.refused,
            s.failed,
            s.largest_allocation.0,
            s.largest_allocation.1,
            1e3 * s.slowest.0,
            s.slowest.1
        );
    }
    println!(
        "\n{} cases in {:.1} s; allocations tracked: {}",
        r.targets.iter().map(|(_, s)| s.cases).sum::<u64>(),
        r.seconds,
        r.tracked_allocations
    );
    println!("\nSample refusals:");
    for (name, m) in &r.samples {
        println!("- {name}: {m}");
    }
    for f in &r.failures {
        println!(
            "\nFAILED {f}\n  rerun: cargo xtask fuzz --seed {} --case {}",
            a.seed, f.index
        );
    }
    if !r.tracked_allocations {
        bail!("the counting allocator is not installed");
    }
    if !r.ok() {
        bail!(
            "{} case(s) failed",
            r.targets.iter().map(|(_, s)| s.failed).sum::<u64>()
        );
    }
    Ok(())
}
