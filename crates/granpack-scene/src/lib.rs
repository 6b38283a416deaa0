//! # granpack-scene
//!
//! Scene files and the run driver. A scene is what a run simulates and writes, as plain data
//! ([`Scene`]: material, protocols, N, samples, seed, the assembly and the cycle, outputs,
//! threads, a size preset), read from TOML with errors that name the line, the field and the
//! allowed values. The driver ([`driver::run`]) runs a scene's ensemble in its output directory
//! (resumable, stopped by SIGINT/SIGTERM or a flag) and writes the report; it is the one home
//! of what `granpack run`, `cargo xtask paper-figures` and Python's `granpack.run_scene` do.
//!
//! The three calls another front end needs:
//!
//! - [`Scene::from_path`] (or [`Scene::from_toml`]): read and validate a file. Precedence:
//!   built-in defaults (the paper) < the preset < the file's keys; command-line values come
//!   on top through [`Scene::with`] and [`Overrides`].
//! - [`Scene::ensemble_params`]: the scene as `granpack_protocol::EnsembleParams` (the jobs,
//!   their `job.json` manifests and seeds follow from it).
//! - [`driver::run`]: run or resume it, write `scene.toml`, `run.json` and the report files.
//!
//! ```
//! use granpack_scene::Scene;
//! let s = Scene::from_toml("version = 1\npreset = \"quick\"\n[cycle]\np_max = 1e5\n", "s.toml")?;
//! assert_eq!((s.grains(), s.samples()), (400, 3));
//! assert_eq!(s.ensemble_params().cycle.unwrap().schedule().len(), 5);
//! let e = Scene::from_toml("version = 1\n[cycle]\np_max = -1.0\n", "s.toml").unwrap_err();
//! assert_eq!(e.field(), Some("cycle.p_max"));
//! assert!(e.to_string().starts_with("s.toml:3:9: "), "{e}");
//! # Ok::<(), granpack_scene::SceneError>(())
//! ```
//!
//! The fields, their defaults and an example are in `docs/scene.md`.

pub mod driver;
pub mod fuzz;
mod parse;
pub mod progress;
mod scene;
mod template;

pub use parse::{Location, SceneError};
pub use scene::{
    AssemblyScene, CycleScene, MIN_GRAINS, MaterialScene, Outputs, Overrides, Preset, Scene,
    VERSION, parse_rate_cap,
};
pub use template::float as toml_float;
