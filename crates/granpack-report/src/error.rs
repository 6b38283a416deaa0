//! The one error type of the report crate.

use std::path::PathBuf;

/// Why an output of the analysis could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A directory or file could not be read (listing a job directory, …).
    #[error("{path}: {source}")]
    Io {
        /// The directory or file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A granpack file (JSON records, an SVG or a table written atomically) could not be read
    /// or written; the error names the file.
    #[error(transparent)]
    File(#[from] granpack_io::IoError),
    /// A job directory's logs could not be read; the error names the file.
    #[error(transparent)]
    Protocol(#[from] granpack_protocol::ProtocolError),
    /// A table could not be serialised to CSV (in memory, before any file is written).
    #[error("writing CSV: {0}")]
    Csv(#[from] csv::Error),
    /// plotters could not draw a chart (in memory, before any file is written).
    #[error("drawing a chart: {0}")]
    Chart(String),
}

/// `?` on plotters' drawing errors inside the chart functions.
impl<E: std::error::Error + Send + Sync> From<plotters::drawing::DrawingAreaErrorKind<E>>
    for ReportError
{
    fn from(e: plotters::drawing::DrawingAreaErrorKind<E>) -> Self {
        ReportError::Chart(e.to_string())
    }
}

/// The result of the report crate's fallible functions.
pub type Result<T, E = ReportError> = std::result::Result<T, E>;
