//! FAST-9 row kernels: the scalar reference and an AVX2 fast path that must agree with it
//! bit for bit (tested below and in `tests/fast_opencv.rs`).
//!
//! A row kernel gets the seven rows `y-3 ..= y+3` (each exactly `width` long) and writes the
//! FAST score of every pixel `x` in `3 .. width-3` into `out[x]` (0 where the pixel is not a
//! corner). The score is OpenCV's `cornerScore<16>`: the largest threshold at which the pixel is
//! still a corner, i.e. `max over the 16 arcs of 9 contiguous circle pixels of
//! min |centre - p|` minus one (strict comparisons, as `cv::FAST`).
//!
//! The suppression kernels (`nms_row_*`) turn three score rows into the keypoints of the
//! middle one. The AVX2 pair works in blocks of 32 columns, block `i` being columns
//! `3 + 32 i .. min(3 + 32 i + 32, width − 3)` ([`blocks`]): the scoring kernel also writes one
//! flag byte per block, nonzero when the block may hold a nonzero score, and the suppression
//! visits flagged blocks only (about a quarter of them on photos at t = 20).

use crate::KeyPoint;

/// `[f(0), f(1), …, f(15)]` written out, so the circle loops are straight-line code with
/// constant indices (LLVM keeps a 16-step loop over the circle table rolled, through memory).
#[cfg(target_arch = "x86_64")]
macro_rules! unroll16 {
    ($f:expr) => {{
        let f = $f;
        [
            f(0),
            f(1),
            f(2),
            f(3),
            f(4),
            f(5),
            f(6),
            f(7),
            f(8),
            f(9),
            f(10),
            f(11),
            f(12),
            f(13),
            f(14),
            f(15),
        ]
    }};
}

/// `[f(0), …, f(7)]` written out (see [`unroll16`]).
#[cfg(target_arch = "x86_64")]
macro_rules! unroll8 {
    ($f:expr) => {{
        let f = $f;
        [f(0), f(1), f(2), f(3), f(4), f(5), f(6), f(7)]
    }};
}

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

/// Number of 32-column suppression blocks of a row of width `w` (see the module docs).
pub(crate) fn blocks(w: usize) -> usize {
    w.saturating_sub(6).div_ceil(32)
}

/// Length of a row's block flags: [`blocks`] padded to whole 32-byte vectors (the padding
/// stays zero).
pub(crate) fn flag_len(w: usize) -> usize {
    blocks(w).next_multiple_of(32)
}

/// AVX2 fast path: 32 pixels per step, the score computed in the vector lanes. Also sets
/// `flags[i]` (first [`flag_len`] bytes, cleared here) nonzero for every block `i` that holds a
/// nonzero score.
///
/// With saturating differences `b_k = (p_k − v)⁺` and `d_k = (v − p_k)⁺` (u8), the largest
/// arc minimum of `b` is `max(a, 0)` where `a` is [`best_arc_min`] of `v − p` negated, and
/// likewise for `d`, so `m = max(arcmin(b), arcmin(d)) = max(a, b, 0)`. The pixel is a corner
/// iff `m − 1 ≥ t`, i.e. `m > t` (an arc of 9 all brighter than `v + t` means its minimum
/// difference is `≥ t + 1`), and then its score is `m − 1`, exactly [`score_at`]'s value;
/// `m ≤ 255` fits a byte.
///
/// Only one side needs its arc minimum per lane: a corner's arc of 9 holds both pixels of one
/// opposite pair `(k, k + 8)` and one pixel of every other pair, so with
/// `pd = max_k min(p_k, p_k+8)` a dark corner has `pd < v − t` and a bright one `pd > v + t`.
/// Lanes with `pd <= v` take the dark side, the others the bright side; a lane that is not
/// a corner has `m ≤ t` on both sides, so the choice cannot change its (zero) output. Since
/// `(p − v)⁺` is increasing in `p`, the bright arc minimum is `(min over the arc of p − v)⁺`,
/// and flipping the bits (`255 − p`) turns the dark side into the same form: with
/// `s = 0xFF` on dark lanes and 0 on bright ones, `m = (bestarc(p ⊕ s) − (v ⊕ s))⁺`, where
/// `bestarc` is the largest over the 16 arcs of the arc minimum, by the doubling
/// `min₂ → min₄ → min₈ → min₉` on lane vectors. A quick test on the four compass pixels skips
/// vectors without candidates.
///
/// # Safety
/// The CPU must support AVX2 (probed by the caller).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn score_row_avx2(
    rows: &[&[u8]; 7],
    threshold: u8,
    out: &mut [u8],
    flags: &mut [u8],
) {
    use std::arch::x86_64::*;
    let w = rows[3].len();
    let out = &mut out[..w];
    if w < 38 {
        out.fill(0);
    } else {
        // Columns 3 .. w − 3 are all stored below (a zero vector where nothing is a corner).
        out[..3].fill(0);
        out[w - 3..].fill(0);
    }
    if w < 7 {
        return;
    }
    for r in rows.iter() {
        debug_assert_eq!(r.len(), w);
    }
    let flags = &mut flags[..flag_len(w)];
    flags.fill(0);
    let tv = _mm256_set1_epi8(threshold as i8);
    let one = _mm256_set1_epi8(1);
    let zero = _mm256_setzero_si256();
    // Per-lane maximum over the 16 arcs of 9 of the arc minimum of `x`, in 47 operations:
    // the arcs starting at `j − 1` and `j` (j odd) share `x[j ..= j + 7]`, so the larger of
    // their minima is `min(min x[j ..= j + 7], max(x[j − 1], x[j + 8]))`, and only the eight
    // 8-minima at odd `j` are needed (built by doubling from odd starts).
    // A closure, not a nested fn: it inherits this function's AVX2 target feature, so the
    // intrinsics inline.
    let best_arc = |x: &[__m256i; 16]| -> __m256i {
        // SAFETY (of the intrinsics): this closure is only called in this AVX2 function.
        #[allow(unused_unsafe)]
        unsafe {
            let odd = |i: usize| 2 * i + 1;
            let m2: [__m256i; 8] =
                unroll8!(|i: usize| _mm256_min_epu8(x[odd(i)], x[(odd(i) + 1) & 15]));
            // m4[i] = min x[j ..= j + 3], j = 2i + 1 (m2 at j + 2 is m2[i + 1]).
            let m4: [__m256i; 8] = unroll8!(|i: usize| _mm256_min_epu8(m2[i], m2[(i + 1) & 7]));
            let arcs: [__m256i; 8] = unroll8!(|i: usize| {
                let j = odd(i);
                let m8 = _mm256_min_epu8(m4[i], m4[(i + 2) & 7]);
                let ends = _mm256_max_epu8(x[j - 1], x[(j + 8) & 15]);
                _mm256_min_epu8(m8, ends)
            });
            let a = [
                _mm256_max_epu8(arcs[0], arcs[4]),
                _mm256_max_epu8(arcs[1], arcs[5]),
                _mm256_max_epu8(arcs[2], arcs[6]),
                _mm256_max_epu8(arcs[3], arcs[7]),
            ];
            _mm256_max_epu8(_mm256_max_epu8(a[0], a[2]), _mm256_max_epu8(a[1], a[3]))
        }
    };
    let rp: [*const u8; 7] = std::array::from_fn(|i| rows[i].as_ptr());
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
                // `add(x).offset(dx)`, not `(x as i32 + dx) as usize`: the constant `dx`
                // folds into the address (the i32 sum cost a sign extension per load).
                _mm256_loadu_si256(rp[r].add(x).offset(dx as isize) as *const __m256i)
            };
            let v = ld(3, 0);
            // Quick reject: an arc of 9 contains one of {0, 8} and one of {4, 12}; a lane
            // is a bright candidate when min(max(p₀, p₈), max(p₄, p₁₂)) > v + t and a dark
            // one when max(min(p₀, p₈), min(p₄, p₁₂)) < v − t, i.e. when the saturated
            // difference, less t, is nonzero.
            // (No `array::map` here: its closure is called from core code compiled without
            // AVX2, where the intrinsics cannot inline.)
            let cmp = |k: usize| {
                let (dx, dy) = CIRCLE[k];
                ld((3 + dy) as usize, dx)
            };
            let (c0, c4, c8, c12) = (cmp(0), cmp(4), cmp(8), cmp(12));
            let hi = _mm256_min_epu8(_mm256_max_epu8(c0, c8), _mm256_max_epu8(c4, c12));
            let lo = _mm256_max_epu8(_mm256_min_epu8(c0, c8), _mm256_min_epu8(c4, c12));
            let q = _mm256_subs_epu8(
                _mm256_max_epu8(_mm256_subs_epu8(hi, v), _mm256_subs_epu8(v, lo)),
                tv,
            );
            let mut res = zero;
            if _mm256_movemask_epi8(_mm256_cmpeq_epi8(q, zero)) != -1 {
                let p: [__m256i; 16] = unroll16!(|k: usize| {
                    let (dx, dy) = CIRCLE[k];
                    ld((3 + dy) as usize, dx)
                });
                // pd = max over the 8 opposite pairs of the pair's minimum (see above).
                let pm: [__m256i; 8] = unroll8!(|k: usize| _mm256_min_epu8(p[k], p[k + 8]));
                let pm = [
                    _mm256_max_epu8(pm[0], pm[4]),
                    _mm256_max_epu8(pm[1], pm[5]),
                    _mm256_max_epu8(pm[2], pm[6]),
                    _mm256_max_epu8(pm[3], pm[7]),
                ];
                let pd =
                    _mm256_max_epu8(_mm256_max_epu8(pm[0], pm[2]), _mm256_max_epu8(pm[1], pm[3]));
                // s = 0xFF on the lanes that take the dark side (pd <= v), else 0.
                let s = _mm256_cmpeq_epi8(_mm256_max_epu8(pd, v), v);
                let flipped: [__m256i; 16] = unroll16!(|k: usize| _mm256_xor_si256(p[k], s));
                let m = _mm256_subs_epu8(best_arc(&flipped), _mm256_xor_si256(v, s));
                // Corner iff m > t ⇔ (m − t)⁺ ≠ 0; then the score is m − 1 (m ≥ 1 there).
                let not_corner = _mm256_cmpeq_epi8(_mm256_subs_epu8(m, tv), zero);
                res = _mm256_andnot_si256(not_corner, _mm256_subs_epu8(m, one));
            }
            _mm256_storeu_si256(out.as_mut_ptr().add(x) as *mut __m256i, res);
            // Columns x .. x + 32 lie in blocks (x − 3) / 32 and (x + 28) / 32 (the same one
            // except for the moved last vector), both < blocks(w) since x + 28 <= w − 7.
            // Written without a branch: a quarter of the vectors hold a corner, unpredictably.
            let any = u8::from(_mm256_testz_si256(res, res) == 0);
            flags[(x - 3) / 32] |= any;
            flags[(x + 28) / 32] |= any;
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
            flags[(x - 3) / 32] = 1;
        }
        x += 1;
    }
}

/// The keypoint FAST reports at `(x, y)` with score `s`.
#[inline]
fn keypoint(x: usize, y: usize, s: u8) -> KeyPoint {
    KeyPoint {
        x: x as f32,
        y: y as f32,
        size: 7.0,
        angle_deg: None,
        response: f32::from(s),
        octave: 0,
    }
}

/// Scalar NMS of columns `x0 .. x1` of a score row (see [`nms_row_scalar`]).
#[inline]
fn nms_range(
    rows: [&[u8]; 3],
    y: usize,
    nonmax: bool,
    (x0, x1): (usize, usize),
    out: &mut Vec<KeyPoint>,
) {
    let [u, c, d] = rows;
    for x in x0..x1 {
        let s = c[x];
        if s == 0 {
            continue;
        }
        if nonmax {
            let keep = s > c[x - 1]
                && s > c[x + 1]
                && s > u[x - 1]
                && s > u[x]
                && s > u[x + 1]
                && s > d[x - 1]
                && s > d[x]
                && s > d[x + 1];
            if !keep {
                continue;
            }
        }
        out.push(keypoint(x, y, s));
    }
}

/// Scalar reference of the suppression: pushes, in increasing `x`, a keypoint at every column
/// `x` in `3 .. w − 3` whose score `c[x]` (row `y`) is nonzero and, when `nonmax`, strictly
/// greater than its 8 neighbours in the rows above (`rows[0]`) and below (`rows[2]`).
pub(crate) fn nms_row_scalar(rows: [&[u8]; 3], y: usize, nonmax: bool, out: &mut Vec<KeyPoint>) {
    let w = rows[1].len();
    if w < 7 {
        return;
    }
    let c = rows[1];
    // Corners are sparse: skip all-zero runs of 16 scores at once.
    for (ci, chunk) in c[3..w - 3].chunks(16).enumerate() {
        if chunk.iter().fold(0u8, |a, &s| a | s) == 0 {
            continue;
        }
        let x0 = 3 + ci * 16;
        nms_range(rows, y, nonmax, (x0, x0 + chunk.len()), out);
    }
}

/// AVX2 suppression over the flagged blocks: equal to [`nms_row_scalar`] when `flags` (the
/// middle row's, [`flag_len`] bytes) is nonzero for every block holding a nonzero score, as
/// [`score_row_avx2`] writes it. A lane is kept when `s − max(neighbours)` saturates to
/// nonzero, i.e. `s` exceeds all 8 (which implies `s > 0`). Kept columns go through `xs`
/// (scratch, at least `width + 32` long) in increasing order, then into `out`.
///
/// # Safety
/// The CPU must support AVX2 (probed by the caller).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn nms_row_avx2(
    rows: [&[u8]; 3],
    y: usize,
    nonmax: bool,
    flags: &[u8],
    xs: &mut [u32],
    out: &mut Vec<KeyPoint>,
) {
    use std::arch::x86_64::*;
    let w = rows[1].len();
    if w < 36 {
        // No 33-column load fits; one or two blocks only.
        nms_row_scalar(rows, y, nonmax, out);
        return;
    }
    let (u, c, d) = (&rows[0][..w], rows[1], &rows[2][..w]);
    let end = w - 3;
    let zero = _mm256_setzero_si256();
    let xs = &mut xs[..w + 32];
    let mut n = 0usize;
    for (fi, f) in flags[..flag_len(w)].chunks_exact(32).enumerate() {
        // SAFETY: `f` is 32 bytes long.
        let mut todo = unsafe {
            let f = _mm256_loadu_si256(f.as_ptr() as *const __m256i);
            !(_mm256_movemask_epi8(_mm256_cmpeq_epi8(f, zero)) as u32)
        };
        while todo != 0 {
            let x = 3 + 32 * (32 * fi + todo.trailing_zeros() as usize);
            todo &= todo - 1;
            // Loads read columns xl − 1 ..= xl + 32; the last block may start past w − 33, so
            // it is loaded at xl = w − 33 and its mask shifted down by x − xl (< 30).
            let xl = x.min(w - 33);
            // SAFETY: xl >= 3 and xl + 33 <= w, so every 32-byte load at xl − 1, xl or xl + 1
            // lies inside the three rows, each `w` long (sliced above).
            let mut mask = unsafe {
                let ld =
                    |r: &[u8], o: usize| _mm256_loadu_si256(r.as_ptr().add(o) as *const __m256i);
                let s = ld(c, xl);
                if !nonmax {
                    !(_mm256_movemask_epi8(_mm256_cmpeq_epi8(s, zero)) as u32)
                } else {
                    let m = _mm256_max_epu8(
                        _mm256_max_epu8(
                            _mm256_max_epu8(ld(c, xl - 1), ld(c, xl + 1)),
                            _mm256_max_epu8(ld(u, xl - 1), ld(u, xl)),
                        ),
                        _mm256_max_epu8(
                            _mm256_max_epu8(ld(u, xl + 1), ld(d, xl - 1)),
                            _mm256_max_epu8(ld(d, xl), ld(d, xl + 1)),
                        ),
                    );
                    !(_mm256_movemask_epi8(_mm256_cmpeq_epi8(_mm256_subs_epu8(s, m), zero)) as u32)
                }
            } >> (x - xl);
            if x + 32 > end {
                mask &= (1u32 << (end - x)) - 1;
            }
            // The first four kept columns are stored unconditionally (a zero mask stores
            // x + 32, overwritten later) and n advances by the true count: no branch per
            // keypoint. n + 4 <= (kept so far) + 4 <= w − 2 fits xs.
            let count = mask.count_ones() as usize;
            for j in 0..4 {
                xs[n + j] = x as u32 + mask.trailing_zeros();
                mask &= mask.wrapping_sub(1);
            }
            n += count.min(4);
            while mask != 0 {
                xs[n] = x as u32 + mask.trailing_zeros();
                n += 1;
                mask &= mask - 1;
            }
        }
    }
    out.reserve(n);
    for &xx in &xs[..n] {
        let xx = xx as usize;
        out.push(keypoint(xx, y, c[xx]));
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
                        let mut flags = vec![7u8; flag_len(w)];
                        score_row_scalar(&rows, t, &mut a);
                        // SAFETY: AVX2 was detected above.
                        unsafe { score_row_avx2(&rows, t, &mut b, &mut flags) };
                        assert_eq!(a, b, "seed {seed} t {t} y {y}");
                        assert_flags_cover(&a, &flags, &format!("seed {seed} t {t} y {y}"));
                    }
                }
            }
        }
    }

    /// Every block holding a nonzero score is flagged; the padding stays zero.
    fn assert_flags_cover(scores: &[u8], flags: &[u8], what: &str) {
        let w = scores.len();
        assert_eq!(flags.len(), flag_len(w), "{what}");
        for x in 3..w.saturating_sub(3) {
            if scores[x] != 0 {
                assert_ne!(flags[(x - 3) / 32], 0, "{what}: column {x} not flagged");
            }
        }
        assert!(
            flags[blocks(w)..].iter().all(|&f| f == 0),
            "{what}: padding"
        );
    }

    /// Exact flags: nonzero iff the block holds a nonzero score (the fewest the suppression
    /// may be given).
    fn exact_flags(scores: &[u8]) -> Vec<u8> {
        let w = scores.len();
        let mut f = vec![0u8; flag_len(w)];
        for x in 3..w.saturating_sub(3) {
            if scores[x] != 0 {
                f[(x - 3) / 32] = 1;
            }
        }
        f
    }

    /// The flag check used above fails when a block with a corner is not flagged.
    #[test]
    fn flag_check_detects_a_missing_flag() {
        let scores: Vec<u8> = (0..100).map(|x| u8::from(x == 40)).collect();
        let mut f = exact_flags(&scores);
        assert_flags_cover(&scores, &f, "exact");
        f[(40 - 3) / 32] = 0;
        let r = std::panic::catch_unwind(|| assert_flags_cover(&scores, &f, "cleared"));
        assert!(r.is_err());
    }

    /// The AVX2 suppression emits the scalar one's keypoints, in the same order, with and
    /// without NMS, on score rows of textures (real FAST scores) and of random sparse scores
    /// with ties, at widths around the 32-column step, the shifted last block and the scalar
    /// fallback, given the exact flags, all-ones flags, and the scoring kernel's flags.
    #[test]
    fn avx2_nms_matches_scalar() {
        #[cfg(target_arch = "x86_64")]
        {
            if !std::is_x86_feature_detected!("avx2") {
                return;
            }
            let mut cases: Vec<Vec<Vec<u8>>> = Vec::new();
            for (k, w) in [
                7usize, 20, 35, 36, 37, 38, 39, 40, 41, 66, 67, 68, 69, 70, 100, 640,
            ]
            .into_iter()
            .enumerate()
            {
                let img = stereotype_testkit::textured_gray(w.max(7), 12, 60 + k as u64);
                let rows: Vec<Vec<u8>> = (3..9)
                    .map(|y| {
                        let mut out = vec![0u8; w];
                        score_row_scalar(&rows_of(&img, y), 5, &mut out);
                        out
                    })
                    .collect();
                cases.push(rows);
                // Dense scores (every block has corners; ties between neighbours).
                let img = stereotype_testkit::textured_gray(w.max(7), 12, 90 + k as u64);
                cases.push(
                    (3..9)
                        .map(|y| {
                            let mut out = vec![0u8; w];
                            score_row_scalar(&rows_of(&img, y), 0, &mut out);
                            out
                        })
                        .collect(),
                );
                // Sparse scores with many equal neighbours (ties are not maxima).
                let mut seed = 0x9E37_79B9_u64 + k as u64;
                let mut next = || {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    seed
                };
                cases.push(
                    (0..6)
                        .map(|_| {
                            (0..w)
                                .map(|_| {
                                    let r = next();
                                    if r % 3 == 0 { (r >> 8) as u8 % 4 } else { 0 }
                                })
                                .collect()
                        })
                        .collect(),
                );
            }
            for (ci, rows) in cases.iter().enumerate() {
                for i in 1..rows.len() - 1 {
                    let tri = [&rows[i - 1][..], &rows[i][..], &rows[i + 1][..]];
                    let w = rows[i].len();
                    let all = vec![1u8; blocks(w)]
                        .into_iter()
                        .chain(std::iter::repeat(0))
                        .take(flag_len(w))
                        .collect::<Vec<u8>>();
                    for flags in [exact_flags(&rows[i]), all] {
                        for nonmax in [true, false] {
                            let mut a = Vec::new();
                            let mut b = vec![keypoint(0, 0, 1)];
                            let mut xs = vec![0u32; w + 32];
                            nms_row_scalar(tri, i, nonmax, &mut a);
                            a.insert(0, keypoint(0, 0, 1));
                            // SAFETY: AVX2 was detected above.
                            unsafe { nms_row_avx2(tri, i, nonmax, &flags, &mut xs, &mut b) };
                            assert_eq!(a, b, "case {ci} row {i} nonmax {nonmax}");
                        }
                    }
                }
            }
        }
    }
}
