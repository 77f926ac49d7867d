//! End to end: the simulator renders short seeded clips, the recogniser types them, the scorer
//! compares with the truth.
//!
//! Tolerances. `quickstart` (seed 1), 3 s: eleven presses (Shift+T, h, e, Space, q, u, i, c,
//! k, Space). The recogniser measured F1 0.952 on it until 2026-12-24, missing the `c` whose
//! fingertip is hidden under its own middle joint in both views; since the shoulder tips and
//! the knuckle landings it finds all eleven (F1 1.0, CER 0). The assertions want every press
//! found (recall 1) and allow one false press (F1 ≥ 0.95: eleven of twelve give 0.957) and one
//! wrong character (CER ≤ 0.1 of ten). Registration is checked against the true keyboard
//! pose: the layout's corners within 2 mm (a tenth of a key; measured 0.9 mm since the gaps
//! between rows are sampled on the key tops and the score is no longer weighted by the
//! fraction seen, 2.1 mm before).

use nalgebra::{Matrix3, Vector3};
use stereotype_sim::recording::{self, WriteOptions};
use stereotype_sim::{Scenario, Simulator};
use stereotype_typing::KeyEvent;
use stereotype_typing::recognizer::{Recognizer, RecognizerParams};
use stereotype_typing::score::{Truth, score};
use stereotype_typing::source::{FrameSource, RecordingSource, StereoFrame};
use stereotype_typing::text::TextBuilder;
use stereotype_typing::tips::ScoreSmoothing;

struct Run {
    score: stereotype_typing::score::TypingScore,
    text: String,
    truth: String,
    /// Largest distance of a layout corner from its true position (mm).
    corner_error_mm: f64,
}

/// Renders `seconds` of a built-in scenario, types it and scores it.
fn run_clip(scenario: &str, seconds: f64) -> Run {
    let dir = render(scenario, seconds);
    recognise(dir.path(), RecognizerParams::default()).0
}

/// Renders `seconds` of a built-in scenario into a temporary recording folder.
fn render(scenario: &str, seconds: f64) -> tempfile::TempDir {
    let mut sc = Scenario::builtin(scenario).unwrap();
    sc.seconds = seconds;
    render_scenario(&sc)
}

/// Renders a scenario into a temporary recording folder.
fn render_scenario(sc: &Scenario) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let sim = Simulator::new(sc, None).unwrap();
    recording::write(&sim, dir.path(), &WriteOptions::default(), &mut |_, _| {}).unwrap();
    dir
}

/// Types the recording in `dir` with `params` and scores it; also returns the events.
fn recognise(dir: &std::path::Path, params: RecognizerParams) -> (Run, Vec<KeyEvent>) {
    let (run, events, _) = recognise_shifted(dir, params, None);
    (run, events)
}

/// The true keyboard pose of the recording in `dir` (rotation, translation: truth.json is in
/// the unrectified left camera) and the rig's left rectifying rotation.
fn true_pose(
    dir: &std::path::Path,
    rig: &stereotype_calib::Rig,
) -> (Matrix3<f64>, Vector3<f64>, Matrix3<f64>) {
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let k = &t["keyboard"]["cam_from_keyboard"];
    let r = Matrix3::from_fn(|i, j| k["R"][i][j].as_f64().unwrap());
    let tt = Vector3::from_fn(|i, _| k["t_mm"][i].as_f64().unwrap());
    (r, tt, rig.rectification.unwrap().r1)
}

/// Largest distance (mm) of a layout corner, where `rec` has the keyboard now, from where the
/// recording in `dir` has it.
fn corner_error(
    dir: &std::path::Path,
    rig: &stereotype_calib::Rig,
    layout: &stereotype_layout::Layout,
    rec: &Recognizer,
) -> f64 {
    let (r, tt, r1) = true_pose(dir, rig);
    let pose = rec.registration().unwrap().pose;
    let b = layout.bounds();
    [
        (b.u, b.v),
        (b.u + b.w, b.v),
        (b.u, b.v + b.h),
        (b.u + b.w, b.v + b.h),
    ]
    .iter()
    .map(|&(u, v)| {
        let ours = pose.to_camera(u, v, 0.0).coords;
        let true_p = r1 * (r * Vector3::new(u, v, 0.0) + tt);
        (ours - true_p).norm()
    })
    .fold(0.0, f64::max)
}

/// Moves an image `dx` pixels to the right (the columns uncovered repeat the first one).
fn shift_right(img: &mut stereotype_core::Image<stereotype_core::Rgb8>, dx: usize) {
    for y in 0..img.height() {
        let row = img.row_mut(y);
        let first = row[0];
        row.copy_within(0..row.len() - dx, dx);
        row[..dx].fill(first);
    }
}

/// [`recognise`], with both views of every frame from `shift.0` on moved `shift.1` pixels to
/// the right; also returns the error (mm) of the final pose at the layout's centre against
/// the true pose moved as the images were (see `a_keyboard_that_moves_is_followed`).
fn recognise_shifted(
    dir: &std::path::Path,
    params: RecognizerParams,
    shift: Option<(usize, usize)>,
) -> (Run, Vec<KeyEvent>, f64) {
    let rig = stereotype_calib::read_rig(dir.join("rig.yaml")).unwrap();
    let layout = stereotype_layout::Layout::load(dir.join("layout.json")).unwrap();
    let mut src = RecordingSource::open(dir).unwrap();
    let mut rec = Recognizer::new(&rig, src.size(), layout.clone(), params).unwrap();
    let mut frame = StereoFrame::default();
    let mut events = Vec::new();
    while src.next_frame(&mut frame).unwrap() {
        if let Some((from, dx)) = shift
            && frame.index >= from
        {
            shift_right(&mut frame.left, dx);
            shift_right(&mut frame.right, dx);
        }
        events.extend_from_slice(rec.process(&frame).unwrap());
    }
    let mut text = TextBuilder::default();
    for e in &events {
        text.apply(e, &layout);
    }
    let truth = Truth::read(dir.join("truth.json")).unwrap();
    let score = score(&events, text.text(), &truth, 80.0);

    let corner_error_mm = corner_error(dir, &rig, &layout, &rec);
    let (r, tt, r1) = true_pose(dir, &rig);
    let pose = rec.registration().unwrap().pose;
    let b = layout.bounds();
    // The centre, against the true one moved by the image shift: `dx` pixels at the centre's
    // depth is `dx·Z/f` mm along the camera's x axis.
    let (cu, cv) = (b.u + b.w / 2.0, b.v + b.h / 2.0);
    let mut true_c = r1 * (r * Vector3::new(cu, cv, 0.0) + tt);
    if let Some((_, dx)) = shift {
        true_c.x += dx as f64 * true_c.z / rec.rectifier().geometry().f;
    }
    let centre_error_mm = (pose.to_camera(cu, cv, 0.0).coords - true_c).norm();
    let run = Run {
        score,
        text: text.text().to_string(),
        truth: truth.text,
        corner_error_mm,
    };
    (run, events, centre_error_mm)
}

#[test]
fn quickstart_clip_is_typed() {
    let r = run_clip("quickstart", 3.0);
    let s = &r.score;
    assert!(
        s.recall >= 1.0,
        "{s:?} typed {:?} truth {:?}",
        r.text,
        r.truth
    );
    assert!(s.f1 >= 0.95, "{s:?} typed {:?} truth {:?}", r.text, r.truth);
    assert!(s.cer <= 0.1, "{s:?} typed {:?} truth {:?}", r.text, r.truth);
    assert!(
        r.corner_error_mm < 2.0,
        "corner error {} mm",
        r.corner_error_mm
    );
}

/// A keyboard that slides on the desk is followed. From frame 60 (1 s) of the 3-s quickstart
/// clip on, both views move 12 pixels to the right: the keyboard (and the hands) move about
/// 10.5 mm along the camera's x axis at its 450-mm depth (f = 512 px), half a key. Kept where
/// the first frame put it, the layout's centre then lies that far from where it is and the
/// key lookups after the move go wrong (measured: key accuracy 0.80, two of the ten matched
/// presses typed a key over); followed, the centre must lie as close to where the keyboard
/// moved as registration puts it (2 mm, as `quickstart_clip_is_typed`; measured 0.6 mm), and
/// no key may be wrong. Without
/// any move the pose is never changed (checked in `quickstart_clip_is_typed`, whose presses
/// are all right).
#[test]
fn a_keyboard_that_moves_is_followed() {
    let dir = render("quickstart", 3.0);
    let shift = Some((60, 12));
    let fixed = RecognizerParams {
        drift: None,
        ..RecognizerParams::default()
    };
    let (kept, _, kept_err) = recognise_shifted(dir.path(), fixed, shift);
    let (followed, _, err) = recognise_shifted(dir.path(), RecognizerParams::default(), shift);
    assert!(
        kept_err > 8.0,
        "kept pose {kept_err} mm from the moved keyboard"
    );
    assert!(err < 2.0, "followed pose {err} mm from the moved keyboard");
    let (k, f) = (&kept.score, &followed.score);
    assert!(f.key_accuracy >= 1.0, "{f:?} typed {:?}", followed.text);
    assert!(k.key_accuracy < 1.0, "{k:?} typed {:?}", kept.text);
}

/// `resting-hands`: the fingers that do not type rest on the home row. Before a press needed
/// a stroke (and while floors were learned at rest) 3 s of it gave 257 false presses per 100
/// keys, i.e. every resting finger typed. 2 s of it hold five true presses (r, e, s, t,
/// Space). Measured now: all five found, and one false press: the left middle finger,
/// unseen while it lifts from `d`, reappears for one frame under the ring finger's name at
/// −2.8 mm (true +1.4) after a two-frame gap, which counts as 50 ms below the keys (counting
/// a sample after a gap as one frame removes it here, but loses this clip's true `s`, whose
/// tip also comes back after a gap, and changes nothing on 40 other simulated clips: not
/// done). The right thumb is never seen on its own: it rests against the left one, and their
/// joint silhouette's top moves onto it as it presses, reading 4.7 mm below the recent high
/// for one frame and 3.0 the next, which the stroke counted down to the run's lowest sample
/// takes (the fourteenth session; before, the Space was missed). Until 2026-12-24 the Space counted as found, with a wrong key: the
/// right ring finger resting on `l` read 3 mm lower while the thumb moved and typed `l` in
/// its time, which the 3.5-mm stroke (`PressParams::min_stroke_mm`) no longer lets through.
/// The assertion: at most one false press, every press found and typed right.
#[test]
fn resting_fingers_do_not_type() {
    let r = run_clip("resting-hands", 2.0);
    let s = &r.score;
    assert!(
        s.predicted - s.matched <= 1 && s.matched >= s.truth && s.key_accuracy >= 1.0,
        "{s:?} typed {:?} truth {:?}",
        r.text,
        r.truth
    );
}

/// `numpad`: a small keypad seen from 300 mm, half hidden by the typing hand in the first
/// frame. The key plane must be found among the grey pixels (the hand is as big as the pad)
/// and the layout placed within 2.5 mm (measured 1.7 mm; while the score was weighted by the
/// fraction of its samples seen, that weight slid the placement 3.8 mm along the columns away
/// from the hand, a fifth of a key).
#[test]
fn numpad_is_registered() {
    let r = run_clip("numpad", 0.1);
    assert!(
        r.corner_error_mm < 2.5,
        "corner error {} mm",
        r.corner_error_mm
    );
}

/// `dim-light`: a quarter of the light with the exposure pushed, luma noise σ ≈ 4.4 grey levels,
/// above [`ScoreSmoothing::Auto`]'s 3.8, so the default smooths the skin score from the first
/// frame on (its events equal those of `On`). Measured on these 3 s: at first (2026-12-18) 9
/// of 11 presses and 1 false press smoothed (F1 0.86), 6 and none without (F1 0.71); since the
/// tracker's pull toward the home keys, 10 and none smoothed (F1 0.95), 10 and 1 false (a
/// doubled Space) without (F1 0.91). The assertion holds that smoothing finds at least as many
/// presses and scores a higher F1.
#[test]
fn noisy_light_is_smoothed() {
    let dir = render("dim-light", 3.0);
    let with = |smoothing| {
        let mut p = RecognizerParams::default();
        p.tips.smoothing = smoothing;
        recognise(dir.path(), p)
    };
    let (auto, auto_events) = recognise(dir.path(), RecognizerParams::default());
    let (on, on_events) = with(ScoreSmoothing::On);
    let (off, _) = with(ScoreSmoothing::Off);
    assert!(
        auto_events == on_events,
        "auto {:?} on {:?}",
        auto.text,
        on.text
    );
    let (a, o) = (&auto.score, &off.score);
    assert!(
        a.matched >= o.matched && a.f1 > o.f1,
        "smoothed {a:?} typed {:?}; not smoothed {o:?} typed {:?}; truth {:?}",
        auto.text,
        off.text,
        auto.truth
    );
}

/// The camera moves between two frames: `quickstart` for 1.5 s (typing "The "), then the rig
/// 30 mm nearer the keyboard, turned 4° about the vertical and 3° steeper (the same rig, so
/// the same rig.yaml), typing "jumps". After the move the placement's score falls from 0.40
/// to below 0 and nothing within the drift search's reach scores like the keyboard; two
/// checks (the second 3 frames after the first) call it lost, and the next frame registers it
/// again. Measured: registered again 19 frames after the move, the layout's corners then
/// 1.2 mm from the moved keyboard's, and "jumps" typed whole (CER 0; the `j`, pressed while
/// the pose was still the old one, typed 11 frames late, so it scores as a miss and a false
/// press: F1 0.8). With the keyboard held fixed, the old pose types nothing after the move.
/// The assertions: one re-registration within 30 frames, corners within 2 mm (as the first
/// registration's), at least four of the five presses typed right and at most one character
/// wrong; with the pose held, at most one press typed right.
#[test]
fn a_camera_that_moves_is_registered_again() {
    let mut first = Scenario::builtin("quickstart").unwrap();
    first.seconds = 1.5;
    let mut second = first.clone();
    second.seed = 5;
    second.rig.distance_mm -= 30.0;
    second.rig.yaw_deg = 4.0;
    second.rig.tilt_deg += 3.0;
    second.typist.text = "jumps over".into();
    second.typist.start_delay_s = 0.2;
    let (a, b) = (render_scenario(&first), render_scenario(&second));
    assert_eq!(
        std::fs::read(a.path().join("rig.yaml")).unwrap(),
        std::fs::read(b.path().join("rig.yaml")).unwrap()
    );
    // A verifier threshold that is no probability is refused, naming the field.
    for bad in [-0.1, 1.5, f64::NAN] {
        let rig = stereotype_calib::read_rig(a.path().join("rig.yaml")).unwrap();
        let layout = stereotype_layout::Layout::load(a.path().join("layout.json")).unwrap();
        let params = RecognizerParams {
            verifier_threshold: bad,
            ..RecognizerParams::default()
        };
        match Recognizer::new(&rig, stereotype_core::Size::new(640, 480), layout, params) {
            Ok(_) => panic!("verifier_threshold {bad} accepted"),
            Err(e) => assert!(e.to_string().contains("verifier_threshold"), "{e}"),
        }
    }
    let run = |params: RecognizerParams| {
        let rig = stereotype_calib::read_rig(a.path().join("rig.yaml")).unwrap();
        let layout = stereotype_layout::Layout::load(a.path().join("layout.json")).unwrap();
        let mut rec = Recognizer::new(
            &rig,
            stereotype_core::Size::new(640, 480),
            layout.clone(),
            params,
        )
        .unwrap();
        let mut frame = StereoFrame::default();
        let mut after = Vec::new();
        let (mut frames, mut t0) = (0, 0);
        let mut registered_at = None;
        for (part, dir) in [a.path(), b.path()].into_iter().enumerate() {
            let mut src = RecordingSource::open(dir).unwrap();
            let start = (frames, t0);
            while src.next_frame(&mut frame).unwrap() {
                let (i, t) = (frame.index, frame.t_ns);
                frame.index += start.0;
                frame.t_ns += start.1;
                let ev = rec.process(&frame).unwrap();
                if part == 1 {
                    // Back on the second clip's own clock, for its truth.
                    after.extend(ev.iter().map(|e| {
                        let mut e = e.clone();
                        e.frame = i;
                        e.t_ms = t as f64 / 1e6;
                        e
                    }));
                    if rec.keyboard_registrations() == 2 && registered_at.is_none() {
                        registered_at = Some(i);
                    }
                }
                frames = frame.index + 1;
                t0 = frame.t_ns + 16_666_667;
            }
        }
        let mut text = TextBuilder::default();
        for e in after.iter().filter(|e| e.frame > 0) {
            text.apply(e, &layout);
        }
        let truth = Truth::read(b.path().join("truth.json")).unwrap();
        let s = score(&after, text.text(), &truth, 80.0);
        let corners = corner_error(b.path(), &rig, &layout, &rec);
        (
            s,
            text.text().to_string(),
            rec.keyboard_registrations(),
            registered_at,
            corners,
        )
    };
    let (s, text, n, at, err) = run(RecognizerParams::default());
    assert_eq!(n, 2, "registrations; typed {text:?}");
    assert!(at.is_some_and(|f| f <= 30), "registered again at {at:?}");
    assert!(err < 2.0, "corners {err} mm from the moved keyboard");
    let right = (s.matched as f64 * s.key_accuracy).round() as usize;
    assert!(right + 1 >= s.truth && s.cer <= 0.2, "{s:?} typed {text:?}");
    let held = RecognizerParams {
        drift: None,
        ..RecognizerParams::default()
    };
    let (s, text, n, _, _) = run(held);
    assert_eq!(n, 1);
    let right = (s.matched as f64 * s.key_accuracy).round() as usize;
    assert!(right <= 1, "{s:?} typed {text:?} with the pose held");
}

/// The share of the recogniser's fingertip samples on the recording in `dir` that lie
/// nearer another finger's true fingertip than 12 mm from their own (a finger's name on
/// another finger's tip), and the run's score.
fn wrong_names(dir: &std::path::Path, params: RecognizerParams) -> (f64, Run) {
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let true_tips = |frame: usize| -> Vec<(String, [f64; 2])> {
        truth["frames"][frame]["fingertips"]
            .as_array()
            .unwrap()
            .iter()
            .map(|t| {
                let p = &t["kb_mm"];
                (
                    t["finger"].as_str().unwrap().to_string(),
                    [p[0].as_f64().unwrap(), p[1].as_f64().unwrap()],
                )
            })
            .collect()
    };
    let rig = stereotype_calib::read_rig(dir.join("rig.yaml")).unwrap();
    let layout = stereotype_layout::Layout::load(dir.join("layout.json")).unwrap();
    let mut src = RecordingSource::open(dir).unwrap();
    let mut rec = Recognizer::new(&rig, src.size(), layout.clone(), params).unwrap();
    let mut frame = StereoFrame::default();
    let mut events = Vec::new();
    let (mut seen, mut wrong) = (0usize, 0usize);
    while src.next_frame(&mut frame).unwrap() {
        events.extend_from_slice(rec.process(&frame).unwrap());
        let tips = true_tips(frame.index);
        for s in rec.report().samples.iter().filter(|s| s.valid) {
            let d = |p: [f64; 2]| (p[0] - s.pos_mm[0]).hypot(p[1] - s.pos_mm[1]);
            let own = tips
                .iter()
                .find(|(f, _)| *f == s.finger.to_string())
                .map(|t| d(t.1))
                .unwrap();
            let nearest = tips.iter().map(|t| d(t.1)).fold(f64::INFINITY, f64::min);
            seen += 1;
            if own > 12.0 && nearest < own {
                wrong += 1;
            }
        }
    }
    let mut text = TextBuilder::default();
    for e in &events {
        text.apply(e, &layout);
    }
    let t = Truth::read(dir.join("truth.json")).unwrap();
    let score = score(&events, text.text(), &t, 80.0);
    let run = Run {
        score,
        text: text.text().to_string(),
        truth: t.text,
        corner_error_mm: f64::NAN,
    };
    (wrong as f64 / seen.max(1) as f64, run)
}

/// `fast-typist`, 3 s: the right hand jumps between Shift, `p` and the home row by about one
/// finger pitch a frame, and tracks that follow each finger alone hand the names on by one
/// finger. Measured on this clip (2026-12-25): with the hand's motion followed
/// ([`stereotype_typing::motion`]) 2.1 % of the fingertip samples carry another finger's
/// name, without it 12.7 % (F1 0.875 and CER 0.125 both: the presses lost here are hidden
/// tips, not names). The assertions: at most 4 % wrong names followed, at least 8 % alone
/// (the check can fail both ways), and no lower F1 followed.
#[test]
fn a_hand_that_jumps_keeps_its_finger_names() {
    let dir = render("fast-typist", 3.0);
    let (followed, f) = wrong_names(dir.path(), RecognizerParams::default());
    let alone_params = RecognizerParams {
        motion: None,
        ..RecognizerParams::default()
    };
    let (alone, a) = wrong_names(dir.path(), alone_params);
    assert!(
        followed <= 0.04,
        "followed: {:.1} % wrong names, {:?} typed {:?}",
        followed * 100.0,
        f.score,
        f.text
    );
    assert!(alone >= 0.08, "alone: {:.1} % wrong names", alone * 100.0);
    assert!(
        f.score.f1 >= a.score.f1,
        "followed {:?} typed {:?}; alone {:?} typed {:?}",
        f.score,
        f.text,
        a.score,
        a.text
    );
}
