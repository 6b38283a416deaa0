//! `cargo xtask scale`: the MD step from 10³ to 10⁶ grains on one machine. The runs are
//! `granpack_studies::scale`, the report and chart `granpack_report::scale`.

use anyhow::Result;
use granpack_core::cpu::{load_average, machine};
use granpack_studies::scale::{self, ScalePlan};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Sizes N (grains); each is a base or base·k³ for a base of `--bases`.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1000,4000,8000,32000,64000,216000,512000,1000000"
    )]
    grains: Vec<usize>,
    /// Sizes built directly; the others are tiled from the first base that divides them as k³.
    #[arg(long, value_delimiter = ',', default_value = "1000,4000")]
    bases: Vec<usize>,
    /// Confining pressure (Pa).
    #[arg(long, default_value_t = 1e4)]
    pressure: f64,
    /// Seed of the base states.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Threads of the parallel runs (and of the state builds).
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Grain-steps per timed run (steps = this / N, at least `--min-steps`).
    #[arg(long, default_value_t = 4e7)]
    grain_steps: f64,
    /// Fewest steps of a timed run.
    #[arg(long, default_value_t = 20)]
    min_steps: u64,
    /// Timed runs per size and thread count (interleaved 1, T, 1, T, ...).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Steps of the restart check on the largest size (original and restart, compared).
    #[arg(long, default_value_t = 10)]
    restart_steps: u64,
    /// Directory of the cached jammed states (shared with bench-peers).
    #[arg(long, default_value = "target/bench-states")]
    states: PathBuf,
    /// Working directory (the largest state's checkpoint and exports).
    #[arg(long, default_value = "target/scale")]
    work: PathBuf,
    /// Most steps of the grain-order study before its timed ones (it steps until its re-sorting run first sorts).
    #[arg(long, default_value_t = 300)]
    order_warm_steps: u64,
    /// Timed steps of each run of the grain-order study (0: no study).
    #[arg(long, default_value_t = 60)]
    order_steps: u64,
    /// Fewest steps between two sorts in the order study's re-sorting run.
    #[arg(long, default_value_t = 100)]
    order_interval: u64,
    /// Markdown report; the chart goes beside it (`scale/cost.svg`).
    #[arg(long, default_value = "docs/scale.md")]
    out: PathBuf,
}

/// `cargo xtask scale`.
pub fn main(args: Args) -> Result<()> {
    let plan = ScalePlan {
        grains: args.grains,
        bases: args.bases,
        pressure: args.pressure,
        seed: args.seed,
        threads: args.threads,
        grain_steps: args.grain_steps,
        min_steps: args.min_steps,
        repeats: args.repeats,
        restart_steps: args.restart_steps,
        states: args.states,
        work: args.work,
        order_steps: (args.order_warm_steps, args.order_steps),
        order_interval: args.order_interval,
    };
    let load_before = load_average().unwrap_or_default();
    let started = Instant::now();
    let (rows, mut big) = scale::run(&plan)?;
    // Every state of the study is dropped by now; the cycle runs in a process of its own, so
    // that the heap the study kept is not counted in its peak.
    big.cycle = cycle_in_child(&plan)?;
    let header = granpack_report::scale::Header {
        machine: machine(),
        load_before,
        load_after: load_average().unwrap_or_default(),
        wall_seconds: started.elapsed().as_secs_f64(),
        threads: plan.threads,
        pressure: plan.pressure,
        seed: plan.seed,
        repeats: plan.repeats,
        restart_steps: plan.restart_steps,
    };
    let chart = granpack_report::scale::write(&args.out, &header, &rows, &big)?;
    eprintln!(
        "scale: wrote {} and {}",
        args.out.display(),
        chart.display()
    );
    Ok(())
}

/// `cargo xtask scale-cycle` (hidden): one restart cycle, its memory printed as one line.
#[derive(clap::Args, Debug)]
pub struct CycleArgs {
    /// Checkpoint to restart from.
    #[arg(long)]
    checkpoint: PathBuf,
    /// Checkpoint to write at the end.
    #[arg(long)]
    out: PathBuf,
    /// Steps of the cycle.
    #[arg(long)]
    steps: u64,
    /// Threads of the cycle.
    #[arg(long)]
    threads: usize,
}

/// The line `scale-cycle` prints: `cycle-memory STEPS THREADS BEFORE_KB PEAK_KB`, or
/// `cycle-memory none` where the high-water mark cannot be reset.
const CYCLE_LINE: &str = "cycle-memory";

/// `cargo xtask scale-cycle`.
pub fn cycle(a: CycleArgs) -> Result<()> {
    match scale::cycle_memory(&a.checkpoint, &a.out, a.steps, a.threads)? {
        Some(c) => println!(
            "{CYCLE_LINE} {} {} {} {}",
            c.steps, c.threads, c.before_kb, c.peak_kb
        ),
        None => println!("{CYCLE_LINE} none"),
    }
    Ok(())
}

/// The restart cycle of the largest state's checkpoint, run by this binary in a child process.
fn cycle_in_child(plan: &ScalePlan) -> Result<Option<scale::CycleMemory>> {
    let exe = std::env::current_exe()?;
    let out = std::process::Command::new(&exe)
        .arg("scale-cycle")
        .arg("--checkpoint")
        .arg(plan.work.join("largest.ckpt"))
        .arg("--out")
        .arg(plan.work.join("cycle.ckpt"))
        .args(["--steps", &plan.restart_steps.to_string()])
        .args(["--threads", &plan.threads.to_string()])
        .stderr(std::process::Stdio::inherit())
        .output()?;
    if !out.status.success() {
        anyhow::bail!("scale-cycle ({}) failed: {}", exe.display(), out.status);
    }
    parse_cycle(&String::from_utf8_lossy(&out.stdout))
}

/// The cycle's memory from what `scale-cycle` printed (its [`CYCLE_LINE`]).
fn parse_cycle(text: &str) -> Result<Option<scale::CycleMemory>> {
    let words: Vec<&str> = text
        .lines()
        .find_map(|l| l.strip_prefix(CYCLE_LINE))
        .ok_or_else(|| anyhow::anyhow!("scale-cycle printed no `{CYCLE_LINE}` line: {text}"))?
        .split_whitespace()
        .collect();
    if words == ["none"] {
        return Ok(None);
    }
    let num = |k: usize| -> Result<u64> {
        words
            .get(k)
            .and_then(|w| w.parse().ok())
            .ok_or_else(|| anyhow::anyhow!("scale-cycle: bad `{CYCLE_LINE}` line: {text}"))
    };
    Ok(Some(scale::CycleMemory {
        steps: num(0)?,
        threads: num(1)? as usize,
        before_kb: num(2)?,
        peak_kb: num(3)?,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cycle_line_is_read_back_and_a_bad_one_refused() {
        let c = parse_cycle("scale: cycle\ncycle-memory 10 2 4096 763468\n").unwrap();
        assert_eq!(
            c,
            Some(scale::CycleMemory {
                steps: 10,
                threads: 2,
                before_kb: 4096,
                peak_kb: 763468
            })
        );
        assert_eq!(parse_cycle("cycle-memory none\n").unwrap(), None);
        for bad in [
            "",
            "nothing here",
            "cycle-memory 10 2 x 5",
            "cycle-memory 10 2 4096",
        ] {
            assert!(parse_cycle(bad).is_err(), "{bad:?}");
        }
    }
}
