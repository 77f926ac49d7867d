//! End to end: the simulator renders short seeded clips, the recogniser types them, the scorer
//! compares with the truth.
//!
//! Tolerances. `quickstart` (seed 1), 3 s: eleven presses (Shift+T, h, e, Space, q, u, i, c,
//! k, Space). The recogniser measured F1 0.952 on it until 2026-12-24, missing the `c` whose
//! fingertip is hidden under its own middle joint in both views; since the shoulder tips and
//! the knuckle landings it finds all eleven (F1 1.0, CER 0). The assertions want every press
//! found (recall 1) and allow one false press (F1 ≥ 0.95: eleven of twelve give 0.957) and one
//! wrong character (CER ≤ 0.1 of ten). Registration is checked
//! against the true keyboard pose: the layout's corners within 4 mm (a fifth of a key, so
//! every key lookup lands in the right key).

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
    let dir = tempfile::tempdir().unwrap();
    let mut sc = Scenario::builtin(scenario).unwrap();
    sc.seconds = seconds;
    let sim = Simulator::new(&sc, None).unwrap();
    recording::write(&sim, dir.path(), &WriteOptions::default(), &mut |_, _| {}).unwrap();
    dir
}

/// Types the recording in `dir` with `params` and scores it; also returns the events.
fn recognise(dir: &std::path::Path, params: RecognizerParams) -> (Run, Vec<KeyEvent>) {
    let rig = stereotype_calib::read_rig(dir.join("rig.yaml")).unwrap();
    let layout = stereotype_layout::Layout::load(dir.join("layout.json")).unwrap();
    let mut src = RecordingSource::open(dir).unwrap();
    let mut rec = Recognizer::new(&rig, src.size(), layout.clone(), params).unwrap();
    let mut frame = StereoFrame::default();
    let mut events = Vec::new();
    while src.next_frame(&mut frame).unwrap() {
        events.extend_from_slice(rec.process(&frame).unwrap());
    }
    let mut text = TextBuilder::default();
    for e in &events {
        text.apply(e, &layout);
    }
    let truth = Truth::read(dir.join("truth.json")).unwrap();
    let score = score(&events, text.text(), &truth, 80.0);

    // Registration against the true pose (truth.json is in the unrectified left camera).
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth.json")).unwrap()).unwrap();
    let k = &t["keyboard"]["cam_from_keyboard"];
    let r = Matrix3::from_fn(|i, j| k["R"][i][j].as_f64().unwrap());
    let tt = Vector3::from_fn(|i, _| k["t_mm"][i].as_f64().unwrap());
    let r1 = rig.rectification.unwrap().r1;
    let pose = rec.registration().unwrap().pose;
    let b = layout.bounds();
    let corner_error_mm = [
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
    .fold(0.0, f64::max);
    let run = Run {
        score,
        text: text.text().to_string(),
        truth: truth.text,
        corner_error_mm,
    };
    (run, events)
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
        r.corner_error_mm < 4.0,
        "corner error {} mm",
        r.corner_error_mm
    );
}

/// `resting-hands`: the fingers that do not type rest on the home row. Before a press needed
/// a stroke (and while floors were learned at rest) 3 s of it gave 257 false presses per 100
/// keys, i.e. every resting finger typed. 2 s of it hold five true presses (r, e, s, t,
/// Space); this code measured all five found and three false presses (the right thumb's
/// unsteady tip landing on Space, a finger landing on its rest key after a press, one
/// depth glitch). The assertion holds that: no miss, at most three false presses.
#[test]
fn resting_fingers_do_not_type() {
    let r = run_clip("resting-hands", 2.0);
    let s = &r.score;
    assert!(
        s.predicted - s.matched <= 3 && s.truth == s.matched,
        "{s:?} typed {:?} truth {:?}",
        r.text,
        r.truth
    );
}

/// `numpad`: a small keypad seen from 300 mm, half hidden by the typing hand in the first
/// frame. The key plane must be found among the grey pixels (the hand is as big as the pad)
/// and the layout placed within 4 mm (a fifth of a key).
#[test]
fn numpad_is_registered() {
    let r = run_clip("numpad", 0.1);
    assert!(
        r.corner_error_mm < 4.0,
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
