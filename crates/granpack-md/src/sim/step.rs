//! The velocity-Verlet step and its guards (instability, runaway energy), the runs to a step
//! count or to equilibrium, and the neighbour rebuild with its history merge.

use super::pieces::{Drift, GrainPiece, any_thread_piece};
use super::*;

impl Simulation {
    pub(crate) fn reset_runaway(&mut self) {
        let p = self.s.target.pressure_scale;
        let a3 = self.mean_diameter.powi(3);
        let n = self.s.grains.len() as f64;
        self.s.runaway_energy = (100.0 * self.s.grains.kinetic_energy()).max(n * p * a3);
    }

    /// Advance one velocity-Verlet step. Returns `Some` if an instability was detected.
    pub fn step(&mut self) -> Option<StopReason> {
        self.step_with(Closing::Now)
    }

    /// One step, its closing kick applied as `closing` says (always applied when it stops).
    fn step_with(&mut self, closing: Closing) -> Option<StopReason> {
        let dt = self.s.dt;
        let h = 0.5 * dt;
        let rot = self.rotations();
        let parallel = self.s.pairs.len() >= self.s.params.parallel_threshold;
        // The last step's closing kick, if it was left to this pass: added first, as its own
        // addition, so the velocities take the same two kicks as in two passes.
        let closing_h = self.pending_kick.take();
        // The cell's half kick does not depend on the grains, so it comes first and the grains'
        // half kick and drift (fluctuating motion, then the affine deformation) share one pass.
        self.kick_cell(h);
        let scale = DVec3::ONE - self.s.strain_rate * dt;
        let new_cell = Cell::new(self.s.cell.lengths * scale);
        let drift = Drift {
            h,
            closing: closing_h,
            dt,
            scale,
            cell: new_cell,
            rot,
            moved: self.nlist.displacement_test(&new_cell, self.s.grains.len()),
        };
        let kick_drift = |p: GrainPiece| p.kick_drift(&drift);
        let (inv_mass, inv_inertia) = (&self.inv_mass, &self.inv_inertia);
        let moved = if parallel {
            let partition = self.partition.as_deref();
            any_thread_piece(&mut self.s, inv_mass, inv_inertia, partition, kick_drift)
        } else {
            kick_drift(GrainPiece::all(&mut self.s, inv_mass, inv_inertia))
        };
        self.forces_cleared = true;
        self.s.cell = new_cell;
        self.s.time += dt;
        // The neighbour list's rebuild test ran on each piece of new positions in the pass.
        if moved {
            if self.sort_due() {
                // Renumbering builds the list anew, carrying every history.
                self.sort_spatially();
            } else {
                self.rebuild_neighbors();
            }
        }
        self.compute_forces(dt, Some(h), closing);
        self.s.strain_accel = self.cell_acceleration();
        self.kick_cell(h);
        self.s.steps += 1;
        if self.s.steps.is_multiple_of(DT_INTERVAL) {
            self.update_time_step();
        }
        let stop = self.instability();
        if stop.is_some() {
            self.settle_kick();
        }
        stop
    }

    pub(crate) fn instability(&self) -> Option<StopReason> {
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

    pub(crate) fn runaway(&self) -> Option<StopReason> {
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
            // The velocities are read after the last step and at each runaway check.
            let seen = k + 1 == steps || (k + 1) % self.s.params.check_interval == 0;
            if let Some(r) = self.step_with(if seen {
                Closing::Now
            } else {
                Closing::WithNextStep
            }) {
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
            for k in 0..chunk {
                // The residuals read the velocities after the chunk's last step.
                if let Some(r) = self.step_with(if k + 1 == chunk {
                    Closing::Now
                } else {
                    Closing::WithNextStep
                }) {
                    return r;
                }
            }
            done += chunk;
            if let Some(r) = self.runaway() {
                return r;
            }
        }
    }

    /// A neighbour rebuild now should also renumber the grains ([`MdParams::spatial_sort`]).
    fn sort_due(&self) -> bool {
        match self.s.params.spatial_sort {
            SpatialSort::Never => false,
            SpatialSort::AtRebuild { interval } => {
                self.s.steps.saturating_sub(self.s.sorted_at_step) >= interval
            }
        }
    }

    pub(crate) fn rebuild_neighbors(&mut self) {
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
    pub(crate) fn refresh_pair_data(&mut self) {
        let g = &self.s.grains;
        let params = self.contact;
        self.constants.clear();
        self.constants.extend(self.s.pairs.iter().map(|p| {
            let (i, j) = (p[0] as usize, p[1] as usize);
            PairConstants::new(&params, g.radii[i], g.radii[j], g.masses[i], g.masses[j])
        }));
        self.partition = None;
        self.block_sums.resize(
            self.s.pairs.len().div_ceil(STRESS_BLOCK),
            BlockSum::default(),
        );
    }
}
