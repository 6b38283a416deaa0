//! # granpack-py
//!
//! The Python module `granpack` (built by maturin; the Python side is `python/granpack`). It
//! wraps the library crates and copies only arrays across the boundary: every computation is
//! the Rust one the command line runs. Long calls release the GIL and poll for Ctrl-C
//! ([`run::Watch`]); errors map to Python exceptions in [`errors`].

mod errors;
mod run;
mod scene;
mod state;

use pyo3::prelude::*;

/// The native part of the `granpack` package.
#[pymodule]
fn _granpack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<state::State>()?;
    m.add_function(wrap_pyfunction!(run::assemble, m)?)?;
    m.add_function(wrap_pyfunction!(run::cycle, m)?)?;
    m.add_function(wrap_pyfunction!(run::moduli, m)?)?;
    m.add_function(wrap_pyfunction!(run::hard_spheres, m)?)?;
    m.add_function(wrap_pyfunction!(scene::run_scene, m)?)?;
    m.add_function(wrap_pyfunction!(state::export, m)?)?;
    m.add_function(wrap_pyfunction!(state::export_series, m)?)?;
    m.add_function(wrap_pyfunction!(state::import_file, m)?)?;
    m.add("FORMATS", granpack_io::Format::NAMES)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
