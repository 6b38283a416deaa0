//! The agreement on a **moving, sliding** state, with the LAMMPS lever arms on and off.
//!
//! The jammed state of the main comparison is given random velocities and spins (uniform in a
//! cube, `|v| ≤ v0`, `|ω| ≤ v0/R` per component, a fixed seed), with `v0` such that each grain
//! moves by about three mean overlaps over the run: the contacts load tangentially well beyond
//! `μ F_N/K_T` and slide, some open and new ones close. The state is exported as a LAMMPS data
//! file with its velocities and spins and imported back (fresh contacts, as LAMMPS starts), then
//! both codes step it with damping off and the same Δt, granpack once with
//! `LeverArm::Lammps` (the radii in the contact-point velocity, as `pair granular`) and once
//! with its default `LeverArm::Consistent` (`R − h/2`). The table reports the position
//! differences after the run (99th percentile, largest, grains above the tolerance), the
//! largest force difference and the fraction of granpack's contacts at the Coulomb limit at
//! the end.
//!
//! Where contacts slide, open and close, a round-off difference is amplified at the few
//! grains where it moves a discontinuity (a contact closing a step earlier, a sliding one
//! sticking): the largest difference over grains is an extreme value that grows with N and
//! with the steps and varies from run to run, while the bulk stays at round-off. So the check
//! holds the 99th percentile of the per-grain position differences to the round-off tolerance
//! ([`granpack_report::peers::MOVING_POS_TOL`]), and the table also gives the largest one and
//! the grains above the tolerance, for LAMMPS and for granpack's own divergence: the same run
//! on the grains numbered in reverse order, which changes the order of every force sum but
//! not the physics. Measured (`bench-peers --agreement-only`, 2026-12-18, LAMMPS lever arms),
//! of the largest displacement, LAMMPS against granpack and granpack reordered:
//! - 300 steps: N = 4000, 10 kPa: 99th percentile 9.2·10⁻¹¹ and 0 (the reversed sums give the
//!   same bits for most grains), largest 3.0·10⁻¹⁰ and 2.8·10⁻¹³; N = 32 000, 10 kPa: 99th
//!   percentile 1.7·10⁻¹⁰ and 6.3·10⁻¹¹, largest 3.3·10⁻⁹ and 4.8·10⁻¹⁰;
//! - 1000 steps: N = 4000, 10 kPa: 99th percentile 2.4·10⁻¹⁰ and 1.7·10⁻¹⁰, largest 6.7·10⁻⁹
//!   (3 grains above 10⁻⁹) and 2.6·10⁻¹⁰; N = 32 000, 10 kPa: 99th percentile 4.5·10⁻¹⁰ and
//!   3.7·10⁻¹⁰, largest 1.2·10⁻⁸ (20 grains above 10⁻⁹) and 4.5·10⁻⁹ (12 grains);
//! - at 1 MPa every figure is below 10⁻⁹.
//!
//! With the default lever arm the largest difference to LAMMPS is 10⁻⁵–10⁻³.

use super::error::{PeersError, io};
use super::lammps::{lammps_setup, read_frames, run_lammps};
use glam::DVec3;
use granpack_io::Format;
use granpack_md::{LeverArm, Simulation, StopReason};
use granpack_report::peers::{MovingRow, Spread};
use std::path::Path;

/// Compare granpack and LAMMPS on `sim0` set in motion, for each lever-arm convention.
pub fn compare_moving(
    lmp: &Path,
    sim0: &Simulation,
    label: &str,
    work: &Path,
    steps: u64,
) -> Result<Vec<MovingRow>, PeersError> {
    let dir = work.join(format!("{label}-moving"));
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    // Δt of the imported state, as the main comparison uses
    let mut params = *sim0.params();
    params.material.damping_ratio = 0.0;
    params.parallel_threshold = usize::MAX;
    let mean_h = {
        let c = sim0.contacts();
        c.iter().map(|c| c.deflection).sum::<f64>() / c.len().max(1) as f64
    };
    let dt = sim0.dt();
    let v0 = 3.0 * mean_h / (steps as f64 * dt);
    let mut state = sim0.state().clone();
    granpack_md::set_random_motion(&mut state, v0, 20261217);
    let moving = Simulation::from_state(state)?;
    let data = dir.join("state.data");
    granpack_io::export(&moving, Format::LammpsData, &data)?;
    let particles = granpack_io::import(&data, Format::LammpsData)?;

    let m = params.material;
    let skin = params.skin_fraction * sim0.mean_diameter();
    let input = format!(
        "{}neigh_modify delay 0 every 1 check yes\n\
         dump 1 all custom {steps} out.dump id x y z fx fy fz\ndump_modify 1 format float %.17g sort id\n\
         thermo {steps}\nrun {steps}\n",
        lammps_setup(&m, skin, dt)
    );
    run_lammps(lmp, &dir, &input, "moving")?;
    let frames = read_frames(&dir.join("out.dump"), &particles.ids)?;
    if frames.len() < 2 {
        return Err(PeersError::Lammps(format!(
            "{label}: dump has {} frames, expected 2",
            frames.len()
        )));
    }
    let mut rows = Vec::new();
    for arm in [LeverArm::Lammps, LeverArm::Consistent] {
        let mut p = params;
        p.lever_arm = arm;
        p.fixed_time_step = Some(dt);
        let run = |particles: &granpack_io::Particles| -> Result<_, PeersError> {
            let mut sim = particles.to_simulation(p, sim0.target().pressure_scale, &data)?;
            let start: Vec<DVec3> = sim.grains().positions.clone();
            if let StopReason::Instability { detail } = sim.run_steps(steps) {
                return Err(PeersError::Unstable {
                    label: label.to_string(),
                    detail,
                });
            }
            Ok((start, sim))
        };
        let (start, sim) = run(&particles)?;
        let (_, reversed) = run(&reversed_order(&particles))?;
        let cell = *sim.cell();
        let end = &sim.grains().positions;
        let dist = |a: &[DVec3], b: &[DVec3]| -> Vec<f64> {
            a.iter()
                .zip(b)
                .map(|(x, y)| cell.branch(*x - *y).length())
                .collect()
        };
        let disp = dist(&start, end).into_iter().fold(0.0, f64::max);
        let reversed_end: Vec<DVec3> = reversed.grains().positions.iter().rev().copied().collect();
        let lammps_diff = Spread::of(&dist(&frames[1].0, end), disp);
        let reorder_diff = Spread::of(&dist(&reversed_end, end), disp);
        let contacts = sim.contacts();
        let mean_fn =
            contacts.iter().map(|c| c.normal_force).sum::<f64>() / contacts.len().max(1) as f64;
        let force_err = frames[1]
            .1
            .iter()
            .zip(sim.forces())
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f64::max)
            / mean_fn;
        let a = sim.mean_diameter();
        rows.push(MovingRow {
            label: label.to_string(),
            lever_arm: arm,
            grains: end.len(),
            steps,
            dt,
            sliding_fraction: contacts.iter().filter(|c| c.sliding).count() as f64
                / contacts.len().max(1) as f64,
            max_disp_diam: disp / a,
            pos_err_diam: lammps_diff.largest * disp / a,
            pos_err: lammps_diff,
            reorder_err: reorder_diff,
            force_err,
        });
    }
    Ok(rows)
}

/// The same grains numbered in reverse order.
fn reversed_order(p: &granpack_io::Particles) -> granpack_io::Particles {
    let rev = |v: &[DVec3]| v.iter().rev().copied().collect::<Vec<_>>();
    granpack_io::Particles {
        cell: p.cell,
        positions: rev(&p.positions),
        radii: p.radii.iter().rev().copied().collect(),
        velocities: rev(&p.velocities),
        spins: rev(&p.spins),
        ids: p.ids.iter().rev().copied().collect(),
        densities: p
            .densities
            .as_ref()
            .map(|d| d.iter().rev().copied().collect()),
    }
}
