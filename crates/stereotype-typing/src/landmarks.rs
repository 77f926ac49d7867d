//! Stage 4b: fingertips from the learned hand landmarks (MediaPipe palm + 21-landmark models,
//! run by `stereotype-detect`), as an alternative or a complement to the depth fingertips of
//! [`crate::tips`].
//!
//! Per frame a [`stereotype_detect::hands::HandTracker`] runs on each rectified view (a region
//! of full width and rows `y0..`; landmarks are moved to full-image pixels by the region's
//! origin; the recogniser gives whole frames in the learned modes, because the palm detector
//! needs the palms, which lie below the keyboard's rows), the two views' hands are paired by rows and
//! triangulated ([`stereotype_detect::hands::stereo`], with the rectifier's geometry as a
//! [`RectifiedRig`]), and the five fingertip landmarks of each hand (4, 8, 12, 16, 20: thumb
//! to little finger) become [`Tip`]s whose finger is known: the hand from the handedness
//! label, the digit from the landmark.
//!
//! **Where the landmark is on the finger.** A tip landmark marks the end of the finger, so
//! its triangulated point lies on the fingertip's surface, a radius `r` from the centre of the
//! fingertip sphere along the distal phalanx. The centre is therefore taken `r` back along
//! the phalanx, from the tip landmark towards the distal joint (3, 7, 11, 15, 19), and the
//! pad is `r` below the centre — the convention of the depth tips (`Tip::set_radius`), so the
//! press detector and the height reference see the same quantity from both sources. Where the
//! joint is not triangulated, the centre is the landmark itself.
//!
//! **Handedness.** The models label hands as seen in a mirrored front view; a camera facing
//! the typist sees them the other way round (`stereotype_detect::hands`). Whether it does
//! follows from the keyboard's pose: the layout's `v` axis points towards the typist, so a
//! camera whose viewing direction has a component along `+v` looks at the typist from across
//! the keyboard ([`camera_faces_user`]; the simulator's rigs, which lean out over the far side
//! of the keyboard), and one looking along `−v` looks over the typist's shoulder. When both
//! hands of a frame come out with one label, they are told apart by their order along `u`.

use std::path::Path;

use nalgebra::{Point3, Vector3};
use stereotype_core::{Image, Rect, Rgb8};
use stereotype_detect::hands::stereo::{
    RectifiedRig, StereoHand, StereoMatchParams, match_and_triangulate,
};
use stereotype_detect::hands::{Hand, HandParams, HandTracker};
use stereotype_layout::{Finger, Hand as Side};

use crate::TypingError;
use crate::rectify::StereoGeometry;
use crate::register::KeyboardPose;
use crate::tips::Tip;

/// Landmark index of each fingertip, thumb (digit 1) to little finger (digit 5).
pub const TIP_LANDMARKS: [usize; 5] = [4, 8, 12, 16, 20];
/// Landmark index of each finger's distal joint (the joint below the tip landmark).
pub const DIP_LANDMARKS: [usize; 5] = [3, 7, 11, 15, 19];

/// Where the recogniser's fingertips come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum HandSource {
    /// Depth only: silhouette frontier points and the finger tracker (no models needed).
    #[default]
    Depth,
    /// The learned landmarks only: positions, heights and identities from the hand models.
    Landmarks,
    /// Depth tips for positions and heights; a depth tip near a landmark fingertip takes that
    /// landmark's finger; fingers without a depth tip take their landmark tip.
    Fused,
}

impl HandSource {
    /// The name used on command lines (`depth`, `landmarks`, `fused`).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            HandSource::Depth => "depth",
            HandSource::Landmarks => "landmarks",
            HandSource::Fused => "fused",
        }
    }

    /// Parses [`HandSource::name`].
    ///
    /// # Errors
    /// [`TypingError::InvalidParam`] for any other string.
    pub fn parse(s: &str) -> Result<Self, TypingError> {
        match s {
            "depth" => Ok(HandSource::Depth),
            "landmarks" => Ok(HandSource::Landmarks),
            "fused" => Ok(HandSource::Fused),
            _ => Err(TypingError::InvalidParam {
                name: "hands",
                got: s.to_string(),
                expected: "depth, landmarks or fused",
            }),
        }
    }

    /// Whether this source needs the hand models.
    #[must_use]
    pub fn needs_models(self) -> bool {
        self != HandSource::Depth
    }
}

/// Parameters of [`LandmarkTips`] and of the fused mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LandmarkParams {
    /// The hand tracker's parameters (MediaPipe's defaults; `camera_faces_user` is set from
    /// the keyboard's pose, whatever is given here).
    pub hands: HandParams,
    /// Pairing of the two views' hands.
    pub stereo: StereoMatchParams,
    /// Fingertip radius (mm) for the centre and pad correction (default 7.5, the depth tips'
    /// default).
    pub radius_mm: f64,
    /// Fused mode: a depth tip within this distance of a landmark fingertip in the left image
    /// takes its finger (px, default 12: about 4× the landmarks' median error of ≈3 px, and
    /// under half the ≈19 mm ≈ 25 px spacing of neighbouring fingertips at 450 mm).
    pub fuse_gate_px: f64,
    /// Fused mode: fingers with no depth tip take their landmark tip (default true).
    pub fill_in: bool,
}

impl Default for LandmarkParams {
    fn default() -> Self {
        Self {
            hands: HandParams::default(),
            stereo: StereoMatchParams::default(),
            radius_mm: 7.5,
            fuse_gate_px: 12.0,
            fill_in: true,
        }
    }
}

impl LandmarkParams {
    /// Checks every range (the tracker's own parameters included).
    ///
    /// # Errors
    /// [`TypingError::InvalidParam`] naming the field, or the tracker's
    /// [`TypingError::Hands`].
    pub fn validate(&self) -> Result<(), TypingError> {
        self.hands.validate()?;
        let bad = |name, got: f64, expected| {
            Err(TypingError::InvalidParam {
                name,
                got: got.to_string(),
                expected,
            })
        };
        if !(self.radius_mm > 2.0 && self.radius_mm < 20.0) {
            return bad("landmarks.radius_mm", self.radius_mm, "2 < value < 20 mm");
        }
        if !(self.fuse_gate_px > 0.0 && self.fuse_gate_px < 200.0) {
            return bad(
                "landmarks.fuse_gate_px",
                self.fuse_gate_px,
                "0 < value < 200 px",
            );
        }
        let s = &self.stereo;
        if !(s.max_row_error_px > 0.0 && s.max_row_error_px.is_finite()) {
            return bad(
                "landmarks.stereo.max_row_error_px",
                s.max_row_error_px,
                "a positive number of pixels",
            );
        }
        if !s.min_disparity_px.is_finite() {
            return bad(
                "landmarks.stereo.min_disparity_px",
                s.min_disparity_px,
                "a finite number of pixels",
            );
        }
        Ok(())
    }
}

/// A fingertip from the landmarks, with its finger.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LandmarkTip {
    /// Which finger (hand from the handedness, digit from the landmark).
    pub finger: Finger,
    /// The tip: `frontier` is the triangulated landmark, `center` the fingertip centre a
    /// radius behind it (see the module doc), `left_px` the landmark in the rectified left
    /// image (full-image pixels).
    pub tip: Tip,
}

/// The rectifier's geometry as `stereotype-detect`'s plain-number rig.
#[must_use]
pub fn rectified_rig(g: &StereoGeometry) -> RectifiedRig {
    RectifiedRig {
        fx: g.f,
        fy: g.f,
        cx_left: g.cx,
        cx_right: g.cx - g.doffs,
        cy: g.cy,
        baseline_mm: g.baseline_mm,
    }
}

/// Whether the rectified left camera faces the typist: its viewing direction (the camera's
/// `z` axis) points towards the typist, i.e. along the layout's `+v`. A camera looking
/// straight down (no `v` component) counts as not facing.
#[must_use]
pub fn camera_faces_user(pose: &KeyboardPose) -> bool {
    // Row 2 of R (keyboard → camera) is the camera's z axis in keyboard coordinates.
    pose.cam_from_keyboard.rotation[(2, 1)] > 1e-6
}

fn shifted(hands: &[Hand], origin: [usize; 2]) -> Vec<Hand> {
    let (ox, oy) = (origin[0] as f32, origin[1] as f32);
    hands
        .iter()
        .map(|h| {
            let mut h = h.clone();
            for l in &mut h.landmarks {
                l[0] += ox;
                l[1] += oy;
            }
            h
        })
        .collect()
}

/// The person's hand of a stereo pair: the labels when both views agree, else the mean of
/// the two models' scores read with `faces_user`.
fn side_of(l: &Hand, r: &Hand, faces_user: bool) -> Side {
    let looks_right = if (l.right_score > 0.5) == (r.right_score > 0.5) {
        l.right_score > 0.5
    } else {
        l.right_score + r.right_score > 1.0
    };
    if looks_right != faces_user {
        Side::Right
    } else {
        Side::Left
    }
}

/// One fingertip from its triangulated tip and distal-joint landmarks (camera frame, mm).
fn tip_from_points(
    tip: [f64; 3],
    joint: Option<[f64; 3]>,
    left_px: [f64; 2],
    disparity: f64,
    radius_mm: f64,
    pose: &KeyboardPose,
) -> Tip {
    let p = Point3::new(tip[0], tip[1], tip[2]);
    let axis = joint
        .map(|j| p.coords - Vector3::new(j[0], j[1], j[2]))
        .filter(|a| a.norm() > 1.0)
        .map(|a| a.normalize());
    let center = match axis {
        Some(a) => Point3::from(p.coords - a * radius_mm),
        None => p,
    };
    let [u, v, hc] = pose.to_keyboard(&center);
    Tip {
        left_px,
        disparity,
        radius_mm,
        center,
        frontier: p,
        pos_mm: [u, v],
        height_mm: hc - radius_mm,
    }
}

/// Fingertips of the hands seen in both rectified views.
///
/// `left` and `right` are the two views' hands in the coordinates of images whose pixel
/// `(0, 0)` is full-image pixel `origin` (the recogniser's region of interest); `faces_user`
/// reads the handedness scores (see the module doc). Tips whose landmark is not
/// triangulated (disparity ≤ 0) are left out; at most one tip per finger (when two hands get
/// one label, the one further along `u` is the right hand).
#[must_use]
pub fn tips_from_hands(
    geometry: &StereoGeometry,
    left: &[Hand],
    right: &[Hand],
    origin: [usize; 2],
    pose: &KeyboardPose,
    faces_user: bool,
    params: &LandmarkParams,
) -> Vec<LandmarkTip> {
    let rig = rectified_rig(geometry);
    let (l, r) = (shifted(left, origin), shifted(right, origin));
    let pairs: Vec<StereoHand> = match_and_triangulate(&rig, &l, &r, &params.stereo)
        .into_iter()
        .take(2)
        .collect();
    let mut sides: Vec<Side> = pairs
        .iter()
        .map(|s| side_of(&l[s.left], &r[s.right], faces_user))
        .collect();
    if pairs.len() == 2 && sides[0] == sides[1] {
        // One label for both: the hand further along u (the typist's right) is the right one.
        let mean_u = |s: &StereoHand| {
            let us: Vec<f64> = TIP_LANDMARKS
                .iter()
                .chain(&[0usize])
                .filter_map(|&k| s.points_mm[k])
                .map(|p| pose.to_keyboard(&Point3::new(p[0], p[1], p[2]))[0])
                .collect();
            us.iter().sum::<f64>() / us.len().max(1) as f64
        };
        let right_first = mean_u(&pairs[0]) > mean_u(&pairs[1]);
        sides = if right_first {
            vec![Side::Right, Side::Left]
        } else {
            vec![Side::Left, Side::Right]
        };
    }
    let mut out = Vec::with_capacity(10);
    for (s, side) in pairs.iter().zip(sides) {
        for (k, (&ti, &ji)) in TIP_LANDMARKS.iter().zip(&DIP_LANDMARKS).enumerate() {
            let Some(p) = s.points_mm[ti] else { continue };
            let (a, b) = (l[s.left].landmarks[ti], r[s.right].landmarks[ti]);
            let left_px = [f64::from(a[0]), f64::from(a[1])];
            let disparity = f64::from(a[0]) - f64::from(b[0]);
            let tip = tip_from_points(
                p,
                s.points_mm[ji],
                left_px,
                disparity,
                params.radius_mm,
                pose,
            );
            if tip.height_mm.is_finite() && tip.pos_mm.iter().all(|x| x.is_finite()) {
                out.push(LandmarkTip {
                    finger: Finger::new(side, k as u8 + 1),
                    tip,
                });
            }
        }
    }
    out
}

/// Runs the hand tracker on both rectified views and turns the landmarks into fingertips;
/// owns the two trackers (their tracking state) and the models.
#[derive(Debug)]
pub struct LandmarkTips {
    params: LandmarkParams,
    left: HandTracker,
    right: HandTracker,
    faces_user: bool,
    roi: Option<Rect>,
    hands: [Vec<Hand>; 2],
    tips: Vec<LandmarkTip>,
}

impl LandmarkTips {
    /// Loads the models from `dir` (one tracker per view).
    ///
    /// # Errors
    /// Invalid parameters; [`TypingError::Hands`] when a model file is missing (its message
    /// says how to fetch the files) or cannot be loaded.
    pub fn new(dir: &Path, params: LandmarkParams) -> Result<Self, TypingError> {
        params.validate()?;
        let left = HandTracker::new(dir, params.hands)?;
        let right = HandTracker::new(dir, params.hands)?;
        Ok(Self {
            faces_user: params.hands.camera_faces_user,
            params,
            left,
            right,
            roi: None,
            hands: [Vec::new(), Vec::new()],
            tips: Vec::new(),
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &LandmarkParams {
        &self.params
    }

    /// Whether the handedness is read for a camera facing the typist.
    #[must_use]
    pub fn faces_user(&self) -> bool {
        self.faces_user
    }

    /// Reads the handedness labels for the camera's pose relative to the keyboard (see
    /// [`camera_faces_user`]).
    pub fn set_pose(&mut self, pose: &KeyboardPose) {
        self.faces_user = camera_faces_user(pose);
        self.left.set_camera_faces_user(self.faces_user);
        self.right.set_camera_faces_user(self.faces_user);
    }

    /// The last frame's hands in the left and right view (region coordinates).
    #[must_use]
    pub fn hands(&self) -> (&[Hand], &[Hand]) {
        (&self.hands[0], &self.hands[1])
    }

    /// Fingertips of one rectified pair: `left` and `right` are the region `roi` of the
    /// rectified views. A change of region restarts tracking (the palm detector runs again).
    ///
    /// # Errors
    /// [`TypingError::Hands`] only if a model fails to run.
    pub fn detect(
        &mut self,
        left: &Image<Rgb8>,
        right: &Image<Rgb8>,
        roi: Rect,
        geometry: &StereoGeometry,
        pose: &KeyboardPose,
    ) -> Result<&[LandmarkTip], TypingError> {
        if self.roi != Some(roi) {
            self.left.reset();
            self.right.reset();
            self.roi = Some(roi);
        }
        self.hands[0] = self.left.process(&left.view())?;
        self.hands[1] = self.right.process(&right.view())?;
        self.tips = tips_from_hands(
            geometry,
            &self.hands[0],
            &self.hands[1],
            [roi.x, roi.y],
            pose,
            self.faces_user,
            &self.params,
        );
        Ok(&self.tips)
    }
}

/// Fused identities: per finger (`Finger::ALL` order) the depth tip to use, or a landmark tip.
///
/// `depth` are the frame's depth tips and `ids` the finger tracker's assignment of them;
/// `marks` the landmark tips. Depth and landmark tips are paired one to one, nearest first,
/// within `params.fuse_gate_px` in the left image: a paired depth tip takes the landmark's
/// finger. Then every finger still free takes the depth tip the tracker gave it, if that tip
/// is unpaired; then, with `params.fill_in`, its landmark tip.
#[must_use]
pub fn fuse(
    depth: &[Tip],
    ids: &[Option<usize>; 10],
    marks: &[LandmarkTip],
    params: &LandmarkParams,
) -> [Option<FusedTip>; 10] {
    let mut pairs = Vec::new();
    for (j, d) in depth.iter().enumerate() {
        for (k, m) in marks.iter().enumerate() {
            let e = (d.left_px[0] - m.tip.left_px[0]).hypot(d.left_px[1] - m.tip.left_px[1]);
            if e <= params.fuse_gate_px {
                pairs.push((e, j, k));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: [Option<FusedTip>; 10] = [None; 10];
    let mut depth_used = vec![false; depth.len()];
    let mut mark_used = vec![false; marks.len()];
    for (_, j, k) in pairs {
        let i = marks[k].finger.index();
        if depth_used[j] || mark_used[k] || out[i].is_some() {
            continue;
        }
        depth_used[j] = true;
        mark_used[k] = true;
        out[i] = Some(FusedTip::Depth(j));
    }
    for (i, id) in ids.iter().enumerate() {
        if let Some(j) = *id
            && out[i].is_none()
            && depth_used.get(j) == Some(&false)
        {
            depth_used[j] = true;
            out[i] = Some(FusedTip::Depth(j));
        }
    }
    if params.fill_in {
        for (k, m) in marks.iter().enumerate() {
            let i = m.finger.index();
            if !mark_used[k] && out[i].is_none() {
                out[i] = Some(FusedTip::Landmark(k));
            }
        }
    }
    out
}

/// A finger's tip in the fused mode (see [`fuse`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FusedTip {
    /// Index into the depth tips.
    Depth(usize),
    /// Index into the landmark tips.
    Landmark(usize),
}

#[cfg(test)]
mod tests {
    //! The landmark → fingertip conversion on hands built by projecting known 3D points into
    //! both rectified views (analytic truth), and the fused assignment on constructed tips.
    use super::*;
    use nalgebra::Matrix3;
    use stereotype_core::Size;
    use stereotype_detect::hands::{Handedness, NUM_LANDMARKS, Roi};
    use stereotype_geom::Pose;

    fn geometry() -> StereoGeometry {
        StereoGeometry {
            f: 450.0,
            cx: 320.0,
            cy: 240.0,
            doffs: 3.0,
            baseline_mm: 60.0,
            size: Size::new(640, 480),
        }
    }

    /// A camera above the far side of the keyboard looking down, tilted 35° from vertical
    /// towards the typist (the simulator's default rig): `u` runs along the image's x, `v`
    /// (towards the typist) down the image and away from the camera.
    fn pose_facing() -> KeyboardPose {
        let t = 35f64.to_radians();
        let u = Vector3::new(1.0, 0.0, 0.0);
        let v = Vector3::new(0.0, t.cos(), t.sin());
        let z = u.cross(&v);
        KeyboardPose {
            cam_from_keyboard: Pose::new(
                Matrix3::from_columns(&[u, v, z]),
                Vector3::new(150.0, -20.0, 450.0),
            ),
            printed: false,
            score: 1.0,
        }
    }

    fn project(g: &StereoGeometry, p: &Point3<f64>, right: bool) -> [f32; 3] {
        let (x, y, d) = g.project(p).unwrap();
        let x = if right { x - d } else { x };
        [x as f32, y as f32, 0.0]
    }

    /// A hand whose landmark `k` sits at `pts[k]` (camera frame), seen in one view of a region
    /// whose origin is `origin`, with the model's score `right_score`.
    fn hand(
        g: &StereoGeometry,
        pts: &[Point3<f64>],
        right: bool,
        origin: [usize; 2],
        score: f32,
    ) -> Hand {
        let mut landmarks = [[0.0f32; 3]; NUM_LANDMARKS];
        for (l, p) in landmarks.iter_mut().zip(pts) {
            *l = project(g, p, right);
            l[0] -= origin[0] as f32;
            l[1] -= origin[1] as f32;
        }
        Hand {
            landmarks,
            world_m: [[0.0; 3]; NUM_LANDMARKS],
            presence: 1.0,
            right_score: score,
            handedness: Handedness::Left,
            roi: Roi {
                cx: 0.0,
                cy: 0.0,
                size: 1.0,
                rotation: 0.0,
            },
        }
    }

    /// 21 points of a hand resting over the keys at `u0`: each finger's distal joint 20 mm
    /// behind (towards the typist) and 6 mm above its tip landmark.
    fn hand_points(pose: &KeyboardPose, u0: f64) -> Vec<Point3<f64>> {
        hand_points_at(pose, u0, 0.0)
    }

    /// [`hand_points`] moved `dv` mm along `v` (other image rows).
    fn hand_points_at(pose: &KeyboardPose, u0: f64, dv: f64) -> Vec<Point3<f64>> {
        let pose = &KeyboardPose {
            cam_from_keyboard: stereotype_geom::Pose::new(
                pose.cam_from_keyboard.rotation,
                pose.cam_from_keyboard.translation
                    + pose.cam_from_keyboard.rotation * Vector3::new(0.0, dv, 0.0),
            ),
            ..*pose
        };
        let mut pts = vec![pose.to_camera(u0, 110.0, 40.0); NUM_LANDMARKS];
        for (k, (&t, &j)) in TIP_LANDMARKS.iter().zip(&DIP_LANDMARKS).enumerate() {
            let u = u0 + 19.0 * k as f64;
            pts[t] = pose.to_camera(u, 60.0, 10.0 + k as f64);
            pts[j] = pose.to_camera(u, 80.0, 16.0 + k as f64);
            pts[j - 1] = pose.to_camera(u, 95.0, 25.0);
            pts[j - 2] = pose.to_camera(u, 105.0, 30.0);
        }
        pts
    }

    /// Known 3D tips come back through the projections: the triangulated landmark to 0.01 mm
    /// (f32 pixels: ~3e-5 px times dZ/dd ≈ Z²/(f·B) ≈ 8 mm/px), the centre a radius back along
    /// the phalanx (tip − joint is (0, −20, −6) mm in (u, v, height), so the centre is 7.5 mm
    /// along it from the tip), the pad 7.5 mm under the centre, the finger from the digit and
    /// the handedness read for a camera facing the typist; the region's origin is undone.
    #[test]
    fn landmark_tips_match_analytic_truth() {
        let (g, pose) = (geometry(), pose_facing());
        assert!(camera_faces_user(&pose));
        // Looking along −v (over the typist's shoulder): not facing.
        let mut behind = pose;
        behind.cam_from_keyboard.rotation = Matrix3::from_columns(&[
            Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(0.0, 0.819, -0.574),
            Vector3::new(1.0, 0.0, 0.0).cross(&Vector3::new(0.0, 0.819, -0.574)),
        ]);
        assert!(!camera_faces_user(&behind));
        let origin = [0, 100];
        let pts = hand_points(&pose, 100.0);
        // Score 0.9 = "looks right" in a mirrored view = the person's left hand when facing.
        let l = hand(&g, &pts, false, origin, 0.9);
        let r = hand(&g, &pts, true, origin, 0.9);
        let params = LandmarkParams::default();
        let tips = tips_from_hands(&g, &[l], &[r], origin, &pose, true, &params);
        assert_eq!(tips.len(), 5);
        let len = (20f64 * 20.0 + 6.0 * 6.0).sqrt();
        for (k, t) in tips.iter().enumerate() {
            assert_eq!(t.finger, Finger::new(Side::Left, k as u8 + 1));
            let p = pts[TIP_LANDMARKS[k]];
            assert!(
                (t.tip.frontier - p).norm() < 1e-2,
                "{:?} vs {p:?}",
                t.tip.frontier
            );
            let [u, v, h] = pose.to_keyboard(&t.tip.center);
            let r = params.radius_mm;
            let u0 = 100.0 + 19.0 * k as f64;
            assert!((u - u0).abs() < 1e-2, "u {u} vs {u0}");
            assert!((v - (60.0 + r * 20.0 / len)).abs() < 1e-2, "v {v}");
            let hc = 10.0 + k as f64 + r * 6.0 / len;
            assert!((h - hc).abs() < 1e-2, "centre height {h} vs {hc}");
            assert!((t.tip.height_mm - (hc - r)).abs() < 1e-2);
            assert_eq!(t.tip.pos_mm, [u, v]);
            // left_px is in full-image pixels.
            let (x, y, d) = g.project(&p).unwrap();
            assert!((t.tip.left_px[0] - x).abs() < 1e-3 && (t.tip.left_px[1] - y).abs() < 1e-3);
            assert!((t.tip.disparity - d).abs() < 1e-3);
        }
        // The same images from a first-person camera: the label is the person's right hand.
        let l = hand(&g, &pts, false, origin, 0.9);
        let r = hand(&g, &pts, true, origin, 0.9);
        let tips = tips_from_hands(&g, &[l], &[r], origin, &pose, false, &params);
        assert!(tips.iter().all(|t| t.finger.hand == Side::Right));
    }

    /// Two hands with the same label are told apart by their order along `u`; a right view
    /// 30 rows off pairs with nothing (no tips, no panic).
    #[test]
    fn one_label_for_two_hands_splits_by_u_and_unpaired_hands_give_nothing() {
        let (g, pose) = (geometry(), pose_facing());
        // The second hand 30 mm nearer the typist: on other rows, as real hands are.
        let (a, b) = (hand_points(&pose, 40.0), hand_points_at(&pose, 250.0, 30.0));
        let left = [
            hand(&g, &b, false, [0, 0], 0.2),
            hand(&g, &a, false, [0, 0], 0.2),
        ];
        let right = [
            hand(&g, &a, true, [0, 0], 0.2),
            hand(&g, &b, true, [0, 0], 0.2),
        ];
        let params = LandmarkParams::default();
        let tips = tips_from_hands(&g, &left, &right, [0, 0], &pose, true, &params);
        assert_eq!(tips.len(), 10);
        for t in &tips {
            let expect = if t.tip.pos_mm[0] < 200.0 {
                Side::Left
            } else {
                Side::Right
            };
            assert_eq!(t.finger.hand, expect, "{:?}", t.tip.pos_mm);
        }
        let mut off = hand(&g, &a, true, [0, 0], 0.2);
        off.landmarks.iter_mut().for_each(|l| l[1] += 30.0);
        assert!(tips_from_hands(&g, &left[1..], &[off], [0, 0], &pose, true, &params).is_empty());
        assert!(tips_from_hands(&g, &[], &[], [0, 0], &pose, true, &params).is_empty());
    }

    fn tip_at(x: f64, y: f64) -> Tip {
        Tip {
            left_px: [x, y],
            disparity: 60.0,
            radius_mm: 7.5,
            center: Point3::new(0.0, 0.0, 450.0),
            frontier: Point3::new(0.0, 0.0, 450.0),
            pos_mm: [x, y],
            height_mm: 0.0,
        }
    }

    /// Depth tips near a landmark take its finger (overriding the tracker), a depth tip with
    /// no landmark near keeps the tracker's finger if free, a landmark with no depth tip fills
    /// its finger only with `fill_in`.
    #[test]
    fn fuse_takes_landmark_fingers_then_tracker_then_fill_ins() {
        let depth = [
            tip_at(100.0, 50.0),
            tip_at(130.0, 52.0),
            tip_at(300.0, 60.0),
        ];
        let l = |d: u8, x: f64, y: f64| LandmarkTip {
            finger: Finger::new(Side::Left, d),
            tip: tip_at(x, y),
        };
        // Landmarks: L2 near depth 0, L3 near depth 1, L5 with no depth tip near.
        let marks = [l(2, 103.0, 48.0), l(3, 128.0, 55.0), l(5, 200.0, 40.0)];
        // The tracker swapped 0 and 1 (L3, L2) and gave depth 2 to R2.
        let mut ids = [None; 10];
        ids[2] = Some(0);
        ids[1] = Some(1);
        ids[6] = Some(2);
        let params = LandmarkParams::default();
        let f = fuse(&depth, &ids, &marks, &params);
        assert_eq!(f[1], Some(FusedTip::Depth(0)));
        assert_eq!(f[2], Some(FusedTip::Depth(1)));
        assert_eq!(f[6], Some(FusedTip::Depth(2)));
        assert_eq!(f[4], Some(FusedTip::Landmark(2)));
        assert_eq!(f.iter().filter(|x| x.is_some()).count(), 4);
        let f = fuse(
            &depth,
            &ids,
            &marks,
            &LandmarkParams {
                fill_in: false,
                ..params
            },
        );
        assert_eq!(f[4], None);
        // Nothing at all: nothing assigned.
        assert!(
            fuse(&[], &[None; 10], &[], &params)
                .iter()
                .all(Option::is_none)
        );
    }

    #[test]
    fn names_round_trip_and_bad_params_are_refused() {
        for s in [HandSource::Depth, HandSource::Landmarks, HandSource::Fused] {
            assert_eq!(HandSource::parse(s.name()).unwrap(), s);
        }
        assert!(HandSource::parse("both").is_err());
        assert!(LandmarkParams::default().validate().is_ok());
        for p in [
            LandmarkParams {
                radius_mm: f64::NAN,
                ..Default::default()
            },
            LandmarkParams {
                fuse_gate_px: 0.0,
                ..Default::default()
            },
        ] {
            assert!(p.validate().is_err());
        }
    }

    /// Missing model files are an error that says how to get them.
    #[test]
    fn missing_models_say_how_to_get_them() {
        let dir = tempfile::tempdir().unwrap();
        let e = LandmarkTips::new(dir.path(), LandmarkParams::default()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("fetch-models.sh"), "{msg}");
    }
}
