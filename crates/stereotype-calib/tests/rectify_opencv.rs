//! Rectification against OpenCV's `stereoRectify` on the sample rig (K, D, R, T from
//! `opencv_reference.json`, so only rectification is under test).
//!
//! Tolerances: R1, R2 entries 1e-6 (closed form, f64); P and Q entries 1e-3 relative (the
//! principal point comes from corners undistorted with OpenCV's 5-iteration scheme, which we
//! reproduce; OpenCV samples in f32); ROIs ±1 px (ceil/floor of f32 values). The epipolar
//! criterion is the issue's: median |y_l − y_r| of the rectified OpenCV corners ≤ 0.10 px.

use nalgebra::{Matrix3, Point2, Vector3};
use stereotype_calib::rectify::rectify_point;
use stereotype_calib::{Camera, DistortionModel, RectifyParams, stereo_rectify};
use stereotype_core::Size;
use stereotype_geom::Pose;

type R = Result<(), Box<dyn std::error::Error>>;

fn m3(v: &serde_json::Value) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| v[i][j].as_f64().unwrap())
}

fn cam(k: &serde_json::Value, d: &serde_json::Value) -> Camera {
    let k = m3(k);
    let d: Vec<f64> = d
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    Camera::with_distortion(
        DistortionModel::BrownConrady,
        k[(0, 0)],
        k[(1, 1)],
        k[(0, 2)],
        k[(1, 2)],
        &d,
    )
    .unwrap()
}

#[test]
fn stereo_rectify_matches_opencv() -> R {
    let Some(dir) = stereotype_testkit::data_dir("calib/opencv_stereo_9x6")? else {
        return Ok(());
    };
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("opencv_reference.json"))?)?;
    let s = &r["stereo_FIX_INTRINSIC"];
    let (l, rc) = (cam(&s["K1"], &s["D1"]), cam(&s["K2"], &s["D2"]));
    let t = Vector3::new(
        s["T_mm"][0].as_f64().unwrap(),
        s["T_mm"][1].as_f64().unwrap(),
        s["T_mm"][2].as_f64().unwrap(),
    );
    let rig = Pose::new(m3(&s["R"]), t);
    for alpha in ["0.0", "1.0"] {
        let want = &s["rectify"][alpha];
        let p = RectifyParams {
            alpha: Some(alpha.parse()?),
            ..Default::default()
        };
        let got = stereo_rectify(&l, &rc, &rig, Size::new(640, 480), &p)?;
        eprintln!(
            "alpha {alpha}: P1 {} P2 {} roi {:?} {:?}",
            got.p1, got.p2, got.roi1, got.roi2
        );
        assert!((got.r1 - m3(&want["R1"])).abs().max() < 1e-6);
        assert!((got.r2 - m3(&want["R2"])).abs().max() < 1e-6);
        for (g, key) in [(&got.p1, "P1"), (&got.p2, "P2")] {
            for i in 0..3 {
                for j in 0..4 {
                    let e = want[key][i][j].as_f64().unwrap();
                    assert!(
                        (g[(i, j)] - e).abs() <= 1e-3 * e.abs().max(1.0),
                        "{key}[{i}][{j}] {} vs {e}",
                        g[(i, j)]
                    );
                }
            }
        }
        for i in 0..4 {
            for j in 0..4 {
                let e = want["Q"][i][j].as_f64().unwrap();
                assert!(
                    (got.q[(i, j)] - e).abs() <= 1e-3 * e.abs().max(1e-3),
                    "Q[{i}][{j}]"
                );
            }
        }
        for (g, key) in [(got.roi1, "roi1"), (got.roi2, "roi2")] {
            let e: Vec<i64> = want[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_i64().unwrap())
                .collect();
            let gv = [g.x as i64, g.y as i64, g.width as i64, g.height as i64];
            for k in 0..4 {
                assert!((gv[k] - e[k]).abs() <= 1, "{key} {gv:?} vs {e:?}");
            }
        }
        // Epipolar check on the rectified OpenCV corners.
        let mut dy = Vec::new();
        for v in r["views_used"].as_array().unwrap() {
            let v = v.as_str().unwrap();
            let cl = r["corners"][format!("left{v}.jpg")].as_array().unwrap();
            let cr = r["corners"][format!("right{v}.jpg")].as_array().unwrap();
            for (a, b) in cl.iter().zip(cr) {
                let pa = Point2::new(a[0].as_f64().unwrap(), a[1].as_f64().unwrap());
                let pb = Point2::new(b[0].as_f64().unwrap(), b[1].as_f64().unwrap());
                let qa = rectify_point(&l, &got.r1, &got.p1, &pa).unwrap();
                let qb = rectify_point(&rc, &got.r2, &got.p2, &pb).unwrap();
                dy.push((qa.y - qb.y).abs());
            }
        }
        dy.sort_by(f64::total_cmp);
        let med = dy[dy.len() / 2];
        let want_med = want["epipolar_abs_dy_px"]["median"].as_f64().unwrap();
        eprintln!(
            "alpha {alpha}: median |dy| {med} (OpenCV {want_med}), max {}",
            dy[dy.len() - 1]
        );
        if alpha == "0.0" {
            assert!(med <= 0.10, "{med}");
        }
    }
    Ok(())
}
