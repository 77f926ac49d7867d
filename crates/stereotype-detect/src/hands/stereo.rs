//! Matching hands between the two views of a rectified stereo rig and triangulating their
//! landmarks.
//!
//! In a rectified pair a scene point projects to the same row in both views (the epipolar
//! lines are the rows), at `x_right = x_left − d` with disparity `d = fx · B / Z > 0`. Two
//! detections are the same hand when their landmarks lie on the same rows (median `|Δy|` small)
//! with positive disparities; pairs are taken greedily by that median. Each landmark is then
//! triangulated: `Z = fx·B / d`, `X = (x − cx)·Z / fx`, `Y = (y − cy)·Z / fy`, in the left
//! camera frame (x right, y down, z forward, millimetres).

use super::{Hand, NUM_LANDMARKS};

/// A rectified rig as plain numbers (both views share `fx`, `fy`, `cy`; DESIGN.md's rig files
/// give them as `P1`/`P2`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RectifiedRig {
    /// Focal length x (px).
    pub fx: f64,
    /// Focal length y (px).
    pub fy: f64,
    /// Principal point x of the left view (px).
    pub cx_left: f64,
    /// Principal point x of the right view (px); `cx_right − cx_left` is OpenCV's `doffs`.
    pub cx_right: f64,
    /// Principal point y (px).
    pub cy: f64,
    /// Baseline (mm).
    pub baseline_mm: f64,
}

/// Parameters of [`match_and_triangulate`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoMatchParams {
    /// Largest accepted median `|y_left − y_right|` over the 21 landmarks (px). Landmark noise
    /// is ~1-3 px; rectification leaves < 1 px.
    pub max_row_error_px: f64,
    /// Smallest accepted median disparity (px).
    pub min_disparity_px: f64,
    /// Whether both views must report the same handedness label.
    pub require_same_handedness: bool,
}

impl Default for StereoMatchParams {
    fn default() -> Self {
        Self {
            max_row_error_px: 8.0,
            min_disparity_px: 0.5,
            require_same_handedness: false,
        }
    }
}

/// A hand seen in both views.
#[derive(Clone, Debug, PartialEq)]
pub struct StereoHand {
    /// Index into the left-view hands.
    pub left: usize,
    /// Index into the right-view hands.
    pub right: usize,
    /// Median `|Δy|` of the pair (px).
    pub row_error_px: f64,
    /// 21 landmarks in the left camera frame (mm); `None` where the disparity is not positive.
    pub points_mm: [Option<[f64; 3]>; NUM_LANDMARKS],
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Triangulates one rectified correspondence; `None` for a disparity ≤ 0.
#[must_use]
pub fn triangulate(rig: &RectifiedRig, left: (f64, f64), right: (f64, f64)) -> Option<[f64; 3]> {
    let d = (left.0 - rig.cx_left) - (right.0 - rig.cx_right);
    if d <= 0.0 || !d.is_finite() {
        return None;
    }
    let z = rig.fx * rig.baseline_mm / d;
    let y = 0.5 * (left.1 + right.1);
    Some([
        (left.0 - rig.cx_left) * z / rig.fx,
        (y - rig.cy) * z / rig.fy,
        z,
    ])
}

/// Pairs left- and right-view hands and triangulates the pairs (best pairs first).
#[must_use]
pub fn match_and_triangulate(
    rig: &RectifiedRig,
    left: &[Hand],
    right: &[Hand],
    params: &StereoMatchParams,
) -> Vec<StereoHand> {
    let mut cands = Vec::new();
    for (i, l) in left.iter().enumerate() {
        for (j, r) in right.iter().enumerate() {
            if params.require_same_handedness && l.handedness != r.handedness {
                continue;
            }
            let dy: Vec<f64> = l
                .landmarks
                .iter()
                .zip(&r.landmarks)
                .map(|(a, b)| f64::from(a[1] - b[1]).abs())
                .collect();
            let d: Vec<f64> = l
                .landmarks
                .iter()
                .zip(&r.landmarks)
                .map(|(a, b)| f64::from(a[0] - b[0]) - (rig.cx_left - rig.cx_right))
                .collect();
            let (e, md) = (median(dy), median(d));
            if e <= params.max_row_error_px && md >= params.min_disparity_px {
                cands.push((e, i, j));
            }
        }
    }
    cands.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut used_l, mut used_r) = (vec![false; left.len()], vec![false; right.len()]);
    let mut out = Vec::new();
    for (e, i, j) in cands {
        if used_l[i] || used_r[j] {
            continue;
        }
        used_l[i] = true;
        used_r[j] = true;
        let points_mm = std::array::from_fn(|k| {
            let (a, b) = (left[i].landmarks[k], right[j].landmarks[k]);
            triangulate(
                rig,
                (f64::from(a[0]), f64::from(a[1])),
                (f64::from(b[0]), f64::from(b[1])),
            )
        });
        out.push(StereoHand {
            left: i,
            right: j,
            row_error_px: e,
            points_mm,
        });
    }
    out
}

/// Applies a rigid transform `b_from_a` given as a 3×4 matrix `[R | t]` (mm) to a point.
#[must_use]
pub fn transform_point(b_from_a: &[[f64; 4]; 3], p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|r| {
        b_from_a[r][0] * p[0] + b_from_a[r][1] * p[1] + b_from_a[r][2] * p[2] + b_from_a[r][3]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hands::{Handedness, Roi};

    fn rig() -> RectifiedRig {
        RectifiedRig {
            fx: 451.0,
            fy: 451.0,
            cx_left: 299.0,
            cx_right: 299.0,
            cy: 255.0,
            baseline_mm: 75.0,
        }
    }

    fn project(r: &RectifiedRig, p: [f64; 3], right: bool) -> [f32; 3] {
        let x = r.fx * (p[0] - if right { r.baseline_mm } else { 0.0 }) / p[2]
            + if right { r.cx_right } else { r.cx_left };
        [x as f32, (r.fy * p[1] / p[2] + r.cy) as f32, 0.0]
    }

    fn hand(pts: &[[f64; 3]], r: &RectifiedRig, right: bool) -> Hand {
        let mut landmarks = [[0.0f32; 3]; NUM_LANDMARKS];
        for (l, p) in landmarks.iter_mut().zip(pts) {
            *l = project(r, *p, right);
        }
        Hand {
            landmarks,
            world_m: [[0.0; 3]; NUM_LANDMARKS],
            presence: 1.0,
            right_score: 0.9,
            handedness: Handedness::Left,
            roi: Roi {
                cx: 0.0,
                cy: 0.0,
                size: 1.0,
                rotation: 0.0,
            },
        }
    }

    /// Two synthetic hands projected exactly into both views: the pairing is recovered (even
    /// with the right view's list in the other order) and the points come back to 1e-2 mm
    /// (f32 pixel storage: ~3e-5 px at x ≈ 300 px, times dZ/dd = Z/d ≈ 6 mm/px, is ~2e-4 mm).
    #[test]
    fn pairs_and_triangulates_projections() {
        let r = rig();
        let a: Vec<[f64; 3]> = (0..21)
            .map(|k| {
                [
                    -120.0 + 3.0 * k as f64,
                    20.0 - 4.0 * k as f64,
                    450.0 + k as f64,
                ]
            })
            .collect();
        let b: Vec<[f64; 3]> = (0..21)
            .map(|k| {
                [
                    90.0 - 2.0 * k as f64,
                    40.0 - 3.0 * k as f64,
                    520.0 - k as f64,
                ]
            })
            .collect();
        let left = vec![hand(&a, &r, false), hand(&b, &r, false)];
        let right = vec![hand(&b, &r, true), hand(&a, &r, true)];
        let m = match_and_triangulate(&r, &left, &right, &StereoMatchParams::default());
        assert_eq!(m.len(), 2);
        for s in &m {
            assert_eq!(s.right, 1 - s.left);
            let truth = if s.left == 0 { &a } else { &b };
            for (p, t) in s.points_mm.iter().zip(truth) {
                let p = p.unwrap();
                for k in 0..3 {
                    assert!((p[k] - t[k]).abs() < 1e-2, "{p:?} vs {t:?}");
                }
            }
        }
        // A hand shifted by 30 rows is not the same hand.
        let mut off = hand(&a, &r, true);
        off.landmarks.iter_mut().for_each(|l| l[1] += 30.0);
        assert!(
            match_and_triangulate(&r, &left[..1], &[off], &StereoMatchParams::default()).is_empty()
        );
    }
}
