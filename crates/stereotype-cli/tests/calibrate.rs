//! End-to-end test of `stereotype calibrate stereo` on the OpenCV stereo sample set
//! (`calib/opencv_stereo_9x6`, 13 pairs, 9×6 board of 25 mm squares).
//!
//! Checks the JSON report's keys (DESIGN.md §7: `rms_px`, `per_view` [{`image`, `found`,
//! `rms_px`, `rejected`}], `camera` and `sigma` {`fx`, `fy`, `cx`, `cy`, `dist`}, `baseline_mm`,
//! `R`, `T_mm`, `epipolar_dy_px` {`median`, `max`}) and its numbers against OpenCV's on the same
//! images (`opencv_reference.json`, `stereo_FIX_INTRINSIC`, the command's default: intrinsics
//! from each camera's mono calibration, then fixed), with the tolerances: stereo RMS
//! within 1% of OpenCV's, baseline within 0.3%, left fx, fy, cx, cy within 0.3% of OpenCV's
//! mono calibration, and the rectified epipolar median |dy| ≤ 0.10 px. R must be a rotation
//! within 0.1° of OpenCV's (the 0.3% baseline bar over 84 mm allows ~0.25 mm, i.e. ~0.17° of
//! direction; the rotation is better constrained than the translation on this set). The rig
//! file written beside the JSON must read back with the same baseline.

use std::process::Command;

fn reference() -> Option<(std::path::PathBuf, serde_json::Value)> {
    let dir = stereotype_testkit::data_dir("calib/opencv_stereo_9x6").expect("data dir")?;
    let text = std::fs::read_to_string(dir.join("opencv_reference.json")).expect("reference");
    Some((dir, serde_json::from_str(&text).expect("parse reference")))
}

fn num(v: &serde_json::Value) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("expected a number, got {v}"))
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn check_camera_keys(c: &serde_json::Value, what: &str) {
    for k in ["fx", "fy", "cx", "cy"] {
        assert!(c[k].is_number(), "{what}.{k} missing: {c}");
    }
    let d = c["dist"]
        .as_array()
        .unwrap_or_else(|| panic!("{what}.dist: {c}"));
    assert!(d.len() >= 5, "{what}.dist has {} values", d.len());
    assert!(d.iter().all(serde_json::Value::is_number));
}

#[test]
fn calibrate_stereo_json_matches_design_keys_and_opencv() {
    let Some((dir, want)) = reference() else {
        return;
    };
    let tmp = tempfile::tempdir().expect("tmp");
    let rig = tmp.path().join("rig.yaml");
    let json = tmp.path().join("stereo.json");
    let glob = |side: &str| {
        dir.join(format!("{side}*.jpg"))
            .to_string_lossy()
            .into_owned()
    };
    let o = Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .args([
            "calibrate",
            "stereo",
            "--left",
            &glob("left"),
            "--right",
            &glob("right"),
            "--board",
            "9x6",
            "--square",
            "25mm",
            "--out",
            rig.to_str().expect("path"),
            "--json",
            json.to_str().expect("path"),
        ])
        .output()
        .expect("run stereotype");
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let got: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parse json");

    // DESIGN.md §7 keys.
    let views = got["per_view"].as_array().expect("per_view");
    assert_eq!(
        views.len(),
        want["views_used"].as_array().map_or(0, Vec::len)
    );
    for v in views {
        assert!(v["image"].is_string(), "{v}");
        assert_eq!(v["found"], true, "{v}");
        assert!(num(&v["rms_px"]) > 0.0 && num(&v["rms_px"]) < 2.0, "{v}");
        assert!(v["rejected"].is_boolean(), "{v}");
    }
    check_camera_keys(&got["camera"], "camera");
    check_camera_keys(&got["sigma"], "sigma");
    let r = got["R"].as_array().expect("R");
    assert_eq!(r.len(), 3);
    let t = got["T_mm"].as_array().expect("T_mm");
    assert_eq!(t.len(), 3);
    let dy = &got["epipolar_dy_px"];

    // Numbers against OpenCV.
    let s = &want["stereo_FIX_INTRINSIC"];
    let rms = num(&got["rms_px"]);
    assert!(
        rel(rms, num(&s["rms_px"])) <= 0.01,
        "stereo RMS {rms} vs OpenCV {}",
        s["rms_px"]
    );
    let b = num(&got["baseline_mm"]);
    assert!(
        rel(b, num(&s["baseline_mm"])) <= 0.003,
        "baseline {b} mm vs OpenCV {}",
        s["baseline_mm"]
    );
    let tn = t.iter().map(|v| num(v).powi(2)).sum::<f64>().sqrt();
    assert!((tn - b).abs() < 1e-9 * b, "|T_mm| {tn} vs baseline_mm {b}");
    // R·R_cvᵀ close to the identity: trace = 1 + 2 cos θ.
    let rm = |m: &serde_json::Value, i: usize, j: usize| num(&m[i][j]);
    let mut trace = 0.0;
    for i in 0..3 {
        for k in 0..3 {
            trace += rm(&got["R"], i, k) * rm(&s["R"], i, k);
        }
    }
    let angle = ((trace - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
    assert!(angle < 0.1, "R differs from OpenCV's by {angle}°");
    let k = &want["left_mono_default"]["K"];
    let c = &got["camera"];
    for (key, cv) in [
        ("fx", num(&k[0][0])),
        ("fy", num(&k[1][1])),
        ("cx", num(&k[0][2])),
        ("cy", num(&k[1][2])),
    ] {
        assert!(
            rel(num(&c[key]), cv) <= 0.003,
            "left {key} {} vs OpenCV {cv}",
            c[key]
        );
    }
    let (med, max) = (num(&dy["median"]), num(&dy["max"]));
    assert!(
        med <= 0.10 && max >= med,
        "epipolar |dy| median {med}, max {max}"
    );

    // The rig file reads back.
    let rig = stereotype_calib::read_rig(&rig).expect("read rig");
    let tb = rig.right_from_left.translation.norm();
    assert!((tb - b).abs() < 1e-6 * b, "rig baseline {tb} vs json {b}");
}
