//! Colour conversions.
//!
//! Grey from RGB follows OpenCV's `cvtColor(…, COLOR_RGB2GRAY)` bit for bit: ITU-R BT.601 luma
//! weights in 14-bit fixed point (`R·4899 + G·9617 + B·1868`, the three summing to 2¹⁴) with
//! round-half-up (`+ 2¹³`, then `>> 14`). These are the constants of OpenCV's
//! `imgproc/src/color_rgb.simd.hpp` (`R2Y`, `G2Y`, `B2Y`, `yuv_shift = 14`).

use rayon::prelude::*;

use crate::{Image, ImageView, Pixel, Rgb8, Rgb16};

const R2Y: u32 = 4899;
const G2Y: u32 = 9617;
const B2Y: u32 = 1868;
const SHIFT: u32 = 14;

/// Grey level of one RGB pixel, as OpenCV's `COLOR_RGB2GRAY` computes it.
///
/// ```
/// use stereotype_core::color::gray_from_rgb_pixel;
/// assert_eq!(gray_from_rgb_pixel([255, 255, 255]), 255);
/// assert_eq!(gray_from_rgb_pixel([255, 0, 0]), 76); // (255·4899 + 8192) >> 14
/// ```
#[inline]
#[must_use]
pub fn gray_from_rgb_pixel(p: Rgb8) -> u8 {
    let y = (u32::from(p[0]) * R2Y
        + u32::from(p[1]) * G2Y
        + u32::from(p[2]) * B2Y
        + (1 << (SHIFT - 1)))
        >> SHIFT;
    y as u8
}

/// Grey level of one 16-bit RGB pixel (OpenCV's 16-bit path uses the same fixed-point weights).
#[inline]
#[must_use]
pub fn gray16_from_rgb16_pixel(p: Rgb16) -> u16 {
    let y = (u64::from(p[0]) * u64::from(R2Y)
        + u64::from(p[1]) * u64::from(G2Y)
        + u64::from(p[2]) * u64::from(B2Y)
        + (1 << (SHIFT - 1)))
        >> SHIFT;
    y as u16
}

/// Rows per rayon task for colour conversion: large enough that scheduling costs little.
const ROWS_PER_TASK: usize = 32;

/// A grey image from an RGB one, bit-identical to OpenCV's `cvtColor(…, COLOR_RGB2GRAY)`.
#[must_use]
pub fn gray_from_rgb(src: &ImageView<'_, Rgb8>) -> Image<u8> {
    let mut out = Image::<u8>::new(src.width(), src.height());
    out.par_row_bands_mut(ROWS_PER_TASK)
        .for_each(|(y0, mut band)| {
            for (dy, dst) in band.rows_mut().enumerate() {
                for (d, &s) in dst.iter_mut().zip(src.row(y0 + dy)) {
                    *d = gray_from_rgb_pixel(s);
                }
            }
        });
    out
}

/// An RGB image with the grey level copied into all three channels.
#[must_use]
pub fn rgb_from_gray(src: &ImageView<'_, u8>) -> Image<Rgb8> {
    src.map(|g| [g, g, g])
}

/// Converts any supported pixel to an 8-bit grey level (16-bit values are scaled by 1/257 with
/// rounding, floats are clamped to 0..=255 and rounded). Used to show any image as grey.
pub trait ToGray8: Pixel {
    /// The grey level.
    fn to_gray8(self) -> u8;
}
impl ToGray8 for u8 {
    fn to_gray8(self) -> u8 {
        self
    }
}
impl ToGray8 for u16 {
    fn to_gray8(self) -> u8 {
        ((u32::from(self) + 128) / 257) as u8
    }
}
impl ToGray8 for Rgb8 {
    fn to_gray8(self) -> u8 {
        gray_from_rgb_pixel(self)
    }
}
impl ToGray8 for Rgb16 {
    fn to_gray8(self) -> u8 {
        gray16_from_rgb16_pixel(self).to_gray8()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference formula written out by hand from OpenCV's documentation of the fixed-point
    /// conversion: Y = round(0.299·R + 0.587·G + 0.114·B) with weights 4899/9617/1868 over 16384.
    fn by_hand(r: u32, g: u32, b: u32) -> u8 {
        ((r * 4899 + g * 9617 + b * 1868 + 8192) / 16384) as u8
    }

    #[test]
    fn gray_matches_hand_formula_exhaustively_on_a_grid() {
        for r in (0..=255).step_by(5) {
            for g in (0..=255).step_by(3) {
                for b in (0..=255).step_by(7) {
                    assert_eq!(
                        gray_from_rgb_pixel([r as u8, g as u8, b as u8]),
                        by_hand(r, g, b)
                    );
                }
            }
        }
    }

    #[test]
    fn gray_known_values() {
        // Values worked out by hand: (R·4899 + G·9617 + B·1868 + 8192) >> 14.
        assert_eq!(gray_from_rgb_pixel([0, 0, 0]), 0);
        assert_eq!(gray_from_rgb_pixel([0, 255, 0]), 150); // 2452335 >> 14 = 149.68 → 150
        assert_eq!(gray_from_rgb_pixel([0, 0, 255]), 29); // 484532 >> 14 = 29.57 → 29
        assert_eq!(gray_from_rgb_pixel([10, 20, 30]), 18); // 298410 >> 14 = 18.2 → 18
        assert_eq!(gray_from_rgb_pixel([255, 255, 255]), 255);
    }

    #[test]
    fn image_conversion_matches_pixel_conversion() {
        let img =
            Image::<Rgb8>::from_fn(67, 41, |x, y| [(x * 3) as u8, (y * 5) as u8, (x ^ y) as u8]);
        let g = gray_from_rgb(&img.view());
        for y in 0..41 {
            for x in 0..67 {
                assert_eq!(
                    g.get(x, y),
                    Some(&gray_from_rgb_pixel(*img.get(x, y).unwrap()))
                );
            }
        }
    }
}
