//! The keypoint record shared by every detector.

/// A detected feature point, in the coordinates of the full-resolution image (x right, y down,
/// pixel centres on integers; DESIGN.md §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeyPoint {
    /// Column, pixels.
    pub x: f32,
    /// Row, pixels.
    pub y: f32,
    /// Diameter of the meaningful neighbourhood, pixels (OpenCV `KeyPoint::size`).
    pub size: f32,
    /// Orientation in degrees in `[0, 360)`, measured from +x towards +y; `None` for detectors
    /// without orientation (FAST).
    pub angle_deg: Option<f32>,
    /// Detector response: larger is stronger (FAST score, Harris measure for ORB).
    pub response: f32,
    /// Pyramid level the point was detected in (0 = full resolution).
    pub octave: u8,
}

/// Keep the `n` strongest keypoints (by response, ties broken by original order so the result
/// is deterministic). Order of the survivors is by decreasing response.
pub fn retain_best(kps: &mut Vec<KeyPoint>, n: usize) {
    if kps.len() <= n {
        return;
    }
    let mut idx: Vec<usize> = (0..kps.len()).collect();
    // (response descending, index ascending) is a total order with distinct keys, so a
    // selection followed by sorting only the kept part gives the full sort's first `n`.
    let order = |a: &usize, b: &usize| kps[*b].response.total_cmp(&kps[*a].response).then(a.cmp(b));
    if n == 0 {
        kps.clear();
        return;
    }
    idx.select_nth_unstable_by(n - 1, order);
    idx.truncate(n);
    idx.sort_unstable_by(order);
    let out: Vec<KeyPoint> = idx.iter().map(|&i| kps[i]).collect();
    *kps = out;
}
