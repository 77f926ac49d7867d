//! Synthetic calibration with known ground truth.
//!
//! 1. Exact projections of a 9×6 board seen from 8 poses through a known Brown–Conrady camera:
//!    calibration must recover every intrinsic to 1e-3 relative (the bar; with exact
//!    data the optimum is the truth, so this really checks convergence from the closed-form
//!    start) and reach an RMS below 1e-6 px.
//! 2. Rendered boards (8×8 supersampled, rounded to 8 bits) seen through a pinhole camera,
//!    calibrated with OpenCV's default model (k1 k2 p1 p2 k3 free): detection and calibration
//!    must recover fx, fy to 1e-3 relative (the bar) and cx, cy to 1e-3 of fx (the
//!    same angular precision; a principal-point error relative to cx itself would depend on
//!    where the centre is). Measured: fx, fy 7.8e-4, cx 0.37 px (6e-4 fx), cy 0.12 px, at
//!    0.053 px RMS, with σ(fx) = 0.45 px from the calibration itself: the estimate is within
//!    ~1σ of the truth. The earlier 2e-3 came from the renderer: with 4×4 supersampling and
//!    truncation to 8 bits the corners' RMS error was 0.062 px and correlated across views
//!    (fx off by 2.3σ); 12×12 supersampling gives the same numbers as 8×8 (0.052 px), so
//!    what is left is the detector's own sub-pixel error (the bilinear-resampling bias of
//!    `cornerSubPix`, shared with OpenCV; see the subpix unit tests).
//! 3. Stereo from exact projections recovers the baseline to 1e-6 mm.

use nalgebra::{Point2, Vector3};
use rayon::prelude::*;
use stereotype_calib::{
    Camera, ChessboardParams, DistortionModel, MonoCalibParams, StereoCalibParams, View,
    calibrate_mono, calibrate_stereo, chessboard_points, find_chessboard,
};
use stereotype_core::{Image, Size};
use stereotype_geom::Pose;

fn poses() -> Vec<Pose> {
    let r = [
        [0.2, -0.3, 0.05],
        [-0.25, 0.2, -0.1],
        [0.35, 0.1, 0.2],
        [-0.1, -0.4, 0.0],
        [0.05, 0.45, -0.15],
        [0.3, 0.3, 0.1],
        [-0.35, -0.1, 0.25],
        [0.0, 0.0, 0.4],
    ];
    r.iter()
        .enumerate()
        .map(|(i, v)| {
            Pose::from_rvec_t(
                &Vector3::new(v[0], v[1], v[2]),
                Vector3::new(-100.0 + 5.0 * i as f64, -60.0, 450.0 + 20.0 * i as f64),
            )
        })
        .collect()
}

fn views(cam: &Camera, poses: &[Pose]) -> Vec<View> {
    let obj = chessboard_points(9, 6, 25.0);
    poses
        .iter()
        .map(|p| View {
            object: obj.clone(),
            image: obj
                .iter()
                .map(|o| cam.project(&p.transform(&o.coords)).unwrap())
                .collect(),
        })
        .collect()
}

#[test]
fn exact_data_recovers_intrinsics() {
    let truth = Camera::with_distortion(
        DistortionModel::BrownConrady,
        610.0,
        605.0,
        322.0,
        238.0,
        &[-0.2, 0.08, 0.001, -0.0005, -0.01],
    )
    .unwrap();
    let v = views(&truth, &poses());
    let cal = calibrate_mono(&v, Size::new(640, 480), &MonoCalibParams::default(), None).unwrap();
    assert!(cal.rms_px < 1e-6, "{}", cal.rms_px);
    for (g, t) in cal.camera.params()[..4].iter().zip(&truth.params()[..4]) {
        assert!((g - t).abs() <= 1e-3 * t.abs(), "{g} vs {t}");
    }
    for (g, t) in cal.camera.params()[4..].iter().zip(&truth.params()[4..]) {
        assert!((g - t).abs() <= 1e-3 * t.abs().max(1e-2), "{g} vs {t}");
    }
}

#[test]
fn stereo_exact_data_recovers_baseline() {
    let l = Camera::pinhole(600.0, 600.0, 320.0, 240.0);
    let r = Camera::with_distortion(
        DistortionModel::BrownConrady,
        590.0,
        592.0,
        318.0,
        242.0,
        &[-0.1, 0.02, 0.0, 0.0, 0.0],
    )
    .unwrap();
    let rig = Pose::from_rvec_t(
        &Vector3::new(0.01, -0.02, 0.005),
        Vector3::new(-60.0, 0.5, 1.0),
    );
    let pl = poses();
    let pr: Vec<Pose> = pl.iter().map(|p| rig * *p).collect();
    let (lv, rv) = (views(&l, &pl), views(&r, &pr));
    let s = calibrate_stereo(&lv, &rv, &l, &r, &StereoCalibParams::default()).unwrap();
    assert!((s.right_from_left.translation - rig.translation).norm() < 1e-6);
    assert!(s.rms_px < 1e-6);
}

/// Renders the board (white margin of one square) through a pinhole camera, `ss`×`ss`
/// supersampled (box filter), rounded to 8 bits.
fn render(cam: &Camera, pose: &Pose, ss: usize) -> Image<u8> {
    let inv = pose.inverse();
    let kinv = cam.k().try_inverse().unwrap();
    // The board-frame ray of pixel (px, py) is r0 + px·rx + py·ry (linear in the pixel).
    let r0 = inv.rotate(&(kinv * Vector3::new(0.0, 0.0, 1.0)));
    let rx = inv.rotate(&(kinv * Vector3::new(1.0, 0.0, 0.0)));
    let ry = inv.rotate(&(kinv * Vector3::new(0.0, 1.0, 0.0)));
    let o = inv.translation;
    let step = 1.0 / ss as f64;
    Image::from_fn(640, 480, |x, y| {
        let mut acc = 0u32;
        for sy in 0..ss {
            let py = y as f64 - 0.5 + (sy as f64 + 0.5) * step;
            for sx in 0..ss {
                let px = x as f64 - 0.5 + (sx as f64 + 0.5) * step;
                let ray = r0 + rx * px + ry * py;
                let t = -o.z / ray.z;
                // Board squares: corners of the 9×6 inner grid at multiples of 25 mm; squares
                // from -25 to 250 (x) and -25 to 150 (y); a white margin of 25 mm around.
                let (u, v) = (
                    (o.x + ray.x * t) / 25.0 + 1.0,
                    (o.y + ray.y * t) / 25.0 + 1.0,
                );
                acc += if (0.0..10.0).contains(&u) && (0.0..7.0).contains(&v) {
                    if (u.floor() as i64 + v.floor() as i64) % 2 == 0 {
                        20
                    } else {
                        230
                    }
                } else if (-1.0..11.0).contains(&u) && (-1.0..8.0).contains(&v) {
                    230
                } else {
                    90
                };
            }
        }
        (f64::from(acc) / (ss * ss) as f64).round() as u8
    })
}

#[test]
fn rendered_boards_recover_pinhole_intrinsics() {
    let truth = Camera::pinhole(600.0, 598.0, 318.0, 243.0);
    let obj = chessboard_points(9, 6, 25.0);
    let mut v = Vec::new();
    // 8×8 supersampling: with the former 4×4 (and truncation to 8 bits) the renders' own
    // aliasing biased the corners enough to move fx by 2e-3.
    let imgs: Vec<Image<u8>> = poses().par_iter().map(|p| render(&truth, p, 8)).collect();
    for (p, img) in poses().iter().zip(&imgs) {
        let c: Vec<Point2<f64>> = find_chessboard(&img.view(), &ChessboardParams::default())
            .unwrap()
            .unwrap();
        // Detection order must follow the board frame up to OpenCV's convention; match it to
        // the projections by a nearest check of the first corner.
        let want0 = truth.project(&p.transform(&obj[0].coords)).unwrap();
        let c = if (c[0] - want0).norm() < 5.0 {
            c
        } else {
            c.into_iter().rev().collect()
        };
        v.push(View {
            object: obj.clone(),
            image: c,
        });
    }
    let p = MonoCalibParams {
        model: DistortionModel::BrownConrady,
        ..Default::default()
    };
    let cal = calibrate_mono(&v, Size::new(640, 480), &p, None).unwrap();
    let (g, t) = (cal.camera.params(), truth.params());
    for k in 0..2 {
        assert!(
            (g[k] - t[k]).abs() <= 1e-3 * t[k],
            "{} vs {} (rms {})",
            g[k],
            t[k],
            cal.rms_px
        );
    }
    // The principal point to 1e-3 of the focal length (the same angular precision).
    for k in 2..4 {
        assert!(
            (g[k] - t[k]).abs() <= 1e-3 * t[0],
            "{} vs {} (rms {})",
            g[k],
            t[k],
            cal.rms_px
        );
    }
}
