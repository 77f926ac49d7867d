//! The keystroke planner: text → timed key presses → fingertip trajectories.
//!
//! Each press is a stroke of one finger: reach above the key, descend, contact, press down the
//! key's travel, hold (60–150 ms by default), release, lift and return to rest. Strokes are
//! keyframes of the finger's displacement from its rest position; the palm follows the sum of
//! its fingers' displacements (×0.55), so the other fingers move along and the hand travels for
//! far keys. Between contact and bottom-out, and between release start and release, the finger
//! moves linearly, exactly as the key does, so the fingertip pad sits on the key top throughout.

use stereotype_layout::{Finger, Hand, Layout, home_code};

use crate::SimError;
use crate::hand::{HandModel, HandPose};
use crate::math::{V3, v3};
use crate::rng::Rng;
use crate::scenario::Scenario;

/// One physical key press (Shift and Backspace included).
#[derive(Clone, Debug, PartialEq)]
pub struct Press {
    /// W3C code.
    pub code: String,
    /// The key's label.
    pub label: String,
    /// The finger that pressed it.
    pub finger: Finger,
    /// Time the pad first touches the key top (s).
    pub t_contact: f64,
    /// Time the key reaches the bottom of its travel (s).
    pub t_bottom: f64,
    /// Time the key is back up and the pad leaves it (s).
    pub t_release: f64,
    /// Time the key starts to come back up (s).
    pub t_release_start: f64,
    /// Index of the key in the layout.
    pub key_index: usize,
}

impl Press {
    /// Share of the key travel at which the key registers: a typical switch actuates at 2 of
    /// its 4 mm.
    pub const ACTUATION: f64 = 0.5;

    /// Time the key has gone down [`Press::ACTUATION`] of its travel (s; the contact on
    /// paper, where there is no travel). The key goes down at a constant speed from the
    /// contact to the bottom ([`Plan::key_depth`]).
    #[must_use]
    pub fn t_actuation(&self) -> f64 {
        self.t_contact + Self::ACTUATION * (self.t_bottom - self.t_contact)
    }
}

#[derive(Clone, Copy, Debug)]
struct Kf {
    t: f64,
    /// Displacement from the rest target, keyboard frame (mm).
    d: V3,
    /// 1 = the finger follows its own target, 0 = it rides with the palm.
    a: f64,
    /// Move linearly to the next keyframe (else smoothstep).
    linear: bool,
}

fn smooth(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

fn sample(track: &[Kf], t: f64) -> (V3, f64) {
    match track.iter().position(|k| k.t > t) {
        None => track.last().map_or((V3::default(), 0.0), |k| (k.d, k.a)),
        Some(0) => (track[0].d, track[0].a),
        Some(i) => {
            let (p, q) = (&track[i - 1], &track[i]);
            let x = ((t - p.t) / (q.t - p.t).max(1e-9)).clamp(0.0, 1.0);
            let w = if p.linear { x } else { smooth(x) };
            (p.d.lerp(q.d, w), p.a + (q.a - p.a) * w)
        }
    }
}

/// The planned performance: presses, the text they type, and everything needed to pose the
/// hands at any instant.
#[derive(Clone, Debug)]
pub struct Plan {
    /// All presses in contact order.
    pub presses: Vec<Press>,
    /// The whole text as typed (after Shift and Backspace) if the clip is long enough; see
    /// `Simulator::typed_text` for the part inside a clip.
    pub text: String,
    /// Time the last key is released plus a short rest (s).
    pub duration: f64,
    tracks: [Vec<Kf>; 10],
    /// Extra palm displacement per hand (leaving the view).
    palm_tracks: [Vec<Kf>; 2],
    rest: [V3; 10],
    home_palm: [V3; 2],
    models: [HandModel; 2],
    travel: f64,
    key_depth_of: Vec<Vec<usize>>,
}

/// Timing constants of a stroke (seconds), scaled down for fast typists.
struct Timing {
    mv: f64,
    desc: f64,
    press: f64,
    rel: f64,
    lift: f64,
    ret: f64,
}

impl Plan {
    /// Plans the typing of `sc.typist.text` on `layout`.
    ///
    /// # Errors
    /// [`SimError::Untypable`] for a character the layout has no key for (or a Shift chord on
    /// a layout without Shift).
    pub fn new(sc: &Scenario, layout: &Layout, seed: u64) -> Result<Plan, SimError> {
        let ty = &sc.typist;
        let mut rng = Rng::new(seed ^ 0x7479_7069_7374);
        let scale = ty.hand_scale;
        let models = [
            HandModel::new(Hand::Left, scale),
            HandModel::new(Hand::Right, scale),
        ];
        let travel = if sc.keyboard.printed {
            0.0
        } else {
            sc.keyboard.travel_mm
        };
        let numpad = layout.is_numpad();
        let b = layout.bounds();
        // Rest targets: over the home keys, at hover height (or touching when resting).
        let mut rest = [V3::default(); 10];
        let mut home_palm = [V3::default(); 2];
        let hover = if ty.resting { 0.0 } else { ty.hover_mm };
        for (hi, hand) in [Hand::Left, Hand::Right].into_iter().enumerate() {
            let m = &models[hi];
            let mut sum_key = 0.0;
            let mut sum_base = 0.0;
            let mut n = 0.0;
            let mut row_v = b.v + 0.5 * b.h;
            for d in 2..=5u8 {
                let f = Finger::new(hand, d);
                if let Some(k) = layout.key(home_code(f, numpad)) {
                    sum_key += k.center().0;
                    sum_base += m.base(V3::default(), usize::from(d - 1)).x;
                    n += 1.0;
                    row_v = k.center().1;
                }
            }
            // A hand with no home keys (the left on a keypad) rests off to the side.
            let cx = if n > 0.0 {
                sum_key / n - sum_base / n
            } else {
                match hand {
                    Hand::Left => b.u - 120.0 * scale,
                    Hand::Right => b.u + b.w + 120.0 * scale,
                }
            };
            let palm = v3(cx, row_v + 52.0 * scale, -34.0 * scale);
            home_palm[hi] = palm;
            for d in 1..=5u8 {
                let f = Finger::new(hand, d);
                let r = m.tip_radius(usize::from(d - 1));
                let key = layout.key(home_code(f, numpad));
                let (u, v) = match key {
                    Some(k) if !f.is_thumb() => k.center(),
                    _ => {
                        // Thumbs rest on the near edge of the space bar (or beside the palm).
                        let base = m.base(palm, 0);
                        let v = layout
                            .key("Space")
                            .map_or(base.y - 20.0, |k| k.rect.v + 0.55 * k.rect.h);
                        (base.x + 12.0 * m_side(hand), v.min(base.y - 25.0))
                    }
                };
                rest[f.index()] = v3(u, v, -r - hover);
            }
        }
        let rest_of = |f: Finger| rest[f.index()];
        let mut tracks: [Vec<Kf>; 10] = Default::default();
        let mut palm_tracks: [Vec<Kf>; 2] = Default::default();
        let mut presses = Vec::new();
        let mut text = String::new();
        let interval = 60.0 / (ty.wpm * 5.0);
        let k = (interval / 0.24).clamp(0.45, 1.0);
        let tm = Timing {
            mv: 0.10 * k,
            desc: 0.06 * k,
            press: 0.018,
            rel: 0.025,
            lift: 0.05 * k,
            ret: 0.12 * k,
        };
        let mut free_at = [0.0f64; 10];
        let mut t = ty.start_delay_s.max(tm.mv + tm.desc);
        let mut space_left = false;
        let chars: Vec<char> = ty.text.chars().collect();

        // One stroke of `f` on key `ki` with contact at about `tc`; returns the press.
        let stroke = |f: Finger,
                      ki: usize,
                      tc: f64,
                      hold: f64,
                      rng: &mut Rng,
                      tracks: &mut [Vec<Kf>; 10],
                      free_at: &mut [f64; 10]|
         -> Press {
            let key = &layout.keys()[ki];
            let fi = f.index();
            // The finger leaves its previous key only once that key is released, and takes
            // at least half a move's time to get over the next one.
            let tc = tc.max(free_at[fi] + tm.desc + 0.5 * tm.mv);
            let r = models[usize::from(f.hand == Hand::Right)].tip_radius(usize::from(f.digit - 1));
            let (cu, cv) = key.center();
            let jitter = (key.rect.w.min(key.rect.h) * 0.12).min(3.0);
            let (u, v) = (
                cu + rng.range(-jitter, jitter),
                cv + rng.range(-jitter, jitter),
            );
            let contact = v3(u, v, -r) - rest_of(f);
            let bottom = contact + v3(0.0, 0.0, travel);
            let above = contact - v3(0.0, 0.0, hover.max(8.0));
            let tb = tc + if travel > 0.0 { tm.press } else { 0.0 };
            let tr0 = tc + hold.max(tb - tc + 0.01);
            let tr = tr0 + if travel > 0.0 { tm.rel } else { 0.0 };
            let tr_lift = tr + tm.lift;
            let tr_rest = tr_lift + tm.ret;
            let tr_ = &mut tracks[fi];
            // Merge with the previous stroke of this finger if it has not returned yet (its
            // lift and return go; its press and release stay).
            let start = tc - tm.desc - tm.mv;
            while tr_
                .last()
                .is_some_and(|k| k.t > start - 0.01 && k.t > free_at[fi])
            {
                tr_.pop();
            }
            if tr_.is_empty() || tr_.last().is_some_and(|k| k.a < 0.5) {
                tr_.push(Kf {
                    t: start,
                    d: V3::default(),
                    a: 0.0,
                    linear: false,
                });
            }
            tr_.push(Kf {
                t: tc - tm.desc,
                d: above,
                a: 1.0,
                linear: false,
            });
            tr_.push(Kf {
                t: tc,
                d: contact,
                a: 1.0,
                linear: true,
            });
            tr_.push(Kf {
                t: tb,
                d: bottom,
                a: 1.0,
                linear: false,
            });
            tr_.push(Kf {
                t: tr0,
                d: bottom,
                a: 1.0,
                linear: true,
            });
            tr_.push(Kf {
                t: tr,
                d: contact,
                a: 1.0,
                linear: false,
            });
            tr_.push(Kf {
                t: tr_lift,
                d: above,
                a: 1.0,
                linear: false,
            });
            tr_.push(Kf {
                t: tr_rest,
                d: V3::default(),
                a: 0.0,
                linear: false,
            });
            free_at[fi] = tr;
            Press {
                code: key.code.clone(),
                label: key.label.clone(),
                finger: f,
                t_contact: tc,
                t_bottom: tb,
                t_release_start: tr0,
                t_release: tr,
                key_index: ki,
            }
        };
        let key_index = |code: &str| layout.keys().iter().position(|k| k.code == code);
        let finger_of = |ki: usize, space_left: &mut bool| -> Finger {
            let key = &layout.keys()[ki];
            if key.code == "Space" {
                return match ty.space_thumb.as_str() {
                    "left" => Finger::new(Hand::Left, 1),
                    "alternate" => {
                        *space_left = !*space_left;
                        Finger::new(if *space_left { Hand::Left } else { Hand::Right }, 1)
                    }
                    _ => Finger::new(Hand::Right, 1),
                };
            }
            key.finger.unwrap_or_else(|| {
                // Keys outside the table: the hand on that side, index finger.
                let mid = b.u + 0.5 * b.w;
                Finger::new(
                    if key.center().0 < mid {
                        Hand::Left
                    } else {
                        Hand::Right
                    },
                    2,
                )
            })
        };
        for (ci, &c) in chars.iter().enumerate() {
            let Some((key, shift)) = layout.key_for_char(c) else {
                return Err(SimError::Untypable {
                    ch: c,
                    layout: layout.name.clone(),
                });
            };
            let ki = layout
                .keys()
                .iter()
                .position(|k| std::ptr::eq(k, key))
                .unwrap_or(0);
            let f = finger_of(ki, &mut space_left);
            // A typo: a neighbouring key, noticed, Backspace, then the right key.
            if ty.backspace_rate > 0.0
                && rng.uniform() < ty.backspace_rate
                && c != ' '
                && let (Some(wrong), Some(bs)) =
                    (neighbour(layout, ki, &mut rng), key_index("Backspace"))
            {
                let wf = finger_of(wrong, &mut space_left);
                let hold = rng.range(ty.hold_s[0], ty.hold_s[1]);
                let p = stroke(wf, wrong, t, hold, &mut rng, &mut tracks, &mut free_at);
                if let Some(ch) = layout.keys()[wrong].text(false) {
                    text.push(ch);
                }
                t = p.t_contact + interval * 2.5;
                presses.push(p);
                let bf = finger_of(bs, &mut space_left);
                let hold = rng.range(ty.hold_s[0], ty.hold_s[1]);
                let p = stroke(bf, bs, t, hold, &mut rng, &mut tracks, &mut free_at);
                text.pop();
                t = p.t_contact + interval * 1.5;
                presses.push(p);
            }
            let hold = rng.range(ty.hold_s[0], ty.hold_s[1]);
            if shift {
                let sc_code = if f.hand == Hand::Right {
                    "ShiftLeft"
                } else {
                    "ShiftRight"
                };
                let Some(si) = key_index(sc_code) else {
                    return Err(SimError::Untypable {
                        ch: c,
                        layout: layout.name.clone(),
                    });
                };
                let sf = Finger::new(f.hand.other(), 5);
                // Shift goes down first and comes up after the key.
                let ps = stroke(
                    sf,
                    si,
                    t - 0.07,
                    hold + 0.14,
                    &mut rng,
                    &mut tracks,
                    &mut free_at,
                );
                let tk = ps.t_contact + 0.07;
                presses.push(ps);
                let p = stroke(f, ki, tk, hold, &mut rng, &mut tracks, &mut free_at);
                t = p.t_contact;
                presses.push(p);
            } else {
                let p = stroke(f, ki, t, hold, &mut rng, &mut tracks, &mut free_at);
                t = p.t_contact;
                presses.push(p);
            }
            text.push(key.text(shift).unwrap_or(c));
            // Hover moves: an idle finger of the other hand dips toward a key and goes back.
            if rng.uniform() < ty.hover_rate {
                let hf = Finger::new(f.hand.other(), 2 + rng.index(4) as u8);
                let fi = hf.index();
                let t0 = (t + 0.02).max(free_at[fi] + 0.05);
                let dip = v3(
                    rng.range(-15.0, 15.0),
                    rng.range(-15.0, 10.0),
                    hover.max(8.0) * 0.6 - 4.0,
                );
                let dip = if ty.resting {
                    v3(dip.x, dip.y, -6.0)
                } else {
                    dip
                };
                push_excursion(&mut tracks[fi], t0, dip, 0.12, 0.12);
                free_at[fi] = t0 + 0.3;
            }
            // Desk taps: an index finger taps the desk in front of the keyboard.
            if rng.uniform() < ty.desk_tap_rate {
                let tf = Finger::new(f.hand.other(), 2);
                let fi = tf.index();
                let t0 = (t + 0.02).max(free_at[fi] + 0.05);
                let r = rest_of(tf);
                let desk_z = sc.keyboard.cap_height_mm + sc.keyboard.case_height_mm;
                let tgt = v3(
                    r.x,
                    b.v + b.h + 22.0,
                    desk_z - models[0].tip_radius(1) * 0.98,
                );
                push_excursion(&mut tracks[fi], t0, tgt - r, 0.15, 0.15);
                free_at[fi] = t0 + 0.4;
            }
            let mut step = interval * (1.0 + ty.jitter * rng.normal()).clamp(0.35, 3.0);
            // Hands leave the view between words and come back.
            if c == ' ' && rng.uniform() < ty.leave_rate && ci + 1 < chars.len() {
                let t0 = t + 0.25;
                for pt in &mut palm_tracks {
                    pt.push(Kf {
                        t: t0,
                        d: V3::default(),
                        a: 0.0,
                        linear: false,
                    });
                    pt.push(Kf {
                        t: t0 + 0.5,
                        d: v3(0.0, 320.0, -120.0),
                        a: 0.0,
                        linear: false,
                    });
                    pt.push(Kf {
                        t: t0 + 1.3,
                        d: v3(0.0, 320.0, -120.0),
                        a: 0.0,
                        linear: false,
                    });
                    pt.push(Kf {
                        t: t0 + 1.8,
                        d: V3::default(),
                        a: 0.0,
                        linear: false,
                    });
                }
                step += 2.2;
            }
            t += step;
        }
        let end = presses.iter().map(|p| p.t_release).fold(t, f64::max) + 0.3;
        presses.sort_by(|a, b| a.t_contact.total_cmp(&b.t_contact));
        let mut key_depth_of = vec![Vec::new(); layout.keys().len()];
        for (i, p) in presses.iter().enumerate() {
            key_depth_of[p.key_index].push(i);
        }
        Ok(Plan {
            presses,
            text,
            duration: end,
            tracks,
            palm_tracks,
            rest,
            home_palm,
            models,
            travel,
            key_depth_of,
        })
    }

    /// How far key `ki` is pressed down at time `t` (0 … travel, mm).
    #[must_use]
    pub fn key_depth(&self, ki: usize, t: f64) -> f64 {
        let mut d: f64 = 0.0;
        for &pi in self
            .key_depth_of
            .get(ki)
            .map(Vec::as_slice)
            .unwrap_or_default()
        {
            let p = &self.presses[pi];
            let x = if t <= p.t_contact || t >= p.t_release {
                0.0
            } else if t < p.t_bottom {
                (t - p.t_contact) / (p.t_bottom - p.t_contact).max(1e-9)
            } else if t <= p.t_release_start {
                1.0
            } else {
                (p.t_release - t) / (p.t_release - p.t_release_start).max(1e-9)
            };
            d = d.max(x * self.travel);
        }
        d
    }

    /// Both hands posed at time `t` (left first).
    #[must_use]
    pub fn hands(&self, t: f64) -> [HandPose; 2] {
        let mut disp = [(V3::default(), 0.0); 10];
        for (i, tr) in self.tracks.iter().enumerate() {
            disp[i] = sample(tr, t);
        }
        let pose = |hi: usize| {
            let mut off = V3::default();
            for d in 0..5 {
                let (dv, a) = disp[hi * 5 + d];
                off = off + v3(dv.x, dv.y, 0.0) * (0.55 * a);
            }
            let n = off.norm();
            if n > 70.0 {
                off = off * (70.0 / n);
            }
            let (extra, _) = sample(&self.palm_tracks[hi], t);
            off = off + extra;
            let m = &self.models[hi];
            let mut palm = self.home_palm[hi] + off;
            let mut targets = [V3::default(); 5];
            for (d, tg) in targets.iter_mut().enumerate() {
                let (dv, a) = disp[hi * 5 + d];
                *tg = self.rest[hi * 5 + d] + dv + off * (1.0 - a);
            }
            // A far key (Backspace for the little finger) is out of the finger's reach from
            // where the palm follows to: the hand slides on toward it by the finger's deficit.
            // Moving the palm by `s` moves a digit's base by `s` and its target by
            // `s·(1 − a)`, so the gap closes by `a·s`: exactly once the finger is on its way
            // down (`a = 1` from above the key to its release), partly while it is still
            // moving over (the finger stretches toward the rest). The shift is zero at the
            // edge of reach and grows with the deficit, so the hand moves as smoothly as the
            // finger does.
            for d in 0..5 {
                let a = disp[hi * 5 + d].1;
                if a < 0.05 {
                    continue;
                }
                let gap = targets[d] - m.base(palm, d);
                let (rho, dz) = (gap.x.hypot(gap.y), gap.z);
                let dist = rho.hypot(dz);
                let (near, far) = (
                    m.curled_reach(d) / REACH_FRACTION,
                    REACH_FRACTION * m.reach(d),
                );
                // Too far: slide toward the target; too near (the thumb under a palm that
                // still follows another finger): slide away, until the distance is `far` or
                // `near`.
                let want = if dist > far {
                    far
                } else if dist < near {
                    near
                } else {
                    continue;
                };
                if dz.abs() >= want || rho < 1e-9 {
                    continue;
                }
                let need = rho - (want * want - dz * dz).sqrt();
                let shift = v3(gap.x / rho, gap.y / rho, 0.0) * need;
                palm = palm + shift;
                for (e, tg) in targets.iter_mut().enumerate() {
                    *tg = *tg + shift * (1.0 - disp[hi * 5 + e].1);
                }
            }
            m.pose(palm, &targets)
        };
        [pose(0), pose(1)]
    }
}

/// The fraction of a digit's length it stretches to at most before the palm slides after it
/// (and the factor by which it keeps away from its fully curled reach).
const REACH_FRACTION: f64 = 0.96;

fn m_side(h: Hand) -> f64 {
    match h {
        Hand::Left => 1.0,
        Hand::Right => -1.0,
    }
}

/// An excursion of displacement `d`: out in `t_out`, back in `t_back` (no key is pressed).
fn push_excursion(track: &mut Vec<Kf>, t0: f64, d: V3, t_out: f64, t_back: f64) {
    while track.last().is_some_and(|k| k.t > t0) {
        track.pop();
    }
    track.push(Kf {
        t: t0,
        d: V3::default(),
        a: 0.0,
        linear: false,
    });
    track.push(Kf {
        t: t0 + t_out,
        d,
        a: 1.0,
        linear: false,
    });
    track.push(Kf {
        t: t0 + t_out + 0.04,
        d,
        a: 1.0,
        linear: false,
    });
    track.push(Kf {
        t: t0 + t_out + 0.04 + t_back,
        d: V3::default(),
        a: 0.0,
        linear: false,
    });
}

/// A printing key next to key `ki` (same row, one unit away), for typos.
fn neighbour(layout: &Layout, ki: usize, rng: &mut Rng) -> Option<usize> {
    let k = &layout.keys()[ki];
    let (u, v) = k.center();
    let cands: Vec<usize> = layout
        .keys()
        .iter()
        .enumerate()
        .filter(|(i, o)| {
            let (ou, ov) = o.center();
            *i != ki
                && (ov - v).abs() < 2.0
                && (ou - u).abs() < 25.0
                && o.text(false).is_some_and(|c| c.is_alphanumeric())
        })
        .map(|(i, _)| i)
        .collect();
    (!cands.is_empty()).then(|| cands[rng.index(cands.len())])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan(text: &str, rate: f64) -> (Plan, Layout) {
        let mut sc = Scenario::default();
        sc.typist.text = text.into();
        sc.typist.backspace_rate = rate;
        let l = Layout::builtin("ansi-tkl").unwrap();
        (Plan::new(&sc, &l, 7).unwrap(), l)
    }

    /// The middle of `pr`'s hold, and the pressing fingertip's centre and radius then.
    fn mid_hold_tip(p: &Plan, pr: &Press) -> (f64, V3, f64) {
        let tm = 0.5 * (pr.t_bottom + pr.t_release_start);
        let hands = p.hands(tm);
        let hi = usize::from(pr.finger.hand == Hand::Right);
        let d = usize::from(pr.finger.digit - 1);
        (tm, hands[hi].joints[d][3], hands[hi].tip_radius[d])
    }

    /// Shift chords use the opposite pinky and span the key; the typed text is the input.
    #[test]
    fn shift_chords_and_text() {
        let (p, _) = plan("Hi there", 0.0);
        assert_eq!(p.text, "Hi there");
        let shift = p
            .presses
            .iter()
            .find(|x| x.code.starts_with("Shift"))
            .unwrap();
        assert_eq!(shift.code, "ShiftLeft");
        assert_eq!(shift.finger.to_string(), "L5");
        let h = p.presses.iter().find(|x| x.code == "KeyH").unwrap();
        assert!(shift.t_contact < h.t_contact && shift.t_release > h.t_release);
        let sp = p.presses.iter().find(|x| x.code == "Space").unwrap();
        assert!(sp.finger.is_thumb());
    }

    /// With typos, Backspace presses appear and the final text is still the input.
    #[test]
    fn corrections_leave_the_right_text() {
        let (p, _) = plan("abcdefghijklmnop", 0.5);
        assert_eq!(p.text, "abcdefghijklmnop");
        assert!(p.presses.iter().any(|x| x.code == "Backspace"));
    }

    /// Every planned press is one the hands perform: mid-hold the pressing fingertip sits at
    /// the bottom of the key's travel on that key, to 1e-6 mm — for far keys (Backspace, the
    /// digits, `=` for the little finger), for a finger pressing twice in a row (the
    /// numpad's `7` then `1`, "ll", "ed"), and with typos corrected by Backspace.
    #[test]
    fn every_press_is_performed_on_its_key() {
        let cases = [
            (
                "ansi-104",
                "Sphinx of black quartz, judge my vow = 1+2-3 [0] 9\\ all deeded",
                0.3,
            ),
            ("numpad", "3.14159+2.71828-1.41421*7/0", 0.0),
        ];
        for (name, text, rate) in cases {
            let mut sc = Scenario::default();
            sc.typist.text = text.into();
            sc.typist.backspace_rate = rate;
            sc.typist.wpm = 90.0;
            if name == "numpad" {
                sc.typist.space_thumb = "right".into();
            }
            let l = Layout::builtin(name).unwrap();
            let p = Plan::new(&sc, &l, 11).unwrap();
            assert_eq!(p.text, text);
            assert!(rate == 0.0 || p.presses.iter().any(|x| x.code == "Backspace"));
            for pr in &p.presses {
                let (tm, tip, r) = mid_hold_tip(&p, pr);
                let k = l.key_at(tip.x, tip.y).map(|k| k.code.as_str());
                assert!(
                    (tip.z - (4.0 - r)).abs() < 1e-6 && k == Some(pr.code.as_str()),
                    "{name}: {} by {} at {tm:.3} s: tip {:.2} {:.2} {:.3} over {k:?}",
                    pr.code,
                    pr.finger,
                    tip.x,
                    tip.y,
                    tip.z + r,
                );
            }
        }
    }

    /// During a press the fingertip pad follows the key top: at bottom-out the tip centre is
    /// `travel − r` below the key-top plane, to 1e-6 mm (the IK is exact for reachable targets).
    #[test]
    fn pad_follows_the_key() {
        let (p, l) = plan("fj", 0.0);
        for pr in &p.presses {
            let (tm, tip, r) = mid_hold_tip(&p, pr);
            assert!((tip.z - (4.0 - r)).abs() < 1e-6, "{} {}", pr.code, tip.z);
            assert!((p.key_depth(pr.key_index, tm) - 4.0).abs() < 1e-12);
            let k = l.key_at(tip.x, tip.y).unwrap();
            assert_eq!(k.code, pr.code);
        }
    }
}
