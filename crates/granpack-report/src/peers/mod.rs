//! The report of the comparison of granpack with LAMMPS (`cargo xtask bench-peers`,
//! `docs/bench-peers.md`): the rows each compared state gives, the tolerances, and the markdown
//! tables. The runs are `granpack_studies::peers`.

#[cfg(test)]
mod golden;
mod tables;

pub use tables::{build_table, moving_summary_line, moving_table, render, summary_line};

use granpack_md::LeverArm;
use granpack_protocol::jammed::JammedReport;

/// Largest per-grain force difference at the start, relative to the mean normal force.
pub const FORCE_TOL: f64 = 1e-9;
/// Largest position difference after the run, relative to the largest displacement of the run,
/// times the stiffness number κ = (Ẽ/P)^(2/3) (tolerance 10/κ: 2.6e-4 at 10 kPa, 5.6e-3 at
/// 1 MPa for glass).
pub const POS_TOL_KAPPA: f64 = 10.0;
/// Round-off tolerance on the moving, sliding state with `--lever-arm lammps`, relative to the
/// largest displacement of the run, for the 99th percentile of the grains' position
/// differences ("near round-off": the two codes do the same physics in different operation
/// orders; the few grains where a difference moves a discontinuity are reported, not held to
/// it, see [`Spread`]).
pub const MOVING_POS_TOL: f64 = 1e-9;

/// The per-grain position differences between two runs, relative to the largest displacement
/// of the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// The 99th percentile (the bulk of the grains).
    pub p99: f64,
    /// The largest.
    pub largest: f64,
    /// Grains above [`MOVING_POS_TOL`].
    pub above: usize,
}

impl Spread {
    /// The spread of the differences `d` (m) relative to `disp` (m); NaN figures if any
    /// difference is NaN or there are none.
    pub fn of(d: &[f64], disp: f64) -> Self {
        let mut r: Vec<f64> = d.iter().map(|x| x / disp).collect();
        if r.is_empty() || r.iter().any(|x| x.is_nan()) {
            return Self {
                p99: f64::NAN,
                largest: f64::NAN,
                above: r.len(),
            };
        }
        r.sort_by(f64::total_cmp);
        let n = r.len();
        Self {
            p99: r[(n * 99 / 100).min(n - 1)],
            largest: r[n - 1],
            above: r.iter().filter(|x| **x > MOVING_POS_TOL).count(),
        }
    }

    /// The 99th percentile, the largest and the count, separated by `sep` (tables and lines).
    pub fn figures(&self, sep: &str) -> String {
        format!(
            "{:.1e}{sep}{:.1e}{sep}{}",
            self.p99, self.largest, self.above
        )
    }
}

/// The median of `v` (NaN if empty).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// The median over runs of the ratio `a[r] / b[r]` of two codes' runs `r` of the same round
/// (adjacent in time, so that the host's slow spells cancel; NaN if there are none).
pub fn paired(a: &[f64], b: &[f64]) -> f64 {
    let ratios: Vec<f64> = a.iter().zip(b).map(|(x, y)| x / y).collect();
    median(&ratios)
}

/// The smallest value of `v` (+∞ if empty).
pub fn min(v: &[f64]) -> f64 {
    v.iter().cloned().fold(f64::INFINITY, f64::min)
}

/// A compared state as the tables show it.
#[derive(Debug, Clone)]
pub struct StateRow {
    /// `N<grains>-P<pressure>`.
    pub label: String,
    /// Where it came from: "cached", "built now", "from FILE", ….
    pub outcome: String,
    /// How the jammed builder made it (none for a state read with `--from` without one).
    pub report: Option<JammedReport>,
    /// Its packing fraction Φ.
    pub packing_fraction: f64,
    /// Its coordination z = 2 N_c / N.
    pub coordination: f64,
}

/// One compared state at rest: agreement, speed and neighbour-rebuild cost.
#[derive(Debug, Clone)]
pub struct PeersRow {
    /// The state's label.
    pub label: String,
    /// Grains.
    pub grains: usize,
    /// Contacts of the imported state.
    pub contacts: usize,
    /// The fixed Δt of both codes (s).
    pub dt: f64,
    /// Steps of each run.
    pub steps: u64,
    /// Largest initial force difference / ⟨F_N⟩.
    pub force_err: f64,
    /// Largest position difference after the run / mean diameter.
    pub pos_err_diam: f64,
    /// Largest position difference after the run / largest displacement.
    pub pos_err_disp: f64,
    /// The position tolerance ([`POS_TOL_KAPPA`]/κ).
    pub pos_tol: f64,
    /// Largest displacement of the run / mean diameter.
    pub max_disp_diam: f64,
    /// Whether the T-thread run ended bit-identical to the 1-thread run.
    pub threads_identical: bool,
    /// µs per grain-step of each 1-thread granpack run.
    pub g1: Vec<f64>,
    /// µs per grain-step of each T-thread granpack run.
    pub gt: Vec<f64>,
    /// µs per grain-step of each LAMMPS run (`Loop time`).
    pub lmp: Vec<f64>,
    /// µs per grain-step of each LAMMPS run on T MPI ranks, in the same rounds (empty: not
    /// run, with one thread or without `mpirun`).
    pub lmp_t: Vec<f64>,
    /// LAMMPS `Pair` µs per grain-step of the fastest run.
    pub lmp_pair_us: f64,
    /// granpack's neighbour rebuilds during the trajectory run.
    pub g_rebuilds: u64,
    /// LAMMPS's neighbour list builds during the trajectory run.
    pub l_rebuilds: u64,
    /// Median ms per `NeighborList::build`.
    pub g_build_ms: BuildTimes,
    /// LAMMPS `Neigh` per build (ms), one value per round.
    pub l_build_ms: Vec<f64>,
    /// LAMMPS's tangential-history transfer per build (ms): the `Modify` excess.
    pub l_history_ms: f64,
}

/// Median wall times (ms) of `NeighborList::build` on one state.
#[derive(Debug, Clone, Copy, Default)]
pub struct BuildTimes {
    /// 1 thread, warm buffers.
    pub warm1: f64,
    /// Mean of the same builds (LAMMPS's `Neigh` per build is a mean too).
    pub warm1_mean: f64,
    /// 1 thread, a new list for every build.
    pub cold1: f64,
    /// T threads, warm.
    pub warm_t: f64,
    /// T threads, cold.
    pub cold_t: f64,
    /// 1 thread, warm, the grains in Morton order.
    pub sorted1: f64,
}

/// One moving-state comparison.
#[derive(Debug, Clone)]
pub struct MovingRow {
    /// The state's label.
    pub label: String,
    /// granpack's lever-arm convention of this run.
    pub lever_arm: LeverArm,
    /// Grains.
    pub grains: usize,
    /// Steps of the run.
    pub steps: u64,
    /// Δt (s).
    pub dt: f64,
    /// Contacts at the Coulomb limit at the end of granpack's run / contacts.
    pub sliding_fraction: f64,
    /// Largest displacement of the run / mean diameter.
    pub max_disp_diam: f64,
    /// Largest position difference / mean diameter.
    pub pos_err_diam: f64,
    /// Position differences to LAMMPS.
    pub pos_err: Spread,
    /// Position differences between granpack's run and the same run on the grains numbered in
    /// reverse order (every force sum in another order): granpack's own round-off divergence.
    pub reorder_err: Spread,
    /// Largest per-grain force difference at the end / mean normal force.
    pub force_err: f64,
}

/// What the report's first paragraph says about the run.
#[derive(Debug, Clone, Default)]
pub struct Header {
    /// The arguments after `cargo xtask bench-peers`, each with a leading space.
    pub command_args: String,
    /// The machine (`granpack_core::cpu::machine`).
    pub machine: String,
    /// Load average before the runs.
    pub load_before: String,
    /// Load average after the runs.
    pub load_after: String,
    /// The LAMMPS binary.
    pub lammps: String,
    /// Its version line.
    pub lammps_version: String,
}

/// The run settings the tables quote.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Threads of the parallel granpack run.
    pub threads: usize,
    /// Timed runs per code.
    pub repeats: usize,
    /// Interleaved rounds of the rebuild timing.
    pub rebuild_rounds: usize,
    /// Steps of the LAMMPS rebuild run.
    pub rebuild_steps: u64,
    /// Only the moving-state agreement was run.
    pub agreement_only: bool,
}

/// Whether the rows meet the tolerances: the first failure, in words.
pub fn check(rows: &[PeersRow], moving_rows: &[MovingRow], threads: usize) -> Result<(), String> {
    for r in moving_rows
        .iter()
        .filter(|r| r.lever_arm == LeverArm::Lammps)
    {
        let p99 = r.pos_err.p99;
        if p99.is_nan() || p99 > MOVING_POS_TOL {
            return Err(format!(
                "{} moving: with the LAMMPS lever arms, the 99th percentile of the grains' position differences is {p99:.1e} of the largest displacement (tolerance {MOVING_POS_TOL:e})",
                r.label
            ));
        }
    }
    for r in rows {
        if r.force_err.is_nan() || r.force_err > FORCE_TOL {
            return Err(format!(
                "{}: forces differ by {:.1e} of <F_N> (tolerance {FORCE_TOL:e})",
                r.label, r.force_err
            ));
        }
        if r.pos_err_disp.is_nan() || r.pos_err_disp > r.pos_tol {
            return Err(format!(
                "{}: positions differ by {:.1e} of the largest displacement (tolerance {:.1e})",
                r.label, r.pos_err_disp, r.pos_tol
            ));
        }
        if !r.threads_identical {
            return Err(format!(
                "{}: the {threads}-thread run is not bit-identical to the 1-thread run",
                r.label
            ));
        }
    }
    Ok(())
}
