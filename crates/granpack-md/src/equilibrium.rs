//! Equilibrium criteria (SPEC §4) and stop reasons.

use granpack_core::{ParamError, check_range};
use serde::{Deserialize, Serialize};

/// Tolerances of the four equilibrium criteria, in reduced units (defaults: SPEC §4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EquilibriumTolerances {
    /// Net force on every non-rattler grain below `force · a² P` (a mean diameter, P target pressure).
    pub force: f64,
    /// Net torque on every non-rattler grain below `torque · a³ P`.
    pub torque: f64,
    /// `|σ_αα − σ_target,αα| < stress · P` on every controlled axis.
    pub stress: f64,
    /// Kinetic energy per grain below `kinetic · P a³`.
    pub kinetic: f64,
}

impl Default for EquilibriumTolerances {
    fn default() -> Self {
        Self {
            force: 1e-4,
            torque: 1e-4,
            stress: 1e-4,
            kinetic: 1e-8,
        }
    }
}

impl EquilibriumTolerances {
    /// Validate (each in (0, 1]).
    pub fn validate(&self) -> Result<(), ParamError> {
        check_range("tolerances.force", self.force, 1e-14, 1.0)?;
        check_range("tolerances.torque", self.torque, 1e-14, 1.0)?;
        check_range("tolerances.stress", self.stress, 1e-14, 1.0)?;
        check_range("tolerances.kinetic", self.kinetic, 1e-20, 1.0)?;
        Ok(())
    }
}

/// One of the four equilibrium criteria.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// Largest net force on a non-rattler grain.
    Force,
    /// Largest net torque on a non-rattler grain.
    Torque,
    /// Largest stress error on a controlled axis.
    Stress,
    /// Kinetic energy per grain.
    Kinetic,
}

/// The four equilibrium residuals in reduced units (each compared with its tolerance).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Residuals {
    /// max |F_i| / (a² P) over non-rattlers.
    pub force: f64,
    /// max |T_i| / (a³ P) over non-rattlers.
    pub torque: f64,
    /// max |σ_αα − target| / P over controlled axes.
    pub stress: f64,
    /// (translational kinetic energy of non-rattlers per grain) / (P a³).
    pub kinetic: f64,
    /// (rotational kinetic energy of non-rattlers per grain) / (P a³): reported, not a criterion.
    #[serde(default)]
    pub rotational_kinetic: f64,
}

impl Residuals {
    /// The criterion furthest from being met (largest residual/tolerance ratio), with its
    /// value and tolerance; `None` when all hold.
    pub fn worst(&self, tol: &EquilibriumTolerances) -> Option<(Criterion, f64, f64)> {
        let all = [
            (Criterion::Force, self.force, tol.force),
            (Criterion::Torque, self.torque, tol.torque),
            (Criterion::Stress, self.stress, tol.stress),
            (Criterion::Kinetic, self.kinetic, tol.kinetic),
        ];
        let mut worst: Option<(Criterion, f64, f64)> = None;
        for (c, v, t) in all {
            let failing = v.is_nan() || v >= t;
            if failing && worst.is_none_or(|(_, wv, wt)| v / t > wv / wt || v.is_nan()) {
                worst = Some((c, v, t));
            }
        }
        worst
    }
}

/// Why a run stopped.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum StopReason {
    /// All four criteria hold.
    Equilibrium,
    /// The requested number of steps was run (plain stepping, no equilibrium sought).
    StepsDone,
    /// The step budget ran out; the worst criterion, its value and tolerance.
    StepBudget {
        /// Worst failing criterion.
        criterion: Criterion,
        /// Its residual (reduced units).
        value: f64,
        /// Its tolerance.
        tolerance: f64,
    },
    /// The run became unstable and was stopped before producing garbage.
    Instability {
        /// What was detected.
        detail: String,
    },
}

impl StopReason {
    /// Short machine-readable name: `equilibrium`, `steps_done`, `step_budget`, `instability`.
    pub fn name(&self) -> &'static str {
        match self {
            StopReason::Equilibrium => "equilibrium",
            StopReason::StepsDone => "steps_done",
            StopReason::StepBudget { .. } => "step_budget",
            StopReason::Instability { .. } => "instability",
        }
    }

    /// A sentence for the user.
    pub fn describe(&self) -> String {
        match self {
            StopReason::Equilibrium => "equilibrium reached".into(),
            StopReason::StepsDone => "requested steps done".into(),
            StopReason::StepBudget {
                criterion,
                value,
                tolerance,
            } => format!(
                "step budget exhausted: {criterion:?} criterion fails, residual {value:.3e} > tolerance {tolerance:.1e} ({:.1}x)",
                value / tolerance
            ),
            StopReason::Instability { detail } => format!("unstable: {detail}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worst_picks_largest_ratio_and_nan() {
        let tol = EquilibriumTolerances::default();
        let r = Residuals {
            force: 5e-4,
            torque: 1e-5,
            stress: 3e-3,
            kinetic: 0.0,
            rotational_kinetic: 1.0,
        };
        assert_eq!(r.worst(&tol).unwrap().0, Criterion::Stress);
        let ok = Residuals {
            force: 1e-5,
            torque: 1e-5,
            stress: 1e-5,
            kinetic: 1e-9,
            rotational_kinetic: 0.0,
        };
        assert!(ok.worst(&tol).is_none());
        let nan = Residuals {
            force: f64::NAN,
            ..ok
        };
        assert_eq!(nan.worst(&tol).unwrap().0, Criterion::Force);
    }
}
