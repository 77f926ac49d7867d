use std::path::PathBuf;

/// Everything that can go wrong in `stereotype-typing`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TypingError {
    /// A parameter is outside its allowed range.
    #[error("{name} = {got}: expected {expected}")]
    InvalidParam {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        got: String,
        /// Allowed range.
        expected: &'static str,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A file's contents are wrong.
    #[error("{path}: {field}: {expected}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// The field (or line) that is wrong.
        field: String,
        /// What was expected there.
        expected: String,
    },
}
