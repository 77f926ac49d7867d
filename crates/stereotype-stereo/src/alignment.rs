//! Is this pair rectified? A diagnostic for pairs whose rows do not correspond (a rig passed
//! without `--rig`, swapped or mis-calibrated cameras): the vertical offset of matched patches.
//!
//! Method: the pair is box-downsampled by `s = ⌈width / 640⌉` (so the cost is bounded); in each
//! `cell`×`cell` cell the pixel with the largest Shi–Tomasi score (smallest eigenvalue of the
//! structure tensor over a 9×9 patch, so the patch has texture across rows too) is taken; its
//! patch is searched in the right image over vertical offsets `|dy| ≤ max_offset_px` and
//! disparities `−2 ..= max_disparity` with the zero-mean SAD; matches that are not unique (a
//! second minimum outside the 3×3 neighbourhood of the best within 15 %) or that sit on the edge
//! of the search window are dropped; the vertical offset gets a parabola sub-pixel step. The
//! offsets are summarised robustly (median, MAD) and, on the inliers, by a least-squares plane
//! `dy = a + b·x + c·y` (rotation and scale differences make `dy` vary across the image), whose
//! largest magnitude over the four image corners is the figure to compare with the tolerance.
//!
//! Sign: `vertical_offset_px > 0` means a left feature at row `y` is found at row `y + dy` in
//! the right image.

use stereotype_core::ImageView;

use crate::error::{StereoError, invalid};

/// Parameters of [`RowAlignmentChecker`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowAlignmentParams {
    /// Largest vertical offset searched, px of the input (default 16).
    pub max_offset_px: u32,
    /// Largest disparity searched, px of the input; 0 = a quarter of the width (default 0).
    pub max_disparity: u32,
    /// Offset that still counts as rectified, px (default 1.0: block matching and SGM
    /// tolerate about a pixel).
    pub tolerance_px: f32,
    /// Side of the sampling cells in the downsampled image, px, 8..=256 (default 24).
    pub cell: u32,
}

impl Default for RowAlignmentParams {
    fn default() -> Self {
        // No OpenCV counterpart (OpenCV does not check rectification); the defaults cover the
        // vertical error of a rig used without rectification (several px) at a bounded cost.
        Self {
            max_offset_px: 16,
            max_disparity: 0,
            tolerance_px: 1.0,
            cell: 24,
        }
    }
}

impl RowAlignmentParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`StereoError::InvalidParam`] naming the field and its range.
    pub fn validate(&self) -> Result<(), StereoError> {
        if !(1..=256).contains(&self.max_offset_px) {
            return Err(invalid("max_offset_px", self.max_offset_px, "1..=256 px"));
        }
        if self.max_disparity > 4096 {
            return Err(invalid("max_disparity", self.max_disparity, "0..=4096 px"));
        }
        if !(self.tolerance_px > 0.0 && self.tolerance_px.is_finite()) {
            return Err(invalid(
                "tolerance_px",
                self.tolerance_px,
                "a finite value > 0 px",
            ));
        }
        if !(8..=256).contains(&self.cell) {
            return Err(invalid("cell", self.cell, "8..=256 px"));
        }
        Ok(())
    }
}

/// The measured row alignment of a pair.
#[derive(Clone, Debug, PartialEq)]
pub struct RowAlignment {
    /// Median vertical offset of the matched patches, px (see the module docs for the sign).
    pub vertical_offset_px: f32,
    /// Robust spread of the offsets about the fitted plane (1.4826 · MAD of the residuals), px.
    pub spread_px: f32,
    /// Largest |offset| of the fitted plane over the four image corners, px.
    pub max_abs_offset_px: f32,
    /// Plane `dy = a + b·x + c·y` (x, y in px of the input) fitted to the inliers.
    pub plane: [f32; 3],
    /// Patches matched uniquely.
    pub samples: usize,
    /// Of those, within `max(3·spread, 0.5 px)` of the plane (the points it was fitted to).
    pub inliers: usize,
    /// The tolerance the verdict used, px.
    pub tolerance_px: f32,
}

impl RowAlignment {
    /// Fewer matched patches than this and the pair is too poor in texture to tell.
    pub const MIN_SAMPLES: usize = 8;

    /// `Some(true)` when the median offset is within the tolerance and the plane's corner
    /// offsets within twice it (an extrapolation, noisier: 50 patches give about ±0.5 px
    /// there), `Some(false)` when not, `None` when there were too few samples to tell.
    #[must_use]
    pub fn is_rectified(&self) -> Option<bool> {
        if self.inliers < Self::MIN_SAMPLES {
            return None;
        }
        Some(
            self.vertical_offset_px.abs() <= self.tolerance_px
                && self.max_abs_offset_px <= 2.0 * self.tolerance_px,
        )
    }

    /// `Ok` unless the pair is measurably not rectified.
    ///
    /// # Errors
    /// [`StereoError::NotRectified`] with the offsets, when [`Self::is_rectified`] is
    /// `Some(false)`.
    pub fn check(&self) -> Result<(), StereoError> {
        if self.is_rectified() == Some(false) {
            return Err(StereoError::NotRectified {
                median_px: self.vertical_offset_px,
                max_px: self.max_abs_offset_px,
                tolerance_px: self.tolerance_px,
                samples: self.samples,
            });
        }
        Ok(())
    }
}

/// Measures the vertical offset between the rows of a pair; owns its scratch images.
///
/// ```
/// use stereotype_stereo::alignment::{RowAlignmentChecker, RowAlignmentParams};
/// use stereotype_core::Image;
/// let t = |x: f64, y: f64| (128.0 + 50.0 * ((x * 0.31).sin() * (y * 0.27).cos()
///     + (x * 0.07 + y * 0.11).sin())) as u8;
/// let l = Image::from_fn(200, 150, |x, y| t(x as f64, y as f64));
/// // The right view 8 px to the left and 3 rows down: not rectified.
/// let r = Image::from_fn(200, 150, |x, y| t(x as f64 + 8.0, y as f64 - 3.0));
/// let mut chk = RowAlignmentChecker::new(RowAlignmentParams::default())?;
/// let a = chk.measure(&l.view(), &r.view())?;
/// assert!((a.vertical_offset_px - 3.0).abs() < 0.5);
/// assert!(a.check().is_err());
/// # Ok::<(), stereotype_stereo::StereoError>(())
/// ```
#[derive(Debug)]
pub struct RowAlignmentChecker {
    params: RowAlignmentParams,
    l: Vec<i32>,
    r: Vec<i32>,
    ii: Vec<i64>,
    rii: Vec<i64>,
    score: Vec<f32>,
    cost: Vec<u32>,
}

/// Patch radius (9×9 patches).
const PR: usize = 4;

impl RowAlignmentChecker {
    /// A checker for `params`.
    ///
    /// # Errors
    /// The parameters do not validate.
    pub fn new(params: RowAlignmentParams) -> Result<Self, StereoError> {
        params.validate()?;
        Ok(Self {
            params,
            l: Vec::new(),
            r: Vec::new(),
            ii: Vec::new(),
            rii: Vec::new(),
            score: Vec::new(),
            cost: Vec::new(),
        })
    }

    /// Measures the row alignment of a grey pair.
    ///
    /// # Errors
    /// The images differ in size.
    pub fn measure(
        &mut self,
        left: &ImageView<'_, u8>,
        right: &ImageView<'_, u8>,
    ) -> Result<RowAlignment, StereoError> {
        if left.size() != right.size() {
            return Err(StereoError::SizeMismatch {
                what: "left/right images",
                left: left.size(),
                right: right.size(),
            });
        }
        let p = self.params;
        let (w0, h0) = (left.width(), left.height());
        let s = w0.div_ceil(640).max(1);
        let (w, h) = (w0 / s, h0 / s);
        downsample(left, s, w, h, &mut self.l);
        downsample(right, s, w, h, &mut self.r);
        let ry = (p.max_offset_px as usize).div_ceil(s).max(2);
        let maxd = if p.max_disparity == 0 {
            w / 4
        } else {
            (p.max_disparity as usize).div_ceil(s)
        };
        let mut found: Vec<(f32, f32, f32)> = Vec::new();
        if w > 2 * PR + 4 && h > 2 * PR + 2 * ry + 4 {
            shi_tomasi(&self.l, w, h, &mut self.ii, &mut self.score);
            integral(&self.r, w, h, &mut self.rii);
            let cell = p.cell as usize;
            // A patch must be textured: λmin per pixel ≥ 16 (grey levels² of gradient).
            let floor = 16.0 * ((2 * PR + 1) * (2 * PR + 1)) as f32;
            for cy in (PR + ry + 1..h - PR - ry - 1).step_by(cell) {
                for cx in (PR + 1..w - PR - 1).step_by(cell) {
                    let (mut best, mut at) = (floor, None);
                    for y in cy..(cy + cell).min(h - PR - ry - 1) {
                        for x in cx..(cx + cell).min(w - PR - 1) {
                            let v = self.score[y * w + x];
                            if v > best {
                                (best, at) = (v, Some((x, y)));
                            }
                        }
                    }
                    if let Some((x, y)) = at
                        && let Some(dy) = match_patch(
                            &self.l,
                            &self.r,
                            &self.rii,
                            w,
                            x,
                            y,
                            ry,
                            maxd,
                            &mut self.cost,
                        )
                    {
                        let c = |v: usize| ((v * s) as f32) + (s as f32 - 1.0) / 2.0;
                        found.push((c(x), c(y), dy * s as f32));
                    }
                }
            }
        }
        Ok(summarise(&found, w0, h0, p.tolerance_px))
    }
}

/// `s`×`s` box average of `src` into `dst` (`w`×`h`, the whole blocks only).
fn downsample(src: &ImageView<'_, u8>, s: usize, w: usize, h: usize, dst: &mut Vec<i32>) {
    dst.clear();
    dst.resize(w * h, 0);
    for y in 0..h {
        for dy in 0..s {
            let row = src.row(y * s + dy);
            for x in 0..w {
                let v: i32 = row[x * s..x * s + s].iter().map(|&v| i32::from(v)).sum();
                dst[y * w + x] += v;
            }
        }
    }
    let n = (s * s) as i32;
    for v in dst.iter_mut() {
        *v = (*v + n / 2) / n;
    }
}

/// Smallest eigenvalue of the 9×9 structure tensor (central differences) at every pixel, 0 on
/// the border.
fn shi_tomasi(img: &[i32], w: usize, h: usize, ii: &mut Vec<i64>, score: &mut Vec<f32>) {
    let w1 = w + 1;
    ii.clear();
    ii.resize(3 * w1 * (h + 1), 0);
    let at = |x: usize, y: usize| img[y * w + x];
    for y in 0..h {
        let mut run = [0i64; 3];
        for x in 0..w {
            let (gx, gy) = if x > 0 && x + 1 < w && y > 0 && y + 1 < h {
                (
                    i64::from(at(x + 1, y) - at(x - 1, y)),
                    i64::from(at(x, y + 1) - at(x, y - 1)),
                )
            } else {
                (0, 0)
            };
            for (k, v) in [gx * gx, gy * gy, gx * gy].into_iter().enumerate() {
                run[k] += v;
                let o = k * w1 * (h + 1);
                ii[o + (y + 1) * w1 + x + 1] = ii[o + y * w1 + x + 1] + run[k];
            }
        }
    }
    score.clear();
    score.resize(w * h, 0.0);
    for y in PR + 1..h.saturating_sub(PR + 1) {
        for x in PR + 1..w.saturating_sub(PR + 1) {
            let (x0, x1, y0, y1) = (x - PR, x + PR + 1, y - PR, y + PR + 1);
            let sum = |k: usize| {
                let o = k * w1 * (h + 1);
                (ii[o + y1 * w1 + x1] - ii[o + y0 * w1 + x1] - ii[o + y1 * w1 + x0]
                    + ii[o + y0 * w1 + x0]) as f64
            };
            let (a, b, c) = (sum(0), sum(1), sum(2));
            let l = (a + b) / 2.0 - (((a - b) / 2.0).powi(2) + c * c).sqrt();
            score[y * w + x] = (l / 4.0) as f32;
        }
    }
}

/// Zero-mean SAD search of the left patch at `(x, y)` over `|dy| ≤ ry`, `d ∈ −2..=maxd`; the
/// sub-pixel vertical offset of a unique, interior minimum. `rii` is the integral image of `r`
/// (`(w + 1)·(h + 1)`). Costs are `Σ |N·(l − r) − (Σl − Σr)|` (`N` times the zero-mean SAD).
#[allow(clippy::too_many_arguments)]
fn match_patch(
    l: &[i32],
    r: &[i32],
    rii: &[i64],
    w: usize,
    x: usize,
    y: usize,
    ry: usize,
    maxd: usize,
    cost: &mut Vec<u32>,
) -> Option<f32> {
    const S: usize = 2 * PR + 1;
    const N: i32 = (S * S) as i32;
    let w1 = w + 1;
    let mut lp = [[0i32; S]; S];
    let mut ml = 0;
    for (i, row) in lp.iter_mut().enumerate() {
        let src = &l[(y + i - PR) * w + x - PR..][..S];
        for (d, &v) in row.iter_mut().zip(src) {
            *d = v * N;
            ml += v;
        }
    }
    // Candidate right centres xr = x − d inside the image.
    let xr_lo = (x as i64 - maxd as i64).max(PR as i64) as usize;
    let xr_hi = (x + 2).min(w - PR - 1);
    if xr_lo > xr_hi {
        return None;
    }
    let nx = xr_hi - xr_lo + 1;
    let ny = 2 * ry + 1;
    cost.clear();
    cost.resize(nx * ny, u32::MAX);
    for (iy, yy) in (y - ry..=y + ry).enumerate() {
        let (y0, y1) = (yy - PR, yy + PR + 1);
        for (ix, xr) in (xr_lo..=xr_hi).enumerate() {
            let (x0, x1) = (xr - PR, xr + PR + 1);
            let mr = rii[y1 * w1 + x1] - rii[y0 * w1 + x1] - rii[y1 * w1 + x0] + rii[y0 * w1 + x0];
            let dm = ml - mr as i32;
            let mut c = 0u32;
            for (i, lrow) in lp.iter().enumerate() {
                let rrow = &r[(y0 + i) * w + x0..][..S];
                for (&a, &b) in lrow.iter().zip(rrow) {
                    c += (a - b * N - dm).unsigned_abs();
                }
            }
            cost[iy * nx + ix] = c;
        }
    }
    let (bi, &best) = cost.iter().enumerate().min_by_key(|&(_, &c)| c)?;
    let (by, bx) = (bi / nx, bi % nx);
    if by == 0 || by + 1 == ny {
        return None;
    }
    let mut second = u32::MAX;
    for (i, &c) in cost.iter().enumerate() {
        let (iy, ix) = (i / nx, i % nx);
        if iy.abs_diff(by) > 1 || ix.abs_diff(bx) > 1 {
            second = second.min(c);
        }
    }
    if (second as f64) < best as f64 * 1.15 + 1.0 {
        return None;
    }
    let c = |iy: usize| cost[iy * nx + bx] as f32;
    let off = crate::post::parabola_offset(c(by - 1), c(by), c(by + 1));
    Some(by as f32 - ry as f32 + off)
}

/// Integral image (`(w + 1)·(h + 1)`, zero first row and column).
fn integral(img: &[i32], w: usize, h: usize, ii: &mut Vec<i64>) {
    let w1 = w + 1;
    ii.clear();
    ii.resize(w1 * (h + 1), 0);
    for y in 0..h {
        let mut run = 0i64;
        for x in 0..w {
            run += i64::from(img[y * w + x]);
            ii[(y + 1) * w1 + x + 1] = ii[y * w1 + x + 1] + run;
        }
    }
}

fn summarise(found: &[(f32, f32, f32)], w: usize, h: usize, tol: f32) -> RowAlignment {
    let median = |v: &mut Vec<f32>| {
        v.sort_by(f32::total_cmp);
        if v.is_empty() { 0.0 } else { v[v.len() / 2] }
    };
    let mut dys: Vec<f32> = found.iter().map(|f| f.2).collect();
    let med = median(&mut dys);
    // Robust plane: start from the constant median, then twice fit the points within
    // max(3·1.4826·MAD, 0.5 px) of the current plane's residuals and refit.
    let mut plane = [med, 0.0f32, 0.0f32];
    let res = |pl: &[f32; 3], f: &(f32, f32, f32)| f.2 - (pl[0] + pl[1] * f.0 + pl[2] * f.1);
    let mut spread = 0.0;
    let mut inliers = 0;
    for _ in 0..3 {
        let mut dev: Vec<f32> = found.iter().map(|f| res(&plane, f).abs()).collect();
        spread = 1.4826 * median(&mut dev);
        let lim = (3.0 * spread).max(0.5);
        let inl: Vec<&(f32, f32, f32)> = found
            .iter()
            .filter(|f| res(&plane, f).abs() <= lim)
            .collect();
        inliers = inl.len();
        if inl.len() < RowAlignment::MIN_SAMPLES {
            break;
        }
        // Normal equations of dy = a + b·x + c·y, centred for conditioning.
        let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
        let mut m = [[0f64; 3]; 3];
        let mut v = [0f64; 3];
        for f in &inl {
            let row = [1.0, f64::from(f.0) - cx, f64::from(f.1) - cy];
            for i in 0..3 {
                for j in 0..3 {
                    m[i][j] += row[i] * row[j];
                }
                v[i] += row[i] * f64::from(f.2);
            }
        }
        let Some([a, b, c]) = solve3(m, v) else {
            break;
        };
        plane = [(a - b * cx - c * cy) as f32, b as f32, c as f32];
    }
    let at = |x: f32, y: f32| plane[0] + plane[1] * x + plane[2] * y;
    let (wf, hf) = (w as f32 - 1.0, h as f32 - 1.0);
    let max_abs = [(0.0, 0.0), (wf, 0.0), (0.0, hf), (wf, hf)]
        .iter()
        .map(|&(x, y)| at(x, y).abs())
        .fold(0.0f32, f32::max);
    RowAlignment {
        vertical_offset_px: med,
        spread_px: spread,
        max_abs_offset_px: max_abs,
        plane,
        samples: found.len(),
        inliers,
        tolerance_px: tol,
    }
}

/// Cramer's rule; `None` when singular.
fn solve3(m: [[f64; 3]; 3], v: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    if d.abs() < 1e-9 {
        return None;
    }
    let mut out = [0.0; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let mut a = m;
        for i in 0..3 {
            a[i][k] = v[i];
        }
        *o = det(a) / d;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    //! Known offsets: a smooth synthetic texture shifted by exact (dx, dy) (the sub-pixel
    //! estimate of a pure translation is within 0.3 px of the truth), a rotation about the
    //! centre (the plane's corners then have |dy| ≈ (w/2)·sin θ), and the rectified
    //! Middlebury pairs (published rectified to well under a pixel).
    use super::*;
    use stereotype_core::Image;

    fn tex(x: f64, y: f64) -> u8 {
        (128.0
            + 45.0 * ((x * 0.31).sin() * (y * 0.27).cos() + (x * 0.07 + y * 0.11).sin())
            + 20.0 * ((x * 0.9 + y * 0.4).sin()))
        .clamp(0.0, 255.0) as u8
    }

    fn measure(l: &Image<u8>, r: &Image<u8>) -> RowAlignment {
        RowAlignmentChecker::new(RowAlignmentParams::default())
            .unwrap()
            .measure(&l.view(), &r.view())
            .unwrap()
    }

    #[test]
    fn translations_are_measured() {
        let l = Image::from_fn(320, 240, |x, y| tex(x as f64, y as f64));
        for dy in [0.0, 1.5, -4.0, 9.0] {
            let r = Image::from_fn(320, 240, |x, y| tex(x as f64 + 12.0, y as f64 - dy));
            let a = measure(&l, &r);
            assert!(a.inliers >= 20, "{a:?}");
            assert!(
                (a.vertical_offset_px - dy as f32).abs() < 0.3,
                "dy {dy}: {a:?}"
            );
            assert!(
                (a.max_abs_offset_px - (dy as f32).abs()).abs() < 0.5,
                "{a:?}"
            );
            assert_eq!(a.is_rectified(), Some(dy.abs() <= 1.0), "dy {dy}: {a:?}");
        }
    }

    #[test]
    fn rotation_shows_in_the_corners() {
        let (w, h) = (640usize, 480usize);
        let th = 1.0f64.to_radians();
        let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
        let l = Image::from_fn(w, h, |x, y| tex(x as f64, y as f64));
        // Right = left rotated by θ about the centre (plus a 10 px disparity): the row of a
        // feature moves by ≈ (x − cx)·sin θ.
        let r = Image::from_fn(w, h, |x, y| {
            let (u, v) = (x as f64 - cx, y as f64 - cy);
            let (xs, ys) = (u * th.cos() - v * th.sin(), u * th.sin() + v * th.cos());
            tex(xs + cx + 10.0, ys + cy)
        });
        let a = measure(&l, &r);
        // Left (X, Y) is found at right row y with y − Y = −(X − cx − 10)·sin θ + (Y − cy)(cos θ − 1):
        // largest at X = 0.
        let want = ((cx + 10.0) * th.sin() + cy * (1.0 - th.cos())) as f32;
        assert!(a.vertical_offset_px.abs() < 0.5, "{a:?}");
        assert!(
            (a.max_abs_offset_px - want).abs() < 1.0,
            "want {want}: {a:?}"
        );
        assert_eq!(a.is_rectified(), Some(false));
        assert!(a.check().unwrap_err().to_string().contains("not rectified"));
    }

    #[test]
    fn flat_images_cannot_tell_and_sizes_must_match() {
        let l = Image::<u8>::filled(200, 100, 77);
        let a = measure(&l, &l);
        assert_eq!((a.samples, a.is_rectified()), (0, None));
        assert!(a.check().is_ok());
        let mut c = RowAlignmentChecker::new(RowAlignmentParams::default()).unwrap();
        let small = Image::<u8>::new(100, 100);
        assert!(c.measure(&l.view(), &small.view()).is_err());
        assert!(
            RowAlignmentParams {
                cell: 2,
                ..Default::default()
            }
            .validate()
            .unwrap_err()
            .to_string()
            .contains("cell")
        );
    }

    #[test]
    fn middlebury_pairs_are_rectified_and_shifted_ones_are_not()
    -> Result<(), Box<dyn std::error::Error>> {
        for scene in ["middlebury2003/teddy", "middlebury2003/cones"] {
            let Some(dir) = stereotype_testkit::data_dir(&format!("stereo/{scene}"))? else {
                return Ok(());
            };
            let l = stereotype_core::io::read_gray8(dir.join("left.png"))?;
            let r = stereotype_core::io::read_gray8(dir.join("right.png"))?;
            let a = measure(&l, &r);
            assert!(a.inliers >= 50, "{scene}: {a:?}");
            assert_eq!(a.is_rectified(), Some(true), "{scene}: {a:?}");
            // The right view moved down by 3 rows.
            let (w, h) = (r.width(), r.height());
            let shifted = Image::from_fn(w, h, |x, y| *r.get(x, y.saturating_sub(3)).unwrap());
            let a = measure(&l, &shifted);
            assert!((a.vertical_offset_px - 3.0).abs() < 0.5, "{scene}: {a:?}");
            assert_eq!(a.is_rectified(), Some(false), "{scene}: {a:?}");
        }
        Ok(())
    }

    /// The raw (unrectified) OpenCV sample stereo chessboard pairs: OpenCV 5.1 SIFT + ratio
    /// test 0.7 gives median vertical offsets 10.17, 9.91, 10.56, 10.04, 12.30 px for pairs 1,
    /// 3, 6, 9, 12 (`python3`, cv2.SIFT_create, BFMatcher knn 2). Our patches sit elsewhere
    /// on a plane that varies by ~2 px over the image, so agreement within 2.5 px is asked;
    /// the rectified OAK-D pairs of the same shared data must pass.
    #[test]
    fn raw_chessboard_pairs_are_flagged_rectified_oakd_pairs_pass()
    -> Result<(), Box<dyn std::error::Error>> {
        let Some(dir) = stereotype_testkit::data_dir("calib/opencv_stereo_9x6")? else {
            return Ok(());
        };
        for (i, sift) in [
            (1, 10.17f32),
            (3, 9.91),
            (6, 10.56),
            (9, 10.04),
            (12, 12.30),
        ] {
            let l = stereotype_core::io::read_gray8(dir.join(format!("left{i:02}.jpg")))?;
            let r = stereotype_core::io::read_gray8(dir.join(format!("right{i:02}.jpg")))?;
            let a = measure(&l, &r);
            assert!((a.vertical_offset_px - sift).abs() < 2.5, "pair {i}: {a:?}");
            assert_eq!(a.is_rectified(), Some(false), "pair {i}: {a:?}");
            let e = a.check().unwrap_err().to_string();
            assert!(
                e.contains("not rectified") && e.contains("rectify it first"),
                "{e}"
            );
        }
        let Some(dir) = stereotype_testkit::data_dir("stereo_nogt/oakd_stereodemo")? else {
            return Ok(());
        };
        let mut n = 0;
        for scene in ["bedroom_chair", "corridor"] {
            let l = stereotype_core::io::read_gray8(dir.join(scene).join("left.png"))?;
            let r = stereotype_core::io::read_gray8(dir.join(scene).join("right.png"))?;
            let a = measure(&l, &r);
            assert_ne!(a.is_rectified(), Some(false), "{scene}: {a:?}");
            n += usize::from(a.is_rectified() == Some(true));
        }
        assert!(n >= 1, "no OAK-D pair had texture enough to tell");
        Ok(())
    }
}
