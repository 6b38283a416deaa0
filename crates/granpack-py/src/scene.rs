//! `run_scene`: a scene file run by the driver of `granpack run` (`granpack_scene::driver`),
//! with the GIL released and Ctrl-C as the stop flag: the running jobs checkpoint, the call
//! raises `KeyboardInterrupt`, and the same call resumes bit-exactly.

use crate::errors;
use crate::run::{Watch, count, supervised};
use crate::state::to_py;
use granpack_protocol::{JobEvent, JobProgress};
use granpack_scene::driver::{self, DriverError, Outcome, Progress, RunOptions, Stop};
use granpack_scene::{Overrides, Scene, SceneError};
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// A scene error: `OSError` when the file cannot be read, `ValueError` naming the line, the
/// field and the allowed values otherwise.
fn scene_error(e: &SceneError) -> PyErr {
    match e {
        SceneError::Read { path, source } => match source.raw_os_error() {
            Some(errno) => {
                PyOSError::new_err((errno, source.to_string(), path.display().to_string()))
            }
            None => PyOSError::new_err(e.to_string()),
        },
        e => PyValueError::new_err(e.to_string()),
    }
}

fn driver_error(e: &DriverError) -> PyErr {
    match e {
        DriverError::Scene(s) => scene_error(s),
        DriverError::OtherRun(_) => PyValueError::new_err(e.to_string()),
        DriverError::Io(io) => errors::io(io),
        DriverError::Run { error, .. } => errors::protocol(error),
        DriverError::Report(_) => PyOSError::new_err(e.to_string()),
        DriverError::Setup(_) => PyRuntimeError::new_err(e.to_string()),
    }
}

/// Run (or resume) the scene file `path` as `granpack run` does (same records, same files in
/// the output directory); keyword arguments override the file as the command line's flags
/// do. Returns a dict: `out` (the directory) and `files` (the paths written), as
/// `pathlib.Path`, and `records` (one
/// dict per protocol and sample, as `records.json`). `progress` is given the dicts of
/// `assemble` (with `job`, e.g. `"A#0"`) at most every 0.2 s.
#[pyfunction]
#[pyo3(signature = (path, out=None, threads=None, samples=None, grains=None, seed=None, progress=None))]
pub fn run_scene<'py>(
    py: Python<'py>,
    path: PathBuf,
    out: Option<PathBuf>,
    threads: Option<i64>,
    samples: Option<i64>,
    grains: Option<i64>,
    seed: Option<i64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scene = Scene::from_path(&path).map_err(|e| scene_error(&e))?;
    let size = |field: &str, v: Option<i64>, min: i64| -> PyResult<Option<usize>> {
        v.map(|v| count(field, v, min).map(|v| v as usize))
            .transpose()
    };
    let overrides = Overrides {
        out,
        threads: size("threads", threads, 1)?,
        samples: size("samples", samples, 1)?,
        grains: size("grains", grains, 1)?,
        seed: seed.map(|s| count("seed", s, 0)).transpose()?,
        ..Overrides::default()
    };
    let scene = scene.with(&overrides).map_err(|e| errors::param(&e))?;
    let watch = Watch::new(progress);
    let on_event = |jp: &JobProgress| {
        if let JobEvent::Check(p) = &jp.event {
            watch.report_job(jp.job, p);
        }
    };
    let command = format!("granpack.run_scene({:?})", path.display().to_string());
    let resume = format!("{command} with the same arguments");
    let opts = RunOptions {
        name: "granpack",
        command: &command,
        resume: &resume,
        stop: Stop::Flag(watch.stop_flag()),
        progress: Progress::Callback(&on_event),
    };
    let r = supervised(py, &watch, None, || driver::run(&scene, &opts))?;
    if let Some(e) = watch.take_error() {
        return Err(e);
    }
    match r {
        Ok(Outcome::Complete { written, results }) => {
            let d = PyDict::new(py);
            d.set_item("out", scene.outputs.directory.clone())?;
            d.set_item("files", written)?;
            d.set_item("records", to_py(py, &results)?)?;
            Ok(d)
        }
        Ok(Outcome::Interrupted { by }) => Err(PyKeyboardInterrupt::new_err(format!(
            "run_scene stopped by {}; the running jobs are checkpointed in {}",
            by.name(),
            scene.outputs.directory.join("jobs").display()
        ))),
        Err(e) => Err(driver_error(&e)),
    }
}
