//! Calibration against OpenCV 5.1 on the OpenCV stereo sample (`calib/opencv_stereo_9x6`).
//!
//! Corners are OpenCV's own (from `opencv_reference.json`), so these tests isolate the
//! estimation from detection. Tolerances are the issue's: RMS within 1% of OpenCV's, focal
//! lengths and principal point within 0.3%, stereo baseline within 0.3%. Both solvers minimise
//! the same cost from similar starts, so they should meet at the same optimum; the margins
//! cover different stopping rules (OpenCV stops after 30 iterations).

use nalgebra::Point2;
use stereotype_calib::{
    MonoCalibParams, StereoCalibParams, View, calibrate_mono, calibrate_stereo, chessboard_points,
};
use stereotype_core::Size;

type R = Result<(), Box<dyn std::error::Error>>;

fn reference() -> Result<Option<serde_json::Value>, Box<dyn std::error::Error>> {
    let Some(dir) = stereotype_testkit::data_dir("calib/opencv_stereo_9x6")? else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(dir.join("opencv_reference.json"))?;
    Ok(Some(serde_json::from_str(&text)?))
}

fn views(r: &serde_json::Value, side: &str) -> Vec<View> {
    let obj = chessboard_points(9, 6, 25.0);
    r["views_used"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            let name = format!("{side}{}.jpg", v.as_str().unwrap());
            let image = r["corners"][&name]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| Point2::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
                .collect();
            View {
                object: obj.clone(),
                image,
            }
        })
        .collect()
}

fn check_mono(r: &serde_json::Value, side: &str, key: &str, params: &MonoCalibParams) -> R {
    let v = views(r, side);
    let cal = calibrate_mono(&v, Size::new(640, 480), params, None)?;
    let want = &r[key];
    let rms = want["rms_px"].as_f64().unwrap();
    let k = &want["K"];
    let f = |i: usize, j: usize| k[i][j].as_f64().unwrap();
    let got = [cal.camera.fx, cal.camera.fy, cal.camera.cx, cal.camera.cy];
    let exp = [f(0, 0), f(1, 1), f(0, 2), f(1, 2)];
    eprintln!(
        "{side} {key}: rms {} vs {rms}; K {got:?} vs {exp:?}; sigma {:?}",
        cal.rms_px, cal.sigma
    );
    assert!(
        (cal.rms_px - rms).abs() <= 0.01 * rms,
        "rms {} vs {rms}",
        cal.rms_px
    );
    for (g, e) in got.iter().zip(exp) {
        assert!((g - e).abs() <= 0.003 * e, "{g} vs {e}");
    }
    let pv = want["per_view_rms_px"].as_object().unwrap();
    for (i, (_, e)) in pv.iter().enumerate() {
        let e = e.as_f64().unwrap();
        assert!(
            (cal.per_view_rms_px[i] - e).abs() < 0.02 * e + 0.005,
            "view {i}: {} vs {e}",
            cal.per_view_rms_px[i]
        );
    }
    Ok(())
}

#[test]
fn mono_default_flags_match_opencv() -> R {
    let Some(r) = reference()? else { return Ok(()) };
    check_mono(&r, "left", "left_mono_default", &MonoCalibParams::default())?;
    check_mono(
        &r,
        "right",
        "right_mono_default",
        &MonoCalibParams::default(),
    )
}

#[test]
fn mono_fix_aspect_ratio_matches_opencv() -> R {
    let Some(r) = reference()? else { return Ok(()) };
    let p = MonoCalibParams {
        fix_aspect_ratio: true,
        ..Default::default()
    };
    check_mono(&r, "left", "left_mono_FIX_ASPECT_RATIO", &p)?;
    check_mono(&r, "right", "right_mono_FIX_ASPECT_RATIO", &p)
}

fn stereo_check(key: &str, params: &StereoCalibParams) -> R {
    let Some(r) = reference()? else { return Ok(()) };
    let (lv, rv) = (views(&r, "left"), views(&r, "right"));
    let size = Size::new(640, 480);
    let l = calibrate_mono(&lv, size, &MonoCalibParams::default(), None)?;
    let rr = calibrate_mono(&rv, size, &MonoCalibParams::default(), None)?;
    let s = calibrate_stereo(&lv, &rv, &l.camera, &rr.camera, params)?;
    let want = &r[key];
    let rms = want["rms_px"].as_f64().unwrap();
    let base = want["baseline_mm"].as_f64().unwrap();
    let got_base = s.right_from_left.translation.norm();
    eprintln!(
        "{key}: rms {} vs {rms}; baseline {got_base} vs {base}; T {:?} σT {:?}",
        s.rms_px, s.right_from_left.translation, s.sigma_t_mm
    );
    assert!((s.rms_px - rms).abs() <= 0.01 * rms);
    assert!((got_base - base).abs() <= 0.003 * base);
    let rw = &want["R"];
    for i in 0..3 {
        for j in 0..3 {
            let e = rw[i][j].as_f64().unwrap();
            assert!(
                (s.right_from_left.rotation[(i, j)] - e).abs() < 1e-3,
                "R[{i}][{j}]"
            );
        }
    }
    // F: compare after the same normalisation (F[2][2] = 1) on the dominant entries.
    let fw = &want["F"];
    for (i, j) in [(0, 2), (1, 2), (2, 0), (2, 1)] {
        let e = fw[i][j].as_f64().unwrap();
        assert!(
            (s.fundamental[(i, j)] - e).abs() <= 0.02 * e.abs(),
            "F[{i}][{j}] {} vs {e}",
            s.fundamental[(i, j)]
        );
    }
    Ok(())
}

#[test]
fn stereo_fixed_intrinsics_matches_opencv() -> R {
    stereo_check("stereo_FIX_INTRINSIC", &StereoCalibParams::default())
}

#[test]
fn stereo_joint_refinement_matches_opencv() -> R {
    stereo_check(
        "stereo_joint",
        &StereoCalibParams {
            fix_intrinsics: false,
            ..Default::default()
        },
    )
}

/// View 02 has OpenCV per-view RMS 1.217 px against a median of 0.20: it must be reported as an
/// outlier, and `reject_outliers` must drop it and lower the overall RMS below OpenCV's
/// all-view 0.408 px.
#[test]
fn outlier_view_is_reported_and_rejected() -> R {
    let Some(r) = reference()? else { return Ok(()) };
    let v = views(&r, "left");
    let size = Size::new(640, 480);
    let all = calibrate_mono(&v, size, &MonoCalibParams::default(), None)?;
    assert_eq!(all.outliers, vec![1]);
    assert!(all.rejected.is_empty());
    let p = MonoCalibParams {
        reject_outliers: true,
        ..Default::default()
    };
    let rej = calibrate_mono(&v, size, &p, None)?;
    assert_eq!(rej.rejected, vec![1]);
    assert!(rej.camera_from_board[1].is_none());
    assert!(
        rej.rms_px < 0.9 * all.rms_px,
        "{} vs {}",
        rej.rms_px,
        all.rms_px
    );
    assert!(rej.per_view_rms_px[1] > 1.0);
    Ok(())
}

#[test]
fn bad_inputs_are_errors() {
    let obj = chessboard_points(9, 6, 25.0);
    let v = View {
        object: obj.clone(),
        image: vec![Point2::new(1.0, 1.0); 10],
    };
    assert!(
        calibrate_mono(
            &[v.clone(), v.clone(), v],
            Size::new(640, 480),
            &MonoCalibParams::default(),
            None
        )
        .is_err()
    );
    let good = View {
        object: obj.clone(),
        image: obj.iter().map(|p| Point2::new(p.x, p.y)).collect(),
    };
    assert!(
        calibrate_mono(
            &[good.clone(), good],
            Size::new(640, 480),
            &MonoCalibParams::default(),
            None
        )
        .is_err()
    );
    let bad = MonoCalibParams {
        outlier_factor: 0.5,
        ..Default::default()
    };
    assert!(bad.validate().is_err());
}
