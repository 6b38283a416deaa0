//! Grow a monodisperse gas and time elastic runs at several neighbour-shell widths.
//!
//! `cargo run --release -p granpack-ed --example explore -- N PHI K GROWTH_RATE SHELLS SEED`
//! e.g. `-- 4000 0.63 1000 0.03 0,0.05,0.1 1` (shell 0 = automatic). Prints collisions per
//! CPU-second, events and rebuilds per collision, and the pressure against Carnahan–Starling.
use granpack_core::Rng;
use granpack_ed::*;
/// CPU time (s) of this single-threaded example; NaN where it cannot be read.
fn cpu() -> f64 {
    granpack_core::cpu::thread_cpu_seconds().unwrap_or(f64::NAN)
}
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(4000);
    let phi: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(0.45);
    let k: f64 = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(200.0);
    let rate: f64 = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(0.01);
    let shells: Vec<f64> = args
        .get(5)
        .map(|s| s.split(',').map(|x| x.parse().unwrap()).collect())
        .unwrap_or(vec![0.1]);
    let seed: u64 = args.get(6).map(|s| s.parse().unwrap()).unwrap_or(1);
    let radii = vec![0.5e-3; n];
    let masses = vec![1.3e-6; n];
    let mut rng = Rng::new(seed);
    let p = GrowParams {
        growth_rate: rate,
        ..Default::default()
    };
    let c0 = cpu();
    let g = match grow_gas_with(&radii, &masses, phi, &p, &mut rng) {
        Ok(g) => g,
        Err(e) => {
            println!("grow error: {e}");
            return;
        }
    };
    let r = &g.report;
    println!(
        "grow: coll/grain {:.1} wall {:.3}s cpu {:.3}s Z_therm {:.4} events/coll {:.3} rebuilds/coll {:.3}",
        r.collisions_per_grain,
        r.wall_seconds,
        cpu() - c0,
        r.reduced_pressure,
        r.events as f64 / r.collisions as f64,
        r.rebuilds as f64 / r.collisions as f64
    );
    for shell in shells {
        let cp = ColliderParams {
            shell: if shell > 0.0 { Some(shell) } else { None },
            ..Default::default()
        };
        let c0 = cpu();
        let m = mix_with(
            &g.cell,
            &g.positions,
            &radii,
            &masses,
            &g.velocities,
            k,
            &cp,
        )
        .unwrap();
        let c1 = cpu() - c0;
        let r = &m.report;
        println!(
            "mix shell {shell}: coll {} wall {:.3}s cpu {:.3}s {:.3e} coll/cpu-s Z {:.4} CS {:.4} err {:+.3}% events/coll {:.3} rebuilds/coll {:.3}",
            r.collisions,
            r.wall_seconds,
            c1,
            r.collisions as f64 / c1,
            r.reduced_pressure,
            carnahan_starling(phi),
            100.0 * (r.reduced_pressure / carnahan_starling(phi) - 1.0),
            r.events as f64 / r.collisions as f64,
            r.rebuilds as f64 / r.collisions as f64
        );
    }
}
