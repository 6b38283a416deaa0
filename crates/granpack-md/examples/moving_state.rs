//! Write a moving copy of a checkpointed state: random velocities and spins (uniform in a
//! cube, `|v_a| ≤ v0`, `|ω_a| ≤ v0/R` per component, a fixed seed), with `v0` such that a grain
//! moves by about `MOVES` mean deflections over `STEPS` steps of the state's Δt, so that the
//! contacts load tangentially, slide, open and close. The input of the bit-identity check of
//! the force loop (`examples/bit_identity.sh`), as `cargo xtask bench-peers` sets its moving
//! state in motion.
//!
//! `cargo run --release -p granpack-md --example moving_state -- IN.ckpt OUT.ckpt STEPS MOVES`

use granpack_io::{Checkpoint, read_checkpoint, write_checkpoint};
use granpack_md::Simulation;
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let usage = "usage: moving_state IN.ckpt OUT.ckpt STEPS MOVES";
    let (Some(input), Some(output), Some(steps), Some(moves)) = (
        args.get(1).map(PathBuf::from),
        args.get(2).map(PathBuf::from),
        args.get(3).and_then(|a| a.parse::<f64>().ok()),
        args.get(4).and_then(|a| a.parse::<f64>().ok()),
    ) else {
        eprintln!("{usage}");
        return ExitCode::from(2);
    };
    let run = || -> Result<(), String> {
        let ckpt = read_checkpoint(&input).map_err(|e| e.to_string())?;
        let sim = Simulation::from_state(ckpt.state.clone()).map_err(|e| e.to_string())?;
        let contacts = sim.contacts();
        let mean_h =
            contacts.iter().map(|c| c.deflection).sum::<f64>() / contacts.len().max(1) as f64;
        let v0 = moves * mean_h / (steps * sim.dt());
        let mut state = ckpt.state;
        granpack_md::set_random_motion(&mut state, v0, 20261217);
        // Through the driver, so that the written state is one it accepts.
        let moving = Simulation::from_state(state).map_err(|e| e.to_string())?;
        write_checkpoint(
            &output,
            &Checkpoint {
                state: moving.state().clone(),
                rng: ckpt.rng,
                meta: ckpt.meta,
            },
        )
        .map_err(|e| e.to_string())?;
        println!(
            "moving_state: N={} v0={v0:.3e} m/s (mean deflection {mean_h:.3e} m, dt {:.3e} s)",
            moving.grains().len(),
            moving.dt()
        );
        Ok(())
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("moving_state: {e}");
            ExitCode::FAILURE
        }
    }
}
