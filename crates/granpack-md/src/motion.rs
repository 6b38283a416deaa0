//! Setting a state in motion for trajectory comparisons (bench-peers, the bit-identity
//! example): random translational and angular velocities.

use crate::SimulationState;
use granpack_core::{DVec3, Rng};

/// Give every grain a velocity with components uniform in [−speed, speed] and a spin with
/// components uniform in [−speed/R, speed/R] (R its radius), drawn from `Rng::new(seed)` grain
/// by grain (velocity, then spin), so that the same seed gives the same motion everywhere.
pub fn set_random_motion(state: &mut SimulationState, speed: f64, seed: u64) {
    let mut rng = Rng::new(seed);
    let mut cube = |s: f64| {
        DVec3::new(
            2.0 * rng.uniform() - 1.0,
            2.0 * rng.uniform() - 1.0,
            2.0 * rng.uniform() - 1.0,
        ) * s
    };
    let g = &mut state.grains;
    for k in 0..g.len() {
        g.velocities[k] = cube(speed);
        g.spins[k] = cube(speed / g.radii[k]);
    }
}
