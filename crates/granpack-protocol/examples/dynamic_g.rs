//! The dynamic check of B and G (issue 12 item 5) on A, C and D states: assemble them at
//! 10 kPa (C from the A state, as `assemble(C)` does), take them up the cycle's ascending
//! branch to the requested pressures, and at each pressure apply stress steps with the MD's
//! stress-controlled cell and compare with the stiffness matrix (elastic contacts, and contacts
//! at the Coulomb limit sliding). Prints one table row per step; results go to
//! `docs/dynamic-moduli.md`.
//!
//! ```text
//! RAYON_NUM_THREADS=1 nice -n 10 cargo run --release -p granpack-protocol \
//!     --example dynamic_g -- [N=1000] [seed=1] [pressures=1e4,1e6] [protocols=ADC]
//! ```

use granpack_core::Rng;
use granpack_md::Simulation;
use granpack_moduli::{ModuliOptions, SlidingContacts};
use granpack_protocol::dynamic::{
    AT_LIMIT, DynamicCheck, DynamicParams, StressDirection, load_to, mobilized_contacts, predict,
    stress_step, tighten,
};
use granpack_protocol::{AssemblyParams, CycleParams, Protocol, assemble, options_for, vibrate};
use std::process::ExitCode;
use std::time::Instant;

/// The steps of the table: isotropic +10⁻³, deviatoric on axis 0 at ±10⁻³ and ±10⁻².
fn steps() -> Vec<DynamicParams> {
    let dev = StressDirection::Deviatoric { axis: 0 };
    let mut v = vec![DynamicParams {
        direction: StressDirection::Isotropic,
        magnitude: 1e-3,
        ..DynamicParams::default()
    }];
    for m in [1e-3, -1e-3, 1e-2, -1e-2] {
        v.push(DynamicParams {
            direction: dev,
            magnitude: m,
            ..DynamicParams::default()
        });
    }
    v
}

fn report(label: &str, sim: &Simulation) -> Result<(), Box<dyn std::error::Error>> {
    let t0 = Instant::now();
    let mu = sim.params().material.friction;
    // Every grain of the MD has friction: the frictional rattler rule, the SPEC's threshold
    // (taken before the tolerances are tightened, options_for reads them).
    let elastic = options_for(sim, mu > 0.0);
    let sliding = |level: f64| ModuliOptions {
        sliding: SlidingContacts::Sliding {
            friction: mu,
            mobilization: level,
        },
        ..elastic.clone()
    };
    let (at_limit, sliding_limit, sliding_98) = (AT_LIMIT, sliding(AT_LIMIT), sliding(0.98));
    let mut base = sim.clone();
    let finest = steps()
        .iter()
        .map(|s| s.tolerances())
        .reduce(|a, b| if a.force <= b.force { a } else { b })
        .unwrap();
    // With DYNAMIC_G_PROGRESS set, the residuals go to stderr every 10 000 steps.
    let verbose = std::env::var_os("DYNAMIC_G_PROGRESS").is_some();
    let mut last = 0;
    let tight_steps = tighten(&mut base, finest, 20_000_000, &mut |p| {
        if verbose && p.steps >= last + 10_000 {
            last = p.steps;
            eprintln!(
                "{label} tighten: {} steps, residuals {:?}",
                p.steps, p.residuals
            );
        }
    })?;
    let contacts = base.contact_count();
    println!(
        "## {label}: N={} P={:.3e} Pa phi={:.4} contacts={contacts} at-limit={} (>=0.98: {}) tighten={tight_steps} steps",
        base.grains().len(),
        base.target().pressure_scale,
        base.packing_fraction(),
        mobilized_contacts(&base, at_limit),
        mobilized_contacts(&base, 0.98),
    );
    println!(
        "| state | step | δ | M_MD (Pa) | M elastic (Pa) | rel. | M sliding@limit (Pa) | rel. | M sliding@0.98 (Pa) | rel. | M start-state elastic | steps | at limit before→after |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for p in steps() {
        let step = stress_step(&base, &p)?;
        let e = DynamicCheck::new(&step, &predict(&base, &step, &elastic)?);
        let s1 = DynamicCheck::new(&step, &predict(&base, &step, &sliding_limit)?);
        let s2 = DynamicCheck::new(&step, &predict(&base, &step, &sliding_98)?);
        let name = match p.direction {
            StressDirection::Isotropic => "B (iso)",
            StressDirection::Deviatoric { .. } => "G (dev x)",
        };
        println!(
            "| {label} | {name} | {:+.0e} | {:.5e} | {:.5e} | {:+.2e} | {:.5e} | {:+.2e} | {:.5e} | {:+.2e} | {:.5e} | {} | {}→{} |",
            p.magnitude,
            e.dynamic_pa,
            e.static_pa,
            e.relative_difference,
            s1.static_pa,
            s1.relative_difference,
            s2.static_pa,
            s2.relative_difference,
            e.static_start_pa,
            e.steps,
            e.at_limit.0,
            e.at_limit.1
        );
    }
    println!(
        "({label}: {:.0} s, load average {})\n",
        t0.elapsed().as_secs_f64(),
        granpack_core::cpu::load_average_text()
    );
    Ok(())
}

fn parse<T: std::str::FromStr>(
    args: &[String],
    i: usize,
    name: &str,
    default: T,
) -> Result<T, String> {
    match args.get(i) {
        None => Ok(default),
        Some(s) => s.parse().map_err(|_| format!("{name}: cannot parse `{s}`")),
    }
}

fn run(args: &[String]) -> Result<(), Box<dyn std::error::Error>> {
    let n: usize = parse(args, 1, "N", 1000)?;
    let seed: u64 = parse(args, 2, "seed", 1)?;
    let pressures: Vec<f64> = match args.get(3) {
        None => vec![1e4, 1e6],
        Some(s) => s
            .split(',')
            .map(|x| {
                x.parse()
                    .map_err(|_| format!("pressures: cannot parse `{x}`"))
            })
            .collect::<Result<_, _>>()?,
    };
    let which: String = parse(args, 4, "protocols", "ADC".to_string())?;
    let params = AssemblyParams {
        grains: n,
        seed,
        ..AssemblyParams::default()
    };
    params.validate()?;
    println!(
        "# dynamic_g N={n} seed={seed} pressures={pressures:?}; load average at start {}",
        granpack_core::cpu::load_average_text()
    );
    let t0 = Instant::now();
    let mut states: Vec<(Protocol, Simulation)> = Vec::new();
    let need_a = which.contains('A') || which.contains('C');
    let a = if need_a {
        let a = assemble(Protocol::A, &params, &mut |_| {})?;
        eprintln!("A assembled at {:.0} s", t0.elapsed().as_secs_f64());
        Some(a)
    } else {
        None
    };
    if let (Some(a), true) = (&a, which.contains('A')) {
        states.push((Protocol::A, a.sim.clone()));
    }
    if which.contains('D') {
        let d = assemble(Protocol::D, &params, &mut |_| {})?;
        eprintln!("D assembled at {:.0} s", t0.elapsed().as_secs_f64());
        states.push((Protocol::D, d.sim));
    }
    if let (Some(a), true) = (&a, which.contains('C')) {
        // The random stream of assemble(C): the same C state as `assemble(Protocol::C, ..)`.
        let mut rng = Rng::stream(seed, Protocol::C as u64);
        let c = vibrate(&a.sim, &params, &mut rng, &mut |_| {})?;
        eprintln!("C assembled at {:.0} s", t0.elapsed().as_secs_f64());
        states.push((Protocol::C, c.sim));
    }
    for &p in &pressures {
        for (protocol, sim) in states.iter_mut() {
            if p > sim.target().pressure_scale * (1.0 + 1e-9) {
                let cycle = CycleParams {
                    p_min: sim.target().pressure_scale,
                    p_max: p,
                    ..CycleParams::default()
                };
                let s = load_to(sim, p, &cycle)?;
                eprintln!(
                    "{protocol} loaded to {p:.1e} Pa in {s} steps at {:.0} s",
                    t0.elapsed().as_secs_f64()
                );
            }
            report(&format!("{protocol} {p:.0e} Pa"), sim)?;
        }
    }
    println!(
        "# total {:.0} s, load average at end {}",
        t0.elapsed().as_secs_f64(),
        granpack_core::cpu::load_average_text()
    );
    Ok(())
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
