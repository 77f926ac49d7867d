//! Sub-pixel corner refinement: the gradient-orthogonality iteration of OpenCV's
//! `cornerSubPix`.
//!
//! For the true corner `q`, every gradient `g(p)` near it is orthogonal to `p − q` (on flat
//! regions the gradient is zero, on edges through `q` it is orthogonal to the edge). Each
//! iteration solves `Σ w·g gᵀ · q = Σ w·g gᵀ · p` over a `(2·half_win + 1)²` window with
//! Gaussian weights `exp(−(dx/half_win)²)·exp(−(dy/half_win)²)`, sampling the image
//! bilinearly around the current estimate (as `getRectSubPix`, replicated border), and stops
//! after `max_iterations` or when the update moves less than `epsilon_px`.

use nalgebra::Point2;
use stereotype_core::ImageView;

use crate::CalibError;

/// Parameters of [`corner_subpix`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubPixParams {
    /// Half the window side (OpenCV `winSize`, which is also a half size): 11 gives a 23×23
    /// window. OpenCV's calibration samples use (11, 11).
    pub half_win: usize,
    /// Maximum iterations (OpenCV samples: 30).
    pub max_iterations: usize,
    /// Stop when an update moves less than this (pixels; OpenCV samples: 0.01... as `eps`,
    /// compared with the squared move against `eps²`).
    pub epsilon_px: f64,
}

impl Default for SubPixParams {
    fn default() -> Self {
        // The OpenCV calibration sample: cornerSubPix(win (11, 11), zeroZone (−1, −1),
        // TermCriteria(EPS + COUNT, 30, 0.01)).
        Self {
            half_win: 11,
            max_iterations: 30,
            epsilon_px: 0.01,
        }
    }
}

impl SubPixParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), CalibError> {
        if self.half_win == 0 || self.half_win > 64 {
            return Err(CalibError::InvalidParam {
                name: "half_win",
                got: self.half_win.to_string(),
                expected: "1..=64",
            });
        }
        if self.max_iterations == 0 {
            return Err(CalibError::InvalidParam {
                name: "max_iterations",
                got: "0".into(),
                expected: ">= 1",
            });
        }
        if !(self.epsilon_px.is_finite() && self.epsilon_px >= 0.0) {
            return Err(CalibError::InvalidParam {
                name: "epsilon_px",
                got: self.epsilon_px.to_string(),
                expected: "a finite value >= 0",
            });
        }
        Ok(())
    }
}

/// `v.floor()` without the libm call the x86-64 baseline makes of it (no SSE4.1 `roundsd`):
/// exact for |v| < 2⁵², the library call beyond (and for NaN).
#[inline]
fn floor(v: f64) -> f64 {
    if v.abs() < 4.5e15 {
        let t = v as i64 as f64;
        if t > v { t - 1.0 } else { t }
    } else {
        v.floor()
    }
}

/// Bilinear sample with replicated border (`getRectSubPix` semantics).
#[inline]
pub(crate) fn sample(img: &ImageView<'_, u8>, x: f64, y: f64) -> f64 {
    let (w, h) = (img.width() as isize, img.height() as isize);
    let fx = floor(x);
    let fy = floor(y);
    let (ax, ay) = (x - fx, y - fy);
    let (x0, y0) = (fx as isize, fy as isize);
    let cx = |v: isize| v.clamp(0, w - 1) as usize;
    let cy = |v: isize| v.clamp(0, h - 1) as usize;
    let r0 = img.row(cy(y0));
    let r1 = img.row(cy(y0 + 1));
    let (xa, xb) = (cx(x0), cx(x0 + 1));
    let top = f64::from(r0[xa]) * (1.0 - ax) + f64::from(r0[xb]) * ax;
    let bot = f64::from(r1[xa]) * (1.0 - ax) + f64::from(r1[xb]) * ax;
    top * (1.0 - ay) + bot * ay
}

/// The `side × side` patch with `patch[i][j]` = the image at `(c.x + j − hw − 1,
/// c.y + i − hw − 1)`, bilinear with replicated border. Every sample shares `c`'s sub-pixel
/// fraction, so inside the image the weights are computed once (as `getRectSubPix`); near the
/// border each sample goes through [`sample`].
#[inline(always)]
fn fill_patch(img: &ImageView<'_, u8>, c: Point2<f64>, hw: isize, side: usize, patch: &mut [f64]) {
    let (fx, fy) = (floor(c.x), floor(c.y));
    let (ax, ay) = (c.x - fx, c.y - fy);
    let (x0, y0) = (fx as isize - hw - 1, fy as isize - hw - 1);
    let (w, h) = (img.width() as isize, img.height() as isize);
    if x0 >= 0 && y0 >= 0 && x0 + (side as isize) < w && y0 + (side as isize) < h {
        let (x0, y0) = (x0 as usize, y0 as usize);
        let (w00, w01, w10, w11) = (
            (1.0 - ax) * (1.0 - ay),
            ax * (1.0 - ay),
            (1.0 - ax) * ay,
            ax * ay,
        );
        for (i, out) in patch.chunks_exact_mut(side).take(side).enumerate() {
            let r0 = &img.row(y0 + i)[x0..x0 + side + 1];
            let r1 = &img.row(y0 + i + 1)[x0..x0 + side + 1];
            for (j, o) in out.iter_mut().enumerate() {
                *o = w00 * f64::from(r0[j])
                    + w01 * f64::from(r0[j + 1])
                    + w10 * f64::from(r1[j])
                    + w11 * f64::from(r1[j + 1]);
            }
        }
        return;
    }
    for i in 0..side {
        let y = c.y + i as f64 - hw as f64 - 1.0;
        for j in 0..side {
            patch[i * side + j] = sample(img, c.x + j as f64 - hw as f64 - 1.0, y);
        }
    }
}

/// Refines each corner in place; a corner whose iteration leaves the window keeps its input
/// position (as OpenCV).
pub fn corner_subpix(
    img: &ImageView<'_, u8>,
    corners: &mut [Point2<f64>],
    params: &SubPixParams,
) -> Result<(), CalibError> {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected just above.
        return unsafe { corner_subpix_avx2(img, corners, params) };
    }
    corner_subpix_impl(img, corners, params)
}

/// [`corner_subpix_impl`] compiled for AVX2 (no FMA contraction and no reassociation, so the
/// results are bit-identical to the baseline build).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn corner_subpix_avx2(
    img: &ImageView<'_, u8>,
    corners: &mut [Point2<f64>],
    params: &SubPixParams,
) -> Result<(), CalibError> {
    corner_subpix_impl(img, corners, params)
}

#[inline(always)]
fn corner_subpix_impl(
    img: &ImageView<'_, u8>,
    corners: &mut [Point2<f64>],
    params: &SubPixParams,
) -> Result<(), CalibError> {
    params.validate()?;
    if img.width() == 0 || img.height() == 0 {
        return Err(CalibError::InvalidParam {
            name: "image",
            got: "empty".into(),
            expected: "a non-empty image",
        });
    }
    let hw = params.half_win as isize;
    let n = (2 * hw + 1) as usize;
    let mask1: Vec<f64> = (0..n)
        .map(|i| {
            let x = (i as f64 - hw as f64) / hw as f64;
            (-x * x).exp()
        })
        .collect();
    // The 2-D Gaussian weights, mask1[i]·mask1[j] (the same products, computed once).
    let mask: Vec<f64> = (0..n * n).map(|k| mask1[k / n] * mask1[k % n]).collect();
    let side = n + 2;
    let mut patch = vec![0.0f64; side * side];
    let eps2 = params.epsilon_px * params.epsilon_px;
    for c in corners.iter_mut() {
        if !(c.x.is_finite() && c.y.is_finite()) {
            continue;
        }
        let start = *c;
        let mut ci = *c;
        for _ in 0..params.max_iterations {
            // Patch centred on ci: patch[i][j] at (ci.x + j − hw − 1, ci.y + i − hw − 1).
            fill_patch(img, ci, hw, side, &mut patch);
            let (mut a, mut b, mut cc, mut bb1, mut bb2) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for i in 0..n {
                let py = i as f64 - hw as f64;
                for j in 0..n {
                    let px = j as f64 - hw as f64;
                    let m = mask[i * n + j];
                    let tgx = patch[(i + 1) * side + j + 2] - patch[(i + 1) * side + j];
                    let tgy = patch[(i + 2) * side + j + 1] - patch[i * side + j + 1];
                    let gxx = tgx * tgx * m;
                    let gxy = tgx * tgy * m;
                    let gyy = tgy * tgy * m;
                    a += gxx;
                    b += gxy;
                    cc += gyy;
                    bb1 += gxx * px + gxy * py;
                    bb2 += gxy * px + gyy * py;
                }
            }
            let det = a * cc - b * b;
            if det.abs() <= f64::EPSILON * f64::EPSILON {
                break;
            }
            let s = 1.0 / det;
            let next = Point2::new(
                ci.x + cc * s * bb1 - b * s * bb2,
                ci.y - b * s * bb1 + a * s * bb2,
            );
            let err = (next - ci).norm_squared();
            ci = next;
            if ci.x < 0.0 || ci.x >= img.width() as f64 || ci.y < 0.0 || ci.y >= img.height() as f64
            {
                break;
            }
            if err <= eps2 {
                break;
            }
        }
        if (ci.x - start.x).abs() > hw as f64
            || (ci.y - start.y).abs() > hw as f64
            || !ci.x.is_finite()
        {
            ci = start;
        }
        *c = ci;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! A synthetic X-junction rendered with 16× supersampling has its corner at a known
    //! sub-pixel position; area sampling is symmetric about it, so the gradient-orthogonality
    //! fixed point is the true corner up to the anti-aliasing and 8-bit rounding error
    //! plus the bias bilinear resampling gives rotated edges (measured 0.036 px at 0.2 rad):
    //! 0.05 px, iterated to 1e-4 px. Parity with OpenCV on real images is in tests/.
    use super::*;
    use stereotype_core::Image;

    fn xjunction(cx: f64, cy: f64, angle: f64) -> Image<u8> {
        let (s, c) = angle.sin_cos();
        Image::from_fn(64, 64, |x, y| {
            let mut acc = 0.0f64;
            for sy in 0..16 {
                for sx in 0..16 {
                    let px = x as f64 - 0.5 + (sx as f64 + 0.5) / 16.0 - cx;
                    let py = y as f64 - 0.5 + (sy as f64 + 0.5) / 16.0 - cy;
                    let u = c * px + s * py;
                    let v = -s * px + c * py;
                    acc += if (u > 0.0) == (v > 0.0) { 220.0 } else { 30.0 };
                }
            }
            (acc / 256.0).round() as u8
        })
    }

    #[test]
    fn refines_synthetic_corner() {
        for (cx, cy, a) in [(31.3, 30.7, 0.2), (32.45, 33.1, -0.5), (30.0, 31.5, 0.0)] {
            let img = xjunction(cx, cy, a);
            let mut pts = [Point2::new(cx + 1.6, cy - 1.2)];
            let p = SubPixParams {
                half_win: 5,
                max_iterations: 100,
                epsilon_px: 1e-4,
            };
            corner_subpix(&img.view(), &mut pts, &p).unwrap();
            let e = ((pts[0].x - cx).powi(2) + (pts[0].y - cy).powi(2)).sqrt();
            assert!(e < 0.05, "({cx},{cy}) -> {} err {e}", pts[0]);
        }
    }

    #[test]
    fn fast_floor_is_floor() {
        for v in [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.0,
            -1.0,
            2.999,
            -2.999,
            1e15,
            -1e15 - 0.5,
            1e300,
            -1e300,
        ] {
            assert_eq!(floor(v), v.floor(), "{v}");
        }
        assert!(floor(f64::NAN).is_nan());
    }

    #[test]
    fn rejects_bad_params() {
        let img = Image::<u8>::new(8, 8);
        let mut p = [Point2::new(4.0, 4.0)];
        assert!(
            corner_subpix(
                &img.view(),
                &mut p,
                &SubPixParams {
                    half_win: 0,
                    ..Default::default()
                }
            )
            .is_err()
        );
        // A flat image has no gradients: the point stays.
        corner_subpix(&img.view(), &mut p, &SubPixParams::default()).unwrap();
        assert_eq!(p[0], Point2::new(4.0, 4.0));
    }
}
