//! The one error type of this crate.

use stereotype_core::Size;

/// Everything that can go wrong in `stereotype-stereo` on user input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StereoError {
    /// Left and right images (or an output buffer) differ in size.
    #[error("{what}: left is {left}, right is {right}: a rectified pair must have one size")]
    SizeMismatch {
        /// Which pair of buffers differs.
        what: &'static str,
        /// Size of the left image (reference).
        left: Size,
        /// Size of the other buffer.
        right: Size,
    },
    /// A parameter is out of its allowed range.
    #[error("{name} = {got}: expected {expected}")]
    InvalidParam {
        /// The parameter (field) name.
        name: &'static str,
        /// The value given.
        got: String,
        /// The allowed range, in words.
        expected: String,
    },
    /// The disparity search range does not fit the image.
    #[error(
        "num_disparities = {num_disparities} with min_disparity = {min_disparity} needs an image wider than {needed} px, got {width} px"
    )]
    RangeWiderThanImage {
        /// The number of disparities searched.
        num_disparities: u32,
        /// The smallest disparity searched.
        min_disparity: i32,
        /// The smallest image width that fits.
        needed: usize,
        /// The image width given.
        width: usize,
    },
    /// The image is smaller than the matching window.
    #[error("image is {size}, smaller than the {window}×{window} window ({name})")]
    ImageTooSmall {
        /// The image size.
        size: Size,
        /// The window side in pixels.
        window: usize,
        /// The parameter that sets the window.
        name: &'static str,
    },
    /// The rows of the pair do not correspond (see [`crate::alignment`]).
    #[error(
        "the pair is not rectified: rows differ by {median_px:.2} px (median), up to {max_px:.2} px at the corners, over {samples} matched patches (tolerance {tolerance_px} px, twice that at the corners); rectify it first (e.g. with the rig's calibration)"
    )]
    NotRectified {
        /// Median vertical offset, px.
        median_px: f32,
        /// Largest corner offset of the fitted plane, px.
        max_px: f32,
        /// The tolerance, px.
        tolerance_px: f32,
        /// Matched patches.
        samples: usize,
    },
    /// A lower-layer error.
    #[error(transparent)]
    Core(#[from] stereotype_core::CoreError),
}

pub(crate) fn invalid(
    name: &'static str,
    got: impl std::fmt::Display,
    expected: impl Into<String>,
) -> StereoError {
    StereoError::InvalidParam {
        name,
        got: got.to_string(),
        expected: expected.into(),
    }
}
