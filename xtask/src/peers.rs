//! `cargo xtask bench-peers`: granpack against LAMMPS on the same jammed periodic state.
//!
//! For each (N, P): assemble a state with protocol A (or take `--from STATE.ckpt`), export it as
//! a LAMMPS data file, rebuild it in granpack from that same file (fresh contacts, as LAMMPS
//! starts), then
//! 1. **forces**: granpack's initial per-grain forces against LAMMPS's `run` setup forces, damping
//!    off and no tangential history, so both are pure Hertz sums (target: 1e-9 relative to the
//!    mean contact force);
//! 2. **trajectory**: `--steps` steps from the same start in both codes, damping off, same Δt,
//!    friction 0.3, `mindlin_rescale/force`; the largest position difference is reported
//!    relative to the mean diameter and to the largest displacement during the run;
//! 3. **speed**: the wall time of those steps on one thread, in µs per grain-step, for both.
//!
//! LAMMPS setup: `units si`, `atom_style sphere`, `pair_style granular`,
//! `pair_coeff * * hertz/material E 0 ν tangential mindlin_rescale/force NULL 0 μ damping
//! viscoelastic` (normal damping coefficient 0, no tangential damping), `fix nve/sphere`,
//! `OMP_NUM_THREADS=1`, Verlet skin equal to granpack's.
//!
//! **Lever arm.** granpack's contact point is at `R − h/2` from each centre for both the torque
//! and the contact-point velocity. LAMMPS 2022's `pair granular` uses `R − h/2` for the torque but
//! the full radii `R_i, R_j` in the relative tangential velocity. The difference is
//! `O(h/R) ≈ 1/κ` in the tangential increments; its effect on the trajectory is part of the
//! reported position difference (not corrected for).

use anyhow::{Context, Result, bail};
use clap::Parser;
use glam::DVec3;
use granpack_io::Format;
use granpack_md::{DT_INTERVAL, Simulation};
use granpack_protocol::{AssemblyParams, Protocol};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(
    name = "bench-peers",
    about = "granpack against LAMMPS on the same state"
)]
struct Args {
    /// Grain counts to assemble.
    #[arg(long, value_delimiter = ',', default_value = "4000,32000")]
    grains: Vec<usize>,
    /// Pressures (Pa).
    #[arg(long, value_delimiter = ',', default_value = "1e4,1e6")]
    pressures: Vec<f64>,
    /// Use these checkpoints instead of assembling (overrides --grains/--pressures).
    #[arg(long, value_delimiter = ',')]
    from: Vec<PathBuf>,
    /// MD steps in each code.
    #[arg(long, default_value_t = 300)]
    steps: u64,
    /// Time-step factor: Δt = factor · √(m_min / K_ref), K_ref granpack's reference stiffness.
    #[arg(long, default_value_t = 0.1)]
    dt_factor: f64,
    /// Working directory for the exported states and LAMMPS runs.
    #[arg(long, default_value = "target/bench-peers")]
    work: PathBuf,
    /// Markdown report.
    #[arg(long, default_value = "docs/bench-peers.md")]
    out: PathBuf,
}

/// Largest per-grain force difference, relative to the mean normal force.
const FORCE_TOL: f64 = 1e-9;
/// Largest position difference after the run, relative to the largest displacement.
const POS_TOL: f64 = 1e-3;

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
    granpack_us: f64,
    lammps_us: f64,
}

fn find_lmp() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["lmp", "lmp_serial", "lmp_stable", "lmp_mpi"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// Hold granpack's Δt at exactly `dt` (same rule as `granpack step --dt`).
fn fix_time_step(sim: &mut Simulation, dt: f64) -> Result<()> {
    let mut p = *sim.params();
    p.stiff_force_factor = 1e6;
    p.time_step_factor = 1.0;
    sim.set_params(p)?;
    let base = sim.dt();
    let mut c = dt / base;
    for _ in 0..64 {
        p.time_step_factor = c;
        sim.set_params(p)?;
        let got = sim.dt();
        if got == dt {
            return Ok(());
        }
        c = f64::from_bits(if got < dt {
            c.to_bits() + 1
        } else {
            c.to_bits() - 1
        });
    }
    bail!("cannot hold Δt at {dt:e}")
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

fn loop_time(log: &str) -> Option<f64> {
    log.lines().rev().find_map(|l| {
        l.strip_prefix("Loop time of ")?
            .split_whitespace()
            .next()?
            .parse()
            .ok()
    })
}

fn compare(lmp: &Path, sim0: &Simulation, label: &str, args: &Args) -> Result<Row> {
    let dir = args.work.join(label);
    std::fs::create_dir_all(&dir)?;
    let data = dir.join("state.data");
    granpack_io::export(sim0, Format::LammpsData, &data)?;
    // granpack from the exported file: fresh contacts, no damping, fixed Δt, serial.
    let particles = granpack_io::import(&data, Format::LammpsData)?;
    let mut params = *sim0.params();
    params.material.damping_ratio = 0.0;
    params.parallel_threshold = usize::MAX;
    let mut sim = particles.to_simulation(params, sim0.target().pressure_scale, &data)?;
    let dt = {
        let mut p = *sim.params();
        p.stiff_force_factor = 1e6;
        p.time_step_factor = args.dt_factor;
        let mut probe = sim.clone();
        probe.set_params(p)?;
        probe.dt()
    };
    fix_time_step(&mut sim, dt)?;
    let n = sim.grains().len();
    let f_start: Vec<DVec3> = sim.forces().to_vec();
    let mean_fn = sim.contacts().iter().map(|c| c.normal_force).sum::<f64>()
        / sim.contact_count().max(1) as f64;
    let start_pos = sim.grains().positions.clone();
    let t0 = Instant::now();
    let mut done = 0;
    while done < args.steps {
        let k = (DT_INTERVAL - sim.steps() % DT_INTERVAL).min(args.steps - done);
        sim.run_steps(k);
        done += k;
        if done < args.steps && sim.dt() != dt {
            bail!("{label}: granpack's Δt changed during the run");
        }
    }
    let granpack_us = 1e6 * t0.elapsed().as_secs_f64() / (n as f64 * args.steps as f64);

    let m = params.material;
    let skin = params.skin_fraction * sim.mean_diameter();
    let script = format!(
        "units si\natom_style sphere\nboundary p p p\natom_modify map array\ncomm_modify vel yes\n\
         read_data state.data\npair_style granular\n\
         pair_coeff * * hertz/material {e:e} 0.0 {nu} tangential mindlin_rescale/force NULL 0.0 {mu} damping viscoelastic\n\
         neighbor {skin:e} bin\nneigh_modify delay 0 every 1 check yes\ntimestep {dt:e}\nfix 1 all nve/sphere\n\
         dump 1 all custom {steps} out.dump id x y z fx fy fz\ndump_modify 1 format float %.17g sort id\n\
         thermo {steps}\nrun {steps}\n",
        e = m.young_modulus,
        nu = m.poisson_ratio,
        mu = m.friction,
        steps = args.steps
    );
    std::fs::write(dir.join("in.bench"), script)?;
    let out = Command::new(lmp)
        .args(["-in", "in.bench", "-log", "log.lammps", "-screen", "none"])
        .env("OMP_NUM_THREADS", "1")
        .current_dir(&dir)
        .output()?;
    if !out.status.success() {
        bail!(
            "{label}: LAMMPS failed ({}); see {}",
            out.status,
            dir.join("log.lammps").display()
        );
    }
    let log = std::fs::read_to_string(dir.join("log.lammps"))?;
    let lammps_loop = loop_time(&log).context("no `Loop time` in the LAMMPS log")?;
    let lammps_us = 1e6 * lammps_loop / (n as f64 * args.steps as f64);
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
    let cell = sim.cell();
    let end = &sim.grains().positions;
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
    Ok(Row {
        label: label.to_string(),
        grains: n,
        contacts: sim0.contact_count(),
        dt,
        steps: args.steps,
        force_err,
        pos_err_diam: pos_err / sim.mean_diameter(),
        pos_err_disp: pos_err / disp,
        granpack_us,
        lammps_us,
    })
}

/// Run the task.
pub fn main(args: &[String]) -> Result<()> {
    let args = Args::try_parse_from(args).unwrap_or_else(|e| e.exit());
    let Some(lmp) = find_lmp() else {
        bail!(
            "bench-peers needs LAMMPS: no lmp, lmp_serial or lmp_stable on PATH (Debian: apt-get install lammps)"
        );
    };
    let mut states: Vec<(String, Simulation)> = Vec::new();
    if args.from.is_empty() {
        for &n in &args.grains {
            for &p in &args.pressures {
                eprintln!("bench-peers: assembling N={n} at P={p:e} Pa (protocol A)");
                let params = AssemblyParams {
                    grains: n,
                    pressure: p,
                    ..AssemblyParams::default()
                };
                let out = granpack_protocol::assemble(Protocol::A, &params, &mut |_| {})?;
                states.push((format!("N{n}-P{p:e}"), out.sim));
            }
        }
    } else {
        for f in &args.from {
            let ck = granpack_io::read_checkpoint(f)?;
            let sim = Simulation::from_state(ck.state)?;
            let label = format!("N{}-P{:.0e}", sim.grains().len(), sim.pressure());
            states.push((label, sim));
        }
    }
    let mut rows = Vec::new();
    for (label, sim) in &states {
        let r = compare(&lmp, sim, label, &args)?;
        println!(
            "{}: N={} dt={:.3e}s steps={}: granpack {:.3} us/grain-step, LAMMPS {:.3} us/grain-step, ratio LAMMPS/granpack {:.2}; \
             force diff {:.1e} of <F_N>; positions diff {:.1e} a ({:.1e} of the largest displacement)",
            r.label,
            r.grains,
            r.dt,
            r.steps,
            r.granpack_us,
            r.lammps_us,
            r.lammps_us / r.granpack_us,
            r.force_err,
            r.pos_err_diam,
            r.pos_err_disp
        );
        rows.push(r);
    }
    let mut md = String::from("# granpack against LAMMPS (`cargo xtask bench-peers`)\n\n");
    let _ = writeln!(
        md,
        "LAMMPS: `{}`, one thread. See `xtask/src/peers.rs` for the setup and the lever-arm note.\n",
        lmp.display()
    );
    md.push_str("| state | N | contacts | Δt (s) | steps | granpack µs/grain-step | LAMMPS µs/grain-step | LAMMPS/granpack | max force diff / ⟨F_N⟩ | max position diff / a | / max displacement |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in &rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3e} | {} | {:.3} | {:.3} | {:.2} | {:.1e} | {:.1e} | {:.1e} |",
            r.label,
            r.grains,
            r.contacts,
            r.dt,
            r.steps,
            r.granpack_us,
            r.lammps_us,
            r.lammps_us / r.granpack_us,
            r.force_err,
            r.pos_err_diam,
            r.pos_err_disp
        );
    }
    if let Some(dir) = args.out.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let _ = writeln!(
        md,
        "\nChecks: force difference ≤ {FORCE_TOL:e} of ⟨F_N⟩; position difference ≤ {POS_TOL:e} of the largest displacement \
         (the lever-arm difference in the tangential velocity, O(h/R), dominates it)."
    );
    granpack_io::write_atomic(&args.out, md.as_bytes())?;
    println!("wrote {}", args.out.display());
    for r in &rows {
        if r.force_err.is_nan() || r.force_err > FORCE_TOL {
            bail!(
                "{}: forces differ by {:.1e} of <F_N> (tolerance {FORCE_TOL:e})",
                r.label,
                r.force_err
            );
        }
        if r.pos_err_disp.is_nan() || r.pos_err_disp > POS_TOL {
            bail!(
                "{}: positions differ by {:.1e} of the largest displacement (tolerance {POS_TOL:e})",
                r.label,
                r.pos_err_disp
            );
        }
    }
    Ok(())
}
