//! The analysis on synthetic records: values chosen so that every expected number can be
//! worked out by hand.

use super::*;
use crate::speed_accuracy::records::{Knobs, Meta, Quantities, SampleRow, SegRow};
use granpack_md::MdParams;

fn q(scale: f64) -> Quantities {
    Quantities {
        phi: 0.64 * scale,
        z_star: 4.6 * scale,
        f0: 0.02,
        bulk: 1e8 * scale,
        shear: 5e7 * scale,
    }
}

fn cost(steps: u64) -> Cost {
    Cost {
        wall: steps as f64 * 1e-3,
        cpu: Some(steps as f64 * 1e-3),
        steps,
    }
}

fn seg(key: SegKey, seed: u64, scale: f64, steps: u64) -> SegRow {
    SegRow {
        key,
        seed,
        result: Ok(SegRaw {
            top: q(scale),
            back: q(scale),
            cost: cost(steps),
        }),
    }
}

fn sample(grains: usize, seed: u64, scale: f64) -> SampleRow {
    SampleRow {
        grains,
        seed,
        cap: 1e-3,
        q: q(scale),
        gas: cost(0),
        frictionless: cost(1000),
        friction_on: cost(100),
    }
}

/// N = 500, two seeds whose quantities differ by 2 % (relative r.m.s. 1/101, target half of
/// it); I_max swept over the default and a tenth of it (the reference, 0.1 % below the
/// default run, twice its steps); c_Δt and tolerance at their default only.
fn raw() -> Raw {
    let d = MdParams::default();
    let defaults = SegKey::defaults_of(&d);
    let tight = SegKey {
        inertia: d.max_inertia / 10.0,
        ..defaults
    };
    Raw {
        meta: Meta {
            command: "speed-accuracy (synthetic)".into(),
            machine: "none".into(),
            cores: 1,
            threads: 1,
            grains: 500,
            cap_grains: 500,
            sizes: vec![500],
            seeds: 2,
            seed: 1,
            p_top: 1e6,
            quick: false,
            wall: 1.0,
            cpu: 1.0,
            load_before: None,
            load_after: None,
            md_defaults: d,
            assembly_inertia_default: 1e-3,
        },
        plan: Knobs {
            inertia: vec![d.max_inertia, tight.inertia],
            dt_factor: vec![d.time_step_factor],
            drift_factor: vec![],
            tolerance: vec![d.tolerances.force],
            assembly_cap: vec![],
            cg: vec![],
            cg_geometric: vec![],
            repeats: 1,
            rate_band: vec![],
            rate_far: 1e-3,
        },
        samples: vec![sample(500, 1, 1.0), sample(500, 2, 1.02)],
        caps: vec![],
        segments: vec![
            seg(defaults, 1, 1.0, 1000),
            seg(defaults, 2, 1.02, 1000),
            seg(tight, 1, 0.999, 2000),
        ],
        drift: vec![],
        moduli_scenes: vec![],
        moduli: vec![],
        moduli_state_cost: vec![],
        with_without: vec![],
        with_without_failed: vec![],
        dt_low: 1e-6,
        dt_cycle_max: 1e-7,
    }
}

#[test]
fn spread_is_the_population_rms() {
    let s = Spread::of(&[1.0, 2.0, 3.0]);
    assert_eq!(s.mean, 2.0);
    assert!((s.rms - (2.0f64 / 3.0).sqrt()).abs() < 1e-15);
}

#[test]
fn targets_are_half_the_spread_scaled_to_4000_and_floored_at_one_contact() {
    let e = ErrorEntry::judged("B".into(), 1.01, 1.0, 0.04, 1000, &no_quantum);
    assert!((e.error - 0.01).abs() < 1e-12);
    assert_eq!(e.target, 0.02);
    assert!((e.target_4000 - 0.01).abs() < 1e-15);
    // z* = 5 at N = 100: one contact is 2/(100·5) = 0.004 relative, above half the spread.
    let zq = z_quantum(5.0);
    let e = ErrorEntry::judged("z".into(), 5.0, 5.0, 0.001, 100, &zq);
    assert_eq!(e.error, 0.0);
    assert_eq!(e.target, 0.004);
    assert_eq!(e.target_4000, 2.0 / (4000.0 * 5.0));
}

#[test]
fn finish_takes_the_worst_judged_error_and_ignores_reported_ones() {
    let mut p = KnobPoint::new("I_max", 1e-3, "1e-3".into(), 500);
    p.errors = vec![
        ErrorEntry::judged("a".into(), 1.01, 1.0, 0.04, 4000, &no_quantum),
        ErrorEntry::judged("b".into(), 1.03, 1.0, 0.02, 4000, &no_quantum),
        ErrorEntry::plain("c solver only".into(), 2.0, 1.0, 1.0),
    ];
    p.finish();
    assert!((p.max_error - 0.03).abs() < 1e-12);
    // b: 0.03 / 0.01 = 3; a: 0.01 / 0.02 = 0.5.
    assert!((p.max_ratio - 3.0).abs() < 1e-9);
    assert!((p.max_ratio_4000 - 3.0).abs() < 1e-9);
    // Mean of error / spread: (0.25 + 1.5) / 2.
    assert!((p.spread_ratio - 0.875).abs() < 1e-9);
    assert!((p.ratio_at("a", false) - 0.5).abs() < 1e-9);
}

#[test]
fn recommend_takes_the_cheapest_qualifying_point_and_never_a_failed_one() {
    let pt = |steps: u64, ratio: f64, failed: bool| {
        let mut p = KnobPoint::new("c_dt", 0.1, format!("{steps}"), 500);
        p.cost = cost(steps);
        p.max_ratio = ratio;
        p.failed = failed.then(|| "stopped".into());
        p
    };
    let pts = [
        pt(100, 0.5, true),
        pt(200, 2.0, false),
        pt(300, 0.9, false),
        pt(400, 0.1, false),
    ];
    let refs: Vec<&KnobPoint> = pts.iter().collect();
    let r = recommend(&refs, &|p| p.max_ratio, 1.0, &|_| true).unwrap();
    assert_eq!(r.label, "300");
    let r = recommend(&refs, &|p| p.max_ratio, 1.0, &|p| p.cost.steps > 300).unwrap();
    assert_eq!(r.label, "400");
    assert!(recommend(&refs, &|p| p.max_ratio, 0.05, &|_| true).is_none());
    // Without steps, the wall time is the cost.
    let mut w = pt(0, 0.0, false);
    w.cost.wall = 0.25;
    assert_eq!(select_cost(&w), 0.25);
}

#[test]
fn analyze_judges_each_sweep_against_its_reference_and_the_seed_spread() {
    let an = analyze(&raw()).unwrap();
    assert_eq!(an.segment_seeds, 2);
    // Two seeds at 1 and 1.02: relative r.m.s. 0.01 / 1.01 for every quantity.
    let rel = 0.01 / 1.01;
    for s in &an.segment_spread {
        assert!((s.rms / s.mean - rel).abs() < 1e-12, "{s:?}");
    }
    let imax: Vec<&KnobPoint> = an.points.iter().filter(|p| p.knob == "I_max").collect();
    assert_eq!(imax.len(), 2);
    let (default, reference) = (imax[0], imax[1]);
    assert!(default.default && !default.reference);
    assert!(reference.reference && !reference.default);
    // Errors at the top and back at 10 kPa, for Φ, z*, B, G.
    assert_eq!(default.errors.len(), 8);
    assert_eq!(default.errors[0].quantity, "phi@1 MPa");
    assert_eq!(default.errors[5].quantity, "z_star@10 kPa back");
    let err = 1.0 / 0.999 - 1.0;
    assert!((default.max_error - err).abs() < 1e-12);
    assert!((default.max_ratio - err / (0.5 * rel)).abs() < 1e-9);
    assert_eq!(reference.max_error, 0.0);
    // Both are on the front: the default is cheaper, the reference exact.
    assert!(default.pareto && reference.pareto);
    // The N sweep: one point, its error the relative r.m.s. over seeds.
    let n: Vec<&KnobPoint> = an.points.iter().filter(|p| p.knob == "N").collect();
    assert_eq!(n.len(), 1);
    assert!((n[0].max_error - rel).abs() < 1e-12);
    assert_eq!(an.sizes[0].samples, 2);
    assert_eq!(an.sizes[0].steps, 1100.0);
}

#[test]
fn analyze_refuses_records_without_targets_or_references() {
    let mut r = raw();
    r.segments.retain(|s| s.seed == 1);
    assert!(matches!(analyze(&r), Err(SpeedAccuracyError::TooFewSeeds)));
    let mut r = raw();
    r.segments.pop();
    match analyze(&r) {
        Err(SpeedAccuracyError::NoReference { knob, .. }) => assert_eq!(knob, "I_max"),
        other => panic!("expected NoReference, got {other:?}"),
    }
}
