//! Golden tests on the shared reference data (`$STEREOTYPE_DATA`).
//!
//! Tolerances: the maximum disparity and the valid fraction in each `meta.json` were measured
//! when the data was assembled and are printed there to 3 decimals (max disparity) and 4 decimals
//! (fraction), so we compare to half a unit of the last printed digit.

use stereotype_core::{io, stats::stats};
use stereotype_testkit::data_dir;

type Result = std::result::Result<(), Box<dyn std::error::Error>>;

fn meta(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("meta.json")).expect("meta.json readable");
    serde_json::from_str(&text).expect("meta.json is JSON")
}

#[test]
fn adirondack_pfm_size_and_max_disparity() -> Result {
    let Some(dir) = data_dir("stereo/middlebury2014q/Adirondack")? else {
        return Ok(());
    };
    let m = meta(&dir);
    let raw = io::read_pfm(dir.join("disp_gt.pfm"))?;
    assert_eq!(raw.width() as u64, m["width"].as_u64().unwrap());
    assert_eq!(raw.height() as u64, m["height"].as_u64().unwrap());
    // Unknown pixels are +inf in the file; load_disparity turns them into NaN.
    assert!(raw.rows().flatten().any(|v| v.is_infinite()));
    let disp = io::load_disparity(dir.join("disp_gt.pfm"), None)?;
    let s = stats(&disp.view(), f32::is_finite).unwrap();
    let want_max = m["gt"]["max_disparity"].as_f64().unwrap();
    assert!(
        (s.max[0] - want_max).abs() <= 5e-4,
        "max {} vs {want_max}",
        s.max[0]
    );
    let want_valid = m["gt"]["valid_fraction"].as_f64().unwrap();
    assert!(
        (s.valid_fraction() - want_valid).abs() <= 5e-5,
        "valid {} vs {want_valid}",
        s.valid_fraction()
    );
    Ok(())
}

#[test]
fn kitti_16bit_png_valid_fraction() -> Result {
    let Some(dir) = data_dir("stereo/kitti2015/000005_10")? else {
        return Ok(());
    };
    let m = meta(&dir);
    let disp = io::load_disparity(dir.join("disp_gt.png"), None)?; // no text chunk: KITTI's 256
    assert_eq!(disp.width() as u64, m["width"].as_u64().unwrap());
    let s = stats(&disp.view(), f32::is_finite).unwrap();
    let want_valid = m["gt"]["valid_fraction"].as_f64().unwrap();
    assert!(
        (s.valid_fraction() - want_valid).abs() <= 5e-5,
        "valid {} vs {want_valid}",
        s.valid_fraction()
    );
    let want_max = m["gt"]["max_disparity"].as_f64().unwrap();
    assert!(
        (s.max[0] - want_max).abs() <= 5e-4,
        "max {} vs {want_max}",
        s.max[0]
    );
    Ok(())
}

#[test]
fn kitti2012_grey_and_middlebury_rgb_load() -> Result {
    let Some(dir) = data_dir("stereo/kitti2012/000000_10")? else {
        return Ok(());
    };
    let img = io::read(dir.join("left.png"))?;
    assert_eq!(img.kind(), stereotype_core::PixelKind::Gray8);
    let Some(dir) = data_dir("stereo/middlebury2014q/Adirondack")? else {
        return Ok(());
    };
    let img = io::read(dir.join("left.png"))?;
    assert_eq!(img.kind(), stereotype_core::PixelKind::Rgb8);
    assert_eq!(img.size(), stereotype_core::Size::new(718, 496));
    Ok(())
}

#[test]
fn middlebury2001_8bit_gt_needs_and_uses_its_scale() -> Result {
    let Some(dir) = data_dir("stereo/middlebury2001/tsukuba")? else {
        return Ok(());
    };
    let path = dir.join("disp_gt.png");
    assert!(matches!(
        io::load_disparity(&path, None),
        Err(stereotype_core::CoreError::InvalidParam { .. })
    ));
    let d = io::load_disparity(&path, Some(16.0))?;
    let s = stats(&d.view(), f32::is_finite).unwrap();
    // Tsukuba's ground truth spans disparities 5..=14 (values 80..224 over 16 in the file).
    assert!(s.max[0] <= 16.0 && s.min[0] >= 1.0, "{s:?}");
    Ok(())
}

#[test]
fn calibration_jpeg_is_grey_640x480() -> Result {
    let Some(dir) = data_dir("calib/opencv_stereo_9x6")? else {
        return Ok(());
    };
    let img = io::read_gray8(dir.join("left01.jpg"))?;
    assert_eq!((img.width(), img.height()), (640, 480));
    Ok(())
}
