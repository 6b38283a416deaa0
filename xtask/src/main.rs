//! granpack's task runner: `cargo xtask <task>`.

use anyhow::{Result, bail};

const TASKS: &[(&str, &str, bool)] = &[
    ("paper-figures", "reproduce the paper: protocols A-D, the pressure cycle, Table 1, Figures 1-3, REPORT.md", false),
    ("speed-accuracy", "cost against error for each numerical knob", false),
    ("stability", "where each method breaks, with the guards that refuse it", false),
    ("bench-peers", "granpack against LAMMPS on the same state", false),
];

fn list() {
    println!("cargo xtask <task>; tasks:");
    for (name, what, built) in TASKS {
        println!("  {name:16} {what}{}", if *built { "" } else { "  [not built yet]" });
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(task) = args.first() else {
        list();
        return Ok(());
    };
    match TASKS.iter().find(|t| t.0 == task.as_str()) {
        Some((name, _, false)) => bail!("task `{name}` is not built yet"),
        Some(_) => unreachable!(),
        None => {
            list();
            bail!("unknown task `{task}`")
        }
    }
}
