//! Post-processing shared by block matching and SGM: sub-pixel refinement, the left–right
//! check, the speckle filter, a 3×3 median and background-favouring hole filling.
//!
//! Disparity maps here are `f32` in pixels with NaN for "no output" (DESIGN.md §3).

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
    // A dense copy: neighbour access by index, no division per pixel.
    let vals = &mut scratch.vals;
    vals.clear();
    for y in 0..h {
        vals.extend_from_slice(disp.row(y));
    }
    let labels = &mut scratch.labels;
    labels.clear();
    labels.resize(n, 0);
    let stack = &mut scratch.stack;
    let mut next_label = 1u32;
    for start in 0..n {
        if labels[start] != 0 || vals[start].is_nan() {
            continue;
        }
        let label = next_label;
        next_label += 1;
        labels[start] = label;
        stack.clear();
        stack.push(start as u32);
        // Flood fill; the visited pixels stay on `stack` to be cleared if the region is small.
        let mut head = 0usize;
        while head < stack.len() {
            let i = stack[head] as usize;
            head += 1;
            let v = vals[i];
            let (x, y) = (i % w, i / w);
            let mut visit = |j: usize| {
                if labels[j] == 0 {
                    let u = vals[j];
                    if !u.is_nan() && (u - v).abs() <= max_diff_px {
                        labels[j] = label;
                        stack.push(j as u32);
                    }
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        if stack.len() <= max_size as usize {
            for &i in stack.iter() {
                let i = i as usize;
                disp.row_mut(i / w)[i % w] = f32::NAN;
            }
        }
    }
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
    for y in 0..h {
        let rows = [y.saturating_sub(1), y, (y + 1).min(h - 1)];
        let out = disp.row_mut(y);
        for (x, o) in out.iter_mut().enumerate() {
            let cols = [x.saturating_sub(1), x, (x + 1).min(w - 1)];
            let mut v = [0f32; 9];
            let mut i = 0;
            for &r in &rows {
                for &c in &cols {
                    v[i] = tmp[r * w + c];
                    i += 1;
                }
            }
            let m = median9(&mut v);
            *o = if m == f32::NEG_INFINITY { f32::NAN } else { m };
        }
    }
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
