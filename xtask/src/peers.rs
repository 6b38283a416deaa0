//! `cargo xtask bench-peers`: granpack against LAMMPS on the same jammed periodic state.
//!
//! For each (N, P): take the jammed state of `granpack_protocol::jammed` (event-driven gas near
//! jamming, frictionless compression to P, μ = 0.3; cached in `--states`, built when missing or
//! stale), or a checkpoint given with `--from`. Export it as a LAMMPS data file and rebuild it in
//! granpack from that same file (fresh contacts, as LAMMPS starts), then
//! 1. **forces**: granpack's initial per-grain forces against LAMMPS's `run` setup forces
//!    (damping off, no tangential history, so both are pure Hertz normal sums); largest
//!    difference relative to the mean normal force ⟨F_N⟩, tolerance [`FORCE_TOL`];
//! 2. **trajectory**: `--steps` steps from the same start in both codes, damping off, the same
//!    fixed Δt (granpack's own Δt rule on the imported state), μ = 0.3,
//!    `mindlin_rescale/force`; the largest position difference relative to the mean diameter
//!    and to the largest displacement of the run, tolerance [`POS_TOL_KAPPA`]/κ of the latter
//!    (κ = (Ẽ/P)^(2/3) the stiffness number: the lever-arm difference below is O(h/R) ~ 1/κ,
//!    so an agreement within 10/κ is the agreement of equal physics);
//! 3. **speed**: the same `--steps` steps, `--repeats` times each from the same start,
//!    interleaved (granpack 1 thread, granpack `--threads` threads, LAMMPS), so that the load
//!    of a shared machine hits all three alike. granpack is timed in this process exactly as
//!    `granpack step` does it (release build, fixed cell, `fixed_time_step`, serial force loop
//!    with `parallel_threshold = usize::MAX` on 1 thread, a rayon pool of T threads with
//!    `parallel_threshold = 0` otherwise, `Simulation::run_steps`, no equilibrium checks);
//!    LAMMPS by its own `Loop time` (startup, `read_data` and setup excluded), one process,
//!    `OMP_NUM_THREADS=1`. The 1- and T-thread granpack runs must end bit-identical;
//! 4. **neighbour rebuild**: `--rebuild-rounds` interleaved rounds, each: granpack's
//!    `NeighborList::build` timed directly on the imported state's cell, positions and radii
//!    (skin = `skin_fraction` × mean diameter, as the driver uses), many builds from warm
//!    buffers (the same list rebuilt) and from cold (a new list each time), on 1 and `--threads`
//!    threads, and warm on the same grains renumbered in spatial Morton order
//!    (`Simulation::sort_spatially`, as LAMMPS sorts its atoms); then one LAMMPS run of
//!    `--rebuild-steps` steps with `neigh_modify every 1 check no` (a rebuild every step), whose
//!    `Neigh` time of the timing breakdown divided by its `Neighbor list builds` is the cost of
//!    one build. The table shows medians over all builds (granpack) and over the rounds
//!    (LAMMPS). Rebuilds are also counted in the timed runs.
//!
//! LAMMPS setup: `units si`, `atom_style sphere`, `pair_style granular`,
//! `pair_coeff * * hertz/material E 0 ν tangential mindlin_rescale/force NULL 0 μ damping
//! viscoelastic` (normal damping coefficient 0, no tangential damping), `fix nve/sphere`,
//! `neighbor <granpack skin> bin`, `neigh_modify delay 0 every 1 check yes`.
//!
//! **Lever arm.** granpack's contact point is by default at `R − h/2` from each centre for both
//! the torque and the contact-point velocity. LAMMPS (checked in the 2021 source of `pair
//! granular`) uses `R − h/2` for the torque but the full radii `R_i, R_j` in the relative
//! rotational velocity (`wr = radi ω_i + radj ω_j`). The difference is `O(h/R) ≈ 1/κ` in the
//! rotational part of the tangential increments; in the comparison at rest above its effect on
//! the trajectory is part of the reported position difference. The comparison on a moving,
//! sliding state ([`moving`]) runs granpack with `LeverArm::Lammps` (LAMMPS's arms) and with the
//! default, and with `--agreement-only` only that comparison runs.

use anyhow::{Context, Result, bail};
use clap::Parser;
use glam::DVec3;
use granpack_io::{Checkpoint, Format, read_checkpoint, write_checkpoint};
use granpack_md::{Simulation, StopReason};
use granpack_neighbors::NeighborList;
use granpack_protocol::jammed::{CacheOutcome, JammedParams, JammedReport, jammed_cached};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

mod lammps;
mod moving;
mod report;
mod runs;
use lammps::*;
use report::*;
use runs::*;
pub(crate) use runs::{cached_jammed, median, min};

#[derive(Parser, Debug)]
#[command(
    name = "bench-peers",
    about = "granpack against LAMMPS on the same jammed state"
)]
pub struct Args {
    /// Grain counts.
    #[arg(long, value_delimiter = ',', default_value = "4000,32000")]
    grains: Vec<usize>,
    /// Pressures (Pa).
    #[arg(long, value_delimiter = ',', default_value = "1e4,1e6")]
    pressures: Vec<f64>,
    /// Seed of the jammed states.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Use these checkpoints instead of the jammed builder (overrides --grains/--pressures).
    #[arg(long, value_delimiter = ',')]
    from: Vec<PathBuf>,
    /// MD steps of each run, in each code.
    #[arg(long, default_value_t = 300)]
    steps: u64,
    /// Timed runs per code (from the same start; the table shows the fastest and the median).
    #[arg(long, default_value_t = 3)]
    repeats: usize,
    /// Threads of the parallel granpack run.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Steps of the LAMMPS run that rebuilds its neighbour list every step.
    #[arg(long, default_value_t = 50)]
    rebuild_steps: u64,
    /// Interleaved rounds of the rebuild timing (granpack builds, then one LAMMPS rebuild run).
    #[arg(long, default_value_t = 3)]
    rebuild_rounds: usize,
    /// States of more grains are built as k×k×k periodic copies of a state of N/k³ grains when
    /// N/k³ equals this (`JammedParams::tiles`; 0: always build directly).
    #[arg(long, default_value_t = 4000)]
    tile_base: usize,
    /// Directory of the cached jammed states.
    #[arg(long, default_value = "target/bench-states")]
    states: PathBuf,
    /// Only build (or load) the states and print how they were made.
    #[arg(long)]
    build_only: bool,
    /// Only the agreement on the moving, sliding state (no speed or rebuild timing, no
    /// agreement at rest); the report then holds the states and that table.
    #[arg(long)]
    agreement_only: bool,
    /// Working directory for the exported states and LAMMPS runs.
    #[arg(long, default_value = "target/bench-peers")]
    work: PathBuf,
    /// Markdown report.
    #[arg(long, default_value = "docs/bench-peers.md")]
    out: PathBuf,
}

/// Largest per-grain force difference at the start, relative to the mean normal force.
const FORCE_TOL: f64 = 1e-9;
/// Largest position difference after the run, relative to the largest displacement of the run,
/// times the stiffness number κ = (Ẽ/P)^(2/3) (tolerance 10/κ: 2.6e-4 at 10 kPa, 5.6e-3 at
/// 1 MPa for glass).
const POS_TOL_KAPPA: f64 = 10.0;
/// Largest position difference on the moving, sliding state with `--lever-arm lammps`,
/// relative to the largest displacement of the run ("near round-off": the two codes do the
/// same physics in different operation orders).
const MOVING_POS_TOL: f64 = 1e-9;

/// A state to compare and where it came from.
struct Source {
    label: String,
    sim: Simulation,
    report: Option<JammedReport>,
    outcome: String,
}

/// LAMMPS timing of one run, from its log.
#[derive(Debug, Clone, Copy, Default)]
struct LammpsLog {
    loop_s: f64,
    pair_s: f64,
    neigh_s: f64,
    modify_s: f64,
    builds: u64,
}

/// One compared state.
struct Row {
    label: String,
    grains: usize,
    contacts: usize,
    dt: f64,
    steps: u64,
    force_err: f64,
    pos_err_diam: f64,
    pos_err_disp: f64,
    pos_tol: f64,
    max_disp_diam: f64,
    threads_identical: bool,
    g1: Vec<f64>,
    gt: Vec<f64>,
    lmp: Vec<f64>,
    lmp_pair_us: f64,
    g_rebuilds: u64,
    l_rebuilds: u64,
    /// Median ms per `NeighborList::build`: 1 thread warm, cold; T threads warm, cold; 1 thread
    /// warm in Morton order.
    g_build_ms: BuildTimes,
    /// LAMMPS `Neigh` per build (ms), one value per round.
    l_build_ms: Vec<f64>,
    l_history_ms: f64,
}

/// Median wall times (ms) of `NeighborList::build` on one state.
#[derive(Debug, Clone, Copy, Default)]
struct BuildTimes {
    warm1: f64,
    /// Mean of the same builds (LAMMPS's `Neigh` per build is a mean too).
    warm1_mean: f64,
    cold1: f64,
    warm_t: f64,
    cold_t: f64,
    sorted1: f64,
}

/// Run the task.
pub fn main(args: Args) -> Result<()> {
    let lmp = find_lmp();
    if lmp.is_none() && !args.build_only {
        bail!(
            "bench-peers needs LAMMPS: no lmp, lmp_serial or lmp_stable on PATH (Debian: apt-get install lammps)"
        );
    }
    if args.repeats == 0 || args.steps == 0 || args.threads == 0 {
        bail!("--repeats, --steps and --threads must be >= 1");
    }
    let load_before = granpack_core::cpu::load_average_text();
    let states = load_states(&args)?;
    if args.build_only {
        let mut md = String::new();
        build_table(&mut md, &states);
        print!("{md}");
        return Ok(());
    }
    let lmp = lmp.expect("checked above");
    let mut rows = Vec::new();
    let mut moving_rows = Vec::new();
    for s in &states {
        eprintln!("bench-peers: moving, sliding state {}", s.label);
        for r in moving::compare_moving(&lmp, &s.sim, &s.label, &args.work, args.steps)? {
            println!(
                "{} moving, lever arm {}: N={} dt={:.3e}s steps={}: sliding {:.1}% of contacts; positions diff {:.1e} a ({:.1e} of the largest displacement {:.1e} a); forces diff {:.1e} of <F_N>",
                r.label,
                r.lever_arm.name(),
                r.grains,
                r.dt,
                r.steps,
                100.0 * r.sliding_fraction,
                r.pos_err_diam,
                r.pos_err_disp,
                r.max_disp_diam,
                r.force_err
            );
            moving_rows.push(r);
        }
        if args.agreement_only {
            continue;
        }
        eprintln!("bench-peers: comparing {}", s.label);
        let r = compare(&lmp, &s.sim, &s.label, &args)?;
        println!(
            "{}: N={} contacts={} dt={:.3e}s steps={}: granpack {:.3} (median {:.3}) us/grain-step, LAMMPS {:.3} (median {:.3}), LAMMPS/granpack {:.2}; \
             granpack {}T {:.3} us ({:.2}x){}; rebuild granpack {:.3} ms warm, {:.3} ms cold ({}T {:.3} / {:.3} ms, Morton order {:.3} ms), LAMMPS {:.3} ms; rebuilds in the run granpack {} LAMMPS {}; \
             force diff {:.1e} of <F_N>; positions diff {:.1e} a ({:.1e} of the largest displacement {:.1e} a)",
            r.label,
            r.grains,
            r.contacts,
            r.dt,
            r.steps,
            min(&r.g1),
            median(&r.g1),
            min(&r.lmp),
            median(&r.lmp),
            min(&r.lmp) / min(&r.g1),
            args.threads,
            min(&r.gt),
            min(&r.g1) / min(&r.gt),
            if r.threads_identical {
                ", bit-identical"
            } else {
                ", NOT bit-identical"
            },
            r.g_build_ms.warm1,
            r.g_build_ms.cold1,
            args.threads,
            r.g_build_ms.warm_t,
            r.g_build_ms.cold_t,
            r.g_build_ms.sorted1,
            median(&r.l_build_ms),
            r.g_rebuilds,
            r.l_rebuilds,
            r.force_err,
            r.pos_err_diam,
            r.pos_err_disp,
            r.max_disp_diam
        );
        rows.push(r);
    }
    let load_after = granpack_core::cpu::load_average_text();

    let md = render(
        &args,
        &std::env::args()
            .skip(2)
            .map(|a| format!(" {a}"))
            .collect::<String>(),
        &granpack_core::cpu::machine(),
        &load_before,
        &load_after,
        &lmp,
        &lammps_version(&lmp),
        &states,
        &rows,
        &moving_rows,
    );
    finish(&args, &md, &rows, &moving_rows)
}

/// The report (PEERS.md) of the compared states.
#[allow(clippy::too_many_arguments)]
fn render(
    args: &Args,
    command_args: &str,
    machine: &str,
    load_before: &str,
    load_after: &str,
    lmp: &Path,
    lmp_version: &str,
    states: &[Source],
    rows: &[Row],
    moving_rows: &[moving::MovingRow],
) -> String {
    let t = args.threads;
    let mut md = String::from("# granpack against LAMMPS (`cargo xtask bench-peers`)\n\n");
    let _ = writeln!(
        md,
        "Command: `cargo xtask bench-peers{}` (release build). Machine: {}; load average (1, 5, 15 min) {} before, {} after \
         (a shared machine: compare the ratios, measured in the same run, more than the absolute times). \
         LAMMPS: `{}` ({}), one process, `OMP_NUM_THREADS=1`. See `xtask/src/peers.rs` for the setup and the lever-arm note.\n",
        command_args,
        machine,
        load_before,
        load_after,
        lmp.display(),
        lmp_version
    );
    md.push_str("## States (`granpack_protocol::jammed`)\n\n");
    build_table(&mut md, states);
    md.push_str("\nBuild times (wall, and CPU of the single build thread) are those measured when the state was built, also when it now comes from the cache; for tiled states they include the build of the copied state. Gas, frictionless and z* columns of a tiled state are those of the copied state. Residuals in reduced units (force / a²P, stress / P, kinetic / (P a³) per grain), frictional rattler rule.\n\n");
    moving_table(&mut md, moving_rows);
    if args.agreement_only {
        return md;
    }
    md.push_str("## Agreement (same exported start, damping off)\n\n");
    md.push_str("| state | N | contacts | Δt (s) | steps | max force diff / ⟨F_N⟩ | max position diff / a | / max displacement | tolerance (10/κ) | max displacement / a |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3e} | {} | {:.1e} | {:.1e} | {:.1e} | {:.1e} | {:.1e} |",
            r.label,
            r.grains,
            r.contacts,
            r.dt,
            r.steps,
            r.force_err,
            r.pos_err_diam,
            r.pos_err_disp,
            r.pos_tol,
            r.max_disp_diam
        );
    }
    let _ = writeln!(
        md,
        "\nTolerances: force difference ≤ {FORCE_TOL:e} of ⟨F_N⟩; position difference ≤ {POS_TOL_KAPPA}/κ of the largest displacement \
         (κ = (Ẽ/P)^(2/3); the lever-arm difference in the tangential velocity, O(h/R) ~ 1/κ, is part of it).\n"
    );
    let _ = writeln!(
        md,
        "## Speed (µs per grain-step; best of {} runs, median in brackets)\n",
        args.repeats
    );
    let _ = writeln!(
        md,
        "| state | granpack 1 thread | LAMMPS 1 thread | LAMMPS / granpack | LAMMPS `Pair` (fastest run) | granpack {t} threads | speed-up {t} / 1 | {t}-thread run bit-identical |"
    );
    md.push_str("|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {:.3} ({:.3}) | {:.3} ({:.3}) | {:.2} ({:.2}) | {:.3} | {:.3} ({:.3}) | {:.2} ({:.2}) | {} |",
            r.label,
            min(&r.g1),
            median(&r.g1),
            min(&r.lmp),
            median(&r.lmp),
            min(&r.lmp) / min(&r.g1),
            median(&r.lmp) / median(&r.g1),
            r.lmp_pair_us,
            min(&r.gt),
            median(&r.gt),
            min(&r.g1) / min(&r.gt),
            median(&r.g1) / median(&r.gt),
            if r.threads_identical { "yes" } else { "NO" }
        );
    }
    md.push_str("\n## Neighbour rebuild (ms per build)\n\n");
    let _ = writeln!(
        md,
        "| state | granpack 1 thread, warm | (mean) | cold | granpack {t} threads, warm | cold | speed-up {t} / 1 (warm) | granpack 1 thread, Morton order, warm | LAMMPS 1 thread (`Neigh`) | LAMMPS / granpack (1 thread: warm; warm mean; cold; Morton) | LAMMPS history transfer (`Modify` excess) | rebuilds in the timed run: granpack | LAMMPS |"
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let b = r.g_build_ms;
        let l = median(&r.l_build_ms);
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.2}; {:.2}; {:.2}; {:.2} | {:.3} | {} | {} |",
            r.label,
            b.warm1,
            b.warm1_mean,
            b.cold1,
            b.warm_t,
            b.cold_t,
            b.warm1 / b.warm_t,
            b.sorted1,
            l,
            l / b.warm1,
            l / b.warm1_mean,
            l / b.cold1,
            l / b.sorted1,
            r.l_history_ms,
            r.g_rebuilds,
            r.l_rebuilds
        );
    }
    let _ = writeln!(
        md,
        "\ngranpack: `NeighborList::build` timed directly on the imported state (its cell, positions and radii, skin = `skin_fraction` × mean diameter), \
         median of all builds of {} interleaved rounds (and, for 1 thread warm, their mean: LAMMPS's figure is a mean, which a loaded machine \
         inflates more than a median); warm: the same list rebuilt (buffers kept, as in a run), cold: a new list for every build \
         (allocation and first touch of every buffer included); {t} threads: the parallel build on a {t}-thread pool (bit-identical output); \
         Morton order: the same grains renumbered by `Simulation::sort_spatially` (LAMMPS sorts its atoms spatially too, `atom_modify sort`, at setup). \
         LAMMPS: `Neigh` time / `Neighbor list builds` of a {}-step run with `neigh_modify every 1 check no`, one run per round, median of the rounds \
         (binning and the half list with newton on, `pair granular` with history); the tangential histories are carried over by `fix neigh/history` \
         outside `Neigh`, estimated as the excess `Modify` time per build over the timed run (which has the same `fix nve/sphere` cost).",
        args.rebuild_rounds.max(1),
        args.rebuild_steps
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The end of a real LAMMPS 29 Sep 2021 log (`log.timed1` of N4000-P1e4).
    const LOG: &str = "\
Loop time of 0.395384 on 1 procs for 300 steps with 4000 atoms

99.9% CPU use with 1 MPI tasks x 1 OpenMP threads

MPI task timing breakdown:
Section |  min time  |  avg time  |  max time  |%varavg| %total
---------------------------------------------------------------
Pair    | 0.35488    | 0.35488    | 0.35488    |   0.0 | 89.76
Neigh   | 0          | 0          | 0          |   0.0 |  0.00
Comm    | 0.017263   | 0.017263   | 0.017263   |   0.0 |  4.37
Output  | 6.0496e-05 | 6.0496e-05 | 6.0496e-05 |   0.0 |  0.02
Modify  | 0.017423   | 0.017423   | 0.017423   |   0.0 |  4.41
Other   |            | 0.005756   |            |       |  1.46

Total # of neighbors = 16133
Ave neighs/atom = 4.0332500
Neighbor list builds = 7
Dangerous builds = 0
";

    #[test]
    fn lammps_log_timings_are_read() {
        let l = parse_log(LOG).unwrap();
        assert_eq!(l.loop_s, 0.395384);
        assert_eq!(l.pair_s, 0.35488);
        assert_eq!(l.neigh_s, 0.0);
        assert_eq!(l.modify_s, 0.017423);
        assert_eq!(l.builds, 7);
        assert!(parse_log("Loop time of 1 on 1 procs").is_none());
    }

    #[test]
    fn median_and_min() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(min(&[4.0, 1.0, 2.0]), 1.0);
    }
}

/// The report's text pinned on synthetic rows (`tests/golden/bench-peers*.md`, written by the
/// renderer before it moved to the library): the moved renderer must give the same bytes.
#[cfg(test)]
mod golden {
    use super::*;
    use granpack_core::Material;
    use granpack_md::{LeverArm, MdParams, Residuals, StressTarget};

    fn residuals(k: f64) -> Residuals {
        Residuals {
            force: 1.25e-5 * k,
            torque: 2e-6 * k,
            stress: 3.5e-6 * k,
            kinetic: 4.75e-9 * k,
            rotational_kinetic: 1e-10 * k,
        }
    }

    fn report(tiles: usize) -> JammedReport {
        JammedReport {
            key: "N4000-P1e4-s1".into(),
            gas_packing_fraction: 0.58312,
            gas_reduced_pressure: 31.5,
            gas_collisions_per_grain: 812.0,
            gas_seconds: 3.25,
            compress_steps: 120345,
            compress_seconds: 45.678,
            friction_steps: 5400,
            friction_seconds: 2.25,
            total_seconds: 51.05,
            cpu_seconds: 50.95,
            packing_fraction: 0.637812,
            pressure: 1.0002e4,
            contacts: 12000,
            coordination: 6.0123,
            backbone_coordination: 6.05789,
            rattler_fraction: 0.01875,
            residuals_frictionless: residuals(1.0),
            residuals: residuals(2.0),
            tiles,
            tile_steps: if tiles > 1 { 2500 } else { 0 },
            tile_seconds: if tiles > 1 { 12.5 } else { 0.0 },
        }
    }

    fn sources() -> Vec<Source> {
        let m = Material::default();
        let (cell, g) = granpack_core::scenes::overlapping_lattice(3, 1e-3, 1e-6, &m, 1, 0.0);
        let sim = Simulation::new(cell, g, MdParams::default(), StressTarget::fixed_cell(1e4))
            .expect("lattice");
        vec![
            Source {
                label: "N4000-P1e4".into(),
                sim: sim.clone(),
                report: Some(report(1)),
                outcome: "cached".into(),
            },
            Source {
                label: "N32000-P1e4".into(),
                sim: sim.clone(),
                report: Some(report(2)),
                outcome: "built now".into(),
            },
            Source {
                label: "N27-P1e4".into(),
                sim,
                report: None,
                outcome: "from state.ckpt".into(),
            },
        ]
    }

    fn rows() -> Vec<Row> {
        let row = |label: &str, k: f64, identical: bool| Row {
            label: label.into(),
            grains: 4000,
            contacts: 12034,
            dt: 1.2345e-7 * k,
            steps: 300,
            force_err: 3.2e-13 * k,
            pos_err_diam: 1.5e-9 * k,
            pos_err_disp: 2.5e-5 * k,
            pos_tol: 2.6e-4,
            max_disp_diam: 6.1e-5,
            threads_identical: identical,
            g1: vec![0.412 * k, 0.398 * k, 0.405 * k],
            gt: vec![0.231 * k, 0.225 * k, 0.240 * k],
            lmp: vec![0.331, 0.329, 0.345],
            lmp_pair_us: 0.2957,
            g_rebuilds: 7,
            l_rebuilds: 8,
            g_build_ms: BuildTimes {
                warm1: 1.234 * k,
                warm1_mean: 1.301 * k,
                cold1: 2.5,
                warm_t: 0.75,
                cold_t: 1.5,
                sorted1: 1.0,
            },
            l_build_ms: vec![2.2, 2.0, 2.4, 2.1],
            l_history_ms: 0.125,
        };
        vec![row("N4000-P1e4", 1.0, true), row("N4000-P1e6", 1.7, false)]
    }

    fn moving_rows() -> Vec<moving::MovingRow> {
        [LeverArm::Lammps, LeverArm::Consistent]
            .into_iter()
            .enumerate()
            .map(|(k, arm)| moving::MovingRow {
                label: "N4000-P1e4".into(),
                lever_arm: arm,
                grains: 4000,
                steps: 300,
                dt: 1.2345e-7,
                sliding_fraction: 0.4321,
                max_disp_diam: 1.2e-3,
                pos_err_diam: 1e-15 * (1.0 + 1e6 * k as f64),
                pos_err_disp: 8e-13 * (1.0 + 1e6 * k as f64),
                force_err: 5e-12,
            })
            .collect()
    }

    fn rendered(extra: &[&str]) -> String {
        let mut argv = vec!["bench-peers", "--threads", "2", "--repeats", "3"];
        argv.extend_from_slice(extra);
        let args = Args::try_parse_from(argv).expect("valid arguments");
        render(
            &args,
            " --grains 4000 --pressures 1e4,1e6",
            "test machine (2 cores)",
            "1.00 0.50 0.25",
            "1.10 0.60 0.30",
            Path::new("/usr/bin/lmp"),
            "LAMMPS (29 Sep 2021 - Update 2)",
            &sources(),
            &rows(),
            &moving_rows(),
        )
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
    fn report_text_is_the_pinned_one() {
        check("bench-peers.md", &rendered(&[]));
        check(
            "bench-peers-agreement-only.md",
            &rendered(&["--agreement-only"]),
        );
        let mut md = String::new();
        build_table(&mut md, &sources());
        check("bench-peers-build-only.md", &md);
    }
}
