//! `PEERS.md`: the tables of the comparison, the machine description and the final write.

use super::*;

pub(crate) fn build_table(md: &mut String, states: &[Source]) {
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

/// The moving-state table (see [`moving`]).
pub(crate) fn moving_table(md: &mut String, rows: &[moving::MovingRow]) {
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
pub(crate) fn finish(
    args: &Args,
    md: &str,
    rows: &[Row],
    moving_rows: &[moving::MovingRow],
) -> Result<()> {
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
