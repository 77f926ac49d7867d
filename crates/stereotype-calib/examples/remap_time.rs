//! Quick wall-clock timing of the fixed-point remap (1280×720, 1 thread) for the bench doc.
use nalgebra::Matrix3;
use stereotype_calib::{
    Camera, DistortionModel, FixedMap, rectify_map, remap_fixed_gray, remap_fixed_rgb,
};
use stereotype_core::{Image, Rgb8, Size};

fn main() -> Result<(), Box<dyn std::error::Error>> {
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
    let mut c = Image::<Rgb8>::new(1280, 720);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut tg = Vec::new();
    let mut tc = Vec::new();
    pool.install(|| {
        for _ in 0..50 {
            let t = std::time::Instant::now();
            remap_fixed_gray(&grey.view(), &map, &mut g.view_mut(), 0).unwrap();
            tg.push(t.elapsed().as_secs_f64() * 1e3);
            let t = std::time::Instant::now();
            remap_fixed_rgb(&rgb.view(), &map, &mut c.view_mut(), [0, 0, 0]).unwrap();
            tc.push(t.elapsed().as_secs_f64() * 1e3);
        }
    });
    tg.sort_by(f64::total_cmp);
    tc.sort_by(f64::total_cmp);
    println!(
        "ours grey median {:.3} ms min {:.3}; rgb median {:.3} min {:.3}",
        tg[25], tg[0], tc[25], tc[0]
    );
    Ok(())
}
