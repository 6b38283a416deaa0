//! Regression tests for the stability boundaries of SPEC §8 (`cargo xtask stability` maps them):
//! each fails if a method silently stops refusing what it cannot do.

use granpack::contact::TangentialUpdate;
use granpack::core::{Material, Rng};
use granpack::ed::{EdError, GrowParams, grow_gas_with};
use granpack::md::{MdParams, Simulation, StopReason, StressTarget};
use granpack::moduli::{FloppyPolicy, ModuliError, ModuliOptions, compute, networks::jittered_fcc};
// The scenes of the maps: one home, shared with `cargo xtask stability`.
use granpack_studies::stability::{A, g_mass, loop_energy, overlapping_lattice, pressure_step};

fn grain_mass() -> f64 {
    g_mass(&Material::default())
}

/// The Δt map's run (`granpack_studies::stability::dt_run`: 4³ lattice, h = 2e-3 a, μ = 0.3,
/// fixed cell, K_N,max from the contacts, 300 √(m/K) of simulated time). Returns (stopped as
/// an instability, stop description, max |ΔE|/E0).
fn dt_run(c: f64, zeta: f64) -> (bool, String, f64) {
    let p = granpack_studies::stability::dt_run(c, zeta, 1);
    (
        p.stop
            == StopReason::Instability {
                detail: String::new(),
            }
            .name(),
        format!("{} {}", p.stop, p.detail),
        p.drift,
    )
}

#[test]
fn time_step_beyond_the_stability_limit_ends_as_instability() {
    for zeta in [0.0, 0.98] {
        let (unstable, stop, drift) = dt_run(0.1, zeta);
        assert!(stop.starts_with("steps_done"), "ζ = {zeta}: {stop}");
        assert!(!unstable);
        if zeta == 0.0 {
            // μ = 0.3: the Elata–Berryman rescale dissipates ≈ 0.8 % whatever Δt; the Δt error
            // is the departure from a much smaller step.
            let (_, _, fine) = dt_run(0.02, zeta);
            assert!((drift - fine).abs() < 1e-3, "c = 0.1: {drift} vs {fine}");
        }
        // Beyond TIME_STEP_LIMIT/(1 + ζ) the driver refuses to go on. Without damping,
        // c_Δt = 0.6–0.8 used to finish with energy errors of 70–90 % and no stop; with
        // ζ = 0.98, c_Δt = 0.3 finished with a 3 % energy rise.
        let refused: &[f64] = if zeta == 0.0 {
            &[0.6, 0.7, 0.8, 1.4, 2.0]
        } else {
            &[0.3, 0.4, 1.4, 2.0]
        };
        let largest_accepted = if zeta == 0.0 { 0.5 } else { 0.2 };
        let (_, stop, _) = dt_run(largest_accepted, zeta);
        assert!(
            stop.starts_with("steps_done"),
            "c_Δt = {largest_accepted}, ζ = {zeta}: {stop}"
        );
        for &c in refused {
            let (unstable, stop, drift) = dt_run(c, zeta);
            assert!(
                unstable,
                "c_Δt = {c}, ζ = {zeta}: expected the instability stop, got {stop} with drift {drift:e}"
            );
        }
    }
}

/// The cell map's pressure step P0 → 1.5 P0 on the 4³ lattice
/// (`granpack_studies::stability::pressure_step`), run until `t_end`; returns (stop, overshoot
/// max p/P_t − 1).
fn pressure_step_run(mass_factor: f64, max_inertia: f64, t_end: f64) -> (StopReason, f64) {
    let (sim, target) = pressure_step(mass_factor, max_inertia, 1);
    let mut sim = sim.unwrap();
    let mut over = f64::NEG_INFINITY;
    while sim.time() < t_end {
        let stop = sim.run_steps(5);
        over = over.max(sim.pressure() / target - 1.0);
        if stop != StopReason::StepsDone {
            return (stop, over);
        }
    }
    (StopReason::StepsDone, over)
}

#[test]
fn stress_control_overshoot_boundary() {
    // The default (cell mass factor 1, I_max 1e-4): the capped strain rate reaches the target
    // without overshooting it by more than 2 %. The whole map of overshoots against mass factor
    // and I_max: `cargo xtask stability`, docs/stability/STABILITY.md.
    let (stop, over) = pressure_step_run(1.0, 1e-4, 4e-4);
    assert_eq!(stop, StopReason::StepsDone);
    assert!(over > -0.01, "target not reached: {over}");
    assert!(over < 0.02, "overshoot {over}");
    // A heavy cell with a loose cap overshoots: the map's boundary must stay visible.
    let (_, over) = pressure_step_run(1.0, 1e-3, 4e-4);
    assert!(over > 0.05, "expected an overshoot at I_max = 1e-3: {over}");
}

#[test]
fn a_cell_too_light_to_follow_the_grains_is_refused() {
    // Cell mass factors ≤ 1e-3 let the stress control ring (an error that never decays; see
    // docs/stability/STABILITY.md): such masses are refused at the boundary, by name.
    let material = Material::default();
    let (cell, g) = overlapping_lattice(4, 1e-6, &material, 1, 0.0);
    for f in [1e-3, 1e-7] {
        let params = MdParams {
            cell_mass_factor: f,
            max_inertia: 1e-2,
            ..MdParams::default()
        };
        let err = Simulation::new(cell, g.clone(), params, StressTarget::isotropic(1e4))
            .expect_err("a tiny cell mass must be refused");
        assert!(err.to_string().contains("cell_mass_factor"), "{err}");
    }
    // The smallest accepted mass converges without ringing.
    let (stop, over) = pressure_step_run(granpack::md::MIN_CELL_MASS_FACTOR, 1e-2, 4e-4);
    assert_eq!(stop, StopReason::StepsDone);
    assert!(over.abs() < 0.05, "overshoot {over}");
}

/// Energy created per cycle (relative to the Hertz energy at h0) on the loop
/// h = h0 (1 + A sin φ), u_T = u0 (1 − cos φ)/2 (`granpack_studies::stability::loop_energy`,
/// 4 cycles of 1000 steps); the contact must never slide.
fn loop_energy_ratio(law: TangentialUpdate, amplitude: f64) -> f64 {
    let e = loop_energy(law, amplitude, 4, 1000);
    assert!(!e.slid, "A = {amplitude}: the contact slid");
    e.created / e.hertz_energy
}

#[test]
fn plain_mindlin_creates_energy_on_the_eb_loop_and_the_consistent_law_does_not() {
    for amp in [0.05, 0.3] {
        let plain = loop_energy_ratio(TangentialUpdate::Plain, amp);
        let consistent = loop_energy_ratio(TangentialUpdate::EnergyConsistent, amp);
        assert!(
            plain > 1e-6,
            "A = {amp}: the plain law should create energy: {plain:e}"
        );
        assert!(
            consistent <= 1e-12,
            "A = {amp}: the energy-consistent law created energy: {consistent:e}"
        );
    }
}

#[test]
fn event_driven_growth_beyond_jamming_ends_with_target_unreachable() {
    let n = 250;
    let radii = vec![0.5 * A; n];
    let masses = vec![grain_mass(); n];
    let mut rng = Rng::new(3);
    let err = grow_gas_with(&radii, &masses, 0.70, &GrowParams::default(), &mut rng)
        .expect_err("Φ = 0.70 is beyond random close packing");
    match err {
        EdError::TargetUnreachable {
            reached, reason, ..
        } => {
            assert!(reached > 0.58 && reached < 0.70, "jammed at {reached}");
            assert!(reason.contains("jammed"), "{reason}");
        }
        e => panic!("expected TargetUnreachable, got {e}"),
    }
    // The event budget is a guard too: a growth that cannot finish in it is refused.
    let tight = GrowParams {
        max_collisions_per_grain: 50.0,
        ..GrowParams::default()
    };
    let err = grow_gas_with(&radii, &masses, 0.60, &tight, &mut Rng::new(3)).unwrap_err();
    assert!(
        matches!(err, EdError::TargetUnreachable { ref reason, .. } if reason.contains("budget")),
        "{err}"
    );
}

#[test]
fn event_driven_growth_below_jamming_has_no_overlaps() {
    let n = 250;
    let radii = vec![0.5 * A; n];
    let masses = vec![grain_mass(); n];
    let gas = grow_gas_with(
        &radii,
        &masses,
        0.60,
        &GrowParams::default(),
        &mut Rng::new(4),
    )
    .expect("Φ = 0.60 is reachable");
    let mut gap = f64::INFINITY;
    for i in 0..n {
        for j in i + 1..n {
            let d = gas
                .cell
                .branch(gas.positions[j] - gas.positions[i])
                .length();
            gap = gap.min(d / A - 1.0);
        }
    }
    assert!(gap > -1e-9, "overlap {gap:e} of a diameter at Φ = 0.60");
}

#[test]
fn floppy_network_is_refused_with_the_error_policy() {
    // A sparse network keeps grains with two contacts: their spin about the line through the
    // contacts is a floppy mode. Removed by default, refused with FloppyPolicy::Error.
    let net = jittered_fcc(3, 1, 0.05, 0.5);
    let removed = compute(&net, &ModuliOptions::default()).expect("removed exactly");
    assert!(removed.floppy_modes > 0);
    let strict = ModuliOptions {
        floppy: FloppyPolicy::Error,
        ..ModuliOptions::default()
    };
    let e = compute(&net, &strict).unwrap_err();
    assert!(matches!(e, ModuliError::FloppyModes { .. }), "{e}");
    // Rattlers left in (rattler rule off) are floppy too, and refused the same way.
    let net = jittered_fcc(4, 1, 0.05, 0.55);
    let rattlers_in = ModuliOptions {
        floppy: FloppyPolicy::Error,
        min_contacts: 0,
        ..ModuliOptions::default()
    };
    let e = compute(&net, &rattlers_in).unwrap_err();
    assert!(matches!(e, ModuliError::FloppyModes { .. }), "{e}");
}

#[test]
fn network_without_rigidity_is_refused() {
    let net = jittered_fcc(3, 1, 0.05, 0.3);
    let e = compute(&net, &ModuliOptions::default()).unwrap_err();
    assert!(matches!(e, ModuliError::NoRigidity { .. }), "{e}");
}
