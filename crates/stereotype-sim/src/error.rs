use std::path::PathBuf;

/// Everything that can go wrong in `stereotype-sim`.
///
/// Scenario errors name the field (`typist.wpm`) and what was expected; file errors name the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The scenario file is not valid TOML for the scenario schema (the message names the field
    /// and shows the line).
    #[error("{path}: {message}")]
    ScenarioParse {
        /// The scenario file (`<built-in NAME>` for a built-in).
        path: String,
        /// The parser's message.
        message: String,
    },
    /// A scenario field is out of range.
    #[error("scenario field `{field}` = {got}: expected {expected}")]
    InvalidField {
        /// The field, as a TOML path (`rig.baseline_mm`).
        field: &'static str,
        /// The value given.
        got: String,
        /// The allowed range or values.
        expected: &'static str,
    },
    /// A scenario name that is neither built in nor a file.
    #[error("unknown scenario `{name}`: expected a .toml file or one of {expected}")]
    UnknownScenario {
        /// The name given.
        name: String,
        /// The built-in names.
        expected: String,
    },
    /// The text to type contains a character the layout cannot type.
    #[error("typist.text: character {ch:?} cannot be typed on layout `{layout}`")]
    Untypable {
        /// The character.
        ch: char,
        /// The layout's name.
        layout: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// A parameter of an API call is out of range.
    #[error("parameter `{name}` = {got}: expected {expected}")]
    InvalidParam {
        /// The parameter.
        name: &'static str,
        /// The value given.
        got: String,
        /// The allowed range.
        expected: &'static str,
    },
    /// An error from the layout crate.
    #[error(transparent)]
    Layout(#[from] stereotype_layout::LayoutError),
    /// An error from the core crate (image I/O).
    #[error(transparent)]
    Core(#[from] stereotype_core::CoreError),
}
