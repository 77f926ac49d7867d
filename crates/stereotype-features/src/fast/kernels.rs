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

/// AVX2 fast path: 32 pixels per step; candidate lanes (a run of ≥ 9 bright or dark circle
/// pixels, counted in vector lanes) get their score from [`score_at`], so the output equals
/// [`score_row_scalar`] exactly.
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
    let bias = _mm256_set1_epi8(-128);
    let tv = _mm256_set1_epi8(threshold as i8);
    let k9 = _mm256_set1_epi8(8);
    let mut x = 3usize;
    // Loads read columns x-3 ..= x+31+3, so x + 35 <= w.
    while x + 35 <= w {
        // SAFETY: every load reads 32 bytes starting at column x + dx with -3 <= dx <= 3, and
        // x - 3 >= 0 and x + 3 + 32 <= w = row length, so all bytes are inside the row slice.
        let (bright_any, runs) = unsafe {
            let ld = |r: usize, dx: i32| {
                _mm256_loadu_si256(rows[r].as_ptr().add((x as i32 + dx) as usize) as *const __m256i)
            };
            let v = ld(3, 0);
            let hi = _mm256_xor_si256(_mm256_adds_epu8(v, tv), bias);
            let lo = _mm256_xor_si256(_mm256_subs_epu8(v, tv), bias);
            let mut b = [_mm256_setzero_si256(); 16];
            let mut d = [_mm256_setzero_si256(); 16];
            for (k, &(dx, dy)) in CIRCLE.iter().enumerate() {
                let p = _mm256_xor_si256(ld((3 + dy) as usize, dx), bias);
                b[k] = _mm256_cmpgt_epi8(p, hi);
                d[k] = _mm256_cmpgt_epi8(lo, p);
            }
            let cand_b =
                _mm256_and_si256(_mm256_or_si256(b[0], b[8]), _mm256_or_si256(b[4], b[12]));
            let cand_d =
                _mm256_and_si256(_mm256_or_si256(d[0], d[8]), _mm256_or_si256(d[4], d[12]));
            let cand = _mm256_or_si256(cand_b, cand_d);
            if _mm256_movemask_epi8(cand) == 0 {
                (false, _mm256_setzero_si256())
            } else {
                let mut cb = _mm256_setzero_si256();
                let mut cd = _mm256_setzero_si256();
                let mut mb = _mm256_setzero_si256();
                let mut md = _mm256_setzero_si256();
                for k in 0..25 {
                    let bk = b[k & 15];
                    let dk = d[k & 15];
                    cb = _mm256_and_si256(_mm256_sub_epi8(cb, bk), bk);
                    cd = _mm256_and_si256(_mm256_sub_epi8(cd, dk), dk);
                    mb = _mm256_max_epu8(mb, cb);
                    md = _mm256_max_epu8(md, cd);
                }
                let m = _mm256_max_epu8(mb, md);
                (true, _mm256_cmpgt_epi8(m, k9))
            }
        };
        if bright_any {
            let mut mask = _mm256_movemask_epi8(runs) as u32;
            while mask != 0 {
                let lane = mask.trailing_zeros() as usize;
                mask &= mask - 1;
                out[x + lane] = score_at(rows, x + lane, threshold);
            }
        }
        x += 32;
    }
    // Scalar tail.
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
            for seed in 0..4 {
                let img = stereotype_testkit::textured_gray(101 + seed as usize * 13, 24, seed);
                let w = img.width();
                for t in [5u8, 20, 60] {
                    for y in 3..img.height() - 3 {
                        let rows = rows_of(&img, y);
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
