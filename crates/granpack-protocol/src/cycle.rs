//! The compression cycle (SPEC §5): 10 kPa → 100 MPa → 10 kPa in steps of ratio √10,
//! quasi-static (I ≤ 10⁻⁴), μ = 0.3, one equilibrium state recorded per pressure.

use crate::elastic::{ModuliRecord, moduli, options_for};
use crate::{AssemblyParams, Progress, Protocol, ProtocolError, Record, equilibrate, make_record};
use granpack_core::{ParamError, check_range};
use granpack_md::{Simulation, StressTarget};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// When the stiffness-matrix moduli are computed along the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ModuliWhen {
    /// Never.
    Never,
    /// On the ascending branch (the paper's Figure 2), the default.
    #[default]
    Ascending,
    /// On every state.
    Always,
}

/// Parameters of the cycle; `Default` = the paper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CycleParams {
    /// Lowest pressure (Pa): start and end of the cycle.
    pub p_min: f64,
    /// Highest pressure (Pa).
    pub p_max: f64,
    /// Pressure steps per decade (2 gives the paper's ratio √10).
    pub steps_per_decade: u32,
    /// Inertia-number cap I_max during the cycle.
    pub max_inertia: f64,
    /// Step budget per pressure stage.
    pub max_steps: u64,
    /// When to compute moduli.
    pub moduli: ModuliWhen,
}

impl Default for CycleParams {
    fn default() -> Self {
        Self {
            p_min: 1e4,
            p_max: 1e8,
            steps_per_decade: 2,
            max_inertia: 1e-4,
            max_steps: 20_000_000,
            moduli: ModuliWhen::Ascending,
        }
    }
}

impl CycleParams {
    /// Validate; the error names the field.
    pub fn validate(&self) -> Result<(), ParamError> {
        check_range("p_min", self.p_min, 1e-3, 1e12)?;
        check_range("p_max", self.p_max, self.p_min, 1e12)?;
        if self.steps_per_decade == 0 || self.steps_per_decade > 100 {
            return Err(ParamError::new(
                "steps_per_decade",
                self.steps_per_decade,
                "[1, 100]",
            ));
        }
        check_range("max_inertia", self.max_inertia, 1e-9, 1.0)?;
        if self.max_steps == 0 {
            return Err(ParamError::new("max_steps", 0, ">= 1"));
        }
        Ok(())
    }

    /// The pressures of the cycle with their branch: the start, the ascending states up to
    /// `p_max`, then the descending ones back to `p_min` (17 states for the paper's values).
    pub fn schedule(&self) -> Vec<(f64, Branch)> {
        let decades = (self.p_max / self.p_min).log10();
        let k = (decades * self.steps_per_decade as f64).round() as i32;
        let p = |i: i32| self.p_min * 10f64.powf(i as f64 / self.steps_per_decade as f64);
        let mut out: Vec<(f64, Branch)> = (0..=k).map(|i| (p(i), Branch::Ascending)).collect();
        out.extend((0..k).rev().map(|i| (p(i), Branch::Descending)));
        out
    }
}

/// Which branch of the cycle a state is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Branch {
    /// Loading (including the initial state).
    Ascending,
    /// Unloading.
    Descending,
}

/// One equilibrium state of the cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleRecord {
    /// Position in the schedule (0 = the assembled state).
    pub index: usize,
    /// Branch.
    pub branch: Branch,
    /// The state's measurements and run statistics.
    #[serde(flatten)]
    pub record: Record,
    /// Moduli, when computed.
    pub moduli: Option<ModuliRecord>,
    /// Why the moduli are missing when they were asked for (e.g. no rigidity).
    pub moduli_error: Option<String>,
}

/// Run (or resume) the cycle on `sim`, which must be in equilibrium at the pressure of schedule
/// entry `start_index` (0 for a freshly assembled state). State 0 is measured with the rattler
/// rule of its assembly (`frictional_rule`); later states with the frictional rule when μ > 0,
/// since their contacts formed or rearranged with friction (SPEC §6). `on_state` is called after each
/// recorded state (to checkpoint it); an error from it stops the cycle.
pub fn run_cycle(
    sim: &mut Simulation,
    protocol: Protocol,
    assembly: &AssemblyParams,
    frictional_rule: bool,
    params: &CycleParams,
    start_index: usize,
    progress: &mut dyn FnMut(&Progress),
    on_state: &mut dyn FnMut(&Simulation, &CycleRecord) -> Result<(), ProtocolError>,
) -> Result<Vec<CycleRecord>, ProtocolError> {
    params.validate()?;
    let schedule = params.schedule();
    if start_index >= schedule.len() {
        return Err(ParamError::new(
            "start_index",
            start_index,
            format!("[0, {}]", schedule.len() - 1),
        )
        .into());
    }
    let mut md = *sim.params();
    md.max_inertia = params.max_inertia;
    sim.set_params(md)?;
    let mut out = Vec::new();
    for (index, &(pressure, branch)) in schedule.iter().enumerate().skip(start_index) {
        let start = Instant::now();
        // The starting state is only re-checked (it may already be in equilibrium at this
        // pressure under the cycle's settings); every other state gets its new target first.
        let at_start = index == start_index
            && (sim.target().pressure_scale - pressure).abs() <= 1e-9 * pressure;
        if !at_start {
            sim.set_target(StressTarget::isotropic(pressure))?;
        }
        let stage = format!("{protocol}: state {index} at {pressure:.3e} Pa");
        let steps = equilibrate(sim, &stage, params.max_steps, progress)?.0;
        let wall = start.elapsed().as_secs_f64();
        // The assembled state keeps the rattler rule of its assembly (A: contacts formed without
        // friction); every later state has rearranged under μ = 0.3, so the frictional rule holds.
        let rule = if index == 0 {
            frictional_rule
        } else {
            sim.params().material.friction > 0.0
        };
        let record = make_record(protocol, assembly, sim, rule, steps, steps, wall);
        let want = match params.moduli {
            ModuliWhen::Never => false,
            ModuliWhen::Ascending => branch == Branch::Ascending,
            ModuliWhen::Always => true,
        };
        let (moduli, moduli_error) = if want {
            match moduli(
                sim,
                &record.measurements,
                &options_for(sim, frictional_rule),
            ) {
                Ok(m) => (Some(m), None),
                Err(e) => (None, Some(e.to_string())),
            }
        } else {
            (None, None)
        };
        let rec = CycleRecord {
            index,
            branch,
            record,
            moduli,
            moduli_error,
        };
        on_state(sim, &rec)?;
        out.push(rec);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_schedule_has_17_states_at_ratio_sqrt10() {
        let s = CycleParams::default().schedule();
        assert_eq!(s.len(), 17);
        assert_eq!(s.iter().filter(|x| x.1 == Branch::Ascending).count(), 9);
        assert!((s[8].0 - 1e8).abs() < 1e-3);
        assert!((s[16].0 - 1e4).abs() < 1e-9);
        for w in s[..9].windows(2) {
            assert!((w[1].0 / w[0].0 - 10f64.sqrt()).abs() < 1e-12);
        }
    }

    #[test]
    fn bad_cycle_params_name_the_field() {
        let p = CycleParams {
            p_max: 1.0,
            ..CycleParams::default()
        };
        assert_eq!(p.validate().unwrap_err().field, "p_max");
    }
}
