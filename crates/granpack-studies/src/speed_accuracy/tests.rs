use super::*;
use granpack_report::speed_accuracy::write_report;

/// The whole study on a tiny configuration: every scene, chart and file, in seconds.
#[test]
fn quick_run_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let plan = Plan {
        sweeps: Sweeps::Quick,
        ..Plan::default()
    };
    let raw = run(&plan, "speed-accuracy --quick", &|_| {}).unwrap();
    granpack_io::write_json(&dir.path().join("results.json"), &raw).unwrap();
    write_report(dir.path(), &raw, None).unwrap();
    for f in [
        "SPEED-ACCURACY.md",
        "points.csv",
        "results.json",
        "inertia.svg",
        "time-step.svg",
        "tolerances.svg",
        "assembly.svg",
        "moduli.svg",
        "grains.svg",
    ] {
        let p = dir.path().join(f);
        assert!(p.exists(), "{f} missing");
        assert!(std::fs::metadata(&p).unwrap().len() > 100, "{f} empty");
    }
    assert!(raw.meta.quick && raw.meta.grains <= 40 && raw.meta.p_top <= 1e5);
    assert_eq!(raw.meta.command, "speed-accuracy --quick");
    // (a): the reduced model changes nothing but the cost.
    let a = raw
        .with_without
        .iter()
        .find(|w| w.what.contains("reduced_model"))
        .expect("row (a)");
    assert_eq!(raw.with_without.len(), 3, "{:?}", raw.with_without_failed);
    assert_eq!(a.with.steps, a.without.steps);
    for (name, w, wo) in &a.results {
        assert_eq!(w, wo, "{name}");
    }
    // The redraw path reads what the run wrote and writes the same report.
    let back: Raw = granpack_io::read_json(&dir.path().join("results.json")).unwrap();
    let again = dir.path().join("redrawn");
    std::fs::create_dir(&again).unwrap();
    write_report(&again, &back, None).unwrap();
    let read = |d: &std::path::Path| std::fs::read_to_string(d.join("SPEED-ACCURACY.md")).unwrap();
    assert_eq!(read(&again), read(dir.path()));
}

#[test]
fn a_plan_with_one_seed_or_a_tiny_size_is_refused_naming_the_field() {
    let one_seed = Plan {
        seeds: 1,
        ..Plan::default()
    };
    let e = one_seed.validate().unwrap_err();
    assert!(matches!(e, RunError::Plan { field: "seeds", .. }), "{e}");
    let tiny = Plan {
        sizes: Some(vec![20]),
        ..Plan::default()
    };
    let e = run(&tiny, "", &|_| {}).unwrap_err();
    assert!(matches!(e, RunError::Plan { field: "sizes", .. }), "{e}");
    assert!(e.to_string().contains("sizes = 20"), "{e}");
    // The default sizes N/2, N, 2N: N = 50 makes a sample of 25 grains.
    let small = Plan {
        grains: 50,
        ..Plan::default()
    };
    assert!(matches!(
        small.validate(),
        Err(RunError::Plan { field: "sizes", .. })
    ));
    assert!(Plan::default().validate().is_ok());
}

#[test]
fn compress_a_is_the_library_protocol_a() {
    let p = runs::assembly_params(30, 3, 5_000_000);
    let ours = runs::assemble_a(&p).unwrap();
    let lib = granpack_protocol::assemble(granpack_protocol::Protocol::A, &p, &mut |_| {}).unwrap();
    assert_eq!(ours.sim.packing_fraction(), lib.sim.packing_fraction());
    assert_eq!(ours.total().steps, lib.record.total_steps);
}

#[test]
fn tolerance_scaling_keeps_the_default_at_its_value() {
    let d = EquilibriumTolerances::default();
    assert_eq!(tolerances(d.force), d);
    assert_eq!(segment_md(&SegKey::defaults()), MdParams::default());
    // A tenth of the force tolerance: torque and stress a tenth, kinetic a hundredth.
    let t = tolerances(0.1 * d.force);
    assert_eq!(t.torque, d.torque * 0.1);
    assert_eq!(t.kinetic, d.kinetic * 0.1 * 0.1);
}

#[test]
fn the_segment_schedule_goes_up_and_back_in_steps_of_root_ten() {
    let s = runs::segment_schedule(1e6);
    assert_eq!(s.len(), 8);
    assert_eq!(s[3], 1e6);
    assert_eq!(*s.last().unwrap(), runs::P_LOW);
    assert!((s[0] / runs::P_LOW - 10f64.sqrt()).abs() < 1e-12);
}
