//! The compression cycle (SPEC §5): 10 kPa → 100 MPa → 10 kPa in steps of ratio √10,
//! quasi-static, μ = 0.3, one equilibrium state recorded per pressure.
//!
//! ## Two quasi-static caps: loading and unloading
//!
//! The cell's strain rate is capped per branch through the inertia number
//! I = ε̇ √(m/(a P)) (dimensionless; ε̇ in 1/s, m in kg, a in m, P the stage's target in Pa):
//! [`CycleParams::max_inertia`] = 10⁻⁴ (SPEC's I ≤ 10⁻⁴) on the ascending branch, including
//! the assembled state re-checked at entry 0, and [`CycleParams::unloading_max_inertia`] =
//! 10⁻⁵ on the descending branch (the paper asks for I ≤ 10⁻⁴; 10⁻⁵ satisfies it).
//!
//! Why the unloading branch gets a tighter cap, measured by `cargo xtask speed-accuracy`
//! (`docs/speed-accuracy/SPEED-ACCURACY.md`, protocol A, N = 500, a segment
//! 10 kPa → 1 MPa → 10 kPa, each cap against the reference run at 10⁻⁵): at 10⁻⁴ the errors at
//! the top of the segment are within the accuracy targets (half the seed-to-seed relative
//! r.m.s., scaled to N = 4000), but back at 10 kPa the shear modulus G is off by 6.3·10⁻³,
//! 3.3 times its N = 4000 target (1.9·10⁻³), and z* by 1.0 target. Unloading opens contacts
//! and lets the network rearrange (z* falls), so the unloaded state depends more on the
//! decompression rate than the loaded one does on the compression rate. The sweep went
//! 10⁻², 10⁻³, 10⁻⁴, 10⁻⁵ with 10⁻⁵ as the reference, so the data show that nothing looser
//! than 10⁻⁵ meets the unloading targets, not that 10⁻⁵ is converged. The cost: the whole
//! segment took 122 200 MD steps with 10⁻⁴ on both branches and 248 100 with 10⁻⁵ on both
//! (the per-branch split was not measured).

//!
//! ## Rate control far from the target ([`CycleParams::rate_cap`])
//!
//! With a fixed cap, a stage that must travel a strain Δε takes at least Δε/ε̇_cap: on the
//! unloading branch at 10⁻⁵ the cell spends most of its steps travelling at the cap (measured
//! by `cargo xtask cost-table`, `xtask/paper-figures.md`). [`RateCap::Proportional`] keeps the
//! branch's cap within a band of stress error around the target and raises it in proportion
//! to the error outside, so only the far part of the travel is faster.
//!
//! The default is `Proportional { band: 0.1, far_inertia: 10⁻⁴ }` ([`DEFAULT_RATE_CAP`]):
//! the raised cap never exceeds the paper's quasi-static bound I < 10⁻⁴, so the loading
//! branch (cap 10⁻⁴) is unchanged bit for bit, and the unloading branch travels at up to 10⁻⁴
//! while the stress is more than 10 % from its target and at 10⁻⁵ inside. Measured by a
//! paired comparison (the same 5 samples of A, C and D at N = 400 run with both methods,
//! `docs/rate-control.md`): the cycle takes 2.3–2.6 times fewer MD steps and the ensemble half
//! the CPU; the descending states' z and z* differ from the fixed cap's by what a re-drawn
//! path gives (paired t within Student's 95 % range in 43 of 48 state-quantities), Φ by at
//! most 10⁻⁵ in A and C and 8·10⁻⁴ in D (whose sample-to-sample r.m.s. is 2·10⁻³), except one
//! D sample that compacted by 1 % on unloading with the fixed cap (a collapse over 10⁶ MD
//! steps at 31.6 kPa) and did not with either proportional variant. A far
//! cap of 10⁻³ saves a little more (2.2× in CPU) but exceeds the paper's bound and also moves
//! the loading branch; it stays an option (`paper-figures --rate-cap proportional:0.1:1e-3`).

use crate::RattlerRule;
use crate::elastic::{ModuliRecord, moduli, options_for};
use crate::{
    AssemblyParams, Progress, Protocol, ProtocolError, Record, Stage, StageControl, Uninterrupted,
    make_record, run_stage,
};
use granpack_core::{ParamError, check_range};
use granpack_md::{MdParams, RateCap, Simulation};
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
    /// Inertia-number cap I_max (dimensionless) on the loading (ascending) branch, including
    /// the re-check of the starting state; allowed range [`granpack_md::MAX_INERTIA_RANGE`]
    /// = [10⁻⁹, 1] (default: [`LOADING_MAX_INERTIA`] = 10⁻⁴).
    pub max_inertia: f64,
    /// Inertia-number cap I_max (dimensionless) on the unloading (descending) branch; allowed
    /// range [`granpack_md::MAX_INERTIA_RANGE`] (default: [`UNLOADING_MAX_INERTIA`] = 10⁻⁵): at 10⁻⁴ the shear modulus after unloading misses its
    /// N = 4000 accuracy target by 3.3× (see the module docs). Configs saved before this field
    /// existed load with the default.
    #[serde(default = "default_unloading_max_inertia")]
    pub unloading_max_inertia: f64,
    /// How the cap of both branches follows the stress error of a stage (default:
    /// [`DEFAULT_RATE_CAP`], `Proportional { band: 0.1, far_inertia: 10⁻⁴ }`: the branch's cap
    /// within 10 % of relative stress error, raised in proportion to the error outside, at
    /// most to the paper's 10⁻⁴, so that only the unloading branch changes; see the module
    /// docs and [`RateCap`]). Configs saved before this field
    /// existed ran with a fixed cap and load with [`RateCap::Fixed`], so that an old run
    /// resumes with its own method.
    #[serde(default = "legacy_rate_cap")]
    pub rate_cap: RateCap,
    /// Step budget per pressure stage.
    pub max_steps: u64,
    /// When to compute moduli.
    pub moduli: ModuliWhen,
}

/// Default cap of the loading branch (dimensionless inertia number): the MD driver's default,
/// [`granpack_md::DEFAULT_MAX_INERTIA`] = 10⁻⁴.
pub const LOADING_MAX_INERTIA: f64 = granpack_md::DEFAULT_MAX_INERTIA;
/// Default cap of the unloading branch (dimensionless inertia number; see the module docs).
pub const UNLOADING_MAX_INERTIA: f64 = 1e-5;

fn default_unloading_max_inertia() -> f64 {
    UNLOADING_MAX_INERTIA
}

/// Default rate control of the cycle (see the module docs for the measurement behind it).
pub const DEFAULT_RATE_CAP: RateCap = RateCap::Proportional {
    band: 0.1,
    far_inertia: 1e-4,
};

/// The rate control of configs saved before [`CycleParams::rate_cap`] existed.
fn legacy_rate_cap() -> RateCap {
    RateCap::Fixed
}

impl Default for CycleParams {
    fn default() -> Self {
        Self {
            p_min: 1e4,
            p_max: 1e8,
            steps_per_decade: 2,
            max_inertia: LOADING_MAX_INERTIA,
            unloading_max_inertia: UNLOADING_MAX_INERTIA,
            rate_cap: DEFAULT_RATE_CAP,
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
        granpack_md::check_max_inertia("max_inertia", self.max_inertia)?;
        granpack_md::check_max_inertia("unloading_max_inertia", self.unloading_max_inertia)?;
        self.rate_cap.validate()?;
        if self.max_steps == 0 {
            return Err(ParamError::new("max_steps", 0, ">= 1"));
        }
        Ok(())
    }

    /// The inertia-number cap of the stages on `branch`.
    pub fn max_inertia_for(&self, branch: Branch) -> f64 {
        match branch {
            Branch::Ascending => self.max_inertia,
            Branch::Descending => self.unloading_max_inertia,
        }
    }

    /// The cycle's stages, one per entry of [`CycleParams::schedule`] (stage k is entry k), for
    /// a state of `protocol` that runs with `md`: `"{protocol}: state {k} at {P:.3e} Pa"`
    /// (the resume key of the stage) at the entry's pressure P, with the cap of its branch
    /// ([`CycleParams::max_inertia_for`]), [`CycleParams::rate_cap`] and
    /// [`CycleParams::max_steps`], damped; μ, ζ and the tolerances are `md`'s.
    pub fn stages(&self, protocol: Protocol, md: &MdParams) -> Vec<Stage> {
        self.schedule()
            .into_iter()
            .enumerate()
            .map(|(index, (pressure, branch))| Stage {
                max_inertia: self.max_inertia_for(branch),
                rate_cap: self.rate_cap,
                ..Stage::from_md(
                    format!("{protocol}: state {index} at {pressure:.3e} Pa"),
                    pressure,
                    md,
                    self.max_steps,
                )
            })
            .collect()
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

    /// States of the [`schedule`](Self::schedule) on each branch: [ascending, descending].
    pub fn branch_counts(&self) -> [usize; 2] {
        let s = self.schedule();
        let up = s.iter().filter(|x| x.1 == Branch::Ascending).count();
        [up, s.len() - up]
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
/// entry `start_index` (0 for a freshly assembled state). Each stage runs with the inertia cap
/// of its branch ([`CycleParams::max_inertia_for`]); the other MD parameters are `sim`'s.
/// State 0 is measured with the rattler rule of its assembly (`rattler_rule`); later states
/// with the frictional rule when μ > 0, since their contacts formed or rearranged with friction
/// (SPEC §6). `on_state` is called after each recorded state (to checkpoint it); an error from
/// it stops the cycle.
pub fn run_cycle(
    sim: &mut Simulation,
    protocol: Protocol,
    assembly: &AssemblyParams,
    rattler_rule: RattlerRule,
    params: &CycleParams,
    start_index: usize,
    progress: &mut dyn FnMut(&Progress),
    on_state: &mut dyn FnMut(&Simulation, &CycleRecord) -> Result<(), ProtocolError>,
) -> Result<Vec<CycleRecord>, ProtocolError> {
    run_cycle_with(
        sim,
        protocol,
        assembly,
        rattler_rule,
        params,
        start_index,
        &mut Uninterrupted,
        progress,
        on_state,
    )
}

/// [`run_cycle`] with its MD stages under a [`StageControl`] (resumable, interruptible).
pub fn run_cycle_with(
    sim: &mut Simulation,
    protocol: Protocol,
    assembly: &AssemblyParams,
    rattler_rule: RattlerRule,
    params: &CycleParams,
    start_index: usize,
    control: &mut dyn StageControl,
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
    // One stage per state; the driver replaces the parameters only where the cap changes (at
    // the start and at the turn of the cycle), before it sets the new target, and only
    // re-checks the starting state when it already is at its entry's pressure.
    let stages = params.stages(protocol, sim.params());
    let mut out = Vec::new();
    for (index, (&(_, branch), stage)) in schedule.iter().zip(&stages).enumerate().skip(start_index)
    {
        let start = Instant::now();
        let steps = run_stage(sim, stage, control, progress)?.0;
        let wall = start.elapsed().as_secs_f64();
        // The assembled state keeps the rattler rule of its assembly (A: contacts formed without
        // friction); every later state has rearranged under μ = 0.3, so the frictional rule holds.
        let rule = if index == 0 {
            rattler_rule
        } else {
            RattlerRule::of_friction(sim.params().material.friction)
        };
        let record = make_record(protocol, assembly, sim, rule, steps, steps, wall);
        let want = match params.moduli {
            ModuliWhen::Never => false,
            ModuliWhen::Ascending => branch == Branch::Ascending,
            ModuliWhen::Always => true,
        };
        let (moduli, moduli_error) = if want {
            // The record's rattler rule, so that the moduli are solved on the record's backbone.
            match moduli(sim, &record.measurements, &options_for(sim, rule)) {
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
    use granpack_md::StressTarget;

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
    fn unloading_cap_defaults_to_1e_5_and_old_configs_load() {
        let d = CycleParams::default();
        assert_eq!(d.max_inertia, 1e-4);
        assert_eq!(d.unloading_max_inertia, 1e-5);
        assert_eq!(d.max_inertia_for(Branch::Ascending), 1e-4);
        assert_eq!(d.max_inertia_for(Branch::Descending), 1e-5);
        // A config saved before the field existed (every field it had, explicitly).
        let old = r#"{"p_min":10000.0,"p_max":1e7,"steps_per_decade":2,"max_inertia":3e-4,
                      "max_steps":1000,"moduli":"never"}"#;
        let p: CycleParams = serde_json::from_str(old).unwrap();
        assert_eq!(p.max_inertia, 3e-4);
        assert_eq!(p.unloading_max_inertia, UNLOADING_MAX_INERTIA);
        assert_eq!(p.p_max, 1e7);
        assert_eq!(p.max_steps, 1000);
        // It ran with a fixed cap, and resumes with one (not with today's default).
        assert_eq!(p.rate_cap, RateCap::Fixed);
        p.validate().unwrap();
        // And the new field round-trips.
        let q = CycleParams {
            unloading_max_inertia: 2e-6,
            ..p
        };
        let text = serde_json::to_string(&q).unwrap();
        assert!(text.contains("\"unloading_max_inertia\":2e-6"), "{text}");
        assert_eq!(serde_json::from_str::<CycleParams>(&text).unwrap(), q);
        // A misspelt field is still refused.
        assert!(serde_json::from_str::<CycleParams>(r#"{"unloading_inertia":1e-5}"#).is_err());
    }

    #[test]
    fn bad_unloading_cap_names_the_field_and_the_range() {
        for bad in [0.0, -1e-5, 2.0, f64::NAN, f64::INFINITY] {
            let p = CycleParams {
                unloading_max_inertia: bad,
                ..CycleParams::default()
            };
            let e = p.validate().unwrap_err();
            assert_eq!(e.field, "unloading_max_inertia", "{bad}");
            let msg = e.to_string();
            assert!(
                msg.contains("unloading_max_inertia") && msg.contains("[0.000000001, 1]"),
                "{msg}"
            );
        }
        // run_cycle checks it before touching the state.
        let md = granpack_md::MdParams::default();
        let grains = granpack_core::Grains::at_rest(
            vec![glam::DVec3::splat(2e-3), glam::DVec3::splat(6e-3)],
            vec![5e-4; 2],
            &md.material,
        );
        let mut sim = Simulation::new(
            granpack_core::Cell::cubic(1e-2),
            grains,
            md,
            StressTarget::isotropic(1e4),
        )
        .unwrap();
        let before = sim.state().clone();
        let p = CycleParams {
            unloading_max_inertia: 0.0,
            ..CycleParams::default()
        };
        let r = run_cycle(
            &mut sim,
            Protocol::A,
            &AssemblyParams::default(),
            RattlerRule::Frictionless,
            &p,
            0,
            &mut |_| {},
            &mut |_, _| Ok(()),
        );
        assert!(
            matches!(&r, Err(ProtocolError::Param(e)) if e.field == "unloading_max_inertia"),
            "{r:?}"
        );
        assert_eq!(sim.state(), &before);
        for good in [1e-9, 1e-5, 1.0] {
            CycleParams {
                unloading_max_inertia: good,
                ..CycleParams::default()
            }
            .validate()
            .unwrap();
        }
    }

    /// What a stage ran with, seen from `on_state`.
    struct Seen {
        branch: Branch,
        cap: f64,
        time: f64,
        lengths: glam::DVec3,
        target: f64,
    }

    /// The short cycle with a fixed cap on each branch (the branch caps at work).
    fn short_cycle(unloading: f64) -> (Vec<Seen>, Vec<CycleRecord>, Simulation) {
        short_cycle_with(unloading, RateCap::Fixed)
    }

    fn short_cycle_with(
        unloading: f64,
        rate_cap: RateCap,
    ) -> (Vec<Seen>, Vec<CycleRecord>, Simulation) {
        // Tiny jammed state at 1 MPa; cycle 1 MPa -> 1.26 MPa -> 1 MPa.
        let mut sim = crate::jammed_state(120, 1e6, 5).unwrap().sim;
        let params = CycleParams {
            p_min: 1e6,
            p_max: 1e6 * 10f64.powf(0.1),
            steps_per_decade: 10,
            unloading_max_inertia: unloading,
            rate_cap,
            moduli: ModuliWhen::Never,
            ..CycleParams::default()
        };
        assert_eq!(params.schedule().len(), 3);
        let mut seen = Vec::new();
        let recs = run_cycle(
            &mut sim,
            Protocol::A,
            &AssemblyParams::default(),
            RattlerRule::Frictional,
            &params,
            0,
            &mut |_| {},
            &mut |s, r| {
                seen.push(Seen {
                    branch: r.branch,
                    cap: s.params().max_inertia,
                    time: s.time(),
                    lengths: s.cell().lengths,
                    target: s.target().pressure_scale,
                });
                Ok(())
            },
        )
        .unwrap();
        (seen, recs, sim)
    }

    /// The driver gets the loading cap on the ascending stages and the unloading cap on the
    /// descending one, and the descending stage's cell strain stays within what that cap allows
    /// (and not with the loading cap on both branches).
    #[test]
    fn each_branch_runs_with_its_own_cap() {
        let (seen, recs, sim) = short_cycle(1e-5);
        let branches: Vec<Branch> = seen.iter().map(|s| s.branch).collect();
        assert_eq!(
            branches,
            [Branch::Ascending, Branch::Ascending, Branch::Descending]
        );
        assert_eq!(seen[0].cap, 1e-4);
        assert_eq!(seen[1].cap, 1e-4);
        assert_eq!(seen[2].cap, 1e-5);
        assert!(recs.iter().all(|r| r.record.stop_reason == "equilibrium"));
        // |ε̇_α| ≤ I_max / √(m/(a P)) at every step, so over the stage's duration T the strain
        // |ln(L_end/L_start)| of each axis is at most I_max T / √(m/(a P)) (to O(ε̇ Δt)).
        let (strain, allowed) = descending_strain(&seen, &sim, 1e-5);
        assert!(
            strain > 0.0 && strain <= allowed * (1.0 + 1e-6),
            "strain {strain:e}, allowed by I_max = 1e-5: {allowed:e}"
        );
        // With the loading cap on both branches the same decompression runs faster than the
        // 1e-5 cap would allow: the bound above is the unloading cap at work.
        let (seen4, recs4, sim4) = short_cycle(1e-4);
        assert_eq!(seen4[2].cap, 1e-4);
        let (strain4, allowed4) = descending_strain(&seen4, &sim4, 1e-5);
        assert!(
            strain4 > allowed4,
            "at 1e-4: strain {strain4:e}, 1e-5 would allow {allowed4:e}"
        );
        assert!(recs4[2].record.steps < recs[2].record.steps);
        // The loading branch is the same run either way.
        assert_eq!(recs4[1].record.measurements, recs[1].record.measurements);
        assert_eq!(recs4[1].record.steps, recs[1].record.steps);
    }

    /// The default rate control raises the unloading cap (at most to the paper's 10⁻⁴) while
    /// the stress is far from its target and leaves the loading branch, whose cap is already
    /// 10⁻⁴, exactly as the fixed cap runs it.
    #[test]
    fn default_rate_control_changes_only_the_unloading_branch() {
        assert_eq!(CycleParams::default().rate_cap, DEFAULT_RATE_CAP);
        let (seen_f, recs_f, _) = short_cycle_with(1e-5, RateCap::Fixed);
        let (seen_p, recs_p, sim_p) = short_cycle_with(1e-5, DEFAULT_RATE_CAP);
        for k in 0..2 {
            assert_eq!(seen_p[k].time.to_bits(), seen_f[k].time.to_bits());
            assert_eq!(seen_p[k].lengths, seen_f[k].lengths);
            assert_eq!(recs_p[k].record.measurements, recs_f[k].record.measurements);
        }
        // Unloading 1.26 MPa -> 1 MPa starts 26 % from the target, beyond the 10 % band: the
        // stage moves faster than 10⁻⁵ allows, never faster than 10⁻⁴, in fewer steps.
        assert!(recs_p.iter().all(|r| r.record.stop_reason == "equilibrium"));
        let (strain, allowed5) = descending_strain(&seen_p, &sim_p, 1e-5);
        let (_, allowed4) = descending_strain(&seen_p, &sim_p, 1e-4);
        assert!(
            strain > allowed5 && strain <= allowed4 * (1.0 + 1e-6),
            "strain {strain:e}; 1e-5 allows {allowed5:e}, 1e-4 {allowed4:e}"
        );
        assert!(recs_p[2].record.steps < recs_f[2].record.steps);
    }

    /// Largest |ln(L_end/L_start)| over the axes in the descending stage (entries 1 → 2 of
    /// `seen`), and the most that a cap `cap` allows in that stage's duration T:
    /// |ε̇_α| ≤ cap / √(m/(a P)) at every step, so the strain is at most cap T / √(m/(a P))
    /// (to O(ε̇ Δt)).
    fn descending_strain(seen: &[Seen], sim: &Simulation, cap: f64) -> (f64, f64) {
        let (up, down) = (&seen[1], &seen[2]);
        let t_ref = (sim.grains().mean_mass() / (sim.mean_diameter() * down.target)).sqrt();
        let duration = down.time - up.time;
        assert!(duration > 0.0);
        let strain = (down.lengths / up.lengths)
            .to_array()
            .map(|r| r.ln().abs())
            .into_iter()
            .fold(0.0, f64::max);
        (strain, cap / t_ref * duration)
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
