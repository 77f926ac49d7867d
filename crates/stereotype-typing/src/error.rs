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
    /// An image of a frame could not be read or decoded.
    #[error("{path}: {source}")]
    FrameImage {
        /// The image file.
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: stereotype_core::CoreError,
    },
    /// A frame has another size than the source's first frame.
    #[error("{path}: frame is {got}, expected {expected} (the size of the source's first frame)")]
    FrameSize {
        /// The image file (or video, or device) of the frame.
        path: PathBuf,
        /// The size of the first frame.
        expected: stereotype_core::Size,
        /// The size of this frame.
        got: stereotype_core::Size,
    },
    /// An external program the input needs is not installed.
    #[error("`{tool}` was not found on PATH (needed to read {input}): {hint}")]
    MissingTool {
        /// The program (`ffmpeg`, `ffprobe`).
        tool: String,
        /// The input that needs it.
        input: PathBuf,
        /// How to install it, or what to do instead.
        hint: &'static str,
    },
    /// A video decoder or camera failed while reading.
    #[error("{input}: {message}")]
    Capture {
        /// The video file or device.
        input: PathBuf,
        /// What went wrong (with the decoder's own message where there is one).
        message: String,
    },
    /// An input needs a cargo feature this binary was built without.
    #[error("{input}: this binary was built without the `{feature}` feature; {hint}")]
    FeatureDisabled {
        /// The input given.
        input: String,
        /// The cargo feature of `stereotype-typing` that is needed.
        feature: &'static str,
        /// How to get it.
        hint: &'static str,
    },
    /// The rig does not fit the frames (other image size, unsupported geometry).
    #[error("rig: {reason}")]
    RigMismatch {
        /// What does not fit.
        reason: String,
    },
    /// The keyboard could not be found in the images.
    #[error("keyboard registration failed: {reason}")]
    Registration {
        /// Why.
        reason: String,
    },
    /// A calibration-crate error (rig file, rectification).
    #[error(transparent)]
    Calib(#[from] stereotype_calib::CalibError),
    /// A stereo-matching error.
    #[error(transparent)]
    Stereo(#[from] stereotype_stereo::StereoError),
    /// A layout error.
    #[error(transparent)]
    Layout(#[from] stereotype_layout::LayoutError),
    /// The hand models (learned landmarks) could not be loaded or run; a missing file's
    /// message says how to get it.
    #[error(transparent)]
    Hands(#[from] stereotype_detect::hands::HandsError),
}
