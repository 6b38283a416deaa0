//! The `granpack` command line: parses arguments, calls the library crates, shows progress.
//! No physics of its own. Bad input exits with status 2 and a message naming the field.

mod config;
mod cycle;
mod export;
mod hard_spheres;
mod progress;
mod run;
mod step;
mod tasks;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use granpack_core::ParamError;
use granpack_io::{Checkpoint, IoError, read_checkpoint, write_json};
use granpack_md::Simulation;
use granpack_protocol::{AssemblyParams, Protocol, RattlerRule, Record};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "granpack",
    version,
    about = "Mechanics of granular packings (Agnolin & Roux reproduction)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Make a gas and assemble it at 10 kPa with protocol A, B, C or D.
    Assemble(AssembleArgs),
    /// Print the measurements of a checkpointed state.
    Inspect {
        /// Checkpoint file (state.ckpt).
        state: PathBuf,
    },
    /// Event-driven hard spheres: grow to a packing fraction, run collisions, compare with Carnahan–Starling.
    HardSpheres(hard_spheres::HardSpheresArgs),
    /// Compression cycle 10 kPa -> P_max -> 10 kPa from an assembled state (resumable).
    Cycle(cycle::CycleArgs),
    /// Stiffness-matrix elastic moduli of a checkpointed state, with the affine estimate and bounds.
    Moduli(cycle::ModuliArgs),
    /// Export checkpointed states as LAMMPS data, dump or dump local, extended XYZ, or VTK (legacy, XML).
    Export(export::ExportArgs),
    /// Build a checkpoint from a LAMMPS data file, LAMMPS dump or extended XYZ (fresh contacts).
    Import(export::ImportArgs),
    /// Run K plain MD steps on a state (fixed cell), timed; writes the final state.
    Step(step::StepArgs),
    /// Plan an ensemble as tasks in a directory (plan.json; --emit slurm: sbatch scripts).
    Plan(tasks::PlanArgs),
    /// Run task K of a plan (resumable; K defaults to $SLURM_ARRAY_TASK_ID).
    Task(tasks::TaskArgs),
    /// Gather a finished plan's records into Table 1, figures, records and REPORT.md.
    Gather {
        /// Plan directory.
        dir: PathBuf,
    },
    /// Run a plan's tasks on this machine, J at a time, respecting their dependencies.
    RunTasks(tasks::RunTasksArgs),
    /// Run (or resume) the ensemble of a scene file: assembly, cycle, Table 1, figures, report.
    Run(run::RunArgs),
    /// Print the commented scene template of the built-in defaults (the paper).
    Config(config::ConfigArgs),
}

#[derive(clap::Args, Debug)]
struct AssembleArgs {
    /// Assembly protocol: A, B, C or D.
    #[arg(long)]
    protocol: String,
    /// Number of grains (≥ 2).
    #[arg(long, default_value_t = 1000)]
    grains: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output directory (created; must be empty unless --force).
    #[arg(long, default_value = "granpack-out")]
    out: PathBuf,
    /// Overwrite files in a non-empty output directory.
    #[arg(long)]
    force: bool,
    /// Confining pressure (Pa).
    #[arg(long, default_value_t = 1e4)]
    pressure: f64,
    /// Young modulus (Pa).
    #[arg(long, default_value_t = 70e9)]
    young_modulus: f64,
    /// Poisson ratio, in (-1, 0.5).
    #[arg(long, default_value_t = 0.3)]
    poisson_ratio: f64,
    /// Bead density (kg/m³).
    #[arg(long, default_value_t = 2500.0)]
    density: f64,
    /// Friction coefficient after assembly.
    #[arg(long, default_value_t = 0.3)]
    friction: f64,
    /// Inertia-number cap while compressing the gas.
    #[arg(long, default_value_t = granpack_protocol::ASSEMBLY_MAX_INERTIA)]
    assembly_inertia: f64,
    /// Protocol C only: inertia-number cap of the dissipative recompression of the mixed state.
    #[arg(long, default_value_t = granpack_protocol::RECOMPRESSION_MAX_INERTIA)]
    recompression_inertia: f64,
    /// How the frictionless (μ = 0) compression relaxes: damped (plain damped MD) or fire
    /// (FIRE on the grains' velocities, docs/relaxation.md).
    #[arg(long, default_value = "damped")]
    relaxation: String,
    /// Protocol C only: the A state to dilate and mix (DIR/state.ckpt of an A assembly);
    /// without it, C assembles its own A state first.
    #[arg(long)]
    from: Option<PathBuf>,
}

/// A user error that is not a parameter range (exit status 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(crate) struct UsageError(pub(crate) String);

fn is_user_error(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.is::<ParamError>()
            || c.is::<UsageError>()
            || c.is::<IoError>()
            || c.downcast_ref::<granpack_protocol::ProtocolError>()
                .is_some_and(|p| matches!(p, granpack_protocol::ProtocolError::Param(_)))
            || c.downcast_ref::<granpack_md::MdError>().is_some()
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Assemble(a) => assemble(a),
        Command::Inspect { state } => inspect(state),
        Command::HardSpheres(a) => hard_spheres::run(a),
        Command::Cycle(a) => cycle::run_cycle_command(a),
        Command::Moduli(a) => cycle::run_moduli_command(a),
        Command::Export(a) => export::run_export(a),
        Command::Import(a) => export::run_import(a),
        Command::Step(a) => step::run(a),
        Command::Plan(a) => tasks::plan(a),
        Command::Task(a) => tasks::task(a),
        Command::Gather { dir } => tasks::gather(dir),
        Command::RunTasks(a) => tasks::run_tasks(a),
        Command::Run(a) => return run::run(a),
        Command::Config(a) => {
            config::run(a);
            Ok(())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("granpack: error: {}", granpack_core::error_chain(&*e));
            if is_user_error(&e) {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

/// Create `dir` or accept it if empty (or `force`); a clear usage error otherwise.
pub(crate) fn prepare_out_dir(dir: &Path, force: bool) -> Result<()> {
    if dir.exists() {
        if !dir.is_dir() {
            return Err(UsageError(format!(
                "--out {}: exists and is not a directory",
                dir.display()
            ))
            .into());
        }
        let non_empty = std::fs::read_dir(dir)
            .map_err(|e| {
                UsageError(format!(
                    "--out {}: cannot read directory: {e}",
                    dir.display()
                ))
            })?
            .next()
            .is_some();
        if non_empty && !force {
            return Err(UsageError(format!(
                "--out {}: directory exists and is not empty (use --force to overwrite)",
                dir.display()
            ))
            .into());
        }
    } else {
        std::fs::create_dir_all(dir).map_err(|e| {
            UsageError(format!(
                "--out {}: cannot create directory: {e}",
                dir.display()
            ))
        })?;
    }
    let probe = dir.join(".granpack-write-test");
    std::fs::write(&probe, b"").map_err(|e| {
        UsageError(format!(
            "--out {}: directory is not writable: {e}",
            dir.display()
        ))
    })?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

fn assemble(a: &AssembleArgs) -> Result<()> {
    let protocol: Protocol = a.protocol.parse()?;
    let mut params = AssemblyParams {
        grains: a.grains,
        seed: a.seed,
        pressure: a.pressure,
        ..AssemblyParams::default()
    };
    params.md.material.young_modulus = a.young_modulus;
    params.md.material.poisson_ratio = a.poisson_ratio;
    params.md.material.density = a.density;
    params.friction = a.friction;
    params.assembly_inertia = a.assembly_inertia;
    params.recompression_inertia = a.recompression_inertia;
    params.frictionless_relaxation = a.relaxation.parse()?;
    params.validate()?;
    if a.from.is_some() && protocol != Protocol::C {
        return Err(
            UsageError("--from: only protocol C starts from an existing (A) state".into()).into(),
        );
    }
    prepare_out_dir(&a.out, a.force)?;
    let _lock = granpack_io::lock_dir(&a.out)?; // one run at a time in --out
    let mut bar = progress::Progress::new();
    let out = match &a.from {
        None => granpack_protocol::assemble(protocol, &params, &mut |p| bar.update(p))?,
        Some(from) => {
            let (a_state, ckpt) = load_state(from)?;
            let (p0, _, _) = meta_of(from, &ckpt)?;
            if p0 != Protocol::A {
                return Err(UsageError(format!(
                    "--from {}: protocol C needs an A state, got {p0}",
                    from.display()
                ))
                .into());
            }
            let mut rng = granpack_core::Rng::stream(a.seed, Protocol::C as u64);
            granpack_protocol::vibrate(&a_state, &params, &mut rng, &mut |p| bar.update(p))?
        }
    };
    bar.finish();
    let mut meta = BTreeMap::new();
    meta.insert("protocol".to_string(), protocol.to_string());
    meta.insert("seed".to_string(), a.seed.to_string());
    meta.insert(
        RattlerRule::META_KEY.to_string(),
        out.rattler_rule.meta_value(),
    );
    meta.insert("params".to_string(), serde_json::to_string(&params)?);
    granpack_io::write_state(&a.out.join("state.ckpt"), out.sim.state(), &out.rng, &meta)?;
    write_json(&a.out.join("record.json"), &out.record)?;
    print_summary(&out.record);
    Ok(())
}

pub(crate) fn print_summary(r: &Record) {
    let m = &r.measurements;
    println!(
        "protocol {} N={} seed={} P={:.3e} Pa: phi={:.4} z*={:.3} z={:.3} f0={:.2}% Z(2)={:.3} steps={} wall={:.1}s stop={}",
        r.protocol,
        r.grains,
        r.seed,
        m.measured_pressure_pa,
        m.packing_fraction,
        m.backbone_coordination,
        m.coordination,
        100.0 * m.rattler_fraction,
        m.force_moment_z2,
        r.total_steps,
        r.wall_seconds,
        r.stop_reason
    );
}

/// Load a checkpoint and rebuild its simulation, plus its protocol metadata.
pub(crate) fn load_state(path: &Path) -> Result<(Simulation, Carried)> {
    let Checkpoint { state, rng, meta } = read_checkpoint(path)?;
    let sim = Simulation::from_state(state)
        .with_context(|| format!("{}: invalid state", path.display()))?;
    Ok((sim, Carried { rng, meta }))
}

/// What a checkpoint carries beside its state, which [`load_state`] moves into the simulation
/// (a copy would double the memory of a large state).
pub(crate) struct Carried {
    /// The random stream.
    pub rng: granpack_core::Rng,
    /// The metadata.
    pub meta: BTreeMap<String, String>,
}

/// Protocol, seed and rattler rule stored in a checkpoint's metadata.
pub(crate) fn meta_of(path: &Path, ckpt: &Carried) -> Result<(Protocol, u64, RattlerRule)> {
    // A checkpoint without the key (one not written by an assembly) is taken as frictional.
    let rule =
        RattlerRule::from_meta_value(ckpt.meta.get(RattlerRule::META_KEY).map(String::as_str))
            .unwrap_or(RattlerRule::Frictional);
    let protocol: Protocol = match ckpt.meta.get("protocol") {
        Some(p) => p.parse()?,
        None => {
            return Err(UsageError(format!(
                "{}: checkpoint has no protocol metadata",
                path.display()
            ))
            .into());
        }
    };
    let seed = ckpt
        .meta
        .get("seed")
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    Ok((protocol, seed, rule))
}

fn inspect(path: &Path) -> Result<()> {
    let (sim, ckpt) = load_state(path)?;
    let (protocol, seed, rule) = meta_of(path, &ckpt)?;
    let params = AssemblyParams {
        seed,
        ..AssemblyParams::default()
    };
    let rec = granpack_protocol::make_record(protocol, &params, &sim, rule, 0, sim.steps(), 0.0);
    println!("{}", serde_json::to_string_pretty(&rec)?);
    Ok(())
}
