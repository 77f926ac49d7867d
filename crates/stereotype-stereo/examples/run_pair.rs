//! Runs a matcher repeatedly on one pair (for profilers): `run_pair L R bm|sgm3|sgm5|sgm8 NDISP N`.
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
    let t = std::time::Instant::now();
    if let Some(paths) = paths {
        let mut m = SgmMatcher::new(SgmParams {
            num_disparities: nd,
            paths,
            ..Default::default()
        })?;
        for _ in 0..n {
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
        for _ in 0..n {
            m.compute(&l.view(), &r.view(), &mut out.view_mut())?;
        }
    }
    eprintln!(
        "{:.2} ms per frame",
        t.elapsed().as_secs_f64() * 1e3 / n as f64
    );
    Ok(())
}
