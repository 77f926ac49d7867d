//! ORB: oriented FAST and rotated BRIEF (Rublee, Rabaud, Konolige & Bradski, ICCV 2011), after
//! OpenCV's `orb.cpp` in structure: an image pyramid (factor 1.2, 8 levels), a per-level quota
//! of features in geometric progression, FAST-9 on each level, the best `2·quota` by FAST score
//! re-ranked by the Harris measure (7×7, k = 0.04), orientation by the intensity centroid of the
//! disc of radius 15, and steered 256-bit BRIEF on the level smoothed by a 7×7 Gaussian (σ = 2).
//!
//! Differences from OpenCV, on purpose: the BRIEF pattern is our own Gaussian pattern
//! ([`crate::brief::Pattern::gaussian`]), not OpenCV's learned table; levels are processed in
//! parallel with rayon (the output order is by level, then by rank, for any thread count).

use rayon::prelude::*;
use stereotype_core::{Image, ImageView};

use crate::brief::{self, Descriptor, Pattern};
use crate::{FastDetector, FastParams, FeaturesError, KeyPoint};

/// Parameters of [`Orb`] (defaults: OpenCV `ORB::create`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrbParams {
    /// Features to keep over all levels (OpenCV default 500).
    pub n_features: usize,
    /// Pyramid decimation ratio, > 1 (OpenCV default 1.2).
    pub scale_factor: f32,
    /// Pyramid levels, 1..=32 (OpenCV default 8).
    pub n_levels: usize,
    /// Border (px, per level) where no feature is detected (OpenCV default 31).
    pub edge_threshold: usize,
    /// FAST threshold (OpenCV default 20).
    pub fast_threshold: u8,
    /// Harris `k` (OpenCV `HARRIS_K` 0.04).
    pub harris_k: f32,
    /// Refine each keypoint to sub-pixel precision by a parabola through the Harris measure at
    /// its 3×3 neighbours (not in OpenCV, which reports integer level coordinates). Off by
    /// default: on graf1 → graf3 it did not reduce the match error (≈ 1 px RMS at level 0,
    /// dominated by the viewpoint change, not by quantisation).
    pub subpixel: bool,
}

impl Default for OrbParams {
    fn default() -> Self {
        // cv::ORB::create(nfeatures=500, scaleFactor=1.2f, nlevels=8, edgeThreshold=31,
        // firstLevel=0, WTA_K=2, HARRIS_SCORE, patchSize=31, fastThreshold=20)
        Self {
            n_features: 500,
            scale_factor: 1.2,
            n_levels: 8,
            edge_threshold: 31,
            fast_threshold: 20,
            harris_k: 0.04,
            subpixel: false,
        }
    }
}

impl OrbParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`FeaturesError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), FeaturesError> {
        let bad = |name, got: String, expected| {
            Err(FeaturesError::InvalidParam {
                name,
                got,
                expected,
            })
        };
        if self.n_features == 0 {
            return bad("n_features", "0".into(), ">= 1");
        }
        if !(self.scale_factor > 1.0 && self.scale_factor <= 4.0) {
            return bad("scale_factor", self.scale_factor.to_string(), "in (1, 4]");
        }
        if !(1..=32).contains(&self.n_levels) {
            return bad("n_levels", self.n_levels.to_string(), "in 1..=32");
        }
        if self.edge_threshold < 17 {
            // The steered pattern reaches 15 px plus rounding; Harris needs 4.
            return bad("edge_threshold", self.edge_threshold.to_string(), ">= 17");
        }
        if !self.harris_k.is_finite() {
            return bad("harris_k", self.harris_k.to_string(), "finite");
        }
        Ok(())
    }

    /// Features wanted per level: `n · (1 − f) / (1 − f^L) · f^l` with `f = 1/scale`, rounded,
    /// the last level taking the remainder (OpenCV `ORB_Impl::detectAndCompute`).
    #[must_use]
    pub fn level_quotas(&self) -> Vec<usize> {
        let f = 1.0 / f64::from(self.scale_factor);
        let l = self.n_levels;
        let mut per = self.n_features as f64 * (1.0 - f) / (1.0 - f.powi(l as i32));
        let mut out = Vec::with_capacity(l);
        let mut sum = 0usize;
        for _ in 0..l.saturating_sub(1) {
            let q = per.round() as usize;
            out.push(q);
            sum += q;
            per *= f;
        }
        out.push(self.n_features.saturating_sub(sum));
        out
    }
}

/// ORB detector + descriptor extractor. Holds the pattern and the disc table; reuse it.
#[derive(Debug)]
pub struct Orb {
    params: OrbParams,
    pattern: Pattern,
    /// The pattern transposed for the AVX2 BRIEF kernel.
    soa: Option<Box<brief::PatternSoa>>,
    /// Half-widths of the orientation disc per row offset 0..=15.
    umax: [i32; 16],
    /// Per disc row `v + 15` and column `u + 15` (32 columns, the last always 0): the weight
    /// `u` of `m10` inside the disc, else 0 (the AVX2 centroid kernel).
    disc_wx: [[i8; 32]; 31],
    /// As `disc_wx` with the weight `v` of `m01`.
    disc_wy: [[i8; 32]; 31],
    /// One FAST detector per pyramid level (their score buffers are reused call after call).
    fast: Vec<FastDetector>,
}

/// Half patch size (OpenCV `patchSize / 2` with patchSize 31).
const HALF_PATCH: i32 = 15;

impl Orb {
    /// An extractor for `params`.
    ///
    /// # Errors
    /// From [`OrbParams::validate`].
    pub fn new(params: OrbParams) -> Result<Self, FeaturesError> {
        params.validate()?;
        let mut umax = [0i32; 16];
        for (v, u) in umax.iter_mut().enumerate() {
            let r2 = f64::from(HALF_PATCH * HALF_PATCH) - (v * v) as f64;
            *u = r2.sqrt().round() as i32;
        }
        let fast = (0..params.n_levels)
            .map(|_| {
                FastDetector::new(FastParams {
                    threshold: params.fast_threshold,
                    nonmax: true,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut disc_wx = [[0i8; 32]; 31];
        let mut disc_wy = [[0i8; 32]; 31];
        for v in -HALF_PATCH..=HALF_PATCH {
            let u = umax[v.unsigned_abs() as usize];
            for du in -u..=u {
                let (r, c) = ((v + HALF_PATCH) as usize, (du + HALF_PATCH) as usize);
                disc_wx[r][c] = du as i8;
                disc_wy[r][c] = v as i8;
            }
        }
        let pattern = Pattern::gaussian();
        let soa = brief::PatternSoa::new(&pattern);
        Ok(Self {
            params,
            pattern,
            soa,
            umax,
            disc_wx,
            disc_wy,
            fast,
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> OrbParams {
        self.params
    }

    /// Detects keypoints and computes their descriptors. Keypoints are in full-resolution
    /// coordinates; `descriptors[i]` belongs to `keypoints[i]`. An image too small for any
    /// level gives no features.
    pub fn detect_and_compute(
        &mut self,
        img: &ImageView<'_, u8>,
    ) -> (Vec<KeyPoint>, Vec<Descriptor>) {
        let p = self.params;
        let quotas = p.level_quotas();
        // Pyramid sizes: round(size / scale^l). Level 0 is the caller's image itself (no copy);
        // `owned[l - 1]` holds level l >= 1.
        let mut owned: Vec<Image<u8>> = Vec::with_capacity(p.n_levels);
        let mut scales = Vec::with_capacity(p.n_levels);
        let (w0, h0) = (img.width(), img.height());
        for l in 0..p.n_levels {
            let s = f64::from(p.scale_factor).powi(l as i32);
            let (w, h) = (
                (w0 as f64 / s).round() as usize,
                (h0 as f64 / s).round() as usize,
            );
            if w <= 2 * p.edge_threshold || h <= 2 * p.edge_threshold {
                break;
            }
            if l > 0 {
                let prev = match owned.last() {
                    Some(i) => i.view(),
                    None => *img,
                };
                owned.push(crate::imgops::resize_bilinear(&prev, w, h));
            }
            scales.push((w0 as f32 / w as f32, h0 as f32 / h as f32));
        }
        let levels: Vec<ImageView<'_, u8>> = std::iter::once(*img)
            .take(scales.len())
            .chain(owned.iter().map(Image::view))
            .collect();
        let mut fast = std::mem::take(&mut self.fast);
        let this = &*self;
        let per_level: Vec<(Vec<KeyPoint>, Vec<Descriptor>)> = levels
            .par_iter()
            .zip(fast.par_iter_mut())
            .enumerate()
            .map(|(l, (lvl, det))| this.level_features(lvl, l, scales[l], quotas[l], det))
            .collect();
        self.fast = fast;
        let mut kps = Vec::new();
        let mut desc = Vec::new();
        for (k, d) in per_level {
            kps.extend(k);
            desc.extend(d);
        }
        (kps, desc)
    }

    fn level_features(
        &self,
        lvl: &ImageView<'_, u8>,
        level: usize,
        (sx, sy): (f32, f32),
        quota: usize,
        fast: &mut FastDetector,
    ) -> (Vec<KeyPoint>, Vec<Descriptor>) {
        let p = self.params;
        if quota == 0 {
            return (Vec::new(), Vec::new());
        }
        let (w, h) = (lvl.width(), lvl.height());
        let e = p.edge_threshold as f32;
        // FAST only where a kept point or one of its NMS neighbours can be: 4 px into the
        // border band (3 for the circle, 1 for the neighbour), so the scores, the suppression
        // and the row-major order of every point at distance >= edge_threshold are those of
        // the whole level. Levels are larger than 2·edge_threshold (see the pyramid).
        let m = p.edge_threshold.saturating_sub(4);
        let roi = stereotype_core::Rect {
            x: m,
            y: m,
            width: w - 2 * m,
            height: h - 2 * m,
        };
        let Ok(inner) = lvl.sub(roi) else {
            return (Vec::new(), Vec::new());
        };
        let mut kps: Vec<KeyPoint> = fast
            .detect(&inner)
            .into_iter()
            .map(|mut k| {
                k.x += m as f32;
                k.y += m as f32;
                k
            })
            .filter(|k| k.x >= e && k.y >= e && k.x < w as f32 - e && k.y < h as f32 - e)
            .collect();
        crate::retain_best(&mut kps, 2 * quota);
        for k in &mut kps {
            k.response = harris(lvl, k.x as usize, k.y as usize, p.harris_k);
        }
        crate::retain_best(&mut kps, quota);
        // BRIEF samples the blurred level only within PATCH_RADIUS of a kept point: blur just
        // their bounding box grown by that much (the same pixels as the whole blurred level),
        // or the whole level when the box is too near the border for the region blur.
        let pr = brief::PATCH_RADIUS;
        let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
        for k in &kps {
            let (x, y) = (k.x as usize, k.y as usize);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        let region = (x0 >= pr && y0 >= pr && !kps.is_empty())
            .then(|| stereotype_core::Rect {
                x: x0 - pr,
                y: y0 - pr,
                width: x1 - x0 + 2 * pr + 1,
                height: y1 - y0 + 2 * pr + 1,
            })
            .and_then(|r| crate::imgops::gaussian7_region(lvl, r).map(|img| (r.x, r.y, img)));
        let (ox, oy, smooth) = match region {
            Some(t) => t,
            None => (0, 0, crate::imgops::gaussian7(lvl)),
        };
        let sview = smooth.view();
        let mut desc = Vec::with_capacity(kps.len());
        for k in &mut kps {
            let (x, y) = (k.x as usize, k.y as usize);
            let angle = self.ic_angle(lvl, x, y);
            desc.push(brief::describe_at(
                &sview,
                &self.pattern,
                self.soa.as_deref(),
                x - ox,
                y - oy,
                angle,
            ));
            let mut deg = angle.to_degrees();
            if deg < 0.0 {
                deg += 360.0;
            }
            if deg >= 360.0 {
                deg -= 360.0;
            }
            k.angle_deg = Some(deg);
            k.octave = level as u8;
            k.size = 31.0 * sx;
            let (mut fx, mut fy) = (k.x, k.y);
            if p.subpixel {
                let hr = |xx: usize, yy: usize| harris(lvl, xx, yy, p.harris_k);
                let c = k.response;
                let off = |m: f32, pl: f32| {
                    let den = m + pl - 2.0 * c;
                    if den < 0.0 {
                        (0.5 * (m - pl) / den).clamp(-0.5, 0.5)
                    } else {
                        0.0
                    }
                };
                fx += off(hr(x - 1, y), hr(x + 1, y));
                fy += off(hr(x, y - 1), hr(x, y + 1));
            }
            // Level pixel centres map to full resolution as resize's inverse:
            // x0 = (x + 0.5)·s − 0.5 (OpenCV reports x·s, biased by (s − 1)/2).
            k.x = (fx + 0.5) * sx - 0.5;
            k.y = (fy + 0.5) * sy - 0.5;
        }
        (kps, desc)
    }

    /// Intensity-centroid orientation `atan2(m01, m10)` over the disc of radius 15 (radians).
    fn ic_angle(&self, img: &ImageView<'_, u8>, x: usize, y: usize) -> f32 {
        let (m01, m10) = self.ic_moments(img, x, y);
        (m01 as f32).atan2(m10 as f32)
    }

    /// The moments `(m01, m10)` of the disc of radius 15 about `(x, y)`: the AVX2 kernel when
    /// the CPU has it and the 32 columns `x − 15 ..= x + 16` exist, else the scalar reference.
    fn ic_moments(&self, img: &ImageView<'_, u8>, x: usize, y: usize) -> (i32, i32) {
        #[cfg(target_arch = "x86_64")]
        if crate::have_avx2() && x >= 15 && x + 17 <= img.width() {
            // SAFETY: AVX2 support was probed at runtime (have_avx2).
            return unsafe { self.ic_moments_avx2(img, x, y) };
        }
        self.ic_moments_scalar(img, x, y)
    }

    /// Scalar reference of [`Self::ic_moments`].
    fn ic_moments_scalar(&self, img: &ImageView<'_, u8>, x: usize, y: usize) -> (i32, i32) {
        // i32 sums are exact: |m10|, |m01| ≤ 15 · 255 · 709 (disc pixels) < 2³¹, and the
        // per-row loops over contiguous slices vectorise.
        let (mut m01, mut m10) = (0i32, 0i32);
        for v in -HALF_PATCH..=HALF_PATCH {
            let row = img.row((y as i32 + v) as usize);
            let u = self.umax[v.unsigned_abs() as usize];
            let seg = &row[(x as i32 - u) as usize..=(x as i32 + u) as usize];
            let (mut sum_row, mut m10_row) = (0i32, 0i32);
            for (j, &val) in seg.iter().enumerate() {
                let val = i32::from(val);
                m10_row += (j as i32 - u) * val;
                sum_row += val;
            }
            m10 += m10_row;
            m01 += v * sum_row;
        }
        (m01, m10)
    }

    /// AVX2 kernel of [`Self::ic_moments`]: per disc row, one 32-byte load of columns
    /// `x − 15 ..= x + 16` multiplied by the row's weight tables (`maddubs`: u8 × i8 pairs
    /// summed in i16, at most 2 · 255 · 15 = 7650, no saturation), widened to i32 and summed.
    /// Integer sums in another order, so equal to the scalar moments.
    ///
    /// # Safety
    /// The CPU must support AVX2; `15 <= x` and `x + 17 <= img.width()`.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn ic_moments_avx2(&self, img: &ImageView<'_, u8>, x: usize, y: usize) -> (i32, i32) {
        use std::arch::x86_64::*;
        let ones = _mm256_set1_epi16(1);
        let (mut a10, mut a01) = (_mm256_setzero_si256(), _mm256_setzero_si256());
        for (r, (wx, wy)) in self.disc_wx.iter().zip(&self.disc_wy).enumerate() {
            let row = img.row(y + r - HALF_PATCH as usize);
            let seg = &row[x - HALF_PATCH as usize..x + 17];
            // SAFETY: `seg`, `wx` and `wy` are 32 bytes each (the slice above is checked).
            unsafe {
                let p = _mm256_loadu_si256(seg.as_ptr() as *const __m256i);
                let wx = _mm256_loadu_si256(wx.as_ptr() as *const __m256i);
                let wy = _mm256_loadu_si256(wy.as_ptr() as *const __m256i);
                a10 = _mm256_add_epi32(a10, _mm256_madd_epi16(_mm256_maddubs_epi16(p, wx), ones));
                a01 = _mm256_add_epi32(a01, _mm256_madd_epi16(_mm256_maddubs_epi16(p, wy), ones));
            }
        }
        let hsum = |v: __m256i| {
            let mut l = [0i32; 8];
            // SAFETY: `l` is 32 bytes.
            unsafe { _mm256_storeu_si256(l.as_mut_ptr() as *mut __m256i, v) };
            l.iter().sum::<i32>()
        };
        (hsum(a01), hsum(a10))
    }
}

/// Harris measure `det − k·tr²` of the Sobel structure tensor summed over the 7×7 block centred
/// on `(x, y)` (OpenCV `HarrisResponses`, normalised the same way). Runs the AVX2 kernel when
/// the CPU has it (and the columns `x − 4 .. x + 6` exist), else the scalar reference.
fn harris(img: &ImageView<'_, u8>, x: usize, y: usize, k: f32) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if crate::have_avx2() && x >= 4 && x + 6 <= img.width() {
        // SAFETY: AVX2 support was probed at runtime (have_avx2).
        let (a, b, c) = unsafe { harris_sums_avx2(img, x, y) };
        return harris_measure(a, b, c, k);
    }
    let (a, b, c) = harris_sums_scalar(img, x, y);
    harris_measure(a, b, c, k)
}

/// `det − k·tr²` of the summed tensor `[a c; c b]`, normalised as OpenCV.
fn harris_measure(a: i64, b: i64, c: i64, k: f32) -> f32 {
    let scale = 1.0 / (4.0 * 7.0 * 255.0);
    let s4 = scale * scale * scale * scale;
    let (a, b, c) = (a as f64, b as f64, c as f64);
    ((a * b - c * c - f64::from(k) * (a + b) * (a + b)) * s4) as f32
}

/// Scalar reference: the sums `(Σ Ix², Σ Iy², Σ Ix·Iy)` of the 3×3 Sobel gradients over the
/// 7×7 block.
fn harris_sums_scalar(img: &ImageView<'_, u8>, x: usize, y: usize) -> (i64, i64, i64) {
    let (mut a, mut b, mut c) = (0i64, 0i64, 0i64);
    for yy in y - 3..=y + 3 {
        let (u, m, d) = (img.row(yy - 1), img.row(yy), img.row(yy + 1));
        for xx in x - 3..=x + 3 {
            let g = |r: &[u8], i: usize| i32::from(r[i]);
            let ix = (g(m, xx + 1) - g(m, xx - 1)) * 2
                + (g(u, xx + 1) - g(u, xx - 1))
                + (g(d, xx + 1) - g(d, xx - 1));
            let iy = (g(d, xx) - g(u, xx)) * 2
                + (g(d, xx - 1) - g(u, xx - 1))
                + (g(d, xx + 1) - g(u, xx + 1));
            a += i64::from(ix * ix);
            b += i64::from(iy * iy);
            c += i64::from(ix * iy);
        }
    }
    (a, b, c)
}

/// AVX2 (128-bit) kernel of [`harris_sums_scalar`]: the 7 columns of a block row in 8 i16
/// lanes (lane 7 masked off). Per source row `L`, `C`, `R` are the pixels left of, at and right
/// of each column; `R − L` and `L + 2C + R` combine over three rows into `Ix` and `Iy`
/// (|·| ≤ 4 · 255 = 1020, i16), and `madd` sums their products in i32 (at most
/// 49 · 1020² < 2³¹). Same integers as the scalar code.
///
/// # Safety
/// The CPU must support AVX2; `x >= 4` and `x + 6 <= img.width()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn harris_sums_avx2(img: &ImageView<'_, u8>, x: usize, y: usize) -> (i64, i64, i64) {
    use std::arch::x86_64::*;
    let mut dx = [_mm_setzero_si128(); 9];
    let mut sm = [_mm_setzero_si128(); 9];
    for (r, (dxr, smr)) in dx.iter_mut().zip(sm.iter_mut()).enumerate() {
        let row = img.row(y + r - 4);
        let seg = &row[x - 4..x + 6];
        // SAFETY: each 8-byte load at offset 0, 1 or 2 ends within the 10-byte `seg`.
        unsafe {
            let ld = |o: usize| {
                _mm_cvtepu8_epi16(_mm_loadl_epi64(seg.as_ptr().add(o) as *const __m128i))
            };
            let (l, c, rr) = (ld(0), ld(1), ld(2));
            *dxr = _mm_sub_epi16(rr, l);
            *smr = _mm_add_epi16(_mm_add_epi16(l, rr), _mm_add_epi16(c, c));
        }
    }
    let keep = _mm_setr_epi16(-1, -1, -1, -1, -1, -1, -1, 0);
    let (mut a, mut b, mut c) = (
        _mm_setzero_si128(),
        _mm_setzero_si128(),
        _mm_setzero_si128(),
    );
    for r in 1..8 {
        let ix = _mm_add_epi16(
            _mm_add_epi16(dx[r - 1], dx[r + 1]),
            _mm_add_epi16(dx[r], dx[r]),
        );
        let ix = _mm_and_si128(ix, keep);
        let iy = _mm_and_si128(_mm_sub_epi16(sm[r + 1], sm[r - 1]), keep);
        a = _mm_add_epi32(a, _mm_madd_epi16(ix, ix));
        b = _mm_add_epi32(b, _mm_madd_epi16(iy, iy));
        c = _mm_add_epi32(c, _mm_madd_epi16(ix, iy));
    }
    let hsum = |v: __m128i| {
        let mut l = [0i32; 4];
        // SAFETY: `l` is 16 bytes.
        unsafe { _mm_storeu_si128(l.as_mut_ptr() as *mut __m128i, v) };
        i64::from(l.iter().sum::<i32>())
    };
    (hsum(a), hsum(b), hsum(c))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quotas_sum_to_n_and_decrease() {
        let p = OrbParams {
            n_features: 2000,
            ..Default::default()
        };
        let q = p.level_quotas();
        assert_eq!(q.len(), 8);
        assert_eq!(q.iter().sum::<usize>(), 2000);
        // OpenCV: 2000·(1−1/1.2)/(1−1.2^−8) = 434.35 → 434 on level 0.
        assert_eq!(q[0], 434);
        assert!(q.windows(2).take(6).all(|w| w[0] >= w[1]));
    }

    #[test]
    fn invalid_params_are_rejected() {
        for p in [
            OrbParams {
                scale_factor: 1.0,
                ..Default::default()
            },
            OrbParams {
                n_levels: 0,
                ..Default::default()
            },
            OrbParams {
                n_features: 0,
                ..Default::default()
            },
            OrbParams {
                edge_threshold: 3,
                ..Default::default()
            },
        ] {
            assert!(Orb::new(p).is_err(), "{p:?}");
        }
    }

    /// The centroid of a patch brighter on its +x side points along +x (0°), on +y at 90°.
    #[test]
    fn orientation_follows_brightness_gradient() -> Result<(), FeaturesError> {
        let orb = Orb::new(OrbParams::default())?;
        let gx = Image::<u8>::from_fn(41, 41, |x, _| (x * 5) as u8);
        let gy = Image::<u8>::from_fn(41, 41, |_, y| (y * 5) as u8);
        assert!(orb.ic_angle(&gx.view(), 20, 20).abs() < 1e-3);
        assert!((orb.ic_angle(&gy.view(), 20, 20) - std::f32::consts::FRAC_PI_2).abs() < 1e-3);
        Ok(())
    }

    /// The AVX2 centroid and Harris kernels equal the scalar references on texture and on a
    /// saturated checkerboard (largest sums), at every point of a grid.
    #[test]
    fn simd_moments_and_harris_match_scalar() -> Result<(), FeaturesError> {
        let orb = Orb::new(OrbParams::default())?;
        let tex = stereotype_testkit::textured_gray(90, 80, 17);
        let checker = Image::<u8>::from_fn(90, 80, |x, y| if (x + y) % 2 == 0 { 255 } else { 0 });
        let bars = Image::<u8>::from_fn(90, 80, |x, _| if x % 4 < 2 { 255 } else { 0 });
        for img in [&tex, &checker, &bars] {
            let v = img.view();
            for y in 16..64 {
                for x in 15..73 {
                    #[cfg(target_arch = "x86_64")]
                    if std::is_x86_feature_detected!("avx2") {
                        // SAFETY: AVX2 was detected; 15 <= x and x + 17 <= 90.
                        let got = unsafe { orb.ic_moments_avx2(&v, x, y) };
                        assert_eq!(got, orb.ic_moments_scalar(&v, x, y), "({x}, {y})");
                        // SAFETY: as above; 4 <= x and x + 6 <= 90.
                        let got = unsafe { harris_sums_avx2(&v, x, y) };
                        assert_eq!(got, harris_sums_scalar(&v, x, y), "({x}, {y})");
                    }
                    assert_eq!(orb.ic_moments(&v, x, y), orb.ic_moments_scalar(&v, x, y));
                }
            }
        }
        Ok(())
    }
}
