//! Elastic moduli checked by dynamics (issue 12 item 5): a small stress increment applied by
//! the stress-controlled cell of the MD driver, run to equilibrium, against the stiffness
//! matrix's prediction for the same increment.
//!
//! The periodic cell is orthorhombic: it can change its three edge lengths, not shear. So the
//! cell controls the three normal stresses, the shear strains stay zero and the shear stresses
//! are free. The MD response to a diagonal increment `Δσ = δ P d` is the strain
//! `Δε_a = −ln(L_a'/L_a)` (compression positive) and the stiffness matrix predicts
//! `Δε = C_nn⁻¹ Δσ`, with `C_nn` the 3×3 normal block of the 6×6 tensor `C` (not the block of
//! the compliance `C⁻¹`, which would let the shear strains relax).
//!
//! One number per increment, in Pa: `M = (d·Δσ) / (k d·Δε)` with `k = 3` for the isotropic
//! direction `d = (1, 1, 1)` (then `M = ΔP/Δε_v = B`) and `k = 2` for the deviatoric direction
//! `d = (+1, −½, −½)` on one axis (then `M = G` for an isotropic material; for an anisotropic
//! one it is `(d·Δσ)/(2 d·C_nn⁻¹Δσ)`, the shear modulus of that deviatoric direction). The same
//! formula is applied to the MD strain and to the predicted strain.
//!
//! The prediction uses the mean of the compliances of the states before and after the step
//! (`½ (C_nn,0⁻¹ + C_nn,1⁻¹) Δσ`, the trapezoidal rule), so that the smooth Hertz
//! nonlinearity enters at `O(δ²)`; the prediction of the starting state alone is reported too.
//! What remains is the sliding of contacts at the Coulomb limit (non-smooth: it depends on the
//! sign of `δ`), the MD's residuals, and the terms the matrix leaves out (prestress, see
//! [`granpack_moduli::ModuliOptions::geometric_terms`]).
//!
//! Equilibrium must be resolved well below the increment: [`DynamicParams::resolution`] sets
//! the MD tolerances of the step to `resolution · |δ|` (force, torque, stress) and
//! `(resolution · |δ|)²` (kinetic), and the starting state must already meet them
//! ([`tighten`]).

use crate::{Branch, CycleParams, Progress, ProtocolError, Stage, Uninterrupted, run_stage};
use glam::DVec3;
use granpack_core::{ParamError, check_range};
use granpack_md::{EquilibriumTolerances, Simulation};
use granpack_moduli::{ModuliError, ModuliOptions};
use serde::{Deserialize, Serialize};

/// Direction of the stress increment on the diagonal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StressDirection {
    /// `d = (1, 1, 1)`: the bulk modulus `B = ΔP/Δε_v`.
    Isotropic,
    /// `d = (+1, −½, −½)` with the `+1` on `axis` (0, 1 or 2): a deviatoric (axisymmetric)
    /// increment at constant pressure; the modulus is a shear modulus.
    Deviatoric {
        /// Axis of the `+1` (0, 1 or 2).
        axis: usize,
    },
}

impl StressDirection {
    /// The direction vector `d`.
    pub fn vector(&self) -> DVec3 {
        match *self {
            StressDirection::Isotropic => DVec3::ONE,
            StressDirection::Deviatoric { axis } => {
                let mut d = DVec3::splat(-0.5);
                d[axis] = 1.0;
                d
            }
        }
    }

    /// `k` of `M = (d·Δσ)/(k d·Δε)`: 3 for the bulk modulus, 2 for a shear modulus.
    fn factor(&self) -> f64 {
        match self {
            StressDirection::Isotropic => 3.0,
            StressDirection::Deviatoric { .. } => 2.0,
        }
    }

    /// The modulus `M = (d·Δσ)/(k d·Δε)` of a strain response `strain` to `Δσ = δ P d`.
    pub fn modulus(&self, stress_increment: f64, strain: DVec3) -> f64 {
        let d = self.vector();
        stress_increment * d.length_squared() / (self.factor() * d.dot(strain))
    }
}

/// Parameters of one stress step; `Default`: a deviatoric step of 10⁻³ P on axis 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicParams {
    /// Direction of the increment (default: deviatoric on axis 0).
    pub direction: StressDirection,
    /// Signed magnitude δ: `Δσ = δ P d`, P the state's pressure scale (dimensionless, default
    /// 10⁻³; allowed 10⁻⁶ ≤ |δ| ≤ 0.2).
    pub magnitude: f64,
    /// MD tolerances of the step relative to |δ| (dimensionless, default 10⁻³, allowed
    /// [10⁻⁶, 0.1]): force, torque and stress at `resolution·|δ|`, kinetic at its square.
    pub resolution: f64,
    /// Step budget of the stage (default 10⁷).
    pub max_steps: u64,
}

impl Default for DynamicParams {
    fn default() -> Self {
        Self {
            direction: StressDirection::Deviatoric { axis: 0 },
            magnitude: 1e-3,
            resolution: 1e-3,
            max_steps: 10_000_000,
        }
    }
}

impl DynamicParams {
    /// Validate every field; the error names the field.
    pub fn validate(&self) -> Result<(), ParamError> {
        if let StressDirection::Deviatoric { axis } = self.direction
            && axis > 2
        {
            return Err(ParamError::new("direction.axis", axis, "0, 1 or 2"));
        }
        check_range("magnitude", self.magnitude.abs(), 1e-6, 0.2)?;
        check_range("resolution", self.resolution, 1e-6, 0.1)?;
        if self.max_steps == 0 {
            return Err(ParamError::new("max_steps", 0, ">= 1"));
        }
        Ok(())
    }

    /// The MD tolerances of the step: `resolution·|δ|`, kinetic `(resolution·|δ|)²`.
    pub fn tolerances(&self) -> EquilibriumTolerances {
        let t = self.resolution * self.magnitude.abs();
        EquilibriumTolerances {
            force: t,
            torque: t,
            stress: t,
            kinetic: t * t,
        }
    }
}

/// Errors of the dynamic check.
#[derive(Debug, thiserror::Error)]
pub enum DynamicError {
    /// The MD part (bad parameter, no equilibrium).
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    /// The stiffness matrix could not be solved.
    #[error("moduli: {0}")]
    Moduli(#[from] ModuliError),
}

impl From<ParamError> for DynamicError {
    fn from(e: ParamError) -> Self {
        DynamicError::Protocol(e.into())
    }
}

/// Tighten the equilibrium of `sim` to `tolerances` (its target and other parameters kept) and
/// run it back to equilibrium, reporting to `progress`; returns the MD steps it took. A stage
/// ([`Stage::holding`]) run by [`run_stage`]: at the tolerances the state already has, it only
/// re-checks it.
pub fn tighten(
    sim: &mut Simulation,
    tolerances: EquilibriumTolerances,
    max_steps: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<u64, ProtocolError> {
    let stage = Stage {
        tolerances,
        ..Stage::holding("dynamic check: tighten", sim, max_steps)?
    };
    Ok(run_stage(sim, &stage, &mut Uninterrupted, progress)?.0)
}

/// Take `sim` (in equilibrium at the first pressure of `cycle`'s schedule) up the ascending
/// branch of `cycle` to `pressure` (one of its pressures), one stage per pressure at the
/// cycle's loading cap and [`CycleParams::max_steps`], run by [`run_stage`]; μ, ζ, the rate
/// control and the tolerances stay `sim`'s. Returns the MD steps.
pub fn load_to(
    sim: &mut Simulation,
    pressure: f64,
    cycle: &CycleParams,
) -> Result<u64, ProtocolError> {
    cycle.validate()?;
    let md = *sim.params();
    let mut steps = 0;
    for (p, branch) in cycle.schedule().into_iter().skip(1) {
        if branch != Branch::Ascending || p > pressure * (1.0 + 1e-9) {
            break;
        }
        let stage = Stage {
            max_inertia: cycle.max_inertia_for(Branch::Ascending),
            ..Stage::from_md(
                format!("dynamic check: load to {p:.3e} Pa"),
                p,
                &md,
                cycle.max_steps,
            )
        };
        steps += run_stage(sim, &stage, &mut Uninterrupted, &mut |_| {})?.0;
    }
    Ok(steps)
}

/// Contacts with `|F_T| ≥ level · μ F_N^el` (the Coulomb limit when `level` is 1 − 10⁻⁶).
pub fn mobilized_contacts(sim: &Simulation, level: f64) -> usize {
    let mu = sim.params().material.friction;
    if mu == 0.0 {
        return 0;
    }
    sim.contacts()
        .iter()
        .filter(|c| {
            c.elastic_normal_force > 0.0
                && c.tangential_force.length() >= level * mu * c.elastic_normal_force
        })
        .count()
}

/// Mobilization from which a contact counts as at the Coulomb limit in the reports.
pub const AT_LIMIT: f64 = 1.0 - 1e-6;

/// The MD response to one stress step.
#[derive(Debug, Clone)]
pub struct StressStep {
    /// The step's parameters.
    pub params: DynamicParams,
    /// Pressure scale P of the starting state (Pa).
    pub pressure_pa: f64,
    /// Strain response `−ln(L_a'/L_a)` (compression positive).
    pub strain: DVec3,
    /// Modulus `M` from the MD strain (Pa).
    pub dynamic_pa: f64,
    /// MD steps to the new equilibrium.
    pub steps: u64,
    /// Contacts at the Coulomb limit ([`AT_LIMIT`]) before and after the step.
    pub at_limit: (usize, usize),
    /// The state after the step, in equilibrium at the new target.
    pub after: Simulation,
}

/// Apply `Δσ = δ P d` to a copy of `base` (which must be in equilibrium at the isotropic or
/// per-axis target it carries, within the step's tolerances) and run it to equilibrium.
pub fn stress_step(base: &Simulation, params: &DynamicParams) -> Result<StressStep, ProtocolError> {
    params.validate()?;
    let tol = params.tolerances();
    if let Some((criterion, value, tolerance)) = base.residuals().worst(&tol) {
        return Err(ProtocolError::NoEquilibrium {
            stage: "dynamic check: starting state (tighten it first)".into(),
            reason: granpack_md::StopReason::StepBudget {
                criterion,
                value,
                tolerance,
            },
        });
    }
    let p = base.target().pressure_scale;
    let ds = params.magnitude * p;
    let target = base.target().stress + params.direction.vector() * ds;
    // Keep the pressure scale of the starting state: the reduced tolerances, the inertia cap
    // and the time step rule stay those of the base state.
    let stage = Stage {
        stress: Some(target.to_array()),
        tolerances: tol,
        ..Stage::holding("dynamic check: stress step", base, params.max_steps)?
    };
    let before = mobilized_contacts(base, AT_LIMIT);
    let mut sim = base.clone();
    let (steps, _) = run_stage(&mut sim, &stage, &mut Uninterrupted, &mut |_| {})?;
    let l0 = base.cell().lengths;
    let l1 = sim.cell().lengths;
    let strain = DVec3::new(
        -(l1.x / l0.x).ln(),
        -(l1.y / l0.y).ln(),
        -(l1.z / l0.z).ln(),
    );
    Ok(StressStep {
        params: *params,
        pressure_pa: p,
        strain,
        dynamic_pa: params.direction.modulus(ds, strain),
        steps,
        at_limit: (before, mobilized_contacts(&sim, AT_LIMIT)),
        after: sim,
    })
}

/// The stiffness matrix's prediction for a step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Predicted strain `½ (C_nn,0⁻¹ + C_nn,1⁻¹) Δσ`.
    pub strain: [f64; 3],
    /// Modulus from the predicted strain (Pa).
    pub modulus_pa: f64,
    /// Modulus from the starting state's tensor alone (Pa).
    pub start_modulus_pa: f64,
}

/// The normal 3×3 block of a state's stiffness tensor `C` (Pa).
pub fn normal_block(
    sim: &Simulation,
    options: &ModuliOptions,
) -> Result<[[f64; 3]; 3], ModuliError> {
    let c = granpack_moduli::compute(&crate::network(sim), options)?.stiffness;
    Ok([
        [c[0][0], c[0][1], c[0][2]],
        [c[1][0], c[1][1], c[1][2]],
        [c[2][0], c[2][1], c[2][2]],
    ])
}

fn solve3(c: &[[f64; 3]; 3], b: DVec3) -> DVec3 {
    let m = glam::DMat3::from_cols_array_2d(c).transpose();
    m.inverse() * b
}

/// Predict the strain of `step` with the stiffness matrices of `base` and `step.after`.
pub fn predict(
    base: &Simulation,
    step: &StressStep,
    options: &ModuliOptions,
) -> Result<Prediction, ModuliError> {
    let ds = step.params.magnitude * step.pressure_pa;
    let dsig = step.params.direction.vector() * ds;
    let e0 = solve3(&normal_block(base, options)?, dsig);
    let e1 = solve3(&normal_block(&step.after, options)?, dsig);
    let e = 0.5 * (e0 + e1);
    Ok(Prediction {
        strain: e.to_array(),
        modulus_pa: step.params.direction.modulus(ds, e),
        start_modulus_pa: step.params.direction.modulus(ds, e0),
    })
}

/// One dynamic check: the MD modulus against the stiffness matrix's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DynamicCheck {
    /// The step.
    pub params: DynamicParams,
    /// Modulus from the MD strain (Pa).
    pub dynamic_pa: f64,
    /// Modulus predicted by the stiffness matrix (trapezoidal, Pa).
    pub static_pa: f64,
    /// Prediction of the starting state alone (Pa).
    pub static_start_pa: f64,
    /// `(dynamic − static)/static`.
    pub relative_difference: f64,
    /// MD strain response (compression positive).
    pub strain_md: [f64; 3],
    /// Predicted strain.
    pub strain_matrix: [f64; 3],
    /// MD steps of the step.
    pub steps: u64,
    /// Contacts at the Coulomb limit before and after.
    pub at_limit: (usize, usize),
}

impl DynamicCheck {
    /// Combine a step and a prediction.
    pub fn new(step: &StressStep, prediction: &Prediction) -> Self {
        Self {
            params: step.params,
            dynamic_pa: step.dynamic_pa,
            static_pa: prediction.modulus_pa,
            static_start_pa: prediction.start_modulus_pa,
            relative_difference: step.dynamic_pa / prediction.modulus_pa - 1.0,
            strain_md: step.strain.to_array(),
            strain_matrix: prediction.strain,
            steps: step.steps,
            at_limit: step.at_limit,
        }
    }
}

/// Run a stress step on `base` and compare it with the stiffness matrix built with `options`.
pub fn check(
    base: &Simulation,
    params: &DynamicParams,
    options: &ModuliOptions,
) -> Result<DynamicCheck, DynamicError> {
    let step = stress_step(base, params)?;
    let prediction = predict(base, &step, options)?;
    Ok(DynamicCheck::new(&step, &prediction))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modulus_of_an_isotropic_medium_is_b_and_g() {
        // Isotropic medium: Δε = Δσ_dev/(2G) + (tr Δσ/3)/(3B) per axis.
        let (b, g) = (3.0e8, 1.7e8);
        let strain = |d: DVec3| {
            let p = (d.x + d.y + d.z) / 3.0;
            (d - DVec3::splat(p)) / (2.0 * g) + DVec3::splat(p / (3.0 * b))
        };
        let iso = StressDirection::Isotropic;
        let m = iso.modulus(1.0, strain(iso.vector()));
        assert!((m / b - 1.0).abs() < 1e-12, "{m}");
        for axis in 0..3 {
            let dev = StressDirection::Deviatoric { axis };
            let m = dev.modulus(1.0, strain(dev.vector()));
            assert!((m / g - 1.0).abs() < 1e-12, "{m}");
        }
    }

    #[test]
    fn bad_params_name_the_field() {
        let p = DynamicParams {
            magnitude: 0.5,
            ..DynamicParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "magnitude");
        let p = DynamicParams {
            direction: StressDirection::Deviatoric { axis: 3 },
            ..DynamicParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "direction.axis");
        let p = DynamicParams {
            resolution: 0.0,
            ..DynamicParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "resolution");
    }

    #[test]
    fn normal_block_solve_inverts() {
        let c = [[3.0, 1.0, 0.5], [1.0, 2.0, 0.2], [0.5, 0.2, 4.0]];
        let b = DVec3::new(1.0, -2.0, 0.3);
        let e = solve3(&c, b);
        for r in 0..3 {
            let s = c[r][0] * e.x + c[r][1] * e.y + c[r][2] * e.z;
            assert!((s - b[r]).abs() < 1e-12);
        }
    }
}
