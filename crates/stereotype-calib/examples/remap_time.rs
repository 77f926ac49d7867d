//! Wall-clock timing of the fixed-point remap (1280×720 grey and RGB, the map of
//! `tools/opencv_remap_bench.py`) on 1 and 2 threads, plus a keyboard-band region (ROI), for
//! the bench doc. `scripts/bench-calib.sh` runs it back to back with the OpenCV script.
use nalgebra::Matrix3;
use stereotype_calib::{
    Camera, DistortionModel, FixedMap, rectify_map, remap_fixed_gray, remap_fixed_gray_roi,
    remap_fixed_rgb, remap_fixed_rgb_roi,
};
use stereotype_core::{Image, Rect, Rgb8, Size};

fn time(runs: usize, mut f: impl FnMut()) -> (f64, f64) {
    for _ in 0..10 {
        f();
    }
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = std::time::Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[runs / 2], t[0])
}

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
    // A keyboard band: the lower third of the frame, 1040 columns.
    let roi = Rect::new(120, 440, 1040, 240);
    let mut gr = Image::<u8>::new(roi.width, roi.height);
    let mut cr = Image::<Rgb8>::new(roi.width, roi.height);
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        pool.install(|| {
            let (m, n) = time(200, || {
                remap_fixed_gray(&grey.view(), &map, &mut g.view_mut(), 0).unwrap()
            });
            println!("ours remap gray 1280x720 threads={threads}: median {m:.3} ms, min {n:.3} ms");
            let (m, n) = time(200, || {
                remap_fixed_rgb(&rgb.view(), &map, &mut c.view_mut(), [0, 0, 0]).unwrap()
            });
            println!("ours remap rgb 1280x720 threads={threads}: median {m:.3} ms, min {n:.3} ms");
            let (m, n) = time(200, || {
                remap_fixed_gray_roi(&grey.view(), &map, roi, &mut gr.view_mut(), 0).unwrap()
            });
            println!(
                "ours remap gray roi 1040x240 threads={threads}: median {m:.3} ms, min {n:.3} ms"
            );
            let (m, n) = time(200, || {
                remap_fixed_rgb_roi(&rgb.view(), &map, roi, &mut cr.view_mut(), [0, 0, 0]).unwrap()
            });
            println!(
                "ours remap rgb roi 1040x240 threads={threads}: median {m:.3} ms, min {n:.3} ms"
            );
        });
    }
    Ok(())
}
