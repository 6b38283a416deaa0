//! What the lever arms and the weak-contact rule do to the moduli of real states.
//!
//! `cargo run --release --example lever_arm_moduli -- STATE.ckpt... [FILE.data:P...]` prints,
//! per state (a checkpoint, or a LAMMPS data file and its pressure scale P in Pa: fresh contacts,
//! the same stiffness matrix without geometric terms, which do not read `F_T`), B and G
//! of the stiffness matrix with the MD law's arms `R − h/2` (the bridge's network, the default
//! options of the records: `options_for` with the frictional rattler rule), their relative
//! change when the arms are put at `R` (the rule before), and when the contacts at or below the
//! force threshold are dropped instead of kept as springs (`WeakContacts::Drop`), with the
//! number of such contacts and their share of `Σ K_N`.

use granpack::io::{Format, read_checkpoint};
use granpack::md::{MdParams, Simulation};
use granpack::moduli::{WeakContacts, compute};
use granpack::protocol::{network, options_for};
use std::path::Path;

fn main() {
    println!(
        "| state | P (Pa) | B (Pa) | G (Pa) | ΔB/B arms R | ΔG/G arms R | weak contacts | their Σ K_N share | ΔB/B weak dropped | ΔG/G weak dropped |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for arg in std::env::args().skip(1) {
        let (sim, name) = match arg.rsplit_once(".data:") {
            Some((stem, p)) => {
                let path = format!("{stem}.data");
                let particles = granpack::io::import(Path::new(&path), Format::LammpsData)
                    .expect("LAMMPS data");
                let pressure: f64 = p.parse().expect("pressure scale after ':'");
                let sim = particles
                    .to_simulation(MdParams::default(), pressure, Path::new(&path))
                    .expect("state");
                (sim, path)
            }
            None => {
                let ck = read_checkpoint(Path::new(&arg)).expect("checkpoint");
                (
                    Simulation::from_state(ck.state).expect("state"),
                    arg.clone(),
                )
            }
        };
        let net = network(&sim);
        let opts = options_for(&sim, true);
        let m = compute(&net, &opts).expect("moduli");
        let mut net_r = net.clone();
        for c in &mut net_r.contacts {
            c.arm_i = None;
            c.arm_j = None;
        }
        let mr = compute(&net_r, &opts).expect("moduli, arms R");
        let drop = granpack::moduli::ModuliOptions {
            weak_contacts: WeakContacts::Drop,
            ..opts.clone()
        };
        let md = compute(&net, &drop).expect("moduli, weak dropped");
        let weak: Vec<_> = net
            .contacts
            .iter()
            .filter(|c| c.normal_force <= opts.force_threshold)
            .collect();
        let kn_all: f64 = net.contacts.iter().map(|c| c.normal_stiffness).sum();
        let kn_weak: f64 = weak.iter().map(|c| c.normal_stiffness).sum();
        println!(
            "| {} | {:.3e} | {:.4e} | {:.4e} | {:+.2e} | {:+.2e} | {} | {:.1e} | {:+.2e} | {:+.2e} |",
            Path::new(&name).file_name().unwrap().to_string_lossy(),
            sim.pressure(),
            m.bulk,
            m.shear,
            mr.bulk / m.bulk - 1.0,
            mr.shear / m.shear - 1.0,
            weak.len(),
            kn_weak / kn_all,
            md.bulk / m.bulk - 1.0,
            md.shear / m.shear - 1.0,
        );
    }
}
