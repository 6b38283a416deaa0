//! Development probe: assemble one sample and print where the kinetic energy sits.
//! `cargo run --release -p granpack-protocol --example probe -- D 300 1e-3 [max_steps]`

use granpack_protocol::{AssemblyParams, Protocol, assemble};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let protocol: Protocol = args
        .get(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(Protocol::D);
    let grains = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(300);
    let inertia = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(1e-3);
    let max_steps = args.get(4).map(|s| s.parse().unwrap()).unwrap_or(2_000_000);
    let params = AssemblyParams {
        grains,
        assembly_inertia: inertia,
        max_steps,
        ..AssemblyParams::default()
    };
    let t = std::time::Instant::now();
    let mut last = 0.0;
    match assemble(protocol, &params, &mut |p| {
        if t.elapsed().as_secs_f64() - last > 10.0 {
            last = t.elapsed().as_secs_f64();
            eprintln!(
                "{} steps={} phi={:.4} P={:.3e} {:?}",
                p.stage, p.steps, p.packing_fraction, p.pressure, p.residuals
            );
        }
    }) {
        Ok(a) => {
            let m = &a.record.measurements;
            println!(
                "{protocol} N={grains} I={inertia}: phi={:.4} z*={:.3} f0={:.3} steps={} wall={:.1}s",
                m.packing_fraction,
                m.backbone_coordination,
                m.rattler_fraction,
                a.record.total_steps,
                a.record.wall_seconds
            );
        }
        Err(e) => println!("failed: {e}"),
    }
}
