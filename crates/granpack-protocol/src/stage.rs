//! Stages as data: one MD stage of a protocol or of the cycle is a [`Stage`] value (stress
//! target, μ, ζ, inertia cap, rate control, tolerances, step budget, relaxation), and
//! [`run_stage`] is the one driver that runs it.
//!
//! The protocols are lists of stages built from their parameters
//! ([`assembly_stages`] for A, B, C, D; [`crate::CycleParams::stages`] for the cycle); a caller
//! that needs the state or the cost between two stages (the speed-accuracy xtask) runs the same
//! list one stage at a time.
//!
//! [`run_stage`] changes only what differs between the stage and the simulation, always in the
//! same order and with the same calls the protocols made before they were lists, so that the
//! trajectories are those of the code they replace, bit for bit:
//! 1. the numerics (inertia cap, rate control, tolerances) through one
//!    [`Simulation::set_params`] of the simulation's parameters with those three replaced
//!    (the cycle's change of cap at its start and at its turn, the dynamic check's tolerances);
//! 2. the damping ratio ζ through [`Simulation::set_damping_ratio`];
//! 3. the friction coefficient μ through [`Simulation::set_friction`];
//! 4. the target (isotropic, or the per-axis [`Stage::stress`]) through
//!    [`Simulation::set_target`], unless the simulation's target already is the stage's to
//!    10⁻⁹ of its pressure (the re-check of a state at its own pressure, e.g. the cycle's first
//!    state, or [`Stage::holding`]);
//!
//! then it relaxes to equilibrium under the [`StageControl`] ([`crate::relax_with`]). The
//! setters differ: `set_params` also re-evaluates the time step from the current contacts,
//! `set_friction` and `set_damping_ratio` do not, so the one that the former code called is the
//! one kept for each change.
//!
//! A stage's [`Stage::label`] is the key of the resume machinery ([`StageControl`],
//! `stages.json`): the labels are those of the former code, byte for byte (pinned by a test).

use crate::{
    AssemblyParams, Progress, Protocol, ProtocolError, Relaxation, StageControl, relax_with,
};
use glam::DVec3;
use granpack_core::{ParamError, check_positive, check_range};
use granpack_md::{EquilibriumTolerances, MdParams, RateCap, Simulation, StressTarget};
use serde::{Deserialize, Serialize};

/// One MD stage: what the simulation is set to before it relaxes to equilibrium, and how it
/// relaxes. `Default` is a stage of the paper's cycle at 10 kPa with the MD driver's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Stage {
    /// Name of the stage, unique within a job: the key under which [`StageControl`] skips,
    /// continues or checkpoints it (default: `"stage"`).
    pub label: String,
    /// Isotropic stress target P (Pa), > 0; with `stress`, the target's pressure scale
    /// (default: 10⁴, the paper's 10 kPa).
    pub pressure: f64,
    /// Principal stresses of a per-axis target (Pa, compression positive, each > 0) on the
    /// three stress-controlled axes, with `pressure` as its pressure scale (the reduced
    /// tolerances, the inertia cap and the time step rule); `None`: isotropic at `pressure`
    /// (default: `None`; the dynamic check's stress steps set it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stress: Option<[f64; 3]>,
    /// Friction coefficient μ of the contacts, in [0, 1000] (default: 0.3, the paper's μ).
    pub friction: f64,
    /// Normal damping ratio ζ of the contacts, in [0, 1000] (default: 0.98, the material's).
    pub damping_ratio: f64,
    /// Inertia-number cap I_max (dimensionless), in [`granpack_md::MAX_INERTIA_RANGE`] =
    /// [10⁻⁹, 1] (default: [`granpack_md::DEFAULT_MAX_INERTIA`] = 10⁻⁴, the quasi-static bound).
    pub max_inertia: f64,
    /// How the strain-rate cap follows the stress error (default: [`RateCap::Fixed`], the MD
    /// driver's default; the cycle uses [`crate::DEFAULT_RATE_CAP`]).
    pub rate_cap: RateCap,
    /// Equilibrium tolerances (default: SPEC §4's, [`EquilibriumTolerances::default`]).
    pub tolerances: EquilibriumTolerances,
    /// Step budget of the stage, ≥ 1 (default: 2·10⁷, the protocols' budget).
    pub max_steps: u64,
    /// How the stage relaxes (default: [`Relaxation::Damped`]).
    pub relaxation: Relaxation,
}

impl Default for Stage {
    fn default() -> Self {
        Self::from_md("stage", 1e4, &MdParams::default(), 20_000_000)
    }
}

impl Stage {
    /// A damped stage at `pressure` that keeps everything else of `md` (its μ, ζ, cap, rate
    /// control and tolerances): a new target for a simulation that runs with `md`.
    pub fn from_md(label: impl Into<String>, pressure: f64, md: &MdParams, max_steps: u64) -> Self {
        Self {
            label: label.into(),
            pressure,
            stress: None,
            friction: md.material.friction,
            damping_ratio: md.material.damping_ratio,
            max_inertia: md.max_inertia,
            rate_cap: md.rate_cap,
            tolerances: md.tolerances,
            max_steps,
            relaxation: Relaxation::Damped,
        }
    }

    /// A damped stage that keeps `sim`'s parameters and its target (isotropic, or per-axis on
    /// three stress-controlled axes): run as it is, it only re-checks the state. Refused for a
    /// target with a strain-controlled axis, which a stage cannot carry.
    pub fn holding(
        label: impl Into<String>,
        sim: &Simulation,
        max_steps: u64,
    ) -> Result<Self, ParamError> {
        let t = sim.target();
        if t.controlled != [true; 3] || t.strain_rate != DVec3::ZERO {
            return Err(ParamError::new(
                "target",
                format!("controlled axes {:?}", t.controlled),
                "stress control on all three axes",
            ));
        }
        let stress = (*t != StressTarget::isotropic(t.pressure_scale)).then(|| t.stress.to_array());
        Ok(Self {
            stress,
            ..Self::from_md(label, t.pressure_scale, sim.params(), max_steps)
        })
    }

    /// Validate every field; the error names the field and its allowed range.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.label.is_empty() {
            return Err(ParamError::new("label", "\"\"", "a non-empty name"));
        }
        check_positive("pressure", self.pressure)?;
        if let Some(stress) = self.stress {
            for (name, value) in ["stress[0]", "stress[1]", "stress[2]"]
                .into_iter()
                .zip(stress)
            {
                check_positive(name, value)?;
            }
        }
        check_range("friction", self.friction, 0.0, 1e3)?;
        check_range("damping_ratio", self.damping_ratio, 0.0, 1e3)?;
        granpack_md::check_max_inertia("max_inertia", self.max_inertia)?;
        self.rate_cap.validate()?;
        self.tolerances.validate()?;
        if self.max_steps == 0 {
            return Err(ParamError::new("max_steps", 0, ">= 1"));
        }
        if let Relaxation::Fire(fire) = &self.relaxation {
            fire.validate()?;
        }
        Ok(())
    }

    /// `base` with this stage's μ, ζ, cap, rate control and tolerances: the parameters of a
    /// simulation that starts with this stage.
    pub fn md(&self, base: &MdParams) -> MdParams {
        let mut md = *base;
        md.material.friction = self.friction;
        md.material.damping_ratio = self.damping_ratio;
        md.max_inertia = self.max_inertia;
        md.rate_cap = self.rate_cap;
        md.tolerances = self.tolerances;
        md
    }

    /// The stage's stress target.
    pub fn target(&self) -> StressTarget {
        match self.stress {
            None => StressTarget::isotropic(self.pressure),
            Some(stress) => StressTarget {
                pressure_scale: self.pressure,
                ..StressTarget::per_axis(DVec3::from_array(stress))
            },
        }
    }

    /// Whether `target` already is this stage's, to 10⁻⁹ of the pressure: isotropic at its
    /// pressure, or the per-axis stresses at that pressure scale.
    fn holds(&self, target: &StressTarget) -> bool {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * self.pressure;
        if !close(target.pressure_scale, self.pressure) {
            return false;
        }
        match self.stress {
            None => *target == StressTarget::isotropic(target.pressure_scale),
            Some(stress) => {
                let want = self.target();
                (0..3).all(|a| close(target.stress[a], stress[a]))
                    && target.controlled == want.controlled
                    && target.strain_rate == want.strain_rate
            }
        }
    }
}

/// Set `sim` to `stage` (only what differs, in the order of the module docs) and relax it to
/// equilibrium under `control`. Returns the stage's steps and wall seconds, as
/// [`crate::relax_with`] does.
pub fn run_stage(
    sim: &mut Simulation,
    stage: &Stage,
    control: &mut dyn StageControl,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(u64, f64), ProtocolError> {
    stage.validate()?;
    let p = *sim.params();
    if p.max_inertia != stage.max_inertia
        || p.rate_cap != stage.rate_cap
        || p.tolerances != stage.tolerances
    {
        let mut md = p;
        md.max_inertia = stage.max_inertia;
        md.rate_cap = stage.rate_cap;
        md.tolerances = stage.tolerances;
        sim.set_params(md)?;
    }
    if sim.params().material.damping_ratio != stage.damping_ratio {
        sim.set_damping_ratio(stage.damping_ratio)?;
    }
    if sim.params().material.friction != stage.friction {
        sim.set_friction(stage.friction)?;
    }
    if !stage.holds(sim.target()) {
        sim.set_target(stage.target())?;
    }
    relax_with(
        sim,
        &stage.label,
        stage.max_steps,
        &stage.relaxation,
        control,
        progress,
    )
}

/// Friction coefficient of the compression of the gas: μ0 = 0 for A, the lubricated μ for B,
/// the final μ for D (and for C's recompression).
pub fn initial_friction(protocol: Protocol, params: &AssemblyParams) -> f64 {
    match protocol {
        Protocol::A => 0.0,
        Protocol::B => params.lubricated_friction,
        Protocol::C | Protocol::D => params.friction,
    }
}

/// The MD stages of an assembly, in order. For A, B and D they run on the soft-sphere
/// simulation of the gas, which starts with the first stage's parameters ([`Stage::md`]):
/// 1. `"{P}: compress gas, mu={μ0}"`: compression of the gas at `assembly_inertia` with μ0
///    ([`initial_friction`]) and ζ = `assembly_damping_ratio` (0 under FIRE unless set, else
///    the material's), relaxed with `frictionless_relaxation` when μ0 = 0;
/// 2. `"{P}: set damping ratio {ζ}"`, after a FIRE compression at another ζ: the material's ζ
///    comes back before anything else changes;
/// 3. `"{P}: set mu={μ}"` when μ0 ≠ μ (A, B);
/// 4. `"{P}: set damping ratio {ζ}"` when the compression ran at another ζ (and 2 did not run).
///
/// For C: A's stages, then `"C: dissipative compression, mu=0.3"` ([`vibration_stage`]), which
/// runs on a new simulation of the dilated and event-driven-mixed A state.
pub fn assembly_stages(protocol: Protocol, params: &AssemblyParams) -> Vec<Stage> {
    if protocol == Protocol::C {
        let mut stages = assembly_stages(Protocol::A, params);
        stages.push(vibration_stage(params));
        return stages;
    }
    let mu0 = initial_friction(protocol, params);
    let zeta = params.md.material.damping_ratio;
    // Only a frictionless stage is conservative, where FIRE's fixed point is the damped run's
    // equilibrium; FIRE runs it without contact damping (unless `assembly_damping_ratio` says
    // otherwise): its power test then sees the conservative forces, not the viscous ones,
    // which at ζ = 0.98 dominate F·v near equilibrium and stop FIRE at every step
    // (docs/relaxation.md).
    let relaxation = if mu0 == 0.0 {
        params.frictionless_relaxation
    } else {
        Relaxation::Damped
    };
    let fire = matches!(relaxation, Relaxation::Fire(_));
    let assembly_zeta = params
        .assembly_damping_ratio
        .unwrap_or(if fire { 0.0 } else { zeta });
    let compress = Stage {
        label: format!("{protocol}: compress gas, mu={mu0}"),
        pressure: params.pressure,
        stress: None,
        friction: mu0,
        damping_ratio: assembly_zeta,
        max_inertia: params.assembly_inertia,
        rate_cap: params.md.rate_cap,
        tolerances: params.md.tolerances,
        max_steps: params.max_steps,
        relaxation,
    };
    let mut stages = vec![compress.clone()];
    let mut then = |label: String, friction: f64, damping_ratio: f64| {
        let stage = Stage {
            label,
            friction,
            damping_ratio,
            relaxation: Relaxation::Damped,
            ..compress.clone()
        };
        stages.push(stage);
    };
    let mut stage_zeta = assembly_zeta;
    if fire && stage_zeta != zeta {
        then(format!("{protocol}: set damping ratio {zeta}"), mu0, zeta);
        stage_zeta = zeta;
    }
    if mu0 != params.friction {
        let mu = params.friction;
        then(format!("{protocol}: set mu={mu}"), mu, stage_zeta);
    }
    if stage_zeta != zeta {
        // Later stages (and the state's parameters) carry the material's damping.
        then(
            format!("{protocol}: set damping ratio {zeta}"),
            params.friction,
            zeta,
        );
    }
    stages
}

/// Protocol C's recompression of the dilated and mixed A state, with μ =
/// [`AssemblyParams::friction`] and the material's ζ at the recompression cap
/// [`AssemblyParams::recompression_inertia`]. Its label says `mu=0.3` whatever μ is: it is the
/// resume key of existing runs (whose manifests tell the cap).
pub fn vibration_stage(params: &AssemblyParams) -> Stage {
    Stage {
        label: "C: dissipative compression, mu=0.3".into(),
        pressure: params.pressure,
        stress: None,
        friction: params.friction,
        damping_ratio: params.md.material.damping_ratio,
        max_inertia: params.recompression_inertia,
        rate_cap: params.md.rate_cap,
        tolerances: params.md.tolerances,
        max_steps: params.max_steps,
        relaxation: Relaxation::Damped,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CycleParams, Uninterrupted};

    fn labels(stages: &[Stage]) -> Vec<&str> {
        stages.iter().map(|s| s.label.as_str()).collect()
    }

    /// The labels are the resume keys of existing job directories (`stages.json`,
    /// `current.ckpt`): the strings below are those of the paper run's logs and of the code
    /// the stage lists replace.
    #[test]
    fn stage_labels_are_the_resume_keys() {
        let p = AssemblyParams::default();
        let a = assembly_stages(Protocol::A, &p);
        assert_eq!(labels(&a), ["A: compress gas, mu=0", "A: set mu=0.3"]);
        let b = assembly_stages(Protocol::B, &p);
        assert_eq!(labels(&b), ["B: compress gas, mu=0.02", "B: set mu=0.3"]);
        let c = assembly_stages(Protocol::C, &p);
        assert_eq!(
            labels(&c),
            [
                "A: compress gas, mu=0",
                "A: set mu=0.3",
                "C: dissipative compression, mu=0.3"
            ]
        );
        let d = assembly_stages(Protocol::D, &p);
        assert_eq!(labels(&d), ["D: compress gas, mu=0.3"]);
        // FIRE on A's frictionless compression: ζ = 0 there, the material's ζ back first.
        let fire = AssemblyParams {
            frictionless_relaxation: "fire".parse().unwrap(),
            ..p.clone()
        };
        let af = assembly_stages(Protocol::A, &fire);
        assert_eq!(
            labels(&af),
            [
                "A: compress gas, mu=0",
                "A: set damping ratio 0.98",
                "A: set mu=0.3"
            ]
        );
        assert_eq!(af[0].damping_ratio, 0.0);
        assert!(matches!(af[0].relaxation, Relaxation::Fire(_)));
        assert_eq!((af[1].friction, af[1].damping_ratio), (0.0, 0.98));
        // FIRE acts only where μ0 = 0: D is damped throughout.
        let df = assembly_stages(Protocol::D, &fire);
        assert_eq!(labels(&df), ["D: compress gas, mu=0.3"]);
        assert_eq!(df[0].relaxation, Relaxation::Damped);
        // Another ζ during the compression: restored after μ.
        let low = AssemblyParams {
            assembly_damping_ratio: Some(0.3),
            ..p.clone()
        };
        let bl = assembly_stages(Protocol::B, &low);
        assert_eq!(
            labels(&bl),
            [
                "B: compress gas, mu=0.02",
                "B: set mu=0.3",
                "B: set damping ratio 0.98"
            ]
        );
        assert_eq!(
            bl.iter()
                .map(|s| (s.friction, s.damping_ratio))
                .collect::<Vec<_>>(),
            [(0.02, 0.3), (0.3, 0.3), (0.3, 0.98)]
        );
        // C's label keeps saying mu=0.3 whatever μ is (the key of existing runs).
        let mu = AssemblyParams {
            friction: 0.5,
            ..p.clone()
        };
        assert_eq!(
            vibration_stage(&mu).label,
            "C: dissipative compression, mu=0.3"
        );
        assert_eq!(vibration_stage(&mu).friction, 0.5);
        // The cycle: one stage per state of the schedule.
        let cycle = CycleParams::default().stages(Protocol::C, &p.md);
        let want: Vec<String> = [
            "1.000e4", "3.162e4", "1.000e5", "3.162e5", "1.000e6", "3.162e6", "1.000e7", "3.162e7",
            "1.000e8", "3.162e7", "1.000e7", "3.162e6", "1.000e6", "3.162e5", "1.000e5", "3.162e4",
            "1.000e4",
        ]
        .iter()
        .enumerate()
        .map(|(k, p)| format!("C: state {k} at {p} Pa"))
        .collect();
        assert_eq!(labels(&cycle), want);
    }

    /// The stages carry the parameters they name: the assembly cap and μ0 while the gas is
    /// compressed, each branch's cap on the cycle, the budgets of the parameters.
    #[test]
    fn stages_carry_their_parameters() {
        let p = AssemblyParams {
            pressure: 2e4,
            max_steps: 1234,
            ..AssemblyParams::default()
        };
        let a = assembly_stages(Protocol::A, &p);
        assert_eq!(a[0].pressure, 2e4);
        assert_eq!((a[0].friction, a[0].damping_ratio), (0.0, 0.98));
        assert_eq!(a[0].max_inertia, crate::ASSEMBLY_MAX_INERTIA);
        assert_eq!(a[1].friction, 0.3);
        assert!(
            a.iter()
                .all(|s| s.max_steps == 1234 && s.validate().is_ok())
        );
        let md = a[0].md(&p.md);
        assert_eq!(md.material.friction, 0.0);
        assert_eq!(md.max_inertia, 1e-3);
        // C's recompression runs at its own cap (default 10⁻⁴), its A state's compression at
        // the assembly cap; changing one leaves the other alone.
        let c = assembly_stages(Protocol::C, &p);
        let recompression = c.last().unwrap();
        assert_eq!(recompression.max_inertia, 1e-4);
        assert_eq!(recompression.md(&p.md).max_inertia, 1e-4);
        assert_eq!(c[0].max_inertia, 1e-3);
        let q = AssemblyParams {
            recompression_inertia: 3e-5,
            assembly_inertia: 2e-3,
            ..p.clone()
        };
        let c = assembly_stages(Protocol::C, &q);
        assert_eq!(c.last().unwrap().max_inertia, 3e-5);
        assert_eq!(c[0].max_inertia, 2e-3);
        for protocol in [Protocol::A, Protocol::B, Protocol::D] {
            assert!(
                assembly_stages(protocol, &q)
                    .iter()
                    .all(|s| s.max_inertia == 2e-3),
                "{protocol}"
            );
        }
        let cp = CycleParams::default();
        let cycle = cp.stages(Protocol::A, &p.md);
        for (stage, (pressure, branch)) in cycle.iter().zip(cp.schedule()) {
            assert_eq!(stage.pressure, pressure);
            assert_eq!(stage.max_inertia, cp.max_inertia_for(branch));
            assert_eq!(stage.rate_cap, cp.rate_cap);
            assert_eq!(stage.friction, p.md.material.friction);
            assert_eq!(stage.max_steps, cp.max_steps);
        }
        assert_eq!(cycle[16].max_inertia, 1e-5);
        assert_eq!(
            Stage::default().max_inertia,
            granpack_md::DEFAULT_MAX_INERTIA
        );
        Stage::default().validate().unwrap();
    }

    #[test]
    fn bad_stages_name_the_field_and_the_range() {
        let bad = |s: Stage| s.validate().unwrap_err();
        let d = Stage::default();
        assert_eq!(
            bad(Stage {
                label: String::new(),
                ..d.clone()
            })
            .field,
            "label"
        );
        for (stage, field) in [
            (
                Stage {
                    pressure: 0.0,
                    ..d.clone()
                },
                "pressure",
            ),
            (
                Stage {
                    friction: -0.1,
                    ..d.clone()
                },
                "friction",
            ),
            (
                Stage {
                    damping_ratio: f64::NAN,
                    ..d.clone()
                },
                "damping_ratio",
            ),
            (
                Stage {
                    max_inertia: 2.0,
                    ..d.clone()
                },
                "max_inertia",
            ),
            (
                Stage {
                    max_steps: 0,
                    ..d.clone()
                },
                "max_steps",
            ),
            (
                Stage {
                    stress: Some([1e4, -1.0, 1e4]),
                    ..d.clone()
                },
                "stress[1]",
            ),
        ] {
            let e = bad(stage);
            assert_eq!(e.field, field);
            assert!(e.to_string().contains(field), "{e}");
        }
        // The driver refuses a bad stage before it touches the state.
        let mut sim = crate::jammed_state(60, 1e6, 2).unwrap().sim;
        let before = sim.state().clone();
        let r = run_stage(
            &mut sim,
            &Stage {
                max_inertia: 0.0,
                ..d
            },
            &mut Uninterrupted,
            &mut |_| {},
        );
        assert!(matches!(r, Err(ProtocolError::Param(e)) if e.field == "max_inertia"));
        assert_eq!(sim.state(), &before);
    }

    /// The driver makes the calls the stage needs and no other: a stage with a new cap and a
    /// new target ends bit for bit where `set_params` then `set_target` then the damped
    /// relaxation end, and a stage at the state's own target and parameters only re-checks it
    /// (no step if it is in equilibrium, and not even the time step re-evaluated).
    #[test]
    fn run_stage_makes_the_calls_of_the_stage() {
        let start = crate::jammed_state(80, 1e6, 3).unwrap().sim;
        let md = *start.params();
        let stage = Stage {
            max_inertia: 3e-5,
            ..Stage::from_md("up", 1.5e6, &md, 1_000_000)
        };
        let mut by_stage = start.clone();
        let (steps, _) = run_stage(&mut by_stage, &stage, &mut Uninterrupted, &mut |_| {}).unwrap();
        let mut by_hand = start.clone();
        by_hand
            .set_params(granpack_md::MdParams {
                max_inertia: 3e-5,
                ..md
            })
            .unwrap();
        by_hand.set_target(StressTarget::isotropic(1.5e6)).unwrap();
        let (hand_steps, _) =
            crate::equilibrate(&mut by_hand, "up", 1_000_000, &mut |_| {}).unwrap();
        assert!(steps > 0);
        assert_eq!(steps, hand_steps);
        assert_eq!(by_stage.state(), by_hand.state());
        // Same target, same parameters: a re-check that leaves the state as it is.
        let again = Stage::from_md("again", 1.5e6, by_stage.params(), 1_000_000);
        let before = by_stage.state().clone();
        let (steps, _) = run_stage(&mut by_stage, &again, &mut Uninterrupted, &mut |_| {}).unwrap();
        assert_eq!(steps, 0);
        assert_eq!(by_stage.state(), &before);
    }

    /// A per-axis stage is the dynamic check's stress step: it ends bit for bit where
    /// `set_params` (new tolerances), `set_target` (the per-axis stresses at the starting
    /// pressure scale) and the damped relaxation end; [`Stage::holding`] of the result keeps
    /// that target (a re-check without a step) and refuses a strain-controlled axis.
    #[test]
    fn a_per_axis_stage_is_the_stress_step_by_hand() {
        let start = crate::jammed_state(80, 1e6, 3).unwrap().sim;
        let md = *start.params();
        let tol = EquilibriumTolerances {
            force: 5e-4,
            ..md.tolerances
        };
        let stress = [1.01e6, 0.995e6, 0.995e6];
        let stage = Stage {
            stress: Some(stress),
            tolerances: tol,
            ..Stage::holding("step", &start, 1_000_000).unwrap()
        };
        assert_eq!(stage.pressure, 1e6);
        let mut by_stage = start.clone();
        let (steps, _) = run_stage(&mut by_stage, &stage, &mut Uninterrupted, &mut |_| {}).unwrap();
        let mut by_hand = start.clone();
        by_hand
            .set_params(granpack_md::MdParams {
                tolerances: tol,
                ..md
            })
            .unwrap();
        let mut target = StressTarget::per_axis(DVec3::from_array(stress));
        target.pressure_scale = 1e6;
        by_hand.set_target(target).unwrap();
        let (hand_steps, _) =
            crate::equilibrate(&mut by_hand, "step", 1_000_000, &mut |_| {}).unwrap();
        assert!(steps > 0);
        assert_eq!(steps, hand_steps);
        assert_eq!(by_stage.state(), by_hand.state());
        let again = Stage::holding("again", &by_stage, 1_000_000).unwrap();
        assert_eq!(again.stress, Some(stress));
        let before = by_stage.state().clone();
        let (steps, _) = run_stage(&mut by_stage, &again, &mut Uninterrupted, &mut |_| {}).unwrap();
        assert_eq!(steps, 0);
        assert_eq!(by_stage.state(), &before);
        let mut strained = start;
        strained.set_target(StressTarget::fixed_cell(1e6)).unwrap();
        let e = Stage::holding("fixed", &strained, 10).unwrap_err();
        assert_eq!(e.field, "target");
    }
}
