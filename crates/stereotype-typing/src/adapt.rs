//! Adaptive height reference per finger.
//!
//! The point the pair triangulates on a finger is the top of its silhouette. For a finger that
//! is flat that is the fingertip, but a finger that presses steeply shows its last knuckle
//! instead, a few millimetres higher. The *changes* of that height follow the pad exactly (the
//! whole finger goes down with the key), so each finger's height is referred to the lowest level
//! it reaches at the end of a *stroke* — the bottom of the key travel (or the paper) — learned
//! online: the floor follows new minima at once (of a 3-frame median, so single outliers don't
//! count) and drifts up slowly otherwise, so a wrong minimum is forgotten.
//!
//! Only a minimum that ends a stroke counts: the finger must have come down at least
//! [`AdaptParams::learn_stroke_mm`] within [`AdaptParams::learn_window_ms`]. A resting finger
//! sits on the key tops and never strokes, so its floor stays unknown and its rest is not
//! mistaken for the bottom of a press.

use stereotype_layout::Finger;

use crate::TypingError;

/// Parameters of [`HeightReference`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptParams {
    /// Measured height minus pad height before a finger's floor is known (mm; default 4).
    pub default_offset_mm: f64,
    /// The same for a thumb (mm; default 0). A thumb lies along the keys and the top of its
    /// silhouette is its tip, not a knuckle: with the patch split of
    /// [`crate::tips::TipParams::occlusion_ratio`] the right thumb reads 1–3 mm above its pad
    /// on the simulated scenarios, and 4 mm less would make a resting thumb a key at the
    /// bottom of its travel (4 went with the whole patch, which read the right thumb 5–8 mm
    /// high).
    pub thumb_offset_mm: f64,
    /// How fast the floor rises when nothing goes lower (mm/s; default 0.5).
    pub rise_mm_s: f64,
    /// Lowest measured height accepted as a floor (mm; default −15).
    pub min_floor_mm: f64,
    /// Descent that makes a minimum the end of a stroke (mm; default 6: a press from a hover
    /// of ≥ 2 mm plus the 4 mm travel, far above the ≈ 1 mm jitter of a resting finger).
    pub learn_stroke_mm: f64,
    /// Window in which that descent must happen (ms; default 500).
    pub learn_window_ms: f64,
    /// Whether thumbs learn a floor too (default false). When false a thumb's pad height is
    /// always its measured height less [`Self::thumb_offset_mm`]: with the patch split of
    /// [`crate::tips::TipParams::occlusion_ratio`] a thumb reads within 1–3 mm of its pad,
    /// and a resting thumb whose reading jumps up for a few frames (the other thumb moving
    /// beside it changes its patch) and comes back has made a "stroke" whose bottom, its rest,
    /// would be taken for the key bottom, so that the rest reads a press
    /// (docs/bench/2026-12-13-typing.md, seventeenth session).
    pub learn_thumbs: bool,
}

impl Default for AdaptParams {
    fn default() -> Self {
        Self {
            default_offset_mm: 4.0,
            thumb_offset_mm: 0.0,
            rise_mm_s: 0.5,
            min_floor_mm: -15.0,
            learn_stroke_mm: 6.0,
            learn_window_ms: 500.0,
            learn_thumbs: false,
        }
    }
}

impl AdaptParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`TypingError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), TypingError> {
        if !(self.default_offset_mm.is_finite() && self.default_offset_mm.abs() < 50.0) {
            return Err(TypingError::InvalidParam {
                name: "default_offset_mm",
                got: self.default_offset_mm.to_string(),
                expected: "|value| < 50 mm",
            });
        }
        if !(self.thumb_offset_mm.is_finite() && self.thumb_offset_mm.abs() < 50.0) {
            return Err(TypingError::InvalidParam {
                name: "thumb_offset_mm",
                got: self.thumb_offset_mm.to_string(),
                expected: "|value| < 50 mm",
            });
        }
        if !(self.rise_mm_s >= 0.0 && self.rise_mm_s < 100.0) {
            return Err(TypingError::InvalidParam {
                name: "rise_mm_s",
                got: self.rise_mm_s.to_string(),
                expected: "0 ≤ value < 100 mm/s",
            });
        }
        if !(self.learn_stroke_mm.is_finite() && self.learn_stroke_mm >= 0.0) {
            return Err(TypingError::InvalidParam {
                name: "learn_stroke_mm",
                got: self.learn_stroke_mm.to_string(),
                expected: "a finite value ≥ 0 mm",
            });
        }
        if !(self.learn_window_ms > 0.0 && self.learn_window_ms <= 5000.0) {
            return Err(TypingError::InvalidParam {
                name: "learn_window_ms",
                got: self.learn_window_ms.to_string(),
                expected: "0 < value ≤ 5000 ms",
            });
        }
        Ok(())
    }
}

/// Samples of recent medians kept per finger: 0.5 s at 120 fps.
const PEAK_HISTORY: usize = 64;

#[derive(Clone, Copy, Debug)]
struct FingerFloor {
    recent: [f64; 3],
    n: usize,
    floor: Option<f64>,
    last_t: f64,
    /// Recent (t_ms, median) pairs, a ring.
    medians: [(f64, f64); PEAK_HISTORY],
    next: usize,
}

impl Default for FingerFloor {
    fn default() -> Self {
        Self {
            recent: [0.0; 3],
            n: 0,
            floor: None,
            last_t: 0.0,
            medians: [(f64::NEG_INFINITY, f64::NAN); PEAK_HISTORY],
            next: 0,
        }
    }
}

impl FingerFloor {
    /// Highest median within `window_ms` before `t_ms`.
    fn peak(&self, t_ms: f64, window_ms: f64) -> f64 {
        self.medians
            .iter()
            .filter(|(t, m)| t_ms - t <= window_ms && m.is_finite())
            .map(|m| m.1)
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Per-finger floors; turns measured heights into pad heights.
#[derive(Clone, Debug)]
pub struct HeightReference {
    params: AdaptParams,
    /// Depth of a press below the key tops (mm): the key travel, 0 on paper.
    travel_mm: f64,
    fingers: [FingerFloor; 10],
}

impl HeightReference {
    /// A reference for a keyboard whose keys travel `travel_mm` (0 for paper).
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn new(params: AdaptParams, travel_mm: f64) -> Result<Self, TypingError> {
        params.validate()?;
        Ok(Self {
            params,
            travel_mm,
            fingers: [FingerFloor::default(); 10],
        })
    }

    /// Forgets what was learned (for heights measured against a new keyboard pose).
    pub fn reset(&mut self) {
        self.fingers = [FingerFloor::default(); 10];
    }

    /// The pad height for finger `i` measured at `h` (mm) at time `t_ms`.
    pub fn update(&mut self, i: usize, t_ms: f64, h: f64) -> f64 {
        let p = self.params;
        if !p.learn_thumbs && Finger::ALL[i].is_thumb() {
            return h - p.thumb_offset_mm;
        }
        let f = &mut self.fingers[i];
        f.recent = [f.recent[1], f.recent[2], h];
        f.n += 1;
        if let Some(fl) = f.floor.as_mut() {
            *fl += p.rise_mm_s * ((t_ms - f.last_t).max(0.0) / 1000.0);
        }
        f.last_t = t_ms;
        if f.n >= 3 {
            let mut r = f.recent;
            r.sort_by(f64::total_cmp);
            let med = r[1];
            let stroke = f.peak(t_ms, p.learn_window_ms) - med;
            if med >= p.min_floor_mm
                && stroke >= p.learn_stroke_mm
                && f.floor.is_none_or(|fl| med < fl)
            {
                f.floor = Some(med);
            }
            f.medians[f.next] = (t_ms, med);
            f.next = (f.next + 1) % PEAK_HISTORY;
        }
        match f.floor {
            // Only a floor that lies below the default offset's prediction is trusted: before
            // the finger has pressed, its floor is just its lowest hover.
            Some(fl) if fl < p.default_offset_mm - self.travel_mm + 3.0 => h - fl - self.travel_mm,
            _ if Finger::ALL[i].is_thumb() => h - p.thumb_offset_mm,
            _ => h - p.default_offset_mm,
        }
    }
}

#[cfg(test)]
mod tests {
    //! A finger measured 5 mm too high that hovers at 12 and presses to −4 (travel 4): after
    //! its first press the reference must report the press bottom at −4 ± 0.1 and the hover
    //! at 12 ± 0.5 (the floor drifts up 0.5 mm/s over the 1 s between presses).
    use super::*;

    #[test]
    fn floor_learns_the_key_bottom() {
        let mut r = HeightReference::new(AdaptParams::default(), 4.0).unwrap();
        let mut t = 0.0;
        let mut out = Vec::new();
        for cycle in 0..3 {
            for k in 0..60 {
                let pad = if (20..30).contains(&k) { -4.0 } else { 12.0 };
                out.push((cycle, k, r.update(2, t, pad + 5.0)));
                t += 1000.0 / 60.0;
            }
        }
        let last: Vec<_> = out.iter().filter(|o| o.0 == 2).collect();
        assert!((last[25].2 + 4.0).abs() < 0.1, "{:?}", last[25]);
        assert!((last[50].2 - 12.0).abs() < 0.5, "{:?}", last[50]);
    }

    /// Before a floor is known a thumb's pad is its measurement less the thumb's offset, a
    /// finger's less the fingers' (Finger::ALL: 0 and 5 are the thumbs).
    #[test]
    fn thumbs_have_their_own_default_offset() {
        let p = AdaptParams {
            thumb_offset_mm: 1.5,
            ..AdaptParams::default()
        };
        let mut r = HeightReference::new(p, 4.0).unwrap();
        for (i, want) in [(0, 8.5), (5, 8.5), (1, 6.0), (9, 6.0)] {
            assert_eq!(r.update(i, 0.0, 10.0), want, "finger {i}");
        }
        let bad = AdaptParams {
            thumb_offset_mm: f64::NAN,
            ..AdaptParams::default()
        };
        assert!(HeightReference::new(bad, 4.0).is_err());
    }

    /// A resting thumb whose reading jumps 6 mm up for 15 frames and comes back (measured 0.5
    /// mm above its pad, offset 0) has made a stroke: learning, its floor becomes its rest and
    /// the rest reads −4 mm, a key at the bottom of its travel; with `learn_thumbs` off it
    /// keeps reading its measurement less the offset. Fingers still learn. (The floor rises
    /// 0.5 mm/s for the 0.4 s after it is learned: ±0.25 mm.)
    #[test]
    fn thumbs_can_be_kept_from_learning_a_floor() {
        let reading = |k: usize| if (20..35).contains(&k) { 6.5 } else { 0.5 };
        let last_rest = |learn_thumbs: bool, i: usize| {
            let p = AdaptParams {
                thumb_offset_mm: 0.0,
                learn_thumbs,
                ..AdaptParams::default()
            };
            let mut r = HeightReference::new(p, 4.0).unwrap();
            (0..60)
                .map(|k| r.update(i, k as f64 * 1000.0 / 60.0, reading(k)))
                .last()
                .unwrap()
        };
        assert!((last_rest(true, 5) + 4.0).abs() < 0.25);
        assert_eq!(last_rest(false, 5), 0.5);
        assert!((last_rest(false, 6) + 4.0).abs() < 0.25);
    }

    /// A finger resting on the key tops, measured 2 mm low with ±0.8 mm jitter, never strokes:
    /// its floor stays unknown and its pad height is its measurement minus the default offset,
    /// never the −4 mm of a key bottom that a floor learned at rest would give.
    #[test]
    fn a_resting_finger_learns_no_floor() {
        let mut r = HeightReference::new(AdaptParams::default(), 4.0).unwrap();
        let mut t = 0.0;
        for k in 0..300 {
            let jitter = [0.8, -0.8, 0.3, -0.5, 0.0][k % 5];
            let h = r.update(4, t, -2.0 + jitter);
            assert!((h - (-2.0 + jitter - 4.0)).abs() < 1e-9, "frame {k}: {h}");
            t += 1000.0 / 60.0;
        }
    }
}
