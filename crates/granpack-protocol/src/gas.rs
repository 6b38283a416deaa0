//! The initial dilute gas: random sequential addition in the periodic cell and the granular
//! temperature of its velocities.

use super::*;

/// Make the initial gas: positions in a cubic cell; grains at rest, or with the event-driven
/// velocities rescaled to the granular temperature of [`AssemblyParams::gas_velocities`].
pub fn gas(params: &AssemblyParams, rng: &mut Rng) -> Result<(Cell, Grains), ProtocolError> {
    params.validate()?;
    let n = params.grains;
    let a = params.diameter;
    let radii = vec![0.5 * a; n];
    let grains_at = |pos: Vec<DVec3>| Grains::at_rest(pos, radii.clone(), &params.md.material);
    match params.gas_method {
        GasMethod::Growth => {
            let g = grains_at(vec![DVec3::ZERO; n]);
            let gas = granpack_ed::grow_gas(&g.radii, &g.masses, params.gas_packing_fraction, rng)
                .map_err(GasError::Growth)?;
            let mut grains = grains_at(gas.positions);
            let phi = params.gas_packing_fraction;
            let volume = gas.cell.volume();
            if let Some(kt) = params
                .gas_velocities
                .temperature(n, volume, phi, params.pressure)
            {
                let kt_ed = granular_temperature(&grains.masses, &gas.velocities);
                if !(kt_ed.is_finite() && kt_ed > 0.0) {
                    return Err(GasError::NoKineticEnergy { kt: kt_ed }.into());
                }
                let scale = (kt / kt_ed).sqrt();
                grains.velocities = gas.velocities.iter().map(|v| *v * scale).collect();
            }
            Ok((gas.cell, grains))
        }
        GasMethod::RandomSequentialAddition => {
            let (cell, pos) = random_sequential_addition(n, a, params.gas_packing_fraction, rng)?;
            Ok((cell, grains_at(pos)))
        }
    }
}

/// Granular temperature k T = (2/3) E_kin / N (J) of translational `velocities`.
pub fn granular_temperature(masses: &[f64], velocities: &[DVec3]) -> f64 {
    let ke: f64 = masses
        .iter()
        .zip(velocities)
        .map(|(m, v)| 0.5 * m * v.length_squared())
        .sum();
    2.0 / 3.0 * ke / masses.len().max(1) as f64
}

/// Random sequential addition of `n` grains of diameter `a` in a cubic cell at packing
/// fraction `phi` (use only for φ ≲ 0.35; linked cells make it O(N)).
pub fn random_sequential_addition(
    n: usize,
    a: f64,
    phi: f64,
    rng: &mut Rng,
) -> Result<(Cell, Vec<DVec3>), ProtocolError> {
    let edge = (n as f64 * std::f64::consts::PI / 6.0 * a * a * a / phi).cbrt();
    let cell = Cell::cubic(edge);
    let bins = ((edge / a).floor() as usize).max(1);
    let bin_len = edge / bins as f64;
    let mut grid: Vec<Vec<u32>> = vec![Vec::new(); bins * bins * bins];
    let mut pos: Vec<DVec3> = Vec::with_capacity(n);
    let budget = 2000 * n as u64 + 100_000;
    let mut tries = 0u64;
    let bin_of = |p: DVec3| {
        let b = |x: f64| ((x / bin_len) as usize).min(bins - 1);
        (b(p.x), b(p.y), b(p.z))
    };
    while pos.len() < n {
        tries += 1;
        if tries > budget {
            return Err(GasError::SequentialAddition {
                placed: pos.len(),
                grains: n,
                packing_fraction: phi,
            }
            .into());
        }
        let p = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * edge;
        let (bx, by, bz) = bin_of(p);
        let mut free = true;
        let span = if bins >= 3 { 1i64 } else { 0 };
        'search: for dx in -span..=span {
            for dy in -span..=span {
                for dz in -span..=span {
                    let w = |b: usize, d: i64| ((b as i64 + d).rem_euclid(bins as i64)) as usize;
                    let cellidx = (w(bx, dx) * bins + w(by, dy)) * bins + w(bz, dz);
                    let list = if bins >= 3 { &grid[cellidx] } else { &grid[0] };
                    for &q in list {
                        if cell.branch(pos[q as usize] - p).length_squared() < a * a {
                            free = false;
                            break 'search;
                        }
                    }
                }
            }
        }
        if free {
            let idx = if bins >= 3 {
                (bx * bins + by) * bins + bz
            } else {
                0
            };
            grid[idx].push(pos.len() as u32);
            pos.push(p);
        }
    }
    Ok((cell, pos))
}
