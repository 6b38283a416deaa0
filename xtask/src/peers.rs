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

mod moving;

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

fn find_lmp() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["lmp", "lmp_serial", "lmp_stable", "lmp_mpi"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// `(id-ordered positions, forces)` of each frame of a `dump custom id x y z fx fy fz`.
fn read_frames(path: &Path) -> Result<Vec<(Vec<DVec3>, Vec<DVec3>)>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    let lines: Vec<&str> = text.lines().collect();
    let mut frames = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        if lines[k].starts_with("ITEM: NUMBER OF ATOMS") {
            let n: usize = lines[k + 1].trim().parse()?;
            let start = k + 7; // box (4 lines), ITEM: ATOMS
            let mut rows: Vec<(u64, DVec3, DVec3)> = lines[start..start + n]
                .iter()
                .map(|l| {
                    let v: Vec<f64> = l
                        .split_whitespace()
                        .map(|t| t.parse().unwrap_or(f64::NAN))
                        .collect();
                    (
                        v[0] as u64,
                        DVec3::new(v[1], v[2], v[3]),
                        DVec3::new(v[4], v[5], v[6]),
                    )
                })
                .collect();
            rows.sort_by_key(|r| r.0);
            frames.push((
                rows.iter().map(|r| r.1).collect(),
                rows.iter().map(|r| r.2).collect(),
            ));
            k = start + n;
        } else {
            k += 1;
        }
    }
    Ok(frames)
}

/// Loop time, the `Pair` and `Neigh` rows of the timing breakdown (avg column) and the number
/// of neighbour list builds of the last run in a LAMMPS log.
fn parse_log(log: &str) -> Option<LammpsLog> {
    let loop_s = log.lines().rev().find_map(|l| {
        l.strip_prefix("Loop time of ")?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    })?;
    let section = |name: &str| -> Option<f64> {
        log.lines().rev().find_map(|l| {
            let mut cols = l.split('|');
            (cols.next()?.trim() == name)
                .then(|| cols.nth(1)?.trim().parse().ok())
                .flatten()
        })
    };
    let builds = log.lines().rev().find_map(|l| {
        l.strip_prefix("Neighbor list builds =")?
            .trim()
            .parse()
            .ok()
    })?;
    Some(LammpsLog {
        loop_s,
        pair_s: section("Pair")?,
        neigh_s: section("Neigh")?,
        modify_s: section("Modify")?,
        builds,
    })
}

fn run_lammps(lmp: &Path, dir: &Path, input: &str, name: &str) -> Result<LammpsLog> {
    let inp = format!("in.{name}");
    let log = format!("log.{name}");
    std::fs::write(dir.join(&inp), input)?;
    let out = Command::new(lmp)
        .args(["-in", &inp, "-log", &log, "-screen", "none", "-nocite"])
        .env("OMP_NUM_THREADS", "1")
        .current_dir(dir)
        .output()?;
    if !out.status.success() {
        bail!(
            "LAMMPS failed ({}); see {}",
            out.status,
            dir.join(&log).display()
        );
    }
    let text = std::fs::read_to_string(dir.join(&log))?;
    parse_log(&text).with_context(|| format!("no timing in {}", dir.join(&log).display()))
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

fn min(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// `sim` set up to step like `granpack step --threads t`; run `steps` on a pool of `t` threads.
/// Returns (µs per grain-step, neighbour rebuilds during the run, final simulation).
fn granpack_run(start: &Simulation, steps: u64, t: usize) -> Result<(f64, u64, Simulation)> {
    let mut sim = start.clone();
    let mut p = *sim.params();
    p.parallel_threshold = if t > 1 { 0 } else { usize::MAX };
    sim.set_params(p)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
    let n = sim.grains().len();
    let r0 = sim.rebuild_count();
    let t0 = Instant::now();
    let stop = pool.install(|| sim.run_steps(steps));
    let wall = t0.elapsed().as_secs_f64();
    if let StopReason::Instability { detail } = stop {
        bail!("granpack unstable: {detail}");
    }
    Ok((
        1e6 * wall / (n as f64 * steps as f64),
        sim.rebuild_count() - r0,
        sim,
    ))
}

/// The neighbour-list inputs of a simulation, as its driver builds them: cell, positions,
/// radii and skin (`skin_fraction` × mean diameter).
fn build_inputs(sim: &Simulation) -> (granpack_core::Cell, Vec<DVec3>, Vec<f64>, f64) {
    let g = sim.grains();
    let skin = sim.params().skin_fraction * sim.mean_diameter();
    (*sim.cell(), g.positions.clone(), g.radii.clone(), skin)
}

/// Wall times (ms) of `reps` calls of `NeighborList::build` on `pool`: from warm buffers (one
/// list, warmed up by an untimed build) or cold (a new list for every build), appended to `out`.
fn time_builds(
    pool: &rayon::ThreadPool,
    inputs: &(granpack_core::Cell, Vec<DVec3>, Vec<f64>, f64),
    cold: bool,
    reps: usize,
    out: &mut Vec<f64>,
) {
    let (cell, positions, radii, skin) = inputs;
    let mut list = NeighborList::new(*skin);
    pool.install(|| {
        list.build(cell, positions, radii);
        for _ in 0..reps {
            let t0 = Instant::now();
            if cold {
                let mut fresh = NeighborList::new(*skin);
                fresh.build(cell, positions, radii);
                std::hint::black_box(fresh.pairs().len());
            } else {
                list.build(cell, positions, radii);
                std::hint::black_box(list.pairs().len());
            }
            out.push(1e3 * t0.elapsed().as_secs_f64());
        }
    });
}

/// The LAMMPS input up to the run: `state.data`, `pair granular` with the material `m`, the
/// neighbour skin (m) and the time step (s).
fn lammps_setup(m: &granpack_core::Material, skin: f64, dt: f64) -> String {
    format!(
        "units si\natom_style sphere\nboundary p p p\natom_modify map array\ncomm_modify vel yes\n\
         read_data state.data\npair_style granular\n\
         pair_coeff * * hertz/material {e:e} 0.0 {nu} tangential mindlin_rescale/force NULL 0.0 {mu} damping viscoelastic\n\
         neighbor {skin:e} bin\ntimestep {dt:e}\nfix 1 all nve/sphere\n",
        e = m.young_modulus,
        nu = m.poisson_ratio,
        mu = m.friction,
    )
}

fn compare(lmp: &Path, sim0: &Simulation, label: &str, args: &Args) -> Result<Row> {
    let dir = args.work.join(label);
    std::fs::create_dir_all(&dir)?;
    let data = dir.join("state.data");
    granpack_io::export(sim0, Format::LammpsData, &data)?;
    // granpack from the exported file: fresh contacts, no damping, fixed cell, fixed Δt.
    let particles = granpack_io::import(&data, Format::LammpsData)?;
    let mut params = *sim0.params();
    params.material.damping_ratio = 0.0;
    params.parallel_threshold = usize::MAX;
    let mut sim = particles.to_simulation(params, sim0.target().pressure_scale, &data)?;
    let dt = sim.dt();
    let mut p = *sim.params();
    p.fixed_time_step = Some(dt);
    sim.set_params(p)?;
    let n = sim.grains().len();
    let f_start: Vec<DVec3> = sim.forces().to_vec();
    let mean_fn = sim.contacts().iter().map(|c| c.normal_force).sum::<f64>()
        / sim.contact_count().max(1) as f64;
    let start_pos = sim.grains().positions.clone();

    let m = params.material;
    let skin = params.skin_fraction * sim.mean_diameter();
    let setup = lammps_setup(&m, skin, dt);
    let steps = args.steps;
    let traj = format!(
        "{setup}neigh_modify delay 0 every 1 check yes\n\
         dump 1 all custom {steps} out.dump id x y z fx fy fz\ndump_modify 1 format float %.17g sort id\n\
         thermo {steps}\nrun {steps}\n"
    );
    let timed =
        format!("{setup}neigh_modify delay 0 every 1 check yes\nthermo {steps}\nrun {steps}\n");
    let rebuild = format!(
        "{setup}neigh_modify delay 0 every 1 check no\nthermo {s}\nrun {s}\n",
        s = args.rebuild_steps
    );

    // Trajectory runs (also the first timed repeat of each code).
    let (g1_us, g_rebuilds, end1) = granpack_run(&sim, steps, 1)?;
    let (gt_us, _, endt) = granpack_run(&sim, steps, args.threads)?;
    let first = run_lammps(lmp, &dir, &traj, "trajectory")?;
    let mut g1 = vec![g1_us];
    let mut gt = vec![gt_us];
    let per = |s: f64| 1e6 * s / (n as f64 * steps as f64);
    let mut lmp_us = vec![per(first.loop_s)];
    let mut fastest = first;
    for r in 1..args.repeats {
        g1.push(granpack_run(&sim, steps, 1)?.0);
        gt.push(granpack_run(&sim, steps, args.threads)?.0);
        let l = run_lammps(lmp, &dir, &timed, &format!("timed{r}"))?;
        lmp_us.push(per(l.loop_s));
        if l.loop_s < fastest.loop_s {
            fastest = l;
        }
    }
    let threads_identical = end1.grains().positions == endt.grains().positions
        && end1.grains().velocities == endt.grains().velocities;
    // Rebuild cost: rounds of granpack builds (1 and T threads, warm and cold, and warm in
    // Morton order), each followed by one LAMMPS rebuild run.
    let inputs = build_inputs(&sim);
    let sorted_inputs = {
        let mut s = sim.clone();
        s.sort_spatially();
        build_inputs(&s)
    };
    let pool1 = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let pool_t = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    let reps = if n > 10_000 { 20 } else { 100 };
    let mut times: [Vec<f64>; 5] = Default::default();
    let mut l_build_ms = Vec::new();
    let mut lr = LammpsLog::default();
    for round in 0..args.rebuild_rounds.max(1) {
        time_builds(&pool1, &inputs, false, reps, &mut times[0]);
        time_builds(&pool1, &inputs, true, reps, &mut times[1]);
        time_builds(&pool_t, &inputs, false, reps, &mut times[2]);
        time_builds(&pool_t, &inputs, true, reps, &mut times[3]);
        time_builds(&pool1, &sorted_inputs, false, reps, &mut times[4]);
        let l = run_lammps(lmp, &dir, &rebuild, &format!("rebuild{round}"))?;
        l_build_ms.push(1e3 * l.neigh_s / l.builds.max(1) as f64);
        if round == 0 || l.loop_s < lr.loop_s {
            lr = l;
        }
    }
    let g_build_ms = BuildTimes {
        warm1: median(&times[0]),
        warm1_mean: times[0].iter().sum::<f64>() / times[0].len().max(1) as f64,
        cold1: median(&times[1]),
        warm_t: median(&times[2]),
        cold_t: median(&times[3]),
        sorted1: median(&times[4]),
    };

    let frames = read_frames(&dir.join("out.dump"))?;
    if frames.len() < 2 {
        bail!(
            "{label}: LAMMPS dump has {} frames, expected 2",
            frames.len()
        );
    }
    let force_err = frames[0]
        .1
        .iter()
        .zip(&f_start)
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max)
        / mean_fn;
    let cell = end1.cell();
    let end = &end1.grains().positions;
    let pos_err = frames[1]
        .0
        .iter()
        .zip(end)
        .map(|(a, b)| cell.branch(*a - *b).length())
        .fold(0.0, f64::max);
    let disp = start_pos
        .iter()
        .zip(end)
        .map(|(a, b)| cell.branch(*a - *b).length())
        .fold(0.0, f64::max);
    let a = sim.mean_diameter();
    Ok(Row {
        label: label.to_string(),
        grains: n,
        contacts: sim.contact_count(),
        dt,
        steps,
        force_err,
        pos_err_diam: pos_err / a,
        pos_err_disp: pos_err / disp,
        pos_tol: POS_TOL_KAPPA
            / granpack_core::stiffness_number(m.plane_modulus(), sim0.target().pressure_scale),
        max_disp_diam: disp / a,
        threads_identical,
        g1,
        gt,
        lmp: lmp_us,
        lmp_pair_us: per(fastest.pair_s),
        g_rebuilds,
        l_rebuilds: first.builds,
        g_build_ms,
        l_build_ms,
        // `fix neigh/history` moves the tangential histories at each rebuild under `Modify`
        // (with the nve/sphere integration, which costs the same in both runs).
        l_history_ms: 1e3
            * (lr.modify_s / args.rebuild_steps as f64 - fastest.modify_s / steps as f64)
            * args.rebuild_steps as f64
            / lr.builds.max(1) as f64,
    })
}

fn load_states(args: &Args) -> Result<Vec<Source>> {
    let mut states = Vec::new();
    if !args.from.is_empty() {
        for f in &args.from {
            let ck = read_checkpoint(f)?;
            let sim = Simulation::from_state(ck.state)?;
            let label = format!(
                "N{}-P{:.0e}",
                sim.grains().len(),
                sim.target().pressure_scale
            );
            states.push(Source {
                label,
                sim,
                report: JammedReport::from_meta(&ck.meta),
                outcome: format!("from {}", f.display()),
            });
        }
        return Ok(states);
    }
    for &n in &args.grains {
        for &p in &args.pressures {
            let tiles = (2..=8)
                .find(|k| args.tile_base > 0 && k * k * k * args.tile_base == n)
                .unwrap_or(1);
            let params = JammedParams {
                tiles,
                ..JammedParams::new(n, p, args.seed)
            };
            eprintln!(
                "bench-peers: jammed state N={n} P={p:e} Pa ({})",
                params.cache_key()
            );
            let t0 = Instant::now();
            let mut last = Instant::now();
            let dir = args.states.clone();
            let (sim, report, outcome) = jammed_cached(
                &params,
                &args.states,
                &|path| read_checkpoint(path).ok().map(|c| (c.state, c.meta)),
                &|path, j| {
                    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
                    write_checkpoint(
                        path,
                        &Checkpoint {
                            state: j.sim.state().clone(),
                            rng: j.rng.clone(),
                            meta: j.report.to_meta(),
                        },
                    )
                    .map_err(|e| e.to_string())
                },
                &mut |g| {
                    if last.elapsed().as_secs_f64() > 10.0 {
                        last = Instant::now();
                        eprintln!(
                            "  {} step {} P/P0={:.4} Φ={:.4} F={:.1e} S={:.1e} K={:.1e} ({:.0} s)",
                            g.stage,
                            g.steps,
                            g.pressure / g.target,
                            g.packing_fraction,
                            g.residuals.force,
                            g.residuals.stress,
                            g.residuals.kinetic,
                            t0.elapsed().as_secs_f64()
                        );
                    }
                },
            )?;
            let outcome = match outcome {
                CacheOutcome::Hit => "cached".to_string(),
                CacheOutcome::Built => "built now".to_string(),
                CacheOutcome::BuiltNotStored => "built now (cache write failed)".to_string(),
            };
            eprintln!(
                "bench-peers: N={n} P={p:e}: {outcome}{}; built in {:.1} s wall, {:.1} s CPU (gas {:.1} s, frictionless {} steps {:.1} s, with friction {} steps {:.1} s): Φ={:.4} z={:.3} z*={:.3} f0={:.3} F={:.1e} S={:.1e} K={:.1e}",
                if report.tiles > 1 {
                    format!(
                        " ({0}x{0}x{0} copies of N={1}, re-equilibrated in {2} steps, {3:.1} s)",
                        report.tiles,
                        n / report.tiles.pow(3),
                        report.tile_steps,
                        report.tile_seconds
                    )
                } else {
                    String::new()
                },
                report.total_seconds,
                report.cpu_seconds,
                report.gas_seconds,
                report.compress_steps,
                report.compress_seconds,
                report.friction_steps,
                report.friction_seconds,
                report.packing_fraction,
                report.coordination,
                report.backbone_coordination,
                report.rattler_fraction,
                report.residuals.force,
                report.residuals.stress,
                report.residuals.kinetic
            );
            states.push(Source {
                label: format!("N{n}-P{p:.0e}"),
                sim,
                report: Some(report),
                outcome,
            });
        }
    }
    Ok(states)
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("model name")?.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(0);
    format!("{cpu}, {cores} cores")
}

fn lammps_version(lmp: &Path) -> String {
    Command::new(lmp)
        .arg("-h")
        .output()
        .ok()
        .and_then(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .find(|l| l.contains("Large-scale Atomic"))
                .map(|l| l.trim().to_string())
        })
        .unwrap_or_else(|| "unknown version".into())
}

fn build_table(md: &mut String, states: &[Source]) {
    md.push_str("| state | source | tiles (re-equilibration steps) | build wall (s) | build CPU (s) | ED gas (s) | gas Φ | frictionless steps (s) | friction steps (s) | Φ | z | z* (μ=0 rule) | f0 | residual F | S | K |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for s in states {
        match &s.report {
            Some(r) => {
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.3} | {} ({:.1}) | {} ({:.1}) | {:.4} | {:.3} | {:.3} | {:.3} | {:.1e} | {:.1e} | {:.1e} |",
                    s.label,
                    s.outcome,
                    if r.tiles > 1 {
                        format!("{0}×{0}×{0} ({1})", r.tiles, r.tile_steps)
                    } else {
                        "1".to_string()
                    },
                    r.total_seconds,
                    r.cpu_seconds,
                    r.gas_seconds,
                    r.gas_packing_fraction,
                    r.compress_steps,
                    r.compress_seconds,
                    r.friction_steps,
                    r.friction_seconds,
                    r.packing_fraction,
                    r.coordination,
                    r.backbone_coordination,
                    r.rattler_fraction,
                    r.residuals.force,
                    r.residuals.stress,
                    r.residuals.kinetic
                );
            }
            None => {
                let _ = writeln!(
                    md,
                    "| {} | {} | — | — | — | — | — | — | — | {:.4} | {:.3} | — | — | — | — | — |",
                    s.label,
                    s.outcome,
                    s.sim.packing_fraction(),
                    2.0 * s.sim.contact_count() as f64 / s.sim.grains().len() as f64
                );
            }
        }
    }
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
    let load_before = load_average();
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
    let load_after = load_average();

    let t = args.threads;
    let mut md = String::from("# granpack against LAMMPS (`cargo xtask bench-peers`)\n\n");
    let _ = writeln!(
        md,
        "Command: `cargo xtask bench-peers{}` (release build). Machine: {}; load average (1, 5, 15 min) {} before, {} after \
         (a shared machine: compare the ratios, measured in the same run, more than the absolute times). \
         LAMMPS: `{}` ({}), one process, `OMP_NUM_THREADS=1`. See `xtask/src/peers.rs` for the setup and the lever-arm note.\n",
        std::env::args()
            .skip(2)
            .map(|a| format!(" {a}"))
            .collect::<String>(),
        machine(),
        load_before,
        load_after,
        lmp.display(),
        lammps_version(&lmp)
    );
    md.push_str("## States (`granpack_protocol::jammed`)\n\n");
    build_table(&mut md, &states);
    md.push_str("\nBuild times (wall, and CPU of the single build thread) are those measured when the state was built, also when it now comes from the cache; for tiled states they include the build of the copied state. Gas, frictionless and z* columns of a tiled state are those of the copied state. Residuals in reduced units (force / a²P, stress / P, kinetic / (P a³) per grain), frictional rattler rule.\n\n");
    moving_table(&mut md, &moving_rows);
    if args.agreement_only {
        return finish(&args, &md, &rows, &moving_rows);
    }
    md.push_str("## Agreement (same exported start, damping off)\n\n");
    md.push_str("| state | N | contacts | Δt (s) | steps | max force diff / ⟨F_N⟩ | max position diff / a | / max displacement | tolerance (10/κ) | max displacement / a |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &rows {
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
    for r in &rows {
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
    for r in &rows {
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
    finish(&args, &md, &rows, &moving_rows)
}

/// The moving-state table (see [`moving`]).
fn moving_table(md: &mut String, rows: &[moving::MovingRow]) {
    md.push_str("## Agreement on a moving, sliding state (same exported start, damping off)\n\n");
    md.push_str("The state above with random velocities and spins (each grain moves by about three mean overlaps over the run), exported with them and stepped by both codes; granpack with `--lever-arm lammps` (the radii in the contact-point velocity, as `pair granular`) and with its default `consistent` (`R − h/2`). See `xtask/src/peers/moving.rs`.\n\n");
    md.push_str("| state | granpack lever arm | N | Δt (s) | steps | sliding contacts at the end | max position diff / a | / max displacement | max force diff at the end / ⟨F_N⟩ | max displacement / a |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3e} | {} | {:.1} % | {:.1e} | {:.1e} | {:.1e} | {:.1e} |",
            r.label,
            r.lever_arm.name(),
            r.grains,
            r.dt,
            r.steps,
            100.0 * r.sliding_fraction,
            r.pos_err_diam,
            r.pos_err_disp,
            r.force_err,
            r.max_disp_diam
        );
    }
    md.push('\n');
}

/// Write the report and check the tolerances.
fn finish(args: &Args, md: &str, rows: &[Row], moving_rows: &[moving::MovingRow]) -> Result<()> {
    let t = args.threads;
    if let Some(dir) = args.out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    granpack_io::write_atomic(&args.out, md.as_bytes())?;
    println!("wrote {}", args.out.display());
    for r in moving_rows {
        if r.lever_arm == granpack_md::LeverArm::Lammps
            && (r.pos_err_disp.is_nan() || r.pos_err_disp > MOVING_POS_TOL)
        {
            bail!(
                "{} moving: with the LAMMPS lever arms, positions differ by {:.1e} of the largest displacement (tolerance {MOVING_POS_TOL:e})",
                r.label,
                r.pos_err_disp
            );
        }
    }
    for r in rows {
        if r.force_err.is_nan() || r.force_err > FORCE_TOL {
            bail!(
                "{}: forces differ by {:.1e} of <F_N> (tolerance {FORCE_TOL:e})",
                r.label,
                r.force_err
            );
        }
        if r.pos_err_disp.is_nan() || r.pos_err_disp > r.pos_tol {
            bail!(
                "{}: positions differ by {:.1e} of the largest displacement (tolerance {:.1e})",
                r.label,
                r.pos_err_disp,
                r.pos_tol
            );
        }
        if !r.threads_identical {
            bail!(
                "{}: the {t}-thread run is not bit-identical to the 1-thread run",
                r.label
            );
        }
    }
    Ok(())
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
