//! Rust errors as Python exceptions: parameter errors are `ValueError` (the message names the
//! field and its allowed values), file errors `OSError` (with the errno when the system gave
//! one, so a missing file is `FileNotFoundError`), a stop request `KeyboardInterrupt`, and a
//! run that could not finish (no equilibrium, no gas) `RuntimeError`.

use granpack_core::ParamError;
use granpack_io::{ImportError, IoError};
use granpack_md::MdError;
use granpack_protocol::ProtocolError;
use pyo3::PyErr;
use pyo3::exceptions::{PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};

/// `ValueError` for a parameter.
pub fn param(e: &ParamError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// `ValueError` naming `field`.
pub fn value(field: &str, what: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{field}: {what}"))
}

/// `OSError` for a file error.
pub fn io(e: &IoError) -> PyErr {
    match e {
        IoError::Os { path, error } => match error.raw_os_error() {
            Some(errno) => {
                PyOSError::new_err((errno, error.to_string(), path.display().to_string()))
            }
            None => PyOSError::new_err(e.to_string()),
        },
        _ => PyOSError::new_err(e.to_string()),
    }
}

/// `ValueError` for a state the MD driver refuses.
pub fn md(e: &MdError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// An import error: the file (`OSError`) or the state it holds (`ValueError`).
pub fn import(e: &ImportError) -> PyErr {
    match e {
        ImportError::Io(e) => io(e),
        ImportError::Md(e) => md(e),
    }
}

/// A protocol error.
pub fn protocol(e: &ProtocolError) -> PyErr {
    match e {
        ProtocolError::Param(p) => param(p),
        ProtocolError::Md(m) => md(m),
        ProtocolError::Interrupted { .. } => PyKeyboardInterrupt::new_err(e.to_string()),
        ProtocolError::Output(_) => PyOSError::new_err(e.to_string()),
        ProtocolError::OtherRun { .. } => PyValueError::new_err(e.to_string()),
        ProtocolError::InJob { error, .. } => protocol(error),
        _ => PyRuntimeError::new_err(e.to_string()),
    }
}
