//! The hand pipeline (palm detection → rotated crop → landmarks → tracking → stereo) on real
//! images.
//!
//! * `hand0.jpg` (one hand filling a 224×224 photo): the pipeline's landmarks, found through
//!   the palm detector and our rotated crop, must agree with the reference runtime's landmarks
//!   on the uncropped image (`reference.json`) to a mean of 4 px — the two inputs differ by the
//!   crop (rotation, scale 2.6 around the palm), so only model-level agreement is expected;
//!   4 px is ~3 % of the hand's 150-px span. Tracking on the same frame must then reproduce its own
//!   region's landmarks to 2 px mean (the tracked region differs from the palm region).
//! * The OAK-D first-person pairs (`hands/oakd_stereodemo/`): checked by eye on the overlays
//!   (`stereotype hands LEFT RIGHT --out …`): `pov_hands` shows two hands, both found in each
//!   view, matched across the views with a median row error under 4 px and triangulated
//!   at 0.2–1.0 m (a first-person view of hands held in front of the camera), the hand on the
//!   image's left labelled the left hand. `pov_controllers` shows two hands gripping VR
//!   controllers (fists, half hidden): by eye 2 hands, but neither model finds them (best palm
//!   score < 0.5 in the left view, landmark presence < 0.1 in the right); the test pins that
//!   count (0) so that a change in either direction is noticed.

mod common;

use stereotype_detect::hands::stereo::{RectifiedRig, StereoMatchParams, match_and_triangulate};
use stereotype_detect::hands::{HandParams, HandTracker, Handedness, rgb_from_gray};

type R = Result<(), Box<dyn std::error::Error>>;
/// Hands found in the left and right views, and the matched wrists' depths (mm).
type Found = (usize, usize, Vec<f64>);

fn tracker() -> Result<Option<HandTracker>, Box<dyn std::error::Error>> {
    let Some(dir) = common::models_dir()? else {
        return Ok(None);
    };
    Ok(Some(HandTracker::new(&dir, HandParams::default())?))
}

#[test]
fn hand0_pipeline_agrees_with_reference() -> R {
    let Some(data) = stereotype_testkit::data_dir("hands/mediapipe_reference")? else {
        return Ok(());
    };
    let Some(mut t) = tracker()? else {
        return Ok(());
    };
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("reference.json"))?)?;
    let want: Vec<f32> = json["models"]["hand_landmark_full"]["outputs"][0]["values"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(serde_json::Value::as_f64)
                .map(|v| v as f32)
                .collect()
        })
        .unwrap_or_default();
    let img = stereotype_core::io::read_rgb8(data.join("hand0.jpg"))?;
    let hands = t.process(&img.view())?;
    assert_eq!(hands.len(), 1, "one hand in hand0.jpg");
    let err = |h: &stereotype_detect::hands::Hand| {
        // reference landmarks are in input pixels with the edge at 0; ours are centre-based.
        h.landmarks
            .iter()
            .zip(want.chunks_exact(3))
            .map(|(l, w)| ((l[0] + 0.5 - w[0]).powi(2) + (l[1] + 0.5 - w[1]).powi(2)).sqrt())
            .sum::<f32>()
            / 21.0
    };
    let e0 = err(&hands[0]);
    println!(
        "hand0: presence {:.3}, mean landmark distance to reference {e0:.2} px, roi {:?}",
        hands[0].presence, hands[0].roi
    );
    assert!(e0 < 4.0, "mean distance {e0} px");
    let again = t.process(&img.view())?;
    assert_eq!(again.len(), 1);
    let d = hands[0]
        .landmarks
        .iter()
        .zip(&again[0].landmarks)
        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
        .sum::<f32>()
        / 21.0;
    println!("hand0: tracked frame moves landmarks by {d:.2} px mean");
    assert!(d < 2.0);
    Ok(())
}

fn oakd(scene: &str) -> Result<Option<Found>, Box<dyn std::error::Error>> {
    let Some(dir) = stereotype_testkit::data_dir(&format!("hands/oakd_stereodemo/{scene}"))? else {
        return Ok(None);
    };
    let Some(mut t) = tracker()? else {
        return Ok(None);
    };
    let cal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("calibration.json"))?)?;
    let num = |k: &str| {
        cal[k]
            .as_f64()
            .ok_or_else(|| format!("calibration.json: {k}"))
    };
    let rig = RectifiedRig {
        fx: num("fx")?,
        fy: num("fy")?,
        cx_left: num("cx0")?,
        cx_right: num("cx1")?,
        cy: num("cy")?,
        baseline_mm: num("baseline_meters")? * 1000.0,
    };
    let l = rgb_from_gray(&stereotype_core::io::read_gray8(dir.join("left.png"))?.view());
    let r = rgb_from_gray(&stereotype_core::io::read_gray8(dir.join("right.png"))?.view());
    let hl = t.process(&l.view())?;
    for h in &hl {
        println!(
            "{scene}: left view hand at x = {:.0}: {:?} (score {:.2})",
            h.landmarks[0][0], h.handedness, h.right_score
        );
    }
    let mut sorted: Vec<_> = hl
        .iter()
        .map(|h| (h.landmarks[0][0], h.handedness))
        .collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    if sorted.len() == 2 {
        assert_eq!(
            (sorted[0].1, sorted[1].1),
            (Handedness::Left, Handedness::Right),
            "first-person view: left hand on the left"
        );
    }
    t.reset();
    let hr = t.process(&r.view())?;
    let m = match_and_triangulate(&rig, &hl, &hr, &StereoMatchParams::default());
    let depths: Vec<f64> = m
        .iter()
        .map(|s| s.points_mm[0].map_or(f64::NAN, |p| p[2]))
        .collect();
    for s in &m {
        println!(
            "{scene}: left {} ↔ right {}: row error {:.2} px, wrist at {:?} mm",
            s.left, s.right, s.row_error_px, s.points_mm[0]
        );
    }
    println!(
        "{scene}: {} hands left, {} right, {} matched",
        hl.len(),
        hr.len(),
        m.len()
    );
    Ok(Some((hl.len(), hr.len(), depths)))
}

#[test]
fn pov_hands_finds_both_hands_in_both_views() -> R {
    let Some((nl, nr, depths)) = oakd("pov_hands")? else {
        return Ok(());
    };
    assert_eq!((nl, nr), (2, 2));
    assert_eq!(depths.len(), 2);
    for z in depths {
        assert!((200.0..1000.0).contains(&z), "wrist depth {z} mm");
    }
    Ok(())
}

#[test]
fn pov_controllers_hands_gripping_controllers_are_missed() -> R {
    let Some((nl, nr, _)) = oakd("pov_controllers")? else {
        return Ok(());
    };
    assert_eq!((nl, nr), (0, 0));
    Ok(())
}
