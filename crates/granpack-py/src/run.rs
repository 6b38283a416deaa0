//! The long calls: `assemble`, `cycle`, `moduli`, `hard_spheres`. Each runs the library
//! function in a worker thread with the GIL released ([`supervised`]); the calling thread wakes
//! every 20 ms to run Python's signal handlers, so Ctrl-C sets the stop flag that the protocol
//! polls at its equilibrium checks. A stopped run returns `ProtocolError::Interrupted` after
//! checkpointing its stage (when it has a job directory), and the call raises the
//! `KeyboardInterrupt` (or the exception of the progress callback).

use crate::errors;
use crate::state::{State, to_py};
use granpack_core::{Material, ParamError};
use granpack_io::Checkpoint;
use granpack_md::Simulation;
use granpack_protocol::{
    AssemblyParams, CycleParams, CycleRecord, JobDir, ModuliWhen, Progress, Protocol,
    ProtocolError, RattlerRule, StageControl, StageStart,
};
use numpy::PyArray2;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The stop flag, the first Python exception raised while the GIL was released (Ctrl-C, or the
/// progress callback's), and the throttled progress callback.
pub struct Watch {
    stop: AtomicBool,
    error: Mutex<Option<PyErr>>,
    progress: Option<Py<PyAny>>,
    last: Mutex<Option<Instant>>,
}

/// Seconds between two calls of the progress callback within a stage.
const PROGRESS_INTERVAL: f64 = 0.2;

impl Watch {
    pub fn new(progress: Option<Py<PyAny>>) -> Self {
        Self {
            stop: AtomicBool::new(false),
            error: Mutex::new(None),
            progress,
            last: Mutex::new(None),
        }
    }

    fn fail(&self, e: PyErr) {
        let mut slot = self.error.lock().expect("not poisoned");
        if slot.is_none() {
            *slot = Some(e);
        }
        self.stop.store(true, Ordering::SeqCst);
    }

    /// The flag that stops the run (set by Ctrl-C or a failing callback).
    pub fn stop_flag(&self) -> &AtomicBool {
        &self.stop
    }

    /// Hand a progress report to the Python callback (at most every 0.2 s).
    fn report(&self, p: &Progress) {
        self.report_in(None, p)
    }

    /// [`Watch::report`] of one job of an ensemble, with its label (`A#0`) as `job`.
    pub fn report_job(&self, job: &str, p: &Progress) {
        self.report_in(Some(job), p)
    }

    fn report_in(&self, job: Option<&str>, p: &Progress) {
        let Some(cb) = &self.progress else { return };
        {
            let mut last = self.last.lock().expect("not poisoned");
            if last.is_some_and(|t| t.elapsed().as_secs_f64() < PROGRESS_INTERVAL) {
                return;
            }
            *last = Some(Instant::now());
        }
        Python::attach(|py| {
            let d = PyDict::new(py);
            let r = (|| -> PyResult<()> {
                if let Some(job) = job {
                    d.set_item("job", job)?;
                }
                d.set_item("stage", p.stage)?;
                d.set_item("steps", p.steps)?;
                d.set_item("pressure", p.pressure)?;
                d.set_item("target", p.target)?;
                d.set_item("packing_fraction", p.packing_fraction)?;
                d.set_item("wall_seconds", p.wall_seconds)?;
                d.set_item("residuals", to_py(py, &p.residuals)?)?;
                cb.call1(py, (d,))?;
                Ok(())
            })();
            if let Err(e) = r {
                self.fail(e);
            }
        });
    }

    /// The exception to raise, if any.
    pub fn take_error(&self) -> Option<PyErr> {
        self.error.lock().expect("not poisoned").take()
    }
}

/// Run `f` with the GIL released, on a worker thread (in a pool of `threads` threads when
/// given), while this thread polls Python's signal handlers. A panic becomes `RuntimeError`.
pub fn supervised<T: Send>(
    py: Python<'_>,
    watch: &Watch,
    threads: Option<i64>,
    f: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let pool = match threads {
        None => None,
        Some(t) if (1..=4096).contains(&t) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(t as usize)
                .build()
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
        ),
        Some(t) => return Err(errors::param(&ParamError::new("threads", t, "[1, 4096]"))),
    };
    let out = py.detach(|| {
        std::thread::scope(|s| {
            let h = s.spawn(|| match &pool {
                Some(p) => p.install(f),
                None => f(),
            });
            while !h.is_finished() {
                std::thread::sleep(Duration::from_millis(20));
                if !watch.stop.load(Ordering::SeqCst) {
                    Python::attach(|py| {
                        if let Err(e) = py.check_signals() {
                            watch.fail(e);
                        }
                    });
                }
            }
            h.join()
        })
    });
    out.map_err(|_| PyRuntimeError::new_err("granpack panicked (a bug: please report it)"))
}

/// Finish a supervised call: a stored exception wins, then the run's own error.
fn conclude<T>(watch: &Watch, r: Result<T, ProtocolError>) -> PyResult<T> {
    if let Some(e) = watch.take_error() {
        return Err(e);
    }
    r.map_err(|e| errors::protocol(&e))
}

/// The stage control of a run without a job directory: runs every stage, stops on request.
struct StopControl<'a>(&'a AtomicBool);

impl StageControl for StopControl<'_> {
    fn begin(&mut self, _: &str, _: &mut Simulation) -> Result<StageStart, ProtocolError> {
        Ok(StageStart::Fresh)
    }
    fn stop_requested(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
    fn suspend(&mut self, _: &str, _: &Simulation, _: u64, _: f64) -> Result<(), ProtocolError> {
        Ok(())
    }
    fn finish(&mut self, _: &str, _: &Simulation, _: u64, _: f64) -> Result<(), ProtocolError> {
        Ok(())
    }
}

pub fn count(field: &str, v: i64, min: i64) -> PyResult<u64> {
    if v < min {
        return Err(errors::param(&ParamError::new(
            field,
            v,
            format!(">= {min}"),
        )));
    }
    Ok(v as u64)
}

/// Assemble a packing with protocol A, B, C or D, as `granpack assemble` does (same seed, same
/// state, same record). `material` is a dict of material fields over the paper's defaults
/// (`young_modulus`, `poisson_ratio`, `density`, `friction` — the friction after assembly —,
/// `damping_ratio`); `threads` the size of the worker pool (default: all cores); `progress` a
/// callable given a dict (stage, steps, pressure, target, packing_fraction, residuals) at most
/// every 0.2 s.
#[pyfunction]
#[pyo3(signature = (protocol, grains, seed, pressure=1e4, material=None, threads=None, progress=None))]
pub fn assemble(
    py: Python<'_>,
    protocol: &str,
    grains: i64,
    seed: i64,
    pressure: f64,
    material: Option<&Bound<'_, PyAny>>,
    threads: Option<i64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<State> {
    let protocol: Protocol = protocol.parse().map_err(|e| errors::value("protocol", e))?;
    let m = crate::state::material(material)?;
    let mut params = AssemblyParams {
        grains: count("grains", grains, 2)? as usize,
        seed: count("seed", seed, 0)?,
        pressure,
        friction: m.friction,
        ..AssemblyParams::default()
    };
    // As the command line: the friction goes to `friction`, the material keeps its default
    // (the protocol sets the contacts' friction stage by stage).
    params.md.material = Material {
        friction: Material::default().friction,
        ..m
    };
    params.validate().map_err(|e| errors::param(&e))?;
    let watch = Watch::new(progress);
    let r = supervised(py, &watch, threads, || {
        granpack_protocol::assemble_with(
            protocol,
            &params,
            &mut StopControl(&watch.stop),
            &mut |p| watch.report(p),
        )
    })?;
    let out = conclude(&watch, r)?;
    let mut meta = BTreeMap::new();
    meta.insert("protocol".to_string(), protocol.to_string());
    meta.insert("seed".to_string(), params.seed.to_string());
    meta.insert(
        RattlerRule::META_KEY.to_string(),
        out.rattler_rule.meta_value(),
    );
    meta.insert(
        "params".to_string(),
        serde_json::to_string(&params).expect("plain struct"),
    );
    Ok(State {
        sim: out.sim,
        rng: out.rng,
        meta,
        record: Some(out.record),
    })
}

/// What a Python cycle's job directory records (`job.json`): a rerun with other arguments is
/// refused instead of mixing two cycles.
#[derive(serde::Serialize)]
struct CycleManifest<'a> {
    format: u32,
    from: &'a str,
    from_steps: u64,
    protocol: String,
    seed: u64,
    cycle: &'a CycleParams,
}

fn parse_when(s: &str) -> PyResult<ModuliWhen> {
    Ok(match s {
        "never" => ModuliWhen::Never,
        "ascending" => ModuliWhen::Ascending,
        "always" => ModuliWhen::Always,
        other => {
            return Err(errors::param(&ParamError::new(
                "moduli",
                other,
                "never, ascending or always",
            )));
        }
    })
}

/// The compression cycle P → `p_max` → P of an assembled state, as `granpack cycle`. Returns
/// one dict per state: the fields of `cycle.json` (index, branch, the record, moduli) and
/// `state` (a `State`). With `out` (a directory), every state is checkpointed there and the
/// call resumes where an earlier one stopped (Ctrl-C checkpoints the running stage).
#[pyfunction]
#[pyo3(signature = (state, p_max=1e8, out=None, moduli="ascending", max_inertia=None, unloading_max_inertia=None, threads=None, progress=None))]
pub fn cycle<'py>(
    py: Python<'py>,
    state: &State,
    p_max: f64,
    out: Option<PathBuf>,
    moduli: &str,
    max_inertia: Option<f64>,
    unloading_max_inertia: Option<f64>,
    threads: Option<i64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    let mut params = CycleParams {
        p_max,
        moduli: parse_when(moduli)?,
        ..CycleParams::default()
    };
    if let Some(x) = max_inertia {
        params.max_inertia = x;
    }
    if let Some(x) = unloading_max_inertia {
        params.unloading_max_inertia = x;
    }
    params.validate().map_err(|e| errors::param(&e))?;
    let (protocol, seed, rule) = state.protocol_meta().ok_or_else(|| {
        errors::value(
            "state",
            "has no protocol metadata (assemble it, or load a checkpoint of granpack assemble)",
        )
    })?;
    let assembly = AssemblyParams {
        seed,
        ..AssemblyParams::default()
    };
    let watch = Watch::new(progress);
    let sim = &state.sim;
    let mut states: Vec<(Simulation, CycleRecord)> = Vec::new();
    let records = match &out {
        Some(dir) => {
            let resumable = dir.join("job.json").exists();
            if !resumable {
                std::fs::create_dir_all(dir).map_err(|e| {
                    errors::io(&granpack_io::IoError::Os {
                        path: dir.clone(),
                        error: e,
                    })
                })?;
                if std::fs::read_dir(dir)?.next().is_some() {
                    return Err(errors::value(
                        "out",
                        format!("{}: exists, is not empty and holds no cycle", dir.display()),
                    ));
                }
            }
            let manifest = CycleManifest {
                format: 1,
                from: "python",
                from_steps: sim.steps(),
                protocol: protocol.to_string(),
                seed,
                cycle: &params,
            };
            let r = supervised(py, &watch, threads, || {
                let mut job = JobDir::open(dir, &manifest, state.meta.clone(), &watch.stop)?;
                job.set_rng(state.rng.clone());
                job.cycle(
                    sim,
                    protocol,
                    &assembly,
                    rule,
                    &params,
                    &mut |p| watch.report(p),
                    &mut |_, _| {},
                )
            })?;
            let records = conclude(&watch, r)?;
            for r in &records {
                let path = granpack_protocol::jobs::state_path(dir, r.index);
                let c = granpack_io::read_checkpoint(&path).map_err(|e| errors::io(&e))?;
                let s = Simulation::from_state(c.state).map_err(|e| errors::md(&e))?;
                states.push((s, r.clone()));
            }
            records
        }
        None => {
            let r = supervised(py, &watch, threads, || {
                let mut s = sim.clone();
                granpack_protocol::run_cycle_with(
                    &mut s,
                    protocol,
                    &assembly,
                    rule,
                    &params,
                    0,
                    &mut StopControl(&watch.stop),
                    &mut |p| watch.report(p),
                    &mut |s, r| {
                        states.push((s.clone(), r.clone()));
                        Ok(())
                    },
                )
            })?;
            conclude(&watch, r)?
        }
    };
    let list = PyList::empty(py);
    for (r, (s, _)) in records.iter().zip(states) {
        let d = to_py(py, r)?;
        // The rattler rule the state was measured with, as the job directory records it.
        let mut meta = state.meta.clone();
        meta.insert(
            RattlerRule::META_KEY.to_string(),
            RattlerRule::of_min_contacts(r.record.measurements.rattler_min_contacts).meta_value(),
        );
        let st = State::from_checkpoint(
            Checkpoint {
                state: s.state().clone(),
                rng: state.rng.clone(),
                meta,
            },
            Some(r.record.clone()),
        )?;
        d.set_item("state", Py::new(py, st)?)?;
        list.append(d)?;
    }
    Ok(list)
}

/// Elastic moduli of an equilibrium state from its stiffness matrix, as `granpack moduli`:
/// the fields of the moduli record, plus `C` (the 6×6 stiffness in Voigt notation, Pa), `B`
/// and `G` (Pa). `geometric` adds the prestress terms.
#[pyfunction]
#[pyo3(signature = (state, geometric=false, threads=None))]
pub fn moduli<'py>(
    py: Python<'py>,
    state: &State,
    geometric: bool,
    threads: Option<i64>,
) -> PyResult<Bound<'py, PyAny>> {
    let rule = state
        .protocol_meta()
        .map_or(RattlerRule::Frictional, |m| m.2);
    let sim = &state.sim;
    let watch = Watch::new(None);
    let r = supervised(py, &watch, threads, || {
        let m = granpack_protocol::measure(sim, rule);
        let mut opts = granpack_protocol::options_for(sim, rule);
        opts.geometric_terms = geometric;
        granpack_protocol::moduli(sim, &m, &opts)
    })?;
    if let Some(e) = watch.take_error() {
        return Err(e);
    }
    // No rigid backbone, a singular matrix: the state has no moduli (as `granpack moduli`).
    let r = r.map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let d = to_py(py, &r)?;
    let c: Vec<Vec<f64>> = r.stiffness_pa.iter().map(|row| row.to_vec()).collect();
    d.set_item("C", PyArray2::from_vec2(py, &c)?)?;
    d.set_item("B", r.bulk_pa)?;
    d.set_item("G", r.shear_pa)?;
    Ok(d)
}

/// Event-driven hard spheres, as `granpack hard-spheres`: grow N grains (1 mm, glass) to
/// `phi`, run `collisions_per_grain` collisions per grain, and return the run's report with
/// the Carnahan–Starling reduced pressure beside it.
#[pyfunction]
#[pyo3(signature = (grains, phi, collisions_per_grain=50.0, seed=1))]
pub fn hard_spheres<'py>(
    py: Python<'py>,
    grains: i64,
    phi: f64,
    collisions_per_grain: f64,
    seed: i64,
) -> PyResult<Bound<'py, PyAny>> {
    let n = count("grains", grains, 2)? as usize;
    let seed = count("seed", seed, 0)?;
    if !(phi.is_finite() && phi > 0.0 && phi < 0.74) {
        return Err(errors::param(&ParamError::new("phi", phi, "(0, 0.74)")));
    }
    if !(collisions_per_grain.is_finite() && collisions_per_grain >= 0.0) {
        return Err(errors::param(&ParamError::new(
            "collisions_per_grain",
            collisions_per_grain,
            "finite and >= 0",
        )));
    }
    // The periodic cell must exceed two diameters: N (π/6) / Φ > 8.
    let n_min = granpack_protocol::hard_spheres_min_grains(phi);
    if n < n_min {
        return Err(errors::param(&ParamError::new(
            "grains",
            n,
            format!(">= {n_min} at phi = {phi}"),
        )));
    }
    let watch = Watch::new(None);
    let r = supervised(py, &watch, None, || {
        granpack_protocol::hard_spheres(n, phi, collisions_per_grain, seed)
    })?;
    if let Some(e) = watch.take_error() {
        return Err(e);
    }
    let (gas, run) = r.map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    let d = to_py(py, &run.report)?;
    d.set_item("carnahan_starling", granpack_ed::carnahan_starling(phi))?;
    d.set_item("growth", to_py(py, &gas.report)?)?;
    Ok(d)
}
