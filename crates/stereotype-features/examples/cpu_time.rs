//! Process CPU time per call of FAST (t = 20, NMS) on graf1 tiled to 640×480 and 1920×1080 and
//! of ORB detect+compute (500 / 2000 features) on 640×480: the same inputs as
//! `benches/features.rs` and `scripts/opencv/features_cpu_bench.py`.
//!
//! CPU time (user + system of every thread of the process, from `/proc/self/stat`) is what a
//! call costs regardless of how many other processes share the cores, so on a loaded machine
//! it compares implementations better than wall time; run with `RAYON_NUM_THREADS=1` against
//! the script with one OpenCV thread. Rayon's idle spinning is counted against us.
//!
//! Run: `RAYON_NUM_THREADS=1 STEREOTYPE_DATA=/work/shared/data cargo run --release -p
//! stereotype-features --example cpu_time [seconds per case]`.

use stereotype_core::Image;
use stereotype_features::{FastDetector, FastParams, Orb, OrbParams};

/// utime + stime of this process, seconds (Linux; 0 elsewhere).
fn cpu_seconds() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let Some(rest) = s.rsplit_once(')').map(|(_, r)| r) else {
        return 0.0;
    };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // rest starts at field 3, so field k is f[k - 3]; the kernel's USER_HZ is 100.
    (ticks(14 - 3) + ticks(15 - 3)) / 100.0
}

fn input(photo: &Option<Image<u8>>, w: usize, h: usize) -> Image<u8> {
    match photo {
        Some(p) => Image::from_fn(w, h, |x, y| {
            *p.get(x % p.width(), y % p.height()).unwrap_or(&0)
        }),
        None => stereotype_testkit::textured_gray(w, h, 11),
    }
}

fn per_call(seconds: f64, mut f: impl FnMut() -> usize) -> (f64, usize) {
    let mut n = f();
    let t0 = cpu_seconds();
    let mut calls = 0usize;
    while cpu_seconds() - t0 < seconds {
        for _ in 0..10 {
            n = f();
        }
        calls += 10;
    }
    ((cpu_seconds() - t0) / calls as f64, n)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds: f64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    let photo = std::env::var("STEREOTYPE_DATA").ok().and_then(|d| {
        stereotype_core::io::read_gray8(format!("{d}/images/opencv_samples/graf1.png")).ok()
    });
    for (w, h) in [(640, 480), (1920, 1080)] {
        let img = input(&photo, w, h);
        let mut det = FastDetector::new(FastParams {
            threshold: 20,
            nonmax: true,
        })?;
        let (t, n) = per_call(seconds, || det.detect(&img.view()).len());
        println!("fast {w}x{h}: {:.3} ms CPU ({n} kps)", t * 1e3);
    }
    let img = input(&photo, 640, 480);
    for n in [500, 2000] {
        let mut orb = Orb::new(OrbParams {
            n_features: n,
            ..Default::default()
        })?;
        let (t, k) = per_call(seconds, || orb.detect_and_compute(&img.view()).0.len());
        println!("orb {n} 640x480: {:.3} ms CPU ({k} kps)", t * 1e3);
    }
    Ok(())
}
