//! B and G of A, C and D states checked by dynamics (issue 12 item 5): stress steps applied by
//! the MD's stress-controlled cell against the stiffness matrix (`granpack_protocol::dynamic`).
//!
//! The MD equilibrium is resolved to `RES` of each increment (tolerances `RES·|δ|`), so the
//! MD modulus is known to a few `RES`; that sets every tolerance below. Two magnitudes
//! (10⁻³ and 10⁻² of P) and both signs of a deviatoric step are run on each state.
//! Measured numbers at N ≥ 1000 and their discussion: `docs/dynamic-moduli.md`.

use granpack::core::DVec3;
use granpack::core::Rng;
use granpack::md::Simulation;
use granpack::moduli::{ModuliOptions, SlidingContacts};
use granpack::protocol::dynamic::{
    DynamicCheck, DynamicParams, StressDirection, mobilized_contacts, predict, stress_step, tighten,
};
use granpack::protocol::{AssemblyParams, Protocol, assemble, options_for, vibrate};

/// MD resolution of a step, relative to the increment.
const RES: f64 = 1e-2;
const SMALL: f64 = 1e-3;
const LARGE: f64 = 1e-2;

struct Row {
    magnitude: f64,
    direction: StressDirection,
    elastic: DynamicCheck,
    sliding: DynamicCheck,
}

fn run(label: &str, sim: &Simulation) -> Vec<Row> {
    let mu = sim.params().material.friction;
    let elastic = options_for(sim, true);
    let sliding = ModuliOptions {
        sliding: SlidingContacts::Sliding {
            friction: mu,
            mobilization: 0.98,
        },
        ..elastic.clone()
    };
    let step = |direction, magnitude| DynamicParams {
        direction,
        magnitude,
        resolution: RES,
        ..DynamicParams::default()
    };
    let dev = StressDirection::Deviatoric { axis: 0 };
    let mut base = sim.clone();
    tighten(
        &mut base,
        step(dev, SMALL).tolerances(),
        DynamicParams::default().max_steps,
        &mut |_| {},
    )
    .unwrap();
    println!(
        "{label}: {} contacts, {} with |F_T| >= 0.98 mu F_N",
        base.contact_count(),
        mobilized_contacts(&base, 0.98)
    );
    let mut rows = Vec::new();
    for (direction, magnitude) in [
        (StressDirection::Isotropic, SMALL),
        (dev, SMALL),
        (dev, -SMALL),
        (dev, LARGE),
        (dev, -LARGE),
    ] {
        let s = stress_step(&base, &step(direction, magnitude)).unwrap();
        let e = DynamicCheck::new(&s, &predict(&base, &s, &elastic).unwrap());
        let sl = DynamicCheck::new(&s, &predict(&base, &s, &sliding).unwrap());
        println!(
            "{label} {direction:?} {magnitude:+.0e}: MD {:.4e} Pa, elastic {:.4e} ({:+.2e}), sliding at 0.98 {:.4e} ({:+.2e}), {} steps",
            e.dynamic_pa,
            e.static_pa,
            e.relative_difference,
            sl.static_pa,
            sl.relative_difference,
            e.steps
        );
        rows.push(Row {
            magnitude,
            direction,
            elastic: e,
            sliding: sl,
        });
    }
    rows
}

fn dev(rows: &[Row], magnitude: f64) -> &Row {
    rows.iter()
        .find(|r| {
            matches!(r.direction, StressDirection::Deviatoric { .. }) && r.magnitude == magnitude
        })
        .unwrap()
}

#[test]
fn shear_and_bulk_moduli_of_a_c_d_match_md_stress_steps() {
    let params = AssemblyParams {
        grains: 100,
        seed: 5,
        ..AssemblyParams::default()
    };
    let a = assemble(Protocol::A, &params, &mut |_| {}).unwrap();
    let d = assemble(Protocol::D, &params, &mut |_| {}).unwrap();
    // C from this A state, with the random stream `assemble(Protocol::C, ..)` uses.
    let mut rng = Rng::stream(params.seed, Protocol::C as u64);
    let c = vibrate(&a.sim, &params, &mut rng, &mut |_| {}).unwrap();

    for (label, sim) in [("A", &a.sim), ("C", &c.sim), ("D", &d.sim)] {
        let rows = run(label, sim);
        // Sliding can only add compliance: the MD's linear response is never stiffer than the
        // elastic matrix, beyond the MD resolution. A step of one sign is not its linear
        // response: in the poorly coordinated C and D packings a deviatoric step of either
        // sign also compacts the sample a little (a part of the strain even in δ, which
        // softens one sign and stiffens the other; docs/dynamic-moduli.md). The linear
        // response is the odd part, (Δε(+δ) − Δε(−δ))/2, compared here with the odd part
        // of the predictions; the isotropic step, of one sign, is compared as it is.
        let iso = rows
            .iter()
            .find(|r| r.direction == StressDirection::Isotropic)
            .unwrap();
        assert!(
            iso.elastic.relative_difference < 3.0 * RES,
            "{label} isotropic: MD stiffer than the elastic matrix by {:.3e}",
            iso.elastic.relative_difference
        );
        for magnitude in [SMALL, LARGE] {
            let (up, down) = (
                &dev(&rows, magnitude).elastic,
                &dev(&rows, -magnitude).elastic,
            );
            let odd = |a: [f64; 3], b: [f64; 3]| (DVec3::from(a) - DVec3::from(b)) * 0.5;
            let ds = magnitude * sim.target().pressure_scale;
            let direction = up.params.direction;
            let md = direction.modulus(ds, odd(up.strain_md, down.strain_md));
            let matrix = direction.modulus(ds, odd(up.strain_matrix, down.strain_matrix));
            println!(
                "{label} deviatoric ±{magnitude:e}, odd part: MD {md:.4e} Pa, elastic {matrix:.4e}"
            );
            assert!(
                md / matrix - 1.0 < 3.0 * RES,
                "{label} deviatoric ±{magnitude:e}: MD's odd part stiffer than the elastic \
                 matrix by {:.3e}",
                md / matrix - 1.0
            );
        }
        for r in &rows {
            // The sliding variant is the softer matrix.
            assert!(r.sliding.static_pa <= r.elastic.static_pa * (1.0 + 1e-12));
        }
        if label == "A" {
            // A was assembled without friction: almost no contact is near the Coulomb limit,
            // so the elastic matrix is the linear response. At δ = SMALL, B and G agree with
            // the MD to its resolution for both signs; the MD is linear: the response to 10δ
            // gives the same G within the resolution (the deviation of the larger step from
            // the matrix is therefore at most twice that; measured deviations:
            // docs/dynamic-moduli.md).
            for r in rows.iter().filter(|r| r.magnitude.abs() == SMALL) {
                assert!(
                    r.elastic.relative_difference.abs() < 3.0 * RES,
                    "A {:?} {:+e}: MD {:.4e} vs matrix {:.4e}",
                    r.direction,
                    r.magnitude,
                    r.elastic.dynamic_pa,
                    r.elastic.static_pa
                );
            }
            // Both moduli of this ratio are MD measurements, each known to 3·RES, so their
            // ratio is known to 6·RES (not 3·RES: the two errors can have opposite signs).
            for sign in [1.0, -1.0] {
                let (s, l) = (dev(&rows, sign * SMALL), dev(&rows, sign * LARGE));
                let lin = l.elastic.dynamic_pa / s.elastic.dynamic_pa - 1.0;
                assert!(lin.abs() < 6.0 * RES, "A: G(10δ)/G(δ) − 1 = {lin:.3e}");
            }
        }
    }
}
