//! The typed causes of [`crate::ProtocolError::Gas`] and [`crate::ProtocolError::Output`]:
//! each carries the error it comes from ([`std::error::Error::source`]), and its message is
//! the one the former `String` variants held.

use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why the gas (or the event-driven mixing of protocol C) could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GasError {
    /// The event-driven growth of the gas failed.
    #[error(transparent)]
    Growth(#[from] granpack_ed::EdError),
    /// The event-driven mixing of protocol C failed.
    #[error("event-driven mixing: {0}")]
    Mixing(#[source] granpack_ed::EdError),
    /// The event-driven growth of the benchmark fixture's gas to a pressure failed.
    #[error("growth to pressure: {0}")]
    GrowthToPressure(#[source] granpack_ed::EdError),
    /// The event-driven gas has no kinetic energy, so it cannot be rescaled to a temperature.
    #[error("the event-driven gas has no kinetic energy to rescale (k T = {kt:e} J)")]
    NoKineticEnergy {
        /// Its granular temperature k T (J).
        kt: f64,
    },
    /// Random sequential addition ran out of tries.
    #[error(
        "random sequential addition placed only {placed} of {grains} grains at packing fraction {packing_fraction}"
    )]
    SequentialAddition {
        /// Grains placed.
        placed: usize,
        /// Grains asked for.
        grains: usize,
        /// Packing fraction asked for.
        packing_fraction: f64,
    },
}

/// Why a result (checkpoint, record, log, manifest) could not be written or read back. The
/// sources are shared (`Arc`) so that the error stays `Clone`.
#[derive(Debug, Clone, thiserror::Error)]
pub enum OutputError {
    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(Arc<granpack_io::IoError>),
    /// A directory could not be created.
    #[error("{}: {source}", dir.display())]
    CreateDir {
        /// The directory.
        dir: PathBuf,
        /// The operating system's error.
        #[source]
        source: Arc<std::io::Error>,
    },
    /// Parameters could not be serialized.
    #[error(transparent)]
    Json(Arc<serde_json::Error>),
    /// A checkpoint's metadata lacks a key.
    #[error("{}: no `{key}` in metadata", path.display())]
    MissingMeta {
        /// The checkpoint.
        path: PathBuf,
        /// The key.
        key: String,
    },
    /// A job directory's `cycle.json` does not match the cycle's schedule.
    #[error("{}: cycle.json does not match the cycle's {states} states", dir.display())]
    CycleMismatch {
        /// The job directory.
        dir: PathBuf,
        /// States of the schedule.
        states: usize,
    },
}

impl OutputError {
    /// `create_dir_all(dir)` failed with `source`.
    pub fn create_dir(dir: &Path, source: std::io::Error) -> Self {
        OutputError::CreateDir {
            dir: dir.to_path_buf(),
            source: Arc::new(source),
        }
    }
}

impl From<granpack_io::IoError> for OutputError {
    fn from(e: granpack_io::IoError) -> Self {
        OutputError::Io(Arc::new(e))
    }
}

impl From<serde_json::Error> for OutputError {
    fn from(e: serde_json::Error) -> Self {
        OutputError::Json(Arc::new(e))
    }
}

/// Two output errors are equal when they are the same kind with the same message (the
/// operating system's and serde's errors have no equality of their own).
impl PartialEq for OutputError {
    fn eq(&self, other: &Self) -> bool {
        std::mem::discriminant(self) == std::mem::discriminant(other)
            && self.to_string() == other.to_string()
    }
}

#[cfg(test)]
mod tests {
    use crate::{GasError, OutputError, ProtocolError, random_sequential_addition};
    use granpack_core::Rng;
    use std::error::Error;

    /// A failed gas says what failed, as the former string variant did, and is matchable.
    #[test]
    fn gas_errors_are_typed_with_the_former_messages() {
        let e = random_sequential_addition(60, 1e-3, 0.6, &mut Rng::new(1)).unwrap_err();
        assert!(
            matches!(
                e,
                ProtocolError::Gas(GasError::SequentialAddition { grains: 60, .. })
            ),
            "{e:?}"
        );
        let msg = e.to_string();
        assert!(
            msg.starts_with("gas: random sequential addition placed only ")
                && msg.ends_with(" of 60 grains at packing fraction 0.6"),
            "{msg}"
        );
        assert!(e.source().is_some());
    }

    /// A damaged log is an output error that carries the reader's error as its source.
    #[test]
    fn output_errors_carry_their_source() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("stages.json"), "[{\"name\": 3}]").unwrap();
        let e = crate::jobs::read_stages(dir.path()).unwrap_err();
        let ProtocolError::Output(OutputError::Io(io)) = &e else {
            panic!("{e:?}");
        };
        assert!(e.to_string().starts_with("output: "), "{e}");
        assert!(e.to_string().contains("stages.json"), "{e}");
        assert_eq!(e.to_string(), format!("output: {io}"));
        assert!(e.source().is_some());
        // Equal errors compare equal, different ones do not.
        assert_eq!(e.clone(), e);
        let other = OutputError::MissingMeta {
            path: "x".into(),
            key: "k".into(),
        };
        assert_ne!(ProtocolError::from(other), e);
    }
}
