//! Calibrates the shared OpenCV stereo set from its images and writes `rig.yaml` (for the
//! `cv2.FileStorage` check in docs/algorithms/calibration.md). Usage: write_rig DATA_DIR OUT.
use stereotype_calib::*;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut a = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(a.next().ok_or("data dir")?);
    let out = a.next().ok_or("out")?;
    let obj = chessboard_points(9, 6, 25.0);
    let (mut lv, mut rv) = (Vec::new(), Vec::new());
    for v in [
        "01", "02", "03", "04", "05", "06", "07", "08", "09", "11", "12", "13", "14",
    ] {
        for (side, vs) in [("left", &mut lv), ("right", &mut rv)] {
            let img = stereotype_core::io::read_gray8(dir.join(format!("{side}{v}.jpg")))?;
            let c = find_chessboard(&img.view(), &ChessboardParams::default())?
                .map_err(|e| e.to_string())?;
            vs.push(View {
                object: obj.clone(),
                image: c,
            });
        }
    }
    let size = stereotype_core::Size::new(640, 480);
    let l = calibrate_mono(&lv, size, &MonoCalibParams::default(), None)?;
    let r = calibrate_mono(&rv, size, &MonoCalibParams::default(), None)?;
    let s = calibrate_stereo(
        &lv,
        &rv,
        &l.camera,
        &r.camera,
        &StereoCalibParams::default(),
    )?;
    println!(
        "left rms {:.5} right rms {:.5} stereo rms {:.5} baseline {:.4} mm",
        l.rms_px,
        r.rms_px,
        s.rms_px,
        s.right_from_left.translation.norm()
    );
    println!(
        "left K {} {} {} {}",
        l.camera.fx, l.camera.fy, l.camera.cx, l.camera.cy
    );
    println!(
        "right K {} {} {} {}",
        r.camera.fx, r.camera.fy, r.camera.cx, r.camera.cy
    );
    let rect = stereo_rectify(
        &s.left,
        &s.right,
        &s.right_from_left,
        size,
        &RectifyParams {
            alpha: Some(0.0),
            ..Default::default()
        },
    )?;
    write_rig(
        &out,
        &Rig {
            left: s.left,
            right: s.right,
            right_from_left: s.right_from_left,
            essential: s.essential,
            fundamental: s.fundamental,
            rectification: Some(rect),
            image_size: size,
        },
    )?;
    Ok(())
}
