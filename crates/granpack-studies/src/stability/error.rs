//! The error type of the stability runs.

use granpack_ed::EdError;

/// Why a stability map could not be run. The runs that a guard refuses are results, not
/// errors (they are recorded with their outcome); what is left is a scene that could not be set
/// up at all.
#[derive(Debug, thiserror::Error)]
pub enum StabilityError {
    /// The monitored growth could not make its starting gas at Φ = 0.5.
    #[error("monitored growth: the gas at Φ = 0.5: {0}")]
    Gas(EdError),
    /// The event-driven collider refused the monitored growth's state.
    #[error("monitored growth: {0}")]
    Collider(#[from] EdError),
    /// A plan value is out of range.
    #[error("stability plan: {field} = {value} (allowed: {allowed})")]
    Plan {
        /// The field.
        field: &'static str,
        /// Its value.
        value: String,
        /// The allowed values.
        allowed: &'static str,
    },
}
