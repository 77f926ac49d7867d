//! Summary statistics of an image (for `stereotype info` and for tests).

use crate::{ImageView, Pixel};

/// Minimum, maximum and mean over the valid pixels of an image, per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageStats {
    /// Smallest valid value per channel (grey images repeat the one channel).
    pub min: [f64; 3],
    /// Largest valid value per channel.
    pub max: [f64; 3],
    /// Mean of the valid values per channel.
    pub mean: [f64; 3],
    /// Pixels counted as valid.
    pub valid: usize,
    /// All pixels.
    pub total: usize,
}

impl ImageStats {
    /// Valid pixels as a fraction of all pixels (0 for an empty image).
    #[must_use]
    pub fn valid_fraction(&self) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            self.valid as f64 / self.total as f64
        }
    }
}

/// Statistics over the pixels for which `is_valid` holds; `None` when no pixel is valid.
///
/// ```
/// use stereotype_core::{Image, stats::stats};
/// let d = Image::<f32>::from_vec(2, 2, vec![1.0, f32::NAN, 3.0, 5.0])?;
/// let s = stats(&d.view(), |v| v.is_finite()).unwrap();
/// assert_eq!((s.min[0], s.max[0], s.mean[0], s.valid), (1.0, 5.0, 3.0, 3));
/// # Ok::<(), stereotype_core::CoreError>(())
/// ```
pub fn stats<P: Pixel>(img: &ImageView<'_, P>, is_valid: impl Fn(P) -> bool) -> Option<ImageStats> {
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    let mut sum = [0.0f64; 3];
    let mut valid = 0usize;
    for row in img.rows() {
        for &p in row {
            if !is_valid(p) {
                continue;
            }
            valid += 1;
            let c = p.channels_f64();
            for k in 0..3 {
                min[k] = min[k].min(c[k]);
                max[k] = max[k].max(c[k]);
                sum[k] += c[k];
            }
        }
    }
    (valid > 0).then(|| ImageStats {
        min,
        max,
        mean: sum.map(|s| s / valid as f64),
        valid,
        total: img.width() * img.height(),
    })
}
