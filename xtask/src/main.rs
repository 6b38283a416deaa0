//! granpack's task runner: `cargo xtask <task>`.

mod aggregate;
mod claims;
mod cost;
mod paper;
mod peers;
mod plots;
mod progress;
mod protocol_d;
mod report;
mod speed_accuracy;
mod stability;

use anyhow::{Result, bail};

const TASKS: &[(&str, &str, bool)] = &[
    (
        "paper-figures",
        "reproduce the paper: protocols A-D, the pressure cycle, Table 1, Figures 1-3, REPORT.md",
        true,
    ),
    (
        "speed-accuracy",
        "cost against error for each numerical knob, and what modelling less saves",
        true,
    ),
    (
        "cost-table",
        "where the CPU time of one sample goes, stage by stage (steps, CPU s, µs per grain-step)",
        true,
    ),
    (
        "stability",
        "where each method breaks, with the guards that refuse it",
        true,
    ),
    (
        "bench-peers",
        "granpack against LAMMPS on the same state",
        true,
    ),
    (
        "protocol-d",
        "what moves protocol D's density: assembly cap, damping, gas velocities",
        true,
    ),
];

fn list() {
    println!("cargo xtask <task>; tasks:");
    for (name, what, built) in TASKS {
        println!(
            "  {name:16} {what}{}",
            if *built { "" } else { "  [not built yet]" }
        );
    }
    println!("`cargo xtask <task> --help` for a task's options.");
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(task) = args.first() else {
        list();
        return Ok(());
    };
    match TASKS.iter().find(|t| t.0 == task.as_str()) {
        Some(("paper-figures", _, true)) => paper::main(&args),
        Some(("bench-peers", _, true)) => peers::main(&args),
        Some(("stability", _, true)) => stability::main(&args),
        Some(("speed-accuracy", _, true)) => speed_accuracy::main(&args),
        Some(("protocol-d", _, true)) => protocol_d::main(&args),
        Some(("cost-table", _, true)) => cost::main(&args),
        Some((name, _, false)) => {
            eprintln!(
                "cargo xtask {name}: not built yet (see `cargo xtask` for the tasks that are)"
            );
            std::process::exit(2)
        }
        Some((name, _, true)) => {
            unreachable!("task `{name}` is marked built but has no entry point")
        }
        None => {
            list();
            bail!("unknown task `{task}`")
        }
    }
}
