//! Hand landmarks with the MediaPipe hand models (palm detector + 21-landmark model), run by
//! our own [`crate::tflite`] interpreter.
//!
//! The scheme is MediaPipe's hand-tracking graph (`mediapipe/modules/hand_landmark/`,
//! 0.10.21): when fewer than `max_hands` hands are tracked, the palm detector runs on the
//! letterboxed frame ([`palm`]: anchors, weighted NMS, rotated hand region); each hand region
//! is cropped rotated to 224×224 ([`crop`]) and the landmark model gives 21 landmarks, a
//! presence probability and a handedness score; the next frame's region comes from the
//! landmarks themselves (tracking), until presence drops below its threshold. A region can
//! also be given directly ([`HandTracker::landmarks_in`]), e.g. from a depth-segmented hand.
//! [`stereo`] pairs the hands of two rectified views and triangulates them; [`smooth`] is the
//! One-Euro filter with its latency.
//!
//! Coordinates are image pixels with pixel centres at integers; landmark `z` is MediaPipe's
//! relative depth (wrist = 0, smaller = nearer the camera) in the same pixel scale.
//!
//! **Handedness.** The model was trained on mirrored selfie images: its score is the
//! probability of a right hand as a hand *looks* in a mirrored front view. A camera that looks
//! the same way as the person (first-person, over the shoulder) sees hands the same way round,
//! so there the score is the person's hand; a camera facing the person, unmirrored, sees them
//! the other way round. [`HandParams::camera_faces_user`] selects this. Checked on the OAK-D
//! first-person `pov_hands` pair (the hand on the left of the image is labelled left).

pub mod crop;
pub mod models;
pub mod palm;
pub mod smooth;
pub mod stereo;

use std::path::Path;

use stereotype_core::{ImageView, Rgb8};

pub use crop::{Border, Roi};

use crate::tflite::{Model, ModelError};

/// Landmarks per hand.
pub const NUM_LANDMARKS: usize = 21;
/// Input side of the landmark model.
pub const LANDMARK_INPUT: usize = 224;

/// The 21 landmarks' skeleton edges (MediaPipe `HAND_CONNECTIONS`): wrist 0, thumb 1-4,
/// index 5-8, middle 9-12, ring 13-16, pinky 17-20.
pub const CONNECTIONS: [(usize, usize); 21] = [
    (0, 1),
    (1, 2),
    (2, 3),
    (3, 4),
    (0, 5),
    (5, 6),
    (6, 7),
    (7, 8),
    (5, 9),
    (9, 10),
    (10, 11),
    (11, 12),
    (9, 13),
    (13, 14),
    (14, 15),
    (15, 16),
    (13, 17),
    (0, 17),
    (17, 18),
    (18, 19),
    (19, 20),
];

/// Errors of the hand pipeline.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HandsError {
    /// Loading or running a model failed (including a missing model file, whose message says
    /// how to get it).
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A parameter is outside its range.
    #[error("{name} = {got}: expected {expected}")]
    InvalidParam {
        /// Parameter name.
        name: &'static str,
        /// Value given.
        got: String,
        /// Allowed range.
        expected: &'static str,
    },
    /// A model file does not have the inputs/outputs of the MediaPipe model it should be.
    #[error("{model}: {what}")]
    WrongModel {
        /// The model file name.
        model: &'static str,
        /// What differs.
        what: String,
    },
}

/// Which variant of a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// Smaller and faster.
    Lite,
    /// More accurate.
    Full,
}

/// Which hand.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Handedness {
    /// The person's left hand.
    Left,
    /// The person's right hand.
    Right,
}

/// Parameters of [`HandTracker`]; defaults are MediaPipe's (`hand_landmark_tracking_cpu`,
/// `palm_detection_cpu`, `hand_landmark_landmarks_to_roi`, 0.10.21).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandParams {
    /// Palm detector variant (MediaPipe's default model complexity 1: full).
    pub palm: Variant,
    /// Landmark model variant (complexity 1: full).
    pub landmark: Variant,
    /// Most hands tracked (MediaPipe `num_hands` default 2).
    pub max_hands: usize,
    /// Palm score threshold (MediaPipe `min_detection_confidence` 0.5).
    pub min_palm_score: f32,
    /// Weighted-NMS overlap (MediaPipe `min_suppression_threshold` 0.3).
    pub nms_iou: f32,
    /// Presence below which a hand is dropped (MediaPipe `min_tracking_confidence` 0.5).
    pub min_presence: f32,
    /// Palm box → hand region scale (2.6) and shift along the hand's axis in box heights (−0.5).
    pub palm_scale: f32,
    /// See `palm_scale`.
    pub palm_shift_y: f32,
    /// Landmarks → next region scale (2.0) and shift (−0.1).
    pub track_scale: f32,
    /// See `track_scale`.
    pub track_shift_y: f32,
    /// Overlap (IoU of the regions' bounding boxes) above which a new palm is the same hand as
    /// a tracked one (MediaPipe's `AssociationNormRectCalculator`, 0.5).
    pub same_hand_iou: f32,
    /// Whether the camera faces the person, unmirrored (the handedness label then flips); see
    /// the module doc. `false`: first-person, over-the-shoulder or mirrored selfie frames.
    pub camera_faces_user: bool,
    /// Also run the palm detector on two squares of side ⅚·min(width, height) in the bottom
    /// corners of the frame and merge all detections. Not in MediaPipe: in a letterboxed 4:3
    /// frame a palm is small for the detector, and hands over a keyboard (or in a first-person
    /// view) are in the lower part of the frame. On the OAK-D `pov_hands` left frame the
    /// person's left hand scores 0.20 in the whole frame, 0.63 in the bottom-left square.
    /// Triples the palm cost, paid only while fewer than `max_hands` hands are tracked.
    pub palm_tiles: bool,
}

impl Default for HandParams {
    fn default() -> Self {
        Self {
            palm: Variant::Full,
            landmark: Variant::Full,
            max_hands: 2,
            min_palm_score: 0.5,
            nms_iou: 0.3,
            min_presence: 0.5,
            palm_scale: 2.6,
            palm_shift_y: -0.5,
            track_scale: 2.0,
            track_shift_y: -0.1,
            same_hand_iou: 0.5,
            camera_faces_user: false,
            palm_tiles: true,
        }
    }
}

impl HandParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`HandsError::InvalidParam`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), HandsError> {
        let unit = |name: &'static str, v: f32| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(HandsError::InvalidParam {
                    name,
                    got: v.to_string(),
                    expected: "a value in [0, 1]",
                })
            }
        };
        if self.max_hands == 0 || self.max_hands > 16 {
            return Err(HandsError::InvalidParam {
                name: "max_hands",
                got: self.max_hands.to_string(),
                expected: "1..=16",
            });
        }
        unit("min_palm_score", self.min_palm_score)?;
        unit("nms_iou", self.nms_iou)?;
        unit("min_presence", self.min_presence)?;
        unit("same_hand_iou", self.same_hand_iou)?;
        for (name, v) in [
            ("palm_scale", self.palm_scale),
            ("track_scale", self.track_scale),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(HandsError::InvalidParam {
                    name,
                    got: v.to_string(),
                    expected: "a positive scale",
                });
            }
        }
        for (name, v) in [
            ("palm_shift_y", self.palm_shift_y),
            ("track_shift_y", self.track_shift_y),
        ] {
            if !v.is_finite() || v.abs() > 2.0 {
                return Err(HandsError::InvalidParam {
                    name,
                    got: v.to_string(),
                    expected: "a shift in [-2, 2] box heights",
                });
            }
        }
        Ok(())
    }
}

/// One hand in one view.
#[derive(Clone, Debug, PartialEq)]
pub struct Hand {
    /// 21 landmarks: x, y in image pixels, z relative depth in the same scale.
    pub landmarks: [[f32; 3]; NUM_LANDMARKS],
    /// World landmarks (metres, origin near the hand's centre; the model's `Identity_3`).
    pub world_m: [[f32; 3]; NUM_LANDMARKS],
    /// Presence probability.
    pub presence: f32,
    /// The model's handedness score (probability of "right" as seen in a mirrored front view).
    pub right_score: f32,
    /// The person's hand, given [`HandParams::camera_faces_user`].
    pub handedness: Handedness,
    /// The region the landmarks were computed in.
    pub roi: Roi,
}

/// Palm detector + landmark model + tracking state, with reusable input buffers.
#[derive(Debug)]
pub struct HandTracker {
    params: HandParams,
    palm: Model,
    landmark: Model,
    anchors: Vec<[f32; 2]>,
    input: Vec<f32>,
    tracked: Vec<Roi>,
}

fn check_io(
    m: &Model,
    name: &'static str,
    input: usize,
    outputs: &[usize],
) -> Result<(), HandsError> {
    let ins = m.inputs();
    let outs = m.outputs();
    let ok = ins.len() == 1
        && ins[0].shape == [1, input, input, 3]
        && outs.len() == outputs.len()
        && outs.iter().zip(outputs).all(|(o, &n)| o.len() == n);
    if ok {
        Ok(())
    } else {
        Err(HandsError::WrongModel {
            model: name,
            what: format!("inputs {ins:?}, outputs {outs:?}"),
        })
    }
}

impl HandTracker {
    /// Loads the two models from `dir` (see [`models::default_dir`]).
    ///
    /// # Errors
    /// [`HandsError::InvalidParam`] from [`HandParams::validate`]; [`HandsError::Model`] with
    /// [`ModelError::MissingModel`] (whose message says how to fetch the files) or a load
    /// error; [`HandsError::WrongModel`] when a file has other inputs/outputs.
    pub fn new(dir: &Path, params: HandParams) -> Result<Self, HandsError> {
        params.validate()?;
        let (pn, ln) = (
            if params.palm == Variant::Full {
                models::PALM_FULL
            } else {
                models::PALM_LITE
            },
            if params.landmark == Variant::Full {
                models::LANDMARK_FULL
            } else {
                models::LANDMARK_LITE
            },
        );
        let palm = Model::load(dir.join(pn))?;
        check_io(
            &palm,
            pn,
            palm::PALM_INPUT,
            &[palm::NUM_ANCHORS * palm::NUM_COORDS, palm::NUM_ANCHORS],
        )?;
        let landmark = Model::load(dir.join(ln))?;
        check_io(&landmark, ln, LANDMARK_INPUT, &[63, 1, 1, 63])?;
        Ok(Self {
            params,
            palm,
            landmark,
            anchors: palm::anchors(),
            input: Vec::new(),
            tracked: Vec::new(),
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &HandParams {
        &self.params
    }

    /// Sets [`HandParams::camera_faces_user`] (how the handedness label is read) without
    /// reloading the models, e.g. once a rig's pose relative to the person is known.
    pub fn set_camera_faces_user(&mut self, faces_user: bool) {
        self.params.camera_faces_user = faces_user;
    }

    /// Forgets the tracked hands (the next [`HandTracker::process`] runs the palm detector).
    pub fn reset(&mut self) {
        self.tracked.clear();
    }

    /// Palm detections on the whole (letterboxed) image, and on its bottom squares with
    /// [`HandParams::palm_tiles`], with their hand regions in image pixels, best first. The
    /// detection boxes of the tiles are in their own square's normalised coordinates.
    ///
    /// # Errors
    /// Only if the model fails to run (cannot happen for a model accepted by `new`).
    pub fn detect_palms(
        &mut self,
        img: &ImageView<'_, Rgb8>,
    ) -> Result<Vec<(palm::PalmDetection, Roi)>, HandsError> {
        let (w, h) = (img.width(), img.height());
        let mut found = self.detect_palms_in(img, &Roi::whole_image(w, h))?;
        if self.params.palm_tiles {
            let side = w.min(h) as f32 * 5.0 / 6.0;
            let cy = h as f32 - side / 2.0 - 0.5;
            for cx in [side / 2.0 - 0.5, w as f32 - side / 2.0 - 0.5] {
                found.extend(self.detect_palms_in(
                    img,
                    &Roi {
                        cx,
                        cy,
                        size: side,
                        rotation: 0.0,
                    },
                )?);
            }
            // Merge the same palm seen in several squares: keep the best-scoring region.
            found.sort_by(|a, b| b.0.score.total_cmp(&a.0.score));
            let mut kept: Vec<(palm::PalmDetection, Roi)> = Vec::new();
            for f in found {
                if kept
                    .iter()
                    .all(|k| roi_iou(&k.1, &f.1) <= self.params.same_hand_iou)
                {
                    kept.push(f);
                }
            }
            found = kept;
        }
        Ok(found)
    }

    /// Palm detections inside a square `region` of the image (unrotated; outside the image
    /// reads black), with their hand regions in image pixels, best first.
    ///
    /// # Errors
    /// Only if the model fails to run.
    pub fn detect_palms_in(
        &mut self,
        img: &ImageView<'_, Rgb8>,
        region: &Roi,
    ) -> Result<Vec<(palm::PalmDetection, Roi)>, HandsError> {
        let letterbox = Roi {
            rotation: 0.0,
            ..*region
        };
        crop::sample_roi(
            img,
            &letterbox,
            palm::PALM_INPUT,
            Border::Zero,
            &mut self.input,
        );
        self.palm.run(&[&self.input])?;
        let dets = palm::decode(
            &self.anchors,
            self.palm.output(0)?,
            self.palm.output(1)?,
            self.params.min_palm_score,
        );
        let dets = palm::weighted_nms(dets, self.params.nms_iou, self.params.max_hands.max(1) * 4);
        let p = &self.params;
        Ok(dets
            .into_iter()
            .map(|d| {
                let (cx, cy) = letterbox.to_image(d.cx, d.cy);
                let (w, h) = (d.w * letterbox.size, d.h * letterbox.size);
                let wrist = letterbox.to_image(d.keypoints[0][0], d.keypoints[0][1]);
                let middle = letterbox.to_image(d.keypoints[2][0], d.keypoints[2][1]);
                let rot = palm::rotation_up(wrist, middle);
                (
                    d,
                    palm::transform_rect(cx, cy, w, h, rot, p.palm_shift_y, p.palm_scale),
                )
            })
            .collect())
    }

    /// Runs the landmark model in `roi`.
    ///
    /// # Errors
    /// Only if the model fails to run.
    pub fn landmarks_in(
        &mut self,
        img: &ImageView<'_, Rgb8>,
        roi: &Roi,
    ) -> Result<Hand, HandsError> {
        crop::sample_roi(img, roi, LANDMARK_INPUT, Border::Replicate, &mut self.input);
        self.landmark.run(&[&self.input])?;
        let raw = self.landmark.output(0)?;
        let n = LANDMARK_INPUT as f32;
        let mut landmarks = [[0.0f32; 3]; NUM_LANDMARKS];
        for (l, r) in landmarks.iter_mut().zip(raw.chunks_exact(3)) {
            let (x, y) = roi.to_image(r[0] / n, r[1] / n);
            *l = [x, y, r[2] / n * roi.size];
        }
        let mut world_m = [[0.0f32; 3]; NUM_LANDMARKS];
        for (w, r) in world_m
            .iter_mut()
            .zip(self.landmark.output(3)?.chunks_exact(3))
        {
            *w = [r[0], r[1], r[2]];
        }
        let presence = self.landmark.output(1)?[0];
        let right_score = self.landmark.output(2)?[0];
        let looks_right = right_score > 0.5;
        let handedness = if looks_right != self.params.camera_faces_user {
            Handedness::Right
        } else {
            Handedness::Left
        };
        Ok(Hand {
            landmarks,
            world_m,
            presence,
            right_score,
            handedness,
            roi: *roi,
        })
    }

    /// One frame of MediaPipe's tracking scheme: landmarks in the regions tracked from the
    /// previous frame, the palm detector when fewer than `max_hands` remain, new palms that
    /// overlap a tracked hand dropped, hands below `min_presence` dropped.
    ///
    /// # Errors
    /// Only if a model fails to run.
    pub fn process(&mut self, img: &ImageView<'_, Rgb8>) -> Result<Vec<Hand>, HandsError> {
        let mut rois = std::mem::take(&mut self.tracked);
        if rois.len() < self.params.max_hands {
            for (_, roi) in self.detect_palms(img)? {
                if rois.len() >= self.params.max_hands {
                    break;
                }
                if rois
                    .iter()
                    .all(|r| roi_iou(r, &roi) <= self.params.same_hand_iou)
                {
                    rois.push(roi);
                }
            }
        }
        let mut hands: Vec<Hand> = Vec::new();
        for roi in rois {
            let hand = self.landmarks_in(img, &roi)?;
            if hand.presence < self.params.min_presence {
                continue;
            }
            let next = roi_from_landmarks(
                &hand.landmarks,
                self.params.track_scale,
                self.params.track_shift_y,
            );
            // Two regions converging on one hand: keep the first (higher-ranked) one.
            if self
                .tracked
                .iter()
                .any(|r| roi_iou(r, &next) > self.params.same_hand_iou)
            {
                continue;
            }
            self.tracked.push(next);
            hands.push(hand);
        }
        Ok(hands)
    }
}

/// IoU of the axis-aligned bounding boxes of two regions.
#[must_use]
pub fn roi_iou(a: &Roi, b: &Roi) -> f32 {
    let bbox = |r: &Roi| {
        let c = r.corners();
        let xs = c.map(|p| p.0);
        let ys = c.map(|p| p.1);
        let f = |v: [f32; 4], m: fn(f32, f32) -> f32| v.into_iter().reduce(m).unwrap_or(0.0);
        (
            f(xs, f32::min),
            f(ys, f32::min),
            f(xs, f32::max),
            f(ys, f32::max),
        )
    };
    let (a, b) = (bbox(a), bbox(b));
    let iw = (a.2.min(b.2) - a.0.max(b.0)).max(0.0);
    let ih = (a.3.min(b.3) - a.1.max(b.1)).max(0.0);
    let inter = iw * ih;
    let union = (a.2 - a.0) * (a.3 - a.1) + (b.2 - b.0) * (b.3 - b.1) - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// The next frame's region from landmarks (MediaPipe `hand_landmark_landmarks_to_roi`): rotation
/// from wrist (0) to middle-finger base (9); the rotated bounding box of the palm and finger-base
/// landmarks (0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18); shifted by `shift_y` heights, squared,
/// scaled.
#[must_use]
pub fn roi_from_landmarks(lm: &[[f32; 3]; NUM_LANDMARKS], scale: f32, shift_y: f32) -> Roi {
    const SUBSET: [usize; 12] = [0, 1, 2, 3, 5, 6, 9, 10, 13, 14, 17, 18];
    let rot = palm::rotation_up((lm[0][0], lm[0][1]), (lm[9][0], lm[9][1]));
    let (s, c) = rot.sin_cos();
    // Axis-aligned box centre of the subset, then the box in the frame rotated by −rot there.
    let (mut x0, mut x1, mut y0, mut y1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    for &k in &SUBSET {
        x0 = x0.min(lm[k][0]);
        x1 = x1.max(lm[k][0]);
        y0 = y0.min(lm[k][1]);
        y1 = y1.max(lm[k][1]);
    }
    let (ax, ay) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (mut u0, mut u1, mut v0, mut v1) = (f32::MAX, f32::MIN, f32::MAX, f32::MIN);
    for &k in &SUBSET {
        let (dx, dy) = (lm[k][0] - ax, lm[k][1] - ay);
        let (u, v) = (dx * c + dy * s, -dx * s + dy * c);
        u0 = u0.min(u);
        u1 = u1.max(u);
        v0 = v0.min(v);
        v1 = v1.max(v);
    }
    let (um, vm) = ((u0 + u1) / 2.0, (v0 + v1) / 2.0);
    let (cx, cy) = (ax + um * c - vm * s, ay + um * s + vm * c);
    palm::transform_rect(cx, cy, u1 - u0, v1 - v0, rot, shift_y, scale)
}

/// A grey frame as RGB (the models take RGB; grey stereo cameras give `r = g = b`).
#[must_use]
pub fn rgb_from_gray(img: &ImageView<'_, u8>) -> stereotype_core::RgbImage {
    img.map(|v| [v, v, v])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Landmarks of an upright hand give an unrotated region centred on the subset's box,
    /// shifted up by 0.1 heights and scaled by 2 on its long side.
    #[test]
    fn roi_from_upright_landmarks() {
        let mut lm = [[0.0f32; 3]; NUM_LANDMARKS];
        for (k, l) in lm.iter_mut().enumerate() {
            *l = [
                100.0 + (k % 5) as f32 * 10.0,
                200.0 - (k / 5) as f32 * 20.0,
                0.0,
            ];
        }
        lm[0] = [120.0, 200.0, 0.0];
        lm[9] = [120.0, 140.0, 0.0];
        let r = roi_from_landmarks(&lm, 2.0, -0.1);
        assert!(r.rotation.abs() < 1e-6);
        // subset x: 100..140, y: 140..200 → centre (120, 170), w 40, h 60; shift −6 px.
        assert!(
            (r.cx - 120.0).abs() < 1e-4 && (r.cy - (170.0 - 6.0)).abs() < 1e-4,
            "{r:?}"
        );
        assert!((r.size - 120.0).abs() < 1e-4);
    }

    #[test]
    fn params_validate() {
        assert!(HandParams::default().validate().is_ok());
        assert!(
            HandParams {
                max_hands: 0,
                ..Default::default()
            }
            .validate()
            .is_err()
        );
        assert!(
            HandParams {
                min_presence: 1.5,
                ..Default::default()
            }
            .validate()
            .is_err()
        );
    }
}
