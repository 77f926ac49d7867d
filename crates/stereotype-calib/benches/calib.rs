//! Remap (1280×720 grey and RGB, precomputed fixed-point maps) and chessboard detection
//! (640×480 OpenCV sample image). Compare with `tools/opencv_remap_bench.py` and
//! `tools/opencv_chessboard_bench.py` run back to back (docs/bench/2026-12-13-calibration.md).

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Matrix3;
use stereotype_calib::{
    Camera, ChessboardParams, DistortionModel, FixedMap, find_chessboard, rectify_map,
    remap_fixed_gray, remap_fixed_gray_roi, remap_fixed_rgb,
};
use stereotype_core::{Image, Rect, Rgb8, Size};

/// The map of `tools/opencv_remap_bench.py`: undistortion of a 1280×720 camera with
/// K = [[900, 0, 640], [0, 900, 360], [0, 0, 1]], D = [-0.3, 0.1, 0.001, -0.001, 0].
pub fn bench_map() -> FixedMap {
    let cam = Camera::with_distortion(
        DistortionModel::BrownConrady,
        900.0,
        900.0,
        640.0,
        360.0,
        &[-0.3, 0.1, 0.001, -0.001, 0.0],
    )
    .unwrap();
    let m = rectify_map(&cam, &Matrix3::identity(), &cam.k(), Size::new(1280, 720)).unwrap();
    FixedMap::from_map(&m)
}

fn remap(c: &mut Criterion) {
    let map = bench_map();
    let grey = Image::<u8>::from_fn(1280, 720, |x, y| ((x * 7 + y * 3) % 256) as u8);
    let rgb = Image::<Rgb8>::from_fn(1280, 720, |x, y| {
        [(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8]
    });
    let mut out_g = Image::<u8>::new(1280, 720);
    let mut out_c = Image::<Rgb8>::new(1280, 720);
    // The keyboard band of examples/remap_time.rs (rows 440..680, columns 120..1160).
    let roi = Rect::new(120, 440, 1040, 240);
    let mut out_r = Image::<u8>::new(roi.width, roi.height);
    c.bench_function("remap_gray_roi_1040x240_t1", |b| {
        b.iter(|| remap_fixed_gray_roi(&grey.view(), &map, roi, &mut out_r.view_mut(), 0).unwrap())
    });
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        c.bench_function(&format!("remap_gray_1280x720_t{threads}"), |b| {
            b.iter(|| {
                pool.install(|| {
                    remap_fixed_gray(&grey.view(), &map, &mut out_g.view_mut(), 0).unwrap()
                })
            })
        });
        c.bench_function(&format!("remap_rgb_1280x720_t{threads}"), |b| {
            b.iter(|| {
                pool.install(|| {
                    remap_fixed_rgb(&rgb.view(), &map, &mut out_c.view_mut(), [0, 0, 0]).unwrap()
                })
            })
        });
    }
}

fn chessboard(c: &mut Criterion) {
    let Ok(Some(dir)) = stereotype_testkit::data_dir("calib/opencv_stereo_9x6") else {
        return;
    };
    let Ok(img) = stereotype_core::io::read_gray8(dir.join("left01.jpg")) else {
        return;
    };
    let p = ChessboardParams::default();
    c.bench_function("find_chessboard_left01_640x480", |b| {
        b.iter(|| find_chessboard(&img.view(), &p).unwrap().unwrap())
    });
    // Detection only: what cv2.findChessboardCorners does (tools/opencv_chessboard_bench.py).
    let detect = ChessboardParams { subpix: None, ..p };
    c.bench_function("find_chessboard_detect_left01_640x480", |b| {
        b.iter(|| find_chessboard(&img.view(), &detect).unwrap().unwrap())
    });
    // The same in thread CPU time (robust to a loaded machine: time spent preempted is not
    // counted); compare with the CPU figure of scripts/bench-calib.sh's OpenCV run.
    if thread_cpu_ns().is_some() {
        c.bench_function("find_chessboard_detect_left01_640x480_cpu", |b| {
            b.iter_custom(|iters| {
                let t0 = thread_cpu_ns().unwrap_or(0);
                for _ in 0..iters {
                    std::hint::black_box(find_chessboard(&img.view(), &detect).unwrap().unwrap());
                }
                std::time::Duration::from_nanos(thread_cpu_ns().unwrap_or(0).saturating_sub(t0))
            })
        });
    }
}

/// This thread's CPU time in ns (`/proc/thread-self/schedstat`, Linux), `None` elsewhere.
fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = remap, chessboard
}
criterion_main!(benches);
