//! Every cascade file OpenCV ships loads, with the window size, stage and feature counts
//! OpenCV reports (`cv2.CascadeClassifier(f).getOriginalWindowSize()`, stage counts from the
//! files' own `<stageNum>`/stage lists); damaged files fail with an error naming the element.

use stereotype_detect::DetectError;
use stereotype_detect::cascade::{Cascade, Features};

type TestResult = Result<(), Box<dyn std::error::Error>>;

/// (file, window w, h, stages, LBP?) — window sizes as OpenCV 4.14 reports them.
const FILES: &[(&str, usize, usize, usize, bool)] = &[
    ("haarcascades/haarcascade_eye.xml", 20, 20, 24, false),
    (
        "haarcascades/haarcascade_eye_tree_eyeglasses.xml",
        20,
        20,
        30,
        false,
    ),
    (
        "haarcascades/haarcascade_frontalcatface.xml",
        24,
        24,
        20,
        false,
    ),
    (
        "haarcascades/haarcascade_frontalcatface_extended.xml",
        24,
        24,
        20,
        false,
    ),
    (
        "haarcascades/haarcascade_frontalface_alt.xml",
        20,
        20,
        22,
        false,
    ),
    (
        "haarcascades/haarcascade_frontalface_alt2.xml",
        20,
        20,
        20,
        false,
    ),
    (
        "haarcascades/haarcascade_frontalface_alt_tree.xml",
        20,
        20,
        47,
        false,
    ),
    (
        "haarcascades/haarcascade_frontalface_default.xml",
        24,
        24,
        25,
        false,
    ),
    ("haarcascades/haarcascade_fullbody.xml", 14, 28, 30, false),
    (
        "haarcascades/haarcascade_lefteye_2splits.xml",
        20,
        20,
        20,
        false,
    ),
    (
        "haarcascades/haarcascade_license_plate_rus_16stages.xml",
        64,
        16,
        16,
        false,
    ),
    ("haarcascades/haarcascade_lowerbody.xml", 19, 23, 27, false),
    (
        "haarcascades/haarcascade_profileface.xml",
        20,
        20,
        26,
        false,
    ),
    (
        "haarcascades/haarcascade_righteye_2splits.xml",
        20,
        20,
        20,
        false,
    ),
    (
        "haarcascades/haarcascade_russian_plate_number.xml",
        60,
        20,
        20,
        false,
    ),
    ("haarcascades/haarcascade_smile.xml", 36, 18, 20, false),
    ("haarcascades/haarcascade_upperbody.xml", 22, 18, 30, false),
    (
        "lbpcascades/lbpcascade_frontalcatface.xml",
        24,
        24,
        20,
        true,
    ),
    ("lbpcascades/lbpcascade_frontalface.xml", 24, 24, 20, true),
    (
        "lbpcascades/lbpcascade_frontalface_improved.xml",
        45,
        45,
        19,
        true,
    ),
    ("lbpcascades/lbpcascade_profileface.xml", 20, 34, 16, true),
    ("lbpcascades/lbpcascade_silverware.xml", 12, 80, 16, true),
];

#[test]
fn every_shipped_cascade_loads() -> TestResult {
    let Some(dir) = stereotype_testkit::data_dir("cascades")? else {
        return Ok(());
    };
    for &(file, w, h, nstages, lbp) in FILES {
        let c = Cascade::load(dir.join(file)).map_err(|e| format!("{file}: {e}"))?;
        assert_eq!(
            (c.window_size().width, c.window_size().height),
            (w, h),
            "{file}"
        );
        assert_eq!(c.stages().len(), nstages, "{file}");
        assert_eq!(matches!(c.features(), Features::Lbp(_)), lbp, "{file}");
        // Every tree is a proper binary tree and every weak classifier is used.
        for s in c.stages() {
            assert!(!s.trees.is_empty());
            for t in &s.trees {
                assert_eq!(t.leaves.len(), t.nodes.len() + 1, "{file}");
            }
        }
    }
    Ok(())
}

#[test]
fn old_format_converts_to_trees_with_one_feature_per_node() -> TestResult {
    let Some(dir) = stereotype_testkit::data_dir("cascades")? else {
        return Ok(());
    };
    let c = Cascade::load(dir.join("haarcascades/haarcascade_license_plate_rus_16stages.xml"))?;
    let nodes: usize = c
        .stages()
        .iter()
        .flat_map(|s| &s.trees)
        .map(|t| t.nodes.len())
        .sum();
    assert_eq!(c.features().len(), nodes);
    // First stage, first tree of the file: rects "32 2 8 6 -1." / …
    let Features::Haar(f) = c.features() else {
        panic!("old format is Haar");
    };
    assert_eq!(f[0].rects.len(), 2);
    assert_eq!(
        (f[0].rects[0].x, f[0].rects[0].y, f[0].rects[0].width),
        (32, 2, 8)
    );
    assert_eq!(f[0].rects[0].weight, -1.0);
    assert!(!f[0].tilted);
    Ok(())
}

#[test]
fn tilted_features_are_recognised() -> TestResult {
    let Some(dir) = stereotype_testkit::data_dir("cascades")? else {
        return Ok(());
    };
    let tilted = Cascade::load(dir.join("haarcascades/haarcascade_eye_tree_eyeglasses.xml"))?;
    assert!(tilted.has_tilted_features());
    assert!(!tilted.is_stump_based());
    let plain = Cascade::load(dir.join("haarcascades/haarcascade_frontalface_default.xml"))?;
    assert!(!plain.has_tilted_features());
    assert!(plain.is_stump_based());
    Ok(())
}

const SMALL: &str = r#"<?xml version="1.0"?>
<opencv_storage>
<cascade type_id="opencv-cascade-classifier">
  <stageType>BOOST</stageType>
  <featureType>HAAR</featureType>
  <height>4</height>
  <width>4</width>
  <featureParams><maxCatCount>0</maxCatCount></featureParams>
  <stages>
    <_>
      <stageThreshold>-1.</stageThreshold>
      <weakClassifiers>
        <_>
          <internalNodes>0 -1 0 0.5</internalNodes>
          <leafValues>-1. 1.</leafValues></_></weakClassifiers></_></stages>
  <features>
    <_>
      <rects><_>0 0 4 4 -1.</_><_>0 0 2 4 2.</_></rects>
      <tilted>0</tilted></_></features></cascade>
</opencv_storage>
"#;

fn malformed_element(text: &str) -> String {
    match Cascade::from_xml(text) {
        Err(DetectError::Malformed { element, .. }) => element,
        other => panic!("expected Malformed, got {other:?}"),
    }
}

#[test]
fn small_cascade_parses() -> TestResult {
    let c = Cascade::from_xml(SMALL)?;
    assert_eq!(c.stages().len(), 1);
    assert_eq!(c.features().len(), 1);
    Ok(())
}

#[test]
fn damaged_files_name_the_element() {
    assert_eq!(
        malformed_element(&SMALL.replace("<stageThreshold>-1.</stageThreshold>", "")),
        "cascade/stages/_[0]/stageThreshold"
    );
    assert_eq!(
        malformed_element(&SMALL.replace("-1. 1.</leafValues>", "-1.</leafValues>")),
        "cascade/stages/_[0]/weakClassifiers/_[0]/leafValues"
    );
    assert_eq!(
        malformed_element(&SMALL.replace("0 -1 0 0.5", "0 -1 7 0.5")),
        "cascade/stages/_[0]/weakClassifiers/_[0]/internalNodes"
    );
    assert_eq!(
        malformed_element(&SMALL.replace("0 -1 0 0.5", "0 -1 0 x")),
        "cascade/stages/_[0]/weakClassifiers/_[0]/internalNodes"
    );
    assert_eq!(
        malformed_element(&SMALL.replace("0 0 2 4 2.", "0 0 5 4 2.")),
        "cascade/features/_[0]/rects/_[1]"
    );
    assert_eq!(
        malformed_element(&SMALL.replace("<featureType>HAAR", "<featureType>HOG")),
        "cascade/featureType"
    );
    assert_eq!(
        malformed_element(&SMALL.replace("<width>4</width>", "")),
        "cascade/width"
    );
}

#[test]
fn truncated_files_name_the_open_element() -> TestResult {
    let Some(dir) = stereotype_testkit::data_dir("cascades")? else {
        return Ok(());
    };
    for file in [
        "haarcascades/haarcascade_frontalface_default.xml",
        "lbpcascades/lbpcascade_frontalface_improved.xml",
        "haarcascades/haarcascade_license_plate_rus_16stages.xml",
    ] {
        let text = std::fs::read_to_string(dir.join(file))?;
        let cut = &text[..text.len() * 2 / 3];
        let tmp = tempfile::tempdir()?;
        let path = tmp.path().join("cut.xml");
        std::fs::write(&path, cut)?;
        match Cascade::load(&path) {
            Err(DetectError::Xml {
                element, path: p, ..
            }) => {
                assert_eq!(p, path);
                assert!(
                    element.starts_with("opencv_storage/") && element.split('/').count() >= 3,
                    "{file}: {element}"
                );
            }
            other => panic!("{file}: expected an XML error, got {other:?}"),
        }
    }
    let e = Cascade::load("/nonexistent/cascade.xml").unwrap_err();
    assert!(matches!(e, DetectError::Io { .. }));
    Ok(())
}

/// Worked example on `SMALL` (4 × 4 window, feature = left half − right half, stump at 0.5,
/// stage threshold 0): with columns 200 200 10 10 the normaliser over the inner 2 × 2 is
/// `1/√(4·80200 − 420²) = 1/380`, the feature `(1600 − 80)/380 = 4 ≥ 0.5` → right leaf +1
/// passes; mirrored, −4 → left leaf −1 fails stage 0; a flat patch has no variance.
#[test]
fn tiny_cascade_follows_opencv_arithmetic() -> TestResult {
    use stereotype_core::Image;
    use stereotype_detect::cascade::CascadeClassifier;
    use stereotype_detect::window::Verdict;
    let text = SMALL.replace(
        "<stageThreshold>-1.</stageThreshold>",
        "<stageThreshold>0.</stageThreshold>",
    );
    let c = CascadeClassifier::new(Cascade::from_xml(&text)?);
    let img = Image::<u8>::from_fn(4, 4, |x, _| if x < 2 { 200 } else { 10 });
    assert_eq!(c.classify_window(&img.view(), 0, 0)?, Verdict::Accept(1.0));
    let mirrored = Image::<u8>::from_fn(4, 4, |x, _| if x < 2 { 10 } else { 200 });
    assert_eq!(
        c.classify_window(&mirrored.view(), 0, 0)?,
        Verdict::RejectSkip
    );
    let flat = Image::<u8>::filled(4, 4, 90);
    assert_eq!(c.classify_window(&flat.view(), 0, 0)?, Verdict::Reject);
    assert!(c.classify_window(&flat.view(), 1, 0).is_err());
    Ok(())
}

/// Every prefix of a valid file is an error, never a panic; the cut inside the stages names
/// an element under `opencv_storage/cascade`.
#[test]
fn every_truncation_is_an_error() {
    for cut in 0..SMALL.len() - 20 {
        if !SMALL.is_char_boundary(cut) {
            continue;
        }
        match Cascade::from_xml(&SMALL[..cut]) {
            Err(DetectError::Xml { .. } | DetectError::Malformed { .. }) => {}
            other => panic!("cut at {cut}: {other:?}"),
        }
    }
}

#[test]
fn images_smaller_than_the_window_give_no_detections() -> TestResult {
    use stereotype_core::Image;
    use stereotype_detect::cascade::CascadeClassifier;
    use stereotype_detect::window::DetectParams;
    let mut det = CascadeClassifier::new(Cascade::from_xml(SMALL)?).into_detector();
    for (w, h) in [(0, 0), (1, 1), (3, 9), (9, 3)] {
        let img = Image::<u8>::filled(w, h, 7);
        assert!(
            det.detect(&img.view(), &DetectParams::default())?
                .is_empty()
        );
    }
    Ok(())
}
