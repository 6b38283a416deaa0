//! The granpack side of the comparison: the states (cached jammed or `--from`), the timed runs,
//! the neighbour-rebuild timings and the per-state comparison against LAMMPS.

use super::error::{PeersError, io};
use super::lammps::{
    LammpsLog, lammps_setup, mpirun_available, read_frames, run_lammps, run_lammps_ranks,
};
use super::{PeersPlan, State};
use glam::DVec3;
use granpack_io::{Checkpoint, Format, read_checkpoint, write_checkpoint};
use granpack_md::{Simulation, StopReason};
use granpack_neighbors::NeighborList;
use granpack_protocol::jammed::{CacheOutcome, JammedParams, JammedReport, jammed_cached};
use granpack_report::peers::{BuildTimes, POS_TOL_KAPPA, PeersRow, median};
use std::path::Path;
use std::time::Instant;

/// `sim` set up to step like `granpack step --threads t`; run `steps` on a pool of `t` threads.
/// Returns (µs per grain-step, neighbour rebuilds during the run, final simulation).
pub fn granpack_run(
    start: &Simulation,
    steps: u64,
    t: usize,
) -> Result<(f64, u64, Simulation), PeersError> {
    let mut sim = start.clone();
    sim.set_params(sim.params().with_threads(t))?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
    let n = sim.grains().len();
    let r0 = sim.rebuild_count();
    let t0 = Instant::now();
    let stop = pool.install(|| sim.run_steps(steps));
    let wall = t0.elapsed().as_secs_f64();
    if let StopReason::Instability { detail } = stop {
        return Err(PeersError::Unstable {
            label: format!("N = {n}"),
            detail,
        });
    }
    Ok((
        1e6 * wall / (n as f64 * steps as f64),
        sim.rebuild_count() - r0,
        sim,
    ))
}

/// The neighbour-list inputs of a simulation, as its driver builds them: cell, positions,
/// radii and skin (`skin_fraction` × mean diameter).
pub fn build_inputs(sim: &Simulation) -> (granpack_core::Cell, Vec<DVec3>, Vec<f64>, f64) {
    let g = sim.grains();
    let skin = sim.params().skin_fraction * sim.mean_diameter();
    (*sim.cell(), g.positions.clone(), g.radii.clone(), skin)
}

/// Wall times (ms) of `reps` calls of `NeighborList::build` on `pool`: from warm buffers (one
/// list, warmed up by an untimed build) or cold (a new list for every build), appended to `out`.
pub fn time_builds(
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

/// Compare granpack with LAMMPS on `sim0` at rest: forces, trajectory, speed and neighbour
/// rebuild (see the module doc), in `plan.work/label`.
pub fn compare(
    lmp: &Path,
    sim0: &Simulation,
    label: &str,
    args: &PeersPlan,
) -> Result<PeersRow, PeersError> {
    let dir = args.work.join(label);
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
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
    // LAMMPS on as many MPI ranks as granpack has threads, in the same rounds.
    let ranks = (args.threads > 1 && mpirun_available()).then_some(args.threads);
    let mut lmp_t = Vec::new();
    for r in 0..args.repeats {
        if r > 0 {
            g1.push(granpack_run(&sim, steps, 1)?.0);
            gt.push(granpack_run(&sim, steps, args.threads)?.0);
            let l = run_lammps(lmp, &dir, &timed, &format!("timed{r}"))?;
            lmp_us.push(per(l.loop_s));
            if l.loop_s < fastest.loop_s {
                fastest = l;
            }
        }
        if let Some(t) = ranks {
            let l = run_lammps_ranks(lmp, &dir, &timed, &format!("timed{r}-ranks{t}"), t)?;
            lmp_t.push(per(l.loop_s));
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

    let frames = read_frames(&dir.join("out.dump"), &particles.ids)?;
    if frames.len() < 2 {
        return Err(PeersError::Lammps(format!(
            "{label}: dump has {} frames, expected 2",
            frames.len()
        )));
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
    Ok(PeersRow {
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
        lmp_t,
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

/// The jammed state of `params` from the cache directory `dir`, built (and stored there) when
/// missing, with a progress line every 10 s; shared by bench-peers and scale.
pub fn cached_jammed(
    params: &JammedParams,
    dir: &Path,
) -> Result<(Simulation, JammedReport, CacheOutcome), PeersError> {
    let t0 = Instant::now();
    let mut last = Instant::now();
    Ok(jammed_cached(
        params,
        dir,
        &|path| read_checkpoint(path).ok().map(|c| (c.state, c.meta)),
        &|path, j| {
            std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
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
    )?)
}

/// The states of `plan`: its `from` checkpoints, or the cached (or newly built) jammed states
/// of each (N, P), with a line on stderr for each.
pub fn load_states(args: &PeersPlan) -> Result<Vec<State>, PeersError> {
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
            states.push(State {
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
            let (sim, report, outcome) = cached_jammed(&params, &args.states)?;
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
            states.push(State {
                label: format!("N{n}-P{p:.0e}"),
                sim,
                report: Some(report),
                outcome,
            });
        }
    }
    Ok(states)
}
