//! End to end: the simulator renders a short seeded clip, the recogniser types it, the scorer
//! compares with the truth.
//!
//! Tolerances. The clip is the first 1.7 s of `quickstart` (seed 1): Shift+T, h, e, Space, q —
//! six presses. On the full 4 s quickstart clip the recogniser measured (2026-12-13) F1 0.966
//! with one missed press in 15; the assertions allow one missed or extra press here (F1 ≥ 0.9
//! with six true presses means at most one error) and one wrong character (CER ≤ 0.2 of five). Registration is
//! checked against the true keyboard pose: the layout's corners within 4 mm (a fifth of a key,
//! so every key lookup lands in the right key).

use nalgebra::{Matrix3, Vector3};
use stereotype_sim::recording::{self, WriteOptions};
use stereotype_sim::{Scenario, Simulator};
use stereotype_typing::recognizer::{Recognizer, RecognizerParams};
use stereotype_typing::score::{Truth, score};
use stereotype_typing::source::{FrameSource, RecordingSource, StereoFrame};
use stereotype_typing::text::TextBuilder;

#[test]
fn quickstart_clip_is_typed() {
    let dir = tempfile::tempdir().unwrap();
    let mut sc = Scenario::builtin("quickstart").unwrap();
    sc.seconds = 1.7;
    let sim = Simulator::new(&sc, None).unwrap();
    recording::write(&sim, dir.path(), &WriteOptions::default(), &mut |_, _| {}).unwrap();

    let rig = stereotype_calib::read_rig(dir.path().join("rig.yaml")).unwrap();
    let layout = stereotype_layout::Layout::load(dir.path().join("layout.json")).unwrap();
    let mut src = RecordingSource::open(dir.path()).unwrap();
    let mut rec = Recognizer::new(
        &rig,
        src.size(),
        layout.clone(),
        RecognizerParams::default(),
    )
    .unwrap();
    let mut frame = StereoFrame::default();
    let mut events = Vec::new();
    while src.next_frame(&mut frame).unwrap() {
        events.extend_from_slice(rec.process(&frame).unwrap());
    }
    let mut text = TextBuilder::default();
    for e in &events {
        text.apply(e, &layout);
    }
    let truth = Truth::read(dir.path().join("truth.json")).unwrap();
    let s = score(&events, text.text(), &truth, 80.0);
    assert!(
        s.f1 >= 0.9,
        "{s:?} typed {:?} truth {:?}",
        text.text(),
        truth.text
    );
    assert!(
        s.cer <= 0.2,
        "{s:?} typed {:?} truth {:?}",
        text.text(),
        truth.text
    );

    // Registration against the true pose (truth.json is in the unrectified left camera).
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth.json")).unwrap())
            .unwrap();
    let k = &t["keyboard"]["cam_from_keyboard"];
    let r = Matrix3::from_fn(|i, j| k["R"][i][j].as_f64().unwrap());
    let tt = Vector3::from_fn(|i, _| k["t_mm"][i].as_f64().unwrap());
    let r1 = rig.rectification.unwrap().r1;
    let pose = rec.registration().unwrap().pose;
    let b = layout.bounds();
    for (u, v) in [
        (b.u, b.v),
        (b.u + b.w, b.v),
        (b.u, b.v + b.h),
        (b.u + b.w, b.v + b.h),
    ] {
        let ours = pose.to_camera(u, v, 0.0).coords;
        let true_p = r1 * (r * Vector3::new(u, v, 0.0) + tt);
        assert!(
            (ours - true_p).norm() < 4.0,
            "corner ({u}, {v}): {ours} vs {true_p}"
        );
    }
}
