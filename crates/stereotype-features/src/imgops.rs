//! Private image operations for the ORB pyramid: bilinear down-scaling and the 7×7 Gaussian
//! (σ = 2) that ORB samples its tests on (OpenCV `orb.cpp`: `resize(INTER_LINEAR_EXACT)` and
//! `GaussianBlur(Size(7, 7), 2, 2, BORDER_REFLECT_101)`).

use rayon::prelude::*;
use stereotype_core::{Image, ImageView};

/// Rows per rayon task in the image operations (fixed, so results do not depend on threads).
const BAND_ROWS: usize = 32;

/// Bilinear resize to `w × h` with OpenCV's pixel-centre convention
/// (`src = (dst + 0.5) · scale − 0.5`, clamped at the borders), 11-bit fixed-point weights.
pub(crate) fn resize_bilinear(src: &ImageView<'_, u8>, w: usize, h: usize) -> Image<u8> {
    let (sw, sh) = (src.width(), src.height());
    let mut out = Image::<u8>::new(w, h);
    if w == 0 || h == 0 || sw == 0 || sh == 0 {
        return out;
    }
    let sx = sw as f64 / w as f64;
    let sy = sh as f64 / h as f64;
    const ONE: i32 = 1 << 11;
    let coef = |d: usize, s: f64, n: usize| -> (usize, usize, i32) {
        let f = ((d as f64 + 0.5) * s - 0.5).max(0.0);
        let i = (f.floor() as usize).min(n - 1);
        let i1 = (i + 1).min(n - 1);
        let a = ((f - i as f64) * f64::from(ONE)).round() as i32;
        (i, i1, a.clamp(0, ONE))
    };
    let xs: Vec<(usize, usize, i32)> = (0..w).map(|x| coef(x, sx, sw)).collect();
    let hpass = |src_row: &[u8], out: &mut [i32]| {
        for (o, &(x0, x1, ax)) in out.iter_mut().zip(&xs) {
            *o = i32::from(src_row[x0]) * (ONE - ax) + i32::from(src_row[x1]) * ax;
        }
    };
    out.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
        // Horizontally interpolated source rows `have.0` in r0 and `have.1` in r1: down-scaled
        // consecutive output rows share source rows, so each is interpolated once per band.
        let mut r0 = vec![0i32; w];
        let mut r1 = vec![0i32; w];
        let mut have = (usize::MAX, usize::MAX);
        for r in 0..band.height() {
            let (i, i1, a) = coef(y0 + r, sy, sh);
            if have.0 != i {
                if have.1 == i {
                    std::mem::swap(&mut r0, &mut r1);
                    have = (have.1, have.0);
                } else {
                    hpass(src.row(i), &mut r0);
                    have.0 = i;
                }
            }
            if have.1 != i1 {
                hpass(src.row(i1), &mut r1);
                have.1 = i1;
            }
            // i32 is exact: r0, r1 ≤ 255·2¹¹ and the weights sum to 2¹¹, so the sum is at
            // most 255·2²² + 2²¹ < 2³¹.
            let row = band.row_mut(r);
            for ((o, &p0), &p1) in row.iter_mut().zip(&r0).zip(&r1) {
                let v = p0 * (ONE - a) + p1 * a;
                *o = ((v + (1 << 21)) >> 22).clamp(0, 255) as u8;
            }
        }
    });
    out
}

/// The `i64` reference of [`resize_bilinear`] (bit-exactness test only).
#[cfg(test)]
fn resize_bilinear_reference(src: &ImageView<'_, u8>, w: usize, h: usize) -> Image<u8> {
    let (sw, sh) = (src.width(), src.height());
    let mut out = Image::<u8>::new(w, h);
    let sx = sw as f64 / w as f64;
    let sy = sh as f64 / h as f64;
    const ONE: i32 = 1 << 11;
    let coef = |d: usize, s: f64, n: usize| -> (usize, usize, i32) {
        let f = ((d as f64 + 0.5) * s - 0.5).max(0.0);
        let i = (f.floor() as usize).min(n - 1);
        let i1 = (i + 1).min(n - 1);
        let a = ((f - i as f64) * f64::from(ONE)).round() as i32;
        (i, i1, a.clamp(0, ONE))
    };
    for y in 0..h {
        let (i, i1, a) = coef(y, sy, sh);
        let (s0, s1) = (src.row(i), src.row(i1));
        let row = out.row_mut(y);
        for (x, o) in row.iter_mut().enumerate() {
            let (x0, x1, ax) = coef(x, sx, sw);
            let r0 = i32::from(s0[x0]) * (ONE - ax) + i32::from(s0[x1]) * ax;
            let r1 = i32::from(s1[x0]) * (ONE - ax) + i32::from(s1[x1]) * ax;
            let v = i64::from(r0) * i64::from(ONE - a) + i64::from(r1) * i64::from(a);
            *o = ((v + (1 << 21)) >> 22).clamp(0, 255) as u8;
        }
    }
    out
}

/// Reflect-101 index (`-1 → 1`, `n → n-2`) for |i| < n.
#[inline]
fn reflect101(i: isize, n: usize) -> usize {
    let n = n as isize;
    if n == 1 {
        return 0;
    }
    let mut i = i;
    if i < 0 {
        i = -i;
    }
    if i >= n {
        i = 2 * n - 2 - i;
    }
    i.clamp(0, n - 1) as usize
}

/// The normalised 1-D Gaussian of `2r+1` taps and standard deviation `sigma`, scaled to sum to
/// 256 (8-bit fixed point, as OpenCV's 8U Gaussian).
fn gaussian_q8(r: usize, sigma: f64) -> Vec<i32> {
    let g: Vec<f64> = (0..=2 * r)
        .map(|i| {
            let x = i as f64 - r as f64;
            (-x * x / (2.0 * sigma * sigma)).exp()
        })
        .collect();
    let s: f64 = g.iter().sum();
    let mut q: Vec<i32> = g.iter().map(|v| (v / s * 256.0).round() as i32).collect();
    // Put the rounding residue on the centre tap so the weights sum to exactly 256.
    let sum: i32 = q.iter().sum();
    q[r] += 256 - sum;
    q
}

/// 7×7 Gaussian blur, σ = 2, reflect-101 borders, separable 8-bit fixed point.
///
/// Both passes accumulate in `u16`: the Q8 weights sum to 256, so a sum is at most
/// `255 · 256 = 65280` and `+ 128` still fits; the results equal the `i32` formulation (kept
/// as [`gaussian7_reference`] for the test) while the loops vectorise twice as wide.
pub(crate) fn gaussian7(src: &ImageView<'_, u8>) -> Image<u8> {
    const R: usize = 3;
    let k: Vec<u16> = gaussian_q8(R, 2.0).iter().map(|&v| v as u16).collect();
    let (w, h) = (src.width(), src.height());
    let mut out = Image::<u8>::new(w, h);
    if w == 0 || h == 0 {
        return out;
    }
    out.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
        let mut tmp = vec![0u16; w];
        let mut acc = vec![0u16; w];
        let mut padded = vec![0u8; w + 2 * R];
        for r in 0..band.height() {
            let y = y0 + r;
            tmp.fill(0);
            for (t, &kk) in k.iter().enumerate() {
                let sr = src.row(reflect101(y as isize + t as isize - R as isize, h));
                for (a, &b) in tmp.iter_mut().zip(sr) {
                    *a += kk * u16::from(b);
                }
            }
            // Vertical pass done (Q8); horizontal pass on the rounded row.
            for (p, &t) in padded[R..R + w].iter_mut().zip(&tmp) {
                *p = ((t + 128) >> 8) as u8;
            }
            for i in 0..R {
                padded[R - 1 - i] = padded[R + reflect101(-(i as isize) - 1, w)];
                padded[w + R + i] = padded[R + reflect101((w + i) as isize, w)];
            }
            acc.fill(128);
            for (t, &kk) in k.iter().enumerate() {
                for (a, &p) in acc.iter_mut().zip(&padded[t..t + w]) {
                    *a += kk * u16::from(p);
                }
            }
            for (o, &a) in band.row_mut(r).iter_mut().zip(&acc) {
                *o = (a >> 8) as u8;
            }
        }
    });
    out
}

/// The `i32` reference of [`gaussian7`] (bit-exactness test only).
#[cfg(test)]
fn gaussian7_reference(src: &ImageView<'_, u8>) -> Image<u8> {
    const R: usize = 3;
    let k = gaussian_q8(R, 2.0);
    let (w, h) = (src.width(), src.height());
    let mut out = Image::<u8>::new(w, h);
    let mut tmp = vec![0i32; w];
    let mut padded = vec![0u8; w + 2 * R];
    for y in 0..h {
        tmp.fill(0);
        for (t, &kk) in k.iter().enumerate() {
            let sr = src.row(reflect101(y as isize + t as isize - R as isize, h));
            for (a, &b) in tmp.iter_mut().zip(sr) {
                *a += kk * i32::from(b);
            }
        }
        for x in 0..w {
            padded[x + R] = ((tmp[x] + 128) >> 8) as u8;
        }
        for i in 0..R {
            padded[R - 1 - i] = padded[R + reflect101(-(i as isize) - 1, w)];
            padded[w + R + i] = padded[R + reflect101((w + i) as isize, w)];
        }
        let row = out.row_mut(y);
        for x in 0..w {
            let mut acc = 0i32;
            for t in 0..=2 * R {
                acc += k[t] * i32::from(padded[x + t]);
            }
            row[x] = ((acc + 128) >> 8) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The `u16` blur equals the `i32` reference bit for bit (textures, saturated images and
    /// widths around the reflect-101 border cases).
    /// The row-cached `i32` resize equals the `i64` reference for the ORB pyramid ratios,
    /// up-scaling and odd sizes, on texture and on all-white input (the largest sums).
    #[test]
    fn resize_is_bit_exact() {
        let tex = stereotype_testkit::textured_gray(640, 96, 5);
        let white = Image::<u8>::filled(123, 77, 255);
        for (img, sizes) in [
            (
                &tex,
                vec![
                    (533, 80),
                    (444, 67),
                    (320, 48),
                    (641, 97),
                    (1000, 150),
                    (7, 3),
                ],
            ),
            (&white, vec![(102, 64), (85, 53), (200, 150)]),
        ] {
            for (w, h) in sizes {
                assert_eq!(
                    resize_bilinear(&img.view(), w, h),
                    resize_bilinear_reference(&img.view(), w, h),
                    "{w}x{h}"
                );
            }
        }
    }

    #[test]
    fn u16_blur_is_bit_exact() {
        for (w, h, seed) in [(7, 7, 1), (33, 20, 2), (101, 45, 3), (640, 40, 4)] {
            let img = stereotype_testkit::textured_gray(w, h, seed);
            assert_eq!(gaussian7(&img.view()), gaussian7_reference(&img.view()));
        }
        let white = Image::<u8>::filled(50, 30, 255);
        assert_eq!(gaussian7(&white.view()), gaussian7_reference(&white.view()));
        let checker = Image::<u8>::from_fn(64, 64, |x, y| if (x + y) % 2 == 0 { 255 } else { 0 });
        assert_eq!(
            gaussian7(&checker.view()),
            gaussian7_reference(&checker.view())
        );
    }

    #[test]
    fn blur_keeps_constant_and_resize_keeps_ramp() {
        let c = Image::<u8>::filled(20, 9, 77);
        let b = gaussian7(&c.view());
        assert!(b.rows().all(|r| r.iter().all(|&v| v == 77)));
        // A horizontal ramp 2x+1 halved: dst x samples src 2x+0.5 → value 4x+2 (±1 rounding).
        let ramp = Image::<u8>::from_fn(40, 4, |x, _| (2 * x + 1) as u8);
        let r = resize_bilinear(&ramp.view(), 20, 2);
        for x in 0..20 {
            let want = 4 * x as i32 + 2;
            assert!(
                (i32::from(r.row(0)[x]) - want).abs() <= 1,
                "{x}: {}",
                r.row(0)[x]
            );
        }
    }
}
