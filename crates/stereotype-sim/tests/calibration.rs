//! Calibration captures are good enough to calibrate the rig from: the calibration crate's
//! chessboard detector, mono and stereo calibration (OpenCV's method) run on rendered pairs
//! recover the simulator's true rig.
//!
//! Tolerances (10 pairs of a 9 × 6 board with 25 mm squares, 640 × 480, the quickstart rig and
//! its sensor noise, 9 samples per pixel; measured with 12 pairs at 16 spp: corner RMS ≤ 0.12 px,
//! calibration RMS 0.075 px, fx off by 0.02 % (left) and 0.07 % (right), principal points by
//! ≤ 0.2 px, the calibration's own σ ≈ 0.3 px on each):
//! - Detected corners vs the true projections: RMS < 0.2 px per view. The renderer quantises
//!   edge coverage to 1/spp and the sensor adds 1–2 levels of noise; sub-pixel refinement over a
//!   23 × 23 window averages both down, what is left is the detector's own bias on tilted boards.
//! - Focal lengths within 0.2 %, principal points within 1.5 px, and every one of the four
//!   within 4 σ of the calibration's own covariance; baseline within 0.3 % and the relative
//!   rotation within 0.1°. A pixel-centre convention off by 0.5 px, an unmodelled distortion,
//!   or left and right mixed up in the rig would each break these several times over.

use nalgebra::{Point2, Point3};
use stereotype_calib::{
    ChessboardParams, MonoCalibParams, StereoCalibParams, View, calibrate_mono, calibrate_stereo,
    chessboard_points, find_chessboard,
};
use stereotype_core::{Image, Rgb8, Size};
use stereotype_sim::calibration::CalibrationParams;
use stereotype_sim::{Scenario, Simulator};

fn gray(img: &Image<Rgb8>) -> Image<u8> {
    stereotype_core::color::gray_from_rgb(&img.view())
}

/// RMS distance between detected and true corners, trying both orders (a 180° ambiguity of the
/// detector is not an error of the renderer); the detected corners in the true order.
fn match_corners(found: &[Point2<f64>], truth: &[[f64; 2]]) -> (f64, Vec<Point2<f64>>) {
    let rms = |pts: &[Point2<f64>]| {
        let s: f64 = pts
            .iter()
            .zip(truth)
            .map(|(p, t)| (p.x - t[0]).powi(2) + (p.y - t[1]).powi(2))
            .sum();
        (s / truth.len() as f64).sqrt()
    };
    let rev: Vec<Point2<f64>> = found.iter().rev().copied().collect();
    let (a, b) = (rms(found), rms(&rev));
    if a <= b {
        (a, found.to_vec())
    } else {
        (b, rev)
    }
}

#[test]
fn calibrating_rendered_pairs_recovers_the_true_rig() {
    let sc = Scenario::builtin("quickstart").unwrap();
    let sim = Simulator::new(&sc, Some(21)).unwrap();
    let p = CalibrationParams {
        views: 10,
        spp: 9,
        ..CalibrationParams::default()
    };
    let views = sim.render_calibration(&p, &mut |_, _| {}).unwrap();
    assert_eq!(views.len(), 10);
    let obj: Vec<Point3<f64>> = chessboard_points(p.cols, p.rows, p.square_mm);
    let cp = ChessboardParams {
        cols: p.cols,
        rows: p.rows,
        ..ChessboardParams::default()
    };
    let (mut lv, mut rv) = (Vec::new(), Vec::new());
    let mut worst: f64 = 0.0;
    for v in &views {
        let lf = find_chessboard(&gray(&v.left).view(), &cp).unwrap();
        let rf = find_chessboard(&gray(&v.right).view(), &cp).unwrap();
        let (Ok(lf), Ok(rf)) = (lf, rf) else {
            continue;
        };
        let (le, lc) = match_corners(&lf, &v.left_corners);
        let (re, rc) = match_corners(&rf, &v.right_corners);
        worst = worst.max(le).max(re);
        lv.push(View {
            object: obj.clone(),
            image: lc,
        });
        rv.push(View {
            object: obj.clone(),
            image: rc,
        });
    }
    assert!(worst < 0.2, "corner RMS up to {worst:.3} px");
    assert!(lv.len() >= 9, "board found in only {} pairs", lv.len());

    let size = Size::new(sim.rig.left.width, sim.rig.left.height);
    let mp = MonoCalibParams::default();
    let lcal = calibrate_mono(&lv, size, &mp, None).unwrap();
    let rcal = calibrate_mono(&rv, size, &mp, None).unwrap();
    for (cal, truth, side) in [
        (&lcal, &sim.rig.left, "left"),
        (&rcal, &sim.rig.right, "right"),
    ] {
        let c = &cal.camera;
        let errs = [
            c.fx - truth.fx,
            c.fy - truth.fy,
            c.cx - truth.cx,
            c.cy - truth.cy,
        ];
        let msg = format!(
            "{side}: fx {:.2}/{:.2} fy {:.2}/{:.2} cx {:.2}/{:.2} cy {:.2}/{:.2} (σ {:?}), rms {:.3}",
            c.fx,
            truth.fx,
            c.fy,
            truth.fy,
            c.cx,
            truth.cx,
            c.cy,
            truth.cy,
            &cal.sigma[..4],
            cal.rms_px
        );
        assert!(errs[0].abs() < 0.002 * truth.fx, "{msg}");
        assert!(errs[1].abs() < 0.002 * truth.fy, "{msg}");
        assert!(errs[2].abs() < 1.5 && errs[3].abs() < 1.5, "{msg}");
        for (e, s) in errs.iter().zip(&cal.sigma) {
            assert!(e.abs() < 4.0 * s.max(0.05), "{msg}");
        }
    }
    let sp = StereoCalibParams::default();
    let s = calibrate_stereo(&lv, &rv, &lcal.camera, &rcal.camera, &sp).unwrap();
    let t = s.right_from_left.translation;
    let tt = sim.rig.right_from_left.t;
    let (b, bt) = (t.norm(), tt.norm());
    assert!(
        (b - bt).abs() < 0.003 * bt,
        "baseline {b:.3} mm vs {bt:.3} mm (T {t:?} vs {tt:?}), rms {:.3}",
        s.rms_px
    );
    // Relative rotation: angle of R_est · R_trueᵀ.
    let rt = sim.rig.right_from_left.r.0;
    let re = s.right_from_left.rotation;
    let mut trace = 0.0;
    for i in 0..3 {
        for k in 0..3 {
            trace += re[(i, k)] * rt[i][k];
        }
    }
    let angle = ((trace - 1.0) * 0.5).clamp(-1.0, 1.0).acos().to_degrees();
    assert!(angle < 0.1, "rotation off by {angle:.4}°");
}
