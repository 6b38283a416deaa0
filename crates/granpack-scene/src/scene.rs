//! The [`Scene`]: what a run of granpack simulates and writes, as plain data. `Default` is the
//! paper (Agnolin & Roux 2005 at published size); every field's doc says its default, and the
//! defaults are taken from the library's own parameter structs (`AssemblyParams`,
//! `CycleParams`, `Material`), so that a scene with no field set gives exactly the parameters
//! (and the `job.json` manifests) of `cargo xtask paper-figures --preset paper`.

use granpack_core::{Material, ParamError};
use granpack_md::RateCap;
use granpack_protocol::{AssemblyParams, CycleParams, EnsembleParams, ModuliWhen, Protocol};
use granpack_report::Output;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The format version this code reads and writes (the required `version` key).
pub const VERSION: u32 = 1;

/// Fewest grains of a scene: below 60 the periodic cell cannot hold the grains at the gas's
/// packing fraction with a cell side of more than two diameters (200 or more for meaningful
/// results).
pub const MIN_GRAINS: usize = 60;

/// A named size preset: the (grains, samples) that `grains` and `samples` fall back to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The paper: N = 4000, 5 samples per protocol (default).
    #[default]
    Paper,
    /// N = 400, 3 samples per protocol: 1069 CPU-s measured (about 10 minutes on 2 cores);
    /// the same qualitative results (chosen by measurement, see xtask/paper-figures.md).
    Quick,
}

impl Preset {
    /// Every preset, in the order the docs list them.
    pub const ALL: [Preset; 2] = [Preset::Paper, Preset::Quick];

    /// (grains, samples) of the preset.
    pub fn size(self) -> (usize, usize) {
        match self {
            Preset::Paper => (4000, 5),
            Preset::Quick => (400, 3),
        }
    }

    /// The name as written in a scene file (`paper`, `quick`).
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Quick => "quick",
        }
    }
}

impl std::str::FromStr for Preset {
    type Err = ParamError;
    fn from_str(s: &str) -> Result<Self, ParamError> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| ParamError::new("preset", s, "paper or quick"))
    }
}

/// A run: protocols × samples of N grains, assembled and taken through the pressure cycle, and
/// the files written. Read from TOML with [`Scene::from_path`] / [`Scene::from_str`]
/// (`deny_unknown_fields`; `version = 1` required), turned into the protocol crate's
/// parameters with [`Scene::ensemble_params`], run with [`crate::driver::run`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Format version of the scene file; this code reads 1 (required in a file).
    pub version: u32,
    /// Size preset that `grains` and `samples` fall back to: `paper` (N = 4000, 5 samples) or
    /// `quick` (N = 400, 3 samples) (default: `paper`).
    #[serde(default)]
    pub preset: Preset,
    /// Protocols to run, any of `A`, `B`, `C`, `D`, each at most once; C is made from A's
    /// assembled state, which it makes without recording A when A is not asked for
    /// (default: `["A", "B", "C", "D"]`).
    #[serde(default = "all_protocols")]
    pub protocols: Vec<Protocol>,
    /// Grains N per sample, at least 60 (default: the preset's, 4000 for `paper`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grains: Option<usize>,
    /// Samples per protocol, at least 1 (default: the preset's, 5 for `paper`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub samples: Option<usize>,
    /// Seed of sample 0; sample k uses seed + k (default: 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Worker threads, in [1, 4096]; results do not depend on it (default: the available
    /// cores).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threads: Option<usize>,
    /// The beads (default: the paper's glass, 1 mm).
    #[serde(default)]
    pub material: MaterialScene,
    /// The assembly of the packings (default: the paper's, at 10 kPa).
    #[serde(default)]
    pub assembly: AssemblyScene,
    /// The pressure cycle (default: the paper's, 10 kPa → 100 MPa → 10 kPa, 17 states).
    #[serde(default)]
    pub cycle: CycleScene,
    /// What is written, and where (default: every file, in `granpack-run`).
    #[serde(default)]
    pub outputs: Outputs,
}

/// The beads: monodisperse spheres of one elastic material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MaterialScene {
    /// Young modulus E (Pa), > 0 (default: 70e9, glass).
    pub young_modulus: f64,
    /// Poisson ratio ν, in (−1, 0.5) (default: 0.3).
    pub poisson_ratio: f64,
    /// Density ρ (kg/m³), > 0; only time scales depend on it (default: 2500).
    pub density: f64,
    /// Coulomb friction coefficient μ after the assembly (and during it for C and D), in
    /// [0, 10] (default: 0.3).
    pub friction: f64,
    /// Viscous normal damping as a fraction ζ of the critical damping of a contact, in
    /// [0, 1000] (default: 0.98).
    pub damping_ratio: f64,
    /// Grain diameter a (m), > 0 (default: 1e-3).
    pub diameter: f64,
}

impl Default for MaterialScene {
    fn default() -> Self {
        let a = AssemblyParams::default();
        let m: Material = a.md.material;
        Self {
            young_modulus: m.young_modulus,
            poisson_ratio: m.poisson_ratio,
            density: m.density,
            friction: a.friction,
            damping_ratio: m.damping_ratio,
            diameter: a.diameter,
        }
    }
}

/// The assembly: a gas grown to a packing fraction, compressed to the confining pressure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AssemblyScene {
    /// Confining pressure of the assembled state (Pa), > 0 (default: 1e4).
    pub pressure: f64,
    /// Packing fraction of the initial gas, in [0.001, 0.7] (default: 0.45).
    pub gas_packing_fraction: f64,
    /// Friction coefficient during the assembly of protocol B, in [0, 10] (default: 0.02).
    pub lubricated_friction: f64,
    /// Inertia-number cap while the gas is compressed, in [1e-9, 1] (default: 1e-3).
    pub max_inertia: f64,
    /// Protocol C: dilation factor λ of the A state, in [1, 2] (default: 1.005).
    pub dilation: f64,
    /// Protocol C: mean collisions per grain of the event-driven mixing, in [0, 1e6]
    /// (default: 50).
    pub mixing_collisions: f64,
    /// Protocol C: inertia-number cap of the dissipative recompression of the mixed state, in
    /// [1e-9, 1] (default: 1e-4).
    pub recompression_max_inertia: f64,
    /// Step budget of each equilibration stage, ≥ 1 (default: 20000000).
    pub max_steps: u64,
}

impl Default for AssemblyScene {
    fn default() -> Self {
        let a = AssemblyParams::default();
        Self {
            pressure: a.pressure,
            gas_packing_fraction: a.gas_packing_fraction,
            lubricated_friction: a.lubricated_friction,
            max_inertia: a.assembly_inertia,
            dilation: a.dilation,
            mixing_collisions: a.mixing_collisions,
            recompression_max_inertia: a.recompression_inertia,
            max_steps: a.max_steps,
        }
    }
}

/// The pressure cycle p_min → p_max → p_min, one equilibrium state per pressure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CycleScene {
    /// Lowest pressure (Pa), start and end of the cycle, in [1e-3, 1e12] (default: 1e4).
    pub p_min: f64,
    /// Highest pressure (Pa), in [p_min, 1e12]; 1e5 gives a 5-state cycle for quick looks
    /// (default: 1e8, 17 states).
    pub p_max: f64,
    /// Pressure steps per decade, in [1, 100]; 2 is the paper's ratio √10 (default: 2).
    pub steps_per_decade: u32,
    /// Inertia-number cap on the loading branch, in [1e-9, 1] (default: 1e-4).
    pub max_inertia: f64,
    /// Inertia-number cap on the unloading branch, in [1e-9, 1] (default: 1e-5).
    pub unloading_max_inertia: f64,
    /// Rate control of the stages: `"fixed"` (the branch's cap at all times) or
    /// `{ proportional = { band = B, far_inertia = F } }` (the cap raised in proportion to the
    /// relative stress error beyond B, at most to the inertia number F; B in [1e-6, 10], F in
    /// [1e-9, 10]) (default: `{ proportional = { band = 0.1, far_inertia = 1e-4 } }`).
    pub rate_cap: RateCap,
    /// Step budget per pressure stage, ≥ 1 (default: 20000000).
    pub max_steps: u64,
    /// When the stiffness-matrix moduli are computed: `"never"`, `"ascending"` (the loading
    /// branch, the paper's Figure 2) or `"always"` (default: `"ascending"`).
    pub moduli: ModuliWhen,
}

impl Default for CycleScene {
    fn default() -> Self {
        let c = CycleParams::default();
        Self {
            p_min: c.p_min,
            p_max: c.p_max,
            steps_per_decade: c.steps_per_decade,
            max_inertia: c.max_inertia,
            unloading_max_inertia: c.unloading_max_inertia,
            rate_cap: c.rate_cap,
            max_steps: c.max_steps,
            moduli: c.moduli,
        }
    }
}

/// The files of a run. `run.json` (the run's parameters and pieces), `scene.toml` (the resolved
/// scene) and `jobs/` (checkpoints, to resume) are always written.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Outputs {
    /// Output directory, relative to the working directory; rerunning into it resumes the run
    /// (default: `"granpack-run"`).
    pub directory: PathBuf,
    /// Which files: any of `"table"` (table1.md, table1.csv), `"figures"` (fig1–fig4 SVG),
    /// `"records"` (records.csv, records.json), `"report"` (REPORT.md) (default: all four).
    pub write: Vec<Output>,
}

impl Default for Outputs {
    fn default() -> Self {
        Self {
            directory: PathBuf::from("granpack-run"),
            write: Output::ALL.to_vec(),
        }
    }
}

fn all_protocols() -> Vec<Protocol> {
    vec![Protocol::A, Protocol::B, Protocol::C, Protocol::D]
}

fn default_seed() -> u64 {
    1
}

impl Default for Scene {
    /// The paper.
    fn default() -> Self {
        Self::preset(Preset::Paper)
    }
}

/// Values set on top of a scene (the command line's flags, Python's keyword arguments): each
/// `Some` replaces the scene's value. Precedence: built-in defaults < file < overrides.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Overrides {
    /// `outputs.directory`.
    pub out: Option<PathBuf>,
    /// `threads`.
    pub threads: Option<usize>,
    /// `samples`.
    pub samples: Option<usize>,
    /// `grains`.
    pub grains: Option<usize>,
    /// `seed`.
    pub seed: Option<u64>,
    /// `protocols`.
    pub protocols: Option<Vec<Protocol>>,
    /// `cycle.p_max`.
    pub p_max: Option<f64>,
    /// `cycle.rate_cap`.
    pub rate_cap: Option<RateCap>,
}

impl Scene {
    /// The scene of a preset: the paper's parameters with the preset's N and samples.
    pub fn preset(preset: Preset) -> Self {
        Self {
            version: VERSION,
            preset,
            protocols: all_protocols(),
            grains: None,
            samples: None,
            seed: default_seed(),
            threads: None,
            material: MaterialScene::default(),
            assembly: AssemblyScene::default(),
            cycle: CycleScene::default(),
            outputs: Outputs::default(),
        }
    }

    /// Grains per sample: `grains`, else the preset's.
    pub fn grains(&self) -> usize {
        self.grains.unwrap_or(self.preset.size().0)
    }

    /// Samples per protocol: `samples`, else the preset's.
    pub fn samples(&self) -> usize {
        self.samples.unwrap_or(self.preset.size().1)
    }

    /// The preset as the report states it: `paper`, or `quick (overridden: N = 100,
    /// samples = 3)` when `grains` or `samples` is set.
    pub fn preset_label(&self) -> String {
        match (self.grains, self.samples) {
            (None, None) => self.preset.name().to_string(),
            _ => format!(
                "{} (overridden: N = {}, samples = {})",
                self.preset.name(),
                self.grains(),
                self.samples()
            ),
        }
    }

    /// This scene with the `Some` values of `o` in place of its own, validated.
    pub fn with(mut self, o: &Overrides) -> Result<Self, ParamError> {
        let o = o.clone();
        if let Some(v) = o.out {
            self.outputs.directory = v;
        }
        if let Some(v) = o.threads {
            self.threads = Some(v);
        }
        if let Some(v) = o.samples {
            self.samples = Some(v);
        }
        if let Some(v) = o.grains {
            self.grains = Some(v);
        }
        if let Some(v) = o.seed {
            self.seed = v;
        }
        if let Some(v) = o.protocols {
            self.protocols = v;
        }
        if let Some(v) = o.p_max {
            self.cycle.p_max = v;
        }
        if let Some(v) = o.rate_cap {
            self.cycle.rate_cap = v;
        }
        self.validate()?;
        Ok(self)
    }

    /// The protocol crate's parameters of this scene (not validated: see [`Scene::validate`]).
    pub fn ensemble_params(&self) -> EnsembleParams {
        let (m, a, c) = (&self.material, &self.assembly, &self.cycle);
        let mut assembly = AssemblyParams {
            grains: self.grains(),
            seed: self.seed,
            diameter: m.diameter,
            pressure: a.pressure,
            gas_packing_fraction: a.gas_packing_fraction,
            friction: m.friction,
            lubricated_friction: a.lubricated_friction,
            assembly_inertia: a.max_inertia,
            dilation: a.dilation,
            mixing_collisions: a.mixing_collisions,
            recompression_inertia: a.recompression_max_inertia,
            max_steps: a.max_steps,
            ..AssemblyParams::default()
        };
        // The contacts' friction is set by the protocol stage by stage (from `friction` and
        // `lubricated_friction`); the material keeps the rest.
        let material = &mut assembly.md.material;
        material.young_modulus = m.young_modulus;
        material.poisson_ratio = m.poisson_ratio;
        material.density = m.density;
        material.damping_ratio = m.damping_ratio;
        EnsembleParams {
            protocols: self.protocols.clone(),
            samples: self.samples(),
            seed: self.seed,
            assembly,
            cycle: Some(CycleParams {
                p_min: c.p_min,
                p_max: c.p_max,
                steps_per_decade: c.steps_per_decade,
                max_inertia: c.max_inertia,
                unloading_max_inertia: c.unloading_max_inertia,
                rate_cap: c.rate_cap,
                max_steps: c.max_steps,
                moduli: c.moduli,
            }),
        }
    }

    /// Check every field once; the error names the field by its path in the file
    /// (`cycle.p_max`) with its allowed values. The ranges are the library's own
    /// (`AssemblyParams::validate`, `CycleParams::validate`, `Material::validate`).
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.version != VERSION {
            return Err(ParamError::new(
                "version",
                self.version,
                VERSION.to_string(),
            ));
        }
        let grains = self.grains();
        if !(MIN_GRAINS..=50_000_000).contains(&grains) {
            return Err(ParamError::new(
                "grains",
                grains,
                format!(
                    "[{MIN_GRAINS}, 50000000] (the periodic cell must hold the gas; 200 or more for meaningful results)"
                ),
            ));
        }
        let samples = self.samples();
        if !(1..=100_000).contains(&samples) {
            return Err(ParamError::new("samples", samples, "[1, 100000]"));
        }
        if let Some(t) = self.threads.filter(|t| !(1..=4096).contains(t)) {
            return Err(ParamError::new("threads", t, "[1, 4096]"));
        }
        if self.protocols.is_empty() {
            return Err(ParamError::new(
                "protocols",
                "[]",
                "a list of A, B, C, D (at least one)",
            ));
        }
        for (i, p) in self.protocols.iter().enumerate() {
            if self.protocols[..i].contains(p) {
                return Err(ParamError::new(
                    "protocols",
                    p,
                    "A, B, C, D, each at most once",
                ));
            }
        }
        if self.outputs.directory.as_os_str().is_empty() {
            return Err(ParamError::new(
                "outputs.directory",
                "\"\"",
                "a directory path",
            ));
        }
        let e = self.ensemble_params();
        let rename = |mut err: ParamError, of: fn(&str) -> String| {
            err.field = of(&err.field);
            err
        };
        e.assembly
            .validate()
            .map_err(|err| rename(err, assembly_path))?;
        if let Some(c) = &e.cycle {
            c.validate().map_err(|err| rename(err, cycle_path))?;
        }
        Ok(())
    }
}

/// The path in a scene file of a field of `AssemblyParams` (and its `MdParams`, `Material`).
fn assembly_path(field: &str) -> String {
    match field {
        "grains" => field.to_string(),
        "assembly_inertia" => "assembly.max_inertia".to_string(),
        "recompression_inertia" => "assembly.recompression_max_inertia".to_string(),
        "diameter" | "friction" | "young_modulus" | "poisson_ratio" | "density"
        | "damping_ratio" => format!("material.{field}"),
        _ => format!("assembly.{field}"),
    }
}

/// The path in a scene file of a field of `CycleParams` (`rate_cap.band` is the TOML key
/// `cycle.rate_cap.proportional.band`).
fn cycle_path(field: &str) -> String {
    match field.strip_prefix("rate_cap.") {
        Some(inner) => format!("cycle.rate_cap.proportional.{inner}"),
        None => format!("cycle.{field}"),
    }
}

/// A rate control from the command line: `fixed` or `proportional:BAND:FAR` (the values are
/// checked by [`Scene::validate`]).
pub fn parse_rate_cap(s: &str) -> Result<RateCap, String> {
    let bad = || {
        format!(
            "`{s}`: allowed values are `fixed` and `proportional:BAND:FAR` (two numbers, e.g. proportional:0.1:1e-3)"
        )
    };
    let parts: Vec<&str> = s.split(':').collect();
    match parts.as_slice() {
        ["fixed"] => Ok(RateCap::Fixed),
        ["proportional", band, far] => Ok(RateCap::Proportional {
            band: band.parse().map_err(|_| bad())?,
            far_inertia: far.parse().map_err(|_| bad())?,
        }),
        _ => Err(bad()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_cap_values_parse_and_bad_ones_name_the_allowed_values() {
        assert_eq!(parse_rate_cap("fixed"), Ok(RateCap::Fixed));
        assert_eq!(
            parse_rate_cap("proportional:0.1:1e-3"),
            Ok(RateCap::Proportional {
                band: 0.1,
                far_inertia: 1e-3
            })
        );
        for bad in [
            "",
            "prop",
            "proportional:0.1",
            "proportional:x:1e-3",
            "fixed:1",
        ] {
            let e = parse_rate_cap(bad).unwrap_err();
            assert!(
                e.contains("allowed values are `fixed` and `proportional:BAND:FAR`"),
                "{e}"
            );
        }
    }

    /// The default scene is the paper: exactly the library's default parameters at N = 4000,
    /// 5 samples, all four protocols.
    #[test]
    fn the_default_scene_is_the_libraries_defaults() {
        let e = Scene::default().ensemble_params();
        let want = EnsembleParams {
            protocols: vec![Protocol::A, Protocol::B, Protocol::C, Protocol::D],
            samples: 5,
            seed: 1,
            assembly: AssemblyParams {
                grains: 4000,
                seed: 1,
                ..AssemblyParams::default()
            },
            cycle: Some(CycleParams::default()),
        };
        assert_eq!(e, want);
        Scene::default().validate().unwrap();
    }

    #[test]
    fn overrides_replace_values_and_are_validated() {
        let s = Scene::default()
            .with(&Overrides {
                grains: Some(100),
                p_max: Some(1e5),
                ..Overrides::default()
            })
            .unwrap();
        assert_eq!(s.grains(), 100);
        assert_eq!(s.ensemble_params().cycle.unwrap().p_max, 1e5);
        assert_eq!(s.preset_label(), "paper (overridden: N = 100, samples = 5)");
        let e = Scene::default()
            .with(&Overrides {
                threads: Some(0),
                ..Overrides::default()
            })
            .unwrap_err();
        assert_eq!(e.field, "threads");
        let e = Scene::default()
            .with(&Overrides {
                protocols: Some(vec![Protocol::A, Protocol::A]),
                ..Overrides::default()
            })
            .unwrap_err();
        assert_eq!(e.field, "protocols");
    }
}
