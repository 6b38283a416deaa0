//! The report of the scaling runs (`cargo xtask scale`, `docs/scale.md`): the table of µs per
//! grain-step against N, 1 and T threads, what the largest size costs beyond stepping, and the
//! chart `scale/cost.svg`. The runs are `granpack_studies::scale`.

use crate::Result;
use crate::chart::xy::{self, Series};
use crate::peers::{median, min};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Cost of one timed run, µs per grain-step: of wall time, and of CPU time of the process
/// (all its threads; on a shared machine the CPU time is the robust figure of the work done).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost {
    /// Wall µs per grain-step.
    pub wall: f64,
    /// CPU µs per grain-step (all threads).
    pub cpu: f64,
}

/// One size's timings.
#[derive(Debug, Clone)]
pub struct ScaleRow {
    /// Grains.
    pub n: usize,
    /// How the state was made ("built directly (cached)", "k³ copies of …").
    pub how: String,
    /// Wall seconds of its build (when it was built).
    pub build_s: f64,
    /// Steps per timed run.
    pub steps: u64,
    /// Contacts of the state.
    pub contacts: usize,
    /// The 1-thread runs.
    pub one: Vec<Cost>,
    /// The T-thread runs.
    pub many: Vec<Cost>,
    /// Whether every T-thread run ended bit-identical to the 1-thread run.
    pub identical: bool,
}

/// What the largest size costs beyond stepping: memory, checkpoint, restart, export.
#[derive(Debug, Clone)]
pub struct Large {
    /// Grains.
    pub n: usize,
    /// Resident memory after building and stepping it (kB).
    pub rss_kb: u64,
    /// Peak resident memory by then (kB).
    pub hwm_kb: u64,
    /// Peak resident memory at the end of the task (kB).
    pub hwm_end_kb: u64,
    /// Checkpoint size (bytes).
    pub ckpt_bytes: u64,
    /// Checkpoint write seconds.
    pub write_s: f64,
    /// Checkpoint read seconds.
    pub read_s: f64,
    /// Whether the restart and the original ended byte-identical.
    pub restart_identical: bool,
    /// (file name, bytes, seconds) of each export.
    pub exports: Vec<(String, u64, f64)>,
    /// The memory of a restart cycle, if it could be measured.
    pub cycle: Option<CycleMemory>,
    /// The grain-order study on a moving state of this size, if it was run.
    pub order: Option<OrderStudy>,
}

/// Grain order across neighbour rebuilds (`granpack_studies::scale::order`): runs on one thread
/// from the largest state dilated and set moving, in Morton order, scrambled, and scrambled
/// with spatial re-sorts at rebuilds.
#[derive(Debug, Clone, PartialEq)]
pub struct OrderStudy {
    /// Grains.
    pub n: usize,
    /// Packing fraction of the moving state.
    pub fraction: f64,
    /// Contacts at its start.
    pub contacts: usize,
    /// Steps before the timed ones: up to and including the re-sorting run's first sort.
    pub warm: u64,
    /// Timed steps.
    pub timed: u64,
    /// Fewest steps between two sorts of the re-sorting run.
    pub interval: u64,
    /// CPU seconds of one sort of the scrambled state (`Simulation::sort_spatially`).
    pub sort_seconds: f64,
    /// The runs.
    pub runs: Vec<OrderRun>,
}

/// One run of the [`OrderStudy`].
#[derive(Debug, Clone, PartialEq)]
pub struct OrderRun {
    /// What the run is.
    pub label: String,
    /// CPU µs per grain-step over the timed steps.
    pub cpu_us: f64,
    /// Neighbour rebuilds in the steps before the timed ones, and in the timed ones.
    pub rebuilds_warm: u64,
    /// See `rebuilds_warm`.
    pub rebuilds_timed: u64,
    /// Spatial sorts in the steps before the timed ones, and in the timed ones.
    pub sorts_warm: u64,
    /// See `sorts_warm`.
    pub sorts_timed: u64,
}

/// The memory of a restart cycle of the largest state in a process of its own (read the
/// checkpoint, step it, write a checkpoint).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleMemory {
    /// Steps of the cycle.
    pub steps: u64,
    /// Threads of the cycle.
    pub threads: usize,
    /// Resident memory at the start of the cycle (kB).
    pub before_kb: u64,
    /// Peak resident memory during the cycle (kB).
    pub peak_kb: u64,
}

/// What the report's first paragraph says about the run.
#[derive(Debug, Clone, Default)]
pub struct Header {
    /// The machine (`granpack_core::cpu::machine`).
    pub machine: String,
    /// Load average before the runs.
    pub load_before: String,
    /// Load average after the runs.
    pub load_after: String,
    /// Wall seconds of the task.
    pub wall_seconds: f64,
    /// Threads of the parallel runs.
    pub threads: usize,
    /// Confining pressure (Pa).
    pub pressure: f64,
    /// Seed of the base states.
    pub seed: u64,
    /// Timed runs per size and thread count.
    pub repeats: usize,
    /// Steps of the restart check.
    pub restart_steps: u64,
}

/// The best (smallest) value of `pick` over the runs.
pub fn best_of(v: &[Cost], pick: fn(&Cost) -> f64) -> f64 {
    min(&v.iter().map(pick).collect::<Vec<_>>())
}

/// Write the report to `out` and its chart to `scale/cost.svg` beside it.
pub fn write(out: &Path, h: &Header, rows: &[ScaleRow], big: &Large) -> Result<PathBuf> {
    let md = render(h, rows, big);
    let chart = out
        .parent()
        .unwrap_or(Path::new("."))
        .join("scale")
        .join("cost.svg");
    let dir = chart.parent().expect("has a parent");
    std::fs::create_dir_all(dir).map_err(|source| crate::ReportError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    cost_chart(&chart, h.threads, rows)?;
    granpack_io::write_atomic(out, md.as_bytes())?;
    Ok(chart)
}

/// The markdown report.
pub fn render(h: &Header, rows: &[ScaleRow], big: &Large) -> String {
    let t = h.threads;
    let (machine, load_before, load_after, wall) =
        (&h.machine, &h.load_before, &h.load_after, h.wall_seconds);
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# The MD step from 10³ to 10⁶ grains (`cargo xtask scale`)\n"
    );
    let _ = writeln!(
        md,
        "Command: `cargo xtask scale` (release build), {wall:.0} s. Machine: {}; load average \
         (1, 5, 15 min) {load_before} before, {load_after} after (a shared machine: compare the \
         same-run ratios more than the absolute times). P = {:e} Pa, seed {}, {} timed runs per \
         size and thread count, interleaved; µs per grain-step of CPU time (all threads of the \
         process) and of wall time, best (median) of the runs. On a shared machine the CPU \
         time is the figure of the work done, the wall time of {t} threads that of the speed-up.\n",
        machine, h.pressure, h.seed, h.repeats
    );
    let _ = writeln!(
        md,
        "| N | state | steps per run | z | CPU, 1 thread | CPU, {t} threads | wall, 1 thread | wall, {t} threads | wall speed-up | {t}-thread run bit-identical |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let f = |v: &[Cost], pick: fn(&Cost) -> f64| {
            let x: Vec<f64> = v.iter().map(pick).collect();
            format!("{:.3} ({:.3})", min(&x), median(&x))
        };
        let _ = writeln!(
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
        );
    }
    let at = |n: usize| rows.iter().find(|r| r.n == n);
    if let (Some(small), Some(l)) = (at(4000), at(big.n)) {
        let _ = writeln!(
            md,
            "\nCPU cost per grain-step at N = {} against N = 4000 in the same run: {:.2}× on 1 thread, \
             {:.2}× on {t} threads (goal: within 1.3×).",
            big.n,
            best_of(&l.one, |c| c.cpu) / best_of(&small.one, |c| c.cpu),
            best_of(&l.many, |c| c.cpu) / best_of(&small.many, |c| c.cpu)
        );
    }
    let _ = writeln!(md, "\n## N = {}\n", big.n);
    let _ = writeln!(
        md,
        "- Resident memory after building and stepping it: {:.0} MB ({:.0} bytes per grain); peak \
         (VmHWM) by then {:.0} MB ({:.0} bytes per grain; goal ≤ 1 KB); peak at the end, after the \
         checkpoint, restart and exports: {:.0} MB.",
        big.rss_kb as f64 / 1024.0,
        big.rss_kb as f64 * 1024.0 / big.n as f64,
        big.hwm_kb as f64 / 1024.0,
        big.hwm_kb as f64 * 1024.0 / big.n as f64,
        big.hwm_end_kb as f64 / 1024.0
    );
    match &big.cycle {
        Some(c) => {
            let _ = writeln!(
                md,
                "- A restart cycle in a fresh process (read the checkpoint, {} steps on {} threads, \
                 write a checkpoint), as a restarted run does it: peak resident memory {:.0} MB \
                 ({:.0} bytes per grain; goal ≤ 1 KB), from {:.0} MB resident at its start.",
                c.steps,
                c.threads,
                c.peak_kb as f64 / 1024.0,
                c.peak_kb as f64 * 1024.0 / big.n as f64,
                c.before_kb as f64 / 1024.0
            );
        }
        None => {
            let _ = writeln!(
                md,
                "- The memory of a restart cycle on its own was not measured (no \
                 `/proc/self/clear_refs` to reset the high-water mark)."
            );
        }
    }
    let _ = writeln!(
        md,
        "- Checkpoint: {:.1} MB ({:.0} bytes per grain), written in {:.2} s (atomic: temporary file, \
         fsync, rename), read and verified in {:.2} s.",
        big.ckpt_bytes as f64 / 1e6,
        big.ckpt_bytes as f64 / big.n as f64,
        big.write_s,
        big.read_s
    );
    let _ = writeln!(
        md,
        "- Restart: the state read back and the original, each stepped {} steps on {t} threads: \
         checkpoints {}.",
        h.restart_steps,
        if big.restart_identical {
            "byte-identical"
        } else {
            "**differ**"
        }
    );
    for (name, bytes, s) in &big.exports {
        let _ = writeln!(
            md,
            "- Export `{name}`: {:.1} MB in {s:.2} s.",
            *bytes as f64 / 1e6
        );
    }
    if let Some(o) = &big.order {
        order_section(&mut md, o);
    }
    let _ = writeln!(
        md,
        "\nBuild times of the states (wall s, when built; cached states keep theirs): {}.\n",
        rows.iter()
            .map(|r| format!("N = {}: {:.0}", r.n, r.build_s))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(md, "![cost per grain-step against N](scale/cost.svg)");
    md
}

/// The cost of one sort of the [`OrderStudy`] in steps of its Morton-order run.
fn steps_per_sort(o: &OrderStudy) -> f64 {
    let step_s = o
        .runs
        .first()
        .map_or(f64::NAN, |r| r.cpu_us * 1e-6 * o.n as f64);
    o.sort_seconds / step_s
}

/// The grain-order study's paragraph and table.
fn order_section(md: &mut String, o: &OrderStudy) {
    let _ = writeln!(
        md,
        "\n### Grain order across neighbour rebuilds\n\n\
         A jammed packing keeps its Morton order (its grains do not pass their neighbours), so \
         the order is measured on the N = {} state dilated to Φ = {} and set moving (elastic, \
         Gaussian velocities; {} contacts at the start), whose list is rebuilt every few steps: \
         {} steps (up to the re-sorting run's first sort), then {} timed steps on one thread, from the Morton order, from a random \
         numbering (as after a long flow), and from the random numbering with \
         `spatial_sort = AtRebuild {{ interval: {} }}`. CPU µs per grain-step over the timed \
         steps. One sort of the scrambled state on its own took {:.2} CPU s, {:.1} Morton-order \
         steps: {:.1} % of the step time at LAMMPS's default of a sort every 1000 steps.\n",
        o.n,
        o.fraction,
        o.contacts,
        o.warm,
        o.timed,
        o.interval,
        o.sort_seconds,
        steps_per_sort(o),
        100.0 * steps_per_sort(o) / 1000.0
    );
    let _ = writeln!(
        md,
        "| run | CPU µs per grain-step | against the Morton order | rebuilds (before, timed) | sorts (before, timed) |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    let reference = o.runs.first().map_or(f64::NAN, |r| r.cpu_us);
    for r in &o.runs {
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.2}× | {}, {} | {}, {} |",
            r.label,
            r.cpu_us,
            r.cpu_us / reference,
            r.rebuilds_warm,
            r.rebuilds_timed,
            r.sorts_warm,
            r.sorts_timed
        );
    }
}

/// The chart: µs per grain-step (best run) against log10 N, CPU and wall, 1 and T threads.
pub fn cost_chart(path: &Path, t: usize, rows: &[ScaleRow]) -> Result<()> {
    let series = |label: String, k: usize, pick: &dyn Fn(&ScaleRow) -> f64| Series {
        label,
        points: rows
            .iter()
            .map(|r| ((r.n as f64).log10(), pick(r)))
            .collect(),
        color: xy::color(k),
        line: true,
    };
    xy::chart(
        path,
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
    )
}

/// The report and chart pinned on synthetic rows (`tests/golden/scale*`, written by the
/// renderer in xtask before it moved here): the moved renderer gives the same bytes.
#[cfg(test)]
mod golden {
    use super::*;

    fn cost(wall: f64, cpu: f64) -> Cost {
        Cost { wall, cpu }
    }

    fn rows() -> Vec<ScaleRow> {
        let row = |n: usize, how: &str, k: f64, identical: bool| ScaleRow {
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
            hwm_end_kb: 71_680,
            cycle: Some(CycleMemory {
                steps: 10,
                threads: 2,
                before_kb: 3_072,
                peak_kb: 40_960,
            }),
            ckpt_bytes: 4_321_987,
            write_s: 0.0123,
            read_s: 0.0456,
            restart_identical: true,
            order: Some(OrderStudy {
                n: 32000,
                fraction: 0.6,
                contacts: 12,
                warm: 30,
                timed: 60,
                interval: 10,
                sort_seconds: 0.0125,
                runs: vec![
                    OrderRun {
                        label: "Morton order, no re-sort".into(),
                        cpu_us: 0.125,
                        rebuilds_warm: 3,
                        rebuilds_timed: 6,
                        sorts_warm: 0,
                        sorts_timed: 0,
                    },
                    OrderRun {
                        label: "scrambled, re-sorted at rebuilds".into(),
                        cpu_us: 0.15,
                        rebuilds_warm: 3,
                        rebuilds_timed: 5,
                        sorts_warm: 1,
                        sorts_timed: 4,
                    },
                ],
            }),
            exports: vec![
                ("largest.data".into(), 3_210_000, 0.25),
                ("largest.xyz".into(), 2_100_000, 0.125),
            ],
        }
    }

    #[test]
    fn report_and_chart_are_the_pinned_ones() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("scale.md");
        let header = Header {
            machine: "test machine (2 cores)".into(),
            load_before: "1.00 0.50 0.25".into(),
            load_after: "1.50 0.75 0.40".into(),
            wall_seconds: 1234.5,
            threads: 2,
            pressure: 1e4,
            seed: 1,
            repeats: 3,
            restart_steps: 10,
        };
        let chart = write(&out, &header, &rows(), &big()).unwrap();
        assert_eq!(chart, dir.path().join("scale/cost.svg"));
        crate::assert_golden("scale.md", &std::fs::read_to_string(&out).unwrap());
        crate::assert_golden(
            "scale-cost.svg",
            &std::fs::read_to_string(dir.path().join("scale/cost.svg")).unwrap(),
        );
    }

    #[test]
    fn best_of_picks_the_smallest_of_the_chosen_figure() {
        let v = [
            Cost {
                wall: 2.0,
                cpu: 0.5,
            },
            Cost {
                wall: 1.0,
                cpu: 0.7,
            },
        ];
        assert_eq!(best_of(&v, |c| c.wall), 1.0);
        assert_eq!(best_of(&v, |c| c.cpu), 0.5);
        assert_eq!(best_of(&[], |c| c.cpu), f64::INFINITY);
    }
}
