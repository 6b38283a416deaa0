//! # granpack-ed
//!
//! The event-driven hard-sphere collider of granpack. It makes the paper's granular gas
//! (N non-overlapping grains at Φ0 = 0.45 in a cubic cell, which random sequential addition
//! cannot reach) by Lubachevsky–Stillinger growth, and it mixes a dilated jammed state with
//! elastic collisions for protocol C (SPEC §5).
//!
//! ## Algorithm
//!
//! Hard spheres of any radii fly ballistically between instantaneous elastic collisions in a
//! periodic orthorhombic cell ([`Collider`]):
//!
//! - **Lazy positions**: each grain stores its position at its own time and is advanced only
//!   when it takes part in an event.
//! - **One event per grain**: each grain has exactly one scheduled next event — a collision
//!   with one partner, or the exit from its neighbour shell — kept in a 4-ary tournament-tree
//!   calendar (O(log N) per reschedule, earliest event at the root, ties to the lower grain index). A prediction records the
//!   partner's collision counter; when the event comes up and the counter has moved, the
//!   prediction is stale and the grain is simply re-predicted (lazy invalidation).
//! - **Neighbour shells**: each grain has a list centre c_i (its position at the last rebuild)
//!   and a symmetric neighbour list of all grains j with |c_i − c_j| < σ_ij + 2δ. While every
//!   grain stays within δ of its centre only listed pairs can touch; leaving the shell is an
//!   event that rebuilds that grain's list from a cell grid of list centres.
//! - **Collision times** from the cancellation-free root
//!   `t = 2 f0 / (−f1 + √(f1² − 2 f2 f0))` with `f0 = r² − σ²`, `f1 = 2 (r·v − σσ')`,
//!   `f2 = 2 (v² − σ'²)` (σ' the growth rate of the contact distance), exact for grazing
//!   pairs. An overlapping pair that approaches collides at once, one that recedes is ignored;
//!   time never runs backwards.
//! - **Collisions** are elastic in the frame of the growing surfaces: the normal relative
//!   velocity becomes `u' = 2σ' − u` (plain reflection `u' = −u` without growth); momentum is
//!   conserved exactly, energy too without growth.
//!
//! [`grow_gas`] starts from a random dilute state (random sequential addition at reduced size,
//! Φ = 0.2 or half the target) and grows all diameters in proportion (Lubachevsky–Stillinger)
//! until the target packing fraction, rescaling the velocities to the reference temperature
//! every two collisions per grain, then thermalizes at fixed size. [`mix`] runs a given state
//! until the mean number of collisions per grain reaches a target.
//!
//! ## Performance
//!
//! Single thread, N = 4000: see `docs/collider.md` for the figures (collisions per CPU-second
//! at Φ = 0.45 and in protocol C's mixing state, base against this version in the same run,
//! callgrind instruction counts) and what was changed without changing a bit of any
//! trajectory. The pair times of a grain are computed four neighbours at a time (packed
//! arithmetic; [`Collider::run`] dispatches at run time, through `pulp`, to a build for AVX2
//! when the CPU has it, with the same IEEE operations, so results do not depend on the CPU). Run `cargo bench -p granpack-ed` (collisions per
//! CPU-second) and `examples/trajectory.rs` (fingerprints for bit-identity checks) to measure
//! again.
//!
//! ## Units and conventions
//!
//! SI throughout (m, kg, s, J). The temperature is defined from the kinetic energy per grain,
//! `k T = (2/3) E_kin / N` (the total momentum is zero in the states this crate makes; we do
//! not subtract the three centre-of-mass degrees of freedom). The reduced pressure is the
//! collision virial `P V / (N k T) = 1 + Σ σ_ij |Δp_ij| / (3 N k T t)` over a run of duration
//! t. "Collisions per grain" counts each collision for both grains: `2 C / N`. Velocities made
//! by [`grow_gas`] are Maxwellian at the reference temperature [`reference_kt`], where the
//! thermal speed √(kT/m̄) is one mean diameter per second.
//!
//! ```
//! use granpack_core::Rng;
//! use granpack_ed::{carnahan_starling, grow_gas, mix};
//!
//! let n = 250;
//! let radii = vec![0.5e-3; n];
//! let masses = vec![1.3e-6; n];
//! let mut rng = Rng::new(1);
//! let gas = grow_gas(&radii, &masses, 0.30, &mut rng)?;
//! assert!((gas.report.packing_fraction - 0.30).abs() < 1e-12);
//! let mixed = mix(&gas.cell, &gas.positions, &radii, &masses, &gas.velocities, 50.0)?;
//! assert!(mixed.report.collisions_per_grain >= 50.0);
//! // Roughly the Carnahan–Starling pressure (a small, short run: ±10 %).
//! let z = mixed.report.reduced_pressure;
//! assert!((z / carnahan_starling(0.30) - 1.0).abs() < 0.1, "Z = {z}");
//! # Ok::<(), granpack_ed::EdError>(())
//! ```

mod calendar;
mod engine;
mod jam;

pub use engine::{Collider, ColliderParams, Halt, auto_shell};
pub use jam::{JamParams, jam};

use glam::DVec3;
use granpack_core::{Cell, Rng};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Errors of the collider: bad input, an invalid starting state, or a run that cannot finish.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EdError {
    /// Inconsistent or non-physical input (lengths, NaN, non-positive radius or mass, …).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// Two grains of the starting state overlap by more than the tolerance.
    #[error(
        "grains {i} and {j} overlap at start: distance {distance:e} m < contact distance {contact:e} m \
         (overlap {relative:e} of the contact distance)"
    )]
    Overlap {
        /// First grain.
        i: usize,
        /// Second grain.
        j: usize,
        /// Their centre distance (m).
        distance: f64,
        /// Their contact distance σ_ij (m).
        contact: f64,
        /// Overlap (σ_ij − distance)/σ_ij.
        relative: f64,
    },
    /// The cell is too small for unambiguous periodic images (too few grains for the density).
    #[error(
        "cell edge {edge:e} m is too small: every edge must exceed 4 R_max = {needed:e} m \
         (use more grains or a lower packing fraction)"
    )]
    CellTooSmall {
        /// Shortest cell edge (m).
        edge: f64,
        /// Required lower bound (m).
        needed: f64,
    },
    /// Growth could not reach the target packing fraction.
    #[error(
        "growth stopped at packing fraction {reached:.6} before the target {target}: {reason} \
         after {collisions} collisions"
    )]
    TargetUnreachable {
        /// Packing fraction reached.
        reached: f64,
        /// Target packing fraction.
        target: f64,
        /// Collisions processed.
        collisions: u64,
        /// What stopped it (jammed: pressure above the limit; or the event budget ran out).
        reason: String,
    },
    /// Nothing can ever collide (no relative motion), so a collision target cannot be reached.
    #[error("no collision can happen ({0})")]
    NoCollisions(String),
}

/// The reference Carnahan–Starling compressibility factor `Z = (1 + η + η² − η³)/(1 − η)³`
/// of the hard-sphere fluid at packing fraction `phi` (reference README).
pub fn carnahan_starling(phi: f64) -> f64 {
    (1.0 + phi + phi * phi - phi * phi * phi) / (1.0 - phi).powi(3)
}

/// Carnahan–Starling contact value of the pair distribution, `g(σ) = (1 − η/2)/(1 − η)³`.
pub fn contact_value(phi: f64) -> f64 {
    (1.0 - 0.5 * phi) / (1.0 - phi).powi(3)
}

/// Enskog collision rate per grain (1/s) of a monodisperse hard-sphere fluid:
/// `Γ = 4 n σ² g(σ) √(π k T / m)`, with `n` the number density (1/m³), `sigma` the diameter
/// (m), `g` the contact value, `kt` k T (J) and `mass` (kg).
pub fn enskog_collision_rate(n: f64, sigma: f64, g: f64, kt: f64, mass: f64) -> f64 {
    4.0 * n * sigma * sigma * g * (std::f64::consts::PI * kt / mass).sqrt()
}

/// The reference temperature k T (J) of the velocities [`grow_gas`] makes: the thermal speed
/// √(kT/m̄) equals one mean diameter per second (m̄ the mean mass).
pub fn reference_kt(radii: &[f64], masses: &[f64]) -> f64 {
    let n = radii.len().max(1) as f64;
    let mean_d = 2.0 * radii.iter().sum::<f64>() / n;
    let mean_m = masses.iter().sum::<f64>() / n;
    mean_m * mean_d * mean_d
}

/// Measurements of one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EdReport {
    /// Collisions in the run.
    pub collisions: u64,
    /// Mean collisions per grain in the run, `2 C / N`.
    pub collisions_per_grain: f64,
    /// Duration of the run (s).
    pub time: f64,
    /// Mean free time: `N t / (2 C)` (s).
    pub mean_free_time: f64,
    /// Reduced pressure `P V / (N k T) = 1 + Σ σ_ij |Δp_ij| / (3 N k T t)` over the run
    /// (for [`grow_gas`]: over the thermalization at fixed size).
    pub reduced_pressure: f64,
    /// Total kinetic energy at the end (J).
    pub kinetic_energy: f64,
    /// k T = (2/3) E_kin / N at the end (J).
    pub kt: f64,
    /// Total momentum at the end (kg m/s).
    pub momentum: DVec3,
    /// Wall-clock duration (s).
    pub wall_seconds: f64,
    /// Packing fraction at the end.
    pub packing_fraction: f64,
    /// Events processed (collisions, stale predictions, neighbour-shell exits).
    pub events: u64,
    /// Neighbour-list rebuilds (shell exits).
    pub rebuilds: u64,
    /// Collisions of each grain in the run.
    pub grain_collisions: Vec<u32>,
}

/// A state made by [`grow_gas`] or [`mix`], at the end of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GasState {
    /// The periodic cell.
    pub cell: Cell,
    /// Positions (m), wrapped into `[0, L)`.
    pub positions: Vec<DVec3>,
    /// Velocities (m/s).
    pub velocities: Vec<DVec3>,
    /// Measurements of the run.
    pub report: EdReport,
}

/// Parameters of [`grow_gas_with`]. `Default` is what [`grow_gas`] uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GrowParams {
    /// Growth rate γ of the diameters relative to the thermal speed: `dσ_i/dt = γ (σ_i/σ̄) √(kT/m̄)`
    /// (σ̄, m̄ mean diameter and mass). The default 0.01 is slow compared with the fluid's
    /// relaxation at Φ ≤ 0.45 (≈ 330 collisions per grain of growth to 0.45, after which the
    /// pressure is within ~1 % of equilibrium and the thermalization removes the rest) and
    /// still fast enough to avoid crystallization on the way to 0.60. Faster growth jams
    /// earlier (measured at N = 4000: 0.05 reaches 0.63 nearly jammed, Z ≈ 500; 0.1 jams at
    /// Φ ≈ 0.62; 0.3 at ≈ 0.58); 0.01 towards an unreachable target jams at Φ ≈ 0.64.
    pub growth_rate: f64,
    /// Packing fraction of the random start (random sequential addition of non-overlapping
    /// grains at reduced size; at most half the target). Growth from points (0) works too
    /// but spends its first collisions in a very dilute gas.
    pub start_phi: f64,
    /// Collisions per grain at fixed size after growth (thermalization).
    pub thermalize_collisions_per_grain: f64,
    /// Event budget of the growth: at most this many collisions per grain (`2 C / N`).
    pub max_collisions_per_grain: f64,
    /// The growth stops with [`EdError::TargetUnreachable`] ("jammed") when the reduced
    /// pressure over a rescaling window exceeds this.
    pub jam_pressure: f64,
    /// Numerical parameters of the collider.
    pub collider: ColliderParams,
}

impl Default for GrowParams {
    fn default() -> Self {
        Self {
            growth_rate: 0.01,
            start_phi: 0.2,
            thermalize_collisions_per_grain: 10.0,
            max_collisions_per_grain: 20_000.0,
            jam_pressure: 1e5,
            collider: ColliderParams::default(),
        }
    }
}

fn report_of(
    c: &Collider,
    t0: f64,
    c0: u64,
    vir0: f64,
    ev0: u64,
    rb0: u64,
    counts0: &[u32],
    kt_window: f64,
    wall: Instant,
) -> EdReport {
    let n = c.len() as f64;
    let collisions = c.collisions() - c0;
    let time = c.time() - t0;
    let ke = c.kinetic_energy();
    let kt = 2.0 / 3.0 * ke / n;
    let reduced_pressure = 1.0 + (c.virial() - vir0) / (3.0 * n * kt_window * time);
    EdReport {
        collisions,
        collisions_per_grain: 2.0 * collisions as f64 / n,
        time,
        mean_free_time: n * time / (2.0 * collisions as f64),
        reduced_pressure,
        kinetic_energy: ke,
        kt,
        momentum: c.momentum(),
        wall_seconds: wall.elapsed().as_secs_f64(),
        packing_fraction: c.packing_fraction(),
        events: c.events() - ev0,
        rebuilds: c.rebuilds() - rb0,
        grain_collisions: c
            .grain_collisions()
            .iter()
            .zip(counts0)
            .map(|(a, b)| a.wrapping_sub(*b))
            .collect(),
    }
}

/// Run `c` until `2 C / N` more collisions per grain, measuring as it goes.
fn run_mixing(
    c: &mut Collider,
    collisions_per_grain: f64,
    wall: Instant,
) -> Result<EdReport, EdError> {
    let n = c.len() as u64;
    let (t0, c0, vir0, ev0, rb0) = (
        c.time(),
        c.collisions(),
        c.virial(),
        c.events(),
        c.rebuilds(),
    );
    let counts0 = c.grain_collisions().to_vec();
    let kt = 2.0 / 3.0 * c.kinetic_energy() / n as f64;
    let target = c0 + (collisions_per_grain * n as f64 / 2.0).ceil() as u64;
    // Budget against states in which grains fly forever without meeting: many shell exits
    // in a row without a collision.
    let chunk = 1000 * n + 1_000_000;
    loop {
        let before = c.collisions();
        match c.run(target, f64::INFINITY, chunk) {
            Halt::Collisions => break,
            Halt::NoEvents => {
                return Err(EdError::NoCollisions(
                    "no event is scheduled: the grains do not move relative to each other".into(),
                ));
            }
            Halt::Budget | Halt::Time => {
                if c.collisions() == before {
                    return Err(EdError::NoCollisions(format!(
                        "{chunk} events in a row without a collision (grains move without meeting)"
                    )));
                }
            }
        }
    }
    c.synchronize();
    Ok(report_of(c, t0, c0, vir0, ev0, rb0, &counts0, kt, wall))
}

fn state_of(c: &Collider, report: EdReport) -> GasState {
    GasState {
        cell: *c.cell(),
        positions: c.positions(),
        velocities: c.velocities(),
        report,
    }
}

/// Lubachevsky–Stillinger growth with the default [`GrowParams`]; see [`grow_gas_with`].
pub fn grow_gas(
    radii: &[f64],
    masses: &[f64],
    target_phi: f64,
    rng: &mut Rng,
) -> Result<GasState, EdError> {
    grow_gas_with(radii, masses, target_phi, &GrowParams::default(), rng)
}

/// Lubachevsky–Stillinger growth from a random dilute state in a cubic cell.
///
/// The cell edge is chosen so that the grains at their final radii `radii` (m, exactly) fill
/// the fraction `target_phi`. Grains start at random non-overlapping positions (random
/// sequential addition at radii `R_i s0`, packing fraction `min(start_phi, target_phi / 2)`)
/// with Maxwellian velocities at the reference temperature [`reference_kt`] (zero total momentum),
/// and all radii grow in proportion, at the rate `params.growth_rate` relative to the thermal
/// speed. Every two collisions per grain the velocities are rescaled back to the reference
/// temperature (growth collisions heat the gas). At full size the growth stops, velocities are
/// rescaled once more and the gas is thermalized for
/// `params.thermalize_collisions_per_grain` collisions per grain at fixed size. The report's
/// counts and time cover growth and thermalization; its pressure covers the thermalization.
///
/// Errors: [`EdError::TargetUnreachable`] if the system jams (pressure above
/// `params.jam_pressure`) or the event budget runs out first; [`EdError::CellTooSmall`] if
/// there are too few grains for the cell to hold them at that density;
/// [`EdError::InvalidInput`] for bad arguments.
pub fn grow_gas_with(
    radii: &[f64],
    masses: &[f64],
    target_phi: f64,
    params: &GrowParams,
    rng: &mut Rng,
) -> Result<GasState, EdError> {
    let wall = Instant::now();
    let n = radii.len();
    if !(target_phi.is_finite() && target_phi > 0.0 && target_phi < 1.0) {
        return Err(EdError::InvalidInput(format!(
            "target packing fraction {target_phi} must be in (0, 1)"
        )));
    }
    if !(params.growth_rate.is_finite() && params.growth_rate > 0.0) {
        return Err(EdError::InvalidInput(format!(
            "growth rate {} must be > 0",
            params.growth_rate
        )));
    }
    if n < 2 || masses.len() != n {
        return Err(EdError::InvalidInput(format!(
            "need ≥ 2 grains with one mass each ({n} radii, {} masses)",
            masses.len()
        )));
    }
    if radii
        .iter()
        .chain(masses)
        .any(|x| !(x.is_finite() && *x > 0.0))
    {
        return Err(EdError::InvalidInput(
            "radii and masses must be finite and > 0".into(),
        ));
    }
    let solid: f64 =
        radii.iter().map(|r| r.powi(3)).sum::<f64>() * 4.0 / 3.0 * std::f64::consts::PI;
    let edge = (solid / target_phi).cbrt();
    let cell = Cell::cubic(edge);
    let kt = reference_kt(radii, masses);
    let s0 = (params.start_phi.min(0.5 * target_phi) / target_phi).cbrt();
    let positions = random_sequential(radii, s0, edge, rng)?;
    let velocities = maxwellian(masses, kt, rng);
    let mean_d = 2.0 * radii.iter().sum::<f64>() / n as f64;
    let mean_m = masses.iter().sum::<f64>() / n as f64;
    let rate = params.growth_rate * (kt / mean_m).sqrt() / mean_d;
    let mut c = Collider::with_growth(
        &cell,
        &positions,
        radii,
        masses,
        &velocities,
        &params.collider,
        s0,
        rate,
    )?;
    let target_ke = 1.5 * n as f64 * kt;
    let budget = (params.max_collisions_per_grain * n as f64 / 2.0).ceil() as u64;
    let window = n as u64; // two collisions per grain
    loop {
        let t_end = c.time() + (1.0 - c.scale()) / c.growth_rate();
        let (t0, v0, ke0) = (c.time(), c.virial(), c.kinetic_energy());
        let stop = (c.collisions() + window).min(budget);
        let halt = c.run(stop, t_end, u64::MAX);
        let dt = c.time() - t0;
        // kT averaged over the window (growth collisions heat the gas between rescalings).
        let kt_win = (ke0 + c.kinetic_energy()) / (3.0 * n as f64);
        let z = 1.0 + (c.virial() - v0) / (3.0 * n as f64 * kt_win * dt);
        let fail = |reason: String, c: &Collider| EdError::TargetUnreachable {
            reached: c.packing_fraction(),
            target: target_phi,
            collisions: c.collisions(),
            reason,
        };
        if halt == Halt::Time {
            c.synchronize();
            let f = (target_ke / c.kinetic_energy()).sqrt();
            c.scale_velocities(f);
            c.set_growth(1.0, 0.0);
            break;
        }
        if z.is_nan() || z > params.jam_pressure {
            return Err(fail(
                format!(
                    "jammed (reduced pressure {z:.3e} > {:.1e})",
                    params.jam_pressure
                ),
                &c,
            ));
        }
        if c.collisions() >= budget {
            return Err(fail(
                format!(
                    "event budget of {} collisions per grain exhausted",
                    params.max_collisions_per_grain
                ),
                &c,
            ));
        }
        let s = c.scale();
        let f = (target_ke / c.kinetic_energy()).sqrt();
        c.scale_velocities(f);
        c.set_growth(s, rate);
    }
    // Thermalization at fixed size: its pressure is the one reported.
    let (t_g, c_g, ev_g, rb_g) = (c.time(), c.collisions(), c.events(), c.rebuilds());
    let mut rep = run_mixing(&mut c, params.thermalize_collisions_per_grain, wall)?;
    rep.collisions += c_g;
    rep.collisions_per_grain = 2.0 * rep.collisions as f64 / n as f64;
    rep.time += t_g;
    rep.mean_free_time = n as f64 * rep.time / (2.0 * rep.collisions as f64);
    rep.events += ev_g;
    rep.rebuilds += rb_g;
    rep.grain_collisions = c.grain_collisions().to_vec();
    Ok(state_of(&c, rep))
}

/// Random sequential addition: grains of radii `radii · s0` placed one after the other at
/// uniformly random positions in a cubic cell of edge `edge`, each retried until it overlaps
/// none placed before (largest first).
fn random_sequential(
    radii: &[f64],
    s0: f64,
    edge: f64,
    rng: &mut Rng,
) -> Result<Vec<DVec3>, EdError> {
    let n = radii.len();
    let mut pos = vec![DVec3::ZERO; n];
    if s0 <= 0.0 {
        for p in &mut pos {
            *p = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * edge;
        }
        return Ok(pos);
    }
    let rmax = radii.iter().cloned().fold(0.0, f64::max) * s0;
    let dims = ((edge / (2.0 * rmax)).floor() as usize).clamp(1, 1 << 10);
    let dims = if dims < 3 { 1 } else { dims };
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); dims * dims * dims];
    let cell_of = |p: DVec3| -> [usize; 3] {
        let f = |x: f64| (((x / edge) * dims as f64) as usize).min(dims - 1);
        [f(p.x), f(p.y), f(p.z)]
    };
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| radii[b].total_cmp(&radii[a]));
    let cell = Cell::cubic(edge);
    let tries_max = 100_000;
    for &i in &order {
        let ri = radii[i] * s0;
        let mut placed = false;
        for _ in 0..tries_max {
            let p = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * edge;
            let c = cell_of(p);
            let mut ok = true;
            let span: &[usize] = if dims == 1 { &[0] } else { &[dims - 1, 0, 1] };
            'scan: for &oa in span {
                for &ob in span {
                    for &oc in span {
                        let k = (((c[0] + oa) % dims) * dims + (c[1] + ob) % dims) * dims
                            + (c[2] + oc) % dims;
                        for &j in &cells[k] {
                            let j = j as usize;
                            let sig = ri + radii[j] * s0;
                            if cell.branch(pos[j] - p).length_squared() < sig * sig {
                                ok = false;
                                break 'scan;
                            }
                        }
                    }
                }
            }
            if ok {
                pos[i] = p;
                cells[(c[0] * dims + c[1]) * dims + c[2]].push(i as u32);
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(EdError::InvalidInput(format!(
                "random sequential addition could not place grain {i} in {tries_max} tries (start_phi too high)"
            )));
        }
    }
    Ok(pos)
}

/// Maxwellian velocities at temperature `kt` with zero total momentum, scaled so that the
/// kinetic energy is exactly `(3/2) N kT`.
pub fn maxwellian(masses: &[f64], kt: f64, rng: &mut Rng) -> Vec<DVec3> {
    let mut v: Vec<DVec3> = masses
        .iter()
        .map(|m| DVec3::new(rng.normal(), rng.normal(), rng.normal()) * (kt / m).sqrt())
        .collect();
    let mt: f64 = masses.iter().sum();
    let p: DVec3 = v.iter().zip(masses).map(|(v, m)| *v * *m).sum();
    let vc = p / mt;
    for x in &mut v {
        *x -= vc;
    }
    let ke: f64 = v
        .iter()
        .zip(masses)
        .map(|(v, m)| 0.5 * m * v.length_squared())
        .sum();
    if ke > 0.0 {
        let f = (1.5 * masses.len() as f64 * kt / ke).sqrt();
        for x in &mut v {
            *x *= f;
        }
    }
    v
}

/// Elastic mixing with the default [`ColliderParams`]; see [`mix_with`].
pub fn mix(
    cell: &Cell,
    positions: &[DVec3],
    radii: &[f64],
    masses: &[f64],
    velocities: &[DVec3],
    collisions_per_grain: f64,
) -> Result<GasState, EdError> {
    mix_with(
        cell,
        positions,
        radii,
        masses,
        velocities,
        collisions_per_grain,
        &ColliderParams::default(),
    )
}

/// Elastic event-driven run from a given non-overlapping state until the mean number of
/// collisions per grain (`2 C / N`) reaches `collisions_per_grain` (protocol C uses 50).
///
/// The state is refused with [`EdError::Overlap`] if a pair overlaps by more than
/// `params.overlap_tolerance` of its contact distance. Energy and momentum are conserved; the
/// returned positions are at the time of the last collision, wrapped into `[0, L)`.
pub fn mix_with(
    cell: &Cell,
    positions: &[DVec3],
    radii: &[f64],
    masses: &[f64],
    velocities: &[DVec3],
    collisions_per_grain: f64,
    params: &ColliderParams,
) -> Result<GasState, EdError> {
    let wall = Instant::now();
    if !(collisions_per_grain.is_finite() && collisions_per_grain >= 0.0) {
        return Err(EdError::InvalidInput(format!(
            "collisions per grain {collisions_per_grain} must be finite and ≥ 0"
        )));
    }
    let mut c = Collider::new(cell, positions, radii, masses, velocities, params)?;
    let rep = run_mixing(&mut c, collisions_per_grain, wall)?;
    Ok(state_of(&c, rep))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn carnahan_starling_matches_reference_table() {
        // Carnahan–Starling: Z = (1 + η + η² − η³)/(1 − η)³, g(σ) = (1 − η/2)/(1 − η)³ at η = Φ,
        // evaluated independently of this crate (exact rationals rounded to 10 digits).
        let table = [
            (0.05, 1.227438402, 1.137192010),
            (0.1, 1.521262003, 1.303155007),
            (0.2, 2.406250000, 1.757812500),
            (0.3, 3.973760933, 2.478134111),
            (0.4, 6.925925926, 3.703703704),
            (0.45, 9.384673178, 4.658151766),
        ];
        for (phi, z, g) in table {
            assert!((carnahan_starling(phi) - z).abs() < 1e-8);
            assert!((contact_value(phi) - g).abs() < 1e-8);
            // Z = 1 + 4 Φ g(σ) for hard spheres.
            assert!((1.0 + 4.0 * phi * g - z).abs() < 1e-8);
        }
    }
}
