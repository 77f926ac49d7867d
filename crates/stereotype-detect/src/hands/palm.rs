//! Palm detection post-processing: SSD anchors, box and keypoint decoding, weighted
//! non-maximum suppression, and the rotated hand region a palm implies.
//!
//! All constants are MediaPipe's (`mediapipe/modules/palm_detection/palm_detection_cpu.pbtxt`
//! and `hand_landmark/palm_detection_detection_to_roi.pbtxt`, 0.10.21): 4 anchor layers with
//! strides 8, 16, 16, 16 on a 192-px input, 2 anchors per cell and layer, fixed anchor size,
//! offsets 0.5 → 2016 anchors; box `(dx, dy, w, h)` and 7 keypoints in input pixels relative
//! to the anchor centre; scores are logits clipped to ±100; weighted NMS at IoU 0.3; the hand
//! region is the palm box rotated so that wrist (keypoint 0) → middle-finger base (keypoint 2)
//! points up, shifted by −0.5 box heights along that axis, squared on the long side and scaled
//! by 2.6.

use super::crop::Roi;

/// Input side of the palm detector.
pub const PALM_INPUT: usize = 192;
/// Number of anchors (and of rows of the model's outputs).
pub const NUM_ANCHORS: usize = 2016;
/// Values per anchor in the regression output (4 box + 7 × 2 keypoints).
pub const NUM_COORDS: usize = 18;

/// A detected palm, in normalised input coordinates ([0, 1] over the 192-px input).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PalmDetection {
    /// Box centre x.
    pub cx: f32,
    /// Box centre y.
    pub cy: f32,
    /// Box width.
    pub w: f32,
    /// Box height.
    pub h: f32,
    /// 7 keypoints: wrist, index/middle/ring/pinky bases, thumb base, thumb tip.
    pub keypoints: [[f32; 2]; 7],
    /// Score (sigmoid of the logit), in [0, 1].
    pub score: f32,
}

/// Anchor centres in normalised input coordinates, in the model's output order (MediaPipe
/// `SsdAnchorsCalculator` with `fixed_anchor_size`: per stride group, rows, columns, then the
/// anchors of each layer of the group).
#[must_use]
pub fn anchors() -> Vec<[f32; 2]> {
    let strides = [8usize, 16, 16, 16];
    let mut out = Vec::with_capacity(NUM_ANCHORS);
    let mut layer = 0;
    while layer < strides.len() {
        let s = strides[layer];
        let mut same = 0;
        while layer + same < strides.len() && strides[layer + same] == s {
            same += 1;
        }
        let n = PALM_INPUT.div_ceil(s);
        for y in 0..n {
            for x in 0..n {
                for _ in 0..2 * same {
                    out.push([(x as f32 + 0.5) / n as f32, (y as f32 + 0.5) / n as f32]);
                }
            }
        }
        layer += same;
    }
    out
}

/// Decodes every anchor whose score reaches `min_score` (MediaPipe
/// `TensorsToDetectionsCalculator` with scales 192, sigmoid scores, clipping 100).
#[must_use]
pub fn decode(
    anchors: &[[f32; 2]],
    boxes: &[f32],
    logits: &[f32],
    min_score: f32,
) -> Vec<PalmDetection> {
    let scale = PALM_INPUT as f32;
    let mut out = Vec::new();
    for ((a, r), &l) in anchors
        .iter()
        .zip(boxes.chunks_exact(NUM_COORDS))
        .zip(logits)
    {
        let score = 1.0 / (1.0 + (-l.clamp(-100.0, 100.0)).exp());
        if score < min_score {
            continue;
        }
        let mut keypoints = [[0.0; 2]; 7];
        for (k, kp) in keypoints.iter_mut().enumerate() {
            *kp = [r[4 + 2 * k] / scale + a[0], r[5 + 2 * k] / scale + a[1]];
        }
        out.push(PalmDetection {
            cx: r[0] / scale + a[0],
            cy: r[1] / scale + a[1],
            w: r[2] / scale,
            h: r[3] / scale,
            keypoints,
            score,
        });
    }
    out
}

/// Intersection over union of two axis-aligned boxes.
#[must_use]
pub fn iou(a: &PalmDetection, b: &PalmDetection) -> f32 {
    let ix = ((a.cx + a.w / 2.0).min(b.cx + b.w / 2.0) - (a.cx - a.w / 2.0).max(b.cx - b.w / 2.0))
        .max(0.0);
    let iy = ((a.cy + a.h / 2.0).min(b.cy + b.h / 2.0) - (a.cy - a.h / 2.0).max(b.cy - b.h / 2.0))
        .max(0.0);
    let inter = ix * iy;
    let union = a.w * a.h + b.w * b.h - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// MediaPipe's weighted NMS (`NonMaxSuppressionCalculator`, `WEIGHTED`): repeatedly take the
/// best remaining detection, gather every remaining one overlapping it by more than
/// `iou_threshold` (itself included), and replace them by their score-weighted mean box and
/// keypoints, keeping the best score. At most `max` results, best first.
#[must_use]
pub fn weighted_nms(
    mut dets: Vec<PalmDetection>,
    iou_threshold: f32,
    max: usize,
) -> Vec<PalmDetection> {
    dets.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut out = Vec::new();
    while !dets.is_empty() && out.len() < max {
        let best = dets[0];
        let (group, rest): (Vec<_>, Vec<_>) = dets
            .into_iter()
            .partition(|d| iou(&best, d) > iou_threshold);
        dets = rest;
        let total: f32 = group.iter().map(|d| d.score).sum();
        let mut m = best;
        if group.len() > 1 && total > 0.0 {
            let avg = |f: &dyn Fn(&PalmDetection) -> f32| {
                group.iter().map(|d| f(d) * d.score).sum::<f32>() / total
            };
            // MediaPipe averages the corners; for centre/size boxes that is the same as
            // averaging centres and sizes.
            m.cx = avg(&|d| d.cx);
            m.cy = avg(&|d| d.cy);
            m.w = avg(&|d| d.w);
            m.h = avg(&|d| d.h);
            for k in 0..7 {
                m.keypoints[k] = [avg(&|d| d.keypoints[k][0]), avg(&|d| d.keypoints[k][1])];
            }
        }
        out.push(m);
        // A detection that overlaps nothing still forms its own group: the loop always makes
        // progress because `best` is in `group`.
    }
    out
}

/// Angle that turns the vector `from → to` (image coordinates, y down) to point up, normalised
/// to [−π, π) (MediaPipe `DetectionsToRectsCalculator::ComputeRotation`, target 90°).
#[must_use]
pub fn rotation_up(from: (f32, f32), to: (f32, f32)) -> f32 {
    let r = std::f32::consts::FRAC_PI_2 - (-(to.1 - from.1)).atan2(to.0 - from.0);
    normalize_angle(r)
}

/// `angle` wrapped to [−π, π).
#[must_use]
pub fn normalize_angle(angle: f32) -> f32 {
    use std::f32::consts::PI;
    angle - 2.0 * PI * ((angle + PI) / (2.0 * PI)).floor()
}

/// MediaPipe `RectTransformationCalculator` in pixels: shift by `shift_y` heights along the
/// rotated vertical, square on the long side, scale.
#[must_use]
pub fn transform_rect(
    cx: f32,
    cy: f32,
    w: f32,
    h: f32,
    rotation: f32,
    shift_y: f32,
    scale: f32,
) -> Roi {
    let (s, c) = rotation.sin_cos();
    let dy = h * shift_y;
    Roi {
        cx: cx - dy * s,
        cy: cy + dy * c,
        size: w.max(h) * scale,
        rotation,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchor_layout() {
        let a = anchors();
        assert_eq!(a.len(), NUM_ANCHORS);
        // First two anchors share the first 8-px cell; the 1153rd starts the 16-px grid.
        assert_eq!(a[0], [0.5 / 24.0, 0.5 / 24.0]);
        assert_eq!(a[1], a[0]);
        assert_eq!(a[2], [1.5 / 24.0, 0.5 / 24.0]);
        assert_eq!(a[1152], [0.5 / 12.0, 0.5 / 12.0]);
        assert_eq!(a[1157], a[1152]);
        assert_eq!(a[1158], [1.5 / 12.0, 0.5 / 12.0]);
    }

    fn det(cx: f32, score: f32) -> PalmDetection {
        PalmDetection {
            cx,
            cy: 0.5,
            w: 0.2,
            h: 0.2,
            keypoints: [[cx, 0.5]; 7],
            score,
        }
    }

    /// Two overlapping boxes merge into their score-weighted mean; a distant one survives.
    #[test]
    fn weighted_nms_merges_overlaps() {
        let out = weighted_nms(vec![det(0.50, 0.9), det(0.52, 0.6), det(0.9, 0.7)], 0.3, 5);
        assert_eq!(out.len(), 2);
        assert!((out[0].cx - (0.5 * 0.9 + 0.52 * 0.6) / 1.5).abs() < 1e-6);
        assert_eq!(out[0].score, 0.9);
        assert_eq!(out[1].cx, 0.9);
        assert_eq!(
            weighted_nms(vec![det(0.1, 0.9), det(0.5, 0.8), det(0.9, 0.7)], 0.3, 2).len(),
            2
        );
    }

    /// Wrist below the middle finger (hand upright) needs no rotation; a hand pointing right
    /// needs +90° (clockwise on screen), one pointing left −90°.
    #[test]
    fn rotation_convention() {
        assert!(rotation_up((0.0, 10.0), (0.0, 0.0)).abs() < 1e-6);
        assert!((rotation_up((0.0, 0.0), (10.0, 0.0)) - std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        assert!((rotation_up((0.0, 0.0), (-10.0, 0.0)) + std::f32::consts::FRAC_PI_2).abs() < 1e-6);
        // The region's "up" (v decreasing) then points along from → to.
        let r = transform_rect(
            50.0,
            50.0,
            10.0,
            10.0,
            rotation_up((0.0, 0.0), (10.0, 0.0)),
            0.0,
            1.0,
        );
        let (top, bottom) = (r.to_image(0.5, 0.0), r.to_image(0.5, 1.0));
        assert!(top.0 > bottom.0 && (top.1 - bottom.1).abs() < 1e-4);
    }
}
