//! The error type of reading `runs.csv`.

/// Why `runs.csv` could not be read.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RunsCsvError {
    /// The first line is not [`super::HEADER`].
    #[error("runs.csv: unexpected header `{0}` (want `{h}`)", h = super::HEADER)]
    Header(String),
    /// A line does not have the 12 fields.
    #[error("runs.csv line {line}: {fields} fields, want 12")]
    Fields {
        /// 1-based line number.
        line: usize,
        /// Fields found.
        fields: usize,
    },
    /// The CSV reader refused a record.
    #[error("runs.csv line {line}: {message}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// The reader's message.
        message: String,
    },
    /// A field is not a number.
    #[error("runs.csv line {line} field {field}: `{text}` is not a number")]
    Field {
        /// 1-based line number.
        line: usize,
        /// 1-based field number.
        field: usize,
        /// The text.
        text: String,
    },
}
