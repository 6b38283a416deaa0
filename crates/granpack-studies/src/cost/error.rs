//! The error type of the cost study.

/// Why a cost-table run failed.
#[derive(Debug, thiserror::Error)]
pub enum CostError {
    /// A rate-control variant is neither `fixed` nor `prop:BAND:FAR` with valid numbers.
    #[error(
        "variant `{value}`: expected `fixed` or `prop:BAND:FAR` (BAND in (0, 1], FAR a valid inertia number)"
    )]
    Variant {
        /// The variant as given.
        value: String,
    },
    /// A parameter is out of range (protocol name, assembly or cycle parameters, rate cap).
    #[error(transparent)]
    Param(#[from] granpack_core::ParamError),
    /// A protocol step (assembly, cycle, C's mixing) failed.
    #[error(transparent)]
    Protocol(#[from] granpack_protocol::ProtocolError),
    /// Where a failure happened (`fixed, chain [A, C]: …`).
    #[error("{context}: {source}")]
    Context {
        /// Where.
        context: String,
        /// What went wrong.
        source: Box<CostError>,
    },
    /// The worker pool could not be built.
    #[error("worker pool: {0}")]
    Pool(#[from] rayon::ThreadPoolBuildError),
}

/// The result of the cost study.
pub type Result<T, E = CostError> = std::result::Result<T, E>;
