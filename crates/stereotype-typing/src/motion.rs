//! Stage 4b, before the identities: how far each hand moved since the last frame, from the hands' upper
//! contour.
//!
//! The four fingers of a hand are evenly spaced (about one key pitch, 19 mm), so when a whole
//! hand jumps by about that much between two frames — a fast typist's right hand going from
//! Shift to `p`, or up to Backspace — each finger's nearest tip is its neighbour's, and
//! tracks that follow each finger alone shift their names by one finger. The hand's outline
//! is not periodic: the fingers have different lengths and the hand ends at its pinky's outer
//! side and at its index finger. So the shift that lays last frame's contour (the first skin
//! row per column, [`crate::tips::TipDetector::contour`]) over this frame's, within the
//! columns the hand covered, is the hand's own motion, whatever its fingers are called.
//!
//! For every horizontal shift `dx` in range, the vertical shift `dy` is the median of the
//! row differences over the columns both frames see skin in; the cost is the mean of those
//! differences' deviations from `dy` (each capped at [`MotionParams::cap_px`]), where a column
//! with skin in one frame only costs the cap. The cheapest `dx` wins; it is refused when
//! the frames share too few columns or the cost exceeds [`MotionParams::max_cost_px`].

use crate::TypingError;

/// Parameters of [`ContourMotion`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionParams {
    /// Largest horizontal shift searched (px, each way).
    pub max_shift_px: usize,
    /// Cap on one column's cost (px): a finger that moves alone changes its own columns by
    /// any amount, and costs no more than a column seen in one frame only.
    pub cap_px: f64,
    /// A shift whose mean cost exceeds this is no motion of the whole hand (px).
    pub max_cost_px: f64,
    /// Least fraction of the hand's columns with skin in both frames.
    pub min_overlap: f64,
    /// The columns compared reach this many finger widths
    /// ([`crate::tips::TipParams::finger_width_mm`]) beyond the hand's outer tips (default
    /// 0.5: to the outer side of its outer fingers).
    pub margin_fingers: f64,
    /// ... and span at least this many finger widths, centred on the hand's tips (default
    /// 4.5: a hand's four fingers and their sides). Two neighbouring tips alone cover less
    /// than two finger pitches, over which the contour repeats itself: in the noisy-webcam
    /// pangram, with only the right index and middle finger seen, the index reaching for `h`
    /// made a shift by one finger match best, and the labels went one finger off.
    pub min_width_fingers: f64,
    /// Fingers seen within this many frames count toward the hand's columns (default 10).
    pub recent_frames: usize,
}

impl Default for MotionParams {
    fn default() -> Self {
        Self {
            max_shift_px: 80,
            cap_px: 8.0,
            max_cost_px: 4.0,
            min_overlap: 0.5,
            margin_fingers: 0.5,
            min_width_fingers: 4.5,
            recent_frames: 10,
        }
    }
}

impl MotionParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`TypingError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), TypingError> {
        let bad = |name, got: String, expected| {
            Err(TypingError::InvalidParam {
                name,
                got,
                expected,
            })
        };
        if !(1..=1000).contains(&self.max_shift_px) {
            return bad(
                "max_shift_px",
                self.max_shift_px.to_string(),
                "1 to 1000 px",
            );
        }
        if !(self.cap_px.is_finite() && self.cap_px > 0.0) {
            return bad("cap_px", self.cap_px.to_string(), "a finite value > 0 px");
        }
        if !(self.max_cost_px.is_finite() && self.max_cost_px > 0.0) {
            return bad(
                "max_cost_px",
                self.max_cost_px.to_string(),
                "a finite value > 0 px",
            );
        }
        for (name, v) in [
            ("margin_fingers", self.margin_fingers),
            ("min_width_fingers", self.min_width_fingers),
        ] {
            if !(v.is_finite() && (0.0..=20.0).contains(&v)) {
                return bad(
                    name,
                    v.to_string(),
                    "a finite value in [0, 20] finger widths",
                );
            }
        }
        if !(self.min_overlap > 0.0 && self.min_overlap <= 1.0) {
            return bad(
                "min_overlap",
                self.min_overlap.to_string(),
                "a fraction in (0, 1]",
            );
        }
        Ok(())
    }
}

/// Keeps the previous frame's contour and finds how a range of its columns moved.
#[derive(Clone, Debug)]
pub struct ContourMotion {
    params: MotionParams,
    /// Last frame's contour (rows per column, NaN = no skin) and the full-image column of its
    /// first entry; empty before the first frame.
    prev: Vec<f64>,
    prev_origin: [usize; 2],
    /// Scratch: row differences of one shift.
    diffs: Vec<f64>,
}

impl ContourMotion {
    /// A motion finder with no previous frame yet.
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn new(params: MotionParams) -> Result<Self, TypingError> {
        params.validate()?;
        Ok(Self {
            params,
            prev: Vec::new(),
            prev_origin: [0, 0],
            diffs: Vec::new(),
        })
    }

    /// How the previous frame's contour over full-image columns `cols` (`[first, last]`, px)
    /// moved to become `contour` (this frame's, its rows counted from full-image row
    /// `origin[1]` and its first entry at full-image column `origin[0]`): `[dx, dy]` in
    /// pixels, or `None` before a previous frame, or when no shift matches well.
    ///
    /// ```
    /// use stereotype_typing::motion::{ContourMotion, MotionParams};
    ///
    /// // Two fingers (low rows are tips) that move 12 px right and 3 px up.
    /// let hand = |x: f64| 40.0 - 20.0 * (-((x - 30.0) / 6.0).powi(2)).exp()
    ///     - 26.0 * (-((x - 55.0) / 6.0).powi(2)).exp();
    /// let before: Vec<f64> = (0..120).map(|x| hand(x as f64)).collect();
    /// let after: Vec<f64> = (0..120).map(|x| hand(x as f64 - 12.0) - 3.0).collect();
    /// let mut m = ContourMotion::new(MotionParams::default())?;
    /// m.end_frame(&before, [100, 0]);
    /// let [dx, dy] = m.shift(&after, [100, 0], [115.0, 170.0]).unwrap();
    /// assert_eq!((dx, dy), (12.0, -3.0));
    /// # Ok::<(), stereotype_typing::TypingError>(())
    /// ```
    pub fn shift(
        &mut self,
        contour: &[f64],
        origin: [usize; 2],
        cols: [f64; 2],
    ) -> Option<[f64; 2]> {
        let p = self.params;
        if self.prev.is_empty() || cols[0].partial_cmp(&cols[1]).is_none_or(|o| o.is_gt()) {
            return None;
        }
        // The hand's columns in the previous contour.
        let [px0, py0] = self.prev_origin;
        let [x0, y0] = origin;
        // This frame's rows in the previous frame's row numbering.
        let dy0 = y0 as f64 - py0 as f64;
        let first = (cols[0].floor() as i64 - px0 as i64).max(0);
        let last = (cols[1].ceil() as i64 - px0 as i64).min(self.prev.len() as i64 - 1);
        if first > last {
            return None;
        }
        let range = first as usize..=last as usize;
        let seen = self.prev[range.clone()]
            .iter()
            .filter(|y| y.is_finite())
            .count();
        if seen == 0 {
            return None;
        }
        let max = p.max_shift_px as i64;
        let mut best: Option<(f64, i64, f64)> = None;
        for dx in -max..=max {
            self.diffs.clear();
            let mut one_sided = 0usize;
            for x in range.clone() {
                // The same column of the full image, shifted, in this frame's contour.
                let cx = x as i64 + px0 as i64 + dx - x0 as i64;
                let c = if (0..contour.len() as i64).contains(&cx) {
                    contour[cx as usize]
                } else {
                    f64::NAN
                };
                match (self.prev[x].is_finite(), c.is_finite()) {
                    (true, true) => self.diffs.push(c + dy0 - self.prev[x]),
                    (false, false) => {}
                    _ => one_sided += 1,
                }
            }
            let n = self.diffs.len();
            if (n as f64) < p.min_overlap * seen as f64 {
                continue;
            }
            let mid = n / 2;
            let (_, &mut dy, _) = self.diffs.select_nth_unstable_by(mid, f64::total_cmp);
            let sum: f64 = self
                .diffs
                .iter()
                .map(|d| (d - dy).abs().min(p.cap_px))
                .sum();
            let cost = (sum + one_sided as f64 * p.cap_px) / (n + one_sided) as f64;
            // Ties go to the smaller shift.
            let better = best.is_none_or(|(c, bdx, _)| {
                cost < c - 1e-9 || (cost <= c + 1e-9 && dx.abs() < bdx.abs())
            });
            if better {
                best = Some((cost, dx, dy));
            }
        }
        let (cost, dx, dy) = best?;
        (cost <= p.max_cost_px).then_some([dx as f64, dy])
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &MotionParams {
        &self.params
    }

    /// Keeps `contour` (its origin as in [`Self::shift`]) as the previous frame's.
    pub fn end_frame(&mut self, contour: &[f64], origin: [usize; 2]) {
        self.prev.clear();
        self.prev.extend_from_slice(contour);
        self.prev_origin = origin;
    }

    /// Forgets the previous frame (the keyboard was registered again).
    pub fn reset(&mut self) {
        self.prev.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A right hand's upper contour: four fingers of different lengths (rows; tips are
    /// minima), spaced `pitch` columns apart from `x` = `start`, and no skin beyond the hand.
    fn hand(len: usize, start: f64, pitch: f64, dy: f64) -> Vec<f64> {
        let depth = [22.0, 30.0, 27.0, 16.0];
        (0..len)
            .map(|x| {
                let x = x as f64;
                if x < start - pitch * 0.6 || x > start + pitch * 3.6 {
                    return f64::NAN;
                }
                let mut y = 60.0;
                for (k, d) in depth.iter().enumerate() {
                    let c = start + pitch * k as f64;
                    y -= d * (-((x - c) / (pitch * 0.3)).powi(2)).exp();
                }
                y + dy
            })
            .collect()
    }

    #[test]
    fn a_hand_that_jumps_by_one_finger_pitch_is_found_where_it_went() {
        // 45 px between fingers; the hand jumps 47 px left and 20 px up in one frame: each
        // finger lands 2 px from where its neighbour was.
        let before = hand(400, 200.0, 45.0, 0.0);
        let after = hand(400, 153.0, 45.0, -20.0);
        let mut m = ContourMotion::new(MotionParams::default()).unwrap();
        m.end_frame(&before, [0, 0]);
        let cols = [200.0 - 30.0, 200.0 + 3.0 * 45.0 + 30.0];
        let [dx, dy] = m.shift(&after, [0, 0], cols).unwrap();
        assert_eq!(dx, -47.0);
        assert!((dy + 20.0).abs() < 1e-9, "dy {dy}");
    }

    #[test]
    fn one_finger_moving_alone_leaves_the_hand_where_it_was() {
        let before = hand(400, 200.0, 45.0, 0.0);
        let mut after = before.clone();
        // The middle finger lifts 25 rows (a press's lift) over its own columns.
        for y in &mut after[232..258] {
            *y += 25.0;
        }
        let mut m = ContourMotion::new(MotionParams::default()).unwrap();
        m.end_frame(&before, [0, 0]);
        let [dx, dy] = m.shift(&after, [0, 0], [170.0, 365.0]).unwrap();
        assert_eq!((dx, dy), (0.0, 0.0));
    }

    #[test]
    fn a_moved_region_of_interest_is_accounted_for() {
        // The same contour, this frame's cut from 30 columns farther right and 12 rows lower.
        let before = hand(400, 200.0, 45.0, 0.0);
        let after: Vec<f64> = before[30..].iter().map(|y| y - 12.0).collect();
        let mut m = ContourMotion::new(MotionParams::default()).unwrap();
        m.end_frame(&before, [10, 5]);
        let [dx, dy] = m.shift(&after, [40, 17], [180.0, 375.0]).unwrap();
        assert_eq!((dx, dy), (0.0, 0.0));
    }

    #[test]
    fn no_motion_without_a_previous_frame_or_a_match() {
        let before = hand(400, 200.0, 45.0, 0.0);
        let mut m = ContourMotion::new(MotionParams::default()).unwrap();
        assert_eq!(m.shift(&before, [0, 0], [170.0, 365.0]), None);
        m.end_frame(&before, [0, 0]);
        // The hand is gone.
        let empty = vec![f64::NAN; 400];
        assert_eq!(m.shift(&empty, [0, 0], [170.0, 365.0]), None);
        // A contour unlike any shift of the old one (a flat edge, 15 rows of noise).
        let other: Vec<f64> = (0..400)
            .map(|x| 40.0 + 15.0 * ((x * 7919) % 13) as f64 / 13.0)
            .collect();
        assert_eq!(m.shift(&other, [0, 0], [170.0, 365.0]), None);
        m.reset();
        assert_eq!(m.shift(&before, [0, 0], [170.0, 365.0]), None);
    }

    #[test]
    fn params_are_validated() {
        let ok = MotionParams::default();
        assert!(ok.validate().is_ok());
        for (bad, field) in [
            (
                MotionParams {
                    max_shift_px: 0,
                    ..ok
                },
                "max_shift_px",
            ),
            (
                MotionParams {
                    cap_px: f64::NAN,
                    ..ok
                },
                "cap_px",
            ),
            (
                MotionParams {
                    max_cost_px: 0.0,
                    ..ok
                },
                "max_cost_px",
            ),
            (
                MotionParams {
                    min_overlap: 1.5,
                    ..ok
                },
                "min_overlap",
            ),
            (
                MotionParams {
                    margin_fingers: -1.0,
                    ..ok
                },
                "margin_fingers",
            ),
            (
                MotionParams {
                    min_width_fingers: f64::INFINITY,
                    ..ok
                },
                "min_width_fingers",
            ),
        ] {
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
    }
}
