//! Writes our remap of the bench inputs (gray.png, rgb.png) for the agreement check in
//! `tools/opencv_remap_bench.py --ours DIR`. Usage: remap_dump DIR.
use nalgebra::Matrix3;
use stereotype_calib::{
    Camera, DistortionModel, FixedMap, rectify_map, remap_fixed_gray, remap_fixed_rgb,
};
use stereotype_core::{Image, Rgb8, Size};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::PathBuf::from(std::env::args().nth(1).ok_or("DIR")?);
    let cam = Camera::with_distortion(
        DistortionModel::BrownConrady,
        900.0,
        900.0,
        640.0,
        360.0,
        &[-0.3, 0.1, 0.001, -0.001, 0.0],
    )?;
    let map = FixedMap::from_map(&rectify_map(
        &cam,
        &Matrix3::identity(),
        &cam.k(),
        Size::new(1280, 720),
    )?);
    let grey = Image::<u8>::from_fn(1280, 720, |x, y| ((x * 7 + y * 3) % 256) as u8);
    let rgb = Image::<Rgb8>::from_fn(1280, 720, |x, y| {
        [(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8]
    });
    let mut g = Image::<u8>::new(1280, 720);
    remap_fixed_gray(&grey.view(), &map, &mut g.view_mut(), 0)?;
    let mut c = Image::<Rgb8>::new(1280, 720);
    remap_fixed_rgb(&rgb.view(), &map, &mut c.view_mut(), [0, 0, 0])?;
    std::fs::create_dir_all(&dir)?;
    stereotype_core::io::save(dir.join("gray.png"), &g.view())?;
    stereotype_core::io::save(dir.join("rgb.png"), &c.view())?;
    Ok(())
}
