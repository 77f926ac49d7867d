use std::path::PathBuf;

/// Everything that can go wrong in `stereotype-layout`.
///
/// File errors name the file (or `<memory>` for text given directly) and the field that was wrong.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LayoutError {
    /// A layout file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// A layout file is not valid JSON.
    #[error("{path}: not valid JSON: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The parser's message (with line and column).
        message: String,
    },
    /// A field of a layout file has the wrong type or value.
    #[error("{path}: field `{field}`: expected {expected}")]
    Field {
        /// The file.
        path: PathBuf,
        /// Where in the file, e.g. `layouts.LAYOUT.layout[3].w` or `row 2, key 5`.
        field: String,
        /// What was expected there.
        expected: String,
    },
    /// A built-in layout name that does not exist.
    #[error("unknown layout `{name}`: expected a file or one of {expected}")]
    UnknownLayout {
        /// The name given.
        name: String,
        /// The built-in names.
        expected: String,
    },
}
