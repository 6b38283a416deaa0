//! The error type of the comparison with LAMMPS.

use std::path::PathBuf;

/// Why the comparison with LAMMPS could not be run, or failed its tolerances.
#[derive(Debug, thiserror::Error)]
pub enum PeersError {
    /// A plan value is out of range.
    #[error("bench-peers: {field} = {value} (allowed: {allowed})")]
    Plan {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// The allowed values.
        allowed: &'static str,
    },
    /// No LAMMPS binary on `PATH`.
    #[error(
        "bench-peers needs LAMMPS: no lmp, lmp_serial or lmp_stable on PATH (Debian: apt-get install lammps)"
    )]
    NoLammps,
    /// A file or directory of the working directory could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A granpack file (checkpoint, export, import) could not be read or written.
    #[error(transparent)]
    File(#[from] granpack_io::IoError),
    /// The exported state could not be imported back.
    #[error(transparent)]
    Import(#[from] granpack_io::ImportError),
    /// The driver refused a state or parameters.
    #[error(transparent)]
    Md(#[from] granpack_md::MdError),
    /// The jammed state could not be built.
    #[error(transparent)]
    Protocol(#[from] granpack_protocol::ProtocolError),
    /// A thread pool could not be built.
    #[error("thread pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
    /// granpack stopped a compared run as unstable.
    #[error("{label}: granpack unstable: {detail}")]
    Unstable {
        /// The state.
        label: String,
        /// The driver's description.
        detail: String,
    },
    /// LAMMPS failed, or its log or dump could not be read.
    #[error("LAMMPS: {0}")]
    Lammps(String),
    /// A compared state is outside the tolerances of `granpack_report::peers`.
    #[error("{0}")]
    Tolerance(String),
}

/// `map_err` for `std::io` errors: name the path.
pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> PeersError + '_ {
    move |source| PeersError::Io {
        path: path.to_path_buf(),
        source,
    }
}
