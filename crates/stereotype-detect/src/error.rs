use std::path::PathBuf;

/// Everything that can go wrong in `stereotype-detect`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DetectError {
    /// Reading a file failed at the operating-system level.
    #[error("{path}: cannot read the file")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A file is not well-formed XML (for a truncated file, `element` is where it was cut).
    #[error("{path}: not well-formed XML inside <{element}>: {message}")]
    Xml {
        /// The file (empty when parsed from a string).
        path: PathBuf,
        /// The innermost element open where the error was found, e.g. `opencv_storage/cascade/stages/_`.
        element: String,
        /// The XML parser's message.
        message: String,
    },
    /// A cascade file's contents do not follow OpenCV's cascade format.
    #[error("{path}: malformed cascade: element <{element}>: {expected}")]
    Malformed {
        /// The file (empty when parsed from a string).
        path: PathBuf,
        /// The element that is missing or wrong, e.g. `cascade/stages/_[3]/stageThreshold`.
        element: String,
        /// What was expected there.
        expected: String,
    },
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
    /// An error from `stereotype-core`.
    #[error(transparent)]
    Core(#[from] stereotype_core::CoreError),
}
