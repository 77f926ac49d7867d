//! The error type of `stereotype-calib`.

use std::path::PathBuf;

use thiserror::Error;

/// Errors of camera models, calibration, rectification, remap and calibration files.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CalibError {
    /// A parameter is out of range.
    #[error("{name} = {got}: expected {expected}")]
    InvalidParam {
        /// The parameter (or CLI flag) name.
        name: &'static str,
        /// The value given.
        got: String,
        /// What was expected.
        expected: &'static str,
    },
    /// Too few usable views or points for the requested estimate.
    #[error("{what}: need at least {needed}, got {got}")]
    TooFew {
        /// What is counted.
        what: &'static str,
        /// The minimum.
        needed: usize,
        /// The number available.
        got: usize,
    },
    /// Two inputs that must agree in size or length do not.
    #[error("{what}: {a} vs {b}")]
    Mismatch {
        /// What disagrees.
        what: &'static str,
        /// The first value.
        a: String,
        /// The second value.
        b: String,
    },
    /// The estimation failed on valid input (a degenerate configuration, a singular system).
    #[error("{what} failed: {reason}")]
    Failed {
        /// The stage that failed.
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// A calibration file is malformed: which file, which field, what was expected.
    #[error("{}: field `{field}`: {expected}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// The field (or `<document>` for the whole file).
        field: String,
        /// What was expected (or what went wrong).
        expected: String,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A lower-layer geometry error.
    #[error(transparent)]
    Geom(#[from] stereotype_geom::GeomError),
    /// A lower-layer image error.
    #[error(transparent)]
    Core(#[from] stereotype_core::CoreError),
}
