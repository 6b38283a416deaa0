//! `granpack hard-spheres`: grow a monodisperse hard-sphere gas to Φ, run it, and compare its
//! collision-virial pressure with Carnahan–Starling.

use crate::UsageError;
use anyhow::Context;
use granpack_core::ParamError;
use granpack_ed::carnahan_starling;
use granpack_protocol::{hard_spheres, hard_spheres_min_grains};
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `granpack hard-spheres`.
#[derive(clap::Args, Debug)]
pub struct HardSpheresArgs {
    /// Number of grains N (≥ 2).
    #[arg(long, allow_negative_numbers = true)]
    pub grains: i64,
    /// Target packing fraction Φ, in (0, 0.74).
    #[arg(long, allow_negative_numbers = true)]
    pub phi: f64,
    /// Mean collisions per grain K (≥ 0) of the measured run after growth.
    #[arg(long, allow_negative_numbers = true)]
    pub collisions_per_grain: f64,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory for hard-spheres.json (created if missing; locked while the run lasts).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

fn validate(args: &HardSpheresArgs) -> Result<usize, ParamError> {
    if args.grains < 2 {
        return Err(ParamError::new("grains", args.grains, "≥ 2"));
    }
    if !(args.phi.is_finite() && args.phi > 0.0 && args.phi < 0.74) {
        return Err(ParamError::new("phi", args.phi, "(0, 0.74)"));
    }
    if !(args.collisions_per_grain.is_finite() && args.collisions_per_grain >= 0.0) {
        return Err(ParamError::new(
            "collisions-per-grain",
            args.collisions_per_grain,
            "finite and ≥ 0",
        ));
    }
    // The periodic cell must exceed two diameters: N (π/6) / Φ > 8.
    let n_min = hard_spheres_min_grains(args.phi) as i64;
    if args.grains < n_min {
        return Err(ParamError::new(
            "grains",
            args.grains,
            format!("≥ {n_min} at phi = {}", args.phi),
        ));
    }
    Ok(args.grains as usize)
}

/// Run `granpack hard-spheres`: grow N grains (diameter 1 mm, glass density) to Φ by
/// Lubachevsky–Stillinger growth, run K collisions per grain, print the JSON summary and write
/// it to `DIR/hard-spheres.json` when `--out DIR` is given. Bad input is a
/// [`granpack_core::ParamError`] (exit status 2).
pub fn run(args: &HardSpheresArgs) -> anyhow::Result<()> {
    let n = validate(args).map_err(anyhow::Error::from)?;
    // Create and lock the output directory before the run, so that an unwritable or busy
    // directory is refused at once (exit status 2) rather than after the collisions.
    let _lock = match &args.out {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| {
                UsageError(format!(
                    "--out {}: cannot create directory: {e}",
                    dir.display()
                ))
            })?;
            Some(granpack_io::lock_dir(dir)?)
        }
        None => None,
    };
    let wall = Instant::now();
    let (gas, run) = hard_spheres(n, args.phi, args.collisions_per_grain, args.seed)
        .context("running the hard-sphere gas")?;
    let r = &run.report;
    let z_cs = carnahan_starling(args.phi);
    let finite = |x: f64| {
        if x.is_finite() {
            serde_json::json!(x)
        } else {
            serde_json::Value::Null
        }
    };
    let summary = serde_json::json!({
        "grains": n,
        "seed": args.seed,
        "packing_fraction": r.packing_fraction,
        "collisions": r.collisions,
        "collisions_per_grain": r.collisions_per_grain,
        "collisions_per_second": finite(r.collisions as f64 / r.wall_seconds),
        "reduced_pressure": finite(r.reduced_pressure),
        "carnahan_starling": z_cs,
        "relative_deviation": finite(r.reduced_pressure / z_cs - 1.0),
        "mean_free_time": finite(r.mean_free_time),
        "kt": r.kt,
        "kinetic_energy": r.kinetic_energy,
        "momentum": [r.momentum.x, r.momentum.y, r.momentum.z],
        "growth_collisions": gas.report.collisions,
        "growth_wall_seconds": gas.report.wall_seconds,
        "run_wall_seconds": r.wall_seconds,
        "wall_seconds": wall.elapsed().as_secs_f64(),
    });
    let text = serde_json::to_string_pretty(&summary)?;
    println!("{text}");
    if let Some(dir) = &args.out {
        granpack_io::write_atomic(&dir.join("hard-spheres.json"), (text + "\n").as_bytes())?;
    }
    Ok(())
}
