//! Chessboard detection on the 26 photos of the OpenCV stereo sample, against OpenCV 5.1's
//! corners (`findChessboardCorners` + `cornerSubPix` (11, 11), 30 it / eps 0.01).
//!
//! Tolerances (the issue's): RMS difference ≤ 0.05 px per image, max ≤ 0.2 px. Both refine
//! with the same gradient-orthogonality iteration and stopping rule from different starting
//! points (our grid vs OpenCV's quads), so they stop within ~eps of the same fixed point; the
//! JPEG decoders (zune-jpeg here, libjpeg in OpenCV) differ slightly too.

use nalgebra::Point2;
use stereotype_calib::{ChessboardParams, find_chessboard};

type R = Result<(), Box<dyn std::error::Error>>;

#[test]
fn all_26_images_match_opencv() -> R {
    let Some(dir) = stereotype_testkit::data_dir("calib/opencv_stereo_9x6")? else {
        return Ok(());
    };
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("opencv_reference.json"))?)?;
    let corners = r["corners"].as_object().unwrap();
    assert_eq!(corners.len(), 26);
    let mut worst_rms = 0.0f64;
    let mut worst_max = 0.0f64;
    for (name, want) in corners {
        let img = stereotype_core::io::read_gray8(dir.join(name))?;
        let got = find_chessboard(&img.view(), &ChessboardParams::default())?
            .map_err(|e| format!("{name}: {e}"))?;
        let want: Vec<Point2<f64>> = want
            .as_array()
            .unwrap()
            .iter()
            .map(|p| Point2::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
            .collect();
        assert_eq!(got.len(), want.len());
        let d: Vec<f64> = got.iter().zip(&want).map(|(a, b)| (a - b).norm()).collect();
        let rms = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt();
        let max = d.iter().copied().fold(0.0, f64::max);
        eprintln!("{name}: rms {rms:.4} max {max:.4}");
        worst_rms = worst_rms.max(rms);
        worst_max = worst_max.max(max);
        assert!(rms <= 0.05, "{name}: rms {rms}");
        assert!(max <= 0.2, "{name}: max {max}");
    }
    eprintln!("worst rms {worst_rms:.4} worst max {worst_max:.4}");
    Ok(())
}

fn left01() -> Result<Option<stereotype_core::Image<u8>>, Box<dyn std::error::Error>> {
    let Some(dir) = stereotype_testkit::data_dir("calib/opencv_stereo_9x6")? else {
        return Ok(None);
    };
    Ok(Some(stereotype_core::io::read_gray8(
        dir.join("left01.jpg"),
    )?))
}

/// The board in left01 spans x ≈ 244..520: cropping at x = 400 cuts it, and the remaining
/// partial grid must be reported, never returned as a wrong 9×6 grid.
#[test]
fn partly_outside_board_is_not_found() -> R {
    let Some(img) = left01()? else { return Ok(()) };
    let crop = img
        .view()
        .sub(stereotype_core::Rect::new(0, 0, 400, 480))?
        .to_image();
    let r = find_chessboard(&crop.view(), &ChessboardParams::default())?;
    assert!(r.is_err(), "{r:?}");
    Ok(())
}

/// Downscaled 8× (squares ≈ 4 px) the corners are too small to be X-junctions.
#[test]
fn too_small_board_is_not_found() -> R {
    let Some(img) = left01()? else { return Ok(()) };
    let small = stereotype_core::Image::<u8>::from_fn(80, 60, |x, y| {
        let mut s = 0u32;
        for dy in 0..8 {
            for dx in 0..8 {
                s += u32::from(img.row(8 * y + dy)[8 * x + dx]);
            }
        }
        (s / 64) as u8
    });
    let r = find_chessboard(&small.view(), &ChessboardParams::default())?;
    assert!(r.is_err(), "{r:?}");
    Ok(())
}

/// A 31×31 box blur (applied twice) leaves no ring with four sectors of contrast.
#[test]
fn blurred_board_is_not_found() -> R {
    let Some(img) = left01()? else { return Ok(()) };
    let mut cur = img.clone();
    for _ in 0..2 {
        let (w, h) = (cur.width(), cur.height());
        let src = cur.clone();
        cur = stereotype_core::Image::<u8>::from_fn(w, h, |x, y| {
            let (mut s, mut n) = (0u32, 0u32);
            for yy in y.saturating_sub(15)..(y + 16).min(h) {
                for xx in x.saturating_sub(15)..(x + 16).min(w) {
                    s += u32::from(src.row(yy)[xx]);
                    n += 1;
                }
            }
            (s / n) as u8
        });
    }
    let r = find_chessboard(&cur.view(), &ChessboardParams::default())?;
    assert!(r.is_err(), "{r:?}");
    Ok(())
}

#[test]
fn flat_image_reports_too_few_corners() -> R {
    let img = stereotype_core::Image::<u8>::filled(640, 480, 128);
    let r = find_chessboard(&img.view(), &ChessboardParams::default())?;
    assert!(
        matches!(
            r,
            Err(stereotype_calib::NotFound::TooFewCorners { found: 0, .. })
        ),
        "{r:?}"
    );
    let bad = ChessboardParams {
        cols: 2,
        ..Default::default()
    };
    assert!(find_chessboard(&img.view(), &bad).is_err());
    Ok(())
}
