//! FAST-9 corner detector (Rosten & Drummond 2006, "Machine learning for high-speed corner
//! detection"), reproducing `cv::FAST` with `TYPE_9_16`: a pixel is a corner when 9 contiguous
//! pixels of the 16-pixel Bresenham circle of radius 3 are all brighter than `centre + t` or all
//! darker than `centre - t`; its score is OpenCV's `cornerScore<16>` and non-maximum suppression
//! keeps corners whose score is strictly greater than all 8 neighbours' (OpenCV `fast.cpp`).
//!
//! The work is split into fixed bands of [`BAND_ROWS`] rows run with rayon, so the output does
//! not depend on the thread count; each row uses the AVX2 kernel when the CPU has it (probed
//! once) and the scalar reference otherwise.

pub(crate) mod kernels;

use rayon::prelude::*;
use stereotype_core::ImageView;

use crate::{FeaturesError, KeyPoint, have_avx2};

/// Rows per parallel task. 64 rows of a 1920-wide image is ~120 kB of source and scores (in L2);
/// the two halo rows each band scores again cost 2/64 extra work, and 480 rows still give 8
/// bands to balance two to eight threads.
pub const BAND_ROWS: usize = 64;

/// Parameters of [`FastDetector`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FastParams {
    /// Intensity threshold `t` (OpenCV `FastFeatureDetector::create` default: 10).
    pub threshold: u8,
    /// Non-maximum suppression over 3×3 (OpenCV default: true).
    pub nonmax: bool,
}

impl Default for FastParams {
    fn default() -> Self {
        // cv::FastFeatureDetector::create(threshold = 10, nonmaxSuppression = true, TYPE_9_16)
        Self {
            threshold: 10,
            nonmax: true,
        }
    }
}

impl FastParams {
    /// Checks the parameters. Every `u8` threshold is valid; kept for a uniform API.
    ///
    /// # Errors
    /// Never at present.
    pub fn validate(&self) -> Result<(), FeaturesError> {
        Ok(())
    }
}

/// Which row kernel runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FastKernel {
    /// The scalar reference.
    Scalar,
    /// AVX2 when the CPU has it, else scalar.
    Auto,
}

/// Scratch of one band, kept by the detector so that frames after the first allocate nothing.
#[derive(Debug, Default)]
struct Band {
    /// Scores of the band's rows plus one halo row above and below, row after row.
    scores: Vec<u8>,
    /// Per row, [`kernels::flag_len`] block flags (AVX2 path only).
    flags: Vec<u8>,
    /// Kept columns of one row (AVX2 suppression scratch).
    xs: Vec<u32>,
    /// The band's keypoints, in row-major order.
    kps: Vec<KeyPoint>,
}

/// FAST-9 detector owning its per-band buffers (reused across frames).
#[derive(Debug)]
pub struct FastDetector {
    params: FastParams,
    bands: Vec<Band>,
    kernel: FastKernel,
}

impl FastDetector {
    /// A detector for `params`.
    ///
    /// # Errors
    /// [`FeaturesError::InvalidParam`] from [`FastParams::validate`].
    pub fn new(params: FastParams) -> Result<Self, FeaturesError> {
        params.validate()?;
        Ok(Self {
            params,
            bands: Vec::new(),
            kernel: FastKernel::Auto,
        })
    }

    /// Selects the row kernel (tests and benches compare them).
    pub fn set_kernel(&mut self, kernel: FastKernel) {
        self.kernel = kernel;
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> FastParams {
        self.params
    }

    /// Detects corners, in row-major order (as OpenCV), `size = 7`, `response = score`.
    /// Images smaller than 7×7 give no corners.
    pub fn detect(&mut self, img: &ImageView<'_, u8>) -> Vec<KeyPoint> {
        let mut out = Vec::new();
        self.detect_into(img, &mut out);
        out
    }

    /// [`Self::detect`] into a caller's vector (cleared first).
    ///
    /// Each band of [`BAND_ROWS`] rows scores its rows plus one halo row on each side (the
    /// neighbours non-maximum suppression reads) into its own buffer and suppresses in place,
    /// so scoring and suppression share one parallel pass and the scores stay in cache. The
    /// halo rows are scored twice (by both bands), which costs 2/[`BAND_ROWS`] extra work and
    /// changes nothing: a score depends on the image only.
    pub fn detect_into(&mut self, img: &ImageView<'_, u8>, out: &mut Vec<KeyPoint>) {
        out.clear();
        let (w, h) = (img.width(), img.height());
        if w < 7 || h < 7 {
            return;
        }
        let t = self.params.threshold;
        let nonmax = self.params.nonmax;
        let simd = self.kernel == FastKernel::Auto && have_avx2();
        let nb = h.div_ceil(BAND_ROWS);
        if self.bands.len() < nb {
            self.bands.resize_with(nb, Band::default);
        }
        let fl = kernels::flag_len(w);
        let run_band = |(b, band): (usize, &mut Band)| {
            band.kps.clear();
            let y_start = (b * BAND_ROWS).max(3);
            let y_end = ((b + 1) * BAND_ROWS).min(h - 3);
            if y_start >= y_end {
                return;
            }
            // Score rows r0 .. r1 (exclusive); rows outside 3 .. h-3 score 0.
            let (r0, r1) = (y_start - 1, y_end + 1);
            let n = r1 - r0;
            // Stale contents are fine: every row (and its flags) is either zeroed here or
            // fully written by the kernel.
            band.scores.resize(n * w, 0);
            if simd {
                band.flags.resize(n * fl, 0);
                band.xs.resize(w + 32, 0);
            }
            for (i, row) in band.scores[..n * w].chunks_exact_mut(w).enumerate() {
                let y = r0 + i;
                let halo = y < y_start || y >= y_end;
                let flags = if simd {
                    &mut band.flags[i * fl..(i + 1) * fl]
                } else {
                    &mut []
                };
                if y < 3 || y + 3 >= h || (halo && !nonmax) {
                    row.fill(0);
                    flags.fill(0);
                    continue;
                }
                let rows: [&[u8]; 7] = std::array::from_fn(|k| img.row(y + k - 3));
                #[cfg(target_arch = "x86_64")]
                if simd {
                    // SAFETY: AVX2 support was probed at runtime (have_avx2).
                    unsafe { kernels::score_row_avx2(&rows, t, row, flags) };
                    continue;
                }
                kernels::score_row_scalar(&rows, t, row);
            }
            let buf = &band.scores;
            for y in y_start..y_end {
                let i = y - r0;
                let nrows = [
                    &buf[(i - 1) * w..i * w],
                    &buf[i * w..(i + 1) * w],
                    &buf[(i + 1) * w..(i + 2) * w],
                ];
                #[cfg(target_arch = "x86_64")]
                if simd {
                    let flags = &band.flags[i * fl..(i + 1) * fl];
                    // SAFETY: AVX2 support was probed at runtime (have_avx2).
                    unsafe {
                        kernels::nms_row_avx2(nrows, y, nonmax, flags, &mut band.xs, &mut band.kps)
                    };
                    continue;
                }
                kernels::nms_row_scalar(nrows, y, nonmax, &mut band.kps);
            }
        };
        // One thread: run the bands here. Handing them to a one-thread pool costs a wake-up of
        // the worker and a sleep of this thread per call (~4 % of a 640×480 frame in a
        // profile); the bands and so the output are the same either way.
        if rayon::current_num_threads() == 1 {
            self.bands[..nb].iter_mut().enumerate().for_each(run_band);
        } else {
            self.bands[..nb]
                .par_iter_mut()
                .enumerate()
                .for_each(run_band);
        }
        out.reserve(self.bands[..nb].iter().map(|b| b.kps.len()).sum());
        for b in &self.bands[..nb] {
            out.extend_from_slice(&b.kps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole detector (bands, flags, suppression) gives the scalar reference's keypoints,
    /// in the same order, on textures of widths around the vector steps and of several
    /// heights (partial last band), at several thresholds, with and without suppression, and
    /// on a second frame of another size (reused buffers).
    #[test]
    fn auto_detector_matches_scalar() {
        let sizes = [
            (7usize, 7usize),
            (35, 40),
            (36, 70),
            (37, 9),
            (38, 65),
            (69, 129),
            (100, 64),
            (333, 211),
            (640, 97),
        ];
        let mut auto = FastDetector::new(FastParams::default()).expect("params");
        let mut scalar = FastDetector::new(FastParams::default()).expect("params");
        scalar.set_kernel(FastKernel::Scalar);
        let mut total = 0usize;
        for (k, &(w, h)) in sizes.iter().enumerate() {
            let img = stereotype_testkit::textured_gray(w, h, 200 + k as u64);
            for threshold in [0u8, 5, 20, 80] {
                for nonmax in [true, false] {
                    let p = FastParams { threshold, nonmax };
                    auto.params = p;
                    scalar.params = p;
                    let a = auto.detect(&img.view());
                    let s = scalar.detect(&img.view());
                    total += s.len();
                    assert_eq!(a, s, "{w}x{h} t {threshold} nonmax {nonmax}");
                }
            }
        }
        assert!(total > 1000, "the textures must have corners ({total})");
    }
}
