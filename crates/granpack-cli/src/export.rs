//! `granpack export` and `granpack import`: exchange files (LAMMPS data, dump and dump local,
//! extended XYZ, legacy VTK, VTK XML) from and to checkpoints; several states (a cycle's
//! `state-*.ckpt`) go to one multi-frame file or a `.pvd` collection. Contact histories are not in these formats: an imported
//! state starts with fresh contacts.

use crate::{UsageError, load_state};
use anyhow::Result;
use granpack_core::Rng;
use granpack_io::{Format, ImportError};
use granpack_md::MdParams;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Arguments of `granpack export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Checkpoint file(s) (state.ckpt); several (e.g. a cycle's DIR/state-*.ckpt, in order)
    /// make one multi-frame file (xyz, lammps-dump, lammps-local) or a .pvd collection (vtp).
    #[arg(required = true, num_args = 1..)]
    pub states: Vec<PathBuf>,
    /// Output format: lammps-data, lammps-dump, lammps-local (contacts as a dump local, OVITO
    /// bonds), xyz, vtk (legacy) or vtp (VTK XML; OUT.pvd for a series).
    #[arg(long)]
    pub format: String,
    /// Output file (written atomically).
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `granpack import`.
#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    /// Exchange file to read.
    pub file: PathBuf,
    /// Its format: lammps-data, lammps-dump or xyz.
    #[arg(long)]
    pub format: String,
    /// Output checkpoint (written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Pressure scale (Pa) of the state, for its reduced units and time step.
    #[arg(long, default_value_t = 1e4)]
    pub pressure: f64,
}

fn parse_format(s: &str) -> Result<Format> {
    s.parse::<Format>()
        .map_err(|e| UsageError(format!("--format: {e}")).into())
}

/// Run `granpack export`.
pub fn run_export(a: &ExportArgs) -> Result<()> {
    let format = parse_format(&a.format)?;
    let series = a.states.len() > 1 || a.out.extension().is_some_and(|e| e == "pvd");
    if series && !format.has_series() {
        return Err(UsageError(format!(
            "--format {format} holds one state; several states go to xyz, lammps-dump, lammps-local or vtp"
        ))
        .into());
    }
    if series && format == granpack_io::Format::Vtp && a.out.extension().is_none_or(|e| e != "pvd")
    {
        return Err(UsageError(format!(
            "--out {}: a vtp series is a .pvd collection (give OUT.pvd)",
            a.out.display()
        ))
        .into());
    }
    let sims = a
        .states
        .iter()
        .map(|p| load_state(p).map(|(sim, _)| sim))
        .collect::<Result<Vec<_>>>()?;
    if series {
        granpack_io::export_series(&sims, format, &a.out)?;
    } else {
        granpack_io::export(&sims[0], format, &a.out)?;
    }
    println!(
        "exported {} state(s) ({} grains, {} contacts in the first) as {format} to {}",
        sims.len(),
        sims[0].grains().len(),
        sims[0].contact_count(),
        a.out.display()
    );
    Ok(())
}

/// Run `granpack import`.
pub fn run_import(a: &ImportArgs) -> Result<()> {
    let format = parse_format(&a.format)?;
    if !format.importable() {
        return Err(UsageError(format!(
            "--format {format} is export-only; import lammps-data, lammps-dump or xyz"
        ))
        .into());
    }
    granpack_core::check_positive("pressure", a.pressure)?;
    let particles = granpack_io::import(&a.file, format)?;
    let sim = match particles.to_simulation(MdParams::default(), a.pressure, &a.file) {
        Ok(s) => s,
        Err(ImportError::Io(e)) => return Err(e.into()),
        Err(ImportError::Md(e)) => {
            return Err(
                anyhow::Error::new(e).context(format!("{}: not a valid state", a.file.display()))
            );
        }
    };
    let mut meta = BTreeMap::new();
    meta.insert("imported_from".to_string(), a.file.display().to_string());
    meta.insert("import_format".to_string(), format.to_string());
    granpack_io::write_state(&a.out, sim.state(), &Rng::new(0), &meta)?;
    println!(
        "imported {} grains ({} contacts, no tangential history) from {} to {}",
        sim.grains().len(),
        sim.contact_count(),
        a.file.display(),
        a.out.display()
    );
    Ok(())
}
