//! `cargo xtask stability`: maps of where each method breaks (`docs/physics.md` §9), each as an SVG chart
//! plus a table of the boundary found, written to `stability/` (or `--out`) with `STABILITY.md`.
//!
//! Five maps, all on small states so that the whole task runs in a few minutes:
//! 1. **Δt**: relative energy drift over a fixed simulated time against c_Δt on an overlapping
//!    simple-cubic lattice (ζ = 0 and ζ = 0.98), and the smallest c_Δt that the driver stops
//!    as `StopReason::Instability`.
//! 2. **Cell mass and I_max**: stress overshoot `max p / P_target − 1` after a step of the
//!    target from P to 1.5 P, against `cell_mass_factor`, for several I_max.
//! 3. **Tangential law**: elastic energy created per cycle by the plain Mindlin law and by the
//!    Elata–Berryman (energy-consistent) law on a closed loading loop of one contact, against
//!    the normal amplitude, with `granpack_contact::evaluate` directly.
//! 4. **Event-driven collider near jamming**: growth towards Φ = 0.60 … 0.70 (N = 500):
//!    collision rate, reduced pressure, round-off overlaps and the `TargetUnreachable` guard.
//! 5. **Moduli**: CG iterations against z* − 4 on jittered FCC networks with contacts removed,
//!    floppy modes, rattlers left in (`FloppyPolicy::Error`) and the `NoRigidity` refusal.

use anyhow::{Context, Result};
use clap::Parser;
use glam::DVec3;
use granpack_contact::{
    ContactHistory, ContactParams, PairState, TangentialUpdate, evaluate, tangential_energy,
};
use granpack_core::{Cell, Grains, Material, Rng};
use granpack_ed::{Collider, ColliderParams, EdError, GrowParams, Halt, grow_gas_with, mix_with};
use granpack_md::{MdParams, Simulation, StopReason, StressTarget};
use granpack_moduli::{
    FloppyPolicy, ModuliError, ModuliOptions, Solver, compute, networks::jittered_fcc, statistics,
};
use granpack_report::chart::xy::{Series, chart, color};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod float;
mod report;
mod scenes;
use report::*;
pub use scenes::*;

/// Stability maps: where each method breaks, with the guards that refuse it.
#[derive(Debug, Parser)]

pub struct Args {
    /// Output directory (charts, STABILITY.md, stability.json).
    #[arg(long, default_value = "stability")]
    pub out: PathBuf,
    /// Grains of the event-driven growth runs.
    #[arg(long, default_value_t = 500)]
    pub ed_grains: usize,
    /// FCC unit cells per side of the moduli networks (4 cells³ grains).
    #[arg(long, default_value_t = 4)]
    pub fcc_cells: usize,
    /// Seed of the random states.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run nothing: rewrite STABILITY.md and the charts in `--out` from the `stability.json`
    /// of this directory (the raw results of an earlier run).
    #[arg(long)]
    pub from_results: Option<PathBuf>,
}

fn lg(x: f64) -> f64 {
    x.max(1e-300).log10()
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map(|v| format!("{v:.4e}")).unwrap_or_else(|| "—".into())
}

// ---------------------------------------------------------------------------------------------
// Task
// ---------------------------------------------------------------------------------------------

/// Everything measured, for stability.json; the report is rendered from it alone.
#[derive(Debug, Serialize, Deserialize)]
struct Results {
    /// The command line that produced the results (after `cargo xtask`).
    #[serde(default)]
    command: String,
    /// "dev" or "release".
    #[serde(default)]
    build: String,
    /// Grains of the event-driven growth runs.
    #[serde(default)]
    ed_grains: usize,
    /// FCC unit cells per side of the moduli networks.
    #[serde(default)]
    fcc_cells: usize,
    dt: Vec<DtPoint>,
    cell: Vec<CellPoint>,
    /// The I_max values of the cell map.
    #[serde(default)]
    cell_max_inertia: Vec<f64>,
    tangential: Vec<LoopPoint>,
    ed_targets: Vec<EdPoint>,
    ed_monitor: Vec<EdWindow>,
    moduli: Vec<ModuliPoint>,
    wall_seconds: Vec<(String, f64)>,
}

/// `cargo xtask stability [--out DIR] [--from-results DIR]`.
pub fn main(args: Args) -> Result<()> {
    std::fs::create_dir_all(&args.out).with_context(|| format!("creating {:?}", args.out))?;
    let results = match &args.from_results {
        Some(dir) => granpack_io::read_json(&dir.join("stability.json"))?,
        None => {
            let r = run(&args)?;
            granpack_io::write_json(&args.out.join("stability.json"), &r)?;
            r
        }
    };
    let md = render(&results, &args.out)?;
    granpack_io::write_atomic(&args.out.join("STABILITY.md"), md.as_bytes())?;
    eprintln!("stability: written to {:?}", args.out);
    Ok(())
}

/// STABILITY.md (returned) and the charts (written to `out`) of `r`.
fn render(r: &Results, out: &Path) -> Result<String> {
    let mut md = String::new();
    writeln!(
        md,
        "# Stability maps (docs/physics.md §9)\n\nProduced by `cargo xtask {}` ({} build).\n\n\
         Every boundary below is computed from the runs of this task; the raw numbers are in \
         `stability.json`. Regression tests that fail when a guard stops refusing: \
         `tests/stability.rs`. The driver's guards (`granpack_md::TIME_STEP_LIMIT`, \
         `granpack_md::MIN_CELL_MASS_FACTOR`) stop or refuse the runs beyond the boundaries \
         found before they existed; their docs quote the unguarded numbers.\n",
        r.command, r.build
    )?;
    section_dt(&mut md, &r.dt, out)?;
    section_cell(&mut md, &r.cell, &r.cell_max_inertia, out)?;
    section_tangential(&mut md, &r.tangential, out)?;
    section_ed(&mut md, &r.ed_targets, &r.ed_monitor, r.ed_grains, out)?;
    section_moduli(&mut md, &r.moduli, r.fcc_cells, out)?;
    writeln!(md, "## Cost\n\n| map | wall (s) |\n|---|---|")?;
    for (k, v) in &r.wall_seconds {
        writeln!(md, "| {k} | {v:.1} |")?;
    }
    Ok(md)
}

/// The five maps' runs.
fn run(args: &Args) -> Result<Results> {
    let started = Instant::now();
    let mut walls = Vec::new();
    let cmdline: Vec<String> = std::env::args().skip(1).collect();
    // 1. Δt
    let t = Instant::now();
    let cs = [
        0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.4, 1.6,
        1.8, 2.0,
    ];
    let jobs: Vec<(f64, f64)> = [0.0, 0.98]
        .iter()
        .flat_map(|&z| cs.iter().map(move |&c| (c, z)))
        .collect();
    let dt: Vec<DtPoint> = {
        use rayon::prelude::*;
        jobs.par_iter()
            .map(|&(c, z)| dt_run(c, z, args.seed))
            .collect()
    };
    walls.push(("dt".to_string(), t.elapsed().as_secs_f64()));
    eprintln!("dt map: {:.1} s", t.elapsed().as_secs_f64());

    // 2. Cell
    let t = Instant::now();
    let factors = [1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 10.0];
    let imax = [1e-4, 1e-3, 1e-2, 1e-1];
    let jobs: Vec<(f64, f64)> = imax
        .iter()
        .flat_map(|&i| factors.iter().map(move |&f| (f, i)))
        .collect();
    let cell: Vec<CellPoint> = {
        use rayon::prelude::*;
        jobs.par_iter()
            .map(|&(f, i)| cell_run(f, i, args.seed))
            .collect()
    };
    walls.push(("cell".to_string(), t.elapsed().as_secs_f64()));
    eprintln!("cell map: {:.1} s", t.elapsed().as_secs_f64());

    // 3. Tangential law
    let t = Instant::now();
    let amps = [0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.8];
    let tangential: Vec<LoopPoint> = amps
        .iter()
        .map(|&a| {
            let (p, e) = loop_energy(TangentialUpdate::Plain, a, 10, 2000);
            let (c, _) = loop_energy(TangentialUpdate::EnergyConsistent, a, 10, 2000);
            LoopPoint {
                amplitude: a,
                plain: p / e,
                consistent: c / e,
            }
        })
        .collect();
    walls.push(("tangential".to_string(), t.elapsed().as_secs_f64()));

    // 4. ED
    let t = Instant::now();
    let targets = [0.60, 0.62, 0.64, 0.66, 0.70];
    let (ed_targets, ed_mon) = {
        use rayon::prelude::*;
        let n = args.ed_grains;
        let seed = args.seed;
        let (a, b) = rayon::join(
            || {
                targets
                    .par_iter()
                    .map(|&phi| ed_target(n, phi, seed))
                    .collect::<Vec<_>>()
            },
            || ed_monitor(n, 0.70, 1e5, 20_000.0, seed),
        );
        (a, b?)
    };
    walls.push(("ed".to_string(), t.elapsed().as_secs_f64()));
    eprintln!("ed map: {:.1} s", t.elapsed().as_secs_f64());

    // 5. Moduli
    let t = Instant::now();
    let keeps = [1.0, 0.9, 0.8, 0.7, 0.6, 0.55, 0.5, 0.45, 0.4, 0.35, 0.3];
    let moduli: Vec<ModuliPoint> = {
        use rayon::prelude::*;
        keeps
            .par_iter()
            .map(|&k| moduli_run(args.fcc_cells, k, args.seed))
            .collect()
    };
    walls.push(("moduli".to_string(), t.elapsed().as_secs_f64()));
    eprintln!("moduli map: {:.1} s", t.elapsed().as_secs_f64());

    let total = started.elapsed().as_secs_f64();
    walls.push(("total".to_string(), total));
    eprintln!("stability: runs done in {total:.1} s");
    Ok(Results {
        command: cmdline.join(" "),
        build: if cfg!(debug_assertions) {
            "dev"
        } else {
            "release"
        }
        .into(),
        ed_grains: args.ed_grains,
        fcc_cells: args.fcc_cells,
        dt,
        cell,
        cell_max_inertia: imax.to_vec(),
        tangential,
        ed_targets,
        ed_monitor: ed_mon,
        moduli,
        wall_seconds: walls,
    })
}
