//! The error type of the speed-accuracy runs.

use granpack_report::speed_accuracy::SpeedAccuracyError;

/// Why a speed-accuracy run failed.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A field of the [`Plan`](super::Plan) is out of range.
    #[error("speed-accuracy plan: {field} = {value}; allowed: {allowed}")]
    Plan {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// The allowed values.
        allowed: &'static str,
    },
    /// The MD driver refused a state or parameters.
    #[error(transparent)]
    Md(#[from] granpack_md::MdError),
    /// A protocol step (gas, stage, assembly) failed.
    #[error(transparent)]
    Protocol(#[from] granpack_protocol::ProtocolError),
    /// The moduli of a state could not be computed.
    #[error("moduli of the state: {0}")]
    Moduli(#[from] granpack_moduli::ModuliError),
    /// An MD run of the study stopped before it was done.
    #[error("{what}: {reason}")]
    Stopped {
        /// The run (`MD gas compression`, …).
        what: &'static str,
        /// Why it stopped.
        reason: String,
    },
    /// An MD run of the study exceeded its step budget.
    #[error("{what} exceeded {steps} steps")]
    Budget {
        /// The run.
        what: &'static str,
        /// The budget.
        steps: u64,
    },
    /// A run that a later one needs is missing or failed (the message says which).
    #[error("{0}")]
    Missing(String),
    /// A run failed; its failure, as recorded.
    #[error("{0}")]
    Failed(String),
    /// Where a failure happened (`assembly N = 500, seed 1: …`).
    #[error("{context}: {source}")]
    Context {
        /// Where.
        context: String,
        /// What went wrong.
        source: Box<RunError>,
    },
    /// The worker pool could not be built.
    #[error("worker pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
    /// The analysis of the records or the report failed.
    #[error(transparent)]
    Analysis(#[from] SpeedAccuracyError),
    /// A file could not be read or written; the error names it.
    #[error(transparent)]
    File(#[from] granpack_io::IoError),
}

/// The result of the speed-accuracy runs.
pub type Result<T, E = RunError> = std::result::Result<T, E>;

/// `.context(…)` for the study's results: the failure is wrapped with where it happened.
pub(crate) trait Context<T> {
    /// Wrap a failure with the context `f()` names.
    fn context_with(self, f: impl FnOnce() -> String) -> Result<T>;
}

impl<T, E: Into<RunError>> Context<T> for std::result::Result<T, E> {
    fn context_with(self, f: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| RunError::Context {
            context: f(),
            source: Box::new(e.into()),
        })
    }
}

impl<T> Context<T> for Option<T> {
    fn context_with(self, f: impl FnOnce() -> String) -> Result<T> {
        self.ok_or_else(|| RunError::Missing(f()))
    }
}
