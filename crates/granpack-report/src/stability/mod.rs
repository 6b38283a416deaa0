//! The stability maps' report (`cargo xtask stability`, `docs/stability/STABILITY.md`): one
//! SVG chart and one boundary table per map, rendered from the raw results alone
//! ([`StabilityResults`], `stability.json`), so that `--from-results` regenerates the report
//! without running anything. The runs are `granpack_studies::stability`.
//!
//! The five maps (docs/physics.md §9): the time step (energy error against c_Δt), the cell
//! mass and I_max (overshoot after a pressure step), the tangential law (energy created on a
//! closed loop of one contact), the event-driven collider near jamming and the moduli of
//! diluted FCC networks.

pub mod float;
mod records;
mod sections;
#[cfg(test)]
mod tests;

pub use records::{
    CellPoint, DtPoint, EdPoint, EdWindow, LoopPoint, ModuliPoint, StabilityResults,
};

use crate::Result;
use std::fmt::Write as _;
use std::path::Path;

/// The file name of the raw results in an output directory.
pub const RESULTS_FILE: &str = "stability.json";

/// STABILITY.md of `r` (returned), with its charts written to `out`.
pub fn render(r: &StabilityResults, out: &Path) -> Result<String> {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Stability maps (docs/physics.md §9)\n\nProduced by `cargo xtask {}` ({} build).\n\n\
         Every boundary below is computed from the runs of this task; the raw numbers are in \
         `stability.json`. Regression tests that fail when a guard stops refusing: \
         `tests/stability.rs`. The driver's guards (`granpack_md::TIME_STEP_LIMIT`, \
         `granpack_md::MIN_CELL_MASS_FACTOR`) stop or refuse the runs beyond the boundaries \
         found before they existed; their docs quote the unguarded numbers.\n",
        r.command, r.build
    );
    sections::section_dt(&mut md, &r.dt, out)?;
    sections::section_cell(&mut md, &r.cell, &r.cell_max_inertia, out)?;
    sections::section_tangential(&mut md, &r.tangential, out)?;
    sections::section_ed(&mut md, &r.ed_targets, &r.ed_monitor, r.ed_grains, out)?;
    sections::section_moduli(&mut md, &r.moduli, r.fcc_cells, out)?;
    let _ = writeln!(md, "## Cost\n\n| map | wall (s) |\n|---|---|");
    for (k, v) in &r.wall_seconds {
        let _ = writeln!(md, "| {k} | {v:.1} |");
    }
    Ok(md)
}

/// `STABILITY.md` and the charts of `r` in `out` (created if missing).
pub fn write(r: &StabilityResults, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|source| crate::ReportError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let md = render(r, out)?;
    granpack_io::write_atomic(&out.join("STABILITY.md"), md.as_bytes())?;
    Ok(())
}

/// The raw results in `dir` (its `stability.json`).
pub fn read(dir: &Path) -> Result<StabilityResults> {
    Ok(granpack_io::read_json(&dir.join(RESULTS_FILE))?)
}
