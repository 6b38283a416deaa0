//! A parameter change between steps re-evaluates the forces under the new law without
//! advancing the contact histories: the run then equals, bit for bit, a run started afresh
//! ([`Simulation::new`], which evaluates its initial forces independently of the setters) from
//! the same state with the new law.

use glam::DVec3;
use granpack_core::{Cell, Grains, Material, Rng};
use granpack_md::{MdParams, Simulation, SimulationState, StopReason, StressTarget};

const A: f64 = 1e-3;

/// A moving, overlapping lattice of 6³ grains: Gaussian velocities (0.05 m/s per component)
/// and spins (100 rad/s per component).
fn moving_lattice(material: &Material, seed: u64) -> (Cell, Grains) {
    let (cell, mut g) =
        granpack_core::scenes::overlapping_lattice(6, A, 2e-6, material, seed, 0.05);
    let mut rng = Rng::new(seed + 100);
    for w in g.spins.iter_mut() {
        *w = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * 100.0;
    }
    (cell, g)
}

/// Parameters with the material `m` and the time step held at the Δt rule's value for this
/// scene (so that runs started at different times step alike).
fn params_for(m: Material, cell: Cell, g: &Grains) -> MdParams {
    let p = MdParams {
        material: m,
        parallel_threshold: usize::MAX,
        ..MdParams::default()
    };
    let probe = Simulation::new(cell, g.clone(), p, StressTarget::isotropic(3e4)).unwrap();
    MdParams {
        fixed_time_step: Some(probe.dt()),
        ..p
    }
}

fn run(sim: &mut Simulation, steps: u64) {
    let stop = sim.run_steps(steps);
    assert!(
        !matches!(stop, StopReason::Instability { .. }),
        "{}",
        stop.describe()
    );
}

/// The largest distance between the grains of two runs, in mean diameters.
fn max_shift(a: &Simulation, b: &Simulation) -> f64 {
    a.grains()
        .positions
        .iter()
        .zip(&b.grains().positions)
        .map(|(p, q)| a.cell().branch(*q - *p).length() / A)
        .fold(0.0, f64::max)
}

/// The bits of the dynamical state of two runs are equal.
fn assert_same_bits(a: &Simulation, b: &Simulation, tag: &str) {
    assert_eq!(
        a.grains().positions,
        b.grains().positions,
        "{tag}: positions"
    );
    assert_eq!(
        a.grains().velocities,
        b.grains().velocities,
        "{tag}: velocities"
    );
    assert_eq!(a.grains().spins, b.grains().spins, "{tag}: spins");
    assert_eq!(a.forces(), b.forces(), "{tag}: forces");
    assert_eq!(a.torques(), b.torques(), "{tag}: torques");
    assert_eq!(a.cell().lengths, b.cell().lengths, "{tag}: cell");
    assert_eq!(a.strain_rate(), b.strain_rate(), "{tag}: strain rate");
}

/// A stale-force run: the checkpoint's parameters (and, with `fixed`, its target and strain
/// rate: a fixed cell at rest) edited by hand, its forces those of the old law and the old
/// strain rate (what the setters did before they re-evaluated the forces).
fn stale(state: &SimulationState, params: MdParams, fixed: Option<StressTarget>) -> Simulation {
    let mut s = state.clone();
    s.params = params;
    if let Some(t) = fixed {
        s.target = t;
        s.strain_rate = DVec3::ZERO;
    }
    Simulation::from_state(s).unwrap()
}

/// `granpack step --no-damping` on a stress-controlled moving state, with friction switched on
/// as well: fixed cell (ε̇ → 0), ζ 0.98 → 0, μ 0 → 0.3. The forces right after the change are
/// those of a fresh simulation with the new law on the same state, and so is the trajectory.
#[test]
fn a_parameter_change_equals_a_fresh_start_with_the_new_law_bit_for_bit() {
    let old = Material {
        friction: 0.0,
        damping_ratio: 0.98,
        ..Material::default()
    };
    let (cell, g) = moving_lattice(&old, 3);
    let p_old = params_for(old, cell, &g);
    let mut sim = Simulation::new(cell, g, p_old, StressTarget::isotropic(3e4)).unwrap();
    run(&mut sim, 150);
    assert!(
        sim.strain_rate().abs().min_element() > 0.0,
        "the cell moves"
    );
    let checkpoint = sim.state().clone();
    let before = sim.forces().to_vec();

    let p_scale = sim.target().pressure_scale;
    sim.set_target(StressTarget::fixed_cell(p_scale)).unwrap();
    sim.set_damping_ratio(0.0).unwrap();
    sim.set_friction(0.3).unwrap();
    let p_new = *sim.params();
    assert_eq!(p_new.material.damping_ratio, 0.0);
    assert_eq!(p_new.material.friction, 0.3);

    // The reference: Simulation::new's own initial evaluation on the checkpointed state. Under
    // μ = 0 the histories hold no tangential force, so a fresh start loses nothing.
    let mut fresh = Simulation::new(
        checkpoint.cell,
        checkpoint.grains.clone(),
        p_new,
        StressTarget::fixed_cell(p_scale),
    )
    .unwrap();
    assert_eq!(
        sim.forces(),
        fresh.forces(),
        "forces right after the change"
    );
    assert_eq!(
        sim.torques(),
        fresh.torques(),
        "torques right after the change"
    );
    // The stress is summed per block of pairs, and the two neighbour lists hold different
    // open pairs: equal to round-off.
    let (s, f) = (sim.stress(), fresh.stress());
    let scale = f.abs().to_cols_array().into_iter().fold(0.0, f64::max);
    let diff = (s - f)
        .abs()
        .to_cols_array()
        .into_iter()
        .fold(0.0, f64::max);
    assert!(diff <= 1e-12 * scale, "stress {s} vs {f}");
    let changed = before
        .iter()
        .zip(sim.forces())
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0, f64::max);
    let typical = before.iter().map(|f| f.length()).fold(0.0, f64::max);
    assert!(
        changed > 1e-3 * typical,
        "the old law's forces differ: {changed:e} of {typical:e} N"
    );

    // A checkpoint taken right after the change resumes the same run.
    let mut resumed = Simulation::from_state(sim.state().clone()).unwrap();
    let mut stale_run = stale(&checkpoint, p_new, Some(StressTarget::fixed_cell(p_scale)));
    for sim in [&mut sim, &mut fresh, &mut resumed, &mut stale_run] {
        run(sim, 300);
    }
    assert!(
        sim.contacts()
            .iter()
            .any(|c| c.tangential_force != DVec3::ZERO)
    );
    assert_same_bits(&sim, &fresh, "change vs fresh start");
    assert_same_bits(&sim, &resumed, "change vs checkpoint after the change");
    let off = max_shift(&stale_run, &fresh);
    println!("stale forces: the trajectory moves by {off:.3e} diameters after 300 steps");
    assert!(off > 0.0, "the stale-force run differs");
}

/// On a stress-controlled cell the cell acceleration follows the re-evaluated stress: a change
/// made right after the start runs like a start with the new law (cell lengths and strain rate
/// to the bit).
#[test]
fn the_cell_acceleration_follows_the_new_law() {
    let old = Material {
        friction: 0.0,
        damping_ratio: 0.98,
        ..Material::default()
    };
    let (cell, g) = moving_lattice(&old, 5);
    let p_old = params_for(old, cell, &g);
    // Near the lattice's pressure (2.3 MPa), so that the strain-rate cap does not clamp the
    // cell's response.
    let target = StressTarget::isotropic(2e6);
    let mut sim = Simulation::new(cell, g.clone(), p_old, target).unwrap();
    let checkpoint = sim.state().clone();
    sim.set_damping_ratio(0.1).unwrap();
    sim.set_friction(0.3).unwrap();
    let p_new = *sim.params();
    let mut fresh = Simulation::new(cell, g, p_new, target).unwrap();
    let mut stale_run = stale(&checkpoint, p_new, None);
    for sim in [&mut sim, &mut fresh, &mut stale_run] {
        run(sim, 300);
    }
    assert!(
        sim.strain_rate().abs().min_element() > 0.0,
        "the cell moves"
    );
    assert_same_bits(&sim, &fresh, "change vs fresh start");
    assert_ne!(stale_run.cell().lengths, fresh.cell().lengths, "stale run");
}

/// On a frictional state, μ 0.3 → 0.03 (|F_T|/F_N^el reaches 0.09 there) and ζ 0.98 → 0: the contact histories are left
/// as they were, and the new forces and torques are the new law on those histories, summed
/// here contact by contact: F = F_N^el n + F_T capped at μ F_N^el, τ = (R − h/2) F_T × n.
#[test]
fn the_re_evaluation_keeps_the_histories_and_applies_the_new_law() {
    let old = Material {
        friction: 0.3,
        damping_ratio: 0.98,
        ..Material::default()
    };
    let (cell, g) = moving_lattice(&old, 7);
    let p_old = params_for(old, cell, &g);
    let mut sim = Simulation::new(cell, g, p_old, StressTarget::fixed_cell(3e4)).unwrap();
    run(&mut sim, 200);
    let key = |s: &Simulation| {
        s.contacts()
            .iter()
            .map(|c| (c.i, c.j, c.deflection, c.tangential_force))
            .collect::<Vec<_>>()
    };
    let histories = key(&sim);
    let before = (sim.forces().to_vec(), sim.torques().to_vec());
    let mu = 0.03;
    sim.set_damping_ratio(0.0).unwrap();
    sim.set_friction(mu).unwrap();
    assert_eq!(key(&sim), histories, "contact histories");

    let n = sim.grains().len();
    let r = &sim.grains().radii;
    let (mut f, mut t) = (vec![DVec3::ZERO; n], vec![DVec3::ZERO; n]);
    let mut capped = 0;
    for c in sim.contacts() {
        let limit = mu * c.elastic_normal_force;
        let ft = if c.tangential_force.length() > limit {
            capped += 1;
            c.tangential_force * (limit / c.tangential_force.length())
        } else {
            c.tangential_force
        };
        let force = c.normal * c.elastic_normal_force + ft;
        f[c.i] -= force;
        f[c.j] += force;
        let lever = ft.cross(c.normal);
        t[c.i] += lever * (r[c.i] - 0.5 * c.deflection);
        t[c.j] += lever * (r[c.j] - 0.5 * c.deflection);
    }
    assert!(capped > 10, "{capped} contacts above the new Coulomb limit");
    let f_scale = f.iter().map(|v| v.length()).fold(0.0, f64::max);
    let t_scale = t.iter().map(|v| v.length()).fold(0.0, f64::max);
    let worst = |a: &[DVec3], b: &[DVec3]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (*x - *y).length())
            .fold(0.0, f64::max)
    };
    assert!(worst(sim.forces(), &f) <= 1e-12 * f_scale, "forces");
    assert!(worst(sim.torques(), &t) <= 1e-12 * t_scale, "torques");
    assert!(worst(&before.0, &f) > 1e-3 * f_scale, "old forces differ");
    assert!(worst(&before.1, &t) > 1e-3 * t_scale, "old torques differ");
}

/// A change that leaves the contact law alone (cap, check interval) and a target that keeps
/// the strain rate keep the stored forces: the run's bits are those of a run without the
/// change (fixed cell, so that the cap has nothing to clamp).
#[test]
fn a_change_that_keeps_the_law_keeps_the_bits() {
    let m = Material {
        friction: 0.3,
        ..Material::default()
    };
    let (cell, g) = moving_lattice(&m, 9);
    let p = params_for(m, cell, &g);
    let mut a = Simulation::new(cell, g, p, StressTarget::fixed_cell(3e4)).unwrap();
    run(&mut a, 100);
    let mut b = a.clone();
    let mut q = p;
    q.max_inertia *= 2.0;
    q.check_interval += 1;
    b.set_params(q).unwrap();
    b.set_target(StressTarget::fixed_cell(3e4)).unwrap();
    assert_eq!(a.forces(), b.forces());
    for s in [&mut a, &mut b] {
        run(s, 200);
    }
    assert_same_bits(&a, &b, "law kept");
}

/// Fixing the cell of a stress-controlled moving run (as `granpack step` does) sets ε̇ to 0,
/// which changes the contacts' relative velocity −ε̇·r, hence the viscous normal forces: they
/// are re-evaluated, and equal those of a fresh simulation on a fixed cell.
#[test]
fn fixing_a_moving_cell_re_evaluates_the_viscous_forces() {
    let m = Material {
        friction: 0.0,
        damping_ratio: 0.98,
        ..Material::default()
    };
    let (cell, g) = moving_lattice(&m, 11);
    let p = params_for(m, cell, &g);
    let mut sim = Simulation::new(cell, g, p, StressTarget::isotropic(3e4)).unwrap();
    run(&mut sim, 150);
    assert!(
        sim.strain_rate().abs().min_element() > 0.0,
        "the cell moves"
    );
    let before = sim.forces().to_vec();
    let fixed = StressTarget::fixed_cell(3e4);
    sim.set_target(fixed).unwrap();
    let mut fresh = Simulation::new(*sim.cell(), sim.grains().clone(), p, fixed).unwrap();
    assert_eq!(sim.forces(), fresh.forces(), "forces after fixing the cell");
    assert_ne!(
        before,
        sim.forces(),
        "the forces at the old strain rate differ"
    );
    for s in [&mut sim, &mut fresh] {
        run(s, 200);
    }
    assert_same_bits(&sim, &fresh, "fixed cell vs fresh start");
}
