//! Post-processing shared by block matching and SGM: sub-pixel refinement, the left–right
//! check, the speckle filter, a 3×3 median and background-favouring hole filling.
//!
//! Disparity maps here are `f32` in pixels with NaN for "no output" (DESIGN.md §3).

use rayon::prelude::*;
use stereotype_core::ImageViewMut;

use crate::cpu::Isa;

/// Parabola through `(−1, cm)`, `(0, c0)`, `(1, cp)`: the offset of its vertex in `(−0.5, 0.5)`.
/// A flat or inverted triple gives 0.
#[inline]
#[must_use]
pub fn parabola_offset(cm: f32, c0: f32, cp: f32) -> f32 {
    let denom = cm + cp - 2.0 * c0;
    if denom <= 0.0 {
        return 0.0;
    }
    ((cm - cp) / (2.0 * denom)).clamp(-0.5, 0.5)
}

/// The first index of `v` in `s`, scanning 16 lanes at a time (a vectorisable OR per chunk).
#[inline(always)]
pub(crate) fn first_eq<T: Copy + PartialEq>(s: &[T], v: T) -> Option<usize> {
    let mut base = 0;
    for c in s.chunks(16) {
        if c.iter().fold(false, |a, &x| a | (x == v)) {
            return c.iter().position(|&x| x == v).map(|i| base + i);
        }
        base += c.len();
    }
    None
}

/// Invalidates pixels of `left` (disparities of one row) whose match in the right image points
/// back elsewhere. `right[xr]` is the right image's winner-take-all disparity (integer, or
/// `i32::MIN` for none). A pixel survives when, for the floor or the ceiling of its disparity `d`,
/// the right pixel `x − d` has no disparity or one within `max_diff` of it — OpenCV's
/// `disp12MaxDiff` rule (`calib3d/src/stereosgbm.cpp`).
pub fn lr_check_row(left: &mut [f32], right: &[i32], max_diff: u32) {
    lr_check_from(left, 0, right, max_diff);
}

/// [`lr_check_row`] on the pixels `x0..` of `left` (the AVX2 kernel's scalar chunks).
fn lr_check_from(left: &mut [f32], x0: usize, right: &[i32], max_diff: u32) {
    for (x, v) in left.iter_mut().enumerate().skip(x0) {
        if !lr_keeps(x, *v, right, max_diff) {
            *v = f32::NAN;
        }
    }
}

/// Whether [`lr_check_row`] keeps the value `v` at column `x` (NaN is kept: it stays NaN).
#[inline]
fn lr_keeps(x: usize, v: f32, right: &[i32], max_diff: u32) -> bool {
    if v.is_nan() {
        return true;
    }
    let w = right.len() as i64;
    let fails = |xr: i64, d: i64| -> bool {
        if !(0..w).contains(&xr) {
            return false;
        }
        let r = right[xr as usize];
        r != i32::MIN && i64::from(r).abs_diff(d) > u64::from(max_diff)
    };
    // Saturating: an infinite disparity points outside the row (and so is kept, as it has no
    // right pixel to disagree with).
    let (lo, hi) = floor_ceil(v);
    let x = x as i64;
    !(fails(x.saturating_sub(lo), lo) && fails(x.saturating_sub(hi), hi))
}

/// [`lr_check_row`] with the best kernel `isa` allows (equal output): at AVX2, eight pixels at
/// a time with the right disparities gathered. The data-dependent branches of the scalar loop
/// (NaN, bounds, the two tests) mispredict on real disparity maps; the vector form has none.
pub(crate) fn lr_check_row_isa(isa: Isa, left: &mut [f32], right: &[i32], max_diff: u32) {
    #[cfg(target_arch = "x86_64")]
    if isa >= Isa::Avx2 && max_diff <= 1 << 30 {
        // SAFETY: an `Isa::Avx2` value is only handed out after probing AVX2.
        unsafe { lr_check_row_avx2(left, right, max_diff) };
        return;
    }
    let _ = isa;
    lr_check_row(left, right, max_diff);
}

/// [`lr_check_row`] in AVX2: per eight pixels, floor and ceiling by `roundps`, the two right
/// columns `x − ⌊d⌋`, `x − ⌈d⌉` gathered (lanes outside `right` or NaN masked off and read as
/// "no disparity"), the tolerance compared in `i32` (exact: disparities are below 2²² here and
/// the tolerance at most 2³⁰, so `d ± max_diff` does not overflow). A chunk holding a value of
/// magnitude ≥ 2²² (or infinite) runs the scalar rule instead, as does the tail.
///
/// # Safety
/// The CPU must have AVX2; `max_diff ≤ 2³⁰`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn lr_check_row_avx2(left: &mut [f32], right: &[i32], max_diff: u32) {
    use std::arch::x86_64::*;
    let n = left.len();
    let w = right.len();
    // Column indices and `x − d` stay far inside `i32`.
    assert!(n < 1 << 30 && w < 1 << 30);
    assert!(max_diff <= 1 << 30);
    let md = _mm256_set1_epi32(max_diff as i32);
    let none = _mm256_set1_epi32(i32::MIN);
    let wv = _mm256_set1_epi32(w as i32);
    let minus1 = _mm256_set1_epi32(-1);
    let big = _mm256_set1_ps((1u32 << 22) as f32);
    let absmask = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
    let nan = _mm256_set1_ps(f32::NAN);
    let step = _mm256_set1_epi32(8);
    let mut xs = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let n8 = n / 8 * 8;
    // Whether the right pixel `xr` has a disparity more than `max_diff` from `d`.
    let fails = |xr: __m256i, d: __m256i, valid: __m256i| -> __m256i {
        let inb = _mm256_and_si256(_mm256_cmpgt_epi32(xr, minus1), _mm256_cmpgt_epi32(wv, xr));
        let m = _mm256_and_si256(inb, valid);
        // SAFETY: only lanes with `0 ≤ xr < w` are read (the mask); the others take `none`.
        let r = unsafe { _mm256_mask_i32gather_epi32::<4>(none, right.as_ptr(), xr, m) };
        let has = _mm256_xor_si256(_mm256_cmpeq_epi32(r, none), minus1);
        let far = _mm256_or_si256(
            _mm256_cmpgt_epi32(r, _mm256_add_epi32(d, md)),
            _mm256_cmpgt_epi32(_mm256_sub_epi32(d, md), r),
        );
        _mm256_and_si256(has, far)
    };
    let mut x0 = 0;
    while x0 < n8 {
        let p = left[x0..x0 + 8].as_mut_ptr();
        // SAFETY: `x0 + 8 ≤ n`: eight floats of `left` read and written.
        let v = unsafe { _mm256_loadu_ps(p) };
        let valid = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_ORD_Q>(v, v));
        let huge = _mm256_cmp_ps::<_CMP_GE_OQ>(_mm256_and_ps(v, absmask), big);
        if _mm256_movemask_ps(huge) != 0 {
            lr_check_from(&mut left[..x0 + 8], x0, right, max_diff);
        } else {
            let lo = _mm256_cvtps_epi32(_mm256_floor_ps(v));
            let hi = _mm256_cvtps_epi32(_mm256_ceil_ps(v));
            let kill = _mm256_and_si256(
                fails(_mm256_sub_epi32(xs, lo), lo, valid),
                fails(_mm256_sub_epi32(xs, hi), hi, valid),
            );
            // SAFETY: as the load.
            unsafe { _mm256_storeu_ps(p, _mm256_blendv_ps(v, nan, _mm256_castsi256_ps(kill))) };
        }
        xs = _mm256_add_epi32(xs, step);
        x0 += 8;
    }
    lr_check_from(left, n8, right, max_diff);
}

/// Which right-image disparities the left–right check compares the left map with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RightDisparities {
    /// The right image's own winner-take-all over every cost of the volume: exact, and one
    /// compare-and-select per disparity and pixel.
    AllCosts,
    /// For each right pixel, the integer disparity of the lowest-cost left winner that lands on
    /// it (OpenCV's `validateDisparity`, what its `StereoBM` uses): one update per output pixel.
    /// The default, as in [`crate::bm::BlockMatchParams`].
    #[default]
    LeftWinners,
}

/// `(v.floor(), v.ceil())` as integers without libm calls: exact for finite `|v| < 2^23`
/// (disparities are far smaller); larger values are integers already and infinities saturate
/// (`as i64`), so nothing overflows. NaN gives `(0, 0)` (callers skip NaN).
#[inline]
fn floor_ceil(v: f32) -> (i64, i64) {
    let t = v as i64;
    if v.is_nan() || v.abs() >= 8_388_608.0 {
        return (t, t);
    }
    let lo = if (t as f32) > v { t - 1 } else { t };
    let hi = if (lo as f32) < v { lo + 1 } else { lo };
    (lo, hi)
}

/// Reusable buffers of [`speckle_filter`].
#[derive(Debug, Default)]
pub struct SpeckleScratch {
    bands: Vec<RunBand>,
    /// Union–find over all runs (global index = band offset + run), used on band roots.
    parent: Vec<u32>,
    /// Pixels per component root.
    size: Vec<u32>,
    /// First global run index of each band.
    offsets: Vec<u32>,
}

/// The runs of one band of rows: maximal horizontal stretches of valid pixels whose neighbours
/// differ by at most the speckle range (each is inside one component).
#[derive(Debug, Default)]
struct RunBand {
    /// `[x0, x1)` of each run, row by row.
    runs: Vec<(u32, u32)>,
    /// Index of the first run of each row, plus the run count.
    row_start: Vec<u32>,
    /// Band-local union–find parent of each run; after labelling, its band-local root.
    parent: Vec<u32>,
    /// Pixels of each band-local root (0 for other runs).
    size: Vec<u32>,
    /// Scratch of [`row_runs_isa`].
    masks: Vec<u64>,
}

/// Rows per band of the parallel speckle labelling (fixed: the partition, hence the output, is
/// the same for any band height and thread count).
const SPECKLE_BAND: usize = 32;

/// Root of `i` with path halving.
fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[parent[i as usize] as usize];
        parent[i as usize] = p;
        i = p;
    }
    i
}

/// Joins the trees of `a` and `b` (the smaller root index becomes the root).
fn union(parent: &mut [u32], a: u32, b: u32) {
    let (a, b) = (find(parent, a), find(parent, b));
    if a != b {
        parent[a.max(b) as usize] = a.min(b);
    }
}

/// Appends the runs of one row: stretches of valid pixels whose left neighbour differs by at
/// most `max_diff` (a NaN fails the comparison, so it ends a run).
fn row_runs(v: &[f32], max_diff: f32, runs: &mut Vec<(u32, u32)>) {
    let w = v.len();
    let mut x = 0;
    while x < w {
        if v[x].is_nan() {
            x += 1;
            continue;
        }
        let s = x;
        x += 1;
        while x < w && (v[x] - v[x - 1]).abs() <= max_diff {
            x += 1;
        }
        runs.push((s as u32, x as u32));
    }
}

/// Calls `join(i, j)` for every pair of runs `ra[i]` (row values `va`) and `rb[j]` (row `vb`,
/// the row below) that overlap in a column whose two pixels differ by at most `max_diff`.
fn join_rows(
    va: &[f32],
    ra: &[(u32, u32)],
    vb: &[f32],
    rb: &[(u32, u32)],
    max_diff: f32,
    mut join: impl FnMut(usize, usize),
) {
    let (mut i, mut j) = (0, 0);
    while i < ra.len() && j < rb.len() {
        let ((a0, a1), (b0, b1)) = (ra[i], rb[j]);
        let (lo, hi) = (a0.max(b0) as usize, a1.min(b1) as usize);
        if lo < hi
            && va[lo..hi]
                .iter()
                .zip(&vb[lo..hi])
                .any(|(&p, &q)| (q - p).abs() <= max_diff)
        {
            join(i, j);
        }
        if a1 < b1 {
            i += 1;
        } else {
            j += 1;
        }
    }
}

/// [`row_runs`] with the kernel `isa` allows (the same runs): at AVX2, the run starts and ends of
/// 64 pixels at a time as bit masks from vector compares, then one loop step per run, where the
/// scalar loop takes a data-dependent branch per pixel (a disparity map's holes make those
/// unpredictable). `masks` is scratch.
fn row_runs_isa(
    isa: Isa,
    v: &[f32],
    max_diff: f32,
    runs: &mut Vec<(u32, u32)>,
    masks: &mut Vec<u64>,
) {
    #[cfg(target_arch = "x86_64")]
    if isa >= Isa::Avx2 {
        // SAFETY: an `Isa::Avx2` value is only handed out after probing AVX2.
        unsafe { row_runs_avx2(v, max_diff, runs, masks) };
        return;
    }
    let _ = (isa, masks);
    row_runs(v, max_diff, runs);
}

/// [`row_runs`] in AVX2. Pixel `x` *continues* a run when `|v[x] − v[x − 1]| ≤ max_diff` (the
/// scalar loop's test, the same `f32` operations, so NaN and infinities behave alike); a run
/// starts at every valid pixel that does not continue one and ends before the next pixel that
/// does not continue it. Per 64 pixels: the valid mask `V` and the continue mask `C`, then
/// starts `V & !C` and (inclusive) ends `V & !C'`, `C'` the continue mask of the next pixels.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn row_runs_avx2(
    v: &[f32],
    max_diff: f32,
    runs: &mut Vec<(u32, u32)>,
    masks: &mut Vec<u64>,
) {
    use std::arch::x86_64::*;
    let w = v.len();
    let words = w.div_ceil(64);
    // masks[2i], masks[2i + 1]: valid and continue bits of pixels 64i .. 64i + 64.
    masks.clear();
    masks.resize(2 * words + 2, 0);
    let cont = |x: usize| x > 0 && (v[x] - v[x - 1]).abs() <= max_diff;
    let absmask = _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX));
    let md = _mm256_set1_ps(max_diff);
    // Pixel 0 never continues; pixels 1 ..= 8·n8 − 1 … in chunks of 8 from x = 1 (each chunk
    // reads v[x − 1 .. x + 8]), the rest by the scalar test.
    let mut x = 1;
    while x + 8 <= w {
        // SAFETY: `x ≥ 1` and `x + 8 ≤ w`: both loads read inside `v`.
        let (a, p) = unsafe {
            (
                _mm256_loadu_ps(v.as_ptr().add(x)),
                _mm256_loadu_ps(v.as_ptr().add(x - 1)),
            )
        };
        let c = _mm256_cmp_ps::<_CMP_LE_OQ>(_mm256_and_ps(_mm256_sub_ps(a, p), absmask), md);
        let cm = _mm256_movemask_ps(c) as u64;
        // x .. x + 8 may straddle two words.
        let (wi, b) = (x / 64, x % 64);
        masks[2 * wi + 1] |= cm << b;
        if b > 56 {
            masks[2 * wi + 3] |= cm >> (64 - b);
        }
        x += 8;
    }
    for x in x..w {
        if cont(x) {
            masks[2 * (x / 64) + 1] |= 1 << (x % 64);
        }
    }
    let mut x = 0;
    while x + 8 <= w {
        // SAFETY: `x + 8 ≤ w`.
        let a = unsafe { _mm256_loadu_ps(v.as_ptr().add(x)) };
        let vm = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_ORD_Q>(a, a)) as u64;
        masks[2 * (x / 64)] |= vm << (x % 64);
        x += 8;
    }
    for x in x..w {
        if !v[x].is_nan() {
            masks[2 * (x / 64)] |= 1 << (x % 64);
        }
    }
    let mut open = None;
    for i in 0..words {
        let (vm, cm) = (masks[2 * i], masks[2 * i + 1]);
        // The next word's bit 0 continues pixel 64i + 63 (0 past the row: `masks` has a spare
        // pair of words).
        let next = cm >> 1 | (masks[2 * i + 3] & 1) << 63;
        let (mut st, mut en) = (vm & !cm, vm & !next);
        let base = (64 * i) as u32;
        loop {
            let s = match open {
                Some(s) => s,
                None => {
                    if st == 0 {
                        break;
                    }
                    let s = base + st.trailing_zeros();
                    st &= st - 1;
                    s
                }
            };
            if en == 0 {
                open = Some(s);
                break;
            }
            runs.push((s, base + en.trailing_zeros() + 1));
            en &= en - 1;
            open = None;
        }
    }
}

/// Runs, band-local union–find and band-local sizes of rows `y0..y0 + rows` of `disp`.
fn label_band(
    isa: Isa,
    disp: &ImageViewMut<'_, f32>,
    y0: usize,
    rows: usize,
    max_diff: f32,
    b: &mut RunBand,
) {
    b.runs.clear();
    b.row_start.clear();
    for y in y0..y0 + rows {
        b.row_start.push(b.runs.len() as u32);
        row_runs_isa(isa, disp.row(y), max_diff, &mut b.runs, &mut b.masks);
    }
    b.row_start.push(b.runs.len() as u32);
    let n = b.runs.len();
    b.parent.clear();
    b.parent.extend(0..n as u32);
    for r in 1..rows {
        let (pa, pb, pc) = (
            b.row_start[r - 1] as usize,
            b.row_start[r] as usize,
            b.row_start[r + 1] as usize,
        );
        let (runs, parent) = (&b.runs, &mut b.parent);
        join_rows(
            disp.row(y0 + r - 1),
            &runs[pa..pb],
            disp.row(y0 + r),
            &runs[pb..pc],
            max_diff,
            |i, j| union(parent, (pa + i) as u32, (pb + j) as u32),
        );
    }
    b.size.clear();
    b.size.resize(n, 0);
    for i in 0..n {
        let r = find(&mut b.parent, i as u32);
        b.parent[i] = r;
        let (x0, x1) = b.runs[i];
        b.size[r as usize] += x1 - x0;
    }
}

/// OpenCV's `filterSpeckles`: 4-connected components of valid pixels whose neighbours differ by
/// at most `max_diff_px` are found; components of at most `max_size` pixels become NaN.
/// `max_size = 0` does nothing.
pub fn speckle_filter(
    disp: &mut ImageViewMut<'_, f32>,
    max_size: u32,
    max_diff_px: f32,
    scratch: &mut SpeckleScratch,
) {
    if max_size == 0 {
        return;
    }
    let (w, h) = (disp.width(), disp.height());
    if w == 0 || h == 0 {
        return;
    }
    // Components of the graph whose edges join 4-neighbours, both valid, differing by at most
    // `max_diff_px` — the regions OpenCV's flood fill grows. Each row splits into runs that lie
    // inside one component; union–find over the runs per fixed row band in parallel, then the
    // band seams are merged on the band roots, then every small component's runs become NaN.
    let nbands = h.div_ceil(SPECKLE_BAND);
    let isa = crate::cpu::isa();
    let SpeckleScratch {
        bands,
        parent,
        size,
        offsets,
    } = scratch;
    bands.resize_with(nbands, RunBand::default);
    {
        let view = &*disp;
        bands.par_iter_mut().enumerate().for_each(|(b, band)| {
            let y0 = b * SPECKLE_BAND;
            label_band(isa, view, y0, SPECKLE_BAND.min(h - y0), max_diff_px, band);
        });
    }
    // Global union–find on band roots: sizes first, then the seams.
    offsets.clear();
    let mut total = 0u32;
    for b in bands.iter() {
        offsets.push(total);
        total += b.runs.len() as u32;
    }
    parent.clear();
    parent.extend(0..total);
    size.clear();
    for b in bands.iter() {
        size.extend_from_slice(&b.size);
    }
    for k in 1..nbands {
        let (up, dn) = (&bands[k - 1], &bands[k]);
        let y = k * SPECKLE_BAND;
        let rows_up = up.row_start.len() - 1;
        let ra = &up.runs[up.row_start[rows_up - 1] as usize..];
        let rb = &dn.runs[..dn.row_start[1] as usize];
        let (oa, ob, pa0) = (
            offsets[k - 1],
            offsets[k],
            up.row_start[rows_up - 1] as usize,
        );
        join_rows(disp.row(y - 1), ra, disp.row(y), rb, max_diff_px, |i, j| {
            let ga = oa + up.parent[pa0 + i];
            let gb = ob + dn.parent[j];
            union(parent, ga, gb);
        });
    }
    // Band-root sizes onto the global roots (a global root is the smallest index of its
    // component, so it comes before every other member), then every index onto its root.
    for i in 0..total as usize {
        let r = find(parent, i as u32);
        parent[i] = r;
        if r as usize != i && size[i] != 0 {
            size[r as usize] += size[i];
            size[i] = 0;
        }
    }
    let (parent, size, offsets) = (&parent[..], &size[..], &offsets[..]);
    disp.par_row_bands_mut(SPECKLE_BAND)
        .zip(bands.par_iter())
        .enumerate()
        .for_each(|(k, ((_, mut out), b))| {
            let off = offsets[k] as usize;
            for i in 0..out.height() {
                let row = out.row_mut(i);
                for r in b.row_start[i] as usize..b.row_start[i + 1] as usize {
                    let g = parent[off + b.parent[r] as usize];
                    if size[g as usize] <= max_size {
                        let (x0, x1) = b.runs[r];
                        row[x0 as usize..x1 as usize].fill(f32::NAN);
                    }
                }
            }
        });
}

/// 3×3 median, NaN ranked below every disparity (as OpenCV's `medianBlur` ranks its invalid
/// value `(minD − 1)·16`): a pixel is NaN when most of its neighbourhood is. Borders replicate.
/// `tmp` is a scratch copy (resized as needed).
///
/// Each column of three is sorted once and shared by the three pixels that see it; the median
/// of the nine is then the median of (the largest column minimum, the median of the column
/// medians, the smallest column maximum), which is exact (tested against sorting) and
/// vectorises: about 18 comparisons per pixel instead of a 19-exchange network.
pub fn median3x3(disp: &mut ImageViewMut<'_, f32>, tmp: &mut Vec<f32>) {
    let (w, h) = (disp.width(), disp.height());
    if w == 0 || h == 0 {
        return;
    }
    tmp.clear();
    for y in 0..h {
        tmp.extend(
            disp.row(y)
                .iter()
                .map(|v| if v.is_nan() { f32::NEG_INFINITY } else { *v }),
        );
    }
    // Fixed row bands in parallel (each output pixel depends on `tmp` only).
    let tmp = &tmp[..];
    disp.par_row_bands_mut(SPECKLE_BAND)
        .for_each(|(y0, mut band)| {
            for i in 0..band.height() {
                let y = y0 + i;
                let rows = [y.saturating_sub(1), y, (y + 1).min(h - 1)].map(|r| &tmp[r * w..][..w]);
                median_row(rows, band.row_mut(i));
            }
        });
}

/// Pixels per block of [`median_row`] (its column buffers live on the stack).
const MEDIAN_BLOCK: usize = 128;

/// `a < b ? a : b` and its maximum twin: `minps` / `maxps` exactly, as no value is NaN here.
#[inline(always)]
fn lo(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}
#[inline(always)]
fn hi(a: f32, b: f32) -> f32 {
    if a < b { b } else { a }
}
#[inline(always)]
fn med3(a: f32, b: f32, c: f32) -> f32 {
    hi(lo(a, b), lo(hi(a, b), c))
}

/// One output row of [`median3x3`] from its three source rows (`−∞` for NaN, none NaN), the
/// columns replicated at both ends.
fn median_row(rows: [&[f32]; 3], out: &mut [f32]) {
    let w = out.len();
    let mut cmin = [0f32; MEDIAN_BLOCK + 2];
    let mut cmed = [0f32; MEDIAN_BLOCK + 2];
    let mut cmax = [0f32; MEDIAN_BLOCK + 2];
    // Column c sorted: (minimum, median, maximum).
    let col = |c: usize| {
        let (a, b, e) = (rows[0][c], rows[1][c], rows[2][c]);
        (lo(lo(a, b), e), med3(a, b, e), hi(hi(a, b), e))
    };
    for xb in (0..w).step_by(MEDIAN_BLOCK) {
        let xe = (xb + MEDIAN_BLOCK).min(w);
        let n = xe - xb;
        // Entry j holds column xb − 1 + j, clamped to the image.
        for j in 0..n + 2 {
            (cmin[j], cmed[j], cmax[j]) = col((xb + j).saturating_sub(1).min(w - 1));
        }
        for (x, o) in out[xb..xe].iter_mut().enumerate() {
            let a = hi(hi(cmin[x], cmin[x + 1]), cmin[x + 2]);
            let b = med3(cmed[x], cmed[x + 1], cmed[x + 2]);
            let c = lo(lo(cmax[x], cmax[x + 1]), cmax[x + 2]);
            let m = med3(a, b, c);
            *o = if m == f32::NEG_INFINITY { f32::NAN } else { m };
        }
    }
}

/// Fills every NaN run of each row with the smaller (farther, background) of the valid
/// disparities on its two ends, or the one end that exists. Rows with no valid pixel stay NaN.
pub fn fill_holes_row(row: &mut [f32]) {
    let w = row.len();
    let mut x = 0;
    while x < w {
        if !row[x].is_nan() {
            x += 1;
            continue;
        }
        let start = x;
        while x < w && row[x].is_nan() {
            x += 1;
        }
        let left = if start > 0 {
            Some(row[start - 1])
        } else {
            None
        };
        let right = if x < w { Some(row[x]) } else { None };
        let v = match (left, right) {
            (Some(a), Some(b)) => a.min(b),
            (Some(a), None) => a,
            (None, Some(b)) => b,
            (None, None) => continue,
        };
        row[start..x].fill(v);
    }
}

#[cfg(test)]
mod tests {
    //! Analytic checks: exact parabola vertices, hand-made speckles and holes.
    use super::*;
    use stereotype_core::Image;

    #[test]
    fn parabola_vertex_is_exact() {
        // c(t) = (t − 0.3)² sampled at −1, 0, 1.
        let f = |t: f32| (t - 0.3) * (t - 0.3);
        assert!((parabola_offset(f(-1.0), f(0.0), f(1.0)) - 0.3).abs() < 1e-6);
        assert_eq!(parabola_offset(1.0, 1.0, 1.0), 0.0);
    }

    #[test]
    fn small_speckles_are_removed_large_kept() {
        let mut d = Image::<f32>::filled(10, 10, 5.0);
        // A 2×2 blob of 20 (4 px) and a 3×4 blob of 30 (12 px).
        for y in 1..3 {
            for x in 1..3 {
                *d.get_mut(x, y).unwrap() = 20.0;
            }
        }
        for y in 5..9 {
            for x in 5..8 {
                *d.get_mut(x, y).unwrap() = 30.0;
            }
        }
        let mut s = SpeckleScratch::default();
        speckle_filter(&mut d.view_mut(), 4, 1.0, &mut s);
        assert!(d.get(1, 1).unwrap().is_nan());
        assert_eq!(*d.get(6, 6).unwrap(), 30.0);
        assert_eq!(*d.get(0, 0).unwrap(), 5.0);
    }

    /// OpenCV's `filterSpeckles` as a plain flood fill (the semantics the union–find must keep).
    fn speckle_reference(d: &mut Image<f32>, max_size: usize, max_diff: f32) {
        let (w, h) = (d.width(), d.height());
        let v: Vec<f32> = d.rows().flatten().copied().collect();
        let mut seen = vec![false; w * h];
        for s in 0..w * h {
            if seen[s] || v[s].is_nan() {
                continue;
            }
            seen[s] = true;
            let mut region = vec![s];
            let mut head = 0;
            while head < region.len() {
                let i = region[head];
                head += 1;
                let (x, y) = (i % w, i / w);
                let mut nb = Vec::new();
                if x > 0 {
                    nb.push(i - 1);
                }
                if x + 1 < w {
                    nb.push(i + 1);
                }
                if y > 0 {
                    nb.push(i - w);
                }
                if y + 1 < h {
                    nb.push(i + w);
                }
                for j in nb {
                    if !seen[j] && !v[j].is_nan() && (v[j] - v[i]).abs() <= max_diff {
                        seen[j] = true;
                        region.push(j);
                    }
                }
            }
            if region.len() <= max_size {
                for i in region {
                    *d.get_mut(i % w, i / w).unwrap() = f32::NAN;
                }
            }
        }
    }

    #[test]
    fn speckle_union_find_equals_flood_fill() {
        use rand::RngExt;
        let mut g = stereotype_testkit::rng(99);
        // Random piecewise maps with NaN holes; heights cross several 32-row bands, so regions
        // span band seams; one thread count and two give the same result.
        for case in 0..9 {
            let (w, h) = (30 + g.random_range(0..50), 20 + g.random_range(0..100));
            let levels = [3.0f32, 6.0, 20.0][case % 3];
            let mut d = Image::<f32>::from_fn(w, h, |_, _| {
                if g.random_range(0..10) == 0 {
                    f32::NAN
                } else {
                    (g.random_range(0.0f32..levels) * 4.0).round() / 4.0
                }
            });
            // Large smooth stripes so that some regions are big.
            for y in 0..h {
                for x in 0..w {
                    if (x / 7 + y / 11) % 3 == 0 {
                        *d.get_mut(x, y).unwrap() = (x + y) as f32 * 0.1;
                    }
                }
            }
            // Cases 6..: BM's sub-pixel speckle range (1/8 px) on sub-pixel values (short runs),
            // an all-NaN row, and a fully valid last band.
            if case >= 6 {
                for y in 0..h {
                    for x in 0..w {
                        let v = d.get_mut(x, y).unwrap();
                        if v.is_finite() {
                            *v += ((x * 7 + y * 3) % 5) as f32 * 0.06;
                        }
                    }
                }
                for x in 0..w {
                    *d.get_mut(x, h / 2).unwrap() = f32::NAN;
                    *d.get_mut(x, h - 1).unwrap() = 1.0;
                }
            }
            let (max_size, max_diff) = if case >= 6 {
                ([4, 30, 200][case % 3], 0.125f32)
            } else {
                ([4, 20, 100][case % 3], [0.5f32, 1.0, 0.0][case / 2 % 3])
            };
            let mut want = d.clone();
            speckle_reference(&mut want, max_size, max_diff);
            for threads in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                let mut got = d.clone();
                let mut s = SpeckleScratch::default();
                pool.install(|| {
                    speckle_filter(&mut got.view_mut(), max_size as u32, max_diff, &mut s)
                });
                let b =
                    |i: &Image<f32>| i.rows().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(b(&got), b(&want), "case {case} threads {threads}");
            }
        }
    }

    #[test]
    fn holes_take_the_background_side() {
        let mut r = [f32::NAN, 3.0, f32::NAN, f32::NAN, 9.0, f32::NAN];
        fill_holes_row(&mut r);
        assert_eq!(r, [3.0, 3.0, 3.0, 3.0, 9.0, 9.0]);
    }

    #[test]
    fn median_removes_single_outlier_and_keeps_nan_majority() {
        let mut d = Image::<f32>::filled(5, 5, 4.0);
        *d.get_mut(2, 2).unwrap() = 40.0;
        let mut t = Vec::new();
        median3x3(&mut d.view_mut(), &mut t);
        assert_eq!(*d.get(2, 2).unwrap(), 4.0);
        let mut n = Image::<f32>::filled(3, 3, f32::NAN);
        *n.get_mut(1, 1).unwrap() = 1.0;
        median3x3(&mut n.view_mut(), &mut t);
        assert!(n.get(1, 1).unwrap().is_nan());
    }

    /// [`median3x3`] against sorting each replicated 3×3 neighbourhood, on random images with
    /// few distinct values (ties everywhere), NaN patches, and sizes around the block length.
    #[test]
    fn median_equals_sorting_the_neighbourhood() {
        use rand::RngExt;
        let mut r = stereotype_testkit::rng(9);
        let mut t = Vec::new();
        for (w, h) in [
            (1usize, 1usize),
            (2, 3),
            (7, 1),
            (1, 6),
            (127, 4),
            (128, 3),
            (129, 5),
            (300, 9),
        ] {
            let img = Image::from_fn(w, h, |_, _| {
                if r.random_range(0..4) == 0 {
                    f32::NAN
                } else {
                    r.random_range(0..6) as f32
                }
            });
            let mut d = img.clone();
            median3x3(&mut d.view_mut(), &mut t);
            for y in 0..h {
                for x in 0..w {
                    let mut v: Vec<f32> = Vec::new();
                    for yy in [y.saturating_sub(1), y, (y + 1).min(h - 1)] {
                        for xx in [x.saturating_sub(1), x, (x + 1).min(w - 1)] {
                            let p = *img.get(xx, yy).unwrap();
                            v.push(if p.is_nan() { f32::NEG_INFINITY } else { p });
                        }
                    }
                    v.sort_by(f32::total_cmp);
                    let got = *d.get(x, y).unwrap();
                    if v[4] == f32::NEG_INFINITY {
                        assert!(got.is_nan(), "{w}x{h} at ({x},{y}): {got}");
                    } else {
                        assert_eq!(got, v[4], "{w}x{h} at ({x},{y})");
                    }
                }
            }
        }
    }

    #[test]
    fn floor_ceil_equals_libm() {
        use rand::RngExt;
        let mut r = stereotype_testkit::rng(31);
        let mut vs: Vec<f32> = vec![
            0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 255.75, -256.25, 1e6, 1e9, -3e12,
        ];
        vs.extend([f32::INFINITY, f32::NEG_INFINITY]);
        vs.extend((0..5000).map(|_| r.random_range(-512.0f32..512.0)));
        vs.extend((0..500).map(|_| r.random_range(-512i32..512) as f32));
        for v in vs {
            assert_eq!(floor_ceil(v), (v.floor() as i64, v.ceil() as i64), "{v}");
        }
    }

    /// The AVX2 left–right check against the scalar rule on random rows: NaN, integer and
    /// fractional values (floor ≠ ceil), negative ones, huge and infinite ones (the scalar
    /// fallback), right pixels with and without a disparity and out of range; every length
    /// around the 8-lane chunk, `right` shorter and longer than `left`, tolerances 0..=3 and
    /// 2³⁰.
    #[test]
    fn lr_check_kernels_agree() {
        use rand::RngExt;
        let mut g = stereotype_testkit::rng(37);
        for case in 0..400 {
            let n = case % 41;
            let w = (n + g.random_range(0..6usize)).saturating_sub(2);
            let left: Vec<f32> = (0..n)
                .map(|_| match g.random_range(0..10) {
                    0 => f32::NAN,
                    1 => g.random_range(-3..20) as f32,
                    2 if case % 7 == 0 => [1e7, f32::INFINITY, -f32::INFINITY][case % 3],
                    3 => g.random_range(0..12) as f32 + 0.5,
                    _ => g.random_range(-4.0f32..24.0),
                })
                .collect();
            let right: Vec<i32> = (0..w)
                .map(|_| {
                    if g.random_range(0..4) == 0 {
                        i32::MIN
                    } else {
                        g.random_range(-3..20)
                    }
                })
                .collect();
            let max_diff = [0, 1, 2, 3, 1 << 30][case % 5];
            let mut want = left.clone();
            lr_check_row(&mut want, &right, max_diff);
            for isa in Isa::available() {
                let mut got = left.clone();
                lr_check_row_isa(isa, &mut got, &right, max_diff);
                let b = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(b(&got), b(&want), "case {case} {isa:?}");
            }
        }
    }

    /// The AVX2 run extraction against the scalar loop: rows of every width around the 8-pixel
    /// chunk and the 64-pixel word, with NaN holes, infinities, steps just inside and outside
    /// the tolerance, and tolerances 0, 1 and 2.5.
    #[test]
    fn row_runs_kernels_agree() {
        use rand::RngExt;
        let mut g = stereotype_testkit::rng(43);
        for case in 0..600 {
            let w = case % 203;
            let max_diff = [0.0f32, 1.0, 2.5][case % 3];
            let mut v = Vec::with_capacity(w);
            let mut cur = 10.0f32;
            for _ in 0..w {
                cur = match g.random_range(0..12) {
                    0 | 1 => f32::NAN,
                    2 if case % 5 == 0 => [f32::INFINITY, -f32::INFINITY][case % 2],
                    3 => cur + max_diff,
                    4 => cur + max_diff + 0.25,
                    5 => g.random_range(0.0f32..60.0),
                    _ if cur.is_nan() || cur.is_infinite() => 20.0,
                    _ => cur + g.random_range(-1.0f32..1.0),
                };
                v.push(cur);
            }
            let mut want = Vec::new();
            row_runs(&v, max_diff, &mut want);
            for isa in Isa::available() {
                let (mut got, mut masks) = (vec![(7, 7)], Vec::new());
                got.clear();
                row_runs_isa(isa, &v, max_diff, &mut got, &mut masks);
                assert_eq!(got, want, "case {case} w {w} {isa:?}");
            }
        }
    }

    #[test]
    fn lr_check_rejects_inconsistent() {
        // Left x=5 says d=2 → right x=3; right says d=2 there: kept. x=6 says d=2 → right x=4 says 5.
        let mut left = [f32::NAN, f32::NAN, f32::NAN, f32::NAN, f32::NAN, 2.0, 2.0];
        let right = [i32::MIN, i32::MIN, i32::MIN, 2, 5, i32::MIN, i32::MIN];
        lr_check_row(&mut left, &right, 1);
        assert_eq!(left[5], 2.0);
        assert!(left[6].is_nan());
    }
}
