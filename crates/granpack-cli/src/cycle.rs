//! `granpack cycle` and `granpack moduli`.

use crate::{UsageError, load_state, meta_of, prepare_out_dir, print_summary};
use anyhow::Result;
use granpack_io::{Checkpoint, read_json, write_checkpoint, write_json};
use granpack_protocol::{AssemblyParams, CycleParams, CycleRecord, ModuliWhen, ProtocolError};
use std::path::{Path, PathBuf};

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
    /// If it holds an unfinished cycle of the same start, the cycle resumes at the last state.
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

fn state_path(out: &Path, index: usize) -> PathBuf {
    out.join(format!("state-{index:02}.ckpt"))
}

/// Run or resume a cycle.
pub fn run_cycle_command(a: &CycleArgs) -> Result<()> {
    let params = CycleParams {
        p_max: a.p_max,
        max_inertia: a.max_inertia,
        unloading_max_inertia: a.unloading_max_inertia,
        moduli: parse_when(&a.moduli)?,
        ..CycleParams::default()
    };
    params.validate()?;
    let (mut sim, ckpt) = load_state(&a.from)?;
    let (protocol, seed, frictional) = meta_of(&a.from, &ckpt)?;
    let assembly = AssemblyParams {
        seed,
        ..AssemblyParams::default()
    };
    let journal = a.out.join("cycle.json");
    let mut records: Vec<CycleRecord> = Vec::new();
    let mut start_index = 0;
    if journal.exists() {
        records = read_json(&journal)?;
        let last = records.last().map(|r| r.index);
        if let Some(last) = last {
            let (resumed, _) = load_state(&state_path(&a.out, last))?;
            if last + 1 >= params.schedule().len() {
                eprintln!("granpack: cycle in {} is already complete", a.out.display());
                return Ok(());
            }
            eprintln!("granpack: resuming the cycle after state {last}");
            sim = resumed;
            start_index = last + 1;
        }
    } else {
        prepare_out_dir(&a.out, false)?;
    }
    if start_index == 0 && !records.is_empty() {
        return Err(
            UsageError(format!("{}: inconsistent cycle journal", journal.display())).into(),
        );
    }
    let mut bar = crate::progress::Progress::new();
    let out_dir = a.out.clone();
    let meta = ckpt.meta.clone();
    let rng = ckpt.rng.clone();
    let mut on_state =
        |s: &granpack_md::Simulation, r: &CycleRecord| -> Result<(), ProtocolError> {
            // Record the rattler rule this state was measured with (the cycle switches A to the
            // frictional rule after its assembled state), so `inspect` and `moduli` agree with
            // the journal.
            let mut meta = meta.clone();
            meta.insert(
                "frictional_rule".into(),
                (r.record.measurements.rattler_min_contacts == 2).to_string(),
            );
            let c = Checkpoint {
                state: s.state().clone(),
                rng: rng.clone(),
                meta,
            };
            write_checkpoint(&state_path(&out_dir, r.index), &c)
                .map_err(|e| ProtocolError::Output(e.to_string()))?;
            records.push(r.clone());
            write_json(&out_dir.join("cycle.json"), &records)
                .map_err(|e| ProtocolError::Output(e.to_string()))?;
            print_summary(&r.record);
            if let Some(m) = &r.moduli {
                println!(
                    "    B={:.4e} Pa G={:.4e} Pa (B_Voigt={:.4e}, B_Reuss={:.4e}, G_Voigt={:.4e})",
                    m.bulk_pa, m.shear_pa, m.bulk_voigt_pa, m.bulk_reuss_pa, m.shear_voigt_pa
                );
            }
            Ok(())
        };
    // A resumed state was checkpointed in equilibrium at the pressure of entry `start_index - 1`;
    // run_cycle raises it to the next pressure.
    granpack_protocol::run_cycle(
        &mut sim,
        protocol,
        &assembly,
        frictional,
        &params,
        start_index,
        &mut |p| bar.update(p),
        &mut on_state,
    )?;
    bar.finish();
    Ok(())
}

/// Moduli of one state.
pub fn run_moduli_command(a: &ModuliArgs) -> Result<()> {
    let (sim, ckpt) = load_state(&a.state)?;
    let (_, _, frictional) = meta_of(&a.state, &ckpt)?;
    let m = granpack_protocol::measure(&sim, frictional);
    let mut opts = granpack_protocol::options_for(&sim, frictional);
    opts.geometric_terms = a.geometric;
    let r = granpack_protocol::moduli(&sim, &m, &opts)?;
    println!("{}", serde_json::to_string_pretty(&r)?);
    eprintln!(
        "B = {:.4e} Pa, G = {:.4e} Pa, B_Reuss = {:.4e} <= B <= B_Voigt = {:.4e}, G_Voigt = {:.4e}",
        r.bulk_pa, r.shear_pa, r.bulk_reuss_pa, r.bulk_voigt_pa, r.shear_voigt_pa
    );
    Ok(())
}
