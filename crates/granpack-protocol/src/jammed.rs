//! Fast jammed periodic states for benchmarks ([`jammed_state`]).
//!
//! The paper's protocols (A–D) equilibrate to tight tolerances at I ≤ 10⁻³ from a dilute gas
//! (Φ0 = 0.45); at N = 4000 that did not finish in 25 min. A benchmark only needs *a*
//! mechanically stable, near-equilibrium, isotropically compressed Hertz packing at a given
//! pressure. This builder makes a frictionless-assembled one cheaply:
//!
//! 1. **Hard-sphere gas close to jamming** with the event-driven collider
//!    (Lubachevsky–Stillinger growth, [`granpack_ed::grow_gas_with`], growth rate
//!    [`JammedParams::growth_rate`] = 0.01) up to [`JammedParams::gas_packing_fraction`] = 0.64
//!    (the growth jams near 0.644; Z ≈ 500 at 0.64). Event-driven dynamics covers the range
//!    0 → 0.64 in ≈ 1700 collisions per grain (≈ 11 s at N = 4000), where MD at a capped
//!    strain rate would spend many steps compressing a gas. The gas velocities are discarded (grains start the MD at rest). If the growth
//!    jams before its target, the target is lowered by 0.01 (at most [`GAS_RETRIES`] times).
//! 2. **Frictionless stress-controlled compression** (μ = 0: the tangential law, torques and
//!    spins are skipped) to P with loose tolerances
//!    ([`JammedParams::frictionless_tolerances`]: force 10⁻², stress 10⁻³, kinetic 10⁻⁷),
//!    inertia cap I_max = 10⁻³ (10⁻² makes the stress control oscillate, see
//!    `docs/stability`), a light cell (mass factor 10⁻², the best-behaved at I_max = 10⁻³ in
//!    the stability map), c_Δt = 0.2 and **weak contact damping ζ = 0.1**. Measured at
//!    N = 4000, 10 kPa, from the same 0.64 gas: with the paper's ζ = 0.98 the frictionless
//!    packing keeps rearranging, force residual 0.23 after 80 000 steps and 10⁻³ only after
//!    2.0·10⁵ steps (2.6·10⁵ from a 0.62 gas); with ζ = 0.1 it is 0.015 after 80 000 steps:
//!    heavy normal damping slows the soft, nearly non-affine modes by which a frictionless
//!    packing relaxes. Also measured, with no gain (those with a field are kept as options, off
//!    by default): zeroing all velocities when
//!    Σ F·v < 0 ([`JammedParams::quench`], no gain), cell damping and cell mass 1 (no gain),
//!    c_Δt = 0.3 (same steps), assembling at 1 MPa then unloading to 10 kPa
//!    ([`JammedParams::assembly_pressure`]: 81 600 steps against 74 450 directly), growing the
//!    hard-sphere gas on to a reduced pressure Z = 10⁴ or 10⁶ ([`JammedParams::gas_pressure`]:
//!    95 050 and 54 450 steps; single samples, inconclusive). The relaxation of a
//!    near-isostatic network by damped MD is slow whatever the start.
//!    A stage ends only when the tolerances hold **and** at most
//!    [`JammedParams::max_rattler_fraction`] (10 %) of the grains are rattlers: the residuals
//!    exclude rattlers, and a packing that reached P dynamically with z < 6 has *every* grain
//!    a rattler under the 4-contact rule, so it would pass the force and kinetic criteria
//!    trivially (this happened: z = 5.06, all rattlers, "equilibrium" after 17 800 steps).
//!    The grains are renumbered in Morton order ([`Simulation::sort_spatially`]) when the MD
//!    starts from the gas (grain labels carry no meaning; the force loop reads memory
//!    locally), and again after tiling (step 4).
//! 3. **μ = [`JammedParams::friction`]** (0.3) and the final tolerances
//!    ([`JammedParams::tolerances`]: force, torque and stress 10⁻³, kinetic 10⁻⁸) with the
//!    frictional rattler rule (2 contacts); the state is re-equilibrated with friction if they
//!    do not hold yet (a few thousand steps: friction relaxes fast).
//!
//! 4. **Tiles** (optional, [`JammedParams::tiles`] = k): a state of N/k³ grains is built (or
//!    taken from the cache) and its periodic cell copied k³ times; the copy starts with fresh
//!    contacts (the base's normal forces, zero tangential forces) and is re-equilibrated with
//!    friction (350 and 250 steps, 3.8 and 2.8 s, for 2×2×2 copies of N = 4000 at 10 kPa and
//!    1 MPa). Building N = 32 000 directly costs 8 times the price of a step of N = 4000 for
//!    more steps: measured at 10 kPa on one core (load ≈ 1), ED 171 s, then the force residual
//!    was still 0.2–0.3 after 125 000 frictionless steps (21 min; stopped there). So large
//!    benchmark states are tiled; their periodicity is a half (k = 2) of the cell.
//!
//! Measured (`cargo xtask bench-peers`, one core, seed 1; builder version 1, before the
//! renumbering): N = 4000 builds in 79.5 s at 10 kPa
//! (ED 11.5 s, 74 450 frictionless + 6 500 frictional steps) and 41.6 s at 1 MPa (ED 11.1 s,
//! 34 400 + 2 250 steps); CPU time equal to wall time within 0.3 %.
//!
//! The returned simulation carries [`MdParams::default`] (ζ = 0.98, c_Δt = 0.1) with μ = 0.3
//! and the final tolerances, the isotropic target P, and zero velocities. It is an
//! A-like state (at 10 kPa, N = 4000: Φ ≈ 0.644, z ≈ 5.93, z* ≈ 6.04, f0 ≈ 2.5 %), not a
//! paper state.
//!
//! [`jammed_cached`] keeps built states in a directory under a key made of
//! [`JAMMED_VERSION`], N, P, the seed and a hash of all parameters; the store (normally
//! granpack-io checkpoints) is passed in by the caller, and a cached state is used only if it
//! decodes (a checkpoint of another format version does not) and its metadata carries the same
//! key, so stale caches are rebuilt, not trusted.
//!
//! Units: SI throughout (m, Pa, s, kg).

use crate::{GasError, Progress, ProtocolError, measure};
use granpack_core::{Cell, Grains, Material, Rng, check_positive, check_range};
use granpack_md::{
    EquilibriumTolerances, MdParams, Residuals, Simulation, SimulationState, StopReason,
    StressTarget,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod build;
mod cache;
use build::*;
pub use cache::{CacheOutcome, CachedState, cache_path, jammed_cached};

/// Version tag of the builder; part of every cache key. Bump it whenever the construction
/// changes what state a given (N, P, seed, parameters) produces.
/// Version 2: the grains are renumbered in Morton order ([`Simulation::sort_spatially`]) when
/// the MD starts from the gas and after tiling, so grain order differs from version 1.
pub const JAMMED_VERSION: u32 = 2;

/// How many times the gas target is lowered (by 0.01) when the growth jams first.
pub const GAS_RETRIES: usize = 3;

/// Parameters of [`jammed_state_with`]; [`JammedParams::new`] gives the defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JammedParams {
    /// Number of grains N (≥ 2).
    pub grains: usize,
    /// Target confining pressure P (Pa).
    pub pressure: f64,
    /// Seed of the random stream (gas positions and velocities).
    pub seed: u64,
    /// Grain diameter a (m); monodisperse.
    pub diameter: f64,
    /// Pressure of the frictionless assembly (Pa): the compression targets
    /// `max(pressure, assembly_pressure)`, and a state assembled above `pressure` is then
    /// decompressed to it (still frictionless) and settled again. Relaxation near jamming costs
    /// a number of t_ref = √(m/(aP)) that grows as P falls, while Δt ∝ P^(−1/6), so the steps
    /// per t_ref grow as P^(−1/3): assembling at 1 MPa and unloading is faster than assembling
    /// at 10 kPa.
    pub assembly_pressure: f64,
    /// Packing fraction of the hard-sphere gas the MD compression starts from.
    pub gas_packing_fraction: f64,
    /// Reduced pressure Z = PV/(NkT) at which the event-driven growth stops (it continues past
    /// `gas_packing_fraction` until then; 0 = stop at `gas_packing_fraction`). The larger Z,
    /// the closer the hard-sphere packing is to jammed (gaps ∝ 1/Z).
    pub gas_pressure: f64,
    /// Event budget of that continued growth (collisions per grain).
    pub gas_max_collisions_per_grain: f64,
    /// Lubachevsky–Stillinger growth rate (see [`granpack_ed::GrowParams::growth_rate`]).
    pub growth_rate: f64,
    /// Friction coefficient μ switched on after the frictionless compression.
    pub friction: f64,
    /// Inertia-number cap I_max of the compression (dimensionless; allowed range
    /// [`granpack_md::MAX_INERTIA_RANGE`] = [10⁻⁹, 1], checked through the compression's
    /// [`MdParams`]; default: 10⁻³).
    pub max_inertia: f64,
    /// Cell mass factor of the compression (see [`MdParams::cell_mass_factor`]).
    pub cell_mass_factor: f64,
    /// Cell damping of the compression (see [`MdParams::cell_damping`]).
    pub cell_damping: f64,
    /// Normal damping ratio ζ of the contacts during the build (the final state gets the
    /// material's default, 0.98).
    pub damping_ratio: f64,
    /// Time-step factor c_Δt of the compression (see [`MdParams::time_step_factor`]).
    pub time_step_factor: f64,
    /// Equilibrium tolerances of the frictionless stages (reduced units, see
    /// [`EquilibriumTolerances`]).
    pub frictionless_tolerances: EquilibriumTolerances,
    /// Equilibrium tolerances of the final state, with friction (reduced units).
    pub tolerances: EquilibriumTolerances,
    /// Largest accepted rattler fraction at the end of each MD stage (see the module docs).
    pub max_rattler_fraction: f64,
    /// Quench: set every velocity (and the cell strain rate) to zero whenever the power of the
    /// contact forces on the grains, Σ F_i·v_i, turns negative (steepest descent with inertia,
    /// the velocity part of FIRE).
    pub quench: bool,
    /// Step budget of each MD stage.
    pub max_steps: u64,
    /// Copies per axis: `tiles > 1` builds a state of `grains / tiles³` grains (which must
    /// divide) and tiles its periodic cell `tiles³` times, then re-equilibrates the copy with
    /// friction. Cheap large states, at the price of a periodicity of a fraction of the cell.
    pub tiles: usize,
    /// Minimum number of neighbour pairs for the parallel force loop during the build
    /// ([`MdParams::parallel_threshold`]); default `usize::MAX`, i.e. serial (one core; the
    /// build times quoted are single-threaded). Not part of the cache key: results are
    /// bit-identical for any thread count.
    pub parallel_threshold: usize,
}

impl JammedParams {
    /// Defaults for N grains of 1 mm glass at `pressure` (Pa) from `seed`.
    pub fn new(grains: usize, pressure: f64, seed: u64) -> Self {
        Self {
            grains,
            pressure,
            seed,
            diameter: 1e-3,
            assembly_pressure: 0.0,
            gas_packing_fraction: 0.64,
            gas_pressure: 0.0,
            gas_max_collisions_per_grain: 20_000.0,
            growth_rate: 0.01,
            friction: 0.3,
            max_inertia: crate::ASSEMBLY_MAX_INERTIA,
            cell_mass_factor: 1e-2,
            cell_damping: 0.0,
            damping_ratio: 0.1,
            time_step_factor: 0.2,
            frictionless_tolerances: EquilibriumTolerances {
                force: 1e-2,
                torque: 1e-2,
                stress: 1e-3,
                kinetic: 1e-7,
            },
            tolerances: EquilibriumTolerances {
                force: 1e-3,
                torque: 1e-3,
                stress: 1e-3,
                kinetic: 1e-8,
            },
            max_rattler_fraction: 0.1,
            quench: false,
            max_steps: 5_000_000,
            tiles: 1,
            parallel_threshold: usize::MAX,
        }
    }

    /// The parameters of the state that is tiled (`grains / tiles³` grains, one tile).
    pub fn base(&self) -> Self {
        Self {
            grains: self.grains / self.tiles.max(1).pow(3),
            tiles: 1,
            ..*self
        }
    }

    /// Validate every field; the error names the field.
    pub fn validate(&self) -> Result<(), ProtocolError> {
        if self.grains < 2 {
            return Err(granpack_core::ParamError::new("grains", self.grains, ">= 2").into());
        }
        check_positive("pressure", self.pressure)?;
        check_range("assembly_pressure", self.assembly_pressure, 0.0, 1e12)?;
        check_positive("diameter", self.diameter)?;
        check_range(
            "gas_packing_fraction",
            self.gas_packing_fraction,
            0.05,
            0.645,
        )?;
        check_range("growth_rate", self.growth_rate, 1e-4, 10.0)?;
        check_range("friction", self.friction, 0.0, 10.0)?;
        if self.max_steps == 0 {
            return Err(granpack_core::ParamError::new("max_steps", 0, ">= 1").into());
        }
        let k3 = self.tiles.saturating_pow(3);
        if self.tiles == 0 || !self.grains.is_multiple_of(k3) || self.grains / k3 < 2 {
            return Err(granpack_core::ParamError::new(
                "tiles",
                self.tiles,
                format!(">= 1, with tiles³ dividing grains = {}", self.grains),
            )
            .into());
        }
        self.md(BuildPhase::Frictionless).validate()?;
        Ok(())
    }

    /// The cache key: builder version, N, P, seed and a hash of every parameter, e.g.
    /// `jammed-v2-n4000-p1e4-s1-3f9c0a12d4e5b6a7`.
    pub fn cache_key(&self) -> String {
        // FNV-1a over the Debug text (deterministic: shortest round-trip floats).
        let text = format!(
            "{:?}",
            Self {
                parallel_threshold: 0,
                ..*self
            }
        );
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in text.bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
        format!(
            "jammed-v{JAMMED_VERSION}-n{}-p{:e}-s{}-{h:016x}",
            self.grains, self.pressure, self.seed
        )
    }

    /// The MD parameters of one part of the build (module docs): the numerics of the build
    /// (cap, cell, c_Δt, threads) on [`MdParams::default`], with μ = 0, this builder's ζ and the
    /// frictionless tolerances for the compression; μ = [`JammedParams::friction`] and the
    /// final tolerances with friction; and the default numerics and ζ with that μ and those
    /// tolerances for the state handed over.
    pub(crate) fn md(&self, phase: BuildPhase) -> MdParams {
        let default = MdParams::default();
        let numerics = MdParams {
            parallel_threshold: self.parallel_threshold,
            max_inertia: self.max_inertia,
            cell_mass_factor: self.cell_mass_factor,
            cell_damping: self.cell_damping,
            time_step_factor: self.time_step_factor,
            ..default
        };
        let material = |friction, damping_ratio| Material {
            friction,
            damping_ratio,
            ..default.material
        };
        match phase {
            BuildPhase::Frictionless => MdParams {
                material: material(0.0, self.damping_ratio),
                tolerances: self.frictionless_tolerances,
                ..numerics
            },
            BuildPhase::Frictional => MdParams {
                material: material(self.friction, self.damping_ratio),
                tolerances: self.tolerances,
                ..numerics
            },
            BuildPhase::Handover => MdParams {
                material: material(self.friction, default.material.damping_ratio),
                tolerances: self.tolerances,
                ..default
            },
        }
    }
}

/// The parts of the build with their own MD parameters ([`JammedParams::md`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BuildPhase {
    /// Steps 2 (and the growth to P): the frictionless compression.
    Frictionless,
    /// Steps 3 and 4: friction on, and the re-equilibration of tiles.
    Frictional,
    /// The returned state's parameters.
    Handover,
}

/// How a jammed state was built, and what it is (all measured).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JammedReport {
    /// Cache key of the parameters.
    pub key: String,
    /// Packing fraction the hard-sphere gas reached.
    pub gas_packing_fraction: f64,
    /// Its reduced pressure Z = PV/(NkT) (over the thermalization, or the last growth window
    /// with [`JammedParams::gas_pressure`]); 0 if not measured.
    pub gas_reduced_pressure: f64,
    /// Collisions per grain of the growth (and thermalization).
    pub gas_collisions_per_grain: f64,
    /// Wall seconds of the event-driven growth.
    pub gas_seconds: f64,
    /// MD steps of the frictionless compression.
    pub compress_steps: u64,
    /// Wall seconds of the frictionless compression.
    pub compress_seconds: f64,
    /// MD steps of the re-equilibration with friction (0 if none was needed).
    pub friction_steps: u64,
    /// Wall seconds of the re-equilibration with friction.
    pub friction_seconds: f64,
    /// Total wall seconds of the build.
    pub total_seconds: f64,
    /// CPU seconds of the building thread (Linux `/proc/thread-self/stat`, 10 ms resolution;
    /// NaN elsewhere). With the default serial build this is the cost on one core, whatever
    /// else loads the machine.
    pub cpu_seconds: f64,
    /// Packing fraction Φ of the final state.
    pub packing_fraction: f64,
    /// Measured pressure (Pa).
    pub pressure: f64,
    /// Number of contacts (h > 0).
    pub contacts: usize,
    /// z = 2 N_c / N over all contacts.
    pub coordination: f64,
    /// Backbone coordination z* (frictionless rule, 4 contacts).
    pub backbone_coordination: f64,
    /// Rattler fraction (frictionless rule).
    pub rattler_fraction: f64,
    /// Residuals at the end of the frictionless compression (frictionless rule).
    pub residuals_frictionless: Residuals,
    /// Residuals of the final state with friction (frictional rule).
    pub residuals: Residuals,
    /// Copies per axis of the built state (1: built directly; k: the state is k³ periodic
    /// copies of a built state of N/k³ grains, whose build figures the fields above give).
    pub tiles: usize,
    /// MD steps of the re-equilibration of the tiled state (0 untiled).
    pub tile_steps: u64,
    /// Wall seconds of that re-equilibration (included in `total_seconds`).
    pub tile_seconds: f64,
}

impl JammedReport {
    /// The report as string key–value pairs (for checkpoint metadata), keys prefixed `jammed.`.
    pub fn to_meta(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        let mut put = |k: &str, v: String| {
            m.insert(format!("jammed.{k}"), v);
        };
        put("key", self.key.clone());
        put(
            "gas_packing_fraction",
            format!("{:e}", self.gas_packing_fraction),
        );
        put(
            "gas_reduced_pressure",
            format!("{:e}", self.gas_reduced_pressure),
        );
        put(
            "gas_collisions_per_grain",
            format!("{:e}", self.gas_collisions_per_grain),
        );
        put("gas_seconds", format!("{:e}", self.gas_seconds));
        put("compress_steps", self.compress_steps.to_string());
        put("compress_seconds", format!("{:e}", self.compress_seconds));
        put("friction_steps", self.friction_steps.to_string());
        put("friction_seconds", format!("{:e}", self.friction_seconds));
        put("total_seconds", format!("{:e}", self.total_seconds));
        put("cpu_seconds", format!("{:e}", self.cpu_seconds));
        put("packing_fraction", format!("{:e}", self.packing_fraction));
        put("pressure", format!("{:e}", self.pressure));
        put("contacts", self.contacts.to_string());
        put("coordination", format!("{:e}", self.coordination));
        put(
            "backbone_coordination",
            format!("{:e}", self.backbone_coordination),
        );
        put("rattler_fraction", format!("{:e}", self.rattler_fraction));
        put("tiles", self.tiles.to_string());
        put("tile_steps", self.tile_steps.to_string());
        put("tile_seconds", format!("{:e}", self.tile_seconds));
        for (name, r) in [
            ("residuals_frictionless", &self.residuals_frictionless),
            ("residuals", &self.residuals),
        ] {
            put(
                name,
                format!(
                    "{:e} {:e} {:e} {:e} {:e}",
                    r.force, r.torque, r.stress, r.kinetic, r.rotational_kinetic
                ),
            );
        }
        m
    }

    /// Read back [`JammedReport::to_meta`]; `None` if a field is missing or malformed.
    pub fn from_meta(m: &BTreeMap<String, String>) -> Option<Self> {
        let get = |k: &str| m.get(&format!("jammed.{k}"));
        let f = |k: &str| get(k)?.parse::<f64>().ok();
        let u = |k: &str| get(k)?.parse::<u64>().ok();
        let r = |k: &str| {
            let v: Vec<f64> = get(k)?
                .split_whitespace()
                .map(|t| t.parse().ok())
                .collect::<Option<_>>()?;
            (v.len() == 5).then(|| Residuals {
                force: v[0],
                torque: v[1],
                stress: v[2],
                kinetic: v[3],
                rotational_kinetic: v[4],
            })
        };
        Some(Self {
            key: get("key")?.clone(),
            gas_packing_fraction: f("gas_packing_fraction")?,
            gas_reduced_pressure: f("gas_reduced_pressure")?,
            gas_collisions_per_grain: f("gas_collisions_per_grain")?,
            gas_seconds: f("gas_seconds")?,
            compress_steps: u("compress_steps")?,
            compress_seconds: f("compress_seconds")?,
            friction_steps: u("friction_steps")?,
            friction_seconds: f("friction_seconds")?,
            total_seconds: f("total_seconds")?,
            cpu_seconds: f("cpu_seconds")?,
            packing_fraction: f("packing_fraction")?,
            pressure: f("pressure")?,
            contacts: u("contacts")? as usize,
            coordination: f("coordination")?,
            backbone_coordination: f("backbone_coordination")?,
            rattler_fraction: f("rattler_fraction")?,
            residuals_frictionless: r("residuals_frictionless")?,
            residuals: r("residuals")?,
            tiles: u("tiles")? as usize,
            tile_steps: u("tile_steps")?,
            tile_seconds: f("tile_seconds")?,
        })
    }
}

/// A jammed state and how it was made.
#[derive(Debug, Clone)]
pub struct Jammed {
    /// The state: μ = [`JammedParams::friction`], isotropic target P, at rest.
    pub sim: Simulation,
    /// Build measurements.
    pub report: JammedReport,
    /// The random stream after the build (for a checkpoint).
    pub rng: Rng,
}

/// A jammed state of `grains` 1 mm glass beads at `pressure` (Pa) with the default
/// [`JammedParams`]; see the module docs.
pub fn jammed_state(grains: usize, pressure: f64, seed: u64) -> Result<Jammed, ProtocolError> {
    jammed_state_with(&JammedParams::new(grains, pressure, seed), &mut |_| {})
}

/// Build a jammed state with `params`; `progress` is told of every equilibrium check of the MD
/// stages.
pub fn jammed_state_with(
    params: &JammedParams,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Jammed, ProtocolError> {
    params.validate()?;
    if params.tiles > 1 {
        let base = jammed_state_with(&params.base(), progress)?;
        return tile(&base.sim, &base.report, base.rng, params, progress);
    }
    build_untiled(params, progress)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::path::PathBuf;

    type Store = RefCell<BTreeMap<PathBuf, CachedState>>;

    fn cached(p: &JammedParams, store: &Store) -> (Simulation, JammedReport, CacheOutcome) {
        let load = |path: &Path| store.borrow().get(path).cloned();
        let save = |path: &Path, j: &Jammed| {
            store.borrow_mut().insert(
                path.to_path_buf(),
                (j.sim.state().clone(), j.report.to_meta()),
            );
            Ok(())
        };
        jammed_cached(p, Path::new("unused"), &load, &save, &mut |_| {}).unwrap()
    }

    /// One tiny build (N = 120, 1 MPa) through the cache: the state, its report, the metadata
    /// round trip, a cache hit, a stale entry rebuilt, and a 2×2×2 tiling of it.
    #[test]
    fn tiny_jammed_state_through_the_cache() {
        let p = JammedParams::new(120, 1e6, 3);
        let store: Store = RefCell::new(BTreeMap::new());
        let (sim, r, o1) = cached(&p, &store);
        assert_eq!(o1, CacheOutcome::Built);
        assert_eq!(sim.params().material.friction, 0.3);
        assert!(
            sim.grains()
                .velocities
                .iter()
                .all(|v| *v == glam::DVec3::ZERO)
        );
        assert!(r.residuals.worst(&p.tolerances).is_none(), "{r:?}");
        assert!((r.pressure / 1e6 - 1.0).abs() < 1e-3, "{r:?}");
        assert!((0.6..0.68).contains(&r.packing_fraction), "{r:?}");
        assert!(r.coordination > 4.0 && r.contacts > 240, "{r:?}");
        assert!(r.rattler_fraction <= p.max_rattler_fraction, "{r:?}");
        assert!(r.gas_packing_fraction >= 0.6, "{r:?}");
        assert_eq!(JammedReport::from_meta(&r.to_meta()).as_ref(), Some(&r));
        assert!(
            r.key
                .starts_with(&format!("jammed-v{JAMMED_VERSION}-n120-p1e6-s3-")),
            "{}",
            r.key
        );
        let mut q = p;
        q.growth_rate *= 1.5;
        assert_ne!(q.cache_key(), p.cache_key());
        q = p;
        q.parallel_threshold = 0;
        assert_eq!(
            q.cache_key(),
            p.cache_key(),
            "threads do not change the state"
        );

        let (again, r2, o2) = cached(&p, &store);
        assert_eq!(o2, CacheOutcome::Hit);
        assert_eq!(again.state(), sim.state());
        assert_eq!(r2, r);
        // A stale entry (another key, e.g. an older builder) is rebuilt, not trusted.
        for entry in store.borrow_mut().values_mut() {
            entry
                .1
                .insert("jammed.key".into(), "jammed-v0-stale".into());
        }
        assert_eq!(cached(&p, &store).2, CacheOutcome::Built);

        // 2×2×2 copies: the base comes from the cache, the copy is re-equilibrated.
        let t = JammedParams {
            grains: 960,
            tiles: 2,
            ..p
        };
        let (big, rt, ot) = cached(&t, &store);
        assert_eq!(ot, CacheOutcome::Built);
        assert_eq!(big.grains().len(), 960);
        assert_eq!(rt.tiles, 2);
        assert_eq!(rt.compress_steps, r.compress_steps);
        assert!(rt.residuals.worst(&p.tolerances).is_none(), "{rt:?}");
        assert!(
            (rt.packing_fraction - r.packing_fraction).abs() < 1e-3,
            "{rt:?}"
        );
        assert_eq!(cached(&t, &store).2, CacheOutcome::Hit);
    }

    #[test]
    fn growth_to_a_reduced_pressure_starts_closer_to_jamming() {
        let p = JammedParams {
            gas_packing_fraction: 0.6,
            gas_pressure: 1e3,
            ..JammedParams::new(120, 1e6, 4)
        };
        let j = jammed_state_with(&p, &mut |_| {}).unwrap();
        assert!(j.report.gas_packing_fraction > 0.62, "{:?}", j.report);
        assert!(j.report.residuals.worst(&p.tolerances).is_none());
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let mut p = JammedParams::new(100, 1e4, 1);
        p.gas_packing_fraction = 0.7;
        match jammed_state_with(&p, &mut |_| {}) {
            Err(ProtocolError::Param(e)) => assert_eq!(e.field, "gas_packing_fraction"),
            other => panic!("{other:?}"),
        }
        assert!(matches!(
            jammed_state(1, 1e4, 1),
            Err(ProtocolError::Param(e)) if e.field == "grains"
        ));
        let p = JammedParams {
            tiles: 2,
            ..JammedParams::new(1001, 1e4, 1)
        };
        assert!(matches!(
            jammed_state_with(&p, &mut |_| {}),
            Err(ProtocolError::Param(e)) if e.field == "tiles"
        ));
    }
}
