//! The report's text pinned on synthetic rows (`tests/golden/bench-peers*.md`, written by the
//! renderer in xtask before it moved here): the moved renderer gives the same bytes.

use super::*;
use granpack_md::Residuals;

fn residuals(k: f64) -> Residuals {
    Residuals {
        force: 1.25e-5 * k,
        torque: 2e-6 * k,
        stress: 3.5e-6 * k,
        kinetic: 4.75e-9 * k,
        rotational_kinetic: 1e-10 * k,
    }
}

fn report(tiles: usize) -> JammedReport {
    JammedReport {
        key: "N4000-P1e4-s1".into(),
        gas_packing_fraction: 0.58312,
        gas_reduced_pressure: 31.5,
        gas_collisions_per_grain: 812.0,
        gas_seconds: 3.25,
        compress_steps: 120345,
        compress_seconds: 45.678,
        friction_steps: 5400,
        friction_seconds: 2.25,
        total_seconds: 51.05,
        cpu_seconds: 50.95,
        packing_fraction: 0.637812,
        pressure: 1.0002e4,
        contacts: 12000,
        coordination: 6.0123,
        backbone_coordination: 6.05789,
        rattler_fraction: 0.01875,
        residuals_frictionless: residuals(1.0),
        residuals: residuals(2.0),
        tiles,
        tile_steps: if tiles > 1 { 2500 } else { 0 },
        tile_seconds: if tiles > 1 { 12.5 } else { 0.0 },
    }
}

/// The states; the third is the 3³ lattice overlapping by 10⁻³ a that the pinned text was
/// made from (Φ = π/6 · (a/(a − h))³ = 0.52517, z = 6).
fn sources() -> Vec<StateRow> {
    let row = |label: &str, outcome: &str, report: Option<JammedReport>| StateRow {
        label: label.into(),
        outcome: outcome.into(),
        report,
        packing_fraction: std::f64::consts::PI / 6.0 / (1.0f64 - 1e-3).powi(3),
        coordination: 6.0,
    };
    vec![
        row("N4000-P1e4", "cached", Some(report(1))),
        row("N32000-P1e4", "built now", Some(report(2))),
        row("N27-P1e4", "from state.ckpt", None),
    ]
}

fn rows() -> Vec<PeersRow> {
    let row = |label: &str, k: f64, identical: bool| PeersRow {
        label: label.into(),
        grains: 4000,
        contacts: 12034,
        dt: 1.2345e-7 * k,
        steps: 300,
        force_err: 3.2e-13 * k,
        pos_err_diam: 1.5e-9 * k,
        pos_err_disp: 2.5e-5 * k,
        pos_tol: 2.6e-4,
        max_disp_diam: 6.1e-5,
        threads_identical: identical,
        g1: vec![0.412 * k, 0.398 * k, 0.405 * k],
        gt: vec![0.231 * k, 0.225 * k, 0.240 * k],
        lmp: vec![0.331, 0.329, 0.345],
        lmp_t: if identical {
            vec![0.181, 0.176, 0.190]
        } else {
            Vec::new()
        },
        lmp_pair_us: 0.2957,
        g_rebuilds: 7,
        l_rebuilds: 8,
        g_build_ms: BuildTimes {
            warm1: 1.234 * k,
            warm1_mean: 1.301 * k,
            cold1: 2.5,
            warm_t: 0.75,
            cold_t: 1.5,
            sorted1: 1.0,
        },
        l_build_ms: vec![2.2, 2.0, 2.4, 2.1],
        l_history_ms: 0.125,
    };
    vec![row("N4000-P1e4", 1.0, true), row("N4000-P1e6", 1.7, false)]
}

fn moving_rows() -> Vec<MovingRow> {
    [LeverArm::Lammps, LeverArm::Consistent]
        .into_iter()
        .enumerate()
        .map(|(k, arm)| MovingRow {
            label: "N4000-P1e4".into(),
            lever_arm: arm,
            grains: 4000,
            steps: 300,
            dt: 1.2345e-7,
            sliding_fraction: 0.4321,
            max_disp_diam: 1.2e-3,
            pos_err_diam: 1e-15 * (1.0 + 1e6 * k as f64),
            pos_err: Spread {
                p99: 4e-13 * (1.0 + 1e6 * k as f64),
                largest: 8e-13 * (1.0 + 1e6 * k as f64),
                above: 3 * k,
            },
            reorder_err: Spread {
                p99: 1e-13,
                largest: 2e-13 * (1.0 + 1e3 * k as f64),
                above: 0,
            },
            force_err: 5e-12,
        })
        .collect()
}

fn rendered(agreement_only: bool) -> String {
    let header = Header {
        command_args: " --grains 4000 --pressures 1e4,1e6".into(),
        machine: "test machine (2 cores)".into(),
        load_before: "1.00 0.50 0.25".into(),
        load_after: "1.10 0.60 0.30".into(),
        lammps: "/usr/bin/lmp".into(),
        lammps_version: "LAMMPS (29 Sep 2021 - Update 2)".into(),
    };
    let settings = Settings {
        threads: 2,
        repeats: 3,
        rebuild_rounds: 3,
        rebuild_steps: 50,
        agreement_only,
    };
    render(&header, &settings, &sources(), &rows(), &moving_rows())
}

#[test]
fn report_text_is_the_pinned_one() {
    crate::assert_golden("bench-peers.md", &rendered(false));
    crate::assert_golden("bench-peers-agreement-only.md", &rendered(true));
    let mut md = String::new();
    build_table(&mut md, &sources());
    crate::assert_golden("bench-peers-build-only.md", &md);
}

#[test]
fn median_and_min() {
    assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
    assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
    assert!(median(&[]).is_nan());
    assert_eq!(min(&[4.0, 1.0, 2.0]), 1.0);
    // Round by round: 4/2, 3/1, 9/3 → median of 2, 3, 3.
    assert_eq!(paired(&[4.0, 3.0, 9.0], &[2.0, 1.0, 3.0]), 3.0);
    assert!(paired(&[], &[]).is_nan());
}

#[test]
fn the_tolerances_pass_the_good_rows_and_name_the_first_bad_one() {
    let mut good = rows();
    good[1].threads_identical = true;
    let moving = moving_rows();
    assert_eq!(check(&good, &moving, 2), Ok(()));
    let e = check(&rows(), &moving, 2).unwrap_err();
    assert!(
        e.contains("N4000-P1e6") && e.contains("bit-identical"),
        "{e}"
    );
    let mut far = good.clone();
    far[0].pos_err_disp = 2.0 * far[0].pos_tol;
    assert!(
        check(&far, &moving, 2)
            .unwrap_err()
            .contains("positions differ")
    );
    let mut nan = good.clone();
    nan[0].force_err = f64::NAN;
    assert!(
        check(&nan, &moving, 2)
            .unwrap_err()
            .contains("forces differ")
    );
    // The bulk is held to round-off, not the few grains where a discontinuity moved.
    let mut slid = moving.clone();
    slid[0].pos_err.p99 = 1.1e-9;
    let e = check(&good, &slid, 2).unwrap_err();
    assert!(
        e.contains("LAMMPS lever arms") && e.contains("1.1e-9"),
        "{e}"
    );
    let mut tail = moving.clone();
    tail[0].pos_err.largest = 1e-6;
    tail[0].pos_err.above = 20;
    assert_eq!(check(&good, &tail, 2), Ok(()));
    let mut nan = moving.clone();
    nan[0].pos_err.p99 = f64::NAN;
    assert!(check(&good, &nan, 2).is_err());
    // The default lever arm is not held to the round-off tolerance.
    let mut loose = moving;
    loose[1].pos_err.p99 = 1e-3;
    assert_eq!(check(&good, &loose, 2), Ok(()));
}

#[test]
fn spread_takes_the_99th_percentile_the_largest_and_counts_above_the_tolerance() {
    // 200 grains: 197 at 1e-12, three far ones; relative to a displacement of 2.
    let mut d = vec![2e-12; 197];
    d.extend([4e-9, 1e-6, 2e-9 * 0.4]);
    let s = Spread::of(&d, 2.0);
    assert_eq!(s.largest, 5e-7);
    assert_eq!(s.above, 2);
    assert_eq!(s.p99, 2e-9);
    assert!(Spread::of(&[1.0, f64::NAN], 1.0).p99.is_nan());
    assert!(Spread::of(&[], 1.0).largest.is_nan());
}
