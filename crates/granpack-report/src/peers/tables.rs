//! The report's text: its header, the tables of the states, the agreement, the speed and the
//! neighbour rebuild, and the one-line summaries printed as each state finishes.

use super::{
    FORCE_TOL, Header, MOVING_POS_TOL, MovingRow, POS_TOL_KAPPA, PeersRow, Settings, StateRow,
    median, min, paired,
};
use std::fmt::Write as _;

/// The table of the states (how each was built, what it is).
pub fn build_table(md: &mut String, states: &[StateRow]) {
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
                    s.label, s.outcome, s.packing_fraction, s.coordination
                );
            }
        }
    }
}

/// The moving-state table (`granpack_studies::peers::moving`).
pub fn moving_table(md: &mut String, rows: &[MovingRow]) {
    md.push_str("## Agreement on a moving, sliding state (same exported start, damping off)\n\n");
    let _ = write!(
        md,
        "The state above with random velocities and spins (each grain moves by about three mean overlaps over the run), exported with them and stepped by both codes; granpack with `--lever-arm lammps` (the radii in the contact-point velocity, as `pair granular`) and with its default `consistent` (`R − h/2`). Position differences relative to the largest displacement: the 99th percentile of the grains (held to {MOVING_POS_TOL:e} with the LAMMPS lever arms), the largest, and the grains above {MOVING_POS_TOL:e}; \"granpack reordered\" is granpack's own divergence, its run against the same run on the grains numbered in reverse order (every force sum in another order, the same physics): where a round-off difference moves a discontinuity (a contact closing a step earlier, a sliding one sticking), a few grains differ by more, in granpack's own runs as against LAMMPS. See `crates/granpack-studies/src/peers/moving.rs`.\n\n"
    );
    md.push_str("| state | granpack lever arm | N | Δt (s) | steps | sliding contacts at the end | max position diff / a | position diff: 99th pct | largest | grains above | granpack reordered: 99th pct | largest | grains above | max force diff at the end / ⟨F_N⟩ | max displacement / a |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3e} | {} | {:.1} % | {:.1e} | {} | {} | {:.1e} | {:.1e} |",
            r.label,
            r.lever_arm.name(),
            r.grains,
            r.dt,
            r.steps,
            100.0 * r.sliding_fraction,
            r.pos_err_diam,
            r.pos_err.figures(" | "),
            r.reorder_err.figures(" | "),
            r.force_err,
            r.max_disp_diam
        );
    }
    md.push('\n');
}

/// The report (`docs/bench-peers.md`) of the compared states.
pub fn render(
    h: &Header,
    args: &Settings,
    states: &[StateRow],
    rows: &[PeersRow],
    moving_rows: &[MovingRow],
) -> String {
    let t = args.threads;
    let mut md = String::from("# granpack against LAMMPS (`cargo xtask bench-peers`)\n\n");
    let _ = writeln!(
        md,
        "Command: `cargo xtask bench-peers{}` (release build). Machine: {}; load average (1, 5, 15 min) {} before, {} after \
         (a shared machine: compare the ratios, measured in the same run, more than the absolute times). \
         LAMMPS: `{}` ({}), one process, `OMP_NUM_THREADS=1` (and, for the T-rank column, `mpirun -np T --bind-to none`, one domain per rank, in the same rounds). See `crates/granpack-studies/src/peers/mod.rs` for the setup and the lever-arm note.\n",
        h.command_args, h.machine, h.load_before, h.load_after, h.lammps, h.lammps_version
    );
    md.push_str("## States (`granpack_protocol::jammed`)\n\n");
    build_table(&mut md, states);
    md.push_str("\nBuild times (wall, and CPU of the single build thread) are those measured when the state was built, also when it now comes from the cache; for tiled states they include the build of the copied state. Gas, frictionless and z* columns of a tiled state are those of the copied state. Residuals in reduced units (force / a²P, stress / P, kinetic / (P a³) per grain), frictional rattler rule.\n\n");
    moving_table(&mut md, moving_rows);
    if args.agreement_only {
        return md;
    }
    md.push_str("## Agreement (same exported start, damping off)\n\n");
    md.push_str("| state | N | contacts | Δt (s) | steps | max force diff / ⟨F_N⟩ | max position diff / a | / max displacement | tolerance (10/κ) | max displacement / a |\n");
    md.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {:.3e} | {} | {:.1e} | {:.1e} | {:.1e} | {:.1e} | {:.1e} |",
            r.label,
            r.grains,
            r.contacts,
            r.dt,
            r.steps,
            r.force_err,
            r.pos_err_diam,
            r.pos_err_disp,
            r.pos_tol,
            r.max_disp_diam
        );
    }
    let _ = writeln!(
        md,
        "\nTolerances: force difference ≤ {FORCE_TOL:e} of ⟨F_N⟩; position difference ≤ {POS_TOL_KAPPA}/κ of the largest displacement \
         (κ = (Ẽ/P)^(2/3); the lever-arm difference in the tangential velocity, O(h/R) ~ 1/κ, is part of it).\n"
    );
    let _ = writeln!(
        md,
        "## Speed (µs per grain-step; best of {} runs, median in brackets; ratios: of the best runs, and in brackets the median of the ratios of the runs of one round, which run one after the other)\n",
        args.repeats
    );
    let _ = writeln!(
        md,
        "| state | granpack 1 thread | LAMMPS 1 thread | LAMMPS / granpack | LAMMPS `Pair` (fastest run) | granpack {t} threads | speed-up {t} / 1 | {t}-thread run bit-identical | LAMMPS {t} MPI ranks | LAMMPS speed-up {t} / 1 | LAMMPS / granpack, {t} each |"
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        // LAMMPS on T ranks: time, its speed-up and its ratio to granpack on T threads.
        let ranks = if r.lmp_t.is_empty() {
            "– | – | –".to_string()
        } else {
            format!(
                "{:.3} ({:.3}) | {:.2} ({:.2}) | {:.2} ({:.2})",
                min(&r.lmp_t),
                median(&r.lmp_t),
                min(&r.lmp) / min(&r.lmp_t),
                paired(&r.lmp, &r.lmp_t),
                min(&r.lmp_t) / min(&r.gt),
                paired(&r.lmp_t, &r.gt),
            )
        };
        let _ = writeln!(
            md,
            "| {} | {:.3} ({:.3}) | {:.3} ({:.3}) | {:.2} ({:.2}) | {:.3} | {:.3} ({:.3}) | {:.2} ({:.2}) | {} | {ranks} |",
            r.label,
            min(&r.g1),
            median(&r.g1),
            min(&r.lmp),
            median(&r.lmp),
            min(&r.lmp) / min(&r.g1),
            paired(&r.lmp, &r.g1),
            r.lmp_pair_us,
            min(&r.gt),
            median(&r.gt),
            min(&r.g1) / min(&r.gt),
            paired(&r.g1, &r.gt),
            if r.threads_identical { "yes" } else { "NO" }
        );
    }
    md.push_str("\n## Neighbour rebuild (ms per build)\n\n");
    let _ = writeln!(
        md,
        "| state | granpack 1 thread, warm | (mean) | cold | granpack {t} threads, warm | cold | speed-up {t} / 1 (warm) | granpack 1 thread, Morton order, warm | LAMMPS 1 thread (`Neigh`) | LAMMPS / granpack (1 thread: warm; warm mean; cold; Morton) | LAMMPS history transfer (`Modify` excess) | rebuilds in the timed run: granpack | LAMMPS |"
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let b = r.g_build_ms;
        let l = median(&r.l_build_ms);
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {:.3} | {:.3} | {:.2}; {:.2}; {:.2}; {:.2} | {:.3} | {} | {} |",
            r.label,
            b.warm1,
            b.warm1_mean,
            b.cold1,
            b.warm_t,
            b.cold_t,
            b.warm1 / b.warm_t,
            b.sorted1,
            l,
            l / b.warm1,
            l / b.warm1_mean,
            l / b.cold1,
            l / b.sorted1,
            r.l_history_ms,
            r.g_rebuilds,
            r.l_rebuilds
        );
    }
    let _ = writeln!(
        md,
        "\ngranpack: `NeighborList::build` timed directly on the imported state (its cell, positions and radii, skin = `skin_fraction` × mean diameter), \
         median of all builds of {} interleaved rounds (and, for 1 thread warm, their mean: LAMMPS's figure is a mean, which a loaded machine \
         inflates more than a median); warm: the same list rebuilt (buffers kept, as in a run), cold: a new list for every build \
         (allocation and first touch of every buffer included); {t} threads: the parallel build on a {t}-thread pool (bit-identical output); \
         Morton order: the same grains renumbered by `Simulation::sort_spatially` (LAMMPS sorts its atoms spatially too, `atom_modify sort`, at setup). \
         LAMMPS: `Neigh` time / `Neighbor list builds` of a {}-step run with `neigh_modify every 1 check no`, one run per round, median of the rounds \
         (binning and the half list with newton on, `pair granular` with history); the tangential histories are carried over by `fix neigh/history` \
         outside `Neigh`, estimated as the excess `Modify` time per build over the timed run (which has the same `fix nve/sphere` cost).",
        args.rebuild_rounds.max(1),
        args.rebuild_steps
    );
    md
}

/// The line printed when a moving-state comparison finishes.
pub fn moving_summary_line(r: &MovingRow) -> String {
    format!(
        "{} moving, lever arm {}: N={} dt={:.3e}s steps={}: sliding {:.1}% of contacts; positions diff {:.1e} a; of the largest displacement {:.1e} a: 99th percentile, largest, grains above {MOVING_POS_TOL:e}: {} (granpack reordered: {}); forces diff {:.1e} of <F_N>",
        r.label,
        r.lever_arm.name(),
        r.grains,
        r.dt,
        r.steps,
        100.0 * r.sliding_fraction,
        r.pos_err_diam,
        r.max_disp_diam,
        r.pos_err.figures(", "),
        r.reorder_err.figures(", "),
        r.force_err
    )
}

/// The line printed when a state's comparison at rest finishes.
pub fn summary_line(r: &PeersRow, threads: usize) -> String {
    format!(
        "{}: N={} contacts={} dt={:.3e}s steps={}: granpack {:.3} (median {:.3}) us/grain-step, LAMMPS {:.3} (median {:.3}), LAMMPS/granpack {:.2}; \
             granpack {}T {:.3} us ({:.2}x){}; rebuild granpack {:.3} ms warm, {:.3} ms cold ({}T {:.3} / {:.3} ms, Morton order {:.3} ms), LAMMPS {:.3} ms; rebuilds in the run granpack {} LAMMPS {}; \
             force diff {:.1e} of <F_N>; positions diff {:.1e} a ({:.1e} of the largest displacement {:.1e} a)",
        r.label,
        r.grains,
        r.contacts,
        r.dt,
        r.steps,
        min(&r.g1),
        median(&r.g1),
        min(&r.lmp),
        median(&r.lmp),
        min(&r.lmp) / min(&r.g1),
        threads,
        min(&r.gt),
        min(&r.g1) / min(&r.gt),
        if r.threads_identical {
            ", bit-identical"
        } else {
            ", NOT bit-identical"
        },
        r.g_build_ms.warm1,
        r.g_build_ms.cold1,
        threads,
        r.g_build_ms.warm_t,
        r.g_build_ms.cold_t,
        r.g_build_ms.sorted1,
        median(&r.l_build_ms),
        r.g_rebuilds,
        r.l_rebuilds,
        r.force_err,
        r.pos_err_diam,
        r.pos_err_disp,
        r.max_disp_diam
    )
}
