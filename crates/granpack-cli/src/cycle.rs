//! `granpack cycle` and `granpack moduli`.

use crate::{UsageError, load_state, meta_of, prepare_out_dir, print_summary};
use anyhow::Result;
use granpack_protocol::{
    AssemblyParams, CycleParams, CycleRecord, JobDir, ModuliWhen, ProtocolError,
};
use signal_hook::consts::{SIGINT, SIGTERM};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Arguments of `granpack cycle`.
#[derive(clap::Args, Debug)]
pub struct CycleArgs {
    /// Assembled state to start from (DIR/state.ckpt from `granpack assemble`).
    #[arg(long)]
    from: PathBuf,
    /// Highest pressure of the cycle (Pa).
    #[arg(long, default_value_t = 1e8)]
    p_max: f64,
    /// Inertia-number cap on the loading branch (quasi-static: 1e-4).
    #[arg(long, default_value_t = granpack_protocol::LOADING_MAX_INERTIA)]
    max_inertia: f64,
    /// Inertia-number cap on the unloading branch (1e-5: the unloaded moduli need it, see
    /// docs/speed-accuracy).
    #[arg(long, default_value_t = granpack_protocol::UNLOADING_MAX_INERTIA)]
    unloading_max_inertia: f64,
    /// When to compute moduli: never, ascending, always.
    #[arg(long, default_value = "ascending")]
    moduli: String,
    /// Output directory: one checkpoint per state (state-NN.ckpt), cycle.json with all records.
    /// If it holds an unfinished cycle of the same start and arguments, the cycle resumes
    /// where it stopped (inside a stage after SIGINT/SIGTERM); other arguments are refused.
    #[arg(long)]
    out: PathBuf,
}

/// Arguments of `granpack moduli`.
#[derive(clap::Args, Debug)]
pub struct ModuliArgs {
    /// Checkpoint of an equilibrium state.
    state: PathBuf,
    /// Include the geometric (prestress) terms.
    #[arg(long)]
    geometric: bool,
}

fn parse_when(s: &str) -> Result<ModuliWhen> {
    Ok(match s {
        "never" => ModuliWhen::Never,
        "ascending" => ModuliWhen::Ascending,
        "always" => ModuliWhen::Always,
        other => {
            return Err(granpack_core::ParamError::new(
                "moduli",
                other,
                "never, ascending or always",
            )
            .into());
        }
    })
}

/// What the output directory's manifest (`job.json`) holds: a rerun with other arguments is
/// refused instead of mixing two cycles.
#[derive(serde::Serialize)]
struct CycleManifest<'a> {
    format: u32,
    from: String,
    from_steps: u64,
    protocol: String,
    seed: u64,
    cycle: &'a CycleParams,
}

/// Run or resume a cycle. The output directory is a job directory of
/// `granpack_protocol::jobs`: one checkpoint per state (state-NN.ckpt), cycle.json with the
/// records so far, the latest in-stage state (current.ckpt) and the manifest. SIGINT or SIGTERM
/// checkpoints the running stage and exits (status 130 / 143); the same command resumes it
/// bit-exactly.
pub fn run_cycle_command(a: &CycleArgs) -> Result<()> {
    let params = CycleParams {
        p_max: a.p_max,
        max_inertia: a.max_inertia,
        unloading_max_inertia: a.unloading_max_inertia,
        moduli: parse_when(&a.moduli)?,
        ..CycleParams::default()
    };
    params.validate()?;
    let (sim, ckpt) = load_state(&a.from)?;
    let (protocol, seed, rule) = meta_of(&a.from, &ckpt)?;
    let assembly = AssemblyParams {
        seed,
        ..AssemblyParams::default()
    };
    // A directory holding only a lock file is another run starting (refused below, naming
    // it) or one that stopped before writing its manifest (taken over).
    let resumable = ["job.json", "cycle.json", granpack_io::LOCK_FILE]
        .iter()
        .any(|f| a.out.join(f).exists());
    if !resumable {
        prepare_out_dir(&a.out, false)?;
    }
    let stop = Arc::new(AtomicBool::new(false));
    let which = Arc::new(AtomicUsize::new(0));
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&stop))?;
        signal_hook::flag::register(sig, Arc::clone(&stop))?;
        signal_hook::flag::register_usize(sig, Arc::clone(&which), sig as usize)?;
    }
    let manifest = CycleManifest {
        format: 1,
        from: a.from.display().to_string(),
        from_steps: sim.steps(),
        protocol: protocol.to_string(),
        seed,
        cycle: &params,
    };
    // One run at a time in the directory (a read-only directory is refused here, exit 2).
    let _lock = granpack_io::lock_dir(&a.out)?;
    // The job directory's own files (manifest, logs, records) are the user's input here: a
    // directory of another run or damaged files exit with status 2.
    let out_dir_error = |e: ProtocolError| match e {
        e @ (ProtocolError::OtherRun { .. } | ProtocolError::Output(_)) => {
            anyhow::Error::new(UsageError(e.to_string()))
        }
        e => e.into(),
    };
    let mut job =
        JobDir::open(&a.out, &manifest, ckpt.meta.clone(), &stop).map_err(out_dir_error)?;
    job.set_rng(ckpt.rng.clone());
    let before = job.cycle_records().map_err(out_dir_error)?;
    if before.len() == params.schedule().len() {
        eprintln!("granpack: cycle in {} is already complete", a.out.display());
        return Ok(());
    }
    if let Some(last) = before.last() {
        eprintln!("granpack: resuming the cycle after state {}", last.index);
    }
    let mut bar = crate::progress::Progress::new();
    let result = job.cycle(
        &sim,
        protocol,
        &assembly,
        rule,
        &params,
        &mut |p| bar.update(p),
        &mut |r: &CycleRecord, reused| {
            if reused {
                return;
            }
            print_summary(&r.record);
            if let Some(m) = &r.moduli {
                println!(
                    "    B={:.4e} Pa G={:.4e} Pa (B_Voigt={:.4e}, B_Reuss={:.4e}, G_Voigt={:.4e})",
                    m.bulk_pa, m.shear_pa, m.bulk_voigt_pa, m.bulk_reuss_pa, m.shear_voigt_pa
                );
            }
        },
    );
    bar.finish();
    match result {
        Ok(_) => Ok(()),
        Err(e) if e.is_interrupted() => {
            let (name, code) = match which.load(Ordering::Relaxed) as i32 {
                SIGTERM => ("SIGTERM", 143),
                _ => ("SIGINT", 130),
            };
            eprintln!(
                "granpack: {e}; stopped by {name}. Resume with the same command: granpack {}",
                std::env::args().skip(1).collect::<Vec<_>>().join(" ")
            );
            std::process::exit(code);
        }
        Err(e) => Err(e.into()),
    }
}

/// Moduli of one state.
pub fn run_moduli_command(a: &ModuliArgs) -> Result<()> {
    let (sim, ckpt) = load_state(&a.state)?;
    let (_, _, rule) = meta_of(&a.state, &ckpt)?;
    let m = granpack_protocol::measure(&sim, rule);
    let mut opts = granpack_protocol::options_for(&sim, rule);
    opts.geometric_terms = a.geometric;
    let r = granpack_protocol::moduli(&sim, &m, &opts)?;
    println!("{}", serde_json::to_string_pretty(&r)?);
    eprintln!(
        "B = {:.4e} Pa, G = {:.4e} Pa, B_Reuss = {:.4e} <= B <= B_Voigt = {:.4e}, G_Voigt = {:.4e}",
        r.bulk_pa, r.shear_pa, r.bulk_reuss_pa, r.bulk_voigt_pa, r.shear_voigt_pa
    );
    Ok(())
}
