//! Bilinear resize of 8-bit grey images, bit-identical to OpenCV's `cv::resize` with
//! `INTER_LINEAR_EXACT` ([`LinearResizer::resize_exact`], what `CascadeClassifier` uses for its
//! pyramid since OpenCV 4.x) and with `INTER_LINEAR` ([`LinearResizer::resize`]).
//!
//! The cascade detector resizes the image for every pyramid level (OpenCV resizes the image,
//! not the features), so detection parity with OpenCV starts with the exact same pixels.
//!
//! **`INTER_LINEAR_EXACT`** (OpenCV's `resize_bitExact` with `interpolationLinear`): per axis,
//! `f = (d + 0.5)·(1 / (dst / src)) − 0.5` in double, `i = ⌊f⌋`, weights
//! `c₁ = round((f − i)·256)`, `c₀ = 256 − c₁` (8 fractional bits); destination indices with
//! `i < 0` copy the first source pixel/row, those with `i ≥ n − 1` the last. Horizontal values
//! keep 8 fractional bits (`S[i]·c₀ + S[i+1]·c₁`), the vertical pass sums `h₀·c₀ + h₁·c₁`
//! (16 bits) and rounds half up (`+ 2¹⁵ >> 16`); border rows round the horizontal value
//! (`+ 128 >> 8`).
//!
//! **`INTER_LINEAR`** works in 11-bit fixed point:
//!
//! 1. Per destination column `dx`: `fx = (float)((dx + 0.5)·scale_x − 0.5)` with
//!    `scale_x = 1 / (dst_w / src_w)` in double, `sx = ⌊fx⌋`, `fx −= sx`; columns left of the
//!    image clamp to `sx = 0, fx = 0`, columns at or past the last pixel to `sx = w − 1, fx = 0`.
//!    Weights `α = round((1 − fx)·2048), round(fx·2048)` (11 fractional bits, rounding half to
//!    even as `saturate_cast<short>` does).
//! 2. Rows the same way, except that `fy` is *not* reset at the borders: the two source rows
//!    `sy, sy + 1` are clamped into the image and keep their weights.
//! 3. Horizontal pass in exact integers: `h = S[sx]·α₀ + S[sx + 1]·α₁` (22 bits).
//! 4. Vertical pass as OpenCV's SIMD kernel computes it (on x86 it is used for every pixel):
//!    `((h₀ >> 4)·β₀ >> 16) + ((h₁ >> 4)·β₁ >> 16)`, then `(v + 2) >> 2`, saturated to `u8`.
//!
//! Equal sizes copy. Both modes were checked against OpenCV 4.14 on 60 random sizes up and
//! down (0 differing pixels); `tests/resize_opencv.rs` pins recorded OpenCV outputs.

use stereotype_core::{ImageView, ImageViewMut};

const COEF_BITS: u32 = 11;
const COEF_SCALE: f32 = (1 << COEF_BITS) as f32;

/// Fixed-point sampling table along one axis.
#[derive(Clone, Debug, Default)]
struct Axis {
    /// First source index of each destination index (already clamped for columns).
    ofs: Vec<usize>,
    /// Second source index.
    ofs1: Vec<usize>,
    /// The two 11-bit weights.
    w: Vec<[i32; 2]>,
}

/// `saturate_cast<short>(v)`: round half to even, then clamp.
fn sat_i16(v: f32) -> i32 {
    v.round_ties_even().clamp(-32768.0, 32767.0) as i32
}

impl Axis {
    fn build(&mut self, src: usize, dst: usize, clamp_weights: bool) {
        self.ofs.clear();
        self.ofs1.clear();
        self.w.clear();
        let inv_scale = dst as f64 / src as f64;
        let scale = 1.0 / inv_scale;
        let last = src as i64 - 1;
        for d in 0..dst {
            let f = ((d as f64 + 0.5) * scale - 0.5) as f32;
            let mut s = f.floor() as i64;
            let mut f = f - s as f32;
            if clamp_weights {
                if s < 0 {
                    s = 0;
                    f = 0.0;
                }
                if s >= last {
                    s = last;
                    f = 0.0;
                }
            }
            let w0 = sat_i16((1.0 - f) * COEF_SCALE);
            let w1 = sat_i16(f * COEF_SCALE);
            self.ofs.push(s.clamp(0, last) as usize);
            self.ofs1.push((s + 1).clamp(0, last) as usize);
            self.w.push([w0, w1]);
        }
    }
}

/// `INTER_LINEAR_EXACT` sampling table along one axis.
#[derive(Clone, Debug, Default)]
struct ExactAxis {
    ofs: Vec<usize>,
    c: Vec<[u32; 2]>,
    /// Destination indices below this copy source index 0.
    min: usize,
    /// Destination indices from this on copy the last source index.
    max: usize,
}

impl ExactAxis {
    fn build(&mut self, src: usize, dst: usize) {
        self.ofs.clear();
        self.c.clear();
        self.min = 0;
        self.max = dst;
        let scale = 1.0 / (dst as f64 / src as f64);
        for d in 0..dst {
            let f = scale * (d as f64 + 0.5) - 0.5;
            let i = f.floor();
            if i >= 0.0 && src > 1 {
                let i = i as usize;
                if i < src - 1 {
                    let c1 = ((f - i as f64) * 256.0).round_ties_even() as u32;
                    self.ofs.push(i);
                    self.c.push([256 - c1, c1]);
                } else {
                    self.ofs.push(src - 1);
                    self.c.push([256, 0]);
                    self.max = self.max.min(d);
                }
            } else {
                self.min = self.min.max(d + 1);
                self.ofs.push(0);
                self.c.push([256, 0]);
            }
        }
        self.min = self.min.min(self.max);
    }
}

/// Bilinear resizer with reusable tables and row buffers.
#[derive(Clone, Debug, Default)]
pub struct LinearResizer {
    xs: Axis,
    ys: Axis,
    rows: [Vec<i32>; 2],
    row_src: [Option<usize>; 2],
    exs: ExactAxis,
    eys: ExactAxis,
    erows: [Vec<u32>; 2],
}

impl LinearResizer {
    /// A resizer with empty buffers.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Resizes `src` into `dst` (whose size sets the scale), exactly as OpenCV's
    /// `resize(src, dst, dst.size(), 0, 0, INTER_LINEAR)`. An empty source or destination
    /// leaves `dst` unchanged.
    pub fn resize(&mut self, src: &ImageView<'_, u8>, dst: &mut ImageViewMut<'_, u8>) {
        let (sw, sh) = (src.width(), src.height());
        let (dw, dh) = (dst.width(), dst.height());
        if sw == 0 || sh == 0 || dw == 0 || dh == 0 {
            return;
        }
        if sw == dw && sh == dh {
            for y in 0..dh {
                dst.row_mut(y).copy_from_slice(src.row(y));
            }
            return;
        }
        self.xs.build(sw, dw, true);
        self.ys.build(sh, dh, false);
        for r in &mut self.rows {
            r.clear();
            r.resize(dw, 0);
        }
        self.row_src = [None, None];
        for dy in 0..dh {
            let need = [self.ys.ofs[dy], self.ys.ofs1[dy]];
            for (k, &sy) in need.iter().enumerate() {
                if self.row_src[k] == Some(sy) {
                    continue;
                }
                // Reuse the other buffer if it already holds this source row.
                let other = 1 - k;
                if self.row_src[other] == Some(sy) {
                    let (a, b) = self.rows.split_at_mut(1);
                    if k == 0 {
                        a[0].copy_from_slice(&b[0]);
                    } else {
                        b[0].copy_from_slice(&a[0]);
                    }
                } else {
                    hresize(src.row(sy), &self.xs, &mut self.rows[k]);
                }
                self.row_src[k] = Some(sy);
            }
            let [b0, b1] = self.ys.w[dy];
            vresize(&self.rows[0], &self.rows[1], b0, b1, dst.row_mut(dy));
        }
    }
}

impl LinearResizer {
    /// Resizes `src` into `dst` exactly as OpenCV's
    /// `resize(src, dst, dst.size(), 0, 0, INTER_LINEAR_EXACT)`. An empty source or
    /// destination leaves `dst` unchanged.
    pub fn resize_exact(&mut self, src: &ImageView<'_, u8>, dst: &mut ImageViewMut<'_, u8>) {
        let (sw, sh) = (src.width(), src.height());
        let (dw, dh) = (dst.width(), dst.height());
        if sw == 0 || sh == 0 || dw == 0 || dh == 0 {
            return;
        }
        if sw == dw && sh == dh {
            for y in 0..dh {
                dst.row_mut(y).copy_from_slice(src.row(y));
            }
            return;
        }
        self.exs.build(sw, dw);
        self.eys.build(sh, dh);
        for r in &mut self.erows {
            r.clear();
            r.resize(dw, 0);
        }
        let mut held: [Option<usize>; 2] = [None, None];
        for dy in 0..dh {
            let border = dy < self.eys.min || dy >= self.eys.max;
            let sy = if dy < self.eys.min {
                0
            } else {
                self.eys.ofs[dy]
            };
            let need: &[usize] = if border { &[sy][..] } else { &[sy, sy + 1][..] };
            for (k, &row) in need.iter().enumerate() {
                if held[k] != Some(row) {
                    if held[1 - k] == Some(row) {
                        self.erows.swap(0, 1);
                        held.swap(0, 1);
                    } else {
                        hresize_exact(src.row(row), &self.exs, &mut self.erows[k]);
                        held[k] = Some(row);
                    }
                }
            }
            let out = dst.row_mut(dy);
            if border {
                for (o, &h) in out.iter_mut().zip(&self.erows[0]) {
                    *o = ((h + 128) >> 8).min(255) as u8;
                }
            } else {
                let [c0, c1] = self.eys.c[dy];
                for ((o, &a), &b) in out.iter_mut().zip(&self.erows[0]).zip(&self.erows[1]) {
                    *o = ((a * c0 + b * c1 + (1 << 15)) >> 16).min(255) as u8;
                }
            }
        }
    }
}

fn hresize_exact(src: &[u8], xs: &ExactAxis, out: &mut [u32]) {
    let last = u32::from(src[src.len() - 1]) << 8;
    let first = u32::from(src[0]) << 8;
    for (d, o) in out.iter_mut().enumerate() {
        *o = if d < xs.min {
            first
        } else if d >= xs.max {
            last
        } else {
            let i = xs.ofs[d];
            let [c0, c1] = xs.c[d];
            u32::from(src[i]) * c0 + u32::from(src[i + 1]) * c1
        };
    }
}

fn hresize(src: &[u8], xs: &Axis, out: &mut [i32]) {
    for (((o, &s0), &s1), w) in out.iter_mut().zip(&xs.ofs).zip(&xs.ofs1).zip(&xs.w) {
        *o = i32::from(src[s0]) * w[0] + i32::from(src[s1]) * w[1];
    }
}

/// OpenCV's vertical kernel: `v_mul_hi` on 16-bit values pre-shifted by 4, then a rounding
/// shift by 2 with unsigned saturation.
fn vresize(r0: &[i32], r1: &[i32], b0: i32, b1: i32, out: &mut [u8]) {
    for ((o, &a), &b) in out.iter_mut().zip(r0).zip(r1) {
        let a = (a >> 4).clamp(-32768, 32767);
        let b = (b >> 4).clamp(-32768, 32767);
        let v = ((a * b0) >> 16) + ((b * b1) >> 16);
        *o = ((v + 2) >> 2).clamp(0, 255) as u8;
    }
}

/// Convenience wrapper: a new image of `width × height` resized from `src` with
/// `INTER_LINEAR_EXACT`.
#[must_use]
pub fn resize_linear_exact(
    src: &ImageView<'_, u8>,
    width: usize,
    height: usize,
) -> stereotype_core::Image<u8> {
    let mut out = stereotype_core::Image::<u8>::new(width, height);
    LinearResizer::new().resize_exact(src, &mut out.view_mut());
    out
}

/// Convenience wrapper: a new image of `width × height` resized from `src` with
/// `INTER_LINEAR`.
#[must_use]
pub fn resize_linear(
    src: &ImageView<'_, u8>,
    width: usize,
    height: usize,
) -> stereotype_core::Image<u8> {
    let mut out = stereotype_core::Image::<u8>::new(width, height);
    LinearResizer::new().resize(src, &mut out.view_mut());
    out
}

#[cfg(test)]
mod tests {
    //! Analytic checks (constant images stay constant, 2× reduction is the 2×2 mean rounded
    //! half up, equal sizes copy). Parity with recorded OpenCV outputs is in
    //! `tests/resize_opencv.rs`.
    use super::*;
    use stereotype_core::Image;

    #[test]
    fn constant_image_stays_constant() {
        for v in [0u8, 1, 77, 254, 255] {
            let img = Image::<u8>::filled(37, 23, v);
            for (w, h) in [(10, 7), (36, 22), (80, 51), (1, 1)] {
                let out = resize_linear(&img.view(), w, h);
                assert!(out.rows().all(|r| r.iter().all(|&p| p == v)), "{v} {w}x{h}");
            }
        }
    }

    #[test]
    fn halving_is_the_rounded_two_by_two_mean() {
        let img = stereotype_testkit::textured_gray(40, 30, 3);
        let out = resize_linear(&img.view(), 20, 15);
        for y in 0..15 {
            for x in 0..20 {
                let s: u32 = [(0, 0), (1, 0), (0, 1), (1, 1)]
                    .iter()
                    .map(|(dx, dy)| u32::from(*img.get(2 * x + dx, 2 * y + dy).unwrap()))
                    .sum();
                assert_eq!(u32::from(*out.get(x, y).unwrap()), (s + 2) >> 2, "{x},{y}");
            }
        }
    }

    #[test]
    fn equal_size_copies() {
        let img = stereotype_testkit::textured_gray(17, 9, 5);
        assert_eq!(resize_linear(&img.view(), 17, 9), img);
    }
}
