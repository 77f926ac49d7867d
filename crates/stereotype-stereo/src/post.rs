//! Post-processing shared by block matching and SGM: sub-pixel refinement, the left–right
//! check, the speckle filter, a 3×3 median and background-favouring hole filling.
//!
//! Disparity maps here are `f32` in pixels with NaN for "no output" (DESIGN.md §3).

use rayon::prelude::*;
use stereotype_core::ImageViewMut;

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
    let w = right.len() as i64;
    let md = i64::from(max_diff);
    let fails = |xr: i64, d: i64| -> bool {
        if !(0..w).contains(&xr) {
            return false;
        }
        let r = right[xr as usize];
        r != i32::MIN && (i64::from(r) - d).abs() > md
    };
    for (x, v) in left.iter_mut().enumerate() {
        if v.is_nan() {
            continue;
        }
        let (lo, hi) = (v.floor() as i64, v.ceil() as i64);
        let x = x as i64;
        if fails(x - lo, lo) && fails(x - hi, hi) {
            *v = f32::NAN;
        }
    }
}

/// Reusable buffers of [`speckle_filter`].
#[derive(Debug, Default)]
pub struct SpeckleScratch {
    vals: Vec<f32>,
    labels: Vec<u32>,
    stack: Vec<u32>,
    roots: Vec<u32>,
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

/// Union–find labelling of one band of `vals` (rows `y0..`, `w` wide): `parent` (the band's part,
/// global indices) ends with each valid pixel pointing at its band-local root, `size[root]` the
/// band-local component size; invalid pixels get `u32::MAX`.
fn label_band(
    vals: &[f32],
    w: usize,
    y0: usize,
    max_diff: f32,
    parent: &mut [u32],
    size: &mut [u32],
) {
    let base = y0 * w;
    let rows = parent.len() / w;
    for y in 0..rows {
        for x in 0..w {
            let i = y * w + x;
            let v = vals[i];
            if v.is_nan() {
                parent[i] = u32::MAX;
                continue;
            }
            // NaN neighbours fail the comparison.
            let left = x > 0 && (vals[i - 1] - v).abs() <= max_diff;
            let up = y > 0 && (vals[i - w] - v).abs() <= max_diff;
            let g = (base + i) as u32;
            parent[i] = match (left, up) {
                (false, false) => g,
                (true, false) => parent[i - 1],
                (false, true) => parent[i - w],
                // Inside a region both neighbours usually hold the same label already.
                (true, true) if parent[i - 1] == parent[i - w] => parent[i - 1],
                (true, true) => {
                    let a = find_off(parent, parent[i - 1], base);
                    let b = find_off(parent, parent[i - w], base);
                    let (lo, hi) = (a.min(b), a.max(b));
                    parent[hi as usize - base] = lo;
                    lo
                }
            };
        }
    }
    // Flatten to the local roots and count.
    size.fill(0);
    for i in 0..parent.len() {
        if parent[i] != u32::MAX {
            let r = find_off(parent, parent[i], base);
            parent[i] = r;
            size[r as usize - base] += 1;
        }
    }
}

/// [`find`] on a band slice whose entry 0 is global index `base`.
fn find_off(parent: &mut [u32], mut i: u32, base: usize) -> u32 {
    loop {
        let p = parent[i as usize - base];
        if p == i {
            return i;
        }
        let pp = parent[p as usize - base];
        parent[i as usize - base] = pp;
        i = pp;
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
    let n = w * h;
    if n == 0 {
        return;
    }
    // Components of the graph whose edges join 4-neighbours, both valid, differing by at most
    // `max_diff_px` — the regions OpenCV's flood fill grows. Union–find per fixed row band in
    // parallel (sequential memory, few branches), then the band seams are merged on the band
    // roots, then every pixel looks up its component size.
    let vals = &mut scratch.vals;
    vals.clear();
    for y in 0..h {
        vals.extend_from_slice(disp.row(y));
    }
    let local = &mut scratch.labels;
    local.clear();
    local.resize(n, u32::MAX);
    let size = &mut scratch.stack;
    size.clear();
    size.resize(n, 0);
    let band = SPECKLE_BAND * w;
    {
        let vals = &vals[..];
        local
            .par_chunks_mut(band)
            .zip(size.par_chunks_mut(band))
            .enumerate()
            .for_each(|(b, (par, sz))| {
                let y0 = b * SPECKLE_BAND;
                label_band(
                    &vals[y0 * w..y0 * w + par.len()],
                    w,
                    y0,
                    max_diff_px,
                    par,
                    sz,
                );
            });
    }
    // Seams: union the band roots of vertically joined pixels (global forest in `roots`).
    let roots = &mut scratch.roots;
    roots.clear();
    roots.extend(0..n as u32);
    for y in (SPECKLE_BAND..h).step_by(SPECKLE_BAND) {
        for x in 0..w {
            let (i, j) = (y * w + x, (y - 1) * w + x);
            if local[i] != u32::MAX
                && local[j] != u32::MAX
                && (vals[i] - vals[j]).abs() <= max_diff_px
            {
                let a = find(roots, local[i]);
                let b = find(roots, local[j]);
                if a != b {
                    let (lo, hi) = (a.min(b), a.max(b));
                    roots[hi as usize] = lo;
                }
            }
        }
    }
    // Band-root sizes onto the global roots (only band roots have a size).
    // Global roots are the smallest index of their component, so they come first.
    for r in 0..n {
        if size[r] != 0 && roots[r] != r as u32 {
            let g = find(roots, r as u32);
            roots[r] = g;
            size[g as usize] += size[r];
        }
    }
    let (local, roots, size) = (&local[..], &roots[..], &size[..]);
    disp.par_row_bands_mut(SPECKLE_BAND)
        .for_each(|(y0, mut band)| {
            for i in 0..band.height() {
                let y = y0 + i;
                for (x, d) in band.row_mut(i).iter_mut().enumerate() {
                    let l = local[y * w + x];
                    // A band root points at its global root directly (set above).
                    if l != u32::MAX && size[roots[l as usize] as usize] <= max_size {
                        *d = f32::NAN;
                    }
                }
            }
        });
}

/// 3×3 median, NaN ranked below every disparity (as OpenCV's `medianBlur` ranks its invalid
/// value `(minD − 1)·16`): a pixel is NaN when most of its neighbourhood is. Borders replicate.
/// `tmp` is a scratch copy (resized as needed).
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
                let rows = [y.saturating_sub(1), y, (y + 1).min(h - 1)];
                let out = band.row_mut(i);
                for (x, o) in out.iter_mut().enumerate() {
                    let cols = [x.saturating_sub(1), x, (x + 1).min(w - 1)];
                    let mut v = [0f32; 9];
                    let mut k = 0;
                    for &r in &rows {
                        for &c in &cols {
                            v[k] = tmp[r * w + c];
                            k += 1;
                        }
                    }
                    let m = median9(&mut v);
                    *o = if m == f32::NEG_INFINITY { f32::NAN } else { m };
                }
            }
        });
}

#[inline]
fn median9(v: &mut [f32; 9]) -> f32 {
    // Paeth's 19-exchange median-of-9 network (branchless min/max); values are never NaN.
    let mut s = |a: usize, b: usize| {
        let (x, y) = (v[a], v[b]);
        v[a] = x.min(y);
        v[b] = x.max(y);
    };
    s(1, 2);
    s(4, 5);
    s(7, 8);
    s(0, 1);
    s(3, 4);
    s(6, 7);
    s(1, 2);
    s(4, 5);
    s(7, 8);
    s(0, 3);
    s(5, 8);
    s(4, 7);
    s(3, 6);
    s(1, 4);
    s(2, 5);
    s(4, 7);
    s(4, 2);
    s(6, 4);
    s(4, 2);
    v[4]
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
        for case in 0..6 {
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
            let (max_size, max_diff) = ([4, 20, 100][case % 3], [0.5f32, 1.0, 0.0][case / 2 % 3]);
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

    #[test]
    fn median_network_equals_sorting() {
        use rand::RngExt;
        let mut r = stereotype_testkit::rng(9);
        for _ in 0..2000 {
            let mut v: [f32; 9] = std::array::from_fn(|_| r.random_range(0..6) as f32);
            let mut sorted = v;
            sorted.sort_by(f32::total_cmp);
            assert_eq!(median9(&mut v), sorted[4]);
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
