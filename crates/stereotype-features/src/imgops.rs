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
    out.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
        let mut r0 = vec![0i32; w];
        let mut r1 = vec![0i32; w];
        for r in 0..band.height() {
            let (i, i1, a) = coef(y0 + r, sy, sh);
            let (s0, s1) = (src.row(i), src.row(i1));
            for (k, &(x0, x1, ax)) in xs.iter().enumerate() {
                r0[k] = i32::from(s0[x0]) * (ONE - ax) + i32::from(s0[x1]) * ax;
                r1[k] = i32::from(s1[x0]) * (ONE - ax) + i32::from(s1[x1]) * ax;
            }
            let row = band.row_mut(r);
            for k in 0..w {
                let v = i64::from(r0[k]) * i64::from(ONE - a) + i64::from(r1[k]) * i64::from(a);
                row[k] = ((v + (1 << 21)) >> 22).clamp(0, 255) as u8;
            }
        }
    });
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
pub(crate) fn gaussian7(src: &ImageView<'_, u8>) -> Image<u8> {
    const R: usize = 3;
    let k = gaussian_q8(R, 2.0);
    let (w, h) = (src.width(), src.height());
    let mut out = Image::<u8>::new(w, h);
    if w == 0 || h == 0 {
        return out;
    }
    out.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
        let mut tmp = vec![0i32; w];
        let mut padded = vec![0u8; w + 2 * R];
        for r in 0..band.height() {
            let y = y0 + r;
            tmp.fill(0);
            for (t, &kk) in k.iter().enumerate() {
                let sr = src.row(reflect101(y as isize + t as isize - R as isize, h));
                for (a, &b) in tmp.iter_mut().zip(sr) {
                    *a += kk * i32::from(b);
                }
            }
            // Vertical pass done (Q8); horizontal pass on the rounded row.
            for x in 0..w {
                padded[x + R] = ((tmp[x] + 128) >> 8) as u8;
            }
            for i in 0..R {
                padded[R - 1 - i] = padded[R + reflect101(-(i as isize) - 1, w)];
                padded[w + R + i] = padded[R + reflect101((w + i) as isize, w)];
            }
            let row = band.row_mut(r);
            for x in 0..w {
                let p = &padded[x..x + 2 * R + 1];
                let mut acc = 0i32;
                for t in 0..=2 * R {
                    acc += k[t] * i32::from(p[t]);
                }
                row[x] = ((acc + 128) >> 8) as u8;
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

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
