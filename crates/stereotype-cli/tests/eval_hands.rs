//! `stereotype eval hands` end to end: without the model files it says how to get them and
//! fails; with them, a fraction of a second of `quickstart` (left view) gives the JSON report
//! with its keys and values in their ranges.
//!
//! The ranges are those any correct run satisfies (fractions in [0, 1], errors non-negative,
//! p90 ≥ median, found ≤ truth hands, frames = seconds × fps); the measured figures for all
//! scenarios are in docs/bench/2026-12-13-hands.md. One value is a real check: on quickstart
//! (good light, both hands on the keyboard) the tracker finds at least one truth hand and the
//! median fingertip error of the found hands stays below the 64-px match gate.

use std::process::Command;

fn stereotype() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereotype"))
}

#[test]
fn missing_models_say_how_to_fetch_them() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let out = stereotype()
        .args([
            "eval",
            "hands",
            "--scenario",
            "quickstart",
            "--seconds",
            "0.05",
        ])
        .env("STEREOTYPE_MODELS", dir.path().join("no-models"))
        .output()?;
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("scripts/fetch-models.sh"), "{err}");
    Ok(())
}

#[test]
fn quickstart_report_has_keys_and_sane_values() -> Result<(), Box<dyn std::error::Error>> {
    let models = stereotype_detect::hands::models::default_dir();
    let present = stereotype_detect::hands::models::missing(&models).is_empty();
    let what = format!(
        "the hand models in {} (scripts/fetch-models.sh)",
        models.display()
    );
    if !stereotype_testkit::prerequisite(present, &what)? {
        return Ok(());
    }
    let dir = tempfile::tempdir()?;
    let json = dir.path().join("hands.json");
    let out = stereotype()
        .args([
            "eval",
            "hands",
            "--scenario",
            "quickstart",
            "--seconds",
            "0.1",
        ])
        .args(["--left-only", "--json"])
        .arg(&json)
        .output()?;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json)?)?;
    assert_eq!(doc["models"], "full");
    assert_eq!(doc["views"], "left");
    let rows = doc["scenarios"].as_array().ok_or("no scenarios")?;
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    assert_eq!(r["name"], "quickstart");
    for key in [
        "frames",
        "views",
        "truth_hands",
        "found",
        "presence",
        "presence_left_hand",
        "presence_right_hand",
        "tips_scored",
        "tip_error_median_px",
        "tip_error_p90_px",
        "handedness_agreement",
        "extra_detections",
        "ms_per_view",
    ] {
        assert!(r.get(key).is_some(), "missing key {key}");
    }
    // 0.1 s at the scenario's 60 fps, one view per frame.
    assert_eq!(r["frames"], 6);
    assert_eq!(r["views"], 6);
    let truth = r["truth_hands"].as_u64().ok_or("truth_hands")?;
    let found = r["found"].as_u64().ok_or("found")?;
    assert!((6..=12).contains(&truth), "truth hands {truth}");
    assert!(found >= 1 && found <= truth, "found {found} of {truth}");
    let frac = |k: &str| r[k].as_f64();
    for k in [
        "presence",
        "presence_left_hand",
        "presence_right_hand",
        "handedness_agreement",
    ] {
        if let Some(v) = frac(k) {
            assert!((0.0..=1.0).contains(&v), "{k} = {v}");
        }
    }
    let p50 = frac("tip_error_median_px").ok_or("no median")?;
    let p90 = frac("tip_error_p90_px").ok_or("no p90")?;
    assert!(p50 >= 0.0 && p90 >= p50, "p50 {p50}, p90 {p90}");
    assert!(p50 < 64.0, "median tip error {p50} px");
    // The simulator's rig faces the typist, so the labels are read flipped (from the rig's
    // pose); read unflipped they agreed on 0.01 of quickstart's hands, flipped on 0.99
    // (0.5 s, both views, 2026-12-18). 0.8 leaves room for a label lost on a few frames.
    let handed = frac("handedness_agreement").ok_or("no handedness")?;
    assert!(handed >= 0.8, "handedness agreement {handed}");
    assert!(r["tips_scored"].as_u64().ok_or("tips")? >= 3 * found);
    assert!(frac("ms_per_view").ok_or("ms")? > 0.0);
    assert_eq!(doc["overall"]["frames"], 6);
    Ok(())
}
