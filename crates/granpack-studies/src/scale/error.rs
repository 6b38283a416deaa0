//! The error type of the scaling runs.

use std::path::PathBuf;

/// Why the scaling runs could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ScaleError {
    /// A plan value is out of range.
    #[error("scale: {field} = {value} (allowed: {allowed})")]
    Plan {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// The allowed values.
        allowed: &'static str,
    },
    /// A size is neither a base nor a base times k³.
    #[error("--grains {n}: neither a base ({bases:?}) nor a base times k³")]
    Size {
        /// The size.
        n: usize,
        /// The bases.
        bases: Vec<usize>,
    },
    /// The driver stopped a timed run as unstable.
    #[error("unstable at N = {n}: {detail}")]
    Unstable {
        /// The size.
        n: usize,
        /// The driver's description.
        detail: String,
    },
    /// A file of the working directory could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A checkpoint or export could not be written or read.
    #[error(transparent)]
    File(#[from] granpack_io::IoError),
    /// The driver refused a state or parameters.
    #[error(transparent)]
    Md(#[from] granpack_md::MdError),
    /// The jammed state could not be built or loaded.
    #[error(transparent)]
    Peers(#[from] crate::peers::PeersError),
    /// A thread pool could not be built.
    #[error("thread pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
}

/// `map_err` for `std::io` errors: name the path.
pub(crate) fn io(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> ScaleError + '_ {
    move |source| ScaleError::Io {
        path: path.to_path_buf(),
        source,
    }
}
