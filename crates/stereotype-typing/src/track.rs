//! Stage 4b: which finger is which — hand side and finger identity, tracked across frames.
//!
//! Each frame's tips (layout coordinates) are split into a left and a right group (at most
//! five each, the left group at smaller `u`) and each group is assigned to its hand's five
//! fingers by an exhaustive search (at most 6⁵ assignments per hand, including "not a finger").
//! The cost of putting a tip on a finger is its distance to where that finger is predicted
//! (constant velocity from its track, or, for a finger not seen for a while, its touch-typing
//! home key), plus a penalty when two of the fingers 2–5 come out in the wrong left-to-right
//! order, plus a weak pull toward each finger's touch-typing home beyond one key's reach.
//! Fingers without a tip are simply unobserved this frame. When the hand's own motion since
//! the last frame is known ([`crate::motion`]), [`FingerTracker::move_hand`] moves its tracks
//! by it first, so the predictions follow a hand that jumps by a finger pitch.

use stereotype_layout::{Finger, Hand, Layout, home_code};

use crate::TypingError;
use crate::tips::Tip;

/// Parameters of [`FingerTracker`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackParams {
    /// Largest distance from a tracked finger's prediction still assigned to it (mm).
    pub gate_mm: f64,
    /// Largest distance from a home key for a finger without a recent track (mm).
    pub home_gate_mm: f64,
    /// Frames after which a lost finger's track gives way to its home key.
    pub max_age_frames: usize,
    /// Frames over which a lost finger's velocity is extrapolated (default 3); beyond that its
    /// prediction stays where that leaves it, while the gate keeps growing. A finger unseen
    /// for longer has stopped or turned: resting-hands (2 s) lost the left middle finger
    /// lifting off `d`, and 21 frames of its upward speed put its prediction 50 mm up the
    /// keyboard, on a spurious tip at the far edge, whose track then kept the finger's name
    /// from its own tip pressing `e` (the ring finger's took it). Measured on 40 simulated
    /// clips and eight pangrams (docs/bench/2026-12-13-typing.md, seventeenth session).
    pub max_extrapolate_frames: usize,
    /// Cost of leaving a tip unassigned (mm-equivalent).
    pub skip_cost_mm: f64,
    /// Penalty for fingers 2–5 out of left-to-right order, and for a thumb farther from the
    /// typist than a finger of its hand (mm-equivalent).
    pub order_penalty_mm: f64,
    /// How far a thumb may lie beyond (farther from the typist than) a finger of its hand
    /// before that costs [`Self::order_penalty_mm`] (mm, layout `v`); the default −5 asks a
    /// thumb to lie at least 5 mm nearer the typist than each finger seen with it.
    pub thumb_margin_mm: f64,
    /// Cost per mm that a tip lies farther than [`Self::home_radius_mm`] from the home key of
    /// the finger it is given (mm-equivalent per mm; default 0.6, 0 turns it off). Tracks
    /// alone let a thumb's name continue onto the other thumb's tip (both rest near the middle
    /// of the space bar), and let labels shifted by one finger after a fast move of the hand
    /// (the four fingers are evenly spaced) last as long as the hand stays; this weak pull
    /// toward the touch-typing homes gives the thumbs their own halves of the bar and brings
    /// shifted labels back sooner (fast-typist-s63's right hand, shifted at frame 38: its
    /// three wrong labels last to frames 40, 58 and 72 instead of 83, 149 and 82), without
    /// overriding a reach to a neighbouring key. Measured on 42 simulated clips: wrong finger labels 4.9 → 3.4 % of the tips, mean F1
    /// +0.000…+0.021 on each of four clip sets, false presses 5.7 → 3.4 per 100 keys
    /// (docs/bench/2026-12-13-typing.md).
    pub home_weight: f64,
    /// Distance from its home key within which a finger's tip costs nothing (mm; default 20,
    /// about one key pitch: a reach to a neighbouring key is free).
    pub home_radius_mm: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        Self {
            gate_mm: 30.0,
            home_gate_mm: 70.0,
            max_age_frames: 30,
            max_extrapolate_frames: 3,
            skip_cost_mm: 45.0,
            order_penalty_mm: 25.0,
            thumb_margin_mm: -5.0,
            home_weight: 0.6,
            home_radius_mm: 20.0,
        }
    }
}

impl TrackParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`TypingError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), TypingError> {
        let check = |name, v: f64, ok: bool, expected| {
            if ok && v.is_finite() {
                Ok(())
            } else {
                Err(TypingError::InvalidParam {
                    name,
                    got: v.to_string(),
                    expected,
                })
            }
        };
        for (name, v) in [
            ("gate_mm", self.gate_mm),
            ("home_gate_mm", self.home_gate_mm),
            ("skip_cost_mm", self.skip_cost_mm),
            ("order_penalty_mm", self.order_penalty_mm),
        ] {
            check(name, v, v > 0.0, "a finite value > 0 mm")?;
        }
        let m = self.thumb_margin_mm;
        check(
            "thumb_margin_mm",
            m,
            m.abs() < 50.0,
            "a finite value in (-50, 50) mm",
        )?;
        let w = self.home_weight;
        check(
            "home_weight",
            w,
            (0.0..10.0).contains(&w),
            "a finite value in [0, 10)",
        )?;
        let r = self.home_radius_mm;
        check("home_radius_mm", r, r >= 0.0, "a finite value ≥ 0 mm")?;
        Ok(())
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Track {
    pos: [f64; 2],
    /// Where the last tip lay in the rectified left image (px).
    px: [f64; 2],
    vel: [f64; 2],
    last: Option<usize>,
    radius: Option<f64>,
}

/// Assigns tips to fingers frame by frame.
#[derive(Clone, Debug)]
pub struct FingerTracker {
    params: TrackParams,
    tracks: [Track; 10],
    home: [Option<[f64; 2]>; 10],
    /// The frame of the last [`FingerTracker::update`].
    last_frame: Option<usize>,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl FingerTracker {
    /// A tracker for `layout` (home keys from the touch-typing assignment).
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn new(params: TrackParams, layout: &Layout) -> Result<Self, TypingError> {
        params.validate()?;
        let numpad = layout.is_numpad();
        let mut home = [None; 10];
        for (h, f) in home.iter_mut().zip(Finger::ALL) {
            let code = home_code(f, numpad);
            *h = layout.key(code).map(|k| {
                let (u, v) = k.center();
                if f.is_thumb() && code == "Space" {
                    // Both thumbs share the space bar: each rests on its own half.
                    let off = if f.hand == Hand::Left { -0.25 } else { 0.25 };
                    [u + off * k.rect.w, v]
                } else {
                    [u, v]
                }
            });
        }
        Ok(Self {
            params,
            tracks: [Track::default(); 10],
            home,
            last_frame: None,
        })
    }

    fn predict(&self, i: usize, frame: usize) -> Option<([f64; 2], f64)> {
        let t = &self.tracks[i];
        match t.last {
            Some(last) if frame.saturating_sub(last) <= self.params.max_age_frames => {
                let dt = (frame - last) as f64;
                let dv = dt.min(self.params.max_extrapolate_frames as f64);
                Some((
                    [t.pos[0] + t.vel[0] * dv, t.pos[1] + t.vel[1] * dv],
                    self.params.gate_mm + 4.0 * dt.min(8.0),
                ))
            }
            _ => self.home[i].map(|h| (h, self.params.home_gate_mm)),
        }
    }

    /// Best assignment of `group` (indices into `tips`) to the fingers of `hand`;
    /// returns the cost and, per digit 1..=5, the tip index.
    fn assign_hand(
        &self,
        tips: &[Tip],
        group: &[usize],
        hand: Hand,
        frame: usize,
    ) -> (f64, [Option<usize>; 5]) {
        let base = if hand == Hand::Left { 0 } else { 5 };
        let preds: Vec<Option<([f64; 2], f64)>> =
            (0..5).map(|d| self.predict(base + d, frame)).collect();
        let p = self.params;
        let k = group.len();
        let mut choice = vec![0usize; k]; // 0 = skip, 1..=5 = digit
        let mut best = (f64::INFINITY, [None; 5]);
        let total = 6usize.pow(k as u32);
        for code in 0..total {
            let mut c = code;
            let mut used = [false; 6];
            let mut ok = true;
            for ch in choice.iter_mut() {
                *ch = c % 6;
                c /= 6;
                if *ch > 0 {
                    if used[*ch] {
                        ok = false;
                        break;
                    }
                    used[*ch] = true;
                }
            }
            if !ok {
                continue;
            }
            let mut cost = 0.0;
            for (j, &ch) in choice.iter().enumerate() {
                if ch == 0 {
                    cost += p.skip_cost_mm;
                    continue;
                }
                let pos = tips[group[j]].pos_mm;
                match preds[ch - 1] {
                    Some((q, gate)) => {
                        let d = dist(pos, q);
                        if d > gate {
                            cost = f64::INFINITY;
                            break;
                        }
                        cost += d;
                    }
                    None => cost += p.skip_cost_mm * 0.9,
                }
                if let Some(hm) = self.home[base + ch - 1] {
                    cost += p.home_weight * (dist(pos, hm) - p.home_radius_mm).max(0.0);
                }
            }
            if !cost.is_finite() {
                continue;
            }
            // Fingers 2–5 run pinky-to-index left to right on the left hand, and the other way
            // on the right hand.
            for a in 0..k {
                for b in 0..k {
                    let (da, db) = (choice[a], choice[b]);
                    if da == 1 && db >= 2 {
                        // The thumb rests on the row nearest the typist: a thumb farther
                        // from the typist than a finger of its hand is that finger.
                        let (va, vb) = (tips[group[a]].pos_mm[1], tips[group[b]].pos_mm[1]);
                        if va < vb - p.thumb_margin_mm {
                            cost += p.order_penalty_mm;
                        }
                    }
                    if da < 2 || db < 2 || da >= db {
                        continue;
                    }
                    let (ua, ub) = (tips[group[a]].pos_mm[0], tips[group[b]].pos_mm[0]);
                    let wrong = if hand == Hand::Left { ua < ub } else { ua > ub };
                    if wrong {
                        cost += p.order_penalty_mm;
                    }
                }
            }
            if cost < best.0 {
                let mut out = [None; 5];
                for (j, &ch) in choice.iter().enumerate() {
                    if ch > 0 {
                        out[ch - 1] = Some(group[j]);
                    }
                }
                best = (cost, out);
            }
        }
        best
    }

    /// Assigns this frame's tips; returns, per finger (`Finger::ALL` order), the tip index.
    pub fn update(&mut self, frame: usize, tips: &[Tip]) -> [Option<usize>; 10] {
        let mut order: Vec<usize> = (0..tips.len()).collect();
        order.sort_by(|&a, &b| tips[a].pos_mm[0].total_cmp(&tips[b].pos_mm[0]));
        // At most six candidates per hand (one spurious) keeps the search at 6⁶ per hand.
        order.truncate(12);
        let n = order.len();
        let mut best = (f64::INFINITY, [None; 10]);
        for split in n.saturating_sub(6)..=n.min(6) {
            let (l, r) = order.split_at(split);
            let (cl, al) = self.assign_hand(tips, l, Hand::Left, frame);
            let (cr, ar) = self.assign_hand(tips, r, Hand::Right, frame);
            if cl + cr < best.0 {
                let mut out = [None; 10];
                out[..5].copy_from_slice(&al);
                out[5..].copy_from_slice(&ar);
                best = (cl + cr, out);
            }
        }
        let out = best.1;
        self.last_frame = Some(frame);
        for (i, a) in out.iter().enumerate() {
            if let Some(j) = *a {
                let t = &mut self.tracks[i];
                let pos = tips[j].pos_mm;
                match t.last {
                    Some(last) if frame > last && frame - last <= self.params.max_age_frames => {
                        let dt = (frame - last) as f64;
                        let v = [(pos[0] - t.pos[0]) / dt, (pos[1] - t.pos[1]) / dt];
                        t.vel = [0.5 * t.vel[0] + 0.5 * v[0], 0.5 * t.vel[1] + 0.5 * v[1]];
                    }
                    _ => t.vel = [0.0, 0.0],
                }
                t.pos = pos;
                t.px = tips[j].left_px;
                t.last = Some(frame);
                let r = tips[j].radius_mm;
                t.radius = Some(t.radius.map_or(r, |old| 0.9 * old + 0.1 * r));
            }
        }
        out
    }

    /// The image columns spanned by the last tips of the fingers of `hand` seen in the last
    /// `recent` updates, and the mean of the tips the last update gave it (rectified left
    /// image, px); `None` when the last update gave it none.
    #[must_use]
    pub fn hand_extent(&self, hand: Hand, recent: usize) -> Option<([f64; 2], [f64; 2])> {
        let base = if hand == Hand::Left { 0 } else { 5 };
        let last = self.last_frame?;
        let mut cols = [f64::INFINITY, f64::NEG_INFINITY];
        let (mut sum, mut n) = ([0.0, 0.0], 0.0);
        for t in &self.tracks[base..base + 5] {
            let Some(seen) = t.last else { continue };
            if !t.px.iter().all(|c| c.is_finite()) || last - seen > recent {
                continue;
            }
            cols = [cols[0].min(t.px[0]), cols[1].max(t.px[0])];
            if seen == last {
                sum = [sum[0] + t.px[0], sum[1] + t.px[1]];
                n += 1.0;
            }
        }
        (n > 0.0).then(|| (cols, [sum[0] / n, sum[1] / n]))
    }

    /// Moves the tracks of `hand` by `by` (layout mm): the whole hand moved that much since
    /// the last update ([`crate::motion`]), so every one of its fingers — seen then or not — is
    /// predicted that far on, and a track's velocity keeps only its finger's own motion.
    pub fn move_hand(&mut self, hand: Hand, by: [f64; 2]) {
        let base = if hand == Hand::Left { 0 } else { 5 };
        for t in &mut self.tracks[base..base + 5] {
            if t.last.is_some() {
                t.pos = [t.pos[0] + by[0], t.pos[1] + by[1]];
            }
        }
    }

    /// The smoothed fingertip radius of finger `i` (`Finger::ALL` order), once seen.
    #[must_use]
    pub fn radius(&self, i: usize) -> Option<f64> {
        self.tracks.get(i).and_then(|t| t.radius)
    }
}

#[cfg(test)]
mod tests {
    //! Identity assignment on constructed tips: ten tips on the home keys must get the ten
    //! home fingers, and the identities must follow the tips when they all shift by 8 mm
    //! (well inside the 30 mm gate).
    use super::*;
    use nalgebra::Point3;

    fn tip(u: f64, v: f64) -> Tip {
        Tip {
            left_px: [0.0, 0.0],
            disparity: 0.0,
            radius_mm: 7.5,
            center: Point3::origin(),
            frontier: Point3::origin(),
            pos_mm: [u, v],
            height_mm: 10.0,
        }
    }

    /// The centre of `code` on `layout` (layout mm).
    fn key_centre(layout: &Layout, code: &str) -> [f64; 2] {
        let (u, v) = layout.key(code).unwrap().center();
        [u, v]
    }

    #[test]
    fn home_row_tips_get_home_fingers_and_keep_them() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let mut tr = FingerTracker::new(TrackParams::default(), &layout).unwrap();
        let tips: Vec<Tip> = Finger::ALL
            .iter()
            .map(|&f| {
                let h = tr.home[f.index()].unwrap();
                tip(h[0], h[1])
            })
            .collect();
        let a = tr.update(0, &tips);
        for (i, x) in a.iter().enumerate() {
            assert_eq!(*x, Some(i), "finger {:?}", Finger::ALL[i]);
        }
        let moved: Vec<Tip> = tips
            .iter()
            .rev()
            .map(|t| tip(t.pos_mm[0] + 8.0, t.pos_mm[1] - 3.0))
            .collect();
        let b = tr.update(1, &moved);
        for (i, x) in b.iter().enumerate() {
            assert_eq!(*x, Some(9 - i));
        }
        // Only the right index finger is seen: it is still R2.
        let one = [tip(moved[3].pos_mm[0] + 2.0, moved[3].pos_mm[1])];
        let c = tr.update(2, &one);
        assert_eq!(c[Finger::new(Hand::Right, 2).index()], Some(0));
        assert_eq!(c.iter().filter(|x| x.is_some()).count(), 1);
    }

    /// fast-typist-s82, frames 33–35 (the tips the detector found): the right hand, its
    /// pinky holding right Shift, jumps toward `p` by 20 mm left and 17 mm up in one frame,
    /// about one finger pitch, and its pinky by 47 mm. Each finger's own track then lies
    /// nearer its neighbour's new tip, so alone they hand the names on by one finger (the
    /// middle finger's name on the index tip, and so on, the index tip left over); moved by
    /// the hand's motion first ([`FingerTracker::move_hand`], as [`crate::motion`] measures
    /// it), every finger keeps its name.
    #[test]
    fn a_hand_that_jumps_by_a_finger_pitch_keeps_its_names_when_moved_first() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let right = |d: u8| Finger::new(Hand::Right, d).index();
        let before = [(181.0, 86.0), (200.0, 86.0), (219.0, 86.0), (258.0, 95.0)];
        let after = [
            (137.0, 104.0),
            (159.0, 70.0),
            (179.0, 70.0),
            (198.0, 70.0),
            (218.0, 65.0),
        ];
        let run = |moved: bool| {
            let mut tr = FingerTracker::new(TrackParams::default(), &layout).unwrap();
            // From the home keys to where the fingers were before the jump, in ten frames.
            let home: Vec<[f64; 2]> = (2..=5).map(|d| tr.home[right(d)].unwrap()).collect();
            for f in 0..=10 {
                let w = f as f64 / 10.0;
                let tips: Vec<Tip> = before
                    .iter()
                    .zip(&home)
                    .map(|(&(u, v), h)| tip(h[0] + w * (u - h[0]), h[1] + w * (v - h[1])))
                    .collect();
                let a = tr.update(f, &tips);
                for (j, d) in (2..=5).enumerate() {
                    assert_eq!(a[right(d)], Some(j), "frame {f} R{d} {a:?}");
                }
            }
            if moved {
                tr.move_hand(Hand::Right, [-20.0, -17.0]);
            }
            let tips: Vec<Tip> = after.iter().map(|&(u, v)| tip(u, v)).collect();
            tr.update(11, &tips)
        };
        let alone = run(false);
        assert_eq!(alone[right(2)], Some(2), "{alone:?}");
        assert_eq!(alone[right(4)], Some(4), "{alone:?}");
        let moved = run(true);
        for d in 2..=5 {
            assert_eq!(moved[right(d)], Some(usize::from(d) - 1), "R{d}: {moved:?}");
        }
    }

    #[test]
    fn a_hands_extent_is_that_of_its_recently_seen_tips() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let mut tr = FingerTracker::new(TrackParams::default(), &layout).unwrap();
        assert_eq!(tr.hand_extent(Hand::Right, 10), None);
        let at = |u: f64, v: f64, x: f64| Tip {
            left_px: [x, 250.0],
            ..tip(u, v)
        };
        let j = key_centre(&layout, "KeyJ");
        let l = key_centre(&layout, "KeyL");
        tr.update(0, &[at(j[0], j[1], 340.0), at(l[0], l[1], 390.0)]);
        assert_eq!(
            tr.hand_extent(Hand::Right, 10),
            Some(([340.0, 390.0], [365.0, 250.0]))
        );
        assert_eq!(tr.hand_extent(Hand::Left, 10), None);
        // Only the index finger is seen next: the ring finger's last tip still widens the
        // hand for ten frames, and the mean is that of this frame's tips.
        tr.update(1, &[at(j[0], j[1], 342.0)]);
        assert_eq!(
            tr.hand_extent(Hand::Right, 10),
            Some(([342.0, 390.0], [342.0, 250.0]))
        );
        assert_eq!(
            tr.hand_extent(Hand::Right, 0),
            Some(([342.0, 342.0], [342.0, 250.0]))
        );
    }

    /// resting-hands (2 s), simplified: the left hand rests on `a`, `s`, `f` (and the thumb
    /// on Space) while the middle finger lifts off `d` at 3.3 mm a frame for three frames and
    /// is lost; a spurious tip sits 65 mm up the keyboard from `d` all along. With the
    /// velocity extrapolated over the 21 frames the finger is unseen, its prediction reaches
    /// that tip, which takes its name; extrapolated over three, the name waits and goes to
    /// the finger's own tip when it shows on `e`.
    #[test]
    fn a_lost_finger_is_not_extrapolated_onto_a_far_tip() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let centre = |code: &str| key_centre(&layout, code);
        let d = centre("KeyD");
        let spurious = [d[0], d[1] - 65.0];
        let resting: Vec<Tip> = ["KeyA", "KeyS", "KeyF"]
            .iter()
            .map(|c| tip(centre(c)[0], centre(c)[1]))
            .chain([tip(centre("Space")[0] - 40.0, centre("Space")[1])])
            .collect();
        let l3 = Finger::new(Hand::Left, 3).index();
        let names = |max_extrapolate_frames: usize| {
            let params = TrackParams {
                max_extrapolate_frames,
                ..TrackParams::default()
            };
            let mut tr = FingerTracker::new(params, &layout).unwrap();
            let mut frame_tips = |f: usize, extra: &[[f64; 2]]| {
                let mut tips = resting.clone();
                tips.push(tip(spurious[0], spurious[1]));
                tips.extend(extra.iter().map(|p| tip(p[0], p[1])));
                let ids = tr.update(f, &tips);
                ids[l3].map(|j| tips[j].pos_mm)
            };
            for f in 0..4 {
                frame_tips(f, &[[d[0], d[1] - 3.3 * f as f64]]);
            }
            let mut on_spurious = false;
            for f in 4..25 {
                on_spurious |= frame_tips(f, &[]) == Some(spurious);
            }
            let e = centre("KeyE");
            (on_spurious, frame_tips(25, &[e]) == Some(e))
        };
        assert_eq!(names(3), (false, true));
        assert!(names(1000).0, "unbounded extrapolation reaches the far tip");
    }

    #[test]
    fn a_tip_that_climbs_above_the_fingers_is_not_the_thumb() {
        // The right thumb's tip is seen under the space bar and then climbs, 8 mm a frame,
        // to `I` while the index, ring and little fingers rest on `J`, `L`, `;` (the middle
        // finger unseen): a thumb cannot reach the top letter row past its resting fingers,
        // so the tip that got there is the middle finger. Without the rule (a margin no
        // tip exceeds) the track's continuity keeps it the thumb.
        let layout = Layout::builtin("ansi-104").unwrap();
        let centre = |code: &str| key_centre(&layout, code);
        let (i, space) = (centre("KeyI"), centre("Space"));
        assert!(space[1] > i[1] + 50.0, "layout v grows toward the typist");
        let rest = [centre("KeyJ"), centre("KeyL"), centre("Semicolon")];
        let label = |params: TrackParams| {
            let mut tr = FingerTracker::new(params, &layout).unwrap();
            let start = [i[0], space[1]];
            let steps = ((start[1] - i[1]) / 8.0).ceil() as usize;
            let mut last = [None; 10];
            for f in 0..=steps {
                let v = (start[1] - 8.0 * f as f64).max(i[1]);
                let mut tips: Vec<Tip> = rest.iter().map(|p| tip(p[0], p[1])).collect();
                tips.push(tip(i[0], v));
                last = tr.update(f, &tips);
            }
            last
        };
        let r1 = Finger::new(Hand::Right, 1).index();
        let r3 = Finger::new(Hand::Right, 3).index();
        let with_rule = label(TrackParams::default());
        assert_eq!(with_rule[r3], Some(3), "{with_rule:?}");
        assert_eq!(with_rule[r1], None, "{with_rule:?}");
        // The home pull (the thumb's home is on the space bar) would also keep the thumb off
        // `I`: without it too the thumb takes the tip.
        let without = label(TrackParams {
            thumb_margin_mm: 49.0,
            home_weight: 0.0,
            ..TrackParams::default()
        });
        assert_eq!(without[r1], Some(3), "{without:?}");
    }

    #[test]
    fn a_tip_far_from_a_thumbs_half_of_the_space_bar_is_the_other_thumb() {
        // Both hands rest on their home keys. The right thumb rests 22 mm left of its home on
        // the space bar (toward the middle) for five frames and is then lost under the palm,
        // while the left thumb's tip shows 38 mm left of the right thumb's home: 17 mm from
        // where the right thumb was, 21.5 mm from the left thumb's home. By the tracks alone
        // the tip continues the right thumb; with the pull toward the homes (18 mm beyond the
        // right thumb's 20 mm cost 0.6 each) it is the left thumb, on whose half it lies.
        let layout = Layout::builtin("ansi-104").unwrap();
        let probe = FingerTracker::new(TrackParams::default(), &layout).unwrap();
        let (l1, r1) = (
            Finger::new(Hand::Left, 1).index(),
            Finger::new(Hand::Right, 1).index(),
        );
        let (hl, hr) = (probe.home[l1].unwrap(), probe.home[r1].unwrap());
        // The thumbs' homes: a quarter of the 119 mm bar either side of its centre.
        assert!((hr[0] - hl[0] - 59.5).abs() < 0.1 && (hr[1] - hl[1]).abs() < 1e-9);
        let fingers: Vec<Tip> = Finger::ALL
            .iter()
            .filter(|f| !f.is_thumb())
            .map(|f| {
                let h = probe.home[f.index()].unwrap();
                tip(h[0], h[1])
            })
            .collect();
        let label = |params: TrackParams| {
            let mut tr = FingerTracker::new(params, &layout).unwrap();
            let mut tips = fingers.clone();
            tips.push(tip(hr[0] - 22.0, hr[1] - 5.0));
            for f in 0..5 {
                tr.update(f, &tips);
            }
            let mut tips = fingers.clone();
            tips.push(tip(hr[0] - 38.0, hr[1]));
            let a = tr.update(5, &tips);
            (a[l1], a[r1])
        };
        let thumb = Some(fingers.len());
        assert_eq!(label(TrackParams::default()), (thumb, None));
        let without = label(TrackParams {
            home_weight: 0.0,
            ..TrackParams::default()
        });
        assert_eq!(without, (None, thumb), "the test must need the home pull");
    }

    #[test]
    fn thumb_margin_is_validated() {
        for bad in [f64::NAN, 50.0, -80.0] {
            let p = TrackParams {
                thumb_margin_mm: bad,
                ..TrackParams::default()
            };
            assert!(p.validate().is_err(), "{bad}");
        }
    }

    #[test]
    fn home_pull_is_validated() {
        for bad in [f64::NAN, -0.1, 10.0, f64::INFINITY] {
            let p = TrackParams {
                home_weight: bad,
                ..TrackParams::default()
            };
            assert!(p.validate().is_err(), "home_weight {bad}");
        }
        for bad in [f64::NAN, -1.0, f64::INFINITY] {
            let p = TrackParams {
                home_radius_mm: bad,
                ..TrackParams::default()
            };
            assert!(p.validate().is_err(), "home_radius_mm {bad}");
        }
        let off = TrackParams {
            home_weight: 0.0,
            home_radius_mm: 0.0,
            ..TrackParams::default()
        };
        assert!(off.validate().is_ok());
    }
}
