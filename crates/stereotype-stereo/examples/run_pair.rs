//! Runs a matcher on one pair, one warm-up frame then N timed ones (for profilers and
//! `benches/opencv_cpu_bench.py`): `run_pair L R bm|sgm3|sgm5|sgm8 NDISP N`.
//! Prints wall and process CPU milliseconds per frame (CPU time from `/proc/self/stat` on Linux:
//! on a loaded machine, CPU time of a 1-thread run is the steadier figure).
use stereotype_stereo::{BlockMatchParams, BlockMatcher, SgmMatcher, SgmParams, SgmPaths};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 6 {
        return Err("usage: run_pair L R bm|sgm3|sgm5|sgm8 NDISP N".into());
    }
    let l = stereotype_core::io::read_gray8(&a[1])?;
    let r = stereotype_core::io::read_gray8(&a[2])?;
    let nd: u32 = a[4].parse()?;
    let n: usize = a[5].parse()?;
    let mut out = stereotype_core::Image::filled(l.width(), l.height(), f32::NAN);
    let paths = match a[3].as_str() {
        "sgm3" => Some(SgmPaths::Three),
        "sgm5" => Some(SgmPaths::Five),
        "sgm8" => Some(SgmPaths::Eight),
        _ => None,
    };
    // The timer (wall and CPU) starts after the first, warm-up frame of the matcher.
    let mut cpu0 = 0.0;
    let mut t = std::time::Instant::now();
    if let Some(paths) = paths {
        let mut m = SgmMatcher::new(SgmParams {
            num_disparities: nd,
            paths,
            ..Default::default()
        })?;
        for i in 0..=n {
            if i == 1 {
                (cpu0, t) = (cpu_ms(), std::time::Instant::now());
            }
            m.compute(&l.view(), &r.view(), &mut out.view_mut())?;
        }
    } else {
        let p = BlockMatchParams {
            num_disparities: nd,
            block_size: 15,
            speckle_window_size: 100,
            speckle_range_px: 0.125,
            lr_max_diff: Some(1),
            ..Default::default()
        };
        let mut m = BlockMatcher::new(p)?;
        for i in 0..=n {
            if i == 1 {
                (cpu0, t) = (cpu_ms(), std::time::Instant::now());
            }
            m.compute(&l.view(), &r.view(), &mut out.view_mut())?;
        }
    }
    eprintln!(
        "{:.2} ms per frame, {:.2} CPU ms per frame",
        t.elapsed().as_secs_f64() * 1e3 / n as f64,
        (cpu_ms() - cpu0) / n as f64
    );
    Ok(())
}

/// User + system CPU time of this process in ms (0 where `/proc` is missing).
fn cpu_ms() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let f: Vec<&str> = s
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    // Fields 14 and 15 (utime, stime) are at 11 and 12 after the command name; 100 ticks/s.
    (tick(11) + tick(12)) * 10.0
}
