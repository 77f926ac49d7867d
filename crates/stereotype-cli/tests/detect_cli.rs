//! `stereotype detect` end to end: the boxes it writes agree with OpenCV's recorded output
//! (`cascades/reference_detections.json`, OpenCV 4.14 detectMultiScale(1.1, 3)) to IoU ≥ 0.9,
//! the threshold of the detection issue; bad input exits 1 with the file named.

use std::process::Command;

fn iou(a: [f64; 4], b: [f64; 4]) -> f64 {
    let (x0, y0) = (a[0].max(b[0]), a[1].max(b[1]));
    let (x1, y1) = (
        (a[0] + a[2]).min(b[0] + b[2]),
        (a[1] + a[3]).min(b[1] + b[3]),
    );
    let inter = (x1 - x0).max(0.0) * (y1 - y0).max(0.0);
    inter / (a[2] * a[3] + b[2] * b[3] - inter)
}

fn boxes(v: &serde_json::Value) -> Vec<[f64; 4]> {
    v.as_array()
        .expect("box list")
        .iter()
        .map(|b| {
            let b: Vec<f64> = b
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            [b[0], b[1], b[2], b[3]]
        })
        .collect()
}

#[test]
fn detect_matches_opencv_on_astronaut() -> Result<(), Box<dyn std::error::Error>> {
    let Some(data) = stereotype_testkit::data_dir("cascades")? else {
        return Ok(());
    };
    let root = data.parent().expect("data root").to_path_buf();
    let reference: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
        data.join("reference_detections.json"),
    )?)?;
    let want = reference["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| {
            r["image"] == "images/skimage/astronaut.png"
                && r["cascade"] == "cascades/haarcascades/haarcascade_frontalface_default.xml"
        })
        .expect("reference entry");
    let want = boxes(&want["detections_xywh"]);
    let dir = tempfile::tempdir()?;
    let json = dir.path().join("faces.json");
    let out = Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .arg("detect")
        .arg("--cascade")
        .arg(root.join("cascades/haarcascades/haarcascade_frontalface_default.xml"))
        .arg(root.join("images/skimage/astronaut.png"))
        .arg("--out")
        .arg(dir.path().join("found"))
        .arg("--json")
        .arg(&json)
        .output()?;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json)?)?;
    let got = boxes(&got["results"][0]["boxes_xywh"]);
    assert_eq!(got.len(), want.len(), "ours {got:?} vs OpenCV {want:?}");
    for w in &want {
        assert!(
            got.iter().any(|g| iou(*g, *w) >= 0.9),
            "OpenCV box {w:?} unmatched in {got:?}"
        );
    }
    assert!(dir.path().join("found/astronaut.png").exists());
    Ok(())
}

#[test]
fn detect_names_a_bad_cascade_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bad.xml"), "<opencv_storage><cascade>").unwrap();
    std::fs::write(dir.path().join("x.pgm"), b"P5\n1 1\n255\n\0").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .args(["detect", "--cascade", "bad.xml", "x.pgm", "--out", "o"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.xml"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// Every output is checked before any work: an existing `--json` file is refused (naming it and
/// `--force`) before the cascade is even read, with no overlay written; two images of one name,
/// whose overlays would be one file, are refused naming both.
#[test]
fn detect_refuses_outputs_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("bad.xml"), "<opencv_storage><cascade>").unwrap();
    std::fs::create_dir_all(dir.path().join("a")).unwrap();
    std::fs::create_dir_all(dir.path().join("b")).unwrap();
    for p in ["x.pgm", "a/y.pgm", "b/y.pgm"] {
        std::fs::write(dir.path().join(p), b"P5\n1 1\n255\n\0").unwrap();
    }
    std::fs::write(dir.path().join("r.json"), "{}").unwrap();
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_stereotype"))
            .args(["detect", "--cascade", "bad.xml", "--out", "o"])
            .args(args)
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let err = run(&["x.pgm", "--json", "r.json"]);
    assert!(err.contains("r.json") && err.contains("--force"), "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.path().join("r.json")).unwrap(),
        "{}"
    );
    assert!(!dir.path().join("o").exists());
    let err = run(&["a/y.pgm", "b/y.pgm"]);
    assert!(
        err.contains("a/y.pgm") && err.contains("b/y.pgm") && err.contains("y.png"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}
