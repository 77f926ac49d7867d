//! The learned-landmark fingertip source on a rendered clip, against the simulator's truth;
//! and the depth-only fallback when the model files are missing.
//!
//! Tolerances (measured 2026-12-18 on `quickstart`, seed 1, the first frames; see
//! docs/algorithms/typing.md "Fingertips from learned landmarks"). The tip landmarks are
//! ≈3 px (median) from the truth's fingertip pixels in each view (`stereotype eval hands`);
//! laterally that is 3 px × Z/f ≈ 3 mm at 450 mm, in depth it is the two views' error
//! difference times Z²/(f·B) ≈ 7.5 mm/px, so independent 3-px errors would give ≈30 mm; the
//! two views' errors are largely shared (the views are nearly the same picture): measured,
//! the median 3D error is 11 mm (30 frames), which is ~1.5 px of disparity error. The
//! asserted bounds are the measured figures with a margin (see the assertions).
//! `LANDMARK_TEST_FRAMES=N` runs N frames instead of 6 and prints the figures.

use nalgebra::Vector3;
use stereotype_layout::Finger;
use stereotype_sim::recording::{self, WriteOptions};
use stereotype_sim::{Scenario, Simulator};
use stereotype_typing::landmarks::HandSource;
use stereotype_typing::recognizer::{Recognizer, RecognizerParams};
use stereotype_typing::source::{FrameSource, RecordingSource, StereoFrame};

/// Frames of the clip run through the landmark mode (after frame 0, from frame `SKIP`).
const FRAMES: usize = 6;
/// First landmark frame (0.3 s in).
const SKIP: usize = 18;

fn frames_env() -> usize {
    std::env::var("LANDMARK_TEST_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(FRAMES)
}

#[test]
fn landmark_tips_agree_with_simulator_truth() {
    let models = stereotype_detect::hands::models::default_dir();
    let present = stereotype_detect::hands::models::missing(&models).is_empty();
    let what = format!(
        "the hand models in {} (scripts/fetch-models.sh)",
        models.display()
    );
    if !stereotype_testkit::prerequisite(present, &what).unwrap() {
        return;
    }
    let n = frames_env();
    let dir = tempfile::tempdir().unwrap();
    let mut sc = Scenario::builtin("quickstart").unwrap();
    // Frame 0 registers the keyboard; the landmark frames start at SKIP, once both hands are
    // in the picture (the clip starts with the hands arriving).
    sc.seconds = (SKIP + n) as f64 / sc.rig.fps;
    let sim = Simulator::new(&sc, None).unwrap();
    recording::write(&sim, dir.path(), &WriteOptions::default(), &mut |_, _| {}).unwrap();
    let rig = stereotype_calib::read_rig(dir.path().join("rig.yaml")).unwrap();
    let layout = stereotype_layout::Layout::load(dir.path().join("layout.json")).unwrap();
    let mut src = RecordingSource::open(dir.path()).unwrap();
    let params = RecognizerParams {
        hands: HandSource::Landmarks,
        ..RecognizerParams::default()
    };
    let mut rec = Recognizer::new(&rig, src.size(), layout, params)
        .unwrap()
        .with_hand_models(&models);
    assert_eq!(rec.hand_source(), HandSource::Landmarks);
    assert!(rec.hand_warning().is_none());
    let r1 = rig.rectification.unwrap().r1;

    let mut frame = StereoFrame::default();
    let (mut errors, mut height_errors) = (Vec::new(), Vec::new());
    let (mut tips, mut same_finger) = (0usize, 0usize);
    while src.next_frame(&mut frame).unwrap() {
        if frame.index > 0 && frame.index < SKIP {
            continue;
        }
        rec.process(&frame).unwrap();
        if frame.index == 0 {
            continue;
        }
        // The simulator's camera faces the typist; the pose must say so.
        assert!(rec.landmark_tips().unwrap().faces_user());
        let truth = sim.truth(frame.index);
        if std::env::var_os("LANDMARK_TEST_DEBUG").is_some() {
            let (l, r) = rec.landmark_tips().unwrap().hands();
            let show = |h: &[stereotype_detect::hands::Hand]| {
                h.iter()
                    .map(|h| {
                        (
                            h.landmarks[8][0].round(),
                            h.landmarks[8][1].round(),
                            h.right_score,
                        )
                    })
                    .collect::<Vec<_>>()
            };
            println!(
                "frame {}: roi {:?} left {:?} right {:?}",
                frame.index,
                rec.rectifier().roi(),
                show(l),
                show(r)
            );
        }
        for m in &rec.report().landmark_tips {
            tips += 1;
            // Truth centres in the rectified left frame.
            let dist = |f: Finger| {
                let t = truth.fingertips.iter().find(|t| t.finger == f).unwrap();
                let c = r1 * Vector3::from(t.cam_mm);
                ((m.tip.center.coords - c).norm(), t.height_mm)
            };
            let nearest = Finger::ALL
                .iter()
                .min_by(|a, b| dist(**a).0.total_cmp(&dist(**b).0))
                .copied()
                .unwrap();
            if nearest == m.finger {
                same_finger += 1;
            }
            let (e, h) = dist(m.finger);
            errors.push(e);
            height_errors.push(m.tip.height_mm - h);
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let mut abs_h: Vec<f64> = height_errors.iter().map(|h| h.abs()).collect();
    let bias_h = median(&mut height_errors.clone());
    let (e50, h50) = (median(&mut errors), median(&mut abs_h));
    let e90 = errors
        .get((errors.len() * 9) / 10)
        .copied()
        .unwrap_or(f64::NAN);
    let agree = same_finger as f64 / tips.max(1) as f64;
    println!(
        "{n} frames: {tips} landmark tips, identity agreement {agree:.3}, 3D error median \
         {e50:.1} mm p90 {e90:.1} mm, |height error| median {h50:.1} mm, height bias {bias_h:.1} mm"
    );
    // Measured on these 6 frames (18–23): 60 tips, identity agreement 0.983, 3D error median
    // 10.2 mm, p90 23.8 mm, |height error| median 7.6 mm (bias +1.7 mm); on frames 0–29: 155
    // tips (the second hand is found after a few frames), agreement 0.994, median 11.0 mm,
    // |height error| 8.5 mm. Bounds: 3 tips a frame, 90 %
    // agreement, median 3D error 20 mm (3 mm laterally plus the depth error of ~1.5 px of
    // disparity error at 7.5 mm/px).
    assert!(tips >= 3 * n, "{tips} tips in {n} frames");
    assert!(agree >= 0.9, "identity agreement {agree}");
    assert!(e50 < 20.0, "median 3D error {e50} mm");
}

/// Without the model files the recogniser runs on depth fingertips, and says why and how to
/// get the files.
#[test]
fn missing_models_fall_back_to_depth_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let mut sc = Scenario::builtin("quickstart").unwrap();
    sc.seconds = 2.0 / sc.rig.fps;
    let sim = Simulator::new(&sc, None).unwrap();
    let rec_dir = dir.path().join("rec");
    recording::write(&sim, &rec_dir, &WriteOptions::default(), &mut |_, _| {}).unwrap();
    let rig = stereotype_calib::read_rig(rec_dir.join("rig.yaml")).unwrap();
    let layout = stereotype_layout::Layout::load(rec_dir.join("layout.json")).unwrap();
    let mut src = RecordingSource::open(&rec_dir).unwrap();
    for hands in [HandSource::Landmarks, HandSource::Fused] {
        let params = RecognizerParams {
            hands,
            ..RecognizerParams::default()
        };
        // Not loaded at all: a warning too.
        let rec = Recognizer::new(&rig, src.size(), layout.clone(), params.clone()).unwrap();
        assert_eq!(rec.hand_source(), HandSource::Depth);
        assert!(rec.hand_warning().is_some());
        let mut rec = rec.with_hand_models(&dir.path().join("no-models"));
        assert_eq!(rec.hand_source(), HandSource::Depth);
        let w = rec.hand_warning().unwrap();
        assert!(w.contains("fetch-models.sh"), "{w}");
        assert!(w.contains("depth-only"), "{w}");
        // It still runs, on depth tips.
        let mut frame = StereoFrame::default();
        let mut src = RecordingSource::open(&rec_dir).unwrap();
        while src.next_frame(&mut frame).unwrap() {
            rec.process(&frame).unwrap();
            assert!(rec.report().landmark_tips.is_empty());
        }
        assert!(!rec.report().tips.is_empty(), "depth tips found");
    }
    // Depth mode never warns and never needs the files.
    let rec = Recognizer::new(&rig, src.size(), layout, RecognizerParams::default())
        .unwrap()
        .with_hand_models(&dir.path().join("no-models"));
    assert!(rec.hand_warning().is_none());
    let _ = src.next_frame(&mut StereoFrame::default());
}
