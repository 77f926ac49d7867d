use std::path::PathBuf;

use crate::{PixelKind, Rect, Size};

/// Everything that can go wrong in `stereotype-core`.
///
/// File errors always carry the path; size errors carry what was given and what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CoreError {
    /// A region does not lie inside the image it was taken from.
    #[error("region {rect:?} does not fit inside an image of {size}")]
    RegionOutOfBounds {
        /// The requested region.
        rect: Rect,
        /// The size of the image or view.
        size: Size,
    },
    /// A buffer has the wrong number of elements for the image size it was given with.
    #[error("buffer has {got} elements, expected {expected} for {size} with stride {stride}")]
    BufferSize {
        /// Elements in the buffer.
        got: usize,
        /// Elements needed.
        expected: usize,
        /// Image size.
        size: Size,
        /// Row stride in elements.
        stride: usize,
    },
    /// Two images that must have the same size do not.
    #[error("{what}: sizes differ ({a} vs {b})")]
    SizeMismatch {
        /// What was being combined.
        what: &'static str,
        /// First size.
        a: Size,
        /// Second size.
        b: Size,
    },
    /// An image dimension is zero or too large.
    #[error("invalid image size {width}x{height}: {expected}")]
    InvalidSize {
        /// Width given.
        width: usize,
        /// Height given.
        height: usize,
        /// What is allowed.
        expected: &'static str,
    },
    /// Reading or writing a file failed at the operating-system level.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A file's contents do not follow its format.
    #[error("{path}: malformed {format} file: {field}: {expected}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// The format, e.g. `"PFM"`.
        format: &'static str,
        /// The part of the file that is wrong (header field, row, chunk).
        field: String,
        /// What was expected there.
        expected: String,
    },
    /// A file ends before all its pixels were read.
    #[error(
        "{path}: truncated {format} file: expected {expected} bytes of pixel data, found {got}"
    )]
    Truncated {
        /// The file.
        path: PathBuf,
        /// The format.
        format: &'static str,
        /// Bytes needed.
        expected: usize,
        /// Bytes present.
        got: usize,
    },
    /// A file holds a pixel type this operation cannot take.
    #[error("{path}: {found} pixels are not supported here; expected {expected}")]
    UnsupportedPixel {
        /// The file.
        path: PathBuf,
        /// What the file holds.
        found: String,
        /// What the operation accepts.
        expected: String,
    },
    /// A file's extension names no format we know.
    #[error("{path}: unknown image format (extension {ext:?}); expected one of {expected}")]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// The extension found.
        ext: String,
        /// The extensions supported.
        expected: &'static str,
    },
    /// The `image` crate's decoder or encoder failed.
    #[error("{path}: {source}")]
    Codec {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: ::image::ImageError,
    },
    /// A pixel value cannot be stored in the target format.
    #[error("{path}: value {value} at ({x}, {y}) cannot be stored: {expected}")]
    ValueOutOfRange {
        /// The file being written.
        path: PathBuf,
        /// Column.
        x: usize,
        /// Row.
        y: usize,
        /// The value.
        value: f64,
        /// The range the format allows.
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
    /// An image of one pixel kind was given where another was needed.
    #[error("expected {expected} pixels, got {got}")]
    WrongPixelKind {
        /// Needed.
        expected: PixelKind,
        /// Given.
        got: PixelKind,
    },
}
