//! End-to-end tests of `stereotype match` and `stereotype find-object` on the shared photos.
//!
//! - find-object: the outline of box.png in box_in_scene.png must lie within 5 px (the issue's
//!   bar) of the reference made by OpenCV's classic recipe with SIFT (`fixtures/find_object_opencv.py`,
//!   hand-checked: the outline sits on the box's edges) at every corner; on a scene without the
//!   box (graf1.png) the answer must be "not found".
//! - match graf1 → graf3: the estimated H must map the four image corners within 2 px (the
//!   issue's bar) of the published ground truth `H1to3p.xml`. RANSAC on ORB keypoints alone
//!   does not reach it (ours 7.5 px, OpenCV's ORB + `findHomography(RANSAC, 3)` 3.2 px: the
//!   keypoints of coarse pyramid levels are off by 1–2 px and the corners extrapolate that);
//!   the default refinement (guided matching, then patch alignment to sub-pixel through the
//!   homography and a refit) does. `--no-refine` must give RANSAC's model unchanged, which
//!   stays worse than the refined one.

use std::path::Path;
use std::process::Command;

fn run(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .args(args)
        .output()
        .expect("run stereotype")
}

fn data() -> Option<std::path::PathBuf> {
    stereotype_testkit::data_dir("images/opencv_samples").expect("data dir")
}

#[test]
fn find_object_matches_opencv_reference_and_rejects_other_scene() {
    let Some(d) = data() else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("found.png");
    let json = tmp.path().join("found.json");
    let p = |n: &str| d.join(n).to_string_lossy().into_owned();
    let o = run(&[
        "find-object",
        "--template",
        &p("box.png"),
        "--scene",
        &p("box_in_scene.png"),
        "--out",
        out.to_str().expect("path"),
        "--json",
        json.to_str().expect("path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(out.exists());
    let got: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parse");
    let want: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/find_object_box.json"),
        )
        .expect("fixture"),
    )
    .expect("parse");
    assert_eq!(got["found"], true);
    for i in 0..4 {
        let g = &got["corners"][i];
        let w = &want["corners"][i];
        let dx = g[0].as_f64().unwrap_or(f64::NAN) - w[0].as_f64().unwrap_or(f64::NAN);
        let dy = g[1].as_f64().unwrap_or(f64::NAN) - w[1].as_f64().unwrap_or(f64::NAN);
        eprintln!("corner {i}: {:.2} px from OpenCV", dx.hypot(dy));
        assert!(dx.hypot(dy) <= 5.0, "corner {i}: {g} vs {w}");
    }
    let o = run(&[
        "find-object",
        "--template",
        &p("box.png"),
        "--scene",
        &p("graf1.png"),
        "--out",
        tmp.path().join("none.png").to_str().expect("path"),
        "--json",
        "-",
    ]);
    assert!(o.status.success());
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("not found") && s.contains("\"found\": false"),
        "{s}"
    );
}

#[test]
fn match_graf_homography_near_ground_truth() {
    let Some(d) = data() else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let json = tmp.path().join("m.json");
    let p = |n: &str| d.join(n).to_string_lossy().into_owned();
    let o = run(&[
        "match",
        &p("graf1.png"),
        &p("graf3.png"),
        "--out",
        tmp.path().join("m.png").to_str().expect("path"),
        "--json",
        json.to_str().expect("path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parse");
    assert!(r["inliers"].as_u64().unwrap_or(0) >= 150, "{r}");
    assert!(r["refined_matches"].as_u64().unwrap_or(0) >= 100, "{r}");
    let matrix = |key: &str| -> Vec<f64> {
        (0..9)
            .map(|i| r[key][i / 3][i % 3].as_f64().unwrap_or(f64::NAN))
            .collect()
    };
    let (h, h_ransac) = (matrix("H"), matrix("H_ransac"));
    let gt = [
        7.6285898e-01,
        -2.9922929e-01,
        2.2567123e+02,
        3.3443473e-01,
        1.0143901e+00,
        -7.6999973e+01,
        3.4663091e-04,
        -1.4364524e-05,
        1.0,
    ];
    let map = |m: &[f64], x: f64, y: f64| {
        let w = m[6] * x + m[7] * y + m[8];
        (
            (m[0] * x + m[1] * y + m[2]) / w,
            (m[3] * x + m[4] * y + m[5]) / w,
        )
    };
    let worst = |m: &[f64]| {
        [(0.0, 0.0), (799.0, 0.0), (799.0, 639.0), (0.0, 639.0)]
            .iter()
            .map(|&(x, y)| {
                let (a, b) = (map(m, x, y), map(&gt, x, y));
                (a.0 - b.0).hypot(a.1 - b.1)
            })
            .fold(0.0f64, f64::max)
    };
    let (refined, ransac) = (worst(&h), worst(&h_ransac));
    eprintln!("worst corner error vs H1to3p: {refined:.2} px refined, {ransac:.2} px RANSAC");
    assert!(refined <= 2.0, "worst corner {refined}");
    assert!(refined < ransac, "{refined} vs {ransac}");

    // --no-refine: RANSAC's model, the same as H_ransac above (same seed).
    let json2 = tmp.path().join("m2.json");
    let o = run(&[
        "match",
        &p("graf1.png"),
        &p("graf3.png"),
        "--no-refine",
        "--out",
        tmp.path().join("m2.png").to_str().expect("path"),
        "--json",
        json2.to_str().expect("path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json2).expect("json")).expect("parse");
    assert!(
        r2["H_ransac"].is_null() && r2["refined_matches"].is_null(),
        "{r2}"
    );
    assert_eq!(r2["H"], r["H_ransac"]);
}

/// find-object with `--camera` / `--size-mm` reports `cam_from_template` by PnP on the
/// inliers. The box has no published pose, so the checks are the geometric consequences a
/// wrong pose cannot meet: (1) the reprojection RMS over the inliers is within the 5 px RANSAC
/// threshold they were selected with; (2) the pose reprojects the template's corners onto the
/// homography's outline within 10 px: both fit the same inliers, but the outline is only
/// known to 5 px (the bar against OpenCV above) and the pose is a 6-parameter fit through a
/// guessed K (f = 500 px for this 512 × 384 scene, not calibrated), so the two models differ
/// most where both extrapolate, at the corners (measured 0.8–5.3 px); (3)
/// doubling the physical size doubles the translation and leaves the rotation unchanged (a
/// similarity of the world points; 1e-6 relative covers LM's stopping tolerance).
#[test]
fn find_object_reports_pnp_pose_with_camera() {
    let Some(d) = data() else { return };
    let tmp = tempfile::tempdir().expect("tmp");
    let cam = tmp.path().join("cam.yaml");
    std::fs::write(
        &cam,
        "%YAML:1.0\n---\nimage_width: 512\nimage_height: 384\n\
         camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   \
         data: [ 500., 0., 255.5, 0., 500., 191.5, 0., 0., 1. ]\n\
         distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   \
         data: [ 0., 0., 0., 0., 0. ]\n",
    )
    .expect("write camera");
    let p = |n: &str| d.join(n).to_string_lossy().into_owned();
    let mut reports = Vec::new();
    for size in ["162x111.5", "324x223"] {
        let json = tmp.path().join(format!("{size}.json"));
        let o = run(&[
            "find-object",
            "--template",
            &p("box.png"),
            "--scene",
            &p("box_in_scene.png"),
            "--out",
            tmp.path()
                .join(format!("{size}.png"))
                .to_str()
                .expect("path"),
            "--camera",
            cam.to_str().expect("path"),
            "--size-mm",
            size,
            "--json",
            json.to_str().expect("path"),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let r: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parse");
        reports.push(r);
    }
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    let vec3 = |v: &serde_json::Value| nalgebra::Vector3::new(f(&v[0]), f(&v[1]), f(&v[2]));
    let (a, b) = (&reports[0], &reports[1]);
    let pa = &a["cam_from_template"];
    let rms = f(&pa["rms_px"]);
    eprintln!("PnP RMS {rms:.2} px over {} points", pa["points"]);
    assert!(rms <= 5.0, "{pa}");
    let rvec = vec3(&pa["rvec"]);
    let t = vec3(&pa["t_mm"]);
    assert!(t.z > 0.0, "{pa}");
    let rot = nalgebra::Rotation3::new(rvec);
    // box.png is 324 × 223 px, here 162 × 111.5 mm: 0.5 mm per pixel.
    let (w, h) = (323.0, 222.0);
    for (i, (u, v)) in [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)]
        .into_iter()
        .enumerate()
    {
        let q = rot * nalgebra::Vector3::new((u + 0.5) * 0.5, (v + 0.5) * 0.5, 0.0) + t;
        let (x, y) = (500.0 * q.x / q.z + 255.5, 500.0 * q.y / q.z + 191.5);
        let c = &a["corners"][i];
        let e = (x - f(&c[0])).hypot(y - f(&c[1]));
        eprintln!("corner {i}: pose vs homography {e:.2} px");
        assert!(e <= 10.0, "corner {i}: {e}");
    }
    let pb = &b["cam_from_template"];
    assert!(
        (vec3(&pb["t_mm"]) - 2.0 * t).norm() <= 1e-6 * t.norm(),
        "{pa} {pb}"
    );
    assert!((vec3(&pb["rvec"]) - rvec).norm() <= 1e-6, "{pa} {pb}");
}

/// An existing `--json` file is refused (naming it and `--force`) before any work: before the
/// images are even read, and with no overlay written.
#[test]
fn find_object_refuses_an_existing_report_before_any_work() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let json = tmp.path().join("r.json");
    std::fs::write(&json, "{}").expect("write");
    let overlay = tmp.path().join("o.png");
    let p = |n: &str| tmp.path().join(n).to_string_lossy().into_owned();
    let o = run(&[
        "find-object",
        "--template",
        &p("missing-template.png"),
        "--scene",
        &p("missing-scene.png"),
        "--out",
        &p("o.png"),
        "--json",
        &p("r.json"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("r.json") && err.contains("--force"), "{err}");
    assert_eq!(std::fs::read_to_string(&json).expect("json"), "{}");
    assert!(!overlay.exists());
}
