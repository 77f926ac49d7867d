//! FAST-9 row kernels: the scalar reference and an AVX2 fast path that must agree with it
//! bit for bit (tested below and in `tests/fast_opencv.rs`).
//!
//! A row kernel gets the seven rows `y-3 ..= y+3` (each exactly `width` long) and writes the
//! FAST score of every pixel `x` in `3 .. width-3` into `out[x]` (0 where the pixel is not a
//! corner). The score is OpenCV's `cornerScore<16>`: the largest threshold at which the pixel is
//! still a corner, i.e. `max over the 16 arcs of 9 contiguous circle pixels of
//! min |centre - p|` minus one (strict comparisons, as `cv::FAST`).

/// Bresenham circle of radius 3 as `(dx, dy)`, in the cyclic order of OpenCV's `offsets16`.
pub(crate) const CIRCLE: [(i32, i32); 16] = [
    (0, 3),
    (1, 3),
    (2, 2),
    (3, 1),
    (3, 0),
    (3, -1),
    (2, -2),
    (1, -3),
    (0, -3),
    (-1, -3),
    (-2, -2),
    (-3, -1),
    (-3, 0),
    (-3, 1),
    (-2, 2),
    (-1, 3),
];

/// Largest over the 16 cyclic arcs of 9 of the minimum of `d` on the arc.
#[inline]
fn best_arc_min(d: &[i16; 16]) -> i16 {
    let mut m2 = [0i16; 16];
    for i in 0..16 {
        m2[i] = d[i].min(d[(i + 1) & 15]);
    }
    let mut m4 = [0i16; 16];
    for i in 0..16 {
        m4[i] = m2[i].min(m2[(i + 2) & 15]);
    }
    let mut best = i16::MIN;
    for i in 0..16 {
        let m8 = m4[i].min(m4[(i + 4) & 15]);
        best = best.max(m8.min(d[(i + 8) & 15]));
    }
    best
}

/// The FAST score of the pixel at column `x` of the middle row, or 0 when it is not a corner at
/// `threshold`. `rows[3]` is the centre row. Requires `3 <= x < width - 3`.
#[inline]
pub(crate) fn score_at(rows: &[&[u8]; 7], x: usize, threshold: u8) -> u8 {
    let v = i16::from(rows[3][x]);
    let mut d = [0i16; 16];
    for (k, &(dx, dy)) in CIRCLE.iter().enumerate() {
        let xx = (x as i32 + dx) as usize;
        d[k] = v - i16::from(rows[(3 + dy) as usize][xx]);
    }
    let a = best_arc_min(&d);
    let mut nd = [0i16; 16];
    for k in 0..16 {
        nd[k] = -d[k];
    }
    let b = best_arc_min(&nd);
    let s = a.max(b) - 1;
    if s >= i16::from(threshold) {
        s as u8
    } else {
        0
    }
}

/// Scalar reference: scores for one row. A quick test on the four compass pixels rejects most
/// pixels (an arc of 9 contains one of {0, 8} and one of {4, 12}).
pub(crate) fn score_row_scalar(rows: &[&[u8]; 7], threshold: u8, out: &mut [u8]) {
    let w = rows[3].len();
    out[..w].fill(0);
    if w < 7 {
        return;
    }
    let t = i16::from(threshold);
    let (up3, dn3, c) = (rows[0], rows[6], rows[3]);
    for x in 3..w - 3 {
        let v = i16::from(c[x]);
        let p0 = i16::from(dn3[x]);
        let p8 = i16::from(up3[x]);
        let p4 = i16::from(c[x + 3]);
        let p12 = i16::from(c[x - 3]);
        let br = |p: i16| p > v + t;
        let dk = |p: i16| p < v - t;
        let bright = (br(p0) || br(p8)) && (br(p4) || br(p12));
        let dark = (dk(p0) || dk(p8)) && (dk(p4) || dk(p12));
        if bright || dark {
            out[x] = score_at(rows, x, threshold);
        }
    }
}

/// AVX2 fast path: 32 pixels per step, the score computed in the vector lanes.
///
/// With saturating differences `b_k = (p_k − v)⁺` and `d_k = (v − p_k)⁺` (u8), the largest
/// arc minimum of `b` is `max(a, 0)` where `a` is [`best_arc_min`] of `v − p` negated, and
/// likewise for `d`, so `m = max(arcmin(b), arcmin(d)) = max(a, b, 0)`. The pixel is a corner
/// iff `m − 1 ≥ t` (an arc of 9 all brighter than `v + t` means its minimum difference is
/// `≥ t + 1`), and then its score is `m − 1`, exactly [`score_at`]'s value; `m ≤ 255`
/// fits a byte. Arc minima use the doubling `min₂ → min₄ → min₈ → min₉` on lane vectors. A
/// quick test on the four compass pixels skips vectors without candidates.
///
/// # Safety
/// The CPU must support AVX2 (probed by the caller).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn score_row_avx2(rows: &[&[u8]; 7], threshold: u8, out: &mut [u8]) {
    use std::arch::x86_64::*;
    let w = rows[3].len();
    out[..w].fill(0);
    if w < 7 {
        return;
    }
    for r in rows.iter() {
        debug_assert_eq!(r.len(), w);
    }
    let tv = _mm256_set1_epi8(threshold as i8);
    let one = _mm256_set1_epi8(1);
    let zero = _mm256_setzero_si256();
    /// Per-lane maximum over the 16 arcs of 9 of the arc minimum of `x`.
    #[inline(always)]
    fn best_arc(x: &[__m256i; 16]) -> __m256i {
        // SAFETY (of the intrinsics): only reached from the AVX2 function below.
        unsafe {
            let mut m2 = [_mm256_setzero_si256(); 16];
            for i in 0..16 {
                m2[i] = _mm256_min_epu8(x[i], x[(i + 1) & 15]);
            }
            let mut m4 = [_mm256_setzero_si256(); 16];
            for i in 0..16 {
                m4[i] = _mm256_min_epu8(m2[i], m2[(i + 2) & 15]);
            }
            let mut best = _mm256_setzero_si256();
            for i in 0..16 {
                let m8 = _mm256_min_epu8(m4[i], m4[(i + 4) & 15]);
                best = _mm256_max_epu8(best, _mm256_min_epu8(m8, x[(i + 8) & 15]));
            }
            best
        }
    }
    let mut x = 3usize;
    // Loads read columns x-3 ..= x+31+3, so x + 35 <= w. The last vector is moved left to end
    // at column w - 4 (it overlaps the previous one and rewrites the same scores) instead of
    // leaving up to 31 pixels to the scalar tail.
    loop {
        if x + 35 > w {
            if w >= 38 && x < w - 3 {
                x = w - 35;
            } else {
                break;
            }
        }
        // SAFETY: every load reads 32 bytes starting at column x + dx with -3 <= dx <= 3, and
        // x - 3 >= 0 and x + 3 + 32 <= w = row length, so all bytes are inside the row slice;
        // the store writes out[x .. x + 32] with x + 32 <= w <= out.len() (checked by the
        // slice `out[..w]` above).
        unsafe {
            let ld = |r: usize, dx: i32| {
                _mm256_loadu_si256(rows[r].as_ptr().add((x as i32 + dx) as usize) as *const __m256i)
            };
            let v = ld(3, 0);
            // Quick reject: an arc of 9 contains one of {0, 8} and one of {4, 12}; a lane
            // is a candidate when those differences exceed t on one side.
            let gt_t = |d: __m256i| {
                // d > t  ⇔  (d − t)⁺ ≠ 0.
                _mm256_xor_si256(
                    _mm256_cmpeq_epi8(_mm256_subs_epu8(d, tv), zero),
                    _mm256_set1_epi8(-1),
                )
            };
            let compass = [0usize, 4, 8, 12].map(|k| {
                let (dx, dy) = CIRCLE[k];
                ld((3 + dy) as usize, dx)
            });
            let cb = compass.map(|p| gt_t(_mm256_subs_epu8(p, v)));
            let cd = compass.map(|p| gt_t(_mm256_subs_epu8(v, p)));
            let cand_b =
                _mm256_and_si256(_mm256_or_si256(cb[0], cb[2]), _mm256_or_si256(cb[1], cb[3]));
            let cand_d =
                _mm256_and_si256(_mm256_or_si256(cd[0], cd[2]), _mm256_or_si256(cd[1], cd[3]));
            if _mm256_movemask_epi8(_mm256_or_si256(cand_b, cand_d)) != 0 {
                let mut b = [zero; 16];
                let mut d = [zero; 16];
                for (k, &(dx, dy)) in CIRCLE.iter().enumerate() {
                    let p = ld((3 + dy) as usize, dx);
                    b[k] = _mm256_subs_epu8(p, v);
                    d[k] = _mm256_subs_epu8(v, p);
                }
                // Second test: an arc of 9 contains one pixel of every opposite pair
                // (k, k + 8), so a bright corner has b > t on one of each pair. `reject` lanes
                // have a pair with both ≤ t; when every lane is rejected on one side, that
                // side's arc minimum is ≤ t everywhere and cannot change the corner decision
                // or the score (see above), so it is skipped.
                let le_t = |x: __m256i| _mm256_cmpeq_epi8(_mm256_subs_epu8(x, tv), zero);
                let (mut rej_b, mut rej_d) = (zero, zero);
                for k in 0..8 {
                    rej_b = _mm256_or_si256(rej_b, _mm256_and_si256(le_t(b[k]), le_t(b[k + 8])));
                    rej_d = _mm256_or_si256(rej_d, _mm256_and_si256(le_t(d[k]), le_t(d[k + 8])));
                }
                let any_b = _mm256_movemask_epi8(rej_b) != -1;
                let any_d = _mm256_movemask_epi8(rej_d) != -1;
                if any_b || any_d {
                    let mb = if any_b { best_arc(&b) } else { zero };
                    let md = if any_d { best_arc(&d) } else { zero };
                    let m = _mm256_max_epu8(mb, md);
                    let s = _mm256_subs_epu8(m, one);
                    // Corner iff s >= t  ⇔  (t − s)⁺ = 0.
                    let corner = _mm256_cmpeq_epi8(_mm256_subs_epu8(tv, s), zero);
                    // m = 0 gives s = 0, a corner only at t = 0; score_at requires m − 1 ≥ t
                    // with m − 1 = −1 there, so exclude m = 0.
                    let nonzero =
                        _mm256_xor_si256(_mm256_cmpeq_epi8(m, zero), _mm256_set1_epi8(-1));
                    let keep = _mm256_and_si256(corner, nonzero);
                    _mm256_storeu_si256(
                        out.as_mut_ptr().add(x) as *mut __m256i,
                        _mm256_and_si256(s, keep),
                    );
                }
            }
        }
        if x == w - 35 {
            x = w - 3;
            break;
        }
        x += 32;
    }
    // Scalar tail (images narrower than 38 px).
    let t = i16::from(threshold);
    let (up3, dn3, c) = (rows[0], rows[6], rows[3]);
    while x < w - 3 {
        let v = i16::from(c[x]);
        let ps = [dn3[x], up3[x], c[x + 3], c[x - 3]].map(i16::from);
        let bright = (ps[0] > v + t || ps[1] > v + t) && (ps[2] > v + t || ps[3] > v + t);
        let dark = (ps[0] < v - t || ps[1] < v - t) && (ps[2] < v - t || ps[3] < v - t);
        if bright || dark {
            out[x] = score_at(rows, x, threshold);
        }
        x += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows_of(img: &stereotype_core::Image<u8>, y: usize) -> [&[u8]; 7] {
        std::array::from_fn(|i| img.row(y + i - 3))
    }

    /// A bright disc on a dark background: its rim pixels are corners only where the circle
    /// sees a long bright or dark arc; the interior and far background are not corners.
    #[test]
    fn isolated_bright_pixel_is_a_corner_with_its_contrast_as_score() {
        let mut img = stereotype_core::Image::<u8>::filled(16, 16, 10);
        *img.get_mut(8, 8).unwrap_or(&mut 0) = 200;
        let mut out = vec![0u8; 16];
        score_row_scalar(&rows_of(&img, 8), 20, &mut out);
        // All 16 circle pixels are 190 darker: score = 190 - 1.
        assert_eq!(out[8], 189);
        assert_eq!(out.iter().filter(|&&s| s > 0).count(), 1);
    }

    #[test]
    fn avx2_matches_scalar_on_texture() {
        #[cfg(target_arch = "x86_64")]
        {
            if !std::is_x86_feature_detected!("avx2") {
                return;
            }
            let mut imgs: Vec<stereotype_core::Image<u8>> = (0..4)
                .map(|seed| stereotype_testkit::textured_gray(101 + seed as usize * 13, 24, seed))
                .collect();
            // Widths at the edges of the vector / overlapping-tail logic.
            for (k, w) in [37usize, 38, 39, 66, 67, 68].into_iter().enumerate() {
                imgs.push(stereotype_testkit::textured_gray(w, 12, 40 + k as u64));
            }
            // Saturated contrast (scores up to 254) and isolated spots.
            imgs.push(stereotype_core::Image::from_fn(77, 20, |x, y| {
                if (x / 3 + y / 2) % 2 == 0 { 255 } else { 0 }
            }));
            imgs.push(stereotype_core::Image::from_fn(70, 16, |x, y| {
                if x % 9 == 4 && y % 7 == 3 { 255 } else { 0 }
            }));
            for (seed, img) in imgs.iter().enumerate() {
                let w = img.width();
                for t in [0u8, 1, 5, 20, 60, 200, 254, 255] {
                    for y in 3..img.height() - 3 {
                        let rows = rows_of(img, y);
                        let mut a = vec![0u8; w];
                        let mut b = vec![1u8; w];
                        score_row_scalar(&rows, t, &mut a);
                        // SAFETY: AVX2 was detected above.
                        unsafe { score_row_avx2(&rows, t, &mut b) };
                        assert_eq!(a, b, "seed {seed} t {t} y {y}");
                    }
                }
            }
        }
    }
}
