//! The report on synthetic results: the boundaries it states, and the JSON round trip of the
//! values a refused or unstable run leaves (NaN, ±∞).

use super::*;

fn dt(c: f64, zeta: f64, drift: f64, stop: &str) -> DtPoint {
    DtPoint {
        c,
        zeta,
        drift,
        rise: drift,
        stop: stop.into(),
        detail: if stop == "instability" {
            "energy exploded".into()
        } else {
            String::new()
        },
        steps: 100,
    }
}

fn cell(mass_factor: f64, max_inertia: f64, overshoot: f64, stop: &str) -> CellPoint {
    CellPoint {
        mass_factor,
        max_inertia,
        overshoot,
        final_error: 1e-3,
        crossings: 1,
        rise_time: 0.5,
        stop: stop.into(),
        steps: 10,
        series: vec![(0.0, 1.0), (1.0, f64::INFINITY)],
    }
}

fn results() -> StabilityResults {
    StabilityResults {
        command: "stability --out x".into(),
        build: "dev".into(),
        ed_grains: 50,
        fcc_cells: 2,
        dt: vec![
            dt(0.02, 0.0, 8e-3, "steps_done"),
            dt(0.1, 0.0, 8.5e-3, "steps_done"),
            dt(0.5, 0.0, 0.3, "steps_done"),
            dt(0.6, 0.0, f64::INFINITY, "instability"),
            dt(0.02, 0.98, 1e-17, "steps_done"),
            dt(0.1, 0.98, 2e-4, "steps_done"),
            dt(0.5, 0.98, 0.05, "instability"),
            dt(0.6, 0.98, f64::INFINITY, "instability"),
        ],
        cell: vec![
            cell(1e-7, 1e-4, f64::NAN, "refused"),
            cell(1e-2, 1e-4, 0.001, "steps_done"),
            cell(1.0, 1e-4, 0.02, "steps_done"),
        ],
        cell_max_inertia: vec![1e-4],
        tangential: vec![
            LoopPoint {
                amplitude: 0.1,
                plain: 2e-5,
                consistent: -1e-6,
            },
            LoopPoint {
                amplitude: 0.3,
                plain: 4e-4,
                consistent: -3e-5,
            },
        ],
        ed_targets: vec![],
        ed_monitor: vec![],
        moduli: vec![],
        wall_seconds: vec![("total".into(), 1.25)],
    }
}

#[test]
fn the_report_states_the_boundaries_of_the_runs() {
    let dir = tempfile::tempdir().unwrap();
    let md = render(&results(), dir.path()).unwrap();
    assert!(md.contains("Produced by `cargo xtask stability --out x` (dev build)"));
    // ζ = 0: the error is the departure from the smallest c_Δt's drift; 0.5 is silent garbage.
    assert!(md.contains(
        "- ζ = 0: largest c_Δt with energy error < 10⁻³ (as departure from the c_Δt = 0.02 value"
    ));
    assert!(md.contains("whatever Δt): **0.1**; smallest c_Δt stopped as `Instability`: **0.6** (\"energy exploded\" after 100 steps); runs that finished with an energy error > 10 % without a stop (silent garbage): 0.5."), "{md}");
    assert!(md.contains("- ζ = 0.98: largest c_Δt with energy error < 10⁻³: **0.1**; smallest c_Δt stopped as `Instability`: **0.5**"), "{md}");
    assert!(md.contains("- I_max = 1e-4: largest mass factor with overshoot < 1 %: 1e-2; smallest with overshoot ≥ 1 %: 1e0; refused at validation"), "{md}");
    assert!(
        md.contains("): 1e-7; stopped as Instability at mass factors: none."),
        "{md}"
    );
    assert!(md.contains("smallest created/E_N = 2.000e-5"), "{md}");
    assert!(
        md.contains("largest value -1.000e-6, i.e. it dissipates"),
        "{md}"
    );
    assert!(md.contains("| total | 1.2 |"), "{md}");
    for svg in [
        "dt",
        "cell",
        "cell_series",
        "tangential",
        "ed",
        "ed_gap",
        "moduli",
    ] {
        assert!(dir.path().join(format!("{svg}.svg")).is_file(), "{svg}.svg");
    }
}

#[test]
fn non_finite_values_survive_the_json_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    granpack_io::write_json(&dir.path().join(RESULTS_FILE), &results()).unwrap();
    let text = std::fs::read_to_string(dir.path().join(RESULTS_FILE)).unwrap();
    assert!(text.contains("\"inf\"") && text.contains("\"NaN\""));
    let back = read(dir.path()).unwrap();
    assert_eq!(back.dt[3].drift, f64::INFINITY);
    assert!(back.cell[0].overshoot.is_nan());
    assert_eq!(back.cell[0].series[1], (1.0, f64::INFINITY));
    assert_eq!(back.dt[1].drift, 8.5e-3);
    // Files written before: non-finite values as null read as NaN; other text is refused.
    let old = text.replacen("\"inf\"", "null", 1);
    std::fs::write(dir.path().join(RESULTS_FILE), old).unwrap();
    assert!(read(dir.path()).unwrap().dt[3].drift.is_nan());
    let bad = text.replacen("\"inf\"", "\"big\"", 1);
    std::fs::write(dir.path().join(RESULTS_FILE), bad).unwrap();
    assert!(read(dir.path()).is_err());
}

#[test]
fn results_without_a_damped_run_get_dashes_not_a_panic() {
    let mut r = results();
    let c = r.dt.iter().find(|p| p.zeta == 0.0).unwrap().c;
    r.dt.retain(|p| !(p.zeta == 0.98 && p.c == c));
    let dir = tempfile::tempdir().unwrap();
    let md = render(&r, dir.path()).unwrap();
    assert!(md.contains(&format!("| {c} | ")), "{md}");
    assert!(md.contains("| — | — |"), "{md}");
}
