//! Colour maps for showing scalar images: turbo, and disparity with invalid pixels in black.
//!
//! Turbo is Google's perceptual rainbow (A. Mikhailov, 2019), evaluated with its published
//! degree-5 polynomial fit per channel (max error about 1/255 against the 256-entry table).

use crate::{Image, ImageView, Rgb8};

const RED: [f64; 6] = [
    0.135_721_38,
    4.615_392_6,
    -42.660_322_58,
    132.131_082_3,
    -152.942_394,
    59.286_379_4,
];
const GREEN: [f64; 6] = [
    0.091_402_61,
    2.194_188_4,
    4.842_966_6,
    -14.185_033_3,
    4.277_298_6,
    2.829_566,
];
const BLUE: [f64; 6] = [
    0.106_673_3,
    12.641_946,
    -60.582_048,
    110.362_768,
    -89.903_109,
    27.348_25,
];

fn poly(c: &[f64; 6], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * t + k)
}

/// The turbo colour of `t` in `[0, 1]` (values outside are clamped; NaN gives black).
///
/// ```
/// use stereotype_core::colormap::turbo;
/// let [r, g, b] = turbo(0.1);
/// assert!(b > r && b > g); // the low end is blue
/// assert_eq!(turbo(f32::NAN), [0, 0, 0]);
/// ```
#[must_use]
pub fn turbo(t: f32) -> Rgb8 {
    if t.is_nan() {
        return [0, 0, 0];
    }
    let t = f64::from(t.clamp(0.0, 1.0));
    let to8 = |v: f64| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
    [
        to8(poly(&RED, t)),
        to8(poly(&GREEN, t)),
        to8(poly(&BLUE, t)),
    ]
}

/// How a scalar image is mapped to colours.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct ColorRange {
    /// The value shown as the low end of the map; `None` uses the smallest finite value.
    pub min: Option<f32>,
    /// The value shown as the high end; `None` uses the largest finite value.
    pub max: Option<f32>,
}

/// A turbo visualisation of a disparity (or depth) map: finite values from `range` mapped from
/// blue (far, small disparity) to red (near); NaN and infinite pixels in black.
///
/// ```
/// use stereotype_core::{Image, colormap::{colorize_disparity, ColorRange}};
/// let d = Image::<f32>::from_vec(3, 1, vec![0.0, f32::NAN, 10.0])?;
/// let c = colorize_disparity(&d.view(), ColorRange::default());
/// assert_eq!(c.get(1, 0), Some(&[0, 0, 0]));
/// # Ok::<(), stereotype_core::CoreError>(())
/// ```
#[must_use]
pub fn colorize_disparity(disp: &ImageView<'_, f32>, range: ColorRange) -> Image<Rgb8> {
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for row in disp.rows() {
        for &v in row.iter().filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    let lo = range.min.unwrap_or(lo);
    let hi = range.max.unwrap_or(hi);
    let span = if hi > lo { hi - lo } else { 1.0 };
    disp.map(|v| {
        if v.is_finite() {
            turbo((v - lo) / span)
        } else {
            [0, 0, 0]
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn turbo_endpoints_and_middle() {
        // At t = 0 the polynomial is its constant terms: 255 · (0.1357, 0.0914, 0.1067).
        let close = |a: Rgb8, b: Rgb8, tol: i32| {
            a.iter()
                .zip(b)
                .all(|(&x, y)| (i32::from(x) - i32::from(y)).abs() <= tol)
        };
        assert!(close(turbo(0.0), [35, 23, 27], 2), "{:?}", turbo(0.0));
        // Mid-scale turbo is a bright green-yellow: green dominates, blue is low.
        let [r, g, b] = turbo(0.5);
        assert!(g > 200 && g > r && b < 100, "{:?}", (r, g, b));
        // The high end is dark red.
        let [r, g, b] = turbo(1.0);
        assert!(r > 100 && g < 40 && b < 20, "{:?}", (r, g, b));
    }

    #[test]
    fn colorize_uses_given_range() {
        let d = Image::<f32>::from_vec(2, 1, vec![5.0, 50.0]).unwrap();
        let c = colorize_disparity(
            &d.view(),
            ColorRange {
                min: Some(0.0),
                max: Some(10.0),
            },
        );
        assert_eq!(c.get(0, 0), Some(&turbo(0.5)));
        assert_eq!(c.get(1, 0), Some(&turbo(1.0)));
    }
}
