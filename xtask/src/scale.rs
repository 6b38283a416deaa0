//! `cargo xtask scale`: the MD step from 10³ to 10⁶ grains on one machine.
//!
//! Each size N is a jammed frictional Hertz packing at P (`granpack_protocol::jammed`): N itself
//! when it is a tile base (`--bases`, built directly from a hard-sphere gas, frictionless
//! compression, μ = 0.3), else k×k×k periodic copies of a base state of N/k³ grains,
//! re-equilibrated with friction from fresh contacts (the builder's `tiles`). States are cached
//! with bench-peers' (`--states`). Every size is stepped from the same start with 1 thread and
//! with `--threads` threads, interleaved, `--repeats` times (about `--grain-steps` grain-steps
//! each); the table and the chart give the best and the median µs per grain-step.
//!
//! The largest size also gets: peak resident memory (VmHWM) after building and stepping it, and
//! at the end; a checkpoint written and read back (size, times), the restart stepped beside the
//! original and compared byte for byte; exports (LAMMPS data, extended XYZ) with size and time.

use crate::peers::{median, min};
use anyhow::{Context, Result, bail, ensure};
use granpack_core::cpu::{load_average, machine, process_cpu_seconds};
use granpack_io::{Checkpoint, Format, encode_checkpoint, read_checkpoint, write_checkpoint};
use granpack_md::{Simulation, StopReason};
use granpack_protocol::jammed::{CacheOutcome, JammedParams};
use granpack_report::chart::xy::{self, Series};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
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
    /// Markdown report; the chart goes beside it (`scale/cost.svg`).
    #[arg(long, default_value = "docs/scale.md")]
    out: PathBuf,
}

/// One size's timings.
struct Row {
    n: usize,
    how: String,
    build_s: f64,
    steps: u64,
    contacts: usize,
    one: Vec<Cost>,
    many: Vec<Cost>,
    identical: bool,
}

/// The resident-memory figures of this process, in kB (`VmRSS`, `VmHWM` of /proc/self/status).
fn memory_kb() -> (u64, u64) {
    let text = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next()?.parse().ok())
            .unwrap_or(0)
    };
    (field("VmRSS:"), field("VmHWM:"))
}

fn params_for(n: usize, args: &Args) -> Result<JammedParams> {
    let tiles = if args.bases.contains(&n) {
        1
    } else {
        args.bases
            .iter()
            .find_map(|&b| (2..=64).find(|k| k * k * k * b == n))
            .with_context(|| {
                format!(
                    "--grains {n}: neither a base ({:?}) nor a base times k³",
                    args.bases
                )
            })?
    };
    Ok(JammedParams {
        tiles,
        parallel_threshold: if args.threads > 1 { 0 } else { usize::MAX },
        ..JammedParams::new(n, args.pressure, args.seed)
    })
}

fn state(n: usize, args: &Args) -> Result<(Simulation, String, f64)> {
    let params = params_for(n, args)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    let (sim, report, outcome) =
        pool.install(|| crate::peers::cached_jammed(&params, &args.states))?;
    let how = match (report.tiles, outcome) {
        (1, CacheOutcome::Hit) => "built directly (cached)".to_string(),
        (1, _) => "built directly".to_string(),
        (k, o) => format!(
            "{k}³ copies of N = {}, {} re-equilibration steps{}",
            n / (k * k * k),
            report.tile_steps,
            if o == CacheOutcome::Hit {
                " (cached)"
            } else {
                ""
            }
        ),
    };
    Ok((sim, how, report.total_seconds))
}

/// Cost of one timed run, µs per grain-step: of wall time, and of CPU time of the process
/// (all its threads; on a shared machine the CPU time is the robust figure of the work done).
#[derive(Clone, Copy)]
struct Cost {
    wall: f64,
    cpu: f64,
}

/// Steps `steps` from `start` on a pool of `t` threads: the cost and the end state.
fn timed(start: &Simulation, steps: u64, t: usize) -> Result<(Cost, Simulation)> {
    let mut sim = start.clone();
    let mut p = *sim.params();
    p.parallel_threshold = if t > 1 { 0 } else { usize::MAX };
    sim.set_params(p)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
    let cpu0 = process_cpu_seconds().unwrap_or(f64::NAN);
    let t0 = Instant::now();
    let stop = pool.install(|| sim.run_steps(steps));
    let wall = t0.elapsed().as_secs_f64();
    let cpu = process_cpu_seconds().unwrap_or(f64::NAN) - cpu0;
    if let StopReason::Instability { detail } = stop {
        bail!("unstable at N = {}: {detail}", sim.grains().len());
    }
    let per = 1e6 / (sim.grains().len() as f64 * steps as f64);
    Ok((
        Cost {
            wall: wall * per,
            cpu: cpu * per,
        },
        sim,
    ))
}

fn best_of(v: &[Cost], pick: fn(&Cost) -> f64) -> f64 {
    min(&v.iter().map(pick).collect::<Vec<_>>())
}

/// What the largest size costs beyond stepping: memory, checkpoint, restart, export.
struct Large {
    n: usize,
    rss_kb: u64,
    hwm_kb: u64,
    ckpt_bytes: u64,
    write_s: f64,
    read_s: f64,
    restart_identical: bool,
    exports: Vec<(String, u64, f64)>,
}

fn large(sim: &Simulation, args: &Args) -> Result<Large> {
    let (rss_kb, hwm_kb) = memory_kb();
    std::fs::create_dir_all(&args.work)?;
    let path = args.work.join("largest.ckpt");
    let ckpt = Checkpoint {
        state: sim.state().clone(),
        rng: granpack_core::Rng::new(args.seed),
        meta: Default::default(),
    };
    let t0 = Instant::now();
    write_checkpoint(&path, &ckpt)?;
    let write_s = t0.elapsed().as_secs_f64();
    let ckpt_bytes = std::fs::metadata(&path)?.len();
    let t0 = Instant::now();
    let back = read_checkpoint(&path)?;
    let read_s = t0.elapsed().as_secs_f64();
    let restarted = Simulation::from_state(back.state)?;
    let (_, a) = timed(sim, args.restart_steps, args.threads)?;
    let (_, b) = timed(&restarted, args.restart_steps, args.threads)?;
    let bytes = |s: &Simulation| {
        encode_checkpoint(&Checkpoint {
            state: s.state().clone(),
            rng: granpack_core::Rng::new(args.seed),
            meta: Default::default(),
        })
    };
    let restart_identical = bytes(&a) == bytes(&b);
    let mut exports = Vec::new();
    for (format, name) in [
        (Format::LammpsData, "largest.data"),
        (Format::Xyz, "largest.xyz"),
    ] {
        let p = args.work.join(name);
        let t0 = Instant::now();
        granpack_io::export(sim, format, &p)?;
        exports.push((
            name.to_string(),
            std::fs::metadata(&p)?.len(),
            t0.elapsed().as_secs_f64(),
        ));
    }
    Ok(Large {
        n: sim.grains().len(),
        rss_kb,
        hwm_kb,
        ckpt_bytes,
        write_s,
        read_s,
        restart_identical,
        exports,
    })
}

pub fn main(args: Args) -> Result<()> {
    ensure!(
        !args.grains.is_empty() && args.repeats > 0 && args.threads > 0,
        "--grains, --repeats and --threads must be non-empty / positive"
    );
    let load_before = load_average().unwrap_or_default();
    let started = Instant::now();
    let largest = *args.grains.iter().max().expect("non-empty");
    let mut rows = Vec::new();
    let mut big = None;
    for &n in &args.grains {
        eprintln!("scale: N = {n}");
        let t0 = Instant::now();
        let (sim, how, built_s) = state(n, &args)?;
        eprintln!("  {how} in {:.0} s", t0.elapsed().as_secs_f64());
        let steps = ((args.grain_steps / n as f64).ceil() as u64).max(args.min_steps);
        let (mut one, mut many) = (Vec::new(), Vec::new());
        let mut identical = true;
        for _ in 0..args.repeats {
            let (u1, e1) = timed(&sim, steps, 1)?;
            let (ut, et) = timed(&sim, steps, args.threads)?;
            identical &= e1.grains().positions == et.grains().positions;
            eprintln!(
                "  {steps} steps: CPU {:.3} wall {:.3} µs/grain-step (1 thread); CPU {:.3} wall {:.3} ({} threads)",
                u1.cpu, u1.wall, ut.cpu, ut.wall, args.threads
            );
            one.push(u1);
            many.push(ut);
        }
        rows.push(Row {
            n,
            how,
            build_s: built_s,
            steps,
            contacts: sim.contact_count(),
            one,
            many,
            identical,
        });
        if n == largest {
            big = Some(large(&sim, &args)?);
        }
    }
    let big = big.expect("the largest size was run");
    let (_, hwm_end) = memory_kb();
    let load_after = load_average().unwrap_or_default();
    write_report(
        &args,
        &rows,
        &big,
        hwm_end,
        &machine(),
        &load_before,
        &load_after,
        started.elapsed().as_secs_f64(),
    )
}

#[allow(clippy::too_many_arguments)]
fn write_report(
    args: &Args,
    rows: &[Row],
    big: &Large,
    hwm_end: u64,
    machine: &str,
    load_before: &str,
    load_after: &str,
    wall: f64,
) -> Result<()> {
    let t = args.threads;
    let mut md = String::new();
    writeln!(
        md,
        "# The MD step from 10³ to 10⁶ grains (`cargo xtask scale`)\n"
    )?;
    writeln!(
        md,
        "Command: `cargo xtask scale` (release build), {wall:.0} s. Machine: {}; load average \
         (1, 5, 15 min) {load_before} before, {load_after} after (a shared machine: compare the \
         same-run ratios more than the absolute times). P = {:e} Pa, seed {}, {} timed runs per \
         size and thread count, interleaved; µs per grain-step of CPU time (all threads of the \
         process) and of wall time, best (median) of the runs. On a shared machine the CPU \
         time is the figure of the work done, the wall time of {t} threads that of the speed-up.\n",
        machine, args.pressure, args.seed, args.repeats
    )?;
    writeln!(
        md,
        "| N | state | steps per run | z | CPU, 1 thread | CPU, {t} threads | wall, 1 thread | wall, {t} threads | wall speed-up | {t}-thread run bit-identical |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|")?;
    for r in rows {
        let f = |v: &[Cost], pick: fn(&Cost) -> f64| {
            let x: Vec<f64> = v.iter().map(pick).collect();
            format!("{:.3} ({:.3})", min(&x), median(&x))
        };
        writeln!(
            md,
            "| {} | {} | {} | {:.2} | {} | {} | {} | {} | {:.2} | {} |",
            r.n,
            r.how,
            r.steps,
            2.0 * r.contacts as f64 / r.n as f64,
            f(&r.one, |c| c.cpu),
            f(&r.many, |c| c.cpu),
            f(&r.one, |c| c.wall),
            f(&r.many, |c| c.wall),
            best_of(&r.one, |c| c.wall) / best_of(&r.many, |c| c.wall),
            if r.identical { "yes" } else { "**no**" }
        )?;
    }
    let at = |n: usize| rows.iter().find(|r| r.n == n);
    if let (Some(small), Some(l)) = (at(4000), at(big.n)) {
        writeln!(
            md,
            "\nCPU cost per grain-step at N = {} against N = 4000 in the same run: {:.2}× on 1 thread, \
             {:.2}× on {t} threads (goal: within 1.3×).",
            big.n,
            best_of(&l.one, |c| c.cpu) / best_of(&small.one, |c| c.cpu),
            best_of(&l.many, |c| c.cpu) / best_of(&small.many, |c| c.cpu)
        )?;
    }
    writeln!(md, "\n## N = {}\n", big.n)?;
    writeln!(
        md,
        "- Resident memory after building and stepping it: {:.0} MB ({:.0} bytes per grain); peak \
         (VmHWM) by then {:.0} MB ({:.0} bytes per grain; goal ≤ 1 KB); peak at the end, after the \
         checkpoint, restart and exports: {:.0} MB.",
        big.rss_kb as f64 / 1024.0,
        big.rss_kb as f64 * 1024.0 / big.n as f64,
        big.hwm_kb as f64 / 1024.0,
        big.hwm_kb as f64 * 1024.0 / big.n as f64,
        hwm_end as f64 / 1024.0
    )?;
    writeln!(
        md,
        "- Checkpoint: {:.1} MB ({:.0} bytes per grain), written in {:.2} s (atomic: temporary file, \
         fsync, rename), read and verified in {:.2} s.",
        big.ckpt_bytes as f64 / 1e6,
        big.ckpt_bytes as f64 / big.n as f64,
        big.write_s,
        big.read_s
    )?;
    writeln!(
        md,
        "- Restart: the state read back and the original, each stepped {} steps on {t} threads: \
         checkpoints {}.",
        args.restart_steps,
        if big.restart_identical {
            "byte-identical"
        } else {
            "**differ**"
        }
    )?;
    for (name, bytes, s) in &big.exports {
        writeln!(
            md,
            "- Export `{name}`: {:.1} MB in {s:.2} s.",
            *bytes as f64 / 1e6
        )?;
    }
    writeln!(
        md,
        "\nBuild times of the states (wall s, when built; cached states keep theirs): {}.\n",
        rows.iter()
            .map(|r| format!("N = {}: {:.0}", r.n, r.build_s))
            .collect::<Vec<_>>()
            .join(", ")
    )?;
    let chart = args
        .out
        .parent()
        .unwrap_or(Path::new("."))
        .join("scale")
        .join("cost.svg");
    std::fs::create_dir_all(chart.parent().expect("has a parent"))?;
    let series = |label: String, k: usize, pick: &dyn Fn(&Row) -> f64| Series {
        label,
        points: rows
            .iter()
            .map(|r| ((r.n as f64).log10(), pick(r)))
            .collect(),
        color: xy::color(k),
        line: true,
    };
    xy::chart(
        &chart,
        "MD step cost against N (jammed Hertz–Mindlin, μ = 0.3)",
        "log10 N",
        "µs per grain-step (best run)",
        &[
            series("CPU, 1 thread".into(), 0, &|r| best_of(&r.one, |c| c.cpu)),
            series(format!("CPU, {t} threads"), 1, &|r| {
                best_of(&r.many, |c| c.cpu)
            }),
            series("wall, 1 thread".into(), 2, &|r| best_of(&r.one, |c| c.wall)),
            series(format!("wall, {t} threads"), 3, &|r| {
                best_of(&r.many, |c| c.wall)
            }),
        ],
        &[],
    )?;
    writeln!(md, "![cost per grain-step against N](scale/cost.svg)")?;
    granpack_io::write_atomic(&args.out, md.as_bytes())?;
    eprintln!(
        "scale: wrote {} and {}",
        args.out.display(),
        chart.display()
    );
    Ok(())
}

/// The report and chart pinned on synthetic rows (`tests/golden/scale*`, written by the
/// renderer before it moved to the library): the moved renderer must give the same bytes.
#[cfg(test)]
mod golden {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    fn cost(wall: f64, cpu: f64) -> Cost {
        Cost { wall, cpu }
    }

    fn rows() -> Vec<Row> {
        let row = |n: usize, how: &str, k: f64, identical: bool| Row {
            n,
            how: how.into(),
            build_s: 12.5 * k,
            steps: 40_000_000 / n as u64,
            contacts: 3 * n + 17,
            one: vec![cost(0.41 * k, 0.405 * k), cost(0.43 * k, 0.42 * k)],
            many: vec![
                cost(0.23 * k, 0.45 * k),
                cost(0.22 * k, 0.44 * k),
                cost(0.25 * k, 0.47 * k),
            ],
            identical,
        };
        vec![
            row(1000, "built directly (cached)", 1.0, true),
            row(4000, "built directly", 1.05, true),
            row(
                32000,
                "2³ copies of N = 4000, 2500 re-equilibration steps",
                1.1,
                false,
            ),
        ]
    }

    fn big() -> Large {
        Large {
            n: 32000,
            rss_kb: 51_200,
            hwm_kb: 61_440,
            ckpt_bytes: 4_321_987,
            write_s: 0.0123,
            read_s: 0.0456,
            restart_identical: true,
            exports: vec![
                ("largest.data".into(), 3_210_000, 0.25),
                ("largest.xyz".into(), 2_100_000, 0.125),
            ],
        }
    }

    fn check(name: &str, text: &str) {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../crates/granpack-report/tests/golden")
            .join(name);
        if std::env::var_os("GRANPACK_WRITE_GOLDEN").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, text).unwrap();
        }
        let want = std::fs::read_to_string(&path).expect("golden file");
        assert_eq!(text, want, "{name}");
    }

    #[test]
    fn report_and_chart_are_the_pinned_ones() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("scale.md");
        let args = Cli::try_parse_from(["scale", "--threads", "2", "--out", out.to_str().unwrap()])
            .unwrap()
            .args;
        write_report(
            &args,
            &rows(),
            &big(),
            71_680,
            "test machine (2 cores)",
            "1.00 0.50 0.25",
            "1.50 0.75 0.40",
            1234.5,
        )
        .unwrap();
        check("scale.md", &std::fs::read_to_string(&out).unwrap());
        check(
            "scale-cost.svg",
            &std::fs::read_to_string(dir.path().join("scale/cost.svg")).unwrap(),
        );
    }
}
