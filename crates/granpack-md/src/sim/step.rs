//! The velocity-Verlet step and its guards (instability, runaway energy), the runs to a step
//! count or to equilibrium, and the neighbour rebuild with its history merge.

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
                let piece = piece_per_thread(g.positions.len());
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
                        .with_min_len(piece)
                        .for_each(|(a, b)| {
                            kick_drift(a);
                            spin_kick(b);
                        });
                } else {
                    translation.with_min_len(piece).for_each(kick_drift);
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
