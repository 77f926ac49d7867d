//! Grey images as `cv2.imread(path, IMREAD_GRAYSCALE)` produces them.
//!
//! OpenCV does not convert colour files with `cvtColor` when asked for grey: the decoders do
//! it. For detection parity the grey levels matter (a cascade's borderline windows flip on
//! a one-level change), so this module reproduces the decoders' conversions:
//!
//! - **PNG** (libpng `png_set_rgb_to_gray(…, 0.299, 0.587)` without gamma): 15-bit weights
//!   `R·9797 + G·19234 + B·3737`, **truncated** (`>> 15`); grey pixels (`R = G = B`) copy.
//!   Matches OpenCV 4.14 on every pixel of `astronaut.png` and `chelsea.png`.
//! - **JPEG** (libjpeg decodes the luma plane directly): estimated from the decoded RGB with
//!   the encoder's 16-bit weights `(R·19595 + G·38470 + B·7471 + 2¹⁵) >> 16`, which inverts
//!   the YCbCr → RGB step up to the RGB rounding and clipping.
//! - Other files and grey files: [`stereotype_core::io::DynImage::to_gray8`].

use std::path::Path;

use stereotype_core::io::{self, DynImage};
use stereotype_core::{Image, Rgb8};

use crate::DetectError;

/// libpng's grey from RGB (8-bit, no gamma).
#[must_use]
pub fn gray_libpng(p: Rgb8) -> u8 {
    let [r, g, b] = p.map(u32::from);
    if r == g && g == b {
        return p[0];
    }
    ((r * 9797 + g * 19234 + b * 3737) >> 15) as u8
}

/// The JPEG encoder's luma from RGB (BT.601, 16-bit fixed point, rounded).
#[must_use]
pub fn gray_jpeg_luma(p: Rgb8) -> u8 {
    let [r, g, b] = p.map(u32::from);
    ((r * 19595 + g * 38470 + b * 7471 + (1 << 15)) >> 16) as u8
}

/// Reads an image file as 8-bit grey the way `cv2.imread(path, IMREAD_GRAYSCALE)` does.
///
/// # Errors
/// [`DetectError::Core`] for unreadable or unsupported files (the error names the path).
pub fn read_gray_like_opencv(path: impl AsRef<Path>) -> Result<Image<u8>, DetectError> {
    let path = path.as_ref();
    let img = io::read(path)?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    let conv: Option<fn(Rgb8) -> u8> = match ext.as_str() {
        "png" => Some(gray_libpng),
        "jpg" | "jpeg" => Some(gray_jpeg_luma),
        _ => None,
    };
    match (&img, conv) {
        (DynImage::Rgb8(rgb), Some(f)) => Ok(rgb.map(f)),
        _ => img.to_gray8().ok_or_else(|| {
            DetectError::Core(stereotype_core::CoreError::UnsupportedPixel {
                path: path.to_path_buf(),
                found: img.kind().to_string(),
                expected: "8/16-bit grey or RGB".to_string(),
            })
        }),
    }
}

#[cfg(test)]
mod tests {
    //! Worked values of the two fixed-point formulas.
    use super::*;

    #[test]
    fn libpng_truncates_and_copies_grey() {
        assert_eq!(gray_libpng([255, 0, 0]), 76); // 255·9797 >> 15 = 76.2
        assert_eq!(gray_libpng([0, 0, 255]), 29); // 255·3737 >> 15 = 29.08
        assert_eq!(gray_libpng([200, 200, 200]), 200);
        assert_eq!(gray_libpng([255, 255, 254]), 254); // 8352103 >> 15 = 254.9
    }

    #[test]
    fn jpeg_luma_rounds() {
        assert_eq!(gray_jpeg_luma([255, 255, 255]), 255);
        assert_eq!(gray_jpeg_luma([255, 0, 0]), 76); // 76.245
        assert_eq!(gray_jpeg_luma([0, 255, 0]), 150); // 149.685
    }
}
