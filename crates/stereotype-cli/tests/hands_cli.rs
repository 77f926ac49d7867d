//! `stereotype hands` end to end: without the model files it says how to get them; on the
//! OAK-D first-person pair it finds the two hands in each view (counted by eye on the overlay)
//! and matches them across the views.

use std::process::Command;

fn stereotype() -> Command {
    Command::new(env!("CARGO_BIN_EXE_stereotype"))
}

#[test]
fn missing_models_say_how_to_fetch_them() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let img = dir.path().join("in.png");
    stereotype_core::io::save(
        &img,
        &stereotype_core::RgbImage::filled(8, 8, [9, 9, 9]).view(),
    )?;
    let out = stereotype()
        .args(["hands", img.to_str().unwrap_or_default(), "--out"])
        .arg(dir.path().join("o.png"))
        .env("STEREOTYPE_MODELS", dir.path().join("no-models"))
        .output()?;
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("scripts/fetch-models.sh"), "{err}");
    Ok(())
}

#[test]
fn pov_hands_pair_has_two_hands_per_view() -> Result<(), Box<dyn std::error::Error>> {
    let Some(d) = stereotype_testkit::data_dir("hands/oakd_stereodemo/pov_hands")? else {
        return Ok(());
    };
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
        .arg("hands")
        .args([d.join("left.png"), d.join("right.png")])
        .arg("--calibration")
        .arg(d.join("calibration.json"))
        .arg("--out")
        .arg(dir.path().join("overlay.png"))
        .arg("--json")
        .arg(&json)
        .output()?;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json)?)?;
    let counts: Vec<usize> = j["views"]
        .as_array()
        .map(|v| {
            v.iter()
                .map(|x| x["hands"].as_array().map_or(0, Vec::len))
                .collect()
        })
        .unwrap_or_default();
    assert_eq!(counts, vec![2, 2]);
    assert_eq!(j["stereo"].as_array().map_or(0, Vec::len), 2);
    assert!(dir.path().join("overlay.png").is_file());
    Ok(())
}
