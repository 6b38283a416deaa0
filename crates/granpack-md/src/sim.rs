//! The simulation: state, step, cell control, equilibrium runs (the force loop: `sim/forces.rs`).

mod control;
mod forces;
mod measure;

pub use forces::force_loop_isa;

use crate::equilibrium::{Residuals, StopReason};
use crate::{MdError, MdParams};
use forces::{BlockSum, Isa, PairForce, PairOut};
use glam::{DMat3, DVec3, IVec3};
use granpack_contact::{ContactHistory, ContactParams, PairConstants};
use granpack_core::{Cell, Grains, ParamError};
use granpack_neighbors::NeighborList;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Steps between two re-evaluations of the time step (fixed cadence, for bit-exact restarts).
pub const DT_INTERVAL: u64 = 100;

/// Largest deflection `h/(R_i + R_j)` before a run is stopped as unstable (dimensionless).
pub const MAX_OVERLAP: f64 = 0.05;

/// Stability limit of the time step: a run stops as unstable when
/// `Δt √(K_N,max/m_min) > TIME_STEP_LIMIT / (1 + ζ)` for the stiffest current contact
/// (dimensionless; ζ the normal damping ratio). Set from the stability map
/// (`docs/stability/STABILITY.md`): without damping the energy is conserved to 10⁻³ up to
/// c_Δt = 0.5 and silently wrong (errors of 70–90 %, no blow-up) at 0.6–0.8; with ζ = 0.98 it
/// is good up to 0.2, rises by 3 % at 0.3 and blows up from 0.4. The default c_Δt = 0.1 is far
/// inside; the guard catches a large `time_step_factor` or `fixed_time_step`.
pub const TIME_STEP_LIMIT: f64 = 0.5;

/// Pairs per block of the stress sum: the contact stress is summed block by block, then over
/// blocks in order, on one thread or many, so that it is bit-identical for any thread count.
const STRESS_BLOCK: usize = 512;

/// What the cell is asked to do, axis by axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StressTarget {
    /// Target normal stresses σ_target,αα (Pa, compression positive) on controlled axes.
    pub stress: DVec3,
    /// Which axes are stress-controlled; the others deform at `strain_rate`.
    pub controlled: [bool; 3],
    /// Imposed strain rates (1/s, compression positive) on axes that are not controlled.
    pub strain_rate: DVec3,
    /// Pressure scale P (Pa) for the reduced tolerances, the inertia cap and the time step.
    pub pressure_scale: f64,
}

impl StressTarget {
    /// Isotropic stress control `σ_target = P·1`.
    pub fn isotropic(pressure: f64) -> Self {
        Self {
            stress: DVec3::splat(pressure),
            controlled: [true; 3],
            strain_rate: DVec3::ZERO,
            pressure_scale: pressure,
        }
    }

    /// Per-axis stress targets (triaxial states); the pressure scale is their mean.
    pub fn per_axis(stress: DVec3) -> Self {
        Self {
            stress,
            controlled: [true; 3],
            strain_rate: DVec3::ZERO,
            pressure_scale: (stress.x + stress.y + stress.z) / 3.0,
        }
    }

    /// A fixed cell (no axis controlled, zero strain rate); `pressure_scale` (Pa) still sets
    /// the reduced units and the time step.
    pub fn fixed_cell(pressure_scale: f64) -> Self {
        Self {
            stress: DVec3::ZERO,
            controlled: [false; 3],
            strain_rate: DVec3::ZERO,
            pressure_scale,
        }
    }

    fn validate(&self) -> Result<(), ParamError> {
        granpack_core::check_positive("pressure", self.pressure_scale)?;
        for a in 0..3 {
            if self.controlled[a] {
                granpack_core::check_positive("stress target", self.stress[a])?;
            } else if !self.strain_rate[a].is_finite() {
                return Err(ParamError::new(
                    "strain_rate",
                    self.strain_rate[a],
                    "finite",
                ));
            }
        }
        Ok(())
    }
}

/// One contact of the current state, as measurements and the moduli need it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactView {
    /// First grain.
    pub i: usize,
    /// Second grain.
    pub j: usize,
    /// Image shift: `branch = r_j − r_i − shift ⊙ L`.
    pub shift: IVec3,
    /// Branch vector r_ij (m).
    pub branch: DVec3,
    /// Unit normal from i to j.
    pub normal: DVec3,
    /// Deflection h (m).
    pub deflection: f64,
    /// Total normal force F_N (N), elastic + viscous, ≥ 0.
    pub normal_force: f64,
    /// Elastic (Hertz) normal force (N).
    pub elastic_normal_force: f64,
    /// Elastic tangential force exerted by i on j (N).
    pub tangential_force: DVec3,
    /// Normal stiffness K_N (N/m).
    pub normal_stiffness: f64,
    /// Tangential stiffness K_T (N/m).
    pub tangential_stiffness: f64,
    /// Coulomb cap reached at the last step.
    pub sliding: bool,
}

/// Everything needed to continue a run bit-exactly (what a checkpoint stores).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulationState {
    /// Run parameters.
    pub params: MdParams,
    /// Cell.
    pub cell: Cell,
    /// Grains.
    pub grains: Grains,
    /// Cell control target.
    pub target: StressTarget,
    /// Cell strain rate ε̇ (1/s, compression positive).
    pub strain_rate: DVec3,
    /// Cell strain acceleration ε̈ from the last force evaluation (1/s²).
    pub strain_accel: DVec3,
    /// Simulated time (s).
    pub time: f64,
    /// Steps done.
    pub steps: u64,
    /// Current time step (s).
    pub dt: f64,
    /// Neighbour pairs (i < j, sorted).
    pairs: Vec<[u32; 2]>,
    /// Tangential histories, one per pair.
    histories: Vec<ContactHistory>,
    /// Last per-pair outputs.
    outputs: Vec<PairOut>,
    /// Net contact force per grain (N).
    forces: Vec<DVec3>,
    /// Net contact torque per grain (N m).
    torques: Vec<DVec3>,
    /// Measured stress tensor (Pa).
    stress: DMat3,
    /// Positions and cell at the last neighbour build.
    reference_positions: Vec<DVec3>,
    reference_cell: Cell,
    /// max over contacts of h − MAX_OVERLAP (R_i + R_j) at the last evaluation (m).
    overlap_excess: f64,
    /// Kinetic energy threshold for the runaway detector (J).
    runaway_energy: f64,
    /// Δt √(K_N,max/m_min) with the stiffest contact at the last Δt evaluation.
    time_step_ratio: f64,
}

/// A periodic stress-controlled MD simulation.
#[derive(Debug, Clone)]
pub struct Simulation {
    s: SimulationState,
    contact: ContactParams,
    nlist: NeighborList,
    /// Per-pair constants of the law (from radii, masses, E*), one per pair.
    constants: Vec<PairConstants>,
    /// Scratch of the parallel force path: one slot per pair, [`PairForce::OPEN`] for every
    /// pair open at the last evaluation when `slots_hold_open` (a serial evaluation does not
    /// keep the slots, and clears the flag).
    pair_forces: Vec<PairForce>,
    slots_hold_open: bool,
    block_sums: Vec<BlockSum>,
    /// The instruction set of the force loop's build (same bits for each).
    isa: Isa,
    /// 1/m_i (1/kg) and 1/I_i (1/(kg m²)) per grain.
    inv_mass: Vec<f64>,
    inv_inertia: Vec<f64>,
    /// Spare buffers for the history merge at a rebuild.
    spare_histories: Vec<ContactHistory>,
    spare_outputs: Vec<PairOut>,
    mean_diameter: f64,
    mean_mass: f64,
    min_mass: f64,
    total_mass: f64,
}

impl Simulation {
    /// Start a simulation; validates parameters and state, builds the neighbour list and
    /// evaluates the initial forces (without advancing tangential histories).
    pub fn new(
        cell: Cell,
        mut grains: Grains,
        params: MdParams,
        target: StressTarget,
    ) -> Result<Self, MdError> {
        params.validate()?;
        target.validate()?;
        grains.check_consistent().map_err(MdError::InvalidState)?;
        if grains.len() < 2 {
            return Err(ParamError::new("grains", grains.len(), ">= 2").into());
        }
        if !(cell.lengths.is_finite() && cell.lengths.min_element() > 0.0) {
            return Err(ParamError::new("cell.lengths", cell.lengths, "finite and > 0").into());
        }
        for p in grains.positions.iter_mut() {
            *p = cell.wrap(*p);
        }
        let n = grains.len();
        let state = SimulationState {
            params,
            cell,
            grains,
            target,
            strain_rate: DVec3::ZERO,
            strain_accel: DVec3::ZERO,
            time: 0.0,
            steps: 0,
            dt: 0.0,
            pairs: Vec::new(),
            histories: Vec::new(),
            outputs: Vec::new(),
            forces: vec![DVec3::ZERO; n],
            torques: vec![DVec3::ZERO; n],
            stress: DMat3::ZERO,
            reference_positions: Vec::new(),
            reference_cell: cell,
            overlap_excess: f64::NEG_INFINITY,
            runaway_energy: 0.0,
            time_step_ratio: 0.0,
        };
        let mut sim = Self::from_parts(state)?;
        sim.rebuild_neighbors();
        sim.compute_forces(0.0, None);
        sim.s.strain_accel = sim.cell_acceleration();
        sim.update_time_step();
        sim.reset_runaway();
        Ok(sim)
    }

    fn from_parts(s: SimulationState) -> Result<Self, MdError> {
        let g = &s.grains;
        let max_r = g.radii.iter().cloned().fold(0.0, f64::max);
        let mean_diameter = g.mean_diameter();
        let skin = s.params.skin_fraction * mean_diameter;
        let need = 2.0 * (2.0 * max_r + skin);
        if s.cell.lengths.min_element() <= need {
            return Err(MdError::CellTooSmall(format!(
                "edge {:.3e} m must exceed twice the largest cutoff, {:.3e} m",
                s.cell.lengths.min_element(),
                need
            )));
        }
        let contact = s.params.contact_params();
        Ok(Self {
            // The parallel gather reads the list's per-grain incidence (`NeighborList::incidence`).
            nlist: {
                let mut list = NeighborList::new(skin);
                list.set_track_incidence(true);
                list
            },
            constants: Vec::new(),
            pair_forces: Vec::new(),
            slots_hold_open: false,
            block_sums: Vec::new(),
            spare_histories: Vec::new(),
            spare_outputs: Vec::new(),
            isa: Isa::detect(),
            inv_mass: g.masses.iter().map(|m| 1.0 / m).collect(),
            inv_inertia: g.inertia.iter().map(|m| 1.0 / m).collect(),
            mean_diameter,
            mean_mass: g.mean_mass(),
            min_mass: g.masses.iter().cloned().fold(f64::INFINITY, f64::min),
            total_mass: g.masses.iter().sum(),
            contact,
            s,
        })
    }

    /// Restore from a saved state; the neighbour list is rebuilt from the positions of its
    /// last build, so the run continues bit-exactly.
    pub fn from_state(state: SimulationState) -> Result<Self, MdError> {
        state.params.validate()?;
        state.target.validate()?;
        state
            .grains
            .check_consistent()
            .map_err(MdError::InvalidState)?;
        let n = state.grains.len();
        let np = state.pairs.len();
        if state.forces.len() != n
            || state.torques.len() != n
            || state.reference_positions.len() != n
            || state.histories.len() != np
            || state.outputs.len() != np
        {
            return Err(MdError::InvalidState(
                "saved arrays have inconsistent lengths".into(),
            ));
        }
        let mut sim = Self::from_parts(state)?;
        sim.nlist.build(
            &sim.s.reference_cell,
            &sim.s.reference_positions,
            &sim.s.grains.radii,
        );
        if sim.nlist.pairs() != sim.s.pairs.as_slice() {
            return Err(MdError::InvalidState(
                "saved neighbour list does not match its reference positions".into(),
            ));
        }
        sim.refresh_pair_data();
        Ok(sim)
    }

    /// Renumber the grains: grain `order[k]` becomes grain k (`order` must be a permutation of
    /// `0..N`; the error names what is wrong). The physical state is unchanged: every array that
    /// is indexed by grain moves with it, and each contact keeps its tangential history (with its
    /// sign flipped when the pair's orientation i < j flips). The neighbour list is rebuilt, so
    /// later steps add the same forces in another order and differ from the un-renumbered run at
    /// round-off level.
    ///
    /// With [`Grains::spatial_order`] this puts grains that touch at nearby indices, which makes
    /// the force loop's memory access local: see [`Simulation::sort_spatially`].
    pub fn renumber(&mut self, order: &[usize]) -> Result<(), MdError> {
        let n = self.s.grains.len();
        self.s
            .grains
            .permute(order)
            .map_err(|e| MdError::InvalidState(format!("renumber: {e}")))?;
        // `order` was checked by `Grains::permute`.
        for v in [
            &mut self.s.forces,
            &mut self.s.torques,
            &mut self.s.reference_positions,
        ] {
            granpack_core::permute(v, order);
        }
        granpack_core::permute(&mut self.inv_mass, order);
        granpack_core::permute(&mut self.inv_inertia, order);
        let mut new_index = vec![0u32; n];
        for (k, &i) in order.iter().enumerate() {
            new_index[i] = k as u32;
        }
        let mut remapped: Vec<([u32; 2], ContactHistory, PairOut)> = self
            .s
            .pairs
            .iter()
            .zip(&self.s.histories)
            .zip(&self.s.outputs)
            .map(|((p, h), o)| {
                let (a, b) = (new_index[p[0] as usize], new_index[p[1] as usize]);
                if a < b {
                    ([a, b], *h, *o)
                } else {
                    // F_T is the force exerted by the first grain on the second.
                    let flipped = ContactHistory {
                        tangential_force: -h.tangential_force,
                        deflection: h.deflection,
                    };
                    ([b, a], flipped, *o)
                }
            })
            .collect();
        remapped.sort_unstable_by_key(|r| r.0);
        self.s.pairs = remapped.iter().map(|r| r.0).collect();
        self.s.histories = remapped.iter().map(|r| r.1).collect();
        self.s.outputs = remapped.iter().map(|r| r.2).collect();
        self.rebuild_neighbors();
        Ok(())
    }

    /// Renumber the grains in [`Grains::spatial_order`] over bins of one mean diameter (see
    /// [`Simulation::renumber`]) and return the order used: grain k is the former grain
    /// `order[k]`. At N = 4000 to 32000 this makes the MD step faster (`cargo xtask
    /// bench-peers`); LAMMPS sorts its atoms the same way by default.
    pub fn sort_spatially(&mut self) -> Vec<usize> {
        let order = self
            .s
            .grains
            .spatial_order(&self.s.cell, self.mean_diameter);
        self.renumber(&order)
            .expect("spatial_order returns a permutation");
        order
    }

    /// The full state (for checkpoints).
    pub fn state(&self) -> &SimulationState {
        &self.s
    }

    /// Cell.
    pub fn cell(&self) -> &Cell {
        &self.s.cell
    }

    /// Grains.
    pub fn grains(&self) -> &Grains {
        &self.s.grains
    }

    /// Parameters.
    pub fn params(&self) -> &MdParams {
        &self.s.params
    }

    /// Current cell target.
    pub fn target(&self) -> &StressTarget {
        &self.s.target
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.s.time
    }

    /// Steps done since the start.
    pub fn steps(&self) -> u64 {
        self.s.steps
    }

    /// Current time step (s).
    pub fn dt(&self) -> f64 {
        self.s.dt
    }

    /// Cell strain rate ε̇ (1/s, compression positive).
    pub fn strain_rate(&self) -> DVec3 {
        self.s.strain_rate
    }

    /// Measured stress tensor σ (Pa, compression positive): contact + kinetic parts.
    pub fn stress(&self) -> DMat3 {
        self.s.stress
    }

    /// Mean pressure tr σ / 3 (Pa).
    pub fn pressure(&self) -> f64 {
        (self.s.stress.x_axis.x + self.s.stress.y_axis.y + self.s.stress.z_axis.z) / 3.0
    }

    /// Packing fraction.
    pub fn packing_fraction(&self) -> f64 {
        self.s.grains.packing_fraction(&self.s.cell)
    }

    /// Mean grain diameter a (m).
    pub fn mean_diameter(&self) -> f64 {
        self.mean_diameter
    }

    /// Net contact forces per grain (N).
    pub fn forces(&self) -> &[DVec3] {
        &self.s.forces
    }

    /// Net contact torques per grain (N m).
    pub fn torques(&self) -> &[DVec3] {
        &self.s.torques
    }

    /// Number of neighbour-list rebuilds since this object was created.
    pub fn rebuild_count(&self) -> u64 {
        self.nlist.rebuild_count()
    }

    /// Change the cell target (e.g. a new pressure stage); the cell acceleration, the time step
    /// and the runaway detector are re-evaluated. When the target changes the strain rate of an
    /// axis it does not control, the forces are re-evaluated too (the affine velocity −ε̇·r
    /// enters the contacts' relative velocity, hence the viscous normal force and the
    /// tangential increment); see [`Simulation::set_params`].
    pub fn set_target(&mut self, target: StressTarget) -> Result<(), MdError> {
        target.validate()?;
        self.s.target = target;
        let before = self.s.strain_rate;
        for a in 0..3 {
            if !target.controlled[a] {
                self.s.strain_rate[a] = target.strain_rate[a];
            }
        }
        if self.s.strain_rate != before {
            self.reevaluate_forces();
        } else {
            self.s.strain_accel = self.cell_acceleration();
        }
        self.update_time_step();
        self.reset_runaway();
        Ok(())
    }

    /// Change the friction coefficient μ (e.g. 0 during assembly A, then 0.3); the forces are
    /// re-evaluated under the new law (see [`Simulation::set_params`]).
    pub fn set_friction(&mut self, friction: f64) -> Result<(), MdError> {
        granpack_core::check_range("friction", friction, 0.0, 1e3)?;
        self.s.params.material.friction = friction;
        self.adopt_contact_law();
        Ok(())
    }

    /// Change the normal damping ratio ζ; the forces are re-evaluated under the new law (see
    /// [`Simulation::set_params`]).
    pub fn set_damping_ratio(&mut self, zeta: f64) -> Result<(), MdError> {
        granpack_core::check_range("damping_ratio", zeta, 0.0, 1e3)?;
        self.s.params.material.damping_ratio = zeta;
        self.adopt_contact_law();
        Ok(())
    }

    /// Replace the parameters (e.g. the numerics of a new stage); validated, and the time step
    /// is re-evaluated.
    ///
    /// When the contact law changes (material, μ, ζ, tangential update, reduced model), the
    /// forces, torques, stress and cell acceleration are re-evaluated under the new law from
    /// the current positions, velocities, cell strain rate and contact histories, without
    /// advancing the histories (as LAMMPS's set-up force computation does), so that the next
    /// half kick uses forces of the new law: the run then continues exactly as one restarted
    /// from a checkpoint of the same state with the new parameters and freshly evaluated
    /// forces. A change that leaves the law alone (caps, tolerances, time step, threads) keeps
    /// the stored forces, which are already the law's, and the run's bits.
    pub fn set_params(&mut self, params: MdParams) -> Result<(), MdError> {
        params.validate()?;
        self.s.params = params;
        self.adopt_contact_law();
        self.update_time_step();
        Ok(())
    }

    /// Take the contact law of `self.s.params`; if it differs from the current one, rebuild the
    /// pair constants and re-evaluate the forces.
    fn adopt_contact_law(&mut self) {
        let law = self.s.params.contact_params();
        if law != self.contact {
            self.contact = law;
            self.refresh_pair_data();
            self.reevaluate_forces();
        }
    }

    /// The set-up force evaluation: forces, torques, per-pair outputs, stress and cell
    /// acceleration from the current state under the current law, the contact histories left
    /// as they are (a Δt = 0 evaluation would still re-project and re-cap the stored tangential
    /// forces, so they are put back bit for bit).
    fn reevaluate_forces(&mut self) {
        let mut kept = std::mem::take(&mut self.spare_histories);
        kept.clone_from(&self.s.histories);
        self.compute_forces(0.0, None);
        self.spare_histories = std::mem::replace(&mut self.s.histories, kept);
        self.s.strain_accel = self.cell_acceleration();
    }

    /// Set all velocities and spins to zero (and the cell strain rate on controlled axes).
    /// The stored forces are kept, as in a quench inside a run: their viscous part, from the
    /// former velocities, acts in the next half kick (unlike a parameter change, see
    /// [`Simulation::set_params`]).
    pub fn freeze(&mut self) {
        self.s
            .grains
            .velocities
            .iter_mut()
            .for_each(|v| *v = DVec3::ZERO);
        self.s
            .grains
            .spins
            .iter_mut()
            .for_each(|v| *v = DVec3::ZERO);
        for a in 0..3 {
            if self.s.target.controlled[a] {
                self.s.strain_rate[a] = 0.0;
            }
        }
    }

    fn reset_runaway(&mut self) {
        let p = self.s.target.pressure_scale;
        let a3 = self.mean_diameter.powi(3);
        let n = self.s.grains.len() as f64;
        self.s.runaway_energy = (100.0 * self.s.grains.kinetic_energy()).max(n * p * a3);
    }

    /// Advance one velocity-Verlet step. Returns `Some` if an instability was detected.
    pub fn step(&mut self) -> Option<StopReason> {
        let dt = self.s.dt;
        let h = 0.5 * dt;
        let rot = self.rotations();
        let parallel = self.s.pairs.len() >= self.s.params.parallel_threshold;
        // The cell's half kick does not depend on the grains, so it comes first and the grains'
        // half kick and drift (fluctuating motion, then the affine deformation) share one pass.
        self.kick_cell(h);
        let scale = DVec3::ONE - self.s.strain_rate * dt;
        let new_cell = Cell::new(self.s.cell.lengths * scale);
        {
            let g = &mut self.s.grains;
            let kick_drift = |(((r, v), f), im): (((&mut DVec3, &mut DVec3), &DVec3), &f64)| {
                *v += *f * (h * *im);
                *r = new_cell.wrap((*r + *v * dt) * scale);
            };
            let spin_kick = |((w, t), ii): ((&mut DVec3, &DVec3), &f64)| {
                *w += *t * (h * *ii);
            };
            if parallel {
                // One pass over the grains: translation, then (with rotations) spin.
                let translation = g
                    .positions
                    .par_iter_mut()
                    .zip(g.velocities.par_iter_mut())
                    .zip(self.s.forces.par_iter())
                    .zip(self.inv_mass.par_iter());
                if rot {
                    translation
                        .zip(
                            g.spins
                                .par_iter_mut()
                                .zip(self.s.torques.par_iter())
                                .zip(self.inv_inertia.par_iter()),
                        )
                        .with_min_len(1024)
                        .for_each(|(a, b)| {
                            kick_drift(a);
                            spin_kick(b);
                        });
                } else {
                    translation.with_min_len(1024).for_each(kick_drift);
                }
            } else {
                let translation = g
                    .positions
                    .iter_mut()
                    .zip(g.velocities.iter_mut())
                    .zip(self.s.forces.iter())
                    .zip(self.inv_mass.iter());
                if rot {
                    // One pass, as the parallel path (each grain's own updates, same bits).
                    translation
                        .zip(
                            g.spins
                                .iter_mut()
                                .zip(self.s.torques.iter())
                                .zip(self.inv_inertia.iter()),
                        )
                        .for_each(|(a, b)| {
                            kick_drift(a);
                            spin_kick(b);
                        });
                } else {
                    translation.for_each(kick_drift);
                }
            }
        }
        self.s.cell = new_cell;
        self.s.time += dt;
        if self
            .nlist
            .needs_rebuild(&self.s.cell, &self.s.grains.positions)
        {
            self.rebuild_neighbors();
        }
        self.compute_forces(dt, Some(h));
        self.s.strain_accel = self.cell_acceleration();
        self.kick_cell(h);
        self.s.steps += 1;
        if self.s.steps.is_multiple_of(DT_INTERVAL) {
            self.update_time_step();
        }
        self.instability()
    }

    fn instability(&self) -> Option<StopReason> {
        let st = &self.s.stress;
        let finite = st.x_axis.is_finite()
            && st.y_axis.is_finite()
            && st.z_axis.is_finite()
            && self.s.cell.lengths.is_finite();
        if !finite {
            return Some(StopReason::Instability {
                detail: "non-finite stress or cell (NaN)".into(),
            });
        }
        // (1 + 1e-12): Δt √(K/m) of the Δt rule at exactly the limit is not refused for a
        // rounding error.
        if self.s.time_step_ratio > self.time_step_limit() * (1.0 + 1e-12) {
            return Some(StopReason::Instability {
                detail: format!(
                    "time step {:.3e} s is {:.3} sqrt(m_min/K_N,max) for the stiffest contact, \
                     beyond the stability limit {TIME_STEP_LIMIT}/(1 + damping ratio) = {:.3}",
                    self.s.dt,
                    self.s.time_step_ratio,
                    self.time_step_limit()
                ),
            });
        }
        if self.s.overlap_excess > 0.0 {
            return Some(StopReason::Instability {
                detail: format!(
                    "overlap {:.3} of a diameter exceeds {MAX_OVERLAP}",
                    self.max_overlap()
                ),
            });
        }
        None
    }

    fn runaway(&self) -> Option<StopReason> {
        let ke = self.s.grains.kinetic_energy();
        if !ke.is_finite() || ke > self.s.runaway_energy {
            return Some(StopReason::Instability {
                detail: format!(
                    "runaway kinetic energy {ke:.3e} J > {:.3e} J",
                    self.s.runaway_energy
                ),
            });
        }
        None
    }

    /// Run exactly `steps` steps (or fewer if unstable).
    pub fn run_steps(&mut self, steps: u64) -> StopReason {
        for k in 0..steps {
            if let Some(r) = self.step() {
                return r;
            }
            if (k + 1) % self.s.params.check_interval == 0
                && let Some(r) = self.runaway()
            {
                return r;
            }
        }
        StopReason::StepsDone
    }

    /// Run until the four equilibrium criteria hold, the budget of `max_steps` is spent, or an
    /// instability stops the run. `progress` is called at every equilibrium check.
    pub fn run_to_equilibrium(
        &mut self,
        max_steps: u64,
        progress: &mut dyn FnMut(&Simulation, &Residuals),
    ) -> StopReason {
        let tol = self.s.params.tolerances;
        let interval = self.s.params.check_interval;
        let mut done = 0u64;
        loop {
            let r = self.residuals();
            progress(self, &r);
            match r.worst(&tol) {
                None => return StopReason::Equilibrium,
                Some((criterion, value, tolerance)) if done >= max_steps => {
                    return StopReason::StepBudget {
                        criterion,
                        value,
                        tolerance,
                    };
                }
                _ => {}
            }
            let chunk = interval.min(max_steps - done).max(1);
            for _ in 0..chunk {
                if let Some(r) = self.step() {
                    return r;
                }
            }
            done += chunk;
            if let Some(r) = self.runaway() {
                return r;
            }
        }
    }

    fn rebuild_neighbors(&mut self) {
        // The list builds on the rayon pool only when the force loop does (same threshold).
        self.nlist
            .set_parallel_above(if self.s.pairs.len() >= self.s.params.parallel_threshold {
                granpack_neighbors::DEFAULT_PARALLEL_ABOVE
            } else {
                usize::MAX
            });
        self.nlist
            .build(&self.s.cell, &self.s.grains.positions, &self.s.grains.radii);
        let new_pairs = self.nlist.pairs();
        // Merge the histories of pairs present in both lists (both sorted by (i, j)), into the
        // spare buffers (no allocation once they are warm).
        let mut new_hist = std::mem::take(&mut self.spare_histories);
        let mut new_out = std::mem::take(&mut self.spare_outputs);
        new_hist.clear();
        new_hist.resize(new_pairs.len(), ContactHistory::default());
        new_out.clear();
        new_out.resize(new_pairs.len(), PairOut::default());
        let (mut a, mut b) = (0usize, 0usize);
        while a < self.s.pairs.len() && b < new_pairs.len() {
            match self.s.pairs[a].cmp(&new_pairs[b]) {
                std::cmp::Ordering::Less => a += 1,
                std::cmp::Ordering::Greater => b += 1,
                std::cmp::Ordering::Equal => {
                    new_hist[b] = self.s.histories[a];
                    new_out[b] = self.s.outputs[a];
                    a += 1;
                    b += 1;
                }
            }
        }
        self.s.pairs.clear();
        self.s.pairs.extend_from_slice(new_pairs);
        self.spare_histories = std::mem::replace(&mut self.s.histories, new_hist);
        self.spare_outputs = std::mem::replace(&mut self.s.outputs, new_out);
        self.s
            .reference_positions
            .clone_from(&self.s.grains.positions);
        self.s.reference_cell = self.s.cell;
        self.refresh_pair_data();
    }

    /// Recompute what is derived from the pair list: the pair constants and the scratch sizes.
    fn refresh_pair_data(&mut self) {
        let g = &self.s.grains;
        let params = self.contact;
        self.constants.clear();
        self.constants.extend(self.s.pairs.iter().map(|p| {
            let (i, j) = (p[0] as usize, p[1] as usize);
            PairConstants::new(&params, g.radii[i], g.radii[j], g.masses[i], g.masses[j])
        }));
        self.pair_forces.clear();
        self.pair_forces.resize(self.s.pairs.len(), PairForce::OPEN);
        self.slots_hold_open = true;
        self.block_sums.resize(
            self.s.pairs.len().div_ceil(STRESS_BLOCK),
            BlockSum::default(),
        );
    }
}
