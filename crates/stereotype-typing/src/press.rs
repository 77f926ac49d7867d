//! Press detection: a state machine per finger on fingertip height and vertical speed.
//!
//! Heights are the pad's distance above the key-top plane (mm, + up; DESIGN.md §3). A physical
//! key press shows as the pad going *below* the key tops by the key's travel; a resting finger
//! sits at height ≈ 0 and never goes down, so it never types. On a printed keyboard there is no
//! travel, and a press is a *tap*: the pad arrives at the paper with downward speed, where a
//! resting finger arrives slowly or not at all.
//!
//! ```text
//!            h > hover_mm                    h < contact_mm
//!   Away ─────────────── Hover/Rest ───────────────────────► (contact point recorded)
//!                            │  mechanical: h < −press_depth_mm
//!                            │  printed:    h < contact_mm and descent speed ≥ min_tap_speed
//!                            ▼
//!                          Down ── h > −release_depth_mm (printed: h > release_mm) ──► Up
//! ```
//! Hysteresis (`press_depth_mm` > `release_depth_mm`) keeps depth noise from chattering, and a
//! finger that is lost for more than `max_missing_frames` while down is released, so no key stays
//! stuck and no event already emitted is taken back.

use stereotype_layout::{Finger, Layout};

use crate::TypingError;
use crate::event::{EventKind, KeyEvent};
use crate::keys::KeyLookup;

/// The kind of keyboard, which decides what a press looks like.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum KeyboardKind {
    /// Keys with travel: a press goes below the key tops.
    Mechanical {
        /// Depth below the key tops that makes a press (mm). Default 1.5: well past depth noise
        /// of about ±0.5 mm at 400 mm, well short of a 4 mm travel.
        press_depth_mm: f64,
        /// Depth above which a pressed key is released (mm); smaller than `press_depth_mm`.
        release_depth_mm: f64,
    },
    /// A printed (flat) keyboard: a press is a tap.
    Printed {
        /// Height below which the pad touches the paper (mm).
        contact_mm: f64,
        /// Height above which a tap ends (mm); larger than `contact_mm`.
        release_mm: f64,
        /// Smallest mean downward speed over the last `tap_window_ms` for a tap (mm/s).
        min_tap_speed_mm_s: f64,
        /// Window for the tap speed (ms).
        tap_window_ms: f64,
    },
}

/// Parameters of [`PressDetector`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressParams {
    /// What a press looks like.
    pub keyboard: KeyboardKind,
    /// Height below which the contact point is tracked (mm).
    pub contact_mm: f64,
    /// Frames a finger may be unobserved before a held key is released.
    pub max_missing_frames: usize,
    /// Contact point → key.
    pub lookup: KeyLookup,
}

impl Default for PressParams {
    fn default() -> Self {
        Self {
            keyboard: KeyboardKind::Mechanical {
                press_depth_mm: 1.5,
                release_depth_mm: 0.6,
            },
            contact_mm: 1.0,
            max_missing_frames: 3,
            lookup: KeyLookup::default(),
        }
    }
}

impl PressParams {
    /// Parameters for a printed keyboard (tap detection).
    #[must_use]
    pub fn printed() -> Self {
        Self {
            keyboard: KeyboardKind::Printed {
                contact_mm: 1.0,
                release_mm: 3.0,
                min_tap_speed_mm_s: 40.0,
                tap_window_ms: 60.0,
            },
            ..Self::default()
        }
    }

    /// Checks every range and relation.
    ///
    /// # Errors
    /// [`TypingError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), TypingError> {
        let bad = |name, got: f64, expected| {
            Err(TypingError::InvalidParam {
                name,
                got: got.to_string(),
                expected,
            })
        };
        match self.keyboard {
            KeyboardKind::Mechanical {
                press_depth_mm,
                release_depth_mm,
            } => {
                if !(press_depth_mm > 0.0 && press_depth_mm < 20.0) {
                    return bad("press_depth_mm", press_depth_mm, "0 < value < 20 mm");
                }
                if !(release_depth_mm >= 0.0 && release_depth_mm < press_depth_mm) {
                    return bad(
                        "release_depth_mm",
                        release_depth_mm,
                        "0 ≤ value < press_depth_mm",
                    );
                }
            }
            KeyboardKind::Printed {
                contact_mm,
                release_mm,
                min_tap_speed_mm_s,
                tap_window_ms,
            } => {
                if !(contact_mm.is_finite() && contact_mm > -5.0 && contact_mm < 10.0) {
                    return bad("printed contact_mm", contact_mm, "-5 < value < 10 mm");
                }
                if !(release_mm > contact_mm && release_mm < 20.0) {
                    return bad("release_mm", release_mm, "contact_mm < value < 20 mm");
                }
                if !(min_tap_speed_mm_s >= 0.0 && min_tap_speed_mm_s.is_finite()) {
                    return bad(
                        "min_tap_speed_mm_s",
                        min_tap_speed_mm_s,
                        "a finite value ≥ 0",
                    );
                }
                if !(tap_window_ms > 0.0 && tap_window_ms <= 500.0) {
                    return bad("tap_window_ms", tap_window_ms, "0 < value ≤ 500 ms");
                }
            }
        }
        if !(self.contact_mm.is_finite() && self.contact_mm > -5.0 && self.contact_mm < 10.0) {
            return bad("contact_mm", self.contact_mm, "-5 < value < 10 mm");
        }
        if !(self.lookup.max_distance_mm >= 0.0 && self.lookup.max_distance_mm.is_finite()) {
            return bad(
                "max_distance_mm",
                self.lookup.max_distance_mm,
                "a finite value ≥ 0 mm",
            );
        }
        Ok(())
    }
}

/// One fingertip in one frame, as the vision front end measured it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipSample {
    /// Which finger.
    pub finger: Finger,
    /// Position in the layout plane (mm).
    pub pos_mm: [f64; 2],
    /// Height of the pad above the key tops (mm, + up).
    pub height_mm: f64,
    /// Whether the finger was seen in this frame (when false, the other fields are ignored).
    pub valid: bool,
}

/// A press the geometry proposes, before a verifier sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Which finger.
    pub finger: Finger,
    /// Frame index.
    pub frame: usize,
    /// Contact point (mm).
    pub pos_mm: [f64; 2],
    /// Height now (mm).
    pub height_mm: f64,
    /// Mean downward speed over the recent frames (mm/s, + down).
    pub descent_speed_mm_s: f64,
    /// The geometry's own confidence in `[0, 1]`.
    pub confidence: f64,
}

/// A second opinion on candidate presses (the learned CNN verifier plugs in here).
pub trait PressVerifier: Send {
    /// The probability in `[0, 1]` that `candidate` is a real press.
    fn probability(&mut self, candidate: &Candidate) -> f64;
}

const HISTORY: usize = 16;

#[derive(Clone, Copy, Debug, Default)]
struct Held {
    code_index: usize,
    pos_mm: [f64; 2],
    confidence: f64,
}

#[derive(Clone, Debug, Default)]
struct FingerState {
    /// Recent (t_ms, height) samples, oldest first.
    history: [(f64, f64); HISTORY],
    len: usize,
    missing: usize,
    contact_pos: Option<[f64; 2]>,
    held: Option<Held>,
}

impl FingerState {
    fn push(&mut self, t: f64, h: f64) {
        if self.len == HISTORY {
            self.history.rotate_left(1);
            self.len -= 1;
        }
        self.history[self.len] = (t, h);
        self.len += 1;
    }
    /// Mean downward speed over the samples within `window_ms` of the newest.
    fn descent_speed(&self, window_ms: f64) -> f64 {
        let hist = &self.history[..self.len];
        let Some(&(t1, h1)) = hist.last() else {
            return 0.0;
        };
        let Some(&(t0, h0)) = hist.iter().find(|(t, _)| t1 - t <= window_ms) else {
            return 0.0;
        };
        if t1 - t0 <= 0.0 {
            0.0
        } else {
            (h0 - h1) / (t1 - t0) * 1000.0
        }
    }
}

/// Turns per-frame fingertip samples into press and release events.
pub struct PressDetector {
    params: PressParams,
    fingers: [FingerState; 10],
    verifier: Option<Box<dyn PressVerifier>>,
    /// Probability below which the verifier vetoes a candidate.
    pub verifier_threshold: f64,
}

impl std::fmt::Debug for PressDetector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PressDetector")
            .field("params", &self.params)
            .field("verifier", &self.verifier.is_some())
            .finish()
    }
}

fn finger_index(f: Finger) -> usize {
    let base = match f.hand {
        stereotype_layout::Hand::Left => 0,
        stereotype_layout::Hand::Right => 5,
    };
    base + usize::from(f.digit.clamp(1, 5) - 1)
}

impl PressDetector {
    /// A detector with validated parameters.
    ///
    /// # Errors
    /// As [`PressParams::validate`].
    pub fn new(params: PressParams) -> Result<Self, TypingError> {
        params.validate()?;
        Ok(Self {
            params,
            fingers: Default::default(),
            verifier: None,
            verifier_threshold: 0.5,
        })
    }

    /// Adds a verifier that may veto candidate presses.
    #[must_use]
    pub fn with_verifier(mut self, v: Box<dyn PressVerifier>) -> Self {
        self.verifier = Some(v);
        self
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &PressParams {
        &self.params
    }

    /// Feeds one frame; pushes the events it decides onto `out` (nothing is allocated when no
    /// event happens). Fingers absent from `samples` count as unobserved.
    pub fn update(
        &mut self,
        frame: usize,
        t_ms: f64,
        samples: &[TipSample],
        layout: &Layout,
        out: &mut Vec<KeyEvent>,
    ) {
        let mut seen = [false; 10];
        for s in samples
            .iter()
            .filter(|s| s.valid && s.height_mm.is_finite())
        {
            let i = finger_index(s.finger);
            seen[i] = true;
            self.step(i, s, frame, t_ms, layout, out);
        }
        for (i, &was_seen) in seen.iter().enumerate() {
            if was_seen {
                continue;
            }
            let st = &mut self.fingers[i];
            st.missing += 1;
            st.len = 0;
            st.contact_pos = None;
            if st.missing > self.params.max_missing_frames {
                if let Some(held) = st.held.take() {
                    let finger = stereotype_layout::Finger::ALL[i];
                    out.push(event(
                        layout,
                        EventKind::Release,
                        frame,
                        t_ms,
                        finger,
                        &held,
                        f64::NAN,
                    ));
                }
            }
        }
    }

    fn step(
        &mut self,
        i: usize,
        s: &TipSample,
        frame: usize,
        t_ms: f64,
        layout: &Layout,
        out: &mut Vec<KeyEvent>,
    ) {
        let p = self.params;
        let st = &mut self.fingers[i];
        st.missing = 0;
        st.push(t_ms, s.height_mm);
        let h = s.height_mm;
        if h < p.contact_mm {
            st.contact_pos.get_or_insert(s.pos_mm);
        } else if st.held.is_none() {
            st.contact_pos = None;
        }
        if let Some(held) = st.held {
            let released = match p.keyboard {
                KeyboardKind::Mechanical {
                    release_depth_mm, ..
                } => h > -release_depth_mm,
                KeyboardKind::Printed { release_mm, .. } => h > release_mm,
            };
            if released {
                st.held = None;
                st.contact_pos = None;
                out.push(event(
                    layout,
                    EventKind::Release,
                    frame,
                    t_ms,
                    s.finger,
                    &held,
                    h,
                ));
            }
            return;
        }
        let (fires, confidence, speed) = match p.keyboard {
            KeyboardKind::Mechanical { press_depth_mm, .. } => {
                let conf = ((-h - press_depth_mm) / press_depth_mm * 0.5 + 0.5).clamp(0.0, 1.0);
                (h < -press_depth_mm, conf, st.descent_speed(60.0))
            }
            KeyboardKind::Printed {
                contact_mm,
                min_tap_speed_mm_s,
                tap_window_ms,
                ..
            } => {
                let v = st.descent_speed(tap_window_ms);
                let conf = if min_tap_speed_mm_s > 0.0 {
                    (v / (2.0 * min_tap_speed_mm_s)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                (h < contact_mm && v >= min_tap_speed_mm_s, conf, v)
            }
        };
        if !fires {
            return;
        }
        let pos = st.contact_pos.unwrap_or(s.pos_mm);
        let Some(key) = p.lookup.key(layout, s.finger, pos) else {
            return;
        };
        let Some(code_index) = layout.keys().iter().position(|k| std::ptr::eq(k, key)) else {
            return;
        };
        let cand = Candidate {
            finger: s.finger,
            frame,
            pos_mm: pos,
            height_mm: h,
            descent_speed_mm_s: speed,
            confidence,
        };
        if let Some(v) = self.verifier.as_mut() {
            if v.probability(&cand) < self.verifier_threshold {
                return;
            }
        }
        let held = Held {
            code_index,
            pos_mm: pos,
            confidence,
        };
        let st = &mut self.fingers[i];
        st.held = Some(held);
        out.push(event(
            layout,
            EventKind::Press,
            frame,
            t_ms,
            s.finger,
            &held,
            h,
        ));
    }
}

fn event(
    layout: &Layout,
    kind: EventKind,
    frame: usize,
    t_ms: f64,
    finger: Finger,
    held: &Held,
    h: f64,
) -> KeyEvent {
    let key = &layout.keys()[held.code_index];
    KeyEvent {
        t_ms,
        frame,
        kind,
        code: key.code.clone(),
        label: key.label.clone(),
        finger: finger.to_string(),
        pos_mm: held.pos_mm,
        height_mm: h,
        confidence: held.confidence,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stereotype_layout::Hand;

    fn run(params: PressParams, heights: &[f64], code: &str) -> Vec<KeyEvent> {
        let layout = Layout::builtin("ansi-104").unwrap();
        let (u, v) = layout.key(code).unwrap().center();
        let finger = Finger::new(Hand::Left, 2);
        let mut det = PressDetector::new(params).unwrap();
        let mut out = Vec::new();
        for (i, &h) in heights.iter().enumerate() {
            let s = TipSample {
                finger,
                pos_mm: [u, v],
                height_mm: h,
                valid: true,
            };
            det.update(i, i as f64 * 1000.0 / 60.0, &[s], &layout, &mut out);
        }
        out
    }

    #[test]
    fn a_stroke_makes_one_press_and_one_release() {
        let ev = run(
            PressParams::default(),
            &[
                20.0, 10.0, 2.0, 0.0, -1.0, -3.0, -4.0, -3.9, -1.0, -0.2, 5.0,
            ],
            "KeyG",
        );
        assert_eq!(ev.len(), 2, "{ev:?}");
        assert_eq!(
            (ev[0].kind, ev[0].frame, ev[0].code.as_str()),
            (EventKind::Press, 5, "KeyG")
        );
        assert_eq!((ev[1].kind, ev[1].frame), (EventKind::Release, 9));
    }

    #[test]
    fn a_resting_finger_never_types() {
        // Resting on the key top with ±0.8 mm of depth noise: never below −1.5 mm.
        let hs: Vec<f64> = (0..200).map(|i| 0.8 * ((i as f64) * 1.7).sin()).collect();
        assert!(run(PressParams::default(), &hs, "KeyF").is_empty());
    }

    #[test]
    fn noise_around_the_threshold_does_not_chatter() {
        // Hysteresis: once down at −1.6, values between −1.4 and −0.7 keep the key down.
        let ev = run(
            PressParams::default(),
            &[0.0, -1.6, -1.4, -1.55, -0.7, -1.6, -0.5],
            "KeyJ",
        );
        let presses = ev.iter().filter(|e| e.kind == EventKind::Press).count();
        assert_eq!(presses, 1, "{ev:?}");
    }

    #[test]
    fn printed_taps_need_speed() {
        // A fast tap: 12 mm to 0 in two frames (≈ 360 mm/s).
        let ev = run(
            PressParams::printed(),
            &[12.0, 6.0, 0.5, 0.2, 4.0, 10.0],
            "KeyA",
        );
        assert_eq!(ev.iter().filter(|e| e.kind == EventKind::Press).count(), 1);
        // A finger that settles slowly onto the paper (≈ 12 mm/s) does not type.
        let slow: Vec<f64> = (0..40).map(|i| (4.0 - 0.2 * i as f64).max(0.3)).collect();
        assert!(run(PressParams::printed(), &slow, "KeyA").is_empty());
    }

    #[test]
    fn a_lost_finger_releases_its_key() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let (u, v) = layout.key("KeyK").unwrap().center();
        let finger = Finger::new(Hand::Right, 3);
        let mut det = PressDetector::new(PressParams::default()).unwrap();
        let mut out = Vec::new();
        for (i, h) in [5.0, 0.0, -3.0].iter().enumerate() {
            det.update(
                i,
                i as f64 * 16.0,
                &[TipSample {
                    finger,
                    pos_mm: [u, v],
                    height_mm: *h,
                    valid: true,
                }],
                &layout,
                &mut out,
            );
        }
        for i in 3..10 {
            det.update(i, i as f64 * 16.0, &[], &layout, &mut out);
        }
        assert_eq!(out.len(), 2);
        assert_eq!((out[1].kind, out[1].frame), (EventKind::Release, 6)); // missing frames 3,4,5 allowed
    }

    #[test]
    fn params_are_validated() {
        let p = PressParams {
            keyboard: KeyboardKind::Mechanical {
                press_depth_mm: 1.0,
                release_depth_mm: 1.0,
            },
            ..PressParams::default()
        };
        assert!(matches!(
            p.validate(),
            Err(TypingError::InvalidParam {
                name: "release_depth_mm",
                ..
            })
        ));
        assert!(PressDetector::new(p).is_err());
    }

    struct Veto;
    impl PressVerifier for Veto {
        fn probability(&mut self, _: &Candidate) -> f64 {
            0.1
        }
    }

    #[test]
    fn a_verifier_can_veto() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let (u, v) = layout.key("KeyK").unwrap().center();
        let finger = Finger::new(Hand::Right, 3);
        let mut det = PressDetector::new(PressParams::default())
            .unwrap()
            .with_verifier(Box::new(Veto));
        let mut out = Vec::new();
        for (i, h) in [5.0, 0.0, -3.0, -4.0, 0.0].iter().enumerate() {
            det.update(
                i,
                i as f64 * 16.0,
                &[TipSample {
                    finger,
                    pos_mm: [u, v],
                    height_mm: *h,
                    valid: true,
                }],
                &layout,
                &mut out,
            );
        }
        assert!(out.is_empty());
    }
}
