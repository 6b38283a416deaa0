//! The runs of the comparison of granpack with LAMMPS (`cargo xtask bench-peers`) on the same
//! jammed periodic state; the report is `granpack_report::peers`.
//!
//! For each (N, P): take the jammed state of `granpack_protocol::jammed` (event-driven gas near
//! jamming, frictionless compression to P, μ = 0.3; cached in `--states`, built when missing or
//! stale), or a checkpoint given with `--from`. Export it as a LAMMPS data file and rebuild it in
//! granpack from that same file (fresh contacts, as LAMMPS starts), then
//! 1. **forces**: granpack's initial per-grain forces against LAMMPS's `run` setup forces
//!    (damping off, no tangential history, so both are pure Hertz normal sums); largest
//!    difference relative to the mean normal force ⟨F_N⟩, tolerance `granpack_report::peers::FORCE_TOL`;
//! 2. **trajectory**: `--steps` steps from the same start in both codes, damping off, the same
//!    fixed Δt (granpack's own Δt rule on the imported state), μ = 0.3,
//!    `mindlin_rescale/force`; the largest position difference relative to the mean diameter
//!    and to the largest displacement of the run, tolerance `POS_TOL_KAPPA`/κ of the latter
//!    (κ = (Ẽ/P)^(2/3) the stiffness number: the lever-arm difference below is O(h/R) ~ 1/κ,
//!    so an agreement within 10/κ is the agreement of equal physics);
//! 3. **speed**: the same `--steps` steps, `--repeats` times each from the same start,
//!    interleaved (granpack 1 thread, granpack `--threads` threads, LAMMPS), so that the load
//!    of a shared machine hits all three alike. granpack is timed in this process exactly as
//!    `granpack step` does it (release build, fixed cell, `fixed_time_step`, serial force loop
//!    with `parallel_threshold = usize::MAX` on 1 thread, a rayon pool of T threads with
//!    `parallel_threshold = 0` otherwise, `Simulation::run_steps`, no equilibrium checks);
//!    LAMMPS by its own `Loop time` (startup, `read_data` and setup excluded), one process,
//!    `OMP_NUM_THREADS=1`. The 1- and T-thread granpack runs must end bit-identical;
//! 4. **neighbour rebuild**: `--rebuild-rounds` interleaved rounds, each: granpack's
//!    `NeighborList::build` timed directly on the imported state's cell, positions and radii
//!    (skin = `skin_fraction` × mean diameter, as the driver uses), many builds from warm
//!    buffers (the same list rebuilt) and from cold (a new list each time), on 1 and `--threads`
//!    threads, and warm on the same grains renumbered in spatial Morton order
//!    (`Simulation::sort_spatially`, as LAMMPS sorts its atoms); then one LAMMPS run of
//!    `--rebuild-steps` steps with `neigh_modify every 1 check no` (a rebuild every step), whose
//!    `Neigh` time of the timing breakdown divided by its `Neighbor list builds` is the cost of
//!    one build. The table shows medians over all builds (granpack) and over the rounds
//!    (LAMMPS). Rebuilds are also counted in the timed runs.
//!
//! LAMMPS setup: `units si`, `atom_style sphere`, `pair_style granular`,
//! `pair_coeff * * hertz/material E 0 ν tangential mindlin_rescale/force NULL 0 μ damping
//! viscoelastic` (normal damping coefficient 0, no tangential damping), `fix nve/sphere`,
//! `neighbor <granpack skin> bin`, `neigh_modify delay 0 every 1 check yes`.
//!
//! **Lever arm.** granpack's contact point is by default at `R − h/2` from each centre for both
//! the torque and the contact-point velocity. LAMMPS (checked in the 2021 source of `pair
//! granular`) uses `R − h/2` for the torque but the full radii `R_i, R_j` in the relative
//! rotational velocity (`wr = radi ω_i + radj ω_j`). The difference is `O(h/R) ≈ 1/κ` in the
//! rotational part of the tangential increments; in the comparison at rest above its effect on
//! the trajectory is part of the reported position difference. The comparison on a moving,
//! sliding state ([`moving`]) runs granpack with `LeverArm::Lammps` (LAMMPS's arms) and with the
//! default, and with `--agreement-only` only that comparison runs.

mod error;
pub mod lammps;
pub mod moving;
pub mod runs;

pub use error::PeersError;
pub use lammps::{LammpsLog, find_lmp, lammps_version, parse_log, read_frames, run_lammps};
pub use moving::compare_moving;
pub use runs::{cached_jammed, compare, load_states};

use granpack_md::Simulation;
use granpack_protocol::jammed::JammedReport;
use granpack_report::peers::StateRow;
use std::path::PathBuf;

/// The comparison: which states, how long and how often each code runs.
#[derive(Debug, Clone, PartialEq)]
pub struct PeersPlan {
    /// Grain counts of the jammed states (default: 4000 and 32000).
    pub grains: Vec<usize>,
    /// Pressures of the jammed states, Pa (default: 10⁴ and 10⁶).
    pub pressures: Vec<f64>,
    /// Seed of the jammed states (default: 1).
    pub seed: u64,
    /// Checkpoints to compare instead of the jammed states (default: none).
    pub from: Vec<PathBuf>,
    /// MD steps of each run, in each code (default: 300).
    pub steps: u64,
    /// Timed runs per code, from the same start (default: 3).
    pub repeats: usize,
    /// Threads of the parallel granpack run (default: 2).
    pub threads: usize,
    /// Steps of the LAMMPS run that rebuilds its neighbour list every step (default: 50).
    pub rebuild_steps: u64,
    /// Interleaved rounds of the rebuild timing (default: 3).
    pub rebuild_rounds: usize,
    /// States of N grains are built as k×k×k copies of a state of N/k³ grains when N/k³ equals
    /// this; 0: always build directly (default: 4000).
    pub tile_base: usize,
    /// Directory of the cached jammed states (default: `target/bench-states`).
    pub states: PathBuf,
    /// Working directory of the exported states and LAMMPS runs (default: `target/bench-peers`).
    pub work: PathBuf,
}

impl Default for PeersPlan {
    fn default() -> Self {
        PeersPlan {
            grains: vec![4000, 32000],
            pressures: vec![1e4, 1e6],
            seed: 1,
            from: Vec::new(),
            steps: 300,
            repeats: 3,
            threads: 2,
            rebuild_steps: 50,
            rebuild_rounds: 3,
            tile_base: 4000,
            states: PathBuf::from("target/bench-states"),
            work: PathBuf::from("target/bench-peers"),
        }
    }
}

impl PeersPlan {
    /// Refuse counts of zero.
    pub fn validate(&self) -> Result<(), PeersError> {
        for (field, v) in [
            ("repeats", self.repeats as u64),
            ("steps", self.steps),
            ("threads", self.threads as u64),
        ] {
            if v == 0 {
                return Err(PeersError::Plan {
                    field,
                    value: v.to_string(),
                    allowed: "≥ 1",
                });
            }
        }
        Ok(())
    }
}

/// A state to compare and where it came from.
pub struct State {
    /// `N<grains>-P<pressure>`.
    pub label: String,
    /// The state.
    pub sim: Simulation,
    /// How the jammed builder made it, when it did.
    pub report: Option<JammedReport>,
    /// "cached", "built now", "from FILE", ….
    pub outcome: String,
}

impl State {
    /// The state as the report's tables show it.
    pub fn row(&self) -> StateRow {
        StateRow {
            label: self.label.clone(),
            outcome: self.outcome.clone(),
            report: self.report.clone(),
            packing_fraction: self.sim.packing_fraction(),
            coordination: 2.0 * self.sim.contact_count() as f64 / self.sim.grains().len() as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// The end of a real LAMMPS 29 Sep 2021 log (`log.timed1` of N4000-P1e4).
    const LOG: &str = "\
Loop time of 0.395384 on 1 procs for 300 steps with 4000 atoms

99.9% CPU use with 1 MPI tasks x 1 OpenMP threads

MPI task timing breakdown:
Section |  min time  |  avg time  |  max time  |%varavg| %total
---------------------------------------------------------------
Pair    | 0.35488    | 0.35488    | 0.35488    |   0.0 | 89.76
Neigh   | 0          | 0          | 0          |   0.0 |  0.00
Comm    | 0.017263   | 0.017263   | 0.017263   |   0.0 |  4.37
Output  | 6.0496e-05 | 6.0496e-05 | 6.0496e-05 |   0.0 |  0.02
Modify  | 0.017423   | 0.017423   | 0.017423   |   0.0 |  4.41
Other   |            | 0.005756   |            |       |  1.46

Total # of neighbors = 16133
Ave neighs/atom = 4.0332500
Neighbor list builds = 7
Dangerous builds = 0
";

    #[test]
    fn lammps_log_timings_are_read() {
        let l = parse_log(LOG).unwrap();
        assert_eq!(l.loop_s, 0.395384);
        assert_eq!(l.pair_s, 0.35488);
        assert_eq!(l.neigh_s, 0.0);
        assert_eq!(l.modify_s, 0.017423);
        assert_eq!(l.builds, 7);
        assert!(parse_log("Loop time of 1 on 1 procs").is_none());
    }

    #[test]
    fn lammps_dump_frames_are_read_in_the_order_of_the_labels() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.dump");
        let frame = |step: u32, a: f64| {
            format!(
                "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp pp\n0 1\n0 1\n0 1\n\
                 ITEM: ATOMS id x y z fx fy fz\n2 {a} 0.5 0.25 1 2 3\n1 0.125 0.5 0.75 -1 -2 -3\n"
            )
        };
        std::fs::write(&path, frame(0, 0.5) + &frame(300, 0.625)).unwrap();
        let f = read_frames(&path, &[0, 1]).unwrap();
        assert_eq!(f.len(), 2);
        assert_eq!(f[0].0[0], DVec3::new(0.125, 0.5, 0.75));
        assert_eq!(f[0].1[1], DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(f[1].0[1].x, 0.625);
        // Grain 0 labelled 1 (atom id 2), grain 1 labelled 0 (atom id 1).
        let g = read_frames(&path, &[1, 0]).unwrap();
        assert_eq!(g[0].0[1], DVec3::new(0.125, 0.5, 0.75));
        assert_eq!(g[1].0[0].x, 0.625);
        let e = read_frames(&path, &[0, 2]).unwrap_err().to_string();
        assert!(e.contains("atom id 3 missing"), "{e}");
        // A truncated frame is an error, not a panic.
        std::fs::write(&path, "ITEM: NUMBER OF ATOMS\n5\nITEM: BOX\n").unwrap();
        assert!(matches!(
            read_frames(&path, &[0]),
            Err(PeersError::Lammps(_))
        ));
    }
}
