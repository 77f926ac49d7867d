//! The four MediaPipe hand models run by our TFLite interpreter against the outputs of the
//! reference runtime (ai-edge-litert, 1 thread) recorded in
//! `hands/mediapipe_reference/reference.json` on `hand0.jpg`, with the preprocessing recorded
//! there.
//!
//! Tolerances are the targets: landmarks within 1e-2 px, presence and handedness
//! within 1e-3, palm box regressions (in 192-px input units) and score logits within 1e-3.
//! Both runtimes compute in f32 with different summation orders (ours: FMA GEMM panels; theirs:
//! XNNPACK), so agreement to ~1e-4 is expected and anything near the bound means a wrong op.
//!
//! The input is `tests/fixtures/hand0_libjpeg.png`, libjpeg's decoding of `hand0.jpg` (see the
//! fixture README: our JPEG decoder differs by a few grey levels, enough to move landmarks by
//! 0.1 px). The palm input is resized with our bit-exact copy of Pillow's bilinear filter.
//!
//! Needs the model files (`scripts/fetch-models.sh`) and `$STEREOTYPE_DATA`; without them each
//! test prints one line and skips, unless `STEREOTYPE_REQUIRE_DATA=1`.

mod common;

use std::path::PathBuf;

use stereotype_detect::hands::models;
use stereotype_detect::tflite::Model;

type R = Result<(), Box<dyn std::error::Error>>;

/// The reference data folder, the models folder and the parsed `reference.json`.
type Reference = (PathBuf, PathBuf, serde_json::Value);

fn reference() -> Result<Option<Reference>, Box<dyn std::error::Error>> {
    let Some(data) = stereotype_testkit::data_dir("hands/mediapipe_reference")? else {
        return Ok(None);
    };
    let Some(models) = common::models_dir()? else {
        return Ok(None);
    };
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("reference.json"))?)?;
    Ok(Some((data, models, json)))
}

fn fixture() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/hand0_libjpeg.png")
}

fn expected(json: &serde_json::Value, model: &str, output: usize) -> Vec<f32> {
    json["models"][model]["outputs"][output]["values"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(serde_json::Value::as_f64)
                .map(|v| v as f32)
                .collect()
        })
        .unwrap_or_default()
}

fn read_f32(path: PathBuf) -> Result<Vec<f32>, Box<dyn std::error::Error>> {
    let b = std::fs::read(path)?;
    Ok(b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

#[track_caller]
fn check(name: &str, got: &[f32], want: &[f32], tol: f32) -> f32 {
    assert_eq!(got.len(), want.len(), "{name}: length");
    let worst = got
        .iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0f32, f32::max);
    assert!(
        worst <= tol,
        "{name}: max |ours - reference| = {worst} > {tol}"
    );
    worst
}

fn landmark(variant: &str) -> R {
    let Some((_, dir, json)) = reference()? else {
        return Ok(());
    };
    let img = stereotype_core::io::read_rgb8(fixture())?;
    let input = models::rgb_to_tensor(&img.view());
    let name = format!("hand_landmark_{variant}");
    let mut m = Model::load(dir.join(format!("{name}.tflite")))?;
    m.run(&[&input])?;
    // Landmarks: the JSON rounds to 1e-6 px.
    let lm = check(
        &format!("{name} landmarks"),
        m.output(0)?,
        &expected(&json, &name, 0),
        1e-2,
    );
    let pr = check(
        &format!("{name} presence"),
        m.output(1)?,
        &expected(&json, &name, 1),
        1e-3,
    );
    let hd = check(
        &format!("{name} handedness"),
        m.output(2)?,
        &expected(&json, &name, 2),
        1e-3,
    );
    // World landmarks (metres): same network head, 1e-4 m.
    let wl = check(
        &format!("{name} world"),
        m.output(3)?,
        &expected(&json, &name, 3),
        1e-4,
    );
    println!(
        "{name}: max error landmarks {lm:.2e} px, presence {pr:.1e}, handedness {hd:.1e}, world {wl:.1e} m"
    );
    Ok(())
}

#[test]
fn hand_landmark_full_matches_reference() -> R {
    landmark("full")
}

#[test]
fn hand_landmark_lite_matches_reference() -> R {
    landmark("lite")
}

fn palm(variant: &str) -> R {
    let Some((data, dir, _)) = reference()? else {
        return Ok(());
    };
    let img = stereotype_core::io::read_rgb8(fixture())?;
    let resized = models::resize_bilinear_pil(&img.view(), 192, 192);
    let input = models::rgb_to_tensor(&resized.view());
    let name = format!("palm_detection_{variant}");
    let mut m = Model::load(dir.join(format!("{name}.tflite")))?;
    m.run(&[&input])?;
    let boxes = check(
        &format!("{name} boxes"),
        m.output(0)?,
        &read_f32(data.join(format!("{name}_Identity.f32")))?,
        1e-3,
    );
    let scores = check(
        &format!("{name} scores"),
        m.output(1)?,
        &read_f32(data.join(format!("{name}_Identity_1.f32")))?,
        1e-3,
    );
    println!("{name}: max error boxes {boxes:.1e} px, score logits {scores:.1e}");
    Ok(())
}

#[test]
fn palm_detection_full_matches_reference() -> R {
    palm("full")
}

#[test]
fn palm_detection_lite_matches_reference() -> R {
    palm("lite")
}
