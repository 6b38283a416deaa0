//! The speed-accuracy study (`docs/physics.md` §9): cost against error for each numerical
//! knob, and what "model no more than a scene needs" saves. [`run`] simulates a [`Plan`] into
//! the raw records ([`Raw`], `results.json`); their analysis, charts and `SPEED-ACCURACY.md`
//! are `granpack_report::speed_accuracy`'s.
//!
//! The scenes (all seeded, all built from the code's public APIs):
//! - **N sweep**: protocol A assembled to 10 kPa for each N of [`Plan::sizes`] (default N/2,
//!   N, 2N with N = [`Plan::grains`]) and [`Plan::seeds`] seeds: the finite-size spread of Φ,
//!   z*, B, G against the cost of a sample.
//! - **MD knobs** (I_max, c_Δt, tolerances): the base state (N = [`Plan::grains`], first seed)
//!   goes through a cycle segment 10 kPa → 1 MPa → 10 kPa in steps of √10 (the cycle's
//!   schedule, one equilibrium per pressure) with each knob value, the others at their
//!   defaults; Φ, z*, B, G at 1 MPa and back at 10 kPa are compared with the tightest value of
//!   the sweep. The default segment is also run from the other seeds' base states: half the
//!   seed-to-seed r.m.s. of each quantity is its accuracy target (an error below it is
//!   invisible in an ensemble at that N).
//! - **Rate control of the cycle** ([`RateCap`](granpack_md::RateCap)): the segment with the
//!   cycle's split caps (10⁻⁴ loading, 10⁻⁵ unloading), the cap fixed or proportional with
//!   several bands, judged against the I_max reference. [`Sweeps::Rate`] runs only this sweep
//!   (and the default of every other knob, so that every section keeps its default point).
//! - **Assembly cap**: protocol A assembled with several `assembly_inertia` at N/2.
//! - **Energy drift**: the base configuration, fixed cell, ζ = 0, μ = 0, random velocities
//!   with kinetic = elastic energy, for each c_Δt.
//! - **Moduli solvers**: direct against CG at several tolerances, with and without geometric
//!   terms, on the 1 MPa state of the default segment and on a 10 kPa state of the largest N.
//! - **Model no more than a scene needs**: (a) μ = 0 reduced model on/off, (b) ED gas against
//!   an MD way to the same gas, (c) adaptive Δt against the fixed Δt of the 100 MPa target.
//!
//! Cost is the CPU time of the thread that ran the job (each MD run is serial inside; jobs run
//! side by side on a rayon pool) and MD steps; wall times are recorded too.

pub mod error;
pub mod runs;
mod simulate;

pub use error::{Result, RunError};
pub use granpack_report::speed_accuracy::{Knobs, Raw, SegKey};
pub use simulate::run;

use granpack_md::{EquilibriumTolerances, MdParams};

/// Default N of the base state (chosen by measured cost, see SPEED-ACCURACY.md).
pub const DEFAULT_GRAINS: usize = 500;

/// Which sweeps a run makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sweeps {
    /// Every knob ([`Knobs::full`]).
    #[default]
    Full,
    /// The cycle's rate control only, with the default value of the other knobs
    /// ([`Knobs::rate`]).
    Rate,
    /// A tiny configuration (N ≤ 40, two values per knob ([`Knobs::quick`]), segment to at most
    /// 100 kPa, at most 2 seeds, assembly cap [`QUICK_CAP`](granpack_report::speed_accuracy::QUICK_CAP)):
    /// exercises every code path in seconds; the numbers mean little.
    Quick,
}

/// What a speed-accuracy run simulates. `Default` is the run behind
/// `docs/speed-accuracy/SPEED-ACCURACY.md`.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Grains N of the base state of the knob sweeps (default: [`DEFAULT_GRAINS`] = 500).
    pub grains: usize,
    /// Sizes of the N sweep, each at least 30 (the periodic cell needs more than two cutoffs);
    /// `grains` is always added (default: `None`: N/2, N, 2N; 32 and N with
    /// [`Sweeps::Quick`]).
    pub sizes: Option<Vec<usize>>,
    /// Seeds per size in the N sweep and for the accuracy targets, at least 2 (the targets are
    /// spreads over seeds) (default: 3).
    pub seeds: u64,
    /// First seed; the base state uses it (default: 1).
    pub seed: u64,
    /// Highest pressure of the cycle segment in Pa (default: 10⁶).
    pub p_top: f64,
    /// Worker threads (default: `None`, the available cores).
    pub threads: Option<usize>,
    /// Step budget per equilibrium stage (default: 5 000 000).
    pub max_steps: u64,
    /// Which sweeps (default: [`Sweeps::Full`]).
    pub sweeps: Sweeps,
}

impl Default for Plan {
    fn default() -> Self {
        Self {
            grains: DEFAULT_GRAINS,
            sizes: None,
            seeds: 3,
            seed: 1,
            p_top: 1e6,
            threads: None,
            max_steps: 5_000_000,
            sweeps: Sweeps::Full,
        }
    }
}

/// A plan with what it leaves open decided: N, top pressure, knob values, sizes and seeds.
pub(crate) struct Resolved {
    pub(crate) grains: usize,
    pub(crate) p_top: f64,
    pub(crate) knobs: Knobs,
    pub(crate) sizes: Vec<usize>,
    pub(crate) seeds: u64,
}

impl Plan {
    /// Check the plan as it will run (after [`Sweeps::Quick`]'s limits and the default sizes):
    /// at least 2 seeds and every size at least 30 grains; the error names the field.
    pub fn validate(&self) -> Result<()> {
        self.resolve().map(|_| ())
    }

    pub(crate) fn resolve(&self) -> Result<Resolved> {
        let quick = self.sweeps == Sweeps::Quick;
        let (grains, p_top, knobs) = match self.sweeps {
            Sweeps::Quick => (self.grains.min(40), self.p_top.min(1e5), Knobs::quick()),
            Sweeps::Full => (self.grains, self.p_top, Knobs::full()),
            Sweeps::Rate => (self.grains, self.p_top, Knobs::rate()),
        };
        let mut sizes = self.sizes.clone().unwrap_or_else(|| {
            if quick {
                vec![32, grains]
            } else {
                vec![grains / 2, grains, grains * 2]
            }
        });
        if !sizes.contains(&grains) {
            sizes.push(grains);
        }
        sizes.sort_unstable();
        sizes.dedup();
        let seeds = if quick { self.seeds.min(2) } else { self.seeds };
        if seeds < 2 {
            return Err(RunError::Plan {
                field: "seeds",
                value: seeds.to_string(),
                allowed: "at least 2 (the accuracy targets are spreads over seeds)",
            });
        }
        if let Some(n) = sizes.iter().find(|&&n| n < 30) {
            return Err(RunError::Plan {
                field: "sizes",
                value: n.to_string(),
                allowed: "at least 30 grains each (the periodic cell needs > 2 cutoffs)",
            });
        }
        Ok(Resolved {
            grains,
            p_top,
            knobs,
            sizes,
            seeds,
        })
    }
}

/// Tolerances at force tolerance `t`: torque and stress scaled by the same factor from their
/// defaults, kinetic by its square (its default 10⁻⁸ = (10⁻⁴)²: kinetic energy goes as force²).
pub fn tolerances(t: f64) -> EquilibriumTolerances {
    let d = EquilibriumTolerances::default();
    let scale = t / d.force;
    EquilibriumTolerances {
        force: t,
        torque: d.torque * scale,
        stress: d.stress * scale,
        kinetic: d.kinetic * scale * scale,
    }
}

/// The MD parameters of a segment's knob settings (all else default).
pub fn segment_md(key: &SegKey) -> MdParams {
    MdParams {
        max_inertia: key.inertia,
        time_step_factor: key.dt_factor,
        tolerances: tolerances(key.tolerance),
        rate_cap: key.rate_cap,
        ..MdParams::default()
    }
}

/// The machine of a run, for its records: CPU model, date (UTC) and the commit of the code
/// (with the number of tracked files changed since, when any).
pub fn machine() -> String {
    let cpu = granpack_core::cpu::cpu_model().unwrap_or_else(|| "unknown CPU".into());
    let date = std::process::Command::new("date")
        .arg("-u")
        .arg("+%Y-%m-%d %H:%M UTC")
        .output()
        .ok()
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .and_then(|o| String::from_utf8(o.stdout).ok())
            .map(|s| s.trim().to_string())
    };
    let commit = match git(&["rev-parse", "--short", "HEAD"]) {
        Some(h) => {
            let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
                .map(|s| s.lines().count())
                .unwrap_or(0);
            if dirty > 0 {
                format!(", code at commit {h} + uncommitted changes in {dirty} tracked file(s)")
            } else {
                format!(", code at commit {h}")
            }
        }
        None => String::new(),
    };
    format!("{cpu}, {date}{commit}")
}

#[cfg(test)]
mod tests;
