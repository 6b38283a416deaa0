//! FIRE relaxation to equilibrium (Bitzek et al., PRL 97, 170201 (2006); the initial delay and
//! the bounded time step of FIRE 2.0, Guénolé et al., Comput. Mater. Sci. 175, 109584 (2020)).
//!
//! The run is the ordinary MD run (the same velocity-Verlet step, contact law, damping, cell
//! controller and guards, [`Simulation::step`]) with, after every step, the FIRE rule on the
//! grains' velocities:
//! - the power P = Σ F_i·v_i (plus, with [`FireCell::Included`], the cell's
//!   Σ_α (σ_t,αα − σ_αα) A_α L_α ε̇_α) is computed;
//! - if P > 0 the velocities are turned towards the forces, v ← (1 − α) v + α |v| F̂ (|v|, F̂
//!   over all 3N components); after `delay_steps` steps of positive power in a row α decays by
//!   `alpha_decay` per step and the time step grows by `time_step_growth`, up to
//!   `max_time_step_factor` √(m_min/K_N,max) and never beyond the driver's stability limit
//!   [`crate::TIME_STEP_LIMIT`]`/(1 + ζ)` for the stiffest current contact;
//! - if P ≤ 0 (the system moves uphill) every velocity is set to zero (and, with
//!   [`FireCell::Included`], the strain rate of every controlled axis), α returns to
//!   `alpha_start` and the time step shrinks by `time_step_shrink`, never below the Δt rule's.
//!
//! The equilibrium test is the driver's ([`Simulation::residuals`] against the run's
//! [`crate::EquilibriumTolerances`], at the same `check_interval`): at a FIRE fixed point the
//! velocities vanish and the forces are those of the conservative law, so a state FIRE calls
//! equilibrated satisfies exactly the criteria of the damped run. The parameters of the state
//! (`MdParams`, the Δt rule) are not changed: the time step is restored to the rule's value
//! when the call returns.
//!
//! The FIRE state (α, the count of positive steps, the time-step factor) lives in one call of
//! [`Simulation::run_fire_to_equilibrium`] and starts afresh at the next: a caller that cuts a
//! stage into segments at fixed step counts (the protocol's polls) gets the same trajectory
//! whether or not it was interrupted and resumed between them.

use crate::equilibrium::{Residuals, StopReason};
use crate::{DT_INTERVAL, Simulation};
use granpack_core::{ParamError, check_range};
use serde::{Deserialize, Serialize};

/// Whether the cell's degrees of freedom take part in the FIRE power test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FireCell {
    /// The cell stays under the driver's stress controller alone.
    Controller,
    /// The cell's power joins the grains' in the test, and its strain rate is zeroed with the
    /// grains' velocities when the power is not positive (default).
    #[default]
    Included,
}

/// Parameters of the FIRE minimiser; `Default` follows Bitzek et al. (2006) with the time step
/// bounded by the MD driver's stability range, and the cell in the power test (as ASE's cell
/// filters do).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FireParams {
    /// Steps of positive power in a row before α decays and the time step grows (default: 5,
    /// N_min of Bitzek et al.; allowed range [0, 10⁶]).
    pub delay_steps: u64,
    /// Mixing α after a restart (dimensionless; default: 0.1; allowed range (0, 1)).
    pub alpha_start: f64,
    /// Factor f_α on α per step after the delay (dimensionless; default: 0.99; allowed range
    /// (0, 1]).
    pub alpha_decay: f64,
    /// Factor f_inc on the time step per step after the delay (dimensionless; default: 1.1;
    /// allowed range [1, 2]).
    pub time_step_growth: f64,
    /// Factor f_dec on the time step at a restart (dimensionless; default: 0.5; allowed range
    /// (0, 1]); the time step never goes below the driver's Δt rule.
    pub time_step_shrink: f64,
    /// Largest time step as c_Δt in Δt = c_Δt √(m_min/K_N,max) (dimensionless; default: 0.3,
    /// three times the driver's 0.1 and inside the range where the undamped step is stable
    /// and conserves energy to 10⁻³, `docs/stability/STABILITY.md`; allowed range [10⁻⁶, 0.4], and the step never goes beyond
    /// the driver's stability limit; at or below the run's
    /// `time_step_factor`, or with a `fixed_time_step`, the time step does not grow).
    pub max_time_step_factor: f64,
    /// Whether the cell joins the power test (default: [`FireCell::Included`], it does: the
    /// fastest of the two, `docs/relaxation.md`).
    pub cell: FireCell,
}

impl Default for FireParams {
    fn default() -> Self {
        Self {
            delay_steps: 5,
            alpha_start: 0.1,
            alpha_decay: 0.99,
            time_step_growth: 1.1,
            time_step_shrink: 0.5,
            max_time_step_factor: 0.3,
            cell: FireCell::Included,
        }
    }
}

impl FireParams {
    /// Validate every field once, at the boundary; the error names the field.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.delay_steps > 1_000_000 {
            return Err(ParamError::new(
                "fire.delay_steps",
                self.delay_steps,
                "[0, 1000000]",
            ));
        }
        if !(self.alpha_start > 0.0 && self.alpha_start < 1.0) {
            return Err(ParamError::new(
                "fire.alpha_start",
                self.alpha_start,
                "(0, 1)",
            ));
        }
        if !(self.alpha_decay > 0.0 && self.alpha_decay <= 1.0) {
            return Err(ParamError::new(
                "fire.alpha_decay",
                self.alpha_decay,
                "(0, 1]",
            ));
        }
        check_range("fire.time_step_growth", self.time_step_growth, 1.0, 2.0)?;
        if !(self.time_step_shrink > 0.0 && self.time_step_shrink <= 1.0) {
            return Err(ParamError::new(
                "fire.time_step_shrink",
                self.time_step_shrink,
                "(0, 1]",
            ));
        }
        check_range(
            "fire.max_time_step_factor",
            self.max_time_step_factor,
            1e-6,
            0.4,
        )?;
        Ok(())
    }
}

/// The FIRE state of one call.
struct FireState {
    alpha: f64,
    positive_steps: u64,
    /// Time step over the Δt rule's (≥ 1).
    growth: f64,
}

impl Simulation {
    /// Run with the FIRE rule (see the [module docs](crate::fire)) until the four equilibrium
    /// criteria hold, the budget of `max_steps` is spent, or an instability stops the run;
    /// `progress` is called at every equilibrium check. The same checks, at the same cadence,
    /// as [`Simulation::run_to_equilibrium`]. `fire` must have been validated.
    pub fn run_fire_to_equilibrium(
        &mut self,
        fire: &FireParams,
        max_steps: u64,
        progress: &mut dyn FnMut(&Simulation, &Residuals),
    ) -> StopReason {
        let tol = self.params().tolerances;
        let interval = self.params().check_interval;
        let growth_max = match self.params().fixed_time_step {
            Some(_) => 1.0,
            None => (fire.max_time_step_factor / self.params().time_step_factor).max(1.0),
        };
        let mut base = self.dt();
        let mut st = FireState {
            alpha: fire.alpha_start,
            positive_steps: 0,
            growth: 1.0,
        };
        let mut done = 0u64;
        let stop = 'run: loop {
            let r = self.residuals();
            progress(self, &r);
            match r.worst(&tol) {
                None => break 'run StopReason::Equilibrium,
                Some((criterion, value, tolerance)) if done >= max_steps => {
                    break 'run StopReason::StepBudget {
                        criterion,
                        value,
                        tolerance,
                    };
                }
                _ => {}
            }
            let chunk = interval.min(max_steps - done).max(1);
            for _ in 0..chunk {
                *self.relaxation_parts().dt = base * st.growth;
                if let Some(r) = self.step() {
                    break 'run r;
                }
                if self.steps().is_multiple_of(DT_INTERVAL) {
                    // The step re-evaluated the Δt rule.
                    base = self.dt();
                }
                self.fire_update(fire, &mut st, growth_max);
            }
            done += chunk;
            if let Some(r) = self.runaway() {
                break 'run r;
            }
        };
        *self.relaxation_parts().dt = base;
        stop
    }

    /// The FIRE rule after one step.
    fn fire_update(&mut self, fire: &FireParams, st: &mut FireState, growth_max: f64) {
        let cell_power = match fire.cell {
            FireCell::Controller => 0.0,
            FireCell::Included => {
                let (stress, target, cell) = (self.stress(), *self.target(), *self.cell());
                let rate = self.strain_rate();
                (0..3)
                    .filter(|&a| target.controlled[a])
                    .map(|a| {
                        (target.stress[a] - stress.col(a)[a])
                            * cell.face_area(a)
                            * cell.lengths[a]
                            * rate[a]
                    })
                    .sum()
            }
        };
        let controlled = self.target().controlled;
        let p = self.relaxation_parts();
        let (mut power, mut vv, mut ff) = (cell_power, 0.0, 0.0);
        for (v, f) in p.velocities.iter().zip(p.forces) {
            power += f.dot(*v);
            vv += v.length_squared();
            ff += f.length_squared();
        }
        // The stability bound of the grown step: Δt √(K_N,max/m_min) scales with the factor.
        let stable = if p.time_step_ratio > 0.0 {
            (p.time_step_limit / p.time_step_ratio).max(1.0)
        } else {
            growth_max
        };
        let limit = growth_max.min(stable);
        if power > 0.0 {
            if ff > 0.0 {
                let mix = st.alpha * (vv / ff).sqrt();
                let keep = 1.0 - st.alpha;
                for (v, f) in p.velocities.iter_mut().zip(p.forces) {
                    *v = *v * keep + *f * mix;
                }
            }
            st.positive_steps += 1;
            if st.positive_steps > fire.delay_steps {
                st.growth = (st.growth * fire.time_step_growth).min(limit);
                st.alpha *= fire.alpha_decay;
            }
        } else {
            p.velocities.iter_mut().for_each(|v| *v = glam::DVec3::ZERO);
            if fire.cell == FireCell::Included {
                for a in 0..3 {
                    if controlled[a] {
                        p.strain_rate[a] = 0.0;
                    }
                }
            }
            st.positive_steps = 0;
            st.alpha = fire.alpha_start;
            st.growth = (st.growth * fire.time_step_shrink).max(1.0);
        }
        st.growth = st.growth.min(limit);
    }
}
