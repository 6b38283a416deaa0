//! The error type of the speed-accuracy analysis and report.

use crate::ReportError;

/// Why the speed-accuracy records could not be analysed or the report not written.
#[derive(Debug, thiserror::Error)]
pub enum SpeedAccuracyError {
    /// The default segment has fewer than two successful seeds: no accuracy target.
    #[error("the default segment ran on fewer than 2 seeds: no accuracy target")]
    TooFewSeeds,
    /// The reference run of a sweep (its tightest value) failed or is not in the records.
    #[error("the reference run of {knob} ({value}) failed or is missing")]
    NoReference {
        /// The knob (`I_max`, `c_dt`, …).
        knob: String,
        /// The reference value.
        value: f64,
    },
    /// A segment run of a sweep value is not in the records.
    #[error("segment missing")]
    SegmentMissing,
    /// A chart, `points.csv` or the report could not be written.
    #[error(transparent)]
    Report(#[from] ReportError),
    /// A file could not be written; the error names it.
    #[error(transparent)]
    File(#[from] granpack_io::IoError),
    /// Formatting the report in memory failed.
    #[error("formatting the report: {0}")]
    Format(#[from] std::fmt::Error),
}

/// The result of the speed-accuracy analysis.
pub type Result<T, E = SpeedAccuracyError> = std::result::Result<T, E>;
