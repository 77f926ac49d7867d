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
//!                            │  mechanical: h < −press_depth_mm (+ the rest level if < 0)
//!                            │  printed:    h < contact_mm and descent speed ≥ min_tap_speed
//!                            │  both: held for confirm_ms, after a stroke ≥ min_stroke_mm
//!                            ▼
//!                          Down ── h > −release_depth_mm (printed: h > release_mm) ──► Up
//! ```
//! Hysteresis (`press_depth_mm` > `release_depth_mm`) keeps depth noise from chattering, and a
//! finger that is lost for more than `max_missing_frames` while down is released, so no key stays
//! stuck and no event already emitted is taken back. Measured heights are not perfect: a rest
//! can read a few mm low (the height reference is tuned for steep pressing fingers), a misread
//! tip can dip for a frame. Hence the three guards: a press needs a *stroke* (it came down from
//! at least `min_stroke_mm` higher within `stroke_window_ms`), it must *hold* for `confirm_ms`,
//! and it must go below the finger's own *rest level* when that level is below the key tops.
//!
//! A finger can also press without ever reading below the key tops: when it presses steeply,
//! the silhouette's top is a knuckle that stays a few millimetres up. [`Landing`] catches
//! those by the shape of the stroke — a long descent that ends in a dwell, low and still —
//! and [`KnuckleLanding`] the finger curled under its middle joint, whose dwell reads as high
//! as a hover after a longer descent in place.
//! A thumb, seen from its side, reads its pad and its flank by turns; [`ThumbPress`] judges
//! it on the median of three heights. And a key that is down cannot go down again under
//! another finger's name.

use stereotype_core::{ImageView, Rgb8};
use stereotype_layout::{Finger, Layout, home_code};

use crate::TypingError;
use crate::event::{EventKind, KeyEvent};
use crate::keys::KeyLookup;

/// The kind of keyboard, which decides what a press looks like.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum KeyboardKind {
    /// Keys with travel: a press goes below the key tops.
    Mechanical {
        /// Depth below the key tops that makes a press (mm). Default 1.0: past the depth noise
        /// of about ±0.5 mm at 400 mm, well short of a 4 mm travel (a resting finger that
        /// reads low is kept from typing by [`PressParams::min_stroke_mm`]).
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
        /// Smallest mean downward speed over the last `tap_window_ms` for a tap (mm/s). The
        /// speed with which the pad reached the paper (the first sample below `contact_mm`)
        /// counts for as long as it stays there, since a pad stops dead on paper, and that
        /// speed is taken from the sample before when the finger was lost for longer than the
        /// window (up to 200 ms): printed-keyboard-s65's thumb went unseen for the seven
        /// frames it took to come down onto Space.
        min_tap_speed_mm_s: f64,
        /// Window for the tap speed (ms).
        tap_window_ms: f64,
        /// How much higher a thumb reads than its pad (mm; default 1.0): its contact height is
        /// `contact_mm` plus this. The camera sees a thumb from its side, and the top of its
        /// silhouette lies above the pad: on the simulated printed-keyboard clips a thumb on
        /// Space (true 0 mm) reads +1.0…+1.4 and missed the 1-mm contact height. Measured on
        /// ten printed-keyboard clips: 0 → 0.5, 1.0 or 1.5 raises F1 0.923 → 0.957 and lowers
        /// CER 9.7 → 6.1 %, with no false press more (docs/bench/2026-12-13-typing.md).
        thumb_lift_mm: f64,
    },
}

/// The height below which `finger` touches a printed keyboard (mm): `contact_mm`, raised by
/// `thumb_lift_mm` for a thumb (see [`KeyboardKind::Printed`]).
fn paper_contact(finger: Finger, contact_mm: f64, thumb_lift_mm: f64) -> f64 {
    if finger.digit == 1 {
        contact_mm + thumb_lift_mm
    } else {
        contact_mm
    }
}

impl KeyboardKind {
    /// Whether a pad at height `h` is above this keyboard's release level.
    fn is_up(self, h: f64) -> bool {
        match self {
            KeyboardKind::Mechanical {
                release_depth_mm, ..
            } => h > -release_depth_mm,
            KeyboardKind::Printed { release_mm, .. } => h > release_mm,
        }
    }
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
    /// Descent a press needs within `stroke_window_ms` (mm; default 3.5): a resting finger that
    /// already sits low (its rest misread, or a key held half down) does not type by jitter,
    /// nor one whose silhouette's top slides along it while the hand shifts (resting-hands:
    /// the right ring finger, still on `l`, read 2.9–3.1 mm lower for 14 frames while the
    /// thumb went to Space). Measured on 40 simulated clips: 3 → 3.5 removes three false
    /// presses of resting fingers (strokes of 3.05–3.4 mm) and no true press; 4 loses one
    /// (docs/bench/2026-12-13-typing.md). The descent is counted down to the lowest sample
    /// of the run below the press level, not the newest: two merged thumbs whose silhouette
    /// top moves onto the pressing one read 4.7 mm below the recent high and then 3.0
    /// (resting-hands' Space).
    pub min_stroke_mm: f64,
    /// Window for that descent (ms; default 400).
    pub stroke_window_ms: f64,
    /// A finger whose heights have stayed within 1.5 mm for this long has settled, and a
    /// stroke counts only from where it settled (ms; default 100, `None` turns it off): a
    /// finger that came down onto its rest key and sits there has spent that descent, and a
    /// reading that later sags by a millimetre is no press (resting-hands: the left middle
    /// finger came back onto `d` from `e` at +7 mm, sat at −0.3…+0.7 for 150 ms, then read
    /// −1.1 while the ring finger beside it pressed `s`, and typed `d`). A finger that hovers
    /// still before it presses settles at its hover, which the stroke still counts from.
    /// Measured on 40 simulated clips: that false press goes and nothing else changes (100
    /// and 150 ms alike; docs/bench/2026-12-13-typing.md).
    pub settle_ms: Option<f64>,
    /// Mechanical presses must go `press_depth_mm` below the finger's own rest level when it
    /// rests below the key tops (default true): a rest misread low is not a press.
    pub rest_relative: bool,
    /// Whether a finger that has sat still since it was first seen, within
    /// [`OPENING_REST_MAX_MM`] of the key tops, takes its rest level after
    /// [`OPENING_REST_SAMPLES`] samples rather than the usual 20 (default true). Hands lie on
    /// the keys when the recogniser starts; a finger that leaves its home key within the first
    /// third of a second (before a rest is taken) and comes back onto it otherwise lands at
    /// the default height reference's −4…−5 mm with no rest to measure the press depth from,
    /// and types its home key (resting-hands-s93: `d`, `f` and Space as the hands came back
    /// from an `r`). Measured on 40 simulated clips: false presses 2.78 → 2.42 per 100 keys,
    /// F1 0.951 → 0.953; on 16 more, 8.87 → 4.95 (docs/bench/2026-12-13-typing.md).
    pub opening_rest: bool,
    /// Time the press condition must hold, counting each sample for the interval since the
    /// one before it, and the first sample of a run for one frame interval even after a gap
    /// (ms; default 20): two samples at 60 fps, one at 30. A key stays down for 100 ms or
    /// more; a misread tip dips for one frame.
    pub confirm_ms: f64,
    /// A key let up by one finger is not pressed by another within this time (ms; default
    /// 50: three frames at 60 fps). A different finger pressing the key just released is the
    /// releasing finger's tip under another name (the tracker swapped two neighbours in the
    /// middle of the press); a real second press of a key comes from the same finger, ~100 ms
    /// or more later.
    pub handover_ms: f64,
    /// Presses seen as a stroke that lands and stays (see [`Landing`]); `None` turns the rule
    /// off.
    pub landing: Option<Landing>,
    /// Thumb presses on a keyboard with travel judged on the median of three heights (see
    /// [`ThumbPress`]); `None` turns the rule off.
    pub thumb: Option<ThumbPress>,
    /// Contact point → key.
    pub lookup: KeyLookup,
    /// A finger whose tip moves faster than this from one sample to the next (mm/s; default
    /// 750, 12.5 mm a frame at 60 fps) starts its height history afresh, as if just seen:
    /// the tracker has put its name on another tip, and a stroke from the old tip's height
    /// to the new one's is no stroke (resting-hands-s66: the left thumb's name moves from the
    /// right thumb's tip at +6 mm to its own resting tip, 14 mm away, which reads −4 mm; that
    /// typed Space). A finger coming down onto a key moves far slower sideways. Measured on
    /// 42 simulated clips: false presses 4.35 → 0.78 and 2.57 → 1.95 per 100 keys on two sets,
    /// one Space lost and one found (docs/bench/2026-12-13-typing.md). `None` keeps the
    /// history across any move.
    pub max_speed_mm_s: Option<f64>,
}

/// A second way a press shows: a finger that comes down a long way and then holds still,
/// low, is pressing, even when its height never reads below the key tops.
///
/// The point the pair triangulates is the top of the finger's silhouette. A finger that
/// presses steeply shows a knuckle there, a few millimetres above its pad, and how far above
/// depends on the finger's pose (which row it reaches for), so the learned per-finger floor
/// (`adapt`) can still leave a press reading +1…+3 mm. Such a press still has the shape of
/// one: a descent of a hover's height plus the travel, then a dwell for the time the key is
/// held. A hovering finger never descends that far to sit still low; a resting finger
/// already sits low and must, by this rule too, go below where it rests. Thumbs are left
/// out: the top of a thumb's silhouette is its side, which moves with the hand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landing {
    /// Descent within [`PressParams::stroke_window_ms`] (mm; default 8: hover heights are
    /// 8 mm or more, the travel adds 4, and the hand's own sway is a few mm).
    pub stroke_mm: f64,
    /// Time the finger must then hold still (ms, counting each sample for the interval since
    /// the one before it; default 30: three samples at 60 fps, two at 30). A key stays down
    /// for 60 ms or more.
    pub still_ms: f64,
    /// Largest spread of the heights while still (mm; default 2.5, the jitter of a knuckle
    /// top in noise).
    pub spread_mm: f64,
    /// Highest the finger may read while still (mm above the key tops; default 8). A press
    /// whose pad is hidden reads its knuckle: +1…+3 mm on the main block at 400 mm, +5…+6 mm
    /// on the numpad seen from 330 mm, where the view is steeper. Hovering fingers mostly read
    /// 9 mm or more, and the stroke (a hover's height and more, within the window), the still
    /// dwell and the rest-level guard keep the ones that read lower from landing: measured on
    /// 32 simulated clips, 8 instead of 3 adds no false press and raises the mean F1 from
    /// 0.838 to 0.884; 10 gives the same, 12 starts to lose presses
    /// (docs/bench/2026-12-13-typing.md).
    pub max_height_mm: f64,
    /// Shift of a landing's contact point toward the typist (layout `+v`, mm; default 10)
    /// before the key lookup. The point seen is the top of a steep finger, not its pad, and
    /// the pad lies toward the typist of it: measured on 20 simulated landings, the seen point
    /// fell 6 mm (main block at 400 mm, 3 landings) and 14 mm (numpad at 300 mm, 17) short of
    /// the key's centre on that axis; 10 mm puts 19 of the 20 inside their key (half a key is
    /// 9.5 mm) where none shifted put 6 there (docs/bench/2026-12-13-typing.md). A landing
    /// whose dwell reads at or below the key tops in pad heights and no more than 3 mm above
    /// them as measured (before the finger's height reference, [`TipSample::reference_mm`]; a
    /// pad in view reads +1 mm there at most), and a press seen below them, is not shifted:
    /// its contact point is the pad's. Nor is one whose shifted point falls on
    /// another finger's key (touch typing's assignment in the layout) while the point seen
    /// lies on the pressing finger's own: that finger was flatter than the shift assumes
    /// (fast-typist-s34 and noisy-webcam-s74 typed `m` for the middle finger's `k`).
    pub pad_offset_mm: f64,
    /// Landings seen at a knuckle well above the pad (see [`KnuckleLanding`]); `None` turns
    /// them off.
    pub knuckle: Option<KnuckleLanding>,
    /// A key pressed by a landing is also let go when the finger's seen point slides this far
    /// from where it landed (mm; default 9.5, half a key): a finger holding a key down does
    /// not slide over the keys, and a landing's release by height alone fails when the dwell
    /// was the finger's hover (numpad-s36: a ring finger coming back over its home key
    /// "landed" at +9.8 mm, hovered there at +10.6…+11.5 for 70 frames, below the +13.7 that
    /// releases it, and its next press, a plain one, was lost).
    pub release_slide_mm: f64,
}

/// A landing seen at a knuckle far above the pad: a finger that curls to press a key nearer
/// the typist hides its pad under its own middle joint, and the top of its silhouette is that
/// joint, 13–16 mm above the pad — as high as a hovering pad reads. It comes down with the
/// press all the same, in place, by a hover's height and the travel, and stops dead on the key
/// bottom, where a hovering finger does not come down that far. It is a [`Landing`] (the same
/// dwell, armed the same way, the same shift toward the typist for the lookup) with a longer
/// stroke and a higher ceiling.
///
/// The finger may lift and move to its key high up, lost between two views for a few
/// frames, but the stroke that counts is the one it makes over the key: the descent is
/// measured from the highest point within `travel_mm` of the dwell.
///
/// Two things look alike and are refused. A finger that uncurls back over its home key (the
/// silhouette's top goes from the joint to the pad, 12–15 mm lower, without the finger going
/// down) dwells where it sat still before: the dwell must lie `away_mm` from where the finger
/// last sat still (where its rest level was taken), unless it has pressed since and dips
/// below that rest (it came back to press that key); and it comes back from a key nearer
/// the typist: a dwell that lies wholly above [`Landing::max_height_mm`] must not lie more than
/// `back_mm` farther from the typist than the top of the descent (a curled finger presses
/// toward the typist). A reach whose top slides along the finger while it comes down moves
/// in the keyboard plane, and the part of its descent within `travel_mm` of the dwell is
/// short. A hover the finger settles into after an uncurl can still look like a landing
/// once the window has let go of the higher readings, long after it came down: a landing
/// must show within `late_ms` of its dwell lasting long enough. As every landing, it must go
/// below the finger's rest level when that rest is low (at most [`Landing::max_height_mm`]);
/// a rest above that is a hover, which a knuckle's dwell may match.
///
/// Measured on 40 simulated clips (docs/bench/2026-12-13-typing.md), with the shoulder tips
/// that keep such a finger tracked ([`crate::tips::TipParams::shoulder_mm`]): of the 25 `c`
/// presses (the left middle finger, bottom row) 14 are found, against 1 before; with the
/// descent counted near the dwell (the fourteenth session) two more are, and a numpad `5`
/// reached from `2` is typed on time; with the exception to the away guard and `late_ms`
/// (the fifteenth), a numpad `1` pressed again after a `4`, a printed home-row `k`, and no
/// late hovers (two false presses fewer).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KnuckleLanding {
    /// Descent within [`PressParams::stroke_window_ms`] (mm; default 12: a hover of 12 mm plus
    /// the 4-mm travel, less the jitter). 6 on a printed keyboard ([`PressParams::printed`]),
    /// which has no travel and where the joint comes down by less than the pad as the finger
    /// curls (printed-keyboard-s65: from +24.4 mm over the hover to +16.2 on the paper, 8.2
    /// mm for the pad's 12); measured on nine simulated printed clips, 8 → 7 typed two more
    /// `c` and no false press. 7 → 6 (with [`KnuckleLanding::late_ms`]) types a home-row `k`
    /// that came down from +12.8 to +6.0 mm and two more `c` on 13 printed clips, and no
    /// false press (docs/bench/2026-12-13-typing.md).
    pub stroke_mm: f64,
    /// Largest descent (mm; default 25): a joint over a hovering finger reads 25–28 mm, and a
    /// longer "descent" is a misread height (another surface matched) coming back.
    pub max_stroke_mm: f64,
    /// Highest the finger may read while still (mm above the key tops; default 18).
    pub max_height_mm: f64,
    /// Radius around the dwell, in the keyboard plane, within which the descent is measured
    /// (mm; default 5).
    pub travel_mm: f64,
    /// Largest move away from the typist (layout `−v`) from the top of the descent to a
    /// dwell that lies wholly above [`Landing::max_height_mm`] (mm; default 5: numpad-s36's
    /// index finger came back from `1` to `4` over 7.2 mm and dwelt at +11…+13).
    pub back_mm: f64,
    /// Distance the dwell must keep from where the finger last sat still (mm; default 9.5,
    /// half a key), unless the finger has pressed a key since it sat there and the dwell
    /// lies below that rest: it came back to press again (numpad: the index finger hovered
    /// over `1`, pressed `4`, and came back down onto `1` to +8.3 mm under its hover at +10.1;
    /// an uncurl comes down only to the hover).
    pub away_mm: f64,
    /// Time after the dwell has lasted [`Landing::still_ms`] within which the landing must be
    /// seen (ms; default 100). A finger comes down onto its key and the landing shows at
    /// once; one that fires later, because the window has since let go of an earlier high
    /// reading or the rest level moved, is a finger that sat down to hover (printed-keyboard-
    /// s108: the middle finger uncurled back over `d` from `c` and "landed" 19 frames into
    /// its hover, at +11.6 mm; dim-light-s32 typed a second `c` the same way).
    pub late_ms: f64,
    /// A finger curled down onto a lower row from where it sat (see [`CurledReach`]); `None`
    /// turns the exception off.
    pub reach: Option<CurledReach>,
}

/// The exception a [`KnuckleLanding`] makes for a finger that curls toward the typist: its dwell
/// lies nearer the typist (layout `+v`) than where the finger last sat still (where its rest
/// level was last taken), by `toward_mm` or more, and it then needs a descent of only
/// `stroke_mm` and may have moved `back_mm` away from the typist since the top of its descent.
/// Before the finger has sat still anywhere, its touch-typing home key stands for where it sat
/// (on main keyboards; a hand over a keypad hovers): a 3-s clip often holds no rest of the
/// pressing finger (quickstart-s80's `c`, three of the noisy-webcam clips' `c`,
/// fast-typist-s33's `x`; docs/bench, nineteenth session).
///
/// A finger curling from its home key onto the bottom row shows its pad (or the side of
/// its tip) over the key first, and then its middle joint, which comes down with the press
/// by less than the pad and lies nearer the finger's base: quickstart's `c` (left middle
/// finger) read +18.1 mm over the key and dwelt at +12.7 (true −4), a descent of 5.2–5.4 mm,
/// with the seen point 9.2 mm farther from the typist than at the top; far-camera's, of the
/// same pangram, 5.6–6.3 mm. The guards that the rule relaxes are for a finger uncurling back
/// over its home key, which dwells where it sat (not nearer the typist), and for the hovers
/// that follow. Measured on 40 simulated clips, nothing changes; on the eight pangrams these
/// two `c` are typed (F1 0.965 → 0.968); on 16 clips not used to choose it, one more press
/// (F1 0.904 → 0.910 on one set, the other unchanged); no false press anywhere
/// (docs/bench/2026-12-13-typing.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurledReach {
    /// How much nearer the typist the newest point must lie than where the finger last sat
    /// still (mm; default 4: the two `c` above lie 8.5 and 6.0 mm nearer).
    pub toward_mm: f64,
    /// Descent that suffices then (mm; default 5), in place of a longer
    /// [`KnuckleLanding::stroke_mm`].
    pub stroke_mm: f64,
    /// Largest move away from the typist allowed then (mm; default 10), in place of a
    /// shorter [`KnuckleLanding::back_mm`].
    pub back_mm: f64,
}

impl Default for CurledReach {
    fn default() -> Self {
        Self {
            toward_mm: 4.0,
            stroke_mm: 5.0,
            back_mm: 10.0,
        }
    }
}

impl Default for KnuckleLanding {
    fn default() -> Self {
        Self {
            stroke_mm: 12.0,
            max_stroke_mm: 25.0,
            max_height_mm: 18.0,
            travel_mm: 5.0,
            back_mm: 5.0,
            away_mm: 9.5,
            late_ms: 100.0,
            reach: Some(CurledReach::default()),
        }
    }
}

/// A third way a press shows, for thumbs on a keyboard with travel: the median of the thumb's
/// last three heights comes down a long way to just below the key tops.
///
/// The camera sees a thumb from its side, and the top of its silhouette jumps from frame to
/// frame between the pad's edge and the thumb's flank: a Space press reads −4, 0, −4, 0 mm
/// (simulated clips, true −4 mm throughout), so no two samples in a row are below the press
/// depth, or it reads at or above the key tops (−1…+2 mm) all the way down. The median of
/// three follows the press and not the jumps, and a thumb that comes down from a hover by more
/// than a hover's height to the key tops is pressing: a resting thumb does not come down, and
/// like every press this one must go a press depth below where the thumb rests when that is
/// lower than the level (a thumb that rests on the space bar reads as low as one pressing it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThumbPress {
    /// The median must go below this height (mm; default +1.5), or a press depth below the
    /// thumb's rest level when that lies lower (with [`PressParams::rest_relative`]; on a
    /// thumb that rests at +0.6, −0.4 mm). A thumb's silhouette top is its side, above
    /// the pad: on the eight simulated pangrams a thumb holding Space down (true −4 mm) reads
    /// a median of 2.0 mm above its pad (p90 3.6 mm), and some presses read 0…+2 mm
    /// throughout, which a level of −0.5 missed (a Space each in dim-light, fast-typist and
    /// noisy-webcam). A resting thumb reads as low (0.6 mm above its pad, p90 1.6): the hover
    /// it must come down from, and the level taken from its rest, keep it from typing.
    /// Measured on 40 simulated clips (five seed sets): −0.5 → +1.5 raises F1 0.936 → 0.941
    /// and lowers CER 12.3 → 11.3 % with no false press more; +0.5 finds fewer, +2.0 the same,
    /// +2.5 one fewer; on 16 clips not used to choose it, F1 0.882 → 0.904 and 0.891 → 0.902
    /// on its two sets, again with no false press more (docs/bench/2026-12-13-typing.md).
    pub level_mm: f64,
    /// How far above the press level the thumb must have hovered within
    /// [`PressParams::stroke_window_ms`] (mm; default 8: thumbs hover at 10 mm or more), the
    /// hover taken as the highest 5-sample median, i.e. a height held for three samples in
    /// five, which a tip jumping between silhouette points does not reach. The window counts
    /// the time the thumb was seen: one hidden under the palm on its way down (up to 1 s) came
    /// down from the hover it was last seen at.
    pub stroke_mm: f64,
    /// The press is released when the median rises above this height (mm; default 3.0), or as
    /// far above the level as this lies above `level_mm` when the level is taken from a lower
    /// rest; the next needs the median above
    /// `level_mm + stroke_mm / 2` first (one stroke, one press).
    pub release_mm: f64,
}

impl Default for ThumbPress {
    fn default() -> Self {
        Self {
            level_mm: 1.5,
            stroke_mm: 8.0,
            release_mm: 3.0,
        }
    }
}

impl Default for Landing {
    fn default() -> Self {
        Self {
            stroke_mm: 8.0,
            still_ms: 30.0,
            spread_mm: 2.5,
            max_height_mm: 8.0,
            pad_offset_mm: 10.0,
            knuckle: Some(KnuckleLanding::default()),
            release_slide_mm: 9.5,
        }
    }
}

impl Default for PressParams {
    fn default() -> Self {
        Self {
            keyboard: KeyboardKind::Mechanical {
                press_depth_mm: 1.0,
                release_depth_mm: 0.4,
            },
            contact_mm: 1.0,
            max_missing_frames: 3,
            min_stroke_mm: 3.5,
            stroke_window_ms: 400.0,
            settle_ms: Some(100.0),
            rest_relative: true,
            opening_rest: true,
            confirm_ms: 20.0,
            handover_ms: 50.0,
            landing: Some(Landing::default()),
            thumb: Some(ThumbPress::default()),
            max_speed_mm_s: Some(750.0),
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
                thumb_lift_mm: 1.0,
            },
            // Paper has no travel: the joint comes down by less than the hover's height (see
            // `KnuckleLanding::stroke_mm`).
            landing: Some(Landing {
                knuckle: Some(KnuckleLanding {
                    stroke_mm: 6.0,
                    ..KnuckleLanding::default()
                }),
                ..Landing::default()
            }),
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
                thumb_lift_mm,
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
                if !(thumb_lift_mm >= 0.0 && contact_mm + thumb_lift_mm < release_mm) {
                    return bad(
                        "thumb_lift_mm",
                        thumb_lift_mm,
                        "0 ≤ value < release_mm − contact_mm",
                    );
                }
            }
        }
        if !(self.contact_mm.is_finite() && self.contact_mm > -5.0 && self.contact_mm < 10.0) {
            return bad("contact_mm", self.contact_mm, "-5 < value < 10 mm");
        }
        if !(self.min_stroke_mm.is_finite() && self.min_stroke_mm >= 0.0) {
            return bad("min_stroke_mm", self.min_stroke_mm, "a finite value ≥ 0 mm");
        }
        if !(self.confirm_ms >= 0.0 && self.confirm_ms <= 500.0) {
            return bad("confirm_ms", self.confirm_ms, "0 ≤ value ≤ 500 ms");
        }
        if !(self.handover_ms >= 0.0 && self.handover_ms <= 500.0) {
            return bad("handover_ms", self.handover_ms, "0 ≤ value ≤ 500 ms");
        }
        if !(self.stroke_window_ms > 0.0 && self.stroke_window_ms <= 5000.0) {
            return bad(
                "stroke_window_ms",
                self.stroke_window_ms,
                "0 < value ≤ 5000 ms",
            );
        }
        if let Some(v) = self.max_speed_mm_s
            && !(v.is_finite() && v > 0.0)
        {
            return bad("max_speed_mm_s", v, "a finite value > 0 mm/s");
        }
        if let Some(v) = self.settle_ms
            && !(v.is_finite() && v > 0.0)
        {
            return bad("settle_ms", v, "a finite value > 0 ms");
        }
        if let Some(t) = self.thumb {
            if !(t.level_mm.is_finite() && t.level_mm.abs() < 10.0) {
                return bad("thumb level_mm", t.level_mm, "|value| < 10 mm");
            }
            if !(t.stroke_mm.is_finite() && t.stroke_mm > 0.0) {
                return bad("thumb stroke_mm", t.stroke_mm, "a finite value > 0 mm");
            }
            if !(t.release_mm > t.level_mm && t.release_mm < 20.0) {
                return bad("thumb release_mm", t.release_mm, "level_mm < value < 20 mm");
            }
        }
        if let Some(l) = self.landing {
            if !(l.stroke_mm.is_finite() && l.stroke_mm > 0.0) {
                return bad("landing stroke_mm", l.stroke_mm, "a finite value > 0 mm");
            }
            if !(l.still_ms > 0.0 && l.still_ms <= 500.0) {
                return bad("landing still_ms", l.still_ms, "0 < value ≤ 500 ms");
            }
            if !(l.release_slide_mm > 0.0 && l.release_slide_mm.is_finite()) {
                return bad(
                    "landing release_slide_mm",
                    l.release_slide_mm,
                    "a finite value > 0 mm",
                );
            }
            if !(l.spread_mm > 0.0 && l.spread_mm < 20.0) {
                return bad("landing spread_mm", l.spread_mm, "0 < value < 20 mm");
            }
            if !(l.max_height_mm.is_finite() && l.max_height_mm.abs() < 20.0) {
                return bad("landing max_height_mm", l.max_height_mm, "|value| < 20 mm");
            }
            if !(l.pad_offset_mm.is_finite() && l.pad_offset_mm.abs() < 30.0) {
                return bad("landing pad_offset_mm", l.pad_offset_mm, "|value| < 30 mm");
            }
            if let Some(k) = l.knuckle {
                if !(k.stroke_mm.is_finite() && k.stroke_mm > 0.0) {
                    return bad("knuckle stroke_mm", k.stroke_mm, "a finite value > 0 mm");
                }
                if !(k.max_stroke_mm >= k.stroke_mm && k.max_stroke_mm < 100.0) {
                    return bad(
                        "knuckle max_stroke_mm",
                        k.max_stroke_mm,
                        "stroke_mm ≤ value < 100 mm",
                    );
                }
                if !(k.max_height_mm.is_finite() && k.max_height_mm.abs() < 50.0) {
                    return bad("knuckle max_height_mm", k.max_height_mm, "|value| < 50 mm");
                }
                if !(k.travel_mm >= 0.0 && k.travel_mm < 50.0) {
                    return bad("knuckle travel_mm", k.travel_mm, "0 ≤ value < 50 mm");
                }
                if !(k.back_mm >= 0.0 && k.back_mm.is_finite()) {
                    return bad("knuckle back_mm", k.back_mm, "a finite value ≥ 0 mm");
                }
                if !(k.away_mm >= 0.0 && k.away_mm < 100.0) {
                    return bad("knuckle away_mm", k.away_mm, "0 ≤ value < 100 mm");
                }
                if !(k.late_ms >= 0.0 && k.late_ms <= 1000.0) {
                    return bad("knuckle late_ms", k.late_ms, "0 ≤ value ≤ 1000 ms");
                }
                if let Some(r) = k.reach {
                    if !(r.toward_mm >= 0.0 && r.toward_mm < 100.0) {
                        return bad("reach toward_mm", r.toward_mm, "0 ≤ value < 100 mm");
                    }
                    if !(r.stroke_mm.is_finite() && r.stroke_mm > 0.0) {
                        return bad("reach stroke_mm", r.stroke_mm, "a finite value > 0 mm");
                    }
                    if !(r.back_mm >= 0.0 && r.back_mm.is_finite()) {
                        return bad("reach back_mm", r.back_mm, "a finite value ≥ 0 mm");
                    }
                }
            }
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
    /// Where the fingertip is in the rectified left image (full-image px; NaN when unknown).
    pub left_px: [f64; 2],
    /// What the height reference took off the measured height to give `height_mm` (mm; 0
    /// without one, see [`crate::adapt::HeightReference`]). A finger's rest level is where its
    /// measurement sits, so when the reference changes the detector moves the rest with it.
    pub reference_mm: f64,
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
    /// Where the fingertip is in the rectified left image (full-image px; NaN when unknown).
    pub left_px: [f64; 2],
}

/// The rectified views of the current frame, as far as the recogniser rectified them.
#[derive(Clone, Copy, Debug)]
pub struct VerifierView<'a> {
    /// Rectified left view (a region of the full image).
    pub left: ImageView<'a, Rgb8>,
    /// Rectified right view, the same region.
    pub right: ImageView<'a, Rgb8>,
    /// Position of the views' pixel (0, 0) in the full rectified image.
    pub origin: [usize; 2],
}

/// A second opinion on candidate presses (the learned CNN verifier plugs in here).
pub trait PressVerifier: Send {
    /// The probability in `[0, 1]` that `candidate` is a real press; `view` holds the frame's
    /// rectified images when the caller has them.
    fn probability(&mut self, candidate: &Candidate, view: Option<&VerifierView<'_>>) -> f64;
}

/// Samples kept per finger: 0.5 s at 64 fps, 1 s at 32.
const HISTORY: usize = 32;

#[derive(Clone, Copy, Debug, Default)]
struct Held {
    code_index: usize,
    pos_mm: [f64; 2],
    confidence: f64,
    /// Released when the height rises above this (mm: the dwell's highest reading +
    /// [`Landing::spread_mm`]) for a press by [`Landing`]; `None`: the keyboard's release
    /// level.
    release_above: Option<f64>,
    /// Whether `release_above` is compared with the median of the last three heights (a
    /// [`ThumbPress`]) rather than the newest.
    by_median: bool,
    /// For a press by [`Landing`]: where the finger was seen when it landed (it is let go
    /// when it slides [`Landing::release_slide_mm`] from there).
    landed_at: Option<[f64; 2]>,
}

#[derive(Clone, Debug, Default)]
struct FingerState {
    /// Recent (t_ms, height) samples, oldest first.
    history: [(f64, f64); HISTORY],
    /// Positions of those samples (mm).
    pos_hist: [[f64; 2]; HISTORY],
    /// Where the finger sat when its rest level was last taken (mm).
    rest_pos: Option<[f64; 2]>,
    /// Whether the finger has pressed a key since its rest level was last taken.
    pressed_since_rest: bool,
    len: usize,
    missing: usize,
    contact_pos: Option<[f64; 2]>,
    held: Option<Held>,
    /// Time covered by the consecutive samples that met the press condition (ms).
    below_ms: f64,
    /// The lowest height among those samples (mm) and its time (ms).
    below_low: f64,
    below_low_t: f64,
    /// The current run of consecutive samples within [`REST_SPREAD_MM`]: lowest, highest,
    /// and the time of its first sample (ms; NaN before any).
    calm: (f64, f64, f64),
    /// When the latest such run that lasted [`PressParams::settle_ms`] began (ms).
    settled_at: Option<f64>,
    /// Where the finger last sat still (mm; see [`FingerState::update_rest`]).
    rest_h: Option<f64>,
    /// Whether the finger's heights have spread by [`REST_SPREAD_MM`] since it was first seen
    /// (see [`OPENING_REST_SAMPLES`]).
    stirred: bool,
    /// The reference of the finger's last sample (see [`TipSample::reference_mm`]).
    reference_mm: Option<f64>,
    /// The current run of samples within [`Landing::spread_mm`]: lowest, highest, and the
    /// time it covers (ms).
    still: (f64, f64, f64),
    /// The key this finger last let up and when (ms).
    released: Option<(usize, f64)>,
    /// Where the finger was last seen (mm).
    last_pos: Option<[f64; 2]>,
    /// Set when a press was refused as a handover: no press until the finger rises past
    /// the release level (it is the other finger's press, held on).
    needs_lift: bool,
    /// Whether a landing may fire: cleared by any press, set again once the finger rises
    /// above [`Landing::max_height_mm`] + [`Landing::spread_mm`] (one stroke, one press).
    landing_armed: bool,
    /// Whether a [`ThumbPress`] may fire: cleared by any press, set again once the median
    /// rises above `level_mm + stroke_mm / 2`.
    thumb_armed: bool,
    /// Printed keyboards: whether the newest sample lies below the contact height, and the
    /// downward speed with which the run of such samples began (mm/s; see
    /// [`FingerState::entry_speed`]).
    touching: bool,
    tap_speed: f64,
}

/// The median of three values.
fn median3(a: f64, b: f64, c: f64) -> f64 {
    a.max(b).min(a.min(b).max(c))
}

/// Less than any frame interval (ms): a window that ends this far after a sample leaves it out.
const SAME_SAMPLE_MS: f64 = 1.0;

/// Most that one interval between a finger's samples counts as time it was seen (ms; see
/// [`FingerState::interval_ms`]).
const MAX_INTERVAL_MS: f64 = 50.0;

/// Lowest a landing's dwell may read as measured (before the finger's height reference, mm
/// above the key tops) to be a knuckle whatever the reference says (see
/// [`Landing::pad_offset_mm`]). A pad in view at the bottom of the travel reads about −3 mm
/// (the top of the tip 1 mm over the pad, 4 mm down), and about +1 mm on the key top on its
/// way down, where a landing whose [`Landing::still_ms`] is two samples can fire (at 15 ms,
/// dim-light-s92's `r`, far-camera-s98's `i` and quickstart-s100's `u` did, reading +0.6…+0.8,
/// and a threshold of 0 shifted all three onto the row below). A knuckle well above its pad
/// reads more (the numpad's `2`: +6.5); one just above it (+1.9 on the numpad's `.`) reads
/// above the key tops in pad heights too, and is shifted for that.
const KNUCKLE_MEASURED_MM: f64 = 3.0;

/// Highest a finger may settle for a press from there to count as pushed from a rest on the
/// keys (mm; see [`FingerState::slid_from_settle`]): resting fingers read −1…+1.
const PUSH_REST_MAX_MM: f64 = 3.0;
/// Highest above where it settled such a finger may have been (mm): less than a stroke's
/// lift (the simulated typists lift 8 mm or more).
const PUSH_LIFT_MM: f64 = 2.0;
/// Farthest from where it settled such a press may lie (mm): a third of a key.
const PUSH_SLIDE_MM: f64 = 6.0;

/// Longest a thumb may go unseen between its hover and its press (ms; see
/// [`FingerState::held_peak`]).
const MAX_UNSEEN_DESCENT_MS: f64 = 1000.0;

/// Longest gap before a printed keyboard's contact across which the tap speed is still
/// measured (ms; 12 frames at 60 fps): a finger lost between two views while it comes down.
const MAX_TAP_GAP_MS: f64 = 200.0;

/// Samples a finger must sit still for its rest level to be taken (0.33 s at 60 fps).
const REST_SAMPLES: usize = 20;
/// Largest spread of those samples (mm).
const REST_SPREAD_MM: f64 = 1.5;
/// Samples after which a finger that has sat still since it was first seen takes its rest
/// level ([`PressParams::opening_rest`]; 0.13 s at 60 fps). 8, 10 and 12 were measured on
/// 16 simulated clips: 4.95, 6.20 and 6.25 false presses per 100 keys.
pub const OPENING_REST_SAMPLES: usize = 8;
/// Highest such a rest may read above the key tops (mm): a finger still higher when it is
/// first seen hovers (a hand over a keypad), and what it does next is measured from no rest.
pub const OPENING_REST_MAX_MM: f64 = 6.0;

impl FingerState {
    /// The median height and the mean position of the last `n` samples, when there are `n`
    /// and their heights span less than [`REST_SPREAD_MM`].
    fn still_run(&self, n: usize) -> Option<(f64, [f64; 2])> {
        if n == 0 || self.len < n {
            return None;
        }
        let recent = &self.history[self.len - n..self.len];
        let (lo, hi) = recent
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
                (a.min(s.1), b.max(s.1))
            });
        if hi - lo >= REST_SPREAD_MM {
            return None;
        }
        // Sorted only for a still run: most calls (a moving finger) stop above.
        let mut hs = [0.0; HISTORY];
        let hs = &mut hs[..n];
        for (d, s) in hs.iter_mut().zip(recent) {
            *d = s.1;
        }
        hs.sort_by(f64::total_cmp);
        let sum = self.pos_hist[self.len - n..self.len]
            .iter()
            .fold([0.0, 0.0], |a, q| [a[0] + q[0], a[1] + q[1]]);
        Some((hs[n / 2], [sum[0] / n as f64, sum[1] / n as f64]))
    }
    /// Takes the median of the last [`REST_SAMPLES`] heights as the finger's rest level when
    /// they span less than [`REST_SPREAD_MM`]: a finger that sits still is resting, and
    /// where it rests is what its measurement reads at the key tops. With `opening`
    /// ([`PressParams::opening_rest`]), a finger that has sat still low since it was first seen
    /// takes it after [`OPENING_REST_SAMPLES`].
    fn update_rest(&mut self, opening: bool) {
        if opening && self.rest_h.is_none() && !self.stirred && self.len < REST_SAMPLES {
            match self.still_run(self.len) {
                None => self.stirred = true,
                Some((h, pos)) if self.len >= OPENING_REST_SAMPLES => {
                    if h <= OPENING_REST_MAX_MM {
                        self.rest_h = Some(h);
                        self.rest_pos = Some(pos);
                    } else {
                        self.stirred = true;
                    }
                }
                Some(_) => {}
            }
        }
        if let Some((h, pos)) = self.still_run(REST_SAMPLES) {
            self.rest_h = Some(h);
            self.rest_pos = Some(pos);
            self.pressed_since_rest = false;
        }
    }
    /// Whether a press seen at `pos`, with a stroke that counts from where the finger settled
    /// (the first sample within `window_ms`), is a slide: the finger settled on the keys (no
    /// higher than [`PUSH_REST_MAX_MM`]), came down from no higher than [`PUSH_LIFT_MM`] above
    /// where it settled, and lies more than [`PUSH_SLIDE_MM`] from there.
    ///
    /// A finger resting on a key that presses it without lifting first pushes down in place.
    /// One hidden under the hand whose seen point slides along the key tops toward a
    /// neighbour reads lower as it goes (resting-hands-s113's left middle finger, on `d`,
    /// read 0 → −3.5 mm over 9 mm while its index finger reached for `t`).
    fn slid_from_settle(&self, window_ms: f64, pos: [f64; 2]) -> bool {
        let hist = &self.history[..self.len];
        let Some(&(t1, _)) = hist.last() else {
            return false;
        };
        let Some(k) = hist
            .iter()
            .position(|(t, _)| t1 - t <= window_ms + SAME_SAMPLE_MS)
        else {
            return false;
        };
        let (h0, q0) = (hist[k].1, self.pos_hist[k]);
        h0 <= PUSH_REST_MAX_MM
            && self.peak(window_ms) - h0 <= PUSH_LIFT_MM
            && (pos[0] - q0[0]).hypot(pos[1] - q0[1]) > PUSH_SLIDE_MM
    }
    /// Extends the calm run with `h` (the newest sample, at `t_ms`) or starts a new one; marks
    /// the finger settled once the run has lasted `settle_ms`.
    fn update_calm(&mut self, t_ms: f64, h: f64, settle_ms: Option<f64>) {
        let (lo, hi, t0) = self.calm;
        let (nlo, nhi) = (lo.min(h), hi.max(h));
        self.calm = if self.len > 1 && t0.is_finite() && nhi - nlo < REST_SPREAD_MM {
            (nlo, nhi, t0)
        } else {
            (h, h, t_ms)
        };
        if settle_ms.is_some_and(|ms| t_ms - self.calm.2 >= ms) {
            self.settled_at = Some(self.calm.2);
        }
    }
    /// Extends the run of still samples with `h` (the newest sample) or starts a new one.
    fn update_still(&mut self, h: f64, spread_mm: f64) {
        let (lo, hi, ms) = self.still;
        let (nlo, nhi) = (lo.min(h), hi.max(h));
        self.still = if self.len > 1 && ms >= 0.0 && nhi - nlo <= spread_mm {
            (nlo, nhi, ms + self.interval_ms())
        } else {
            (h, h, 0.0)
        };
    }
    fn push(&mut self, t: f64, h: f64, pos: [f64; 2]) {
        if self.len == HISTORY {
            self.history.rotate_left(1);
            self.pos_hist.rotate_left(1);
            self.len -= 1;
        }
        self.history[self.len] = (t, h);
        self.pos_hist[self.len] = pos;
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
    /// Mean downward speed into the newest sample (mm/s): over `window_ms`, or from the
    /// sample before the newest when that is older (the finger was not seen for a while)
    /// but at most [`MAX_TAP_GAP_MS`] old; 0 without such a sample.
    fn entry_speed(&self, window_ms: f64) -> f64 {
        match self.history[..self.len] {
            [.., (t0, h0), (t1, h1)] if t1 - t0 > window_ms => {
                if t1 - t0 <= MAX_TAP_GAP_MS {
                    (h0 - h1) / (t1 - t0) * 1000.0
                } else {
                    0.0
                }
            }
            _ => self.descent_speed(window_ms),
        }
    }
    /// Time from the sample before the newest to the newest (ms), at most 50 (a gap in the
    /// samples is not time the finger was seen down); 16.7 for a first sample.
    fn interval_ms(&self) -> f64 {
        match self.history[..self.len] {
            [.., (t0, _), (t1, _)] => (t1 - t0).clamp(0.0, MAX_INTERVAL_MS),
            _ => 1000.0 / 60.0,
        }
    }
    /// How far the newest sample lies below the highest 3-sample median within `window_ms`
    /// (the median, so a one-frame spike of a misread tip is no peak to come down from).
    fn stroke(&self, window_ms: f64) -> f64 {
        match self.history[..self.len].last() {
            Some(&(_, h1)) => self.peak(window_ms) - h1,
            None => 0.0,
        }
    }
    /// The median of the last three heights (of fewer when there are fewer; NaN without any).
    fn median3(&self) -> f64 {
        match self.history[..self.len] {
            [.., (_, a), (_, b), (_, c)] => median3(a, b, c),
            [(_, a), (_, b)] => 0.5 * (a + b),
            [(_, a)] => a,
            [] => f64::NAN,
        }
    }
    /// Whether the dwell that just lasted long enough is a [`KnuckleLanding`]: `below_rest`
    /// is whether the dwell lies below the rest level (see [`PressDetector`]'s landing), `pos`
    /// the newest position.
    fn knuckle_landed(
        &self,
        k: &KnuckleLanding,
        l: &Landing,
        below_rest: bool,
        pos: [f64; 2],
        window_ms: f64,
        home: Option<[f64; 2]>,
    ) -> bool {
        let Some(&(_, h1)) = self.history[..self.len].last() else {
            return false;
        };
        let hovered = self.rest_h.is_some_and(|r| r > l.max_height_mm);
        let stroke = self
            .peak_where(window_ms, |d| d[0].hypot(d[1]) <= k.travel_mm)
            .map_or(f64::NEG_INFINITY, |(peak, _)| peak - h1);
        // Curled toward the typist from where the finger last sat still (or, before it has
        // sat anywhere, from its home key): a reach to a lower row, which may come down less
        // and whose seen point may move back more.
        let (min_stroke, back_mm) = k
            .reach
            .filter(|r| {
                self.rest_pos
                    .or(home)
                    .is_some_and(|q| pos[1] - q[1] >= r.toward_mm)
            })
            .map_or((k.stroke_mm, k.back_mm), |r| {
                (k.stroke_mm.min(r.stroke_mm), k.back_mm.max(r.back_mm))
            });
        stroke >= min_stroke
            && self.still.2 <= l.still_ms + k.late_ms
            && stroke <= k.max_stroke_mm
            && self.still.1 <= k.max_height_mm
            && (below_rest || hovered)
            && ((self.pressed_since_rest && below_rest)
                || self
                    .rest_pos
                    .is_none_or(|q| (q[0] - pos[0]).hypot(q[1] - pos[1]) >= k.away_mm))
            && (self.still.0 <= l.max_height_mm
                || self
                    .peak_where(window_ms, |_| true)
                    .is_some_and(|(_, d)| d[1] >= -back_mm))
    }
    /// The highest 3-sample median whose middle sample lies within `window_ms` of the newest
    /// and whose position passes `keep`, with the finger's move in the plane from that middle
    /// sample to the newest (`None` without such a median).
    fn peak_where(
        &self,
        window_ms: f64,
        keep: impl Fn([f64; 2]) -> bool,
    ) -> Option<(f64, [f64; 2])> {
        let hist = &self.history[..self.len];
        let &(t1, _) = hist.last()?;
        let q1 = self.pos_hist[self.len - 1];
        hist.windows(3)
            .enumerate()
            .filter(|(_, w)| t1 - w[1].0 <= window_ms)
            .map(|(k, w)| {
                let q = self.pos_hist[k + 1];
                (
                    median3(w[0].1, w[1].1, w[2].1),
                    [q1[0] - q[0], q1[1] - q[1]],
                )
            })
            .filter(|&(_, d)| keep(d))
            .max_by(|a, b| a.0.total_cmp(&b.0))
    }
    /// [`FingerState::peak`] over the samples up to time `t_max` (ms) only (the window still
    /// counts back from the newest sample).
    fn peak_until(&self, window_ms: f64, t_max: f64) -> f64 {
        let hist = &self.history[..self.len];
        let Some(&(t1, _)) = hist.last() else {
            return f64::NEG_INFINITY;
        };
        let upto = hist.partition_point(|&(t, _)| t <= t_max);
        let hist = &hist[..upto];
        let medians = hist
            .windows(3)
            .filter(|w| t1 - w[1].0 <= window_ms)
            .map(|w| median3(w[0].1, w[1].1, w[2].1))
            .fold(f64::NEG_INFINITY, f64::max);
        if medians > f64::NEG_INFINITY {
            return medians;
        }
        hist.iter()
            .filter(|(t, _)| t1 - t <= window_ms)
            .map(|s| s.1)
            .fold(f64::NEG_INFINITY, f64::max)
    }
    /// The highest 3-sample median within `window_ms` of the newest sample (see
    /// [`FingerState::stroke`]); with fewer than three samples, the highest one.
    fn peak(&self, window_ms: f64) -> f64 {
        self.peak_until(window_ms, f64::INFINITY)
    }
    /// The highest 5-sample median whose middle sample lies within `window_ms` of seen time
    /// before the newest (−∞ with fewer than five samples): a level the finger held for three
    /// samples in five, which a tip jumping between silhouette points for a frame or two does
    /// not reach.
    ///
    /// Seen time counts each interval between samples as [`FingerState::interval_ms`] does
    /// (at most [`MAX_INTERVAL_MS`]): a thumb goes out of sight under the palm as it comes
    /// down from its hover and is seen again only on the space bar, and the time it was
    /// hidden is no time it spent down there. Samples before a gap longer than
    /// [`MAX_UNSEEN_DESCENT_MS`] are out: that hover is too long ago to say where the thumb
    /// came from.
    fn held_peak(&self, window_ms: f64) -> f64 {
        let hist = &self.history[..self.len];
        if hist.len() < 5 {
            return f64::NEG_INFINITY;
        }
        // Seen time from each sample to the newest, walking back until a gap too long.
        let mut age = [f64::INFINITY; HISTORY];
        age[hist.len() - 1] = 0.0;
        for k in (0..hist.len() - 1).rev() {
            let dt = hist[k + 1].0 - hist[k].0;
            if dt > MAX_UNSEEN_DESCENT_MS {
                break;
            }
            age[k] = age[k + 1] + dt.clamp(0.0, MAX_INTERVAL_MS);
        }
        hist.windows(5)
            .enumerate()
            .filter(|&(k, _)| age[k + 2] <= window_ms)
            .map(|(_, w)| {
                let mut v = [w[0].1, w[1].1, w[2].1, w[3].1, w[4].1];
                v.sort_by(f64::total_cmp);
                v[2]
            })
            .fold(f64::NEG_INFINITY, f64::max)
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

    /// Forgets every finger's history (heights, rest levels, dwells), letting up the keys
    /// that are down (their releases are pushed onto `out`): for heights measured against a
    /// new keyboard pose, which the old ones cannot be compared with.
    pub fn reset(&mut self, frame: usize, t_ms: f64, layout: &Layout, out: &mut Vec<KeyEvent>) {
        for (st, finger) in self.fingers.iter_mut().zip(stereotype_layout::Finger::ALL) {
            if let Some(held) = st.held.take() {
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
            *st = FingerState::default();
        }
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
        self.update_with_view(frame, t_ms, samples, layout, None, out);
    }

    /// As [`PressDetector::update`], with the frame's rectified views for the verifier.
    pub fn update_with_view(
        &mut self,
        frame: usize,
        t_ms: f64,
        samples: &[TipSample],
        layout: &Layout,
        view: Option<&VerifierView<'_>>,
        out: &mut Vec<KeyEvent>,
    ) {
        let mut seen = [false; 10];
        let first = out.len();
        for s in samples
            .iter()
            .filter(|s| s.valid && s.height_mm.is_finite())
        {
            let i = finger_index(s.finger);
            seen[i] = true;
            self.step(i, s, frame, t_ms, layout, view, out);
        }
        for (i, &was_seen) in seen.iter().enumerate() {
            if was_seen {
                continue;
            }
            let st = &mut self.fingers[i];
            st.missing += 1;
            // The history stays: its samples are time-stamped, and a finger lost for a frame
            // in the middle of a stroke (motion blur) still came down from where it was.
            st.contact_pos = None;
            if st.missing > self.params.max_missing_frames
                && let Some(held) = st.held.take()
            {
                st.released = Some((held.code_index, t_ms));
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
        // Within one frame, releases go first. A release is seen later after the fact than a
        // press (the pad must rise past `release_depth_mm`, or a lost finger stay lost for
        // `max_missing_frames`; measured on fast-typist: 0–3 frames against 0–1), so a key
        // seen up in the frame another is seen down most likely came up first: "Sp" lets
        // Shift go before `p` goes down.
        out[first..].sort_by_key(|e| e.kind != EventKind::Release);
    }

    fn step(
        &mut self,
        i: usize,
        s: &TipSample,
        frame: usize,
        t_ms: f64,
        layout: &Layout,
        view: Option<&VerifierView<'_>>,
        out: &mut Vec<KeyEvent>,
    ) {
        let p = self.params;
        let st = &mut self.fingers[i];
        // Frames since the finger's last sample (1 without a gap).
        let frames_since = st.missing + 1;
        if st.missing > 0 {
            // A gap breaks a dwell: the finger was not seen holding still.
            st.still = (f64::NAN, f64::NAN, -1.0);
            st.calm = (f64::NAN, f64::NAN, f64::NAN);
        }
        st.missing = 0;
        if let (Some(vmax), Some(q), Some(&(t0, _))) =
            (p.max_speed_mm_s, st.last_pos, st.history[..st.len].last())
            && (s.pos_mm[0] - q[0]).hypot(s.pos_mm[1] - q[1]) > vmax * (t_ms - t0) / 1000.0
        {
            st.len = 0;
            st.still = (f64::NAN, f64::NAN, -1.0);
            st.calm = (f64::NAN, f64::NAN, f64::NAN);
            st.settled_at = None;
            st.below_ms = 0.0;
            st.landing_armed = false;
            st.thumb_armed = false;
            st.touching = false;
        }
        // The rest is where the measurement sits: a changed reference moves it in pad heights.
        if let (Some(r), Some(prev)) = (st.rest_h.as_mut(), st.reference_mm) {
            *r -= s.reference_mm - prev;
        }
        st.reference_mm = Some(s.reference_mm);
        st.last_pos = Some(s.pos_mm);
        st.push(t_ms, s.height_mm, s.pos_mm);
        st.update_calm(t_ms, s.height_mm, p.settle_ms);
        if let Some(l) = p.landing {
            st.update_still(s.height_mm, l.spread_mm);
            if s.height_mm > l.max_height_mm + l.spread_mm {
                st.landing_armed = true;
            }
        }
        if let Some(t) = p.thumb
            && st.median3() > t.level_mm + 0.5 * t.stroke_mm
        {
            st.thumb_armed = true;
        }
        if st.held.is_none() {
            st.update_rest(p.opening_rest);
        }
        let h = s.height_mm;
        if let KeyboardKind::Printed {
            contact_mm,
            tap_window_ms,
            thumb_lift_mm,
            ..
        } = p.keyboard
        {
            let touching = h < paper_contact(s.finger, contact_mm, thumb_lift_mm);
            st.tap_speed = match (touching, st.touching) {
                (true, false) => st.entry_speed(tap_window_ms),
                (true, true) => st.tap_speed,
                (false, _) => 0.0,
            };
            st.touching = touching;
        }
        if h < p.contact_mm {
            st.contact_pos.get_or_insert(s.pos_mm);
        } else if st.held.is_none() {
            st.contact_pos = None;
        }
        if let Some(held) = st.held {
            let seen = if held.by_median { st.median3() } else { h };
            let slid = match (held.landed_at, p.landing) {
                (Some(q), Some(l)) => {
                    (q[0] - s.pos_mm[0]).hypot(q[1] - s.pos_mm[1]) > l.release_slide_mm
                }
                _ => false,
            };
            let released = slid
                || match held.release_above {
                    Some(above) => seen > above,
                    None => p.keyboard.is_up(h),
                };
            if released {
                st.held = None;
                st.released = Some((held.code_index, t_ms));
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
        if st.needs_lift {
            if !p.keyboard.is_up(h) {
                return;
            }
            st.needs_lift = false;
        }
        // How far below its rest a press must go (mechanical keys, a finger resting low).
        let press_depth = match p.keyboard {
            KeyboardKind::Mechanical { press_depth_mm, .. } => press_depth_mm,
            KeyboardKind::Printed { .. } => 0.0,
        };
        let rest_level = st
            .rest_h
            .filter(|_| p.rest_relative)
            .map(|r| r - press_depth);
        // The finger's rest when it rests below the key tops (else 0): presses are measured
        // from there.
        let rest_low = st
            .rest_h
            .filter(|_| p.rest_relative)
            .map_or(0.0, |r| r.min(0.0));
        let landed = p.landing.filter(|l| {
            let (_, hi, ms) = st.still;
            s.finger.digit != 1 && st.landing_armed && ms >= l.still_ms && {
                let stroke = st.stroke(p.stroke_window_ms);
                let below_rest = rest_level.is_none_or(|r| hi < r);
                (below_rest && stroke >= l.stroke_mm && hi <= l.max_height_mm)
                    || l.knuckle.is_some_and(|k| {
                        // Where a curl toward the typist is measured from before the finger
                        // has sat still anywhere: its touch-typing home key (main keyboards;
                        // a hand over a keypad hovers rather than rests on its home).
                        let home = (!layout.is_numpad())
                            .then(|| layout.key(home_code(s.finger, false)))
                            .flatten()
                            .map(|k| {
                                let (u, v) = k.center();
                                [u, v]
                            });
                        // One stroke, one press, as below the keys: the descent counts only
                        // from the finger's last release.
                        let window = st.released.map_or(p.stroke_window_ms, |(_, t)| {
                            p.stroke_window_ms.min(t_ms - t - SAME_SAMPLE_MS)
                        });
                        st.knuckle_landed(&k, l, below_rest, s.pos_mm, window, home)
                    })
            }
        });
        let (fires, confidence, speed) = match p.keyboard {
            KeyboardKind::Mechanical { press_depth_mm, .. } => {
                // Below the key tops, and below where this finger rests when it rests low.
                let level = -press_depth_mm + rest_low;
                let conf = ((level - h) / press_depth_mm * 0.5 + 0.5).clamp(0.0, 1.0);
                (h < level, conf, st.descent_speed(60.0))
            }
            KeyboardKind::Printed {
                contact_mm,
                min_tap_speed_mm_s,
                tap_window_ms,
                thumb_lift_mm,
                ..
            } => {
                let contact_mm = paper_contact(s.finger, contact_mm, thumb_lift_mm);
                // A tap is judged where the pad reaches the paper: it stops dead there, so
                // the speed a few samples on is the rest's, not the tap's.
                let v = st.descent_speed(tap_window_ms).max(st.tap_speed);
                let conf = if min_tap_speed_mm_s > 0.0 {
                    (v / (2.0 * min_tap_speed_mm_s)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                (h < contact_mm && v >= min_tap_speed_mm_s, conf, v)
            }
        };
        if fires {
            if st.below_ms <= 0.0 || h < st.below_low {
                st.below_low = h;
                st.below_low_t = t_ms;
            }
            // A run's first sample counts one frame, not the gap before it: a tip seen once
            // after being lost for frames is no press held for all of them.
            st.below_ms += if st.below_ms > 0.0 {
                st.interval_ms()
            } else {
                st.interval_ms() / frames_since as f64
            };
        } else {
            st.below_ms = 0.0;
        }
        // One stroke, one press: once this finger has let a key up, its stroke counts only
        // what it did since (the middle samples of the 3-sample medians after the release), so
        // a one-frame spike above the release level between two low readings is no new stroke.
        let stroke_window = st.released.map_or(p.stroke_window_ms, |(_, t)| {
            p.stroke_window_ms.min(t_ms - t - SAME_SAMPLE_MS)
        });
        // Nor does a stroke count from before the finger last settled.
        let stroke_window = st
            .settled_at
            .map_or(stroke_window, |t0| stroke_window.min(t_ms - t0));
        // The stroke reaches the run's lowest sample: a press seen below the keys for a frame
        // and then read back up toward them (a tip whose silhouette point jumps) came down
        // that far — from a peak before that sample, since a rise out of it is no descent.
        let confirmed = fires
            && st.below_ms >= p.confirm_ms
            && st
                .stroke(stroke_window)
                .max(st.peak_until(stroke_window, st.below_low_t) - st.below_low)
                >= p.min_stroke_mm
            // A finger that settled on the keys and never lifted pushes down where it sat: one
            // that read lower as it slid away is no press.
            && !(st
                .settled_at
                .is_some_and(|t0| t_ms - t0 <= stroke_window + SAME_SAMPLE_MS)
                && st.slid_from_settle(stroke_window, s.pos_mm));
        // A thumb on keys with travel: the median of three below its level (and a press
        // depth below its rest when that is lower), after coming down from a held hover.
        let thumb_level = |t: &ThumbPress| rest_level.map_or(t.level_mm, |r| r.min(t.level_mm));
        let thumb = p.thumb.filter(|t| {
            s.finger.digit == 1
                && matches!(p.keyboard, KeyboardKind::Mechanical { .. })
                && st.thumb_armed
                && st.median3() < thumb_level(t)
                && st.held_peak(p.stroke_window_ms) >= thumb_level(t) + t.stroke_mm
        });
        // A landing is confirmed by its dwell, a thumb's press by its median, a press below
        // the keys by `confirm_ms`.
        let thumb_release = p.thumb.filter(|_| {
            s.finger.digit == 1 && matches!(p.keyboard, KeyboardKind::Mechanical { .. })
        });
        let (release_above, by_median, confidence) = match (landed, thumb) {
            // A thumb lets its key up as its median says, however the press was seen: its
            // single readings jump by 2–4 mm while it holds the key down.
            _ if confirmed && let Some(t) = thumb_release => (
                Some(thumb_level(&t) + t.release_mm - t.level_mm),
                true,
                confidence,
            ),
            _ if confirmed => (None, false, confidence),
            (Some(l), _) => (Some(st.still.1 + l.spread_mm), false, 0.5),
            (None, Some(t)) => (Some(thumb_level(&t) + t.release_mm - t.level_mm), true, 0.5),
            (None, None) => return,
        };
        // A landing that dwells above the key tops is seen at a knuckle: its pad lies toward
        // the typist. Well above them as measured, too: a finger's height reference is learned
        // from its own presses, and one learned at a knuckle makes the next knuckle read at the
        // key bottom (numpad: the middle finger's `8`, seen 1.5 mm over the key tops at the bottom
        // of its travel, set its floor, and its `2`, seen 6.5 mm over them, then read 0 and was
        // typed `5`).
        let mut pos = st.contact_pos.unwrap_or(s.pos_mm);
        let seen_at = pos;
        if let Some(l) = landed
            && !confirmed
            && (st.still.0 > 0.0 || st.still.0 + s.reference_mm > KNUCKLE_MEASURED_MM)
        {
            // How far toward the typist depends on how steep the finger is, which the dwell
            // does not tell: where the shifted point falls on another finger's key and the
            // point seen on this finger's own, the finger was flatter than assumed (a home-row
            // key pressed with a fairly straight finger, its knuckle barely above the pad).
            let shifted = [pos[0], pos[1] + l.pad_offset_mm];
            let own = |q: [f64; 2]| {
                p.lookup
                    .key(layout, s.finger, q)
                    .is_some_and(|k| k.finger == Some(s.finger))
            };
            if own(shifted) || !own(pos) {
                pos = shifted;
            }
        }
        let Some(key) = p.lookup.key(layout, s.finger, pos) else {
            return;
        };
        let Some(code_index) = layout.keys().iter().position(|k| std::ptr::eq(k, key)) else {
            return;
        };
        // A key that is down cannot go down again: another finger holding it means this one
        // is that finger's tip under another name (the tracker swapped them for a frame).
        if self
            .fingers
            .iter()
            .any(|f| f.held.is_some_and(|h| h.code_index == code_index))
        {
            return;
        }
        // Nor go down again at once under another finger: that is the same tip handed over,
        // and this finger holds that press on until it rises.
        if self.fingers.iter().enumerate().any(|(j, f)| {
            j != i
                && f.released
                    .is_some_and(|(k, t)| k == code_index && t_ms - t <= p.handover_ms)
        }) {
            let st = &mut self.fingers[i];
            st.needs_lift = true;
            st.below_ms = 0.0;
            st.landing_armed = false;
            st.thumb_armed = false;
            return;
        }
        let cand = Candidate {
            finger: s.finger,
            frame,
            pos_mm: pos,
            height_mm: h,
            descent_speed_mm_s: speed,
            confidence,
            left_px: s.left_px,
        };
        if let Some(v) = self.verifier.as_mut()
            && v.probability(&cand, view) < self.verifier_threshold
        {
            return;
        }
        let held = Held {
            code_index,
            pos_mm: pos,
            confidence,
            release_above,
            by_median,
            landed_at: (landed.is_some() && !confirmed && !by_median).then_some(seen_at),
        };
        let st = &mut self.fingers[i];
        st.held = Some(held);
        st.pressed_since_rest = true;
        st.below_ms = 0.0;
        st.landing_armed = false;
        st.thumb_armed = false;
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
        run_at(params, heights, [u, v])
    }

    /// The left index finger at `pos_mm` (built-in ANSI layout) through `heights` at 60 fps.
    /// The centre of `code` on `layout`.
    fn centre(layout: &Layout, code: &str) -> [f64; 2] {
        let (u, v) = layout.key(code).unwrap().center();
        [u, v]
    }

    /// A valid sample of `finger` at `pos_mm`, `h` above the key tops.
    fn sample(finger: Finger, pos_mm: [f64; 2], h: f64) -> TipSample {
        TipSample {
            finger,
            pos_mm,
            height_mm: h,
            left_px: [f64::NAN; 2],
            reference_mm: 0.0,
            valid: true,
        }
    }

    fn run_at(params: PressParams, heights: &[f64], pos_mm: [f64; 2]) -> Vec<KeyEvent> {
        run_finger(params, Finger::new(Hand::Left, 2), heights, pos_mm)
    }

    /// `finger` at `pos_mm` (built-in ANSI layout) through `heights` at 60 fps.
    fn run_finger(
        params: PressParams,
        finger: Finger,
        heights: &[f64],
        pos_mm: [f64; 2],
    ) -> Vec<KeyEvent> {
        let layout = Layout::builtin("ansi-104").unwrap();
        let mut det = PressDetector::new(params).unwrap();
        let mut out = Vec::new();
        for (i, &h) in heights.iter().enumerate() {
            let s = sample(finger, pos_mm, h);
            det.update(i, i as f64 * 1000.0 / 60.0, &[s], &layout, &mut out);
        }
        out
    }

    /// A name that jumps onto another tip starts afresh (`max_speed_mm_s`), and the first
    /// readings under it rise out of a low: resting-hands (2 s, true rig) put the left ring
    /// finger's name on the middle finger's tip on `e`, 16 mm away, at −7.6 mm, then −4.0, and
    /// the rise of 3.6 mm was taken for the stroke (the run's lowest sample less the highest
    /// median, which came after it). Only a peak before the low is a descent: no press. The
    /// same readings after a hover over the key (+8 mm) are one.
    #[test]
    fn a_rise_out_of_a_low_is_no_stroke() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let finger = Finger::new(Hand::Left, 4);
        let (w, e) = (centre(&layout, "KeyW"), centre(&layout, "KeyE"));
        let presses = |before: &[([f64; 2], f64)]| {
            let mut det = PressDetector::new(PressParams::default()).unwrap();
            let mut out = Vec::new();
            let after = [-7.6, -4.0, -4.0, -4.0, -4.0, -4.0].map(|h| (e, h));
            for (i, &(pos, h)) in before.iter().chain(after.iter()).enumerate() {
                let s = sample(finger, pos, h);
                det.update(i, i as f64 * 1000.0 / 60.0, &[s], &layout, &mut out);
            }
            presses_at(&out)
        };
        assert_eq!(presses(&[(w, 2.5); 8]), vec![]);
        assert_eq!(presses(&[(e, 8.0); 8]).len(), 1);
    }

    /// The right thumb on the space bar (built-in ANSI layout) through `heights` at 60 fps.
    fn thumb_on_space(params: PressParams, heights: &[f64]) -> Vec<KeyEvent> {
        let layout = Layout::builtin("ansi-104").unwrap();
        let pos = centre(&layout, "Space");
        run_finger(params, Finger::new(Hand::Right, 1), heights, pos)
    }

    /// A Space press as a simulated dim-light clip read it (its right thumb, true height
    /// −4 mm from the fifth sample of the stroke to the release): the tip jumps between the
    /// pad and the thumb's flank, so no two samples in a row are below −1 mm.
    const JITTERY_SPACE: [f64; 17] = [
        12.0, 12.0, 11.5, 12.0, 10.7, 14.0, 8.6, 12.4, 6.3, 1.0, -0.6, -1.55, 0.87, 6.67, 0.2,
        -4.05, -0.1,
    ];

    #[test]
    fn a_thumb_press_is_seen_through_its_jumps() {
        let mut heights = JITTERY_SPACE.to_vec();
        heights.extend([-4.0, -0.51, 1.15, 9.2, 9.1, 12.0, 12.0]);
        let ev = thumb_on_space(PressParams::default(), &heights);
        // The median of three is below +1.5 mm first at sample 10 (median of 6.3, 1.0, −0.6
        // is 1.0) and above 3.0 mm again at sample 21 (of 1.15, 9.2, 9.1).
        let got: Vec<_> = ev
            .iter()
            .map(|e| (e.kind, e.frame, e.code.as_str()))
            .collect();
        assert_eq!(
            got,
            [
                (EventKind::Press, 10, "Space"),
                (EventKind::Release, 21, "Space")
            ]
        );
        // The rule of the other fingers misses it.
        let off = thumb_on_space(
            PressParams {
                thumb: None,
                ..PressParams::default()
            },
            &heights,
        );
        assert!(off.is_empty(), "{off:?}");
    }

    /// The simulated fast-typist pangram's right thumb (frames 476–524): it hovers at +12 mm,
    /// goes out of sight under the palm for 26 frames (433 ms) as it comes down, and is seen
    /// again only on the space bar, at −1.5…−2.1 mm for three frames, before it rises.
    fn thumb_hidden_on_its_way_down(hidden: usize) -> Vec<Option<(f64, [f64; 2])>> {
        let mut track = vec![None; 5];
        track.extend([
            Some((1.17, [131.86, 110.77])),
            Some((7.05, [131.77, 108.35])),
            None,
            None,
            None,
            Some((12.62, [132.47, 107.48])),
            Some((12.16, [132.49, 106.20])),
            Some((12.44, [132.56, 105.27])),
        ]);
        track.extend(std::iter::repeat_n(None, hidden));
        track.extend([
            Some((-1.52, [131.28, 112.33])),
            Some((-2.08, [132.17, 112.30])),
            Some((-1.22, [132.20, 112.70])),
            Some((1.01, [132.63, 112.78])),
            Some((7.75, [132.71, 112.69])),
            Some((16.09, [133.16, 110.24])),
            Some((11.70, [133.23, 113.92])),
        ]);
        track
    }

    #[test]
    fn a_thumb_hidden_on_its_way_down_presses_when_seen_on_the_space_bar() {
        let thumb = Finger::new(Hand::Right, 1);
        let at = |ev: &[KeyEvent]| -> Vec<_> {
            ev.iter()
                .map(|e| (e.kind, e.frame, e.code.clone()))
                .collect()
        };
        // Its hover, 450 ms of clock time before the median comes down, is 67 ms of seen
        // time before it: pressed at the second sample on the bar (the median of 12.44,
        // −1.52, −2.08), let up when the median passes +3 mm (of 1.01, 7.75, 16.09).
        let ev = run_track(
            PressParams::default(),
            thumb,
            &thumb_hidden_on_its_way_down(26),
        );
        assert_eq!(
            at(&ev),
            [
                (EventKind::Press, 40, "Space".to_string()),
                (EventKind::Release, 44, "Space".to_string())
            ]
        );
        // Hidden longer than MAX_UNSEEN_DESCENT_MS (70 frames, 1.17 s): where it came from is
        // not known, and nothing is typed.
        let long = run_track(
            PressParams::default(),
            thumb,
            &thumb_hidden_on_its_way_down(70),
        );
        assert!(long.is_empty(), "{long:?}");
    }

    #[test]
    fn a_resting_thumb_that_jumps_between_silhouette_points_does_not_type() {
        // A resting thumb (true height 0) read by a simulated resting-hands clip: its tip
        // jumps between three points of the silhouette, at −0.5, +3.4 and +7.8 mm, never
        // holding +7.8 for three samples in five; its median of three reaches +7.8 once and
        // then −0.5. It never came down from a hover, and types nothing.
        let heights = [
            -0.69, 3.38, 7.83, 3.33, 7.86, -0.6, 3.47, 3.74, 3.44, 3.57, 3.34, -0.47, 7.75, -0.55,
            -0.54, 8.0, 3.43, -0.39, -0.57, -0.48, 3.43, -0.61, 3.56, 3.51, -0.54, 3.63, -0.65,
            3.42, 3.59, 3.44,
        ];
        let ev = thumb_on_space(PressParams::default(), &heights);
        assert!(ev.is_empty(), "{ev:?}");
        // After a real hover the same readings do come down from it: the rule is live here.
        let mut hovered = vec![12.0; 8];
        hovered.extend(&heights[11..]);
        let ev = thumb_on_space(PressParams::default(), &hovered);
        assert_eq!(ev.first().map(|e| e.kind), Some(EventKind::Press), "{ev:?}");
    }

    /// A thumb's tip read at its flank for one frame in the middle of a Space press (the
    /// simulated `dim-light-s32`, the left thumb's name on the right thumb's tip, frames
    /// 63–80): the spike to +2.6 mm neither lets the key up nor starts a second press. A
    /// thumb lets its key up by its median of three however the press was seen (before, a
    /// press below the keys let up at the first raw reading above them: the spike released
    /// it, and the stroke counted only after a release kept the readings back at −4 mm from
    /// typing a second space; with the hand's motion followed, the same clip's other Space,
    /// its readings jumping between +0.5 and −3.4 mm, typed twice).
    #[test]
    fn a_one_frame_release_spike_is_not_a_second_press() {
        let h = [
            9.76, 9.19, 9.24, 8.44, 8.98, 9.09, 10.30, 10.10, 6.16, -1.22, -4.80, -5.77, 2.62,
            -4.00, -3.76, -3.79, -4.04, -1.52, 3.0, 8.0, 10.0,
        ];
        let ev = thumb_on_space(PressParams::default(), &h);
        let kinds: Vec<_> = ev.iter().map(|e| (e.kind, e.frame)).collect();
        // Two samples below −1 mm (frames 72, 73): pressed at index 10; released when the
        // median of three rises above the thumb's release level (+3 mm: 3.0, 8.0, 10.0 at
        // index 20), not at the spike; nothing else.
        assert_eq!(
            kinds,
            [(EventKind::Press, 10), (EventKind::Release, 20)],
            "{ev:?}"
        );
        // Released at the first raw reading above the keys, the spike let the key up.
        let raw = thumb_on_space(
            PressParams {
                thumb: None,
                ..PressParams::default()
            },
            &h,
        );
        let raw: Vec<_> = raw.iter().map(|e| (e.kind, e.frame)).collect();
        assert_eq!(
            raw,
            [(EventKind::Press, 10), (EventKind::Release, 12)],
            "{raw:?}"
        );
        // A real second press by the same finger comes after a stroke of its own.
        let mut twice = h[..13].to_vec();
        twice.extend([6.0, 9.0, 10.0, 6.0, -1.5, -4.0, -4.0, 3.0, 9.0]);
        let ev = thumb_on_space(PressParams::default(), &twice);
        assert_eq!(
            ev.iter().filter(|e| e.kind == EventKind::Press).count(),
            2,
            "{ev:?}"
        );
    }

    /// A thumb that rests on Space reads about as low as one that presses it from a hover
    /// (simulated pangrams: +0.6 mm above its pad at rest, +2.0 pressed, true −4): a thumb
    /// that lifts off its rest and comes back onto it must go a press depth below that rest,
    /// as every finger must, while one that has only hovered presses at the level (+1.5).
    #[test]
    fn a_thumb_that_comes_back_to_rest_on_space_does_not_type() {
        let rest = |n: usize| (0..n).map(|i| if i % 2 == 0 { 0.9 } else { 0.3 });
        let hover = [4.0, 8.0, 12.0, 12.0, 12.0, 12.0, 12.0, 12.0, 8.0, 4.0];
        let mut back: Vec<f64> = rest(30).collect();
        back.extend(hover);
        back.extend(rest(30));
        assert!(thumb_on_space(PressParams::default(), &back).is_empty());
        // Without the rest, the level alone would take it for a press.
        let fixed = PressParams {
            rest_relative: false,
            ..PressParams::default()
        };
        let ev = thumb_on_space(fixed, &back);
        assert_eq!(ev.first().map(|e| e.kind), Some(EventKind::Press), "{ev:?}");
        // From the same rest, a press read 1 mm below the key tops is typed.
        let mut press: Vec<f64> = rest(30).collect();
        press.extend(hover);
        press.extend([-1.0, -1.2, -0.8, -1.1, -0.9, -1.0, 4.0, 8.0, 12.0]);
        let ev = thumb_on_space(PressParams::default(), &press);
        assert_eq!(ev.first().map(|e| e.kind), Some(EventKind::Press), "{ev:?}");
        // A thumb that has only hovered, read at its flank +1 mm up all the way down: typed.
        let mut flank = vec![12.0; 30];
        flank.extend([8.0, 4.0, 1.2, 1.0, 0.8, 1.1, 0.9, 1.0, 4.0, 8.0, 12.0]);
        let ev = thumb_on_space(PressParams::default(), &flank);
        assert_eq!(ev.first().map(|e| e.kind), Some(EventKind::Press), "{ev:?}");
    }

    #[test]
    fn a_thumb_held_down_presses_once() {
        // Held for 30 samples with the same jumps after the stroke: one press, and no second
        // one until the median is back above −0.5 + 8 / 2 mm.
        let mut heights = JITTERY_SPACE.to_vec();
        for _ in 0..10 {
            heights.extend([-4.0, 0.6, -4.0]);
        }
        heights.extend([
            12.0, 12.0, 12.0, 12.0, 12.0, 12.0, 10.0, 4.0, 0.0, -0.7, -1.2,
        ]);
        let ev = thumb_on_space(PressParams::default(), &heights);
        let presses: Vec<usize> = ev
            .iter()
            .filter(|e| e.kind == EventKind::Press)
            .map(|e| e.frame)
            .collect();
        assert_eq!(presses.len(), 2, "{ev:?}");
        assert!(presses[1] > JITTERY_SPACE.len() + 30, "{ev:?}");
    }

    #[test]
    fn thumb_press_parameters_are_validated() {
        for t in [
            ThumbPress {
                level_mm: f64::NAN,
                ..ThumbPress::default()
            },
            ThumbPress {
                stroke_mm: 0.0,
                ..ThumbPress::default()
            },
            ThumbPress {
                release_mm: -1.0,
                ..ThumbPress::default()
            },
        ] {
            let p = PressParams {
                thumb: Some(t),
                ..PressParams::default()
            };
            assert!(p.validate().is_err(), "{t:?}");
        }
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
        // Frame 5 is the first below −1 mm, frame 6 confirms it (20 ms at 60 fps).
        assert_eq!(
            (ev[0].kind, ev[0].frame, ev[0].code.as_str()),
            (EventKind::Press, 6, "KeyG")
        );
        assert_eq!((ev[1].kind, ev[1].frame), (EventKind::Release, 9));
    }

    #[test]
    fn a_release_goes_before_a_press_of_the_same_frame() {
        // The right index finger lets `J` up in frame 9 (the stroke of the test above); the
        // left index finger's `G` is confirmed in that frame too. The release comes first,
        // although the left hand's finger is stepped first.
        let layout = Layout::builtin("ansi-104").unwrap();
        let up = [
            20.0, 10.0, 2.0, 0.0, -1.0, -3.0, -4.0, -3.9, -1.0, -0.2, 5.0,
        ];
        let down = [
            20.0, 20.0, 20.0, 20.0, 20.0, 20.0, 10.0, 2.0, -3.0, -4.0, -4.0,
        ];
        let mut det = PressDetector::new(PressParams::default()).unwrap();
        let mut out = Vec::new();
        for (i, (&hu, &hd)) in up.iter().zip(&down).enumerate() {
            let s = [
                sample(Finger::new(Hand::Left, 2), centre(&layout, "KeyG"), hd),
                sample(Finger::new(Hand::Right, 2), centre(&layout, "KeyJ"), hu),
            ];
            det.update(i, i as f64 * 1000.0 / 60.0, &s, &layout, &mut out);
        }
        let at9: Vec<_> = out
            .iter()
            .filter(|e| e.frame == 9)
            .map(|e| (e.kind, e.code.as_str()))
            .collect();
        assert_eq!(
            at9,
            [(EventKind::Release, "KeyJ"), (EventKind::Press, "KeyG")],
            "{out:?}"
        );
    }

    #[test]
    fn a_key_handed_over_to_a_neighbour_is_one_press() {
        // The right ring finger presses `P`; at frame 7 the tracker swaps it with the little
        // finger (which hovered over `;`): the ring finger's name goes to a tip that is up,
        // the little finger's to the tip still holding `P` down to frame 20. One press.
        let layout = Layout::builtin("ansi-104").unwrap();
        let at = |code| centre(&layout, code);
        let pressing = [
            20.0, 10.0, 2.0, 0.0, -1.0, -3.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -4.0,
            -4.0, -4.0, -4.0, -4.0, -4.0, -4.0, -1.0, 3.0, 10.0,
        ];
        let (ring, little) = (Finger::new(Hand::Right, 4), Finger::new(Hand::Right, 5));
        let (r4, r5) = (ring.to_string(), little.to_string());
        let run = |params: PressParams| {
            let mut det = PressDetector::new(params).unwrap();
            let mut out = Vec::new();
            for (i, &h) in pressing.iter().enumerate() {
                let s = if i < 7 {
                    [
                        sample(ring, at("KeyP"), h),
                        sample(little, at("Semicolon"), 12.0),
                    ]
                } else {
                    [
                        sample(ring, at("KeyO"), 12.0),
                        sample(little, at("KeyP"), h),
                    ]
                };
                det.update(i, i as f64 * 1000.0 / 60.0, &s, &layout, &mut out);
            }
            out.iter()
                .map(|e| (e.kind, e.code.clone(), e.finger.clone(), e.frame))
                .collect::<Vec<_>>()
        };
        let ev = run(PressParams::default());
        assert_eq!(
            ev,
            [
                (EventKind::Press, "KeyP".to_string(), r4.clone(), 6),
                (EventKind::Release, "KeyP".to_string(), r4, 7),
            ]
        );
        // Without the rule the little finger presses `P` again at once (its name jumps 19 mm
        // from `;` to `P`, which `max_speed_mm_s` alone also refuses as a stroke: off too).
        let without = run(PressParams {
            handover_ms: 0.0,
            max_speed_mm_s: None,
            ..PressParams::default()
        });
        assert!(
            without.iter().any(|e| e.0 == EventKind::Press && e.2 == r5),
            "{without:?}"
        );
    }

    #[test]
    fn a_resting_finger_never_types() {
        // Resting on the key top with ±0.8 mm of depth noise: never below −1.0 mm.
        let hs: Vec<f64> = (0..200).map(|i| 0.8 * ((i as f64) * 1.7).sin()).collect();
        assert!(run(PressParams::default(), &hs, "KeyF").is_empty());
    }

    /// The left index finger of resting-hands-s93 (frames 0–48, measured heights as the pair
    /// read them): it rests on `f` at −0.8…−1.1 mm, reaches up to press `r` (−2.6…−3.2) and
    /// comes back down onto `f` at −0.9…−1.2 (its positions here are straight moves between
    /// the key centres). Through the recogniser's height reference the rest reads −4.9 (the
    /// default 4-mm offset) until the `r` teaches the reference the key bottom, and then
    /// −2.0: below the 1-mm press depth.
    fn reach_and_back() -> (Vec<TipSample>, Layout) {
        const MEASURED: [f64; 49] = [
            -0.77, -0.84, -0.79, -0.92, -0.96, -1.07, -0.93, -0.87, -0.91, -1.10, -0.84, -1.06,
            -0.94, -1.08, -1.05, -0.89, 1.03, 2.00, 4.28, 6.07, 7.62, 7.61, 4.21, 1.37, 0.42,
            -2.62, -3.19, -3.13, -3.01, -0.54, 0.37, 4.02, 7.49, 7.47, 8.31, 5.05, 4.08, 1.70,
            0.65, -1.13, -1.14, -0.94, -0.99, -1.11, -1.05, -1.18, -1.15, -1.07, -1.16,
        ];
        let layout = Layout::builtin("ansi-104").unwrap();
        let (f, r) = (centre(&layout, "KeyF"), centre(&layout, "KeyR"));
        let mut reference = crate::adapt::HeightReference::new(Default::default(), 4.0).unwrap();
        let finger = Finger::new(Hand::Left, 2);
        let i = Finger::ALL.iter().position(|&g| g == finger).unwrap();
        let samples = MEASURED
            .iter()
            .enumerate()
            .map(|(k, &m)| {
                let h = reference.update(i, k as f64 * 1000.0 / 60.0, m);
                // Over `r` from frame 20 to 34, moving there and back over five frames.
                let w = ((k as f64 - 15.0) / 5.0).min((39.0 - k as f64) / 5.0);
                let w = w.clamp(0.0, 1.0);
                let pos = [f[0] + w * (r[0] - f[0]), f[1] + w * (r[1] - f[1])];
                TipSample {
                    reference_mm: m - h,
                    ..sample(finger, pos, h)
                }
            })
            .collect();
        (samples, layout)
    }

    /// The codes of the presses a fresh detector types from one finger's `samples` (60 fps).
    fn press_codes_of(params: PressParams, samples: &[TipSample], layout: &Layout) -> Vec<String> {
        let mut det = PressDetector::new(params).unwrap();
        let mut out = Vec::new();
        for (k, s) in samples.iter().enumerate() {
            det.update(k, k as f64 * 1000.0 / 60.0, &[*s], layout, &mut out);
        }
        press_codes(&out)
    }

    /// A finger that rests from the first frame takes its rest after eight samples, and that
    /// rest follows the height reference: the `r` is typed and the coming back onto `f` is
    /// not. Without the early rest there is none when the finger lands back on `f`, which
    /// reads 1 mm below the key tops and types; with the rest left where it was taken (the
    /// reference's change not told), the `r` reads only 2 mm below that stale rest for one
    /// frame and is lost.
    #[test]
    fn a_rest_taken_early_follows_the_height_reference() {
        let (samples, layout) = reach_and_back();
        assert_eq!(
            press_codes_of(PressParams::default(), &samples, &layout),
            ["KeyR"]
        );
        let late = PressParams {
            opening_rest: false,
            ..PressParams::default()
        };
        assert_eq!(press_codes_of(late, &samples, &layout), ["KeyR", "KeyF"]);
        let untold: Vec<TipSample> = samples
            .iter()
            .map(|s| TipSample {
                reference_mm: 0.0,
                ..*s
            })
            .collect();
        assert_eq!(
            press_codes_of(PressParams::default(), &untold, &layout),
            Vec::<String>::new()
        );
    }

    /// The early rest: after [`OPENING_REST_SAMPLES`] still samples, from the first one on,
    /// and only near the key tops. A finger first seen hovering (numpad-s95's ring finger, at
    /// +17.7 mm over `5`) or one that has moved by [`REST_SPREAD_MM`] since it was first seen
    /// waits for the usual 20 still samples.
    #[test]
    fn an_early_rest_is_taken_only_from_a_low_still_start() {
        let rest_after = |heights: &[f64]| {
            let mut st = FingerState::default();
            heights
                .iter()
                .enumerate()
                .map(|(k, &h)| {
                    st.push(k as f64 * 1000.0 / 60.0, h, [0.0, 0.0]);
                    st.update_rest(true);
                    st.rest_h
                })
                .collect::<Vec<_>>()
        };
        let still = |h: f64, n: usize| (0..n).map(move |k| h + 0.5 * (k % 2) as f64);
        let low = rest_after(&still(-1.0, 10).collect::<Vec<_>>());
        assert_eq!(low[OPENING_REST_SAMPLES - 2], None);
        assert_eq!(low[OPENING_REST_SAMPLES - 1], Some(-0.5));
        let hover = rest_after(&still(17.5, 25).collect::<Vec<_>>());
        assert_eq!(hover[18], None);
        assert_eq!(hover[19], Some(18.0), "the usual rest, after 20 samples");
        let moved: Vec<f64> = [3.0].into_iter().chain(still(-1.0, 25)).collect();
        let moved = rest_after(&moved);
        assert_eq!(moved[19], None);
        assert_eq!(moved[20], Some(-0.5));
    }

    /// A tip seen for one frame below the keys after two frames unseen is no press: the run's
    /// first sample counts one frame interval toward `confirm_ms`, not the 50 ms since the
    /// sample before (the resting-hands pangram's right ring finger, hidden under the hand,
    /// read −4.0 mm once, between −0.0 and +0.4, and typed `o`). Seen twice, it is one.
    #[test]
    fn one_sample_after_a_gap_does_not_confirm_a_press() {
        let hover = std::iter::repeat_n(5.0, 30);
        let once: Vec<f64> = hover
            .clone()
            .chain([f64::NAN, f64::NAN, -4.0, 0.5, 5.0])
            .collect();
        assert!(run(PressParams::default(), &once, "KeyO").is_empty());
        let twice: Vec<f64> = hover
            .chain([f64::NAN, f64::NAN, -4.0, -4.0, 0.5, 5.0])
            .collect();
        let ev = run(PressParams::default(), &twice, "KeyO");
        assert_eq!(
            ev.iter().filter(|e| e.kind == EventKind::Press).count(),
            1,
            "{ev:?}"
        );
    }

    /// A resting finger whose rest reads −3.7 mm (below the 1 mm press depth, as a rest
    /// misread by the default offset does) with ±0.8 mm jitter: no stroke of 3 mm, no press.
    /// Then the same finger strokes 5 mm further down: exactly one press.
    /// resting-hands-s113's left middle finger (frames 63–90): it lets `e` up, lifts to
    /// +8.6 mm, comes back onto `d` and sits there (−0.8…+0.8 from frame 72), hidden under the
    /// hand; then, as the index finger reaches for `t`, its seen point slides 9 mm along the
    /// key tops toward it and reads down to −3.6 mm. It never pressed `d`.
    const SLIDE_ON_D: [(f64, [f64; 2]); 28] = [
        (1.80, [75.74, 58.87]),
        (3.84, [75.16, 59.79]),
        (8.11, [75.85, 58.72]),
        (8.62, [75.97, 58.55]),
        (7.84, [76.32, 60.04]),
        (6.49, [77.57, 63.04]),
        (2.52, [77.84, 68.95]),
        (1.85, [79.59, 72.63]),
        (-0.39, [80.02, 76.51]),
        (0.01, [80.70, 77.50]),
        (0.66, [80.84, 77.05]),
        (0.81, [80.86, 76.96]),
        (0.12, [80.82, 77.48]),
        (-0.15, [80.74, 77.76]),
        (-0.09, [80.73, 77.77]),
        (-0.77, [80.02, 78.29]),
        (0.23, [80.79, 77.60]),
        (-0.79, [80.62, 78.33]),
        (-1.14, [81.77, 77.36]),
        (-2.10, [82.93, 75.35]),
        (-2.51, [85.40, 72.79]),
        (-3.51, [86.75, 70.68]),
        (-1.48, [88.17, 68.44]),
        (-2.32, [87.39, 68.95]),
        (-3.20, [87.91, 69.19]),
        (-3.62, [88.24, 69.47]),
        (-1.55, [88.27, 68.00]),
        (-2.50, [88.28, 68.68]),
    ];

    #[test]
    fn a_finger_that_slides_from_where_it_settled_does_not_type() {
        let finger = Finger::new(Hand::Left, 3);
        let track: Vec<_> = SLIDE_ON_D.iter().map(|&s| Some(s)).collect();
        let ev = run_track(PressParams::default(), finger, &track);
        assert!(ev.is_empty(), "{ev:?}");
        // The same readings where it sat are a push from the rest on `d`: a press, at −3.51
        // (index 21), the first reading a stroke (3.5 mm) below the highest median since the
        // finger settled (+0.66).
        let q = SLIDE_ON_D[9].1;
        let in_place: Vec<_> = SLIDE_ON_D.iter().map(|&(h, _)| Some((h, q))).collect();
        let ev = run_track(PressParams::default(), finger, &in_place);
        assert_eq!(presses_at(&ev), [(21, "KeyD".to_string())]);
    }

    #[test]
    fn a_low_rest_needs_a_stroke_to_type() {
        let mut hs: Vec<f64> = (0..200)
            .map(|i| -3.7 + 0.8 * ((i as f64) * 1.7).sin())
            .collect();
        assert!(run(PressParams::default(), &hs, "KeyF").is_empty());
        hs.extend((0..10).map(|i| -3.7 - 0.5 * f64::from(i)));
        hs.extend(std::iter::repeat_n(-8.7, 10));
        hs.extend(std::iter::repeat_n(5.0, 10));
        let ev = run(PressParams::default(), &hs, "KeyF");
        let presses = ev.iter().filter(|e| e.kind == EventKind::Press).count();
        assert_eq!(presses, 1, "{ev:?}");
    }

    /// A finger that rests reading −3.5 mm (its rest misread low), lifts 10 mm and lands back
    /// on its rest key at −4.3 mm: within `press_depth_mm` (1 mm) of its rest level, so no
    /// press although it is 1 mm below the key tops with a 10 mm stroke. Then it presses to
    /// −6 mm (2.5 mm below its rest): one press.
    #[test]
    fn landing_back_on_a_low_rest_is_not_a_press() {
        let mut hs: Vec<f64> = (0..30)
            .map(|i| -3.5 + 0.2 * ((i as f64) * 1.3).sin())
            .collect();
        hs.extend([
            -1.0, 2.0, 5.0, 6.5, 6.5, 5.0, 2.0, -1.0, -3.0, -4.3, -4.2, -4.3, -4.2,
        ]);
        hs.extend(std::iter::repeat_n(-4.0, 25));
        assert!(run(PressParams::default(), &hs, "KeyJ").is_empty());
        hs.extend([-1.0, 3.0, 6.0, 3.0, -2.0, -6.0, -6.0, -6.0, 2.0, 6.0]);
        let ev = run(PressParams::default(), &hs, "KeyJ");
        assert_eq!(
            ev.iter().filter(|e| e.kind == EventKind::Press).count(),
            1,
            "{ev:?}"
        );
    }

    /// The quickstart `k` of 2026-12-18 (heights as the recogniser read them, 60 fps): a
    /// 15 mm descent to a dwell at −0.4 … −2.0 … +1.4 mm, one sample below −1 mm — not a press
    /// by depth alone (two samples needed), one press as a landing, released on the way up.
    #[test]
    fn a_stroke_that_lands_and_stays_is_a_press() {
        let k = [
            13.2, 13.2, 11.1, 7.7, 3.4, 2.3, -0.4, -0.2, -2.0, 0.9, 1.4, 3.9, 5.4, 7.3, 12.3,
        ];
        let no_landing = PressParams {
            landing: None,
            ..PressParams::default()
        };
        assert!(run(no_landing, &k, "KeyK").is_empty());
        let ev = run(PressParams::default(), &k, "KeyK");
        assert_eq!(ev.len(), 2, "{ev:?}");
        // Still from frame 6 (−0.4) on: 30 ms = two intervals, at frame 8.
        assert_eq!(
            (ev[0].kind, ev[0].frame, ev[0].code.as_str()),
            (EventKind::Press, 8, "KeyK")
        );
        // Released above the dwell's highest + 2.5 mm: +2.3 mm, at frame 11 (+3.9).
        assert_eq!((ev[1].kind, ev[1].frame), (EventKind::Release, 11));
        // A knuckle-top press that reads +2 mm throughout its dwell: one press.
        let mut high = vec![14.0, 12.0, 9.0, 5.0];
        high.extend(std::iter::repeat_n(2.0, 8));
        high.extend([6.0, 12.0]);
        let ev = run(PressParams::default(), &high, "KeyK");
        assert_eq!(
            ev.iter().filter(|e| e.kind == EventKind::Press).count(),
            1,
            "{ev:?}"
        );
    }

    /// The frames and codes of the presses among `ev`.
    fn presses_at(ev: &[KeyEvent]) -> Vec<(usize, String)> {
        ev.iter()
            .filter(|e| e.kind == EventKind::Press)
            .map(|e| (e.frame, e.code.clone()))
            .collect()
    }

    /// The codes of the presses among `ev`.
    fn press_codes(ev: &[KeyEvent]) -> Vec<String> {
        ev.iter()
            .filter(|e| e.kind == EventKind::Press)
            .map(|e| e.code.clone())
            .collect()
    }

    /// `finger` through `track` at 60 fps (built-in ANSI layout): each frame its height and
    /// position, or `None` where it was not seen.
    fn run_track(
        params: PressParams,
        finger: Finger,
        track: &[Option<(f64, [f64; 2])>],
    ) -> Vec<KeyEvent> {
        run_track_on("ansi-104", params, finger, track)
    }

    /// The default press parameters with [`KnuckleLanding::reach`] off.
    fn without_reach() -> PressParams {
        PressParams {
            landing: Some(Landing {
                knuckle: Some(KnuckleLanding {
                    reach: None,
                    ..KnuckleLanding::default()
                }),
                ..Landing::default()
            }),
            ..PressParams::default()
        }
    }

    fn run_track_on(
        layout: &str,
        params: PressParams,
        finger: Finger,
        track: &[Option<(f64, [f64; 2])>],
    ) -> Vec<KeyEvent> {
        let layout = Layout::builtin(layout).unwrap();
        let mut det = PressDetector::new(params).unwrap();
        let mut out = Vec::new();
        for (i, t) in track.iter().enumerate() {
            let samples: Vec<TipSample> = t.iter().map(|&(h, q)| sample(finger, q, h)).collect();
            det.update(i, i as f64 * 1000.0 / 60.0, &samples, &layout, &mut out);
        }
        out
    }

    #[test]
    fn a_landed_key_is_let_go_when_the_finger_slides_away() {
        // The right ring finger, curled, comes down in place from +22 mm to a dwell at +10 over
        // `o` (a knuckle landing: it is typed, looked up 10 mm toward the typist), then hovers
        // at +11 — below the +12.6 that lets a landing go by height — while it slides 12 mm
        // toward the far edge, and presses there plainly (−4 mm).
        let layout = Layout::builtin("ansi-104").unwrap();
        let o = centre(&layout, "KeyO");
        let far = [o[0], o[1] - 12.0];
        let mut track: Vec<Option<(f64, [f64; 2])>> = Vec::new();
        for h in [22.0, 22.1, 21.9, 18.0, 14.0, 11.0, 10.1, 10.0, 10.1, 10.0] {
            track.push(Some((h, o)));
        }
        for k in 1..=6 {
            let q = [o[0], o[1] - 2.0 * f64::from(k)];
            track.push(Some((11.0, q)));
        }
        for h in [11.0, 11.1, 11.0, 5.0, -1.5, -4.0, -4.0, -4.0, 2.0, 8.0] {
            track.push(Some((h, far)));
        }
        let finger = Finger::new(Hand::Right, 4);
        let presses = |p: PressParams| presses_at(&run_track(p, finger, &track));
        let ev = presses(PressParams::default());
        assert_eq!(ev.len(), 2, "{ev:?}");
        assert!(ev[0].0 < 10 && ev[1].0 > 16, "{ev:?}");
        let far_key = layout.key_at(far[0], far[1]).unwrap();
        assert_eq!(ev[1].1, far_key.code, "{ev:?}");
        // Released by height only, the landing holds its key and the plain press is lost.
        let mut held = PressParams::default();
        if let Some(l) = held.landing.as_mut() {
            l.release_slide_mm = 1e9;
        }
        assert_eq!(presses(held).len(), 1);
    }

    /// The left middle finger pressing `c` in the simulated `quickstart` clip (frames 107–165
    /// of its trace): it hovers over `d` reading +12.3 mm (true +12), curls toward `c`, lost
    /// for a few frames, and its pad goes under its middle joint; the joint reads +25 mm over
    /// the hover, comes down in place to +11.3…+11.8 (true pad −4 mm), dwells, rises, and the
    /// finger uncurls back over `d`, where the silhouette's top drops from the joint (+25.6) to
    /// the pad (+12.0) 14 mm away.
    const CURLED_C: &[Option<(f64, [f64; 2])>] = &[
        Some((12.34, [80.95, 76.96])),
        Some((12.25, [81.35, 77.83])),
        Some((12.34, [81.43, 78.07])),
        Some((12.4, [81.43, 78.07])),
        Some((12.5, [81.28, 77.99])),
        Some((12.37, [81.71, 78.08])),
        Some((12.4, [81.48, 78.04])),
        Some((12.26, [81.7, 78.13])),
        Some((12.2, [81.69, 78.17])),
        Some((12.44, [81.9, 77.99])),
        Some((12.27, [81.7, 78.1])),
        Some((12.31, [81.61, 78.06])),
        Some((12.29, [81.71, 78.07])),
        Some((12.47, [81.74, 77.93])),
        Some((12.27, [81.53, 78.06])),
        None,
        Some((12.12, [81.68, 78.16])),
        Some((12.43, [81.37, 77.93])),
        Some((12.48, [81.52, 77.88])),
        Some((12.08, [81.34, 78.14])),
        Some((12.03, [81.67, 78.21])),
        Some((12.02, [81.59, 78.17])),
        Some((12.25, [81.71, 78.03])),
        Some((13.8, [82.75, 78.14])),
        Some((15.05, [85.5, 80.69])),
        None,
        None,
        Some((25.55, [93.5, 85.09])),
        Some((24.97, [94.78, 86.48])),
        Some((23.97, [94.69, 85.26])),
        None,
        Some((16.68, [95.28, 84.11])),
        Some((14.65, [95.11, 83.43])),
        Some((11.61, [94.99, 83.7])),
        Some((11.29, [95.09, 83.91])),
        Some((11.56, [94.95, 83.68])),
        Some((11.43, [94.87, 83.75])),
        Some((11.34, [94.89, 83.79])),
        Some((11.42, [94.96, 83.71])),
        Some((11.75, [95.09, 83.58])),
        Some((15.4, [94.58, 82.87])),
        Some((17.91, [94.66, 83.14])),
        None,
        Some((25.52, [94.05, 85.02])),
        Some((25.58, [94.28, 85.35])),
        None,
        None,
        None,
        Some((16.39, [86.1, 79.79])),
        Some((14.28, [83.31, 78.07])),
        Some((13.01, [81.84, 76.92])),
        Some((11.99, [81.58, 77.69])),
        Some((12.37, [82.06, 77.45])),
        Some((12.07, [81.69, 77.7])),
        Some((12.01, [81.52, 77.67])),
        Some((11.94, [81.68, 77.83])),
        Some((11.93, [81.69, 77.8])),
        Some((12.29, [81.89, 77.6])),
        Some((12.14, [81.46, 77.72])),
    ];

    #[test]
    fn a_curled_finger_pressing_with_its_knuckle_is_a_press() {
        let l3 = Finger::new(Hand::Left, 3);
        let presses = presses_at;
        let ev = run_track(PressParams::default(), l3, CURLED_C);
        // Still from frame 140 of the clip (index 33) on: 30 ms later, index 35 (frame 142),
        // the true press's fourth frame; released when the joint rises 2.5 mm above the
        // dwell's highest (+11.6), at index 40 (+15.4).
        assert_eq!(presses(&ev), [(35, "KeyC".to_string())], "{ev:?}");
        assert_eq!(
            ev.iter()
                .filter(|e| e.kind == EventKind::Release)
                .map(|e| e.frame)
                .collect::<Vec<_>>(),
            [40]
        );
        let with = |k: Option<KnuckleLanding>| PressParams {
            landing: Some(Landing {
                knuckle: k,
                ..Landing::default()
            }),
            ..PressParams::default()
        };
        // Without the rule the dwell at +11.5 mm is a hover.
        assert!(presses(&run_track(with(None), l3, CURLED_C)).is_empty());
        // The uncurl over `d` comes down 13.6 mm and dwells: refused because it slides 14.8
        // mm in the plane while it comes down (within 5 mm of the dwell it comes down 4.4),
        // because it dwells where the finger hovered, and because it comes back 7.3 mm from
        // the typist to dwell at +12. Each guard alone refuses it; without all three it types
        // `c` a second time.
        let k = KnuckleLanding::default();
        let no_travel = KnuckleLanding {
            travel_mm: 40.0,
            ..k
        };
        let no_away = KnuckleLanding { away_mm: 0.0, ..k };
        let no_back = KnuckleLanding { back_mm: 1e9, ..k };
        let neither = KnuckleLanding {
            away_mm: 0.0,
            ..no_back
        };
        let neither = KnuckleLanding {
            travel_mm: 40.0,
            ..neither
        };
        for guard in [no_travel, no_away, no_back] {
            assert_eq!(
                presses(&run_track(with(Some(guard)), l3, CURLED_C)).len(),
                1
            );
        }
        let ev = run_track(with(Some(neither)), l3, CURLED_C);
        assert_eq!(presses(&ev).len(), 2, "{ev:?}");
        assert_eq!(presses(&ev)[1].1, "KeyC");
    }

    /// The left middle finger pressing `c` in the simulated `dim-light-s42` clip (frames
    /// 126–160 of its trace): it hovers over `d` at +11…+13 mm, lifts to +27 and is lost for
    /// three frames while it moves to `c`, 13 mm away, reappears at +24.8 over `c`, comes down
    /// in place to +10.1…+12.1 (its pad, hidden, is at −4) and dwells.
    const LIFTED_C: &[Option<(f64, [f64; 2])>] = &[
        Some((11.66, [81.01, 77.06])),
        Some((12.01, [81.73, 77.40])),
        Some((12.28, [82.04, 76.94])),
        Some((12.16, [81.30, 77.32])),
        Some((11.60, [81.10, 77.52])),
        Some((12.66, [81.90, 76.93])),
        Some((11.38, [80.94, 77.52])),
        Some((12.76, [81.16, 76.63])),
        Some((11.69, [81.48, 77.42])),
        Some((12.92, [82.38, 76.21])),
        Some((11.72, [80.65, 77.09])),
        Some((12.73, [81.84, 76.77])),
        Some((12.57, [81.70, 76.90])),
        Some((13.32, [81.74, 76.34])),
        Some((12.57, [81.16, 76.78])),
        Some((11.99, [81.46, 77.23])),
        Some((10.88, [82.43, 76.44])),
        Some((15.52, [83.38, 76.67])),
        Some((26.44, [85.86, 71.73])),
        Some((27.03, [88.98, 75.34])),
        None,
        None,
        None,
        Some((24.84, [93.77, 83.74])),
        Some((20.94, [94.06, 82.68])),
        Some((18.82, [93.94, 81.34])),
        Some((13.84, [93.51, 82.83])),
        Some((11.54, [93.39, 83.27])),
        Some((10.11, [93.29, 84.13])),
        Some((12.09, [93.61, 82.43])),
        Some((11.45, [93.91, 82.96])),
        Some((12.14, [93.64, 82.36])),
        Some((12.51, [94.11, 82.51])),
        Some((11.97, [93.64, 83.08])),
        Some((12.54, [93.93, 84.70])),
        Some((16.94, [93.94, 83.00])),
        Some((23.54, [92.69, 81.84])),
    ];

    /// The right index finger on the numpad in the simulated `numpad-s36` clip (frames
    /// 60–106 of its trace): it presses `4` plainly (−4 mm), curls to press `1` (its joint
    /// comes down in place from +25.7 to +8.4…+8.8), rises to +27 and comes back over `4`,
    /// 7.2 mm farther from the typist, uncurling as it goes: the joint's +25 gives way to the
    /// pad's +11…+13 over `4`, where it hovers (true +12 throughout).
    const NUMPAD_UNCURL: &[Option<(f64, [f64; 2])>] = &[
        Some((9.16, [8.32, 55.42])),
        Some((12.05, [8.31, 54.03])),
        Some((14.62, [7.56, 49.33])),
        Some((10.61, [9.64, 47.58])),
        Some((10.11, [9.49, 46.79])),
        Some((5.51, [9.45, 47.27])),
        Some((0.15, [9.15, 47.64])),
        Some((-2.80, [9.17, 48.07])),
        Some((-6.35, [9.52, 47.36])),
        Some((-4.78, [9.34, 47.77])),
        Some((-4.00, [9.25, 47.54])),
        Some((-4.21, [9.22, 47.79])),
        Some((-3.87, [9.25, 47.76])),
        Some((-1.63, [9.67, 47.98])),
        Some((11.23, [7.92, 41.47])),
        Some((17.36, [8.92, 47.40])),
        Some((25.70, [11.19, 52.64])),
        Some((25.64, [11.15, 54.25])),
        Some((20.77, [10.40, 53.95])),
        Some((15.24, [10.13, 53.98])),
        Some((12.79, [10.81, 53.65])),
        Some((9.24, [10.85, 53.80])),
        Some((8.56, [10.38, 53.69])),
        Some((8.35, [10.81, 53.87])),
        Some((8.60, [10.83, 53.65])),
        Some((8.58, [10.42, 53.72])),
        Some((8.49, [10.82, 53.70])),
        Some((8.61, [10.90, 53.52])),
        Some((8.75, [10.60, 53.47])),
        Some((10.74, [10.80, 53.30])),
        Some((13.38, [11.38, 52.84])),
        Some((17.96, [10.84, 52.43])),
        Some((24.91, [10.82, 52.28])),
        Some((27.08, [10.48, 52.89])),
        Some((26.48, [10.39, 51.90])),
        Some((26.01, [10.60, 49.74])),
        Some((25.77, [10.10, 47.06])),
        Some((24.99, [10.80, 44.50])),
        Some((20.58, [10.10, 43.51])),
        Some((12.85, [9.44, 46.30])),
        Some((11.25, [8.96, 46.37])),
        Some((12.07, [9.04, 45.69])),
        Some((13.12, [9.52, 44.84])),
        Some((12.08, [9.45, 44.58])),
        Some((12.02, [9.34, 42.32])),
        Some((13.17, [9.93, 38.06])),
        Some((13.41, [10.17, 39.35])),
    ];

    #[test]
    fn a_knuckle_landing_counts_the_descent_made_over_the_key() {
        let presses = presses_at;
        let l3 = Finger::new(Hand::Left, 3);
        // Its highest point (+26.4, the median about the lift) lies 9 mm from the dwell, but
        // within 5 mm of it the finger came down from +24.8 to +11.5: 13.3 mm, a press,
        // found once the dwell has held 30 ms (index 30, frame 156: three frames after the
        // pad reached the key bottom).
        let ev = run_track(PressParams::default(), l3, LIFTED_C);
        assert_eq!(presses(&ev), [(30, "KeyC".to_string())], "{ev:?}");
        // Seen over the key only from +20.9 mm on (the frame at +24.8 lost too), it came
        // down 9.5 mm there: no knuckle press, though it came down 15 from its highest point.
        // (The track holds no rest, and its dwell lies nearer the typist than `d`, the home
        // key: the curled reach measured from there types it, so it is turned off here.)
        let mut later = LIFTED_C.to_vec();
        later[23] = None;
        let no_reach = without_reach();
        assert!(presses(&run_track(no_reach, l3, &later)).is_empty());
        assert_eq!(
            presses(&run_track(PressParams::default(), l3, &later)),
            [(30, "KeyC".to_string())]
        );

        // The uncurl back over the numpad's `4` comes down 13.7 mm within 5 mm of where it
        // dwells at +11…+13, away from where the finger last sat still, but it comes 7.2 mm
        // from the typist: no press. The two true presses are typed, `1` by its knuckle.
        let r2 = Finger::new(Hand::Right, 2);
        let ev = run_track_on("numpad", PressParams::default(), r2, NUMPAD_UNCURL);
        assert_eq!(
            presses(&ev),
            [(8, "Numpad4".to_string()), (23, "Numpad1".to_string())],
            "{ev:?}"
        );
        let no_back = PressParams {
            landing: Some(Landing {
                knuckle: Some(KnuckleLanding {
                    back_mm: 1e9,
                    ..KnuckleLanding::default()
                }),
                ..Landing::default()
            }),
            ..PressParams::default()
        };
        let ev = run_track_on("numpad", no_back, r2, NUMPAD_UNCURL);
        assert_eq!(presses(&ev).len(), 3, "{ev:?}");
        assert_eq!(presses(&ev)[2].1, "Numpad4");
    }

    /// The left middle finger of the simulated `quickstart` pangram (frames 96–160 of its
    /// trace): it hovers over `d` at +13.3 mm, curls down onto `c` (true −4 mm from frame
    /// 140), seen over the key at +18.1 and then at its middle joint, 9.2 mm farther from the
    /// typist, dwelling at +12.7 for seven frames; then it goes back over `d`.
    const SHORT_CURL_C: &[Option<(f64, [f64; 2])>] = &[
        Some((13.27, [77.45, 62.22])),
        Some((11.90, [76.56, 63.22])),
        Some((12.09, [76.67, 63.15])),
        Some((13.11, [77.48, 63.41])),
        Some((13.50, [77.55, 63.93])),
        None,
        Some((12.72, [77.19, 67.55])),
        Some((12.56, [77.45, 68.05])),
        None,
        Some((13.02, [79.26, 70.47])),
        Some((13.44, [80.19, 73.67])),
        Some((13.68, [80.70, 76.04])),
        Some((13.73, [81.33, 76.76])),
        Some((13.60, [81.29, 77.21])),
        None,
        None,
        Some((13.55, [81.44, 77.28])),
        Some((13.70, [81.05, 77.17])),
        None,
        Some((13.46, [81.42, 77.33])),
        None,
        None,
        Some((13.33, [81.26, 77.38])),
        Some((13.58, [81.24, 77.18])),
        Some((13.78, [81.44, 76.99])),
        Some((13.27, [81.21, 77.40])),
        Some((13.70, [81.12, 77.06])),
        Some((13.27, [81.40, 77.40])),
        None,
        None,
        Some((13.39, [81.16, 77.23])),
        None,
        Some((13.37, [81.34, 77.23])),
        None,
        Some((14.08, [82.30, 77.97])),
        Some((16.08, [85.13, 79.89])),
        None,
        None,
        Some((18.11, [91.98, 91.12])),
        Some((18.09, [93.64, 92.04])),
        Some((25.32, [94.57, 84.29])),
        None,
        Some((17.94, [94.94, 83.24])),
        Some((15.81, [94.85, 82.65])),
        Some((12.88, [94.72, 82.85])),
        Some((12.71, [94.69, 82.94])),
        Some((12.86, [94.71, 82.80])),
        Some((12.74, [94.70, 82.86])),
        Some((12.72, [94.69, 82.85])),
        Some((12.69, [94.69, 82.85])),
        Some((13.09, [94.84, 82.62])),
        Some((16.59, [95.02, 82.01])),
        Some((19.22, [94.40, 82.21])),
        None,
        Some((26.74, [94.04, 84.11])),
        Some((18.19, [92.58, 91.10])),
        None,
        None,
        None,
        Some((17.43, [85.83, 79.04])),
        Some((15.54, [82.94, 77.18])),
        Some((13.89, [81.45, 76.34])),
        Some((13.23, [81.27, 76.84])),
        Some((13.42, [81.44, 76.75])),
        Some((13.35, [81.48, 76.79])),
    ];

    #[test]
    fn a_finger_curled_toward_the_typist_presses_with_a_short_stroke() {
        let l3 = Finger::new(Hand::Left, 3);
        // A 5.2-mm descent to a dwell 8.5 mm nearer the typist than where the finger sat over
        // `d`: a press of `c`, found once the dwell has held 30 ms (index 46, frame 142).
        let ev = run_track_on("ansi-tkl", PressParams::default(), l3, SHORT_CURL_C);
        assert_eq!(presses_at(&ev), [(46, "KeyC".to_string())], "{ev:?}");
        // Without the exception it is too short a descent (12 mm) and moves too far back
        // (5 mm) for a knuckle landing.
        let no_reach = without_reach();
        let ev = run_track_on("ansi-tkl", no_reach, l3, SHORT_CURL_C);
        assert!(presses_at(&ev).is_empty(), "{ev:?}");
        // The same curl with the joint seen beside where the finger sat rather than nearer the
        // typist (a reach along the row): the short descent is no press.
        let dv = SHORT_CURL_C[46].unwrap().1[1] - SHORT_CURL_C[22].unwrap().1[1];
        let beside: Vec<_> = SHORT_CURL_C
            .iter()
            .enumerate()
            .map(|(i, s)| s.map(|(h, q)| (h, if i >= 38 { [q[0], q[1] - dv] } else { q })))
            .collect();
        let ev = run_track_on("ansi-tkl", PressParams::default(), l3, &beside);
        assert!(presses_at(&ev).is_empty(), "{ev:?}");
    }

    /// The right index finger in the simulated `fast-typist-s43` (frames 50–86 of its trace):
    /// it presses `n` plainly (−3.5 mm from index 19), lets it up at index 27, rises to +9.9
    /// and slides back toward `j` at +11, where it dwells: 6 mm nearer the typist than its
    /// home key, with a descent of more than 5 mm only from before the `n`.
    const AFTER_N: &[Option<(f64, [f64; 2])>] = &[
        Some((1.54, [138.60, 78.46])),
        Some((10.58, [138.21, 78.10])),
        Some((10.86, [139.94, 77.77])),
        Some((10.51, [146.85, 75.72])),
        Some((12.54, [151.93, 67.33])),
        Some((11.41, [154.49, 64.86])),
        Some((11.41, [154.49, 64.72])),
        Some((11.39, [154.49, 64.76])),
        Some((11.46, [154.45, 64.71])),
        Some((11.46, [154.49, 64.64])),
        Some((11.49, [154.49, 64.67])),
        Some((11.45, [154.49, 64.64])),
        Some((11.46, [154.51, 67.04])),
        Some((15.73, [151.72, 76.58])),
        Some((23.45, [146.23, 82.76])),
        Some((20.61, [145.83, 87.29])),
        Some((13.23, [145.21, 85.35])),
        Some((9.48, [145.95, 86.78])),
        Some((-1.04, [147.40, 93.87])),
        Some((-3.45, [147.86, 95.73])),
        Some((-3.51, [147.64, 95.74])),
        Some((-3.91, [147.86, 96.02])),
        Some((-4.03, [147.87, 96.15])),
        Some((-3.59, [147.49, 95.83])),
        Some((-3.93, [147.86, 96.10])),
        Some((-4.22, [147.87, 96.26])),
        Some((-2.17, [147.42, 95.82])),
        Some((0.24, [147.43, 96.17])),
        Some((5.50, [147.48, 98.24])),
        Some((9.90, [147.59, 97.28])),
        Some((9.89, [149.05, 92.77])),
        Some((11.66, [149.40, 82.15])),
        Some((11.25, [153.68, 75.83])),
        Some((10.87, [153.71, 74.73])),
        Some((10.92, [153.71, 74.66])),
        Some((10.76, [153.71, 74.79])),
        Some((10.73, [153.71, 74.81])),
    ];

    #[test]
    fn a_finger_curled_toward_the_typist_presses_with_a_short_stroke_before_any_rest() {
        let l3 = Finger::new(Hand::Left, 3);
        // The same `c` with the finger's sitting over `d` left out: no rest level, and the
        // curl is measured from the home key (`d`, 6.7 mm farther from the typist).
        let ev = run_track_on("ansi-tkl", PressParams::default(), l3, &SHORT_CURL_C[23..]);
        assert_eq!(presses_at(&ev), [(46 - 23, "KeyC".to_string())], "{ev:?}");
        // The right index finger's hover after a press: its stroke counts from the release, as
        // below the keys, so the `n` is typed once.
        let r2 = Finger::new(Hand::Right, 2);
        let ev = run_track_on("ansi-tkl", PressParams::default(), r2, AFTER_N);
        assert_eq!(presses_at(&ev), [(19, "KeyN".to_string())], "{ev:?}");
    }

    /// The top of the two thumbs in the simulated `resting-hands` clip (frames 70–125 of its
    /// trace, named `L1`): both rest on the space bar, touching, as one silhouette whose top
    /// reads −2.5…−3.8 mm (true 0). The right thumb lifts behind the left one and presses
    /// (true −4 from frame 117); the top moves onto it 9 mm to the right and reads −6.7, −5.0,
    /// −5.0, then back up.
    const MERGED_THUMBS: &[Option<(f64, [f64; 2])>] = &[
        Some((-3.00, [123.40, 114.54])),
        Some((-2.90, [123.40, 114.39])),
        Some((-2.55, [124.00, 114.15])),
        Some((-2.75, [123.36, 114.29])),
        Some((-2.72, [123.41, 114.20])),
        Some((-2.85, [123.40, 114.31])),
        Some((-2.81, [123.40, 114.32])),
        Some((-2.99, [123.87, 114.51])),
        Some((-2.72, [124.01, 114.20])),
        Some((-2.76, [123.38, 114.27])),
        Some((-2.71, [123.83, 114.19])),
        Some((-2.73, [123.37, 114.17])),
        Some((-2.93, [123.38, 114.42])),
        Some((-2.55, [123.63, 114.04])),
        Some((-2.78, [123.25, 114.21])),
        Some((-2.85, [123.05, 114.32])),
        Some((-2.66, [123.30, 114.11])),
        Some((-2.66, [122.47, 114.01])),
        Some((-3.12, [123.98, 113.24])),
        Some((-2.74, [126.07, 110.57])),
        Some((-3.40, [128.97, 107.99])),
        Some((-3.25, [131.00, 105.41])),
        Some((-2.98, [131.96, 105.04])),
        Some((-3.22, [131.78, 105.34])),
        Some((-3.31, [131.78, 105.45])),
        Some((-3.21, [131.78, 105.50])),
        Some((-3.36, [131.77, 105.62])),
        Some((-3.23, [131.78, 105.64])),
        Some((-3.29, [131.78, 105.73])),
        Some((-3.43, [131.68, 105.86])),
        Some((-3.75, [131.76, 106.27])),
        Some((-3.46, [131.77, 106.04])),
        Some((-3.52, [131.77, 106.12])),
        Some((-3.35, [130.87, 105.91])),
        Some((-3.38, [131.66, 106.07])),
        Some((-3.18, [130.63, 107.20])),
        Some((-3.39, [128.26, 109.52])),
        Some((-2.45, [125.84, 111.38])),
        Some((-2.76, [124.27, 113.65])),
        Some((-2.83, [123.31, 114.73])),
        Some((-3.30, [123.23, 115.15])),
        Some((-3.08, [122.37, 114.94])),
        Some((-2.83, [122.38, 114.71])),
        Some((-2.56, [122.39, 114.45])),
        Some((-1.35, [131.11, 112.45])),
        Some((-2.08, [130.81, 111.56])),
        Some((-6.74, [130.93, 112.65])),
        Some((-5.04, [131.30, 110.46])),
        Some((-5.02, [131.40, 110.38])),
        Some((-1.26, [131.76, 107.34])),
        Some((4.20, [132.80, 103.77])),
        Some((-2.64, [131.52, 111.10])),
        Some((-1.39, [131.66, 111.99])),
        Some((-2.42, [122.40, 114.07])),
        Some((-2.77, [123.30, 114.37])),
        Some((-2.95, [122.42, 114.45])),
    ];

    #[test]
    fn a_stroke_counts_down_to_the_lowest_sample_of_the_press() {
        // Rest −3.4 mm: a press must read below −4.4 for 20 ms (two samples) and come down
        // 3.5 mm from the highest 3-sample median (−2.1). The second sample below (−5.0) lies
        // only 3.0 below it, the first (−6.7) 4.7: the stroke counts the run's lowest.
        let l1 = Finger::new(Hand::Left, 1);
        let ev = run_track_on("ansi-tkl", PressParams::default(), l1, MERGED_THUMBS);
        let presses: Vec<_> = ev
            .iter()
            .filter(|e| e.kind == EventKind::Press)
            .map(|e| (e.frame, e.code.as_str()))
            .collect();
        assert_eq!(presses, [(47, "Space")], "{ev:?}");
        // With a stroke of 5 mm the run does not reach it either way.
        let deeper = PressParams {
            min_stroke_mm: 5.0,
            ..PressParams::default()
        };
        assert!(
            run_track_on("ansi-tkl", deeper, l1, MERGED_THUMBS)
                .iter()
                .all(|e| e.kind != EventKind::Press)
        );
    }

    /// The left middle finger in the simulated `resting-hands` clip (frames 41–82 of its
    /// trace): it presses `e` (−7.4…−3.7 mm), lifts to +7, comes back onto `d` and sits there
    /// touching (true 0), reading −0.3…+0.7 for 150 ms; then, while the ring finger beside it
    /// presses `s`, it sags to −0.4…−1.1 for six frames.
    const SAGGING_REST: &[Option<(f64, [f64; 2])>] = &[
        Some((-3.09, [80.88, 73.47])),
        Some((-2.42, [77.72, 68.80])),
        Some((-0.13, [76.46, 62.82])),
        Some((2.43, [75.61, 58.67])),
        Some((3.13, [74.71, 57.16])),
        Some((2.12, [74.69, 57.16])),
        Some((-0.12, [74.96, 56.79])),
        Some((-3.37, [75.38, 56.73])),
        Some((-4.49, [74.65, 56.39])),
        Some((-7.36, [75.00, 56.41])),
        Some((-4.27, [74.87, 56.57])),
        Some((-3.68, [74.99, 56.22])),
        Some((-4.01, [75.59, 56.71])),
        Some((-0.35, [75.31, 56.24])),
        Some((0.62, [75.41, 56.63])),
        Some((3.60, [73.96, 57.60])),
        Some((7.06, [74.66, 56.79])),
        Some((6.90, [74.64, 57.34])),
        Some((5.72, [74.91, 59.09])),
        Some((4.60, [76.82, 61.94])),
        Some((2.67, [78.03, 66.44])),
        Some((2.08, [79.97, 70.49])),
        Some((-0.30, [80.54, 75.11])),
        Some((0.02, [82.04, 76.23])),
        Some((-0.33, [81.87, 76.83])),
        Some((-0.01, [82.11, 76.82])),
        Some((0.67, [82.26, 76.66])),
        Some((-0.07, [82.15, 77.23])),
        Some((-0.06, [82.15, 77.26])),
        Some((-0.06, [82.15, 77.22])),
        Some((-0.11, [82.15, 77.29])),
        Some((-0.05, [83.04, 77.28])),
        Some((-0.87, [82.03, 77.90])),
        Some((-0.36, [82.87, 77.55])),
        Some((-1.05, [82.01, 78.07])),
        Some((-1.06, [82.01, 78.10])),
        Some((-1.08, [82.02, 78.13])),
        Some((-0.77, [82.07, 77.91])),
        Some((-0.33, [82.15, 77.60])),
        Some((-0.24, [82.16, 77.48])),
        Some((0.23, [82.23, 77.08])),
        Some((-0.21, [82.16, 77.42])),
    ];

    #[test]
    fn a_settled_finger_has_spent_its_descent() {
        let l3 = Finger::new(Hand::Left, 3);
        let presses = |p: PressParams| presses_at(&run_track(p, l3, SAGGING_REST));
        assert_eq!(presses(PressParams::default()), [(8, "KeyE".to_string())]);
        // Counted from the +7-mm lift 18 frames before, the sag is a 3.5-mm stroke.
        let unsettled = PressParams {
            settle_ms: None,
            ..PressParams::default()
        };
        assert_eq!(
            presses(unsettled),
            [(8, "KeyE".to_string()), (35, "KeyD".to_string())]
        );
    }

    #[test]
    fn a_reset_lets_up_held_keys_and_forgets_the_stroke() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let f = Finger::new(Hand::Left, 2);
        let q = centre(&layout, "KeyF");
        let mut det = PressDetector::new(PressParams::default()).unwrap();
        let mut out = Vec::new();
        let feed = |det: &mut PressDetector, i: usize, h: f64, out: &mut Vec<KeyEvent>| {
            det.update(
                i,
                i as f64 * 1000.0 / 60.0,
                &[sample(f, q, h)],
                &layout,
                out,
            );
        };
        // Hover at +10, come down to −4: `f` goes down.
        for (i, &h) in [10.0, 10.0, 10.0, 5.0, 0.0, -4.0, -4.0, -4.0]
            .iter()
            .enumerate()
        {
            feed(&mut det, i, h, &mut out);
        }
        assert_eq!(out.len(), 1);
        assert_eq!(
            (out[0].kind, out[0].code.as_str()),
            (EventKind::Press, "KeyF")
        );
        det.reset(8, 8.0 * 1000.0 / 60.0, &layout, &mut out);
        assert_eq!((out[1].kind, out[1].frame), (EventKind::Release, 8));
        // Still at −4 after the reset: no stroke seen, no press.
        for i in 9..20 {
            feed(&mut det, i, -4.0, &mut out);
        }
        assert_eq!(out.len(), 2, "{out:?}");
    }

    #[test]
    fn knuckle_landing_parameters_are_validated() {
        let with = |k: KnuckleLanding| PressParams {
            landing: Some(Landing {
                knuckle: Some(k),
                ..Landing::default()
            }),
            ..PressParams::default()
        };
        let k = KnuckleLanding::default();
        assert!(with(k).validate().is_ok());
        for bad in [
            KnuckleLanding {
                stroke_mm: 0.0,
                ..k
            },
            KnuckleLanding {
                stroke_mm: f64::NAN,
                ..k
            },
            KnuckleLanding {
                max_stroke_mm: 11.0,
                ..k
            },
            KnuckleLanding {
                max_height_mm: f64::INFINITY,
                ..k
            },
            KnuckleLanding {
                travel_mm: -1.0,
                ..k
            },
            KnuckleLanding {
                away_mm: f64::NAN,
                ..k
            },
            KnuckleLanding { back_mm: -1.0, ..k },
            KnuckleLanding {
                back_mm: f64::INFINITY,
                ..k
            },
            KnuckleLanding {
                late_ms: f64::NAN,
                ..k
            },
            KnuckleLanding { late_ms: -1.0, ..k },
        ] {
            assert!(with(bad).validate().is_err(), "{bad:?}");
        }
        let r = CurledReach::default();
        for (bad, field) in [
            (
                CurledReach {
                    toward_mm: -1.0,
                    ..r
                },
                "toward_mm",
            ),
            (
                CurledReach {
                    toward_mm: f64::NAN,
                    ..r
                },
                "toward_mm",
            ),
            (
                CurledReach {
                    stroke_mm: 0.0,
                    ..r
                },
                "stroke_mm",
            ),
            (
                CurledReach {
                    stroke_mm: f64::INFINITY,
                    ..r
                },
                "stroke_mm",
            ),
            (CurledReach { back_mm: -0.5, ..r }, "back_mm"),
            (
                CurledReach {
                    back_mm: f64::NAN,
                    ..r
                },
                "back_mm",
            ),
        ] {
            let e = with(KnuckleLanding {
                reach: Some(bad),
                ..k
            })
            .validate()
            .unwrap_err()
            .to_string();
            assert!(e.contains("reach") && e.contains(field), "{bad:?}: {e}");
        }
        assert!(with(KnuckleLanding { reach: None, ..k }).validate().is_ok());
        for slide in [0.0, f64::NAN, f64::INFINITY] {
            let p = PressParams {
                landing: Some(Landing {
                    release_slide_mm: slide,
                    ..Landing::default()
                }),
                ..PressParams::default()
            };
            let e = p.validate().unwrap_err().to_string();
            assert!(e.contains("release_slide_mm"), "{e}");
        }
    }

    /// What a landing is not: a descent of less than 8 mm, a dwell above +8 mm, a dwell that
    /// does not hold still, a thumb, and a finger that rests on the keys and lands back there.
    #[test]
    fn landings_that_are_not_presses() {
        let dwell = |from: f64, to: f64, jitter: f64| {
            let mut hs: Vec<f64> = (0..30).map(|_| from).collect();
            hs.extend((1..=4).map(|i| from + (to - from) * f64::from(i) / 4.0));
            hs.extend((0..10).map(|i| to + jitter * if i % 2 == 0 { 1.0 } else { -1.0 }));
            hs.extend((0..10).map(|_| from));
            hs
        };
        let p = PressParams::default();
        assert_eq!(run(p, &dwell(12.0, 1.0, 0.3), "KeyK").len(), 2);
        assert!(
            run(p, &dwell(8.0, 1.0, 0.3), "KeyK").is_empty(),
            "7 mm stroke"
        );
        assert!(
            run(p, &dwell(20.0, 9.0, 0.3), "KeyK").is_empty(),
            "dwell at +9"
        );
        assert!(
            run(p, &dwell(12.0, 1.0, 1.5), "KeyK").is_empty(),
            "3 mm jitter"
        );
        // A thumb on Space, its own median rule off (which takes this dwell at +1 mm after a
        // hover as a press: `a_thumb_that_comes_back_to_rest_on_space_does_not_type`).
        let layout = Layout::builtin("ansi-104").unwrap();
        let (u, v) = layout.key("Space").unwrap().center();
        let mut det = PressDetector::new(PressParams { thumb: None, ..p }).unwrap();
        let mut out = Vec::new();
        for (i, &h) in dwell(12.0, 1.0, 0.3).iter().enumerate() {
            let s = TipSample {
                finger: Finger::new(Hand::Right, 1),
                pos_mm: [u, v],
                height_mm: h,
                left_px: [f64::NAN; 2],
                reference_mm: 0.0,
                valid: true,
            };
            det.update(i, i as f64 * 1000.0 / 60.0, &[s], &layout, &mut out);
        }
        assert!(out.is_empty(), "thumb: {out:?}");
        // Resting at +0.5 mm, a 10 mm lift, back to +0.5: the rest level is where it lands.
        let mut rest: Vec<f64> = (0..30)
            .map(|i| 0.5 + 0.2 * (f64::from(i) * 1.3).sin())
            .collect();
        rest.extend([3.0, 7.0, 10.5, 10.5, 7.0, 3.0]);
        rest.extend(std::iter::repeat_n(0.5, 20));
        assert!(run(p, &rest, "KeyK").is_empty(), "back to rest");
    }

    /// numpad, 2026-12-18 (sixth session): the right index finger presses `1` with its tip
    /// hidden; the knuckle the pair sees comes down from +21 mm and dwells at +5.8 mm for five
    /// frames, seen at (9.6, 50.6) mm from the numpad's corner — inside `4`, 6.6 mm short of
    /// the edge of `1` (the real heights and position of that press). A landing at the default
    /// `max_height_mm`, none at the main block's +3 mm; looked up 10 mm toward the typist it
    /// is `1`, unshifted it would be `4`. The same position pressed below the key tops is `4`:
    /// a press seen at depth is its pad.
    #[test]
    fn a_steep_press_seen_from_close_lands_higher() {
        let h = [
            9.10, 9.12, 11.71, 21.02, 16.83, 11.94, 9.19, 6.06, 5.82, 5.89, 5.74, 5.86, 8.45,
            11.48, 14.19, 13.64, 11.77,
        ];
        let layout = Layout::builtin("ansi-104").unwrap();
        // (9.6, 50.6) from the numpad's corner is 3.0 mm below the centre of `4`.
        let (u4, v4) = layout.key("Numpad4").unwrap().center();
        let pos = [u4 + 0.1, v4 + 3.0];
        let codes = |ev: &[KeyEvent]| {
            ev.iter()
                .map(|e| (e.kind, e.code.clone()))
                .collect::<Vec<_>>()
        };
        let pr = |c: &str| {
            vec![
                (EventKind::Press, c.to_string()),
                (EventKind::Release, c.to_string()),
            ]
        };
        let ev = run_at(PressParams::default(), &h, pos);
        assert_eq!(codes(&ev), pr("Numpad1"), "{ev:?}");
        let unshifted = PressParams {
            landing: Some(Landing {
                pad_offset_mm: 0.0,
                ..Landing::default()
            }),
            ..PressParams::default()
        };
        assert_eq!(codes(&run_at(unshifted, &h, pos)), pr("Numpad4"));
        let main_block = PressParams {
            landing: Some(Landing {
                max_height_mm: 3.0,
                ..Landing::default()
            }),
            ..PressParams::default()
        };
        assert!(run_at(main_block, &h, pos).is_empty());
        let deep: Vec<f64> = h.iter().map(|&x| x - 12.0).collect();
        assert_eq!(
            codes(&run_at(PressParams::default(), &deep, pos)),
            pr("Numpad4")
        );
    }

    /// resting-hands-s66, 2026-12-18 (ninth session): the left thumb rests on the space bar
    /// (true height 0), but the tracker has its name on the right thumb's tip, 14 mm to the
    /// right, which reads +4.7…+6.0 mm; then the name moves to the left thumb's own tip,
    /// which reads −2.1…−4.1 mm (the real readings and positions). By heights alone that is a
    /// stroke of 10 mm to 4 mm below the key tops, and it typed Space; the 14 mm jump in one
    /// frame (840 mm/s) starts the history afresh, and the resting tip never comes down.
    #[test]
    fn a_name_moved_to_another_tip_is_no_stroke() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let [su, sv] = centre(&layout, "Space");
        let (right, own) = ([su - 2.4, sv - 5.6], [su - 14.6, sv + 0.5]);
        let mut samples: Vec<([f64; 2], f64)> = [4.35, 4.43, 4.33, 4.74, 5.15, 6.04]
            .iter()
            .map(|&h| (right, h))
            .collect();
        samples.extend([-2.09, -4.0, -4.14, -4.0, -3.9, -3.9, -4.0].map(|h| (own, h)));
        let run = |params: PressParams| {
            let mut det = PressDetector::new(params).unwrap();
            let mut out = Vec::new();
            for (i, &(pos, h)) in samples.iter().enumerate() {
                let s = sample(Finger::new(Hand::Left, 1), pos, h);
                det.update(i, i as f64 * 1000.0 / 60.0, &[s], &layout, &mut out);
            }
            out
        };
        let ev = run(PressParams::default());
        assert!(ev.is_empty(), "{ev:?}");
        let anywhere = run(PressParams {
            max_speed_mm_s: None,
            ..PressParams::default()
        });
        assert_eq!(
            anywhere.first().map(|e| (e.kind, e.code.as_str())),
            Some((EventKind::Press, "Space")),
            "{anywhere:?}"
        );
        // A press that slides 10 mm a frame sideways on its way down still types.
        let layout_k = centre(&layout, "KeyK");
        let mut det = PressDetector::new(PressParams::default()).unwrap();
        let mut out = Vec::new();
        let hs = [
            20.0, 15.0, 10.0, 5.0, 1.0, -2.0, -4.0, -4.0, -4.0, -1.0, 5.0,
        ];
        for (i, &h) in hs.iter().enumerate() {
            let slide = 10.0 * (i.min(5) as f64 - 5.0);
            let s = sample(
                Finger::new(Hand::Right, 3),
                [layout_k[0] + slide, layout_k[1]],
                h,
            );
            det.update(i, i as f64 * 1000.0 / 60.0, &[s], &layout, &mut out);
        }
        assert_eq!(
            out.first().map(|e| (e.kind, e.code.as_str())),
            Some((EventKind::Press, "KeyK")),
            "{out:?}"
        );
    }

    /// fast-typist-s34, 2026-12-18 (ninth session): the right middle finger presses `k`
    /// with a fairly straight finger; its top reads +0.3…+0.9 mm through the press (a landing
    /// above the key tops), seen first below +1 mm 1.2 mm left of and 0.35 mm beyond the
    /// centre of `K` (the real heights and contact point). Shifted by the landing's 10 mm it would fall on `M`, the index
    /// finger's key, while the point seen lies on `K`, the middle finger's own: it is `K`.
    /// The same landing by the index finger is `M`, its own key under the shifted point.
    #[test]
    fn a_landing_stays_on_its_fingers_key_when_the_shift_leaves_it() {
        let h = [
            13.83, 13.52, 13.5, 6.56, 3.18, 0.58, 0.32, 0.71, 0.88, 2.65, 2.13, 4.60, 7.99, 12.0,
            14.05, 14.17,
        ];
        let layout = Layout::builtin("ansi-104").unwrap();
        let [ku, kv] = centre(&layout, "KeyK");
        let pos = [ku - 1.2, kv - 0.35];
        let shifted = layout.key_at(pos[0], pos[1] + Landing::default().pad_offset_mm);
        assert_eq!(shifted.map(|k| k.code.as_str()), Some("KeyM"));
        let press_by = |finger: Finger| {
            run_finger(PressParams::default(), finger, &h, pos)
                .into_iter()
                .filter(|e| e.kind == EventKind::Press)
                .map(|e| e.code)
                .collect::<Vec<_>>()
        };
        assert_eq!(press_by(Finger::new(Hand::Right, 3)), ["KeyK"]);
        assert_eq!(press_by(Finger::new(Hand::Right, 2)), ["KeyM"]);
    }

    /// numpad (default length, the twenty-fourth session): the right middle finger's floor was
    /// set by an `8` it pressed with its pad nearly in view, and its `2` then reads 0 mm in pad
    /// heights through the dwell (its trace, frames 211–231), 6.5 mm over the key tops as
    /// measured, seen 16 mm short of the key's centre (`5`'s lower half). As measured it
    /// dwells above the key tops: a knuckle, shifted toward the typist onto `2`. With no
    /// reference the same readings are the pad's own, on `5`.
    #[test]
    fn a_landing_measured_above_the_key_tops_is_a_knuckle_whatever_its_reference() {
        let layout = Layout::builtin("numpad").unwrap();
        let h = [
            15.82, 18.30, 18.43, 18.76, 17.64, 16.85, 11.96, 6.41, 3.56, 0.44, -0.21, 0.03, -0.04,
            0.06, 0.04, -0.03, -0.17, 2.15, 4.20, 7.10, 11.14,
        ];
        let press_with = |reference_mm: f64| {
            let mut det = PressDetector::new(PressParams::default()).unwrap();
            let mut out = Vec::new();
            for (i, &h) in h.iter().enumerate() {
                let s = TipSample {
                    reference_mm,
                    ..sample(Finger::new(Hand::Right, 3), [26.8, 50.4], h)
                };
                det.update(i, i as f64 * 1000.0 / 60.0, &[s], &layout, &mut out);
            }
            out.into_iter()
                .filter(|e| e.kind == EventKind::Press)
                .map(|e| e.code)
                .collect::<Vec<_>>()
        };
        assert_eq!(press_with(6.45), ["Numpad2"]);
        assert_eq!(press_with(0.0), ["Numpad5"]);
    }

    /// dim-light-s92 (its trace, frames 52–62): the left index finger comes down onto `r` in
    /// view, its reference 1.6 mm. With a still time of two samples the landing fires on the
    /// key top at −1.0 mm (+0.6 as measured): the pad's own point, not a knuckle's, so `r` and
    /// not `f` below it.
    #[test]
    fn a_pad_landing_on_the_key_top_is_not_taken_for_a_knuckle() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let h = [
            10.66, 10.55, 10.21, 10.66, 6.48, 0.76, -1.02, -4.55, -4.0, -3.86, -5.9, 2.0, 12.0,
        ];
        let params = PressParams {
            landing: Some(Landing {
                still_ms: 15.0,
                ..Landing::default()
            }),
            ..PressParams::default()
        };
        let mut det = PressDetector::new(params).unwrap();
        let mut out = Vec::new();
        for (i, &h) in h.iter().enumerate() {
            let s = TipSample {
                reference_mm: 1.65,
                ..sample(Finger::new(Hand::Left, 2), [95.6, 57.8], h)
            };
            det.update(i, i as f64 * 1000.0 / 60.0, &[s], &layout, &mut out);
        }
        let presses: Vec<_> = out.iter().filter(|e| e.kind == EventKind::Press).collect();
        assert_eq!(presses.len(), 1, "{out:?}");
        assert_eq!(presses[0].code, "KeyR", "{out:?}");
        assert_eq!(presses[0].frame, 6, "{out:?}");
    }

    /// dim-light, 2026-12-18: the left middle finger presses `e` and holds it; for three
    /// frames the tracker names its tip the ring finger's (the middle finger unobserved, its
    /// key still held). One press, not two.
    #[test]
    fn a_held_key_is_not_pressed_again_by_another_finger() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let (u, v) = layout.key("KeyE").unwrap().center();
        let (middle, ring) = (Finger::new(Hand::Left, 3), Finger::new(Hand::Left, 4));
        let sample = |finger, h| TipSample {
            finger,
            pos_mm: [u, v],
            height_mm: h,
            left_px: [f64::NAN; 2],
            reference_mm: 0.0,
            valid: true,
        };
        let mut det = PressDetector::new(PressParams::default()).unwrap();
        let mut out = Vec::new();
        let frames: Vec<Vec<TipSample>> = [13.0, 13.0, 8.0, 5.0, -0.2, -4.1, -5.9, -6.0]
            .iter()
            .map(|&h| vec![sample(middle, h), sample(ring, 13.0)])
            .chain([-7.1, -7.6, -8.3].iter().map(|&h| vec![sample(ring, h)]))
            .chain(std::iter::once(vec![
                sample(middle, 14.5),
                sample(ring, 13.0),
            ]))
            .collect();
        for (i, f) in frames.iter().enumerate() {
            det.update(i, i as f64 * 1000.0 / 60.0, f, &layout, &mut out);
        }
        let presses: Vec<_> = out.iter().filter(|e| e.kind == EventKind::Press).collect();
        assert_eq!(presses.len(), 1, "{out:?}");
        assert_eq!(
            (presses[0].finger.as_str(), presses[0].code.as_str()),
            ("L3", "KeyE")
        );
    }

    #[test]
    fn noise_around_the_threshold_does_not_chatter() {
        // Hysteresis: down after −1.6, −1.4 (two samples below −1 mm, 8 mm of stroke); values
        // between −1.3 and −0.45 (all below the −0.4 release) keep the key down.
        let ev = run(
            PressParams::default(),
            &[
                8.0, 4.0, 0.0, -1.6, -1.4, -0.6, -0.9, -0.5, -1.3, -0.45, 3.0,
            ],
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
    fn a_thumb_tap_is_judged_by_where_a_thumb_reads_on_the_paper() {
        // printed-keyboard-s84's Space as read (frames 68–87): the right thumb comes down
        // from +14 mm and reads +0.96…+1.23 for the seven frames it is on the paper (true
        // 0 mm): the top of its silhouette is its side, above the pad.
        let heights = [
            14.26, 14.13, 13.67, 13.40, 14.03, 12.70, 12.50, 12.53, 10.21, 6.38, 1.98, 1.02, 1.23,
            0.99, 1.00, 0.96, 1.15, 1.06, 3.19, 10.14,
        ];
        let layout = Layout::builtin("ansi-104").unwrap();
        let thumb = Finger::new(Hand::Right, 1);
        let space = centre(&layout, "Space");
        let presses = |params: PressParams, finger: Finger| -> Vec<(usize, String)> {
            presses_at(&run_finger(params, finger, &heights, space))
        };
        // Its contact height is 1 mm higher than a finger's: on the paper from the first
        // reading below 2 mm (+1.98, index 10), pressed at the next (`confirm_ms`).
        assert_eq!(
            presses(PressParams::printed(), thumb),
            [(11, "Space".to_string())]
        );
        // Without the lift, the first reading below 1 mm is +0.99 (index 13), three frames
        // after the thumb reached the paper: over the tap window it came down at 20 mm/s by
        // then, half a tap's speed.
        let mut no_lift = PressParams::printed();
        if let KeyboardKind::Printed { thumb_lift_mm, .. } = &mut no_lift.keyboard {
            *thumb_lift_mm = 0.0;
        }
        assert!(presses(no_lift, thumb).is_empty());
        // The lift is the thumb's: to the tap rule, another finger reading the same has not
        // touched the paper (it types only by its dwell, the landing rule, switched off here).
        let no_landing = PressParams {
            landing: None,
            ..PressParams::printed()
        };
        assert!(presses(no_landing, Finger::new(Hand::Right, 2)).is_empty());
        assert_eq!(presses(no_landing, thumb), [(11, "Space".to_string())]);
    }

    /// printed-keyboard-s65's Space as read: the right thumb hovers at +10.6…+10.9 mm, is
    /// lost between the views for the seven frames of its descent, and is seen again on the
    /// paper (true 0 mm from frame 63 to 69).
    const UNSEEN_TAP: [Option<f64>; 19] = [
        Some(10.89),
        Some(10.93),
        Some(10.95),
        Some(10.63),
        None,
        None,
        None,
        None,
        None,
        None,
        None,
        Some(0.07),
        Some(-3.01),
        Some(0.0),
        Some(0.0),
        Some(-0.17),
        Some(0.22),
        Some(-0.01),
        Some(0.24),
    ];

    #[test]
    fn a_tap_is_judged_where_the_pad_reaches_the_paper() {
        // The tap's speed is the descent into the contact (10.6 mm in 133 ms across the
        // gap, 80 mm/s), not the speed on the paper a few samples on: its second sample on
        // the paper, which confirms it, has come down 0.07 mm in 33 ms.
        let layout = Layout::builtin("ansi-104").unwrap();
        let space = centre(&layout, "Space");
        let thumb = Finger::new(Hand::Right, 1);
        let track: Vec<_> = UNSEEN_TAP.iter().map(|h| h.map(|h| (h, space))).collect();
        let ev = run_track(PressParams::printed(), thumb, &track);
        let presses: Vec<_> = ev.iter().filter(|e| e.kind == EventKind::Press).collect();
        assert_eq!(presses.len(), 1, "{ev:?}");
        assert_eq!(presses[0].code, "Space");
        // Lost for longer than a tap takes (as long as 200 ms), the finger's descent is not
        // seen, and nothing is typed.
        let mut long = track.clone();
        for _ in 0..6 {
            long.insert(5, None);
        }
        assert!(run_track(PressParams::printed(), thumb, &long).is_empty());
        // Nor by a finger that settles onto the paper slowly across the same gap.
        let slow: Vec<_> = track
            .iter()
            .enumerate()
            .map(|(i, t)| t.map(|(h, q)| (if i < 4 { 0.9 + h / 10.0 } else { h }, q)))
            .collect();
        assert!(run_track(PressParams::printed(), thumb, &slow).is_empty());
    }

    /// printed-keyboard's right middle finger as read, frames 98–165: it hovers over its home
    /// key `k` at +10.4 mm (where its rest is taken), presses `i` (−4.5), comes back over `k`
    /// at +12.8 and presses it seen at its knuckle, coming down to +6.0…+8.3 (true 0 mm,
    /// frames 153–159).
    const PRINTED_HOME_K: [(f64, [f64; 2]); 68] = [
        (9.25, [174.66, 47.21]),
        (10.56, [175.47, 46.32]),
        (9.74, [175.45, 46.22]),
        (10.15, [175.25, 44.79]),
        (10.77, [174.48, 41.21]),
        (11.23, [173.83, 37.35]),
        (10.67, [173.28, 34.8]),
        (10.17, [173.6, 34.8]),
        (10.02, [173.62, 34.88]),
        (10.25, [173.58, 34.76]),
        (10.27, [173.57, 34.74]),
        (10.4, [174.38, 34.66]),
        (9.93, [173.63, 34.98]),
        (10.19, [173.59, 34.81]),
        (10.49, [173.53, 34.6]),
        (10.48, [174.36, 34.61]),
        (10.25, [173.57, 34.77]),
        (10.38, [173.55, 34.65]),
        (10.45, [173.54, 34.66]),
        (10.71, [173.86, 35.17]),
        (10.88, [174.18, 37.34]),
        (11.5, [175.5, 40.17]),
        (11.38, [174.9, 42.94]),
        (10.08, [175.43, 45.38]),
        (10.35, [174.6, 43.97]),
        (9.6, [174.05, 39.75]),
        (9.05, [171.17, 33.93]),
        (9.31, [169.97, 29.0]),
        (8.56, [169.34, 26.79]),
        (9.51, [168.8, 25.77]),
        (7.11, [168.66, 25.36]),
        (2.26, [168.94, 25.16]),
        (-4.45, [168.78, 25.66]),
        (-0.51, [168.91, 25.77]),
        (0.0, [168.87, 25.7]),
        (0.05, [169.02, 25.73]),
        (-0.11, [168.93, 25.76]),
        (0.34, [168.84, 25.37]),
        (0.32, [168.92, 25.51]),
        (0.1, [169.01, 25.66]),
        (0.14, [168.85, 25.52]),
        (0.64, [168.81, 25.47]),
        (5.12, [168.1, 25.62]),
        (10.53, [168.79, 25.44]),
        (11.43, [168.85, 26.21]),
        (12.04, [169.92, 27.5]),
        (11.58, [169.42, 31.35]),
        (12.12, [170.47, 35.38]),
        (12.32, [170.76, 39.93]),
        (12.54, [172.9, 43.68]),
        (12.78, [173.7, 46.58]),
        (13.12, [173.72, 47.5]),
        (11.11, [173.86, 47.34]),
        (8.33, [173.04, 45.95]),
        (6.67, [173.55, 44.03]),
        (6.46, [174.24, 43.92]),
        (6.35, [174.26, 44.03]),
        (6.05, [173.13, 44.25]),
        (6.23, [174.28, 44.15]),
        (7.07, [174.13, 43.55]),
        (7.89, [173.98, 43.0]),
        (7.96, [173.4, 43.12]),
        (10.11, [173.38, 45.05]),
        (14.4, [173.42, 45.82]),
        (13.96, [173.56, 46.82]),
        (13.96, [173.89, 46.59]),
        (12.65, [173.85, 46.76]),
        (13.33, [173.68, 46.04]),
    ];

    #[test]
    fn a_finger_comes_back_to_press_the_key_it_rested_on() {
        // The `k` lands where the finger last sat still, within 9.5 mm of its rest, which is
        // what an uncurl over the home key does too; but the finger has pressed `i` since it
        // rested there and its dwell lies below that rest, so it came back to press. Its
        // knuckle comes down 6.8 mm: the printed keyboard's 6, not 7 (nor the 5 of a curled
        // reach, off here: the finger sat still on `i` after pressing it, and `k` lies nearer
        // the typist, which is also a reach).
        let finger = Finger::new(Hand::Right, 3);
        let track: Vec<_> = PRINTED_HOME_K.iter().map(|&s| Some(s)).collect();
        let codes =
            |params: PressParams| press_codes(&run_track_on("printable", params, finger, &track));
        assert_eq!(codes(PressParams::printed()), ["KeyI", "KeyK"]);
        let with = |k: KnuckleLanding| {
            let mut p = PressParams::printed();
            p.landing = p.landing.map(|l| Landing {
                knuckle: Some(k),
                ..l
            });
            p
        };
        let k = PressParams::printed().landing.unwrap().knuckle.unwrap();
        assert_eq!(
            codes(with(KnuckleLanding {
                stroke_mm: 7.0,
                reach: None,
                ..k
            })),
            ["KeyI"]
        );
        // Read 4.2 mm higher from the release of `i` on, the same descent dwells above the
        // rest (+10.4): a hover, held off by the away guard.
        let hover: Vec<_> = PRINTED_HOME_K
            .iter()
            .enumerate()
            .map(|(i, &(h, q))| Some((if i >= 43 { h + 4.2 } else { h }, q)))
            .collect();
        assert_eq!(
            press_codes(&run_track_on(
                "printable",
                PressParams::printed(),
                finger,
                &hover
            )),
            ["KeyI"]
        );
        let no_away = with(KnuckleLanding { away_mm: 0.0, ..k });
        assert_eq!(
            press_codes(&run_track_on("printable", no_away, finger, &hover)),
            ["KeyI", "KeyK"]
        );
    }

    /// printed-keyboard-s108's left middle finger as read, frames 126–175: it curls from `d`
    /// to `c` (a knuckle landing at +14.9 mm, true 0 from frame 137), then uncurls back over
    /// `d` and hovers there at +11.6 (true +12).
    const UNCURL_TO_HOVER: [Option<(f64, [f64; 2])>; 50] = [
        Some((11.83, [81.28, 47.04])),
        Some((11.81, [81.22, 47.16])),
        Some((12.46, [81.74, 48.21])),
        Some((18.03, [83.91, 47.75])),
        Some((24.01, [87.05, 48.71])),
        None,
        Some((23.94, [91.54, 56.95])),
        Some((23.38, [92.19, 58.16])),
        None,
        Some((19.03, [93.19, 55.96])),
        Some((16.22, [93.56, 54.57])),
        Some((15.45, [93.6, 54.3])),
        Some((14.92, [93.57, 54.62])),
        Some((14.82, [93.57, 54.63])),
        Some((14.9, [93.57, 54.6])),
        Some((14.85, [93.57, 54.59])),
        Some((17.01, [93.34, 54.5])),
        None,
        Some((23.47, [91.76, 57.79])),
        Some((24.16, [92.05, 57.15])),
        None,
        None,
        Some((22.22, [86.72, 48.61])),
        Some((17.68, [83.87, 47.74])),
        Some((13.39, [82.44, 47.33])),
        Some((11.6, [81.3, 46.86])),
        Some((11.92, [81.12, 46.63])),
        Some((11.87, [81.28, 46.67])),
        Some((11.87, [81.07, 46.77])),
        None,
        Some((11.85, [81.12, 46.8])),
        Some((11.79, [81.12, 46.8])),
        Some((11.74, [81.12, 46.82])),
        Some((11.77, [81.24, 46.82])),
        Some((11.6, [81.1, 47.03])),
        None,
        Some((11.72, [81.12, 46.89])),
        Some((11.67, [81.12, 46.87])),
        Some((11.58, [81.03, 47.09])),
        Some((11.59, [81.18, 46.95])),
        Some((11.58, [81.15, 46.98])),
        Some((11.58, [81.11, 47.04])),
        Some((11.45, [81.03, 47.08])),
        Some((11.58, [81.07, 47.02])),
        Some((11.57, [81.01, 47.02])),
        Some((11.53, [81.11, 47.02])),
        Some((11.55, [81.22, 46.98])),
        Some((11.55, [81.11, 47.13])),
        Some((11.47, [81.11, 47.06])),
        Some((11.5, [81.27, 47.01])),
    ];

    #[test]
    fn a_landing_shows_when_the_finger_comes_down_not_later() {
        let finger = Finger::new(Hand::Left, 3);
        let codes = |params: PressParams| {
            press_codes(&run_track_on("printable", params, finger, &UNCURL_TO_HOVER))
        };
        assert_eq!(codes(PressParams::printed()), ["KeyC"]);
        // Without the limit the hover over `d` "lands" 19 frames into its dwell, once the
        // window has let go of the readings above +17.7 mm.
        let mut late = PressParams::printed();
        late.landing = late.landing.map(|l| Landing {
            knuckle: l.knuckle.map(|k| KnuckleLanding {
                late_ms: 1000.0,
                ..k
            }),
            ..l
        });
        assert_eq!(codes(late), ["KeyC", "KeyD"]);
    }

    #[test]
    fn a_lost_finger_releases_its_key() {
        let layout = Layout::builtin("ansi-104").unwrap();
        let (u, v) = layout.key("KeyK").unwrap().center();
        let finger = Finger::new(Hand::Right, 3);
        let mut det = PressDetector::new(PressParams::default()).unwrap();
        let mut out = Vec::new();
        for (i, h) in [5.0, 0.0, -3.0, -3.5].iter().enumerate() {
            det.update(
                i,
                i as f64 * 16.0,
                &[TipSample {
                    finger,
                    pos_mm: [u, v],
                    height_mm: *h,
                    left_px: [f64::NAN; 2],
                    reference_mm: 0.0,
                    valid: true,
                }],
                &layout,
                &mut out,
            );
        }
        for i in 4..10 {
            det.update(i, i as f64 * 16.0, &[], &layout, &mut out);
        }
        assert_eq!(out.len(), 2);
        assert_eq!((out[1].kind, out[1].frame), (EventKind::Release, 7)); // missing frames 4,5,6 allowed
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
        for bad in [f64::NAN, 0.0, f64::INFINITY] {
            let p = PressParams {
                settle_ms: Some(bad),
                ..PressParams::default()
            };
            assert!(
                matches!(
                    p.validate(),
                    Err(TypingError::InvalidParam {
                        name: "settle_ms",
                        ..
                    })
                ),
                "{bad}"
            );
        }
        for bad in [f64::NAN, -1.0, 501.0] {
            let p = PressParams {
                handover_ms: bad,
                ..PressParams::default()
            };
            assert!(
                matches!(
                    p.validate(),
                    Err(TypingError::InvalidParam {
                        name: "handover_ms",
                        ..
                    })
                ),
                "{bad}"
            );
        }
        // A thumb's contact must stay below the release height (1 + 2 < 3 fails).
        for bad in [f64::NAN, -0.5, 2.0] {
            let mut p = PressParams::printed();
            if let KeyboardKind::Printed { thumb_lift_mm, .. } = &mut p.keyboard {
                *thumb_lift_mm = bad;
            }
            assert!(
                matches!(
                    p.validate(),
                    Err(TypingError::InvalidParam {
                        name: "thumb_lift_mm",
                        ..
                    })
                ),
                "{bad}"
            );
        }
        assert!(PressParams::printed().validate().is_ok());
    }

    struct Veto;
    impl PressVerifier for Veto {
        fn probability(&mut self, _: &Candidate, _: Option<&VerifierView<'_>>) -> f64 {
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
                    left_px: [f64::NAN; 2],
                    reference_mm: 0.0,
                    valid: true,
                }],
                &layout,
                &mut out,
            );
        }
        assert!(out.is_empty());
    }
}
