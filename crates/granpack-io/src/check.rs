//! What a state read from a file must satisfy to describe a physical packing. The readers
//! (checkpoints, LAMMPS data and dump, extended XYZ) refuse anything else with an error naming
//! the grain, the field and — in text files — the line; a valid state is never changed.
//!
//! The bounds are physical, not tuned: a number must be finite; a radius positive and below
//! half the shortest cell edge (a larger sphere overlaps its own periodic image); a grain
//! centre at most one cell length outside the cell (files written by granpack, LAMMPS, OVITO
//! and ASE hold wrapped coordinates, up to LAMMPS's re-neighbouring drift; unwrapped
//! coordinates of a long trajectory must be wrapped first, and a value such as 1e308 would
//! lose every digit in the wrapping); a speed, and the surface speed `|ω| R` of a spin, at
//! most the speed of light; a grain mass finite and positive.

use glam::DVec3;
use granpack_md::SimulationState;

/// The speed of light (m/s): no grain moves faster.
pub const MAX_SPEED: f64 = 299_792_458.0;

/// Check the cell edges: finite, positive, with a finite volume.
pub fn check_cell(lengths: DVec3) -> Result<(), String> {
    if !(lengths.is_finite()
        && lengths.min_element() > 0.0
        && lengths.element_product().is_finite())
    {
        return Err(format!(
            "cell lengths {:e} {:e} {:e} m must be finite and > 0, with a finite volume",
            lengths.x, lengths.y, lengths.z
        ));
    }
    Ok(())
}

/// Check a radius against the cell edges `lengths`.
pub fn check_radius(r: f64, lengths: DVec3) -> Result<(), String> {
    let half = 0.5 * lengths.min_element();
    if !(r.is_finite() && r > 0.0 && r < half) {
        return Err(format!(
            "radius {r:e} m must be > 0 and below half the shortest cell edge ({half:e} m)"
        ));
    }
    Ok(())
}

/// Check a grain centre `x` (relative to the cell origin) against the cell edges `lengths`.
pub fn check_position(x: DVec3, lengths: DVec3) -> Result<(), String> {
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        let (v, l) = (x[a], lengths[a]);
        if !(v.is_finite() && v >= -l && v <= 2.0 * l) {
            return Err(format!(
                "position {name} = {v:e} m is more than one cell length outside the cell [0, {l:e})"
            ));
        }
    }
    Ok(())
}

/// Check a velocity and a spin of a grain of radius `r`.
pub fn check_motion(v: DVec3, w: DVec3, r: f64) -> Result<(), String> {
    if !(v.is_finite() && v.length() <= MAX_SPEED) {
        return Err(format!(
            "velocity ({:e}, {:e}, {:e}) m/s is not finite or exceeds the speed of light",
            v.x, v.y, v.z
        ));
    }
    if !(w.is_finite() && w.length() * r <= MAX_SPEED) {
        return Err(format!(
            "angular velocity ({:e}, {:e}, {:e}) rad/s is not finite or turns the surface faster than light",
            w.x, w.y, w.z
        ));
    }
    Ok(())
}

/// Check a mass or a moment of inertia.
pub fn check_positive(value: f64, field: &str) -> Result<(), String> {
    if !(value.is_finite() && value > 0.0) {
        return Err(format!("{field} {value:e} must be finite and > 0"));
    }
    Ok(())
}

/// Check a whole simulation state (the public fields of a checkpoint; the MD driver's
/// [`granpack_md::Simulation::from_state`] checks the rest when it rebuilds the simulation).
/// Grains are numbered from 0, as in the code.
pub fn check_state(s: &SimulationState) -> Result<(), String> {
    let l = s.cell.lengths;
    check_cell(l)?;
    let g = &s.grains;
    g.check_consistent()?;
    for i in 0..g.len() {
        let r = g.radii[i];
        check_radius(r, l)
            .and_then(|_| check_position(g.positions[i], l))
            .and_then(|_| check_motion(g.velocities[i], g.spins[i], r))
            .and_then(|_| check_positive(g.masses[i], "mass"))
            .and_then(|_| check_positive(g.inertia[i], "moment of inertia"))
            .map_err(|e| format!("grain {i}: {e}"))?;
    }
    for (name, x) in [("time", s.time), ("dt", s.dt)] {
        if !(x.is_finite() && x >= 0.0) {
            return Err(format!("{name} {x:e} must be finite and >= 0"));
        }
    }
    for (name, v) in [
        ("strain_rate", s.strain_rate),
        ("strain_accel", s.strain_accel),
    ] {
        if !v.is_finite() {
            return Err(format!("{name} {v} must be finite"));
        }
    }
    Ok(())
}
