//! The whole recogniser: stereo frames in, key events out.
//!
//! ```text
//! frame ─► rectify (ROI) ─► fingertips (frontier points) ─► hand motion ─► identities
//!   │                                                                          │
//!   └─(first frame) register keyboard (plane + layout)                         ▼
//!                                                        press state machine ─► key events
//! ```
//! The first frame is rectified whole and registers the keyboard; from then on only the rows
//! and columns where the keyboard and hands up to [`RecognizerParams::roi_height_mm`] above it
//! can appear are rectified.

use std::path::Path;

use nalgebra::Point3;
use stereotype_calib::Rig;
use stereotype_core::{Image, Rect, Rgb8, Size};
use stereotype_layout::{Finger, Hand, Layout};

use crate::TypingError;
use crate::adapt::{AdaptParams, HeightReference};
use crate::event::KeyEvent;
use crate::landmarks::{FusedTip, HandSource, LandmarkParams, LandmarkTip, LandmarkTips, fuse};
use crate::motion::{ContourMotion, MotionParams};
use crate::press::{PressDetector, PressParams, PressVerifier, TipSample, VerifierView};
use crate::profile::PressThresholds;
use crate::rectify::{StereoGeometry, StereoRectifier};
use crate::register::{
    Drift, DriftParams, KeyboardDrift, KeyboardPose, Registration, RegistrationParams,
    register_keyboard,
};
use crate::source::StereoFrame;
use crate::tips::{Tip, TipDetector, TipParams};
use crate::track::{FingerTracker, TrackParams};

/// Parameters of every stage.
#[derive(Clone, Debug, PartialEq)]
pub struct RecognizerParams {
    /// Keyboard registration.
    pub registration: RegistrationParams,
    /// Following a keyboard that slides on the desk after registration; `None` keeps the
    /// first frame's placement (default on).
    pub drift: Option<DriftParams>,
    /// Fingertip detection.
    pub tips: TipParams,
    /// Finger identities.
    pub track: TrackParams,
    /// Each hand's motion between frames, which moves its fingers' tracks before they are
    /// matched to the new tips; `None` tracks each finger on its own (default on).
    pub motion: Option<MotionParams>,
    /// Per-finger height reference.
    pub adapt: AdaptParams,
    /// Key travel of a mechanical keyboard (mm; 0 = default 4).
    pub travel_mm: f64,
    /// Press detection; `None` picks mechanical or printed from the registration.
    pub press: Option<PressParams>,
    /// A user profile's thresholds ([`crate::profile`]), applied when `press` is `None` and
    /// the registered keyboard is of their kind.
    pub thresholds: Option<PressThresholds>,
    /// Height above the keys the rectified region covers (mm; 0 = default 60).
    pub roi_height_mm: f64,
    /// Probability below which a verifier (see [`Recognizer::with_verifier`]) vetoes a
    /// candidate press (default 0.5; 0 vetoes nothing).
    pub verifier_threshold: f64,
    /// Where fingertips come from (default: depth only). The learned sources need the hand
    /// models ([`Recognizer::with_hand_models`]); without them the recogniser runs on depth
    /// only and says so in [`Recognizer::hand_warning`].
    pub hands: HandSource,
    /// The learned landmarks' parameters (used unless `hands` is `Depth`).
    pub landmarks: LandmarkParams,
}

impl Default for RecognizerParams {
    fn default() -> Self {
        Self {
            registration: RegistrationParams::default(),
            drift: Some(DriftParams::default()),
            tips: TipParams::default(),
            track: TrackParams::default(),
            motion: Some(MotionParams::default()),
            adapt: AdaptParams::default(),
            travel_mm: 0.0,
            press: None,
            thresholds: None,
            roi_height_mm: 0.0,
            verifier_threshold: 0.5,
            hands: HandSource::default(),
            landmarks: LandmarkParams::default(),
        }
    }
}

/// What the recogniser saw in the last frame (for overlays and diagnostics).
#[derive(Clone, Debug, Default)]
pub struct FrameReport {
    /// Frame index.
    pub frame: usize,
    /// Tips found (before identities).
    pub tips: Vec<Tip>,
    /// Fingertips from the learned landmarks, with their fingers (empty in depth mode).
    pub landmark_tips: Vec<LandmarkTip>,
    /// Per finger (`Finger::ALL` order) the sample given to the press detector.
    pub samples: Vec<TipSample>,
    /// Per finger (`Finger::ALL` order) the pad height the pair measured, before the finger's
    /// height reference (`adapt`) turned it into the sample's (mm; NaN where not seen): how
    /// far above the key tops the top of the silhouette really is.
    pub measured_mm: [f64; 10],
    /// The keyboard was found moved in this frame (followed, or registered again) and the
    /// pose follows it from here on.
    pub keyboard_moved: bool,
}

/// Per finger the tip a frame gives it, then the frame's depth tips and landmark tips.
type FrameTips = ([Option<Tip>; 10], Vec<Tip>, Vec<LandmarkTip>);

/// Runs the typing pipeline on one stream of stereo frames.
pub struct Recognizer {
    params: RecognizerParams,
    layout: Layout,
    rectifier: StereoRectifier,
    registration: Option<Registration>,
    drift: Option<KeyboardDrift>,
    /// Moves followed by earlier drift trackers (each registration starts a new one).
    moves_before: usize,
    /// Registrations done: the first, and one for each time the keyboard was lost.
    registrations: usize,
    /// The keyboard was lost: this frame is rectified whole and registered again.
    reregister: bool,
    tips: TipDetector,
    tracker: FingerTracker,
    motion: Option<ContourMotion>,
    press: Option<PressDetector>,
    /// Waits here until the press detector exists (after registration).
    verifier: Option<Box<dyn PressVerifier>>,
    heights: Option<HeightReference>,
    landmarks: Option<LandmarkTips>,
    hand_warning: Option<String>,
    left: Image<Rgb8>,
    right: Image<Rgb8>,
    events: Vec<KeyEvent>,
    report: FrameReport,
    last_t_ns: Option<i64>,
}

impl Recognizer {
    /// A recogniser for frames of `size` from `rig`, typing on `layout`.
    ///
    /// # Errors
    /// Invalid parameters, or a rig that does not fit the frames.
    pub fn new(
        rig: &Rig,
        size: Size,
        layout: Layout,
        params: RecognizerParams,
    ) -> Result<Self, TypingError> {
        let rectifier = StereoRectifier::new(rig, size)?;
        let tips = TipDetector::new(params.tips)?;
        let tracker = FingerTracker::new(params.track, &layout)?;
        let motion = params.motion.map(ContourMotion::new).transpose()?;
        if let Some(p) = &params.press {
            p.validate()?;
        }
        let hand_warning = params.hands.needs_models().then(|| {
            format!(
                "--hands {}: no hand models loaded (Recognizer::with_hand_models was not \
                 called); using depth-only fingertips",
                params.hands.name()
            )
        });
        if params.hands.needs_models() {
            params.landmarks.validate()?;
        }
        if let Some(d) = &params.drift {
            d.validate()?;
        }
        if !(0.0..=1.0).contains(&params.verifier_threshold) {
            return Err(TypingError::InvalidParam {
                name: "verifier_threshold",
                got: params.verifier_threshold.to_string(),
                expected: "a probability in 0..=1",
            });
        }
        Ok(Self {
            params,
            layout,
            rectifier,
            registration: None,
            drift: None,
            moves_before: 0,
            registrations: 0,
            reregister: false,
            tips,
            tracker,
            motion,
            press: None,
            verifier: None,
            heights: None,
            landmarks: None,
            hand_warning,
            left: Image::new(0, 0),
            right: Image::new(0, 0),
            events: Vec::new(),
            report: FrameReport::default(),
            last_t_ns: None,
        })
    }

    /// Adds a second opinion on every candidate press (the learned CNN verifier): a candidate
    /// it gives less than [`RecognizerParams::verifier_threshold`] is not typed.
    #[must_use]
    pub fn with_verifier(mut self, v: Box<dyn PressVerifier>) -> Self {
        match self.press.take() {
            Some(p) => self.press = Some(p.with_verifier(v)),
            None => self.verifier = Some(v),
        }
        self
    }

    /// Loads the hand models from `dir` for [`RecognizerParams::hands`] `Landmarks` or
    /// `Fused` (nothing happens in depth mode). When they cannot be loaded (missing files,
    /// damaged files) the recogniser falls back to depth-only fingertips, and
    /// [`Recognizer::hand_warning`] says why and how to get the files.
    #[must_use]
    pub fn with_hand_models(mut self, dir: &Path) -> Self {
        if !self.params.hands.needs_models() {
            return self;
        }
        match LandmarkTips::new(dir, self.params.landmarks) {
            Ok(mut t) => {
                if let Some(reg) = &self.registration {
                    t.set_pose(&reg.pose);
                }
                self.landmarks = Some(t);
                self.hand_warning = None;
            }
            Err(e) => {
                self.landmarks = None;
                self.hand_warning = Some(format!(
                    "--hands {}: {e}; using depth-only fingertips",
                    self.params.hands.name()
                ));
            }
        }
        self
    }

    /// Where the fingertips actually come from: [`RecognizerParams::hands`], or `Depth` when
    /// the hand models are not loaded.
    #[must_use]
    pub fn hand_source(&self) -> HandSource {
        if self.landmarks.is_some() {
            self.params.hands
        } else {
            HandSource::Depth
        }
    }

    /// Why the recogniser runs on depth only although [`RecognizerParams::hands`] asks for the
    /// learned landmarks (the models' folder and how to fetch them); `None` otherwise.
    #[must_use]
    pub fn hand_warning(&self) -> Option<&str> {
        self.hand_warning.as_deref()
    }

    /// The landmark fingertip source, when the hand models are loaded.
    #[must_use]
    pub fn landmark_tips(&self) -> Option<&LandmarkTips> {
        self.landmarks.as_ref()
    }

    /// The layout typed on.
    #[must_use]
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// The rectifier (geometry and region in use).
    #[must_use]
    pub fn rectifier(&self) -> &StereoRectifier {
        &self.rectifier
    }

    /// The keyboard registration, once the first frame is processed (its pose is where the
    /// keyboard is now, when it has moved since).
    #[must_use]
    pub fn registration(&self) -> Option<&Registration> {
        self.registration.as_ref()
    }

    /// How many times the keyboard was found moved and the pose followed it.
    #[must_use]
    pub fn keyboard_moves(&self) -> usize {
        self.moves_before + self.drift.as_ref().map_or(0, KeyboardDrift::moves)
    }

    /// How many times the keyboard was registered: once at the start, and again each time it
    /// was lost (the camera moved, or the keyboard jumped beyond the drift search's reach;
    /// see [`DriftParams::lost_drop`]).
    #[must_use]
    pub fn keyboard_registrations(&self) -> usize {
        self.registrations
    }

    /// The rectified left ROI of the last frame.
    #[must_use]
    pub fn rectified_left(&self) -> &Image<Rgb8> {
        &self.left
    }

    /// The last frame's rectified right image (the same region as
    /// [`Recognizer::rectified_left`]).
    #[must_use]
    pub fn rectified_right(&self) -> &Image<Rgb8> {
        &self.right
    }

    /// The press detector's parameters, once the keyboard is registered.
    #[must_use]
    pub fn press_params(&self) -> Option<&PressParams> {
        self.press.as_ref().map(PressDetector::params)
    }

    /// What the last frame produced.
    #[must_use]
    pub fn report(&self) -> &FrameReport {
        &self.report
    }

    fn set_roi(&mut self, pose: &KeyboardPose) {
        let g = *self.rectifier.geometry();
        let b = self.layout.bounds();
        let m = self.params.tips.margin_mm + 10.0;
        let top = if self.params.roi_height_mm > 0.0 {
            self.params.roi_height_mm
        } else {
            60.0
        };
        let (mut y0, mut y1) = (f64::MAX, f64::MIN);
        for (u, v) in [
            (b.u - m, b.v - m),
            (b.u + b.w + m, b.v - m),
            (b.u + b.w + m, b.v + b.h + m),
            (b.u - m, b.v + b.h + m),
        ] {
            for h in [-10.0, top] {
                if let Some((_, y, _)) = g.project(&pose.to_camera(u, v, h)) {
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
            }
        }
        let h = g.size.height as f64;
        let (mut y0, mut y1) = (
            (y0 - 4.0).clamp(0.0, h - 1.0) as usize,
            (y1 + 4.0).clamp(1.0, h) as usize,
        );
        if self.hand_source() != HandSource::Depth {
            // The hand models need the palms and wrists, which lie beyond the keyboard's rows
            // (the palm detector finds nothing in the keyboard's strip): whole frames.
            (y0, y1) = (0, g.size.height);
        }
        // Full width: the right view needs columns left of the keyboard (disparity), and the
        // rows are what costs.
        self.rectifier
            .set_roi(Rect::new(0, y0, g.size.width, (y1 - y0).max(1)));
    }

    /// Processes one frame and returns the key events it completed.
    ///
    /// # Errors
    /// A frame of the wrong size, timestamps that do not increase, or a registration failure
    /// on the first frame.
    pub fn process(&mut self, frame: &StereoFrame) -> Result<&[KeyEvent], TypingError> {
        self.events.clear();
        if let Some(t) = self.last_t_ns
            && frame.t_ns <= t
        {
            return Err(TypingError::InvalidParam {
                name: "frame timestamp",
                got: format!("{} ns after {} ns (frame {})", frame.t_ns, t, frame.index),
                expected: "timestamps that increase from frame to frame",
            });
        }
        self.last_t_ns = Some(frame.t_ns);
        self.rectifier.rectify(
            &frame.left.view(),
            &frame.right.view(),
            &mut self.left,
            &mut self.right,
        )?;
        if self.reregister {
            self.reregister = false;
            return self.register_again(frame);
        }
        if self.registration.is_none() {
            let reg = self.register()?;
            self.registrations = 1;
            let press = match self.params.press {
                Some(p) => p,
                None => {
                    let base = if reg.pose.printed {
                        PressParams::printed()
                    } else {
                        PressParams::default()
                    };
                    match self.params.thresholds {
                        Some(t) if t.printed() == reg.pose.printed => t.apply(&base),
                        _ => base,
                    }
                }
            };
            let mut detector = PressDetector::new(press)?;
            if let Some(v) = self.verifier.take() {
                detector = detector.with_verifier(v);
            }
            detector.verifier_threshold = self.params.verifier_threshold;
            self.press = Some(detector);
            let travel = if reg.pose.printed {
                0.0
            } else if self.params.travel_mm > 0.0 {
                self.params.travel_mm
            } else {
                4.0
            };
            self.heights = Some(HeightReference::new(self.params.adapt, travel)?);
            self.drift = match self.params.drift {
                Some(d) => Some(KeyboardDrift::new(
                    &reg,
                    &self.layout,
                    &self.params.registration,
                    d,
                )?),
                None => None,
            };
            let pose = reg.pose;
            self.registration = Some(reg);
            if let Some(t) = self.landmarks.as_mut() {
                t.set_pose(&pose);
            }
            // Detect on the full frame once, then narrow the region.
            self.detect(frame, &pose)?;
            self.set_roi(&pose);
            return Ok(&self.events);
        }
        // A keyboard that slid on the desk: the pose follows it from this frame on, and the
        // region from the next.
        let mut moved = None;
        if let (Some(d), Some(reg)) = (self.drift.as_mut(), self.registration.as_mut()) {
            match d.update(
                &self.left.view(),
                self.rectifier.roi().y,
                self.rectifier.geometry(),
            ) {
                Some(Drift::Moved(p)) => {
                    reg.pose = p;
                    moved = Some(p);
                    if let Some(t) = self.landmarks.as_mut() {
                        t.set_pose(&p);
                    }
                }
                // Registered again on the next frame, rectified whole.
                Some(Drift::Lost) => {
                    self.reregister = true;
                    let size = self.rectifier.geometry().size;
                    self.rectifier
                        .set_roi(Rect::new(0, 0, size.width, size.height));
                }
                None => {}
            }
        }
        let pose = self.registration.as_ref().map(|r| r.pose);
        if let Some(pose) = pose {
            self.detect(frame, &pose)?;
        }
        if let Some(p) = moved {
            self.report.keyboard_moved = true;
            self.set_roi(&p);
        }
        Ok(&self.events)
    }

    /// Registers the keyboard on the rectified views of this frame.
    fn register(&self) -> Result<Registration, TypingError> {
        register_keyboard(
            &self.left.view(),
            &self.right.view(),
            self.rectifier.geometry(),
            &self.layout,
            &self.params.registration,
        )
    }

    /// Registers the keyboard again on this frame (rectified whole) after it was lost. A new
    /// placement is taken when it scores at least as well as the lost one did when it was
    /// found, less [`DriftParams::lost_drop`] (a keyboard, not the best of a desk); else, or
    /// when nothing registers, the old pose stays and its drift checks go on. A new pose
    /// starts the fingers afresh (tracks, press histories, learned height floors); keys
    /// still down are let up.
    fn register_again(&mut self, frame: &StereoFrame) -> Result<&[KeyEvent], TypingError> {
        let Some(old) = self.registration.as_ref().map(|r| r.pose) else {
            return Ok(&self.events);
        };
        let lost_drop = self.params.drift.map_or(0.0, |d| d.lost_drop);
        let found = self
            .register()
            .ok()
            .filter(|r| r.pose.printed == old.printed && r.pose.score >= old.score - lost_drop);
        let pose = match (found, self.params.drift) {
            (Some(reg), Some(d)) => {
                self.moves_before += self.drift.as_ref().map_or(0, KeyboardDrift::moves);
                self.drift = Some(KeyboardDrift::new(
                    &reg,
                    &self.layout,
                    &self.params.registration,
                    d,
                )?);
                let pose = reg.pose;
                self.registration = Some(reg);
                self.registrations += 1;
                // Heights and positions seen since the keyboard was lost were measured
                // against the wrong pose: start the fingers afresh.
                if let Some(p) = self.press.as_mut() {
                    p.reset(frame.index, frame.t_ms(), &self.layout, &mut self.events);
                }
                if let Some(h) = self.heights.as_mut() {
                    h.reset();
                }
                self.tracker = FingerTracker::new(self.params.track, &self.layout)?;
                if let Some(m) = self.motion.as_mut() {
                    m.reset();
                }
                if let Some(t) = self.landmarks.as_mut() {
                    t.set_pose(&pose);
                }
                pose
            }
            _ => old,
        };
        self.detect(frame, &pose)?;
        self.report.keyboard_moved = pose != old;
        self.set_roi(&pose);
        Ok(&self.events)
    }

    /// Per finger (`Finger::ALL` order) the tip this frame gives it, with the source's
    /// identities; also returns the depth tips and the landmark tips for the report.
    fn fingertips(
        &mut self,
        frame: &StereoFrame,
        pose: &KeyboardPose,
    ) -> Result<FrameTips, TypingError> {
        let roi = self.rectifier.roi();
        let geometry = *self.rectifier.geometry();
        let source = self.hand_source();
        let tips = if source == HandSource::Landmarks {
            Vec::new()
        } else {
            self.tips
                .detect(&self.left, &self.right, roi, &geometry, pose, &self.layout)
                .to_vec()
        };
        let marks = match self.landmarks.as_mut() {
            Some(l) if source != HandSource::Depth => l
                .detect(&self.left, &self.right, roi, &geometry, pose)?
                .to_vec(),
            _ => Vec::new(),
        };
        if source != HandSource::Landmarks {
            self.follow_hands(roi, &geometry, pose);
        }
        let mut chosen: [Option<Tip>; 10] = [None; 10];
        match source {
            HandSource::Depth => {
                let ids = self.tracker.update(frame.index, &tips);
                for (i, id) in ids.iter().enumerate() {
                    if let Some(j) = *id {
                        let mut t = tips[j];
                        if let Some(r) = self.tracker.radius(i) {
                            t.set_radius(r, pose);
                        }
                        chosen[i] = Some(t);
                    }
                }
            }
            HandSource::Landmarks => {
                for m in &marks {
                    chosen[m.finger.index()] = Some(m.tip);
                }
            }
            HandSource::Fused => {
                let ids = self.tracker.update(frame.index, &tips);
                // The tracker's smoothed radius of the finger it gave each depth tip.
                let mut radius = vec![None; tips.len()];
                for (i, id) in ids.iter().enumerate() {
                    if let Some(j) = *id {
                        radius[j] = self.tracker.radius(i);
                    }
                }
                for (i, f) in fuse(&tips, &ids, &marks, &self.params.landmarks)
                    .iter()
                    .enumerate()
                {
                    chosen[i] = match *f {
                        Some(FusedTip::Depth(j)) => {
                            let mut t = tips[j];
                            if let Some(r) = radius[j] {
                                t.set_radius(r, pose);
                            }
                            Some(t)
                        }
                        Some(FusedTip::Landmark(k)) => Some(marks[k].tip),
                        None => None,
                    };
                }
            }
        }
        Ok((chosen, tips, marks))
    }

    /// Moves each hand's tracks by how far its upper contour moved since the last frame
    /// ([`crate::motion`]), then keeps this frame's contour for the next.
    fn follow_hands(&mut self, roi: Rect, geometry: &StereoGeometry, pose: &KeyboardPose) {
        let Some(motion) = self.motion.as_mut() else {
            return;
        };
        let mp = *motion.params();
        let contour = self.tips.contour();
        let finger_px = self.params.tips.finger_width_mm * geometry.f
            / pose.cam_from_keyboard.translation.z.max(1.0);
        // Where a pixel's ray meets the plane 10 mm above the keys (about where a hovering
        // fingertip's centre lies): the layout point a tip seen there lies over.
        let up = pose.up();
        let o = pose.cam_from_keyboard.translation;
        let on_plane = |x: f64, y: f64| {
            let ray = geometry.ray(x, y);
            let den = up.dot(&ray);
            let t = (up.dot(&o) + 10.0) / den;
            (den.abs() > 1e-9 && t > 0.0).then(|| pose.to_keyboard(&Point3::from(ray * t)))
        };
        for hand in [Hand::Left, Hand::Right] {
            let Some((cols, at)) = self.tracker.hand_extent(hand, mp.recent_frames) else {
                continue;
            };
            let mid = 0.5 * (cols[0] + cols[1]);
            let half = (0.5 * (cols[1] - cols[0]) + mp.margin_fingers * finger_px)
                .max(0.5 * mp.min_width_fingers * finger_px);
            let Some([dx, dy]) = motion.shift(contour, [roi.x, roi.y], [mid - half, mid + half])
            else {
                continue;
            };
            if let (Some(a), Some(b)) = (on_plane(at[0], at[1]), on_plane(at[0] + dx, at[1] + dy)) {
                self.tracker.move_hand(hand, [b[0] - a[0], b[1] - a[1]]);
            }
        }
        motion.end_frame(contour, [roi.x, roi.y]);
    }

    fn detect(&mut self, frame: &StereoFrame, pose: &KeyboardPose) -> Result<(), TypingError> {
        let roi = self.rectifier.roi();
        let (chosen, tips, landmark_tips) = self.fingertips(frame, pose)?;
        let mut samples = Vec::with_capacity(10);
        let mut measured_mm = [f64::NAN; 10];
        for (i, (f, c)) in Finger::ALL.iter().zip(chosen).enumerate() {
            match c {
                Some(t) => {
                    measured_mm[i] = t.height_mm;
                    let h = match self.heights.as_mut() {
                        Some(r) => r.update(i, frame.t_ms(), t.height_mm),
                        None => t.height_mm,
                    };
                    samples.push(TipSample {
                        finger: *f,
                        pos_mm: t.pos_mm,
                        height_mm: h,
                        left_px: t.left_px,
                        reference_mm: t.height_mm - h,
                        valid: true,
                    });
                }
                None => samples.push(TipSample {
                    finger: *f,
                    pos_mm: [0.0, 0.0],
                    height_mm: f64::NAN,
                    left_px: [f64::NAN; 2],
                    reference_mm: 0.0,
                    valid: false,
                }),
            }
        }
        if let Some(p) = self.press.as_mut() {
            let view = VerifierView {
                left: self.left.view(),
                right: self.right.view(),
                origin: [roi.x, roi.y],
            };
            p.update_with_view(
                frame.index,
                frame.t_ms(),
                &samples,
                &self.layout,
                Some(&view),
                &mut self.events,
            );
        }
        self.report = FrameReport {
            frame: frame.index,
            tips,
            landmark_tips,
            samples,
            measured_mm,
            keyboard_moved: false,
        };
        Ok(())
    }
}
