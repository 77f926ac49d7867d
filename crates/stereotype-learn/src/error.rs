//! The one error type of the crate.

use std::path::PathBuf;

/// Everything that can go wrong in `stereotype-learn`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LearnError {
    /// A parameter is out of its range.
    #[error("{name} = {got}: expected {expected}")]
    InvalidParam {
        /// The parameter.
        name: &'static str,
        /// The value given.
        got: String,
        /// What is allowed.
        expected: &'static str,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file has the wrong content.
    #[error("{path}: {field}: expected {expected}")]
    BadFile {
        /// The file.
        path: PathBuf,
        /// The field or part that is wrong.
        field: String,
        /// What was expected.
        expected: String,
    },
    /// A model was saved by another format version or for another input spec.
    #[error(
        "{path}: model {what} is {got}, this build reads {expected}: retrain the model or use a matching build"
    )]
    ModelMismatch {
        /// The spec file.
        path: PathBuf,
        /// Which part differs (`version`, `input`, …).
        what: &'static str,
        /// What the file says.
        got: String,
        /// What this build expects.
        expected: String,
    },
    /// A dataset cannot train a classifier.
    #[error("dataset {what}: {detail}")]
    UnusableDataset {
        /// The split or part (`train`, `val`).
        what: &'static str,
        /// Why (empty, one class …).
        detail: String,
    },
    /// A patch has the wrong size.
    #[error("patch {index} is {got}: the model takes {expected}")]
    PatchSize {
        /// Index in the batch.
        index: usize,
        /// Its size.
        got: String,
        /// The model's input size.
        expected: String,
    },
    /// The tensor library failed.
    #[error("tensor library: {0}")]
    Tensor(#[from] candle_core::Error),
    /// Image error from the core crate.
    #[error(transparent)]
    Core(#[from] stereotype_core::CoreError),
    /// Calibration / rig file error.
    #[error(transparent)]
    Calib(#[from] stereotype_calib::CalibError),
    /// Stereo matching error.
    #[error(transparent)]
    Stereo(#[from] stereotype_stereo::StereoError),
}

pub(crate) fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> LearnError + '_ {
    move |source| LearnError::Io {
        path: path.to_path_buf(),
        source,
    }
}
