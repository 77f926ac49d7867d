//! HOG against `cv2.HOGDescriptor().compute` (defaults) on a 64×128 crop of basketball1.png.
//! The fixture comes from `fixtures/make_hog_fixture.py` (opencv-contrib-python-headless 5.1.0:
//! HOG is no longer in the main 5.x package). Measured max difference: 1.7e-4. The bar
//! is 1e-3 per value; OpenCV uses an approximate `atan2` (≈ 1e-4 rad) and float sums in another
//! order, so we expect ~1e-5 and assert the bar.

use stereotype_core::Rect;
use stereotype_features::{Hog, HogParams};

#[test]
fn hog_matches_opencv_default_descriptor() -> Result<(), Box<dyn std::error::Error>> {
    let Some(dir) = stereotype_testkit::data_dir("images/opencv_samples")? else {
        return Ok(());
    };
    let img = stereotype_core::io::read_gray8(dir.join("basketball1.png"))?;
    let crop = img.view().sub(Rect::new(300, 200, 64, 128))?.to_image();
    let want: Vec<f32> = std::fs::read_to_string(format!(
        "{}/tests/fixtures/hog_default_basketball1_x300_y200.txt",
        env!("CARGO_MANIFEST_DIR")
    ))?
    .lines()
    .map(str::parse)
    .collect::<Result<_, _>>()?;
    let got = Hog::new(HogParams::default())?.compute(&crop.view(), (0, 0))?;
    assert_eq!(got.len(), want.len());
    let max = got
        .iter()
        .zip(&want)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    eprintln!("max |ours - opencv| = {max:e}");
    assert!(max <= 1e-3, "max difference {max}");
    Ok(())
}
