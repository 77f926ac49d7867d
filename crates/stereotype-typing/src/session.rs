//! Guided learning sessions: the user types prompted phrases, and what the recogniser saw is
//! compared with what the user was asked to type — with no ground truth, as on a real desk.
//!
//! - [`prompt_keys`]: the key strokes a prompt needs on a layout (`'A'` → Shift, `KeyA`).
//! - [`align`]: a minimum-edit alignment of the typed key presses with those strokes: each press
//!   is a match, a wrong key (the finger did press, the key lookup missed) or an extra press
//!   (a false press); each stroke with no press is a miss.
//! - [`SessionTrace`]: the per-finger samples the press detector was given, frame by frame, so
//!   the detector can be replayed offline with other thresholds ([`SessionTrace::replay`]).
//! - [`refit_press_params`]: a grid search over the press thresholds that minimises the
//!   session's key errors plus a cost per step away from the thresholds the session ran with
//!   (a short session must not pull them far on noise).
//!
//! ```
//! use stereotype_layout::Layout;
//! use stereotype_typing::session::{align, prompt_keys, Aligned};
//! let layout = Layout::builtin("ansi-104")?;
//! let want = prompt_keys("Hi", &layout)?;
//! assert_eq!(want, ["Shift", "KeyH", "KeyI"]);
//! let typed = ["ShiftLeft", "KeyH", "KeyJ", "KeyI"];
//! let a = align(&typed, &want);
//! assert_eq!(a.presses, [Aligned::Match(0), Aligned::Match(1), Aligned::Extra, Aligned::Match(2)]);
//! assert_eq!(a.errors(), 1);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use stereotype_layout::Layout;

use crate::TypingError;
use crate::event::{EventKind, KeyEvent};
use crate::press::{KeyboardKind, PressDetector, PressParams, TipSample};
use crate::recognizer::FrameReport;

/// The key strokes that type `prompt` on `layout`, as W3C codes; a character that needs Shift
/// is preceded by `"Shift"` (either Shift key matches it in [`align`]).
///
/// # Errors
/// [`TypingError::InvalidParam`] naming the first character the layout cannot type.
pub fn prompt_keys(prompt: &str, layout: &Layout) -> Result<Vec<String>, TypingError> {
    let mut out = Vec::with_capacity(prompt.len());
    for c in prompt.chars() {
        let Some((key, shift)) = layout.key_for_char(c) else {
            return Err(TypingError::InvalidParam {
                name: "prompt",
                got: format!("{c:?} in {prompt:?} (layout {})", layout.name),
                expected: "characters the layout has keys for",
            });
        };
        if shift {
            out.push("Shift".to_string());
        }
        out.push(key.code.clone());
    }
    Ok(out)
}

/// The code a press is compared under (`ShiftLeft` and `ShiftRight` are both `Shift`).
fn canonical(code: &str) -> &str {
    match code {
        "ShiftLeft" | "ShiftRight" => "Shift",
        c => c,
    }
}

/// What one typed press was, against the prompt.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Aligned {
    /// The prompted stroke with this index, on the right key.
    Match(usize),
    /// The prompted stroke with this index, on another key: a real press, a wrong key.
    WrongKey(usize),
    /// No stroke: a press the user did not make (or made by mistake).
    Extra,
}

/// The alignment of typed presses with prompted strokes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Alignment {
    /// Per typed press, in order.
    pub presses: Vec<Aligned>,
    /// Indices of the prompted strokes no press was aligned with.
    pub missed: Vec<usize>,
}

impl Alignment {
    /// Key errors: extra presses, wrong keys and misses (the edit distance).
    #[must_use]
    pub fn errors(&self) -> usize {
        self.missed.len()
            + self
                .presses
                .iter()
                .filter(|a| !matches!(a, Aligned::Match(_)))
                .count()
    }

    /// Presses that are real (a match or a wrong key).
    #[must_use]
    pub fn real_presses(&self) -> usize {
        self.presses
            .iter()
            .filter(|a| !matches!(a, Aligned::Extra))
            .count()
    }
}

/// Aligns typed press codes with prompted strokes by minimum edit distance (unit costs for an
/// extra press, a miss and a wrong key). Among equally cheap alignments the backtrace prefers a
/// match, then a wrong key, then an extra press, so a doubled key counts once as extra.
#[must_use]
pub fn align<S: AsRef<str>, T: AsRef<str>>(typed: &[S], prompt: &[T]) -> Alignment {
    let (n, m) = (typed.len(), prompt.len());
    let same = |i: usize, j: usize| canonical(typed[i].as_ref()) == canonical(prompt[j].as_ref());
    // d[i][j]: cost of aligning typed[..i] with prompt[..j].
    let w = m + 1;
    let mut d = vec![0usize; (n + 1) * w];
    for (j, v) in d.iter_mut().take(w).enumerate() {
        *v = j;
    }
    for i in 1..=n {
        d[i * w] = i;
        for j in 1..=m {
            let sub = d[(i - 1) * w + j - 1] + usize::from(!same(i - 1, j - 1));
            let ins = d[(i - 1) * w + j] + 1;
            let del = d[i * w + j - 1] + 1;
            d[i * w + j] = sub.min(ins).min(del);
        }
    }
    let mut presses = vec![Aligned::Extra; n];
    let mut missed = Vec::new();
    let (mut i, mut j) = (n, m);
    while i > 0 || j > 0 {
        let here = d[i * w + j];
        if i > 0 && j > 0 && same(i - 1, j - 1) && here == d[(i - 1) * w + j - 1] {
            presses[i - 1] = Aligned::Match(j - 1);
            i -= 1;
            j -= 1;
        } else if i > 0 && j > 0 && here == d[(i - 1) * w + j - 1] + 1 {
            presses[i - 1] = Aligned::WrongKey(j - 1);
            i -= 1;
            j -= 1;
        } else if i > 0 && here == d[(i - 1) * w + j] + 1 {
            presses[i - 1] = Aligned::Extra;
            i -= 1;
        } else {
            missed.push(j - 1);
            j -= 1;
        }
    }
    missed.reverse();
    Alignment { presses, missed }
}

/// The codes of the press events, in order.
#[must_use]
pub fn press_codes(events: &[KeyEvent]) -> Vec<&str> {
    events
        .iter()
        .filter(|e| e.kind == EventKind::Press)
        .map(|e| e.code.as_str())
        .collect()
}

/// One frame of a session as the press detector saw it.
#[derive(Clone, Debug, PartialEq)]
pub struct TraceFrame {
    /// Frame index.
    pub frame: usize,
    /// Frame time (ms).
    pub t_ms: f64,
    /// One sample per finger (`Finger::ALL` order; unseen fingers are `valid: false`).
    pub samples: Vec<TipSample>,
}

/// The press detector's input over a whole session.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SessionTrace {
    /// Frames in order.
    pub frames: Vec<TraceFrame>,
}

impl SessionTrace {
    /// Records the recogniser's report of a frame (call after every
    /// [`Recognizer::process`](crate::recognizer::Recognizer::process)); a report of a frame
    /// already recorded (no new detection) is skipped.
    pub fn push(&mut self, report: &FrameReport, t_ms: f64) {
        if report.samples.is_empty() || self.frames.last().is_some_and(|f| f.frame >= report.frame)
        {
            return;
        }
        self.frames.push(TraceFrame {
            frame: report.frame,
            t_ms,
            samples: report.samples.clone(),
        });
    }

    /// Runs a fresh press detector with `params` over the trace and returns its events.
    ///
    /// # Errors
    /// As [`PressParams::validate`].
    pub fn replay(
        &self,
        params: PressParams,
        layout: &Layout,
    ) -> Result<Vec<KeyEvent>, TypingError> {
        let mut det = PressDetector::new(params)?;
        let mut out = Vec::new();
        for f in &self.frames {
            det.update(f.frame, f.t_ms, &f.samples, layout, &mut out);
        }
        Ok(out)
    }

    /// The sample of finger `name` (`L1`…`R5`) at frame `frame`, if it was seen.
    #[must_use]
    pub fn sample(&self, frame: usize, name: &str) -> Option<&TipSample> {
        let i = self.frames.binary_search_by_key(&frame, |f| f.frame).ok()?;
        self.frames[i]
            .samples
            .iter()
            .find(|s| s.valid && s.finger.to_string() == name)
    }
}

/// The result of [`refit_press_params`].
#[derive(Clone, Debug, PartialEq)]
pub struct Refit {
    /// The thresholds chosen.
    pub params: PressParams,
    /// Key errors of the session with the thresholds it ran with.
    pub errors_before: usize,
    /// Key errors with the chosen thresholds.
    pub errors_after: usize,
    /// Prompted strokes.
    pub prompt_strokes: usize,
    /// Threshold sets tried.
    pub tried: usize,
}

/// The thresholds a refit varies, as (name, value) pairs, and how far apart two sets are
/// (each difference in units of a typical step, summed).
fn knobs(p: &PressParams) -> [f64; 4] {
    match p.keyboard {
        KeyboardKind::Mechanical { press_depth_mm, .. } => [
            press_depth_mm / 0.3,
            p.min_stroke_mm,
            p.confirm_ms / 20.0,
            0.0,
        ],
        KeyboardKind::Printed {
            contact_mm,
            min_tap_speed_mm_s,
            ..
        } => [
            contact_mm / 0.5,
            p.min_stroke_mm,
            p.confirm_ms / 20.0,
            min_tap_speed_mm_s / 20.0,
        ],
    }
}

fn distance(a: &PressParams, b: &PressParams) -> f64 {
    knobs(a)
        .iter()
        .zip(knobs(b))
        .map(|(x, y)| (x - y).abs())
        .sum()
}

/// The threshold sets a refit tries around `base` (the same keyboard kind).
fn candidates(base: &PressParams) -> Vec<PressParams> {
    let mut out = Vec::new();
    let strokes = [2.0, 3.0, 4.0, 5.0];
    let confirms = [0.0, 20.0, 40.0];
    match base.keyboard {
        KeyboardKind::Mechanical {
            press_depth_mm,
            release_depth_mm,
        } => {
            let ratio = (release_depth_mm / press_depth_mm).clamp(0.0, 0.9);
            for depth in [0.6, 0.8, 1.0, 1.3, 1.6, 2.0, 2.5] {
                for &stroke in &strokes {
                    for &confirm in &confirms {
                        out.push(PressParams {
                            keyboard: KeyboardKind::Mechanical {
                                press_depth_mm: depth,
                                release_depth_mm: depth * ratio,
                            },
                            min_stroke_mm: stroke,
                            confirm_ms: confirm,
                            ..*base
                        });
                    }
                }
            }
        }
        KeyboardKind::Printed {
            contact_mm,
            release_mm,
            tap_window_ms,
            thumb_lift_mm,
            ..
        } => {
            let gap = (release_mm - contact_mm).max(0.5);
            for contact in [0.0, 0.5, 1.0, 1.5, 2.0, 3.0] {
                for speed in [20.0, 40.0, 60.0, 80.0] {
                    for &stroke in &strokes {
                        for &confirm in &confirms {
                            out.push(PressParams {
                                keyboard: KeyboardKind::Printed {
                                    contact_mm: contact,
                                    release_mm: contact + gap,
                                    min_tap_speed_mm_s: speed,
                                    tap_window_ms,
                                    thumb_lift_mm,
                                },
                                min_stroke_mm: stroke,
                                confirm_ms: confirm,
                                ..*base
                            });
                        }
                    }
                }
            }
        }
    }
    out
}

/// How many key errors one typical threshold step must save to be taken (see
/// [`refit_press_params`]): a short session has few strokes, and a threshold fitted to its
/// noise (a press depth at the one depth that rejects its two false presses) loses real
/// presses on the next session; measured on the simulator, unpenalised refits of 18-stroke
/// sessions moved the press depth to the grid's edge and lowered held-out F1.
pub const STEP_COST_ERRORS: f64 = 0.5;

/// Replays the session with a grid of press thresholds around `base` (press depth or contact
/// height, stroke, hold time, tap speed) and keeps the set with the lowest
/// `key errors + STEP_COST_ERRORS × distance from base` (distance in typical steps: 0.3 mm of
/// depth, 1 mm of stroke, 20 ms of hold, 0.5 mm of contact height, 20 mm/s of tap speed), so
/// `base` stays unless moving saves clearly more errors than it risks; ties go to the set
/// closest to `base`.
///
/// # Errors
/// `base` is invalid ([`PressParams::validate`]).
pub fn refit_press_params(
    trace: &SessionTrace,
    layout: &Layout,
    base: PressParams,
    prompt: &[String],
) -> Result<Refit, TypingError> {
    base.validate()?;
    let errors = |p: PressParams| -> Result<usize, TypingError> {
        let ev = trace.replay(p, layout)?;
        Ok(align(&press_codes(&ev), prompt).errors())
    };
    let errors_before = errors(base)?;
    // (cost, distance, errors, params)
    let mut best = (errors_before as f64, 0.0, errors_before, base);
    let grid = candidates(&base);
    for p in &grid {
        if p.validate().is_err() {
            continue;
        }
        let e = errors(*p)?;
        let d = distance(p, &base);
        let cost = e as f64 + STEP_COST_ERRORS * d;
        if cost < best.0 - 1e-9 || ((cost - best.0).abs() <= 1e-9 && d < best.1) {
            best = (cost, d, e, *p);
        }
    }
    Ok(Refit {
        params: best.3,
        errors_before,
        errors_after: best.2,
        prompt_strokes: prompt.len(),
        tried: grid.len() + 1,
    })
}

#[cfg(test)]
mod tests {
    //! Alignment costs are checked against hand-counted edit distances; the refit against a
    //! trace built so that only a deeper press threshold rejects a resting finger's dip.
    use super::*;
    use stereotype_layout::{Finger, Hand};

    #[test]
    fn alignment_counts_extra_missed_and_wrong() {
        let prompt = ["KeyA", "KeyB", "KeyC", "KeyD"];
        let a = align(&["KeyA", "KeyX", "KeyC"], &prompt);
        assert_eq!(
            a.presses,
            [Aligned::Match(0), Aligned::WrongKey(1), Aligned::Match(2)]
        );
        assert_eq!(a.missed, [3]);
        assert_eq!(a.errors(), 2);
        assert_eq!(a.real_presses(), 3);
        let a = align(&["KeyA", "KeyA", "KeyB", "KeyC", "KeyD"], &prompt);
        assert_eq!(a.errors(), 1);
        assert_eq!(
            a.presses.iter().filter(|p| **p == Aligned::Extra).count(),
            1
        );
        let empty: [&str; 0] = [];
        assert_eq!(align(&empty, &prompt).missed, [0, 1, 2, 3]);
        assert_eq!(align(&prompt, &empty).errors(), 4);
    }

    #[test]
    fn prompt_keys_need_the_layout() {
        let layout = Layout::builtin("ansi-104").unwrap();
        assert_eq!(
            prompt_keys("a b", &layout).unwrap(),
            ["KeyA", "Space", "KeyB"]
        );
        let err = prompt_keys("a€", &layout).unwrap_err().to_string();
        assert!(err.contains("'€'"), "{err}");
    }

    /// A trace of two fingers: a real 4 mm press on `KeyF`, then a shallow touch on `KeyJ`
    /// that dips to −1.2 mm for three frames (below the default 1 mm press depth, far above
    /// the 4 mm of a key press) after a 7 mm descent, so neither stroke nor hold time can
    /// reject it: only a deeper press threshold can.
    fn trace(layout: &Layout) -> SessionTrace {
        let f = layout.key("KeyF").unwrap().center();
        let j = layout.key("KeyJ").unwrap().center();
        let (lf, rj) = (Finger::new(Hand::Left, 2), Finger::new(Hand::Right, 2));
        let press = [
            20.0, 14.0, 8.0, 3.0, 0.0, -2.0, -4.0, -4.0, -4.0, -2.0, 0.0, 6.0, 15.0,
        ];
        let dip = [
            6.0, 6.0, 6.0, 6.0, 2.0, -1.2, -1.2, -1.2, 2.0, 6.0, 6.0, 6.0, 6.0,
        ];
        let mut t = SessionTrace::default();
        for k in 0..40 {
            let i = k % 13;
            let (hl, hr) = if k < 13 {
                (press[i], 6.0)
            } else if k < 26 {
                (20.0, dip[i])
            } else {
                (20.0, 6.0)
            };
            let s = |finger, pos: (f64, f64), h| TipSample {
                finger,
                pos_mm: [pos.0, pos.1],
                height_mm: h,
                left_px: [0.0; 2],
                reference_mm: 0.0,
                valid: true,
            };
            t.frames.push(TraceFrame {
                frame: k,
                t_ms: k as f64 * 1000.0 / 60.0,
                samples: vec![s(lf, f, hl), s(rj, j, hr)],
            });
        }
        t
    }

    #[test]
    fn refit_removes_a_false_press_and_keeps_the_real_one() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let t = trace(&layout);
        let base = PressParams {
            rest_relative: false,
            ..PressParams::default()
        };
        let before = press_codes(&t.replay(base, &layout).unwrap())
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>();
        assert_eq!(before, ["KeyF", "KeyJ"], "the dip is a false press at 1 mm");
        let prompt = vec!["KeyF".to_string()];
        let r = refit_press_params(&t, &layout, base, &prompt).unwrap();
        assert_eq!((r.errors_before, r.errors_after), (1, 0));
        let after = t.replay(r.params, &layout).unwrap();
        assert_eq!(press_codes(&after), ["KeyF"]);
        // The only fix: deeper than the dip's 1.2 mm (and shallower than the press's 4 mm).
        match r.params.keyboard {
            KeyboardKind::Mechanical { press_depth_mm, .. } => {
                assert!(
                    press_depth_mm > 1.2 && press_depth_mm < 4.0,
                    "{press_depth_mm}"
                );
            }
            KeyboardKind::Printed { .. } => panic!("kind changed"),
        }
        // A perfect session keeps its thresholds.
        let prompt = vec!["KeyF".to_string(), "KeyJ".to_string()];
        let r = refit_press_params(&t, &layout, base, &prompt).unwrap();
        assert_eq!(r.params, base);
    }
}
