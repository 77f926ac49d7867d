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
    const ONE: i32 = RESIZE_ONE;
    let coef = |d: usize, s: f64, n: usize| -> (usize, usize, i32) {
        let f = ((d as f64 + 0.5) * s - 0.5).max(0.0);
        let i = (f.floor() as usize).min(n - 1);
        let i1 = (i + 1).min(n - 1);
        let a = ((f - i as f64) * f64::from(ONE)).round() as i32;
        (i, i1, a.clamp(0, ONE))
    };
    let xs: Vec<(usize, usize, i32)> = (0..w).map(|x| coef(x, sx, sw)).collect();
    let simd = crate::have_avx2();
    let xv = HpassTable::new(&xs, sw);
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
                    resize_hpass(simd, src.row(i), &xs, &xv, &mut r0);
                    have.0 = i;
                }
            }
            if have.1 != i1 {
                resize_hpass(simd, src.row(i1), &xs, &xv, &mut r1);
                have.1 = i1;
            }
            resize_vpass(simd, &r0, &r1, a, band.row_mut(r));
        }
    });
    out
}

/// Fixed-point one of the resize weights (11 bits, as OpenCV's `INTER_RESIZE_COEF_BITS`).
const RESIZE_ONE: i32 = 1 << 11;

/// Runs `$body` (integer code only, so the result cannot depend on the instruction set)
/// compiled with AVX2 enabled when `$simd` (the CPU has AVX2, probed by the caller), else as
/// plain code: the same source, auto-vectorised for the wider registers.
macro_rules! dispatch_avx2 {
    ($simd:expr, fn $name:ident($($arg:ident: $ty:ty),*) $body:block) => {{
        #[inline(always)]
        fn body($($arg: $ty),*) $body
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        unsafe fn $name($($arg: $ty),*) {
            body($($arg),*)
        }
        #[cfg(target_arch = "x86_64")]
        if $simd {
            // SAFETY: the caller probed AVX2 support at runtime (crate::have_avx2).
            unsafe { $name($($arg),*) };
            return;
        }
        let _ = $simd;
        body($($arg),*)
    }};
}

/// The horizontal taps in the form the AVX2 pass loads, for the leading groups of 8 output
/// columns whose taps all lie in one 16-byte window of the source row: the window start, a
/// byte shuffle putting `(src[x0], src[x0 + 1])` as an i16 pair in each of 8 i32 lanes, and
/// the weight pairs `(2¹¹ − ax, ax)`. (Down-scaling by 1.2 spans at most 11 bytes per group;
/// groups that do not fit, and the tail, stay scalar.)
struct HpassTable {
    groups: Vec<HpassGroup>,
    /// `max(base) + 16`: the shortest source row the table may be used on.
    need: usize,
}

struct HpassGroup {
    base: usize,
    shuf: [u8; 32],
    wts: [i32; 8],
}

impl HpassTable {
    fn new(xs: &[(usize, usize, i32)], sw: usize) -> Self {
        let mut groups = Vec::with_capacity(xs.len() / 8);
        for g in xs.chunks_exact(8) {
            let base = g[0].0;
            let fits = base + 16 <= sw
                && g.iter()
                    .all(|&(x0, x1, _)| x0 >= base && x1 == x0 + 1 && x1 - base < 16);
            if !fits {
                break;
            }
            let mut shuf = [0x80u8; 32];
            let mut wts = [0i32; 8];
            for (k, &(x0, _, ax)) in g.iter().enumerate() {
                // Lanes 0–3 shuffle from the low copy of the window, 4–7 from the high copy:
                // the same 16 bytes, so the offsets are the same.
                shuf[4 * k] = (x0 - base) as u8;
                shuf[4 * k + 2] = (x0 + 1 - base) as u8;
                wts[k] = ((RESIZE_ONE - ax) & 0xFFFF) | (ax << 16);
            }
            groups.push(HpassGroup { base, shuf, wts });
        }
        Self {
            need: groups.iter().map(|g| g.base + 16).max().unwrap_or(0),
            groups,
        }
    }
}

/// One source row interpolated horizontally at the columns `xs` (Q11).
fn resize_hpass(
    simd: bool,
    src_row: &[u8],
    xs: &[(usize, usize, i32)],
    xv: &HpassTable,
    out: &mut [i32],
) {
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if simd {
        // SAFETY: AVX2 support was probed at runtime (crate::have_avx2).
        done = unsafe { resize_hpass_avx2(src_row, xv, out) };
    }
    let _ = (simd, xv);
    for (o, &(x0, x1, ax)) in out.iter_mut().zip(xs).skip(done) {
        *o = i32::from(src_row[x0]) * (RESIZE_ONE - ax) + i32::from(src_row[x1]) * ax;
    }
}

/// AVX2 horizontal pass over the table's groups, 8 columns each: one 16-byte load of the
/// group's window (copied to both halves), a byte shuffle that widens `src[x0]`, `src[x0 + 1]`
/// to an i16 pair per lane, and `madd` with the weight pair gives `src[x0]·(2¹¹ − ax) +
/// src[x0 + 1]·ax`, the scalar value (the products and their sum fit i32). Returns how many
/// leading columns it wrote; the caller does the rest. No gathers: they are slow on CPUs
/// with the gather-data-sampling mitigation.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn resize_hpass_avx2(src_row: &[u8], xv: &HpassTable, out: &mut [i32]) -> usize {
    use std::arch::x86_64::*;
    if src_row.len() < xv.need {
        return 0;
    }
    let mut done = 0;
    for (g, o) in xv.groups.iter().zip(out.chunks_exact_mut(8)) {
        // SAFETY: g.base + 16 <= need <= src_row.len() (checked above), so the 16-byte load is
        // inside the row; `shuf`, `wts` and `o` are 32 bytes each.
        unsafe {
            let win = _mm_loadu_si128(src_row.as_ptr().add(g.base) as *const __m128i);
            let win = _mm256_broadcastsi128_si256(win);
            let sh = _mm256_loadu_si256(g.shuf.as_ptr() as *const __m256i);
            let wt = _mm256_loadu_si256(g.wts.as_ptr() as *const __m256i);
            let px = _mm256_shuffle_epi8(win, sh);
            _mm256_storeu_si256(o.as_mut_ptr() as *mut __m256i, _mm256_madd_epi16(px, wt));
        }
        done += 8;
    }
    done
}

/// The vertical interpolation of two horizontally interpolated rows with weight `a` (Q11).
fn resize_vpass(simd: bool, r0: &[i32], r1: &[i32], a: i32, out: &mut [u8]) {
    dispatch_avx2!(
        simd,
        fn vpass_avx2(r0: &[i32], r1: &[i32], a: i32, out: &mut [u8]) {
            // i32 is exact: r0, r1 ≤ 255·2¹¹ and the weights sum to 2¹¹, so the sum is at most
            // 255·2²² + 2²¹ < 2³¹.
            for ((o, &p0), &p1) in out.iter_mut().zip(r0).zip(r1) {
                let v = p0 * (RESIZE_ONE - a) + p1 * a;
                *o = ((v + (1 << 21)) >> 22).clamp(0, 255) as u8;
            }
        }
    )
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
    let k = gaussian7_taps();
    let (w, h) = (src.width(), src.height());
    let mut out = Image::<u8>::new(w, h);
    if w == 0 || h == 0 {
        return out;
    }
    let simd = crate::have_avx2();
    out.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
        let mut padded = vec![0u8; w + 2 * R];
        for r in 0..band.height() {
            let y = y0 + r;
            let rows: [&[u8]; 7] = std::array::from_fn(|t| {
                src.row(reflect101(y as isize + t as isize - R as isize, h))
            });
            // Vertical pass, rounded to u8 (Q8), into the middle of the padded row.
            blur_vpass(simd, &rows, &k, &mut padded[R..R + w]);
            for i in 0..R {
                padded[R - 1 - i] = padded[R + reflect101(-(i as isize) - 1, w)];
                padded[w + R + i] = padded[R + reflect101((w + i) as isize, w)];
            }
            blur_hpass(simd, &padded, &k, band.row_mut(r));
        }
    });
    out
}

/// [`gaussian7`] of `src` restricted to the rectangle `r`: pixel `(x, y)` of the result is pixel
/// `(r.x + x, r.y + y)` of `gaussian7(src)`, bit for bit (the same passes on the same source
/// pixels). `None` unless `r` is non-empty and at least 3 px inside every border of `src`, so
/// that no tap needs reflecting.
pub(crate) fn gaussian7_region(
    src: &ImageView<'_, u8>,
    r: stereotype_core::Rect,
) -> Option<Image<u8>> {
    const R: usize = 3;
    let (w, h) = (src.width(), src.height());
    if r.width == 0
        || r.height == 0
        || r.x < R
        || r.y < R
        || r.x + r.width + R > w
        || r.y + r.height + R > h
    {
        return None;
    }
    let k = gaussian7_taps();
    let mut out = Image::<u8>::new(r.width, r.height);
    let simd = crate::have_avx2();
    let (c0, c1) = (r.x - R, r.x + r.width + R);
    out.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
        let mut padded = vec![0u8; c1 - c0];
        for rr in 0..band.height() {
            let y = r.y + y0 + rr;
            let rows: [&[u8]; 7] = std::array::from_fn(|t| &src.row(y + t - R)[c0..c1]);
            blur_vpass(simd, &rows, &k, &mut padded);
            blur_hpass(simd, &padded, &k, band.row_mut(rr));
        }
    });
    Some(out)
}

/// The 7 Q8 taps of [`gaussian7`] (σ = 2).
fn gaussian7_taps() -> [u16; 7] {
    let kv = gaussian_q8(3, 2.0);
    let k: [u16; 7] = std::array::from_fn(|i| kv[i] as u16);
    // The kernel is symmetric (a symmetric Gaussian, rounded, residue on the centre), so the
    // passes add mirrored taps before multiplying: the same integer sums.
    debug_assert!((0..7).all(|i| k[i] == k[6 - i]));
    k
}

/// Vertical 7-tap pass of [`gaussian7`]: `out = (Σ k[t]·rows[t] + 128) >> 8`, the sum in u16
/// (see there for the bound), mirrored taps added first (`k` is symmetric).
fn blur_vpass(simd: bool, rows: &[&[u8]; 7], k: &[u16; 7], out: &mut [u8]) {
    dispatch_avx2!(
        simd,
        fn vpass_avx2(rows: &[&[u8]; 7], k: &[u16; 7], out: &mut [u8]) {
            let w = out.len();
            let r: [&[u8]; 7] = std::array::from_fn(|t| &rows[t][..w]);
            for (x, o) in out.iter_mut().enumerate() {
                let p = |t: usize| u16::from(r[t][x]);
                let s = (p(0) + p(6)) * k[0]
                    + (p(1) + p(5)) * k[1]
                    + (p(2) + p(4)) * k[2]
                    + p(3) * k[3];
                *o = ((s + 128) >> 8) as u8;
            }
        }
    )
}

/// Horizontal 7-tap pass of [`gaussian7`] on the border-padded row, rounded to u8.
fn blur_hpass(simd: bool, padded: &[u8], k: &[u16; 7], out: &mut [u8]) {
    dispatch_avx2!(
        simd,
        fn hpass_avx2(padded: &[u8], k: &[u16; 7], out: &mut [u8]) {
            let w = out.len();
            let q: [&[u8]; 7] = std::array::from_fn(|t| &padded[t..t + w]);
            for (x, o) in out.iter_mut().enumerate() {
                let p = |t: usize| u16::from(q[t][x]);
                let s = (p(0) + p(6)) * k[0]
                    + (p(1) + p(5)) * k[1]
                    + (p(2) + p(4)) * k[2]
                    + p(3) * k[3];
                *o = ((s + 128) >> 8) as u8;
            }
        }
    )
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
                    (150, 30),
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

    /// The region blur equals the crop of the full blur, and declines rectangles that need
    /// reflection.
    #[test]
    fn region_blur_is_the_crop_of_the_full_blur() {
        let img = stereotype_testkit::textured_gray(97, 61, 8);
        let full = gaussian7(&img.view());
        let rect = |x, y, width, height| stereotype_core::Rect {
            x,
            y,
            width,
            height,
        };
        for r in [
            rect(3, 3, 91, 55),
            rect(10, 5, 40, 30),
            rect(50, 20, 1, 1),
            rect(17, 40, 77, 18),
        ] {
            let got = gaussian7_region(&img.view(), r).expect("inside");
            for y in 0..r.height {
                assert_eq!(
                    got.row(y),
                    &full.row(r.y + y)[r.x..r.x + r.width],
                    "{r:?} row {y}"
                );
            }
        }
        for r in [
            rect(2, 3, 10, 10),
            rect(3, 2, 10, 10),
            rect(3, 3, 92, 10),
            rect(3, 3, 10, 56),
            rect(5, 5, 0, 3),
        ] {
            assert!(gaussian7_region(&img.view(), r).is_none(), "{r:?}");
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
