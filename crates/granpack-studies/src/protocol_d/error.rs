//! The error type of protocol D's sweep.

use std::path::PathBuf;

/// Why the sweep could not be run.
#[derive(Debug, thiserror::Error)]
pub enum ProtocolDError {
    /// A plan value is out of range.
    #[error("protocol-d: {field} = {value} (allowed: {allowed})")]
    Plan {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// The allowed values.
        allowed: &'static str,
    },
    /// `only` names a setting that is not in the grid.
    #[error("--only: unknown setting `{0}` (see --list)")]
    UnknownSetting(String),
    /// The output directory or `runs.csv` could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// `runs.csv` is malformed.
    #[error(transparent)]
    Csv(#[from] granpack_report::protocol_d::RunsCsvError),
    /// `runs.csv` could not be written.
    #[error(transparent)]
    File(#[from] granpack_io::IoError),
    /// The worker pool could not be built.
    #[error("thread pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
}
