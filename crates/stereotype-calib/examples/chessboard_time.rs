//! Wall-clock timing of `find_chessboard` (9×6, default params, 1 thread) on one image, for
//! the bench doc; `scripts/bench-calib.sh` runs it beside `tools/opencv_chessboard_bench.py`.
//! Usage: chessboard_time IMAGE.
use stereotype_calib::{ChessboardParams, find_chessboard};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: chessboard_time IMAGE")?;
    let img = stereotype_core::io::read_gray8(&path)?;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    // With the final 23×23 sub-pixel refinement (what calibration uses) and without it (what
    // cv2.findChessboardCorners alone does; OpenCV's sample runs cornerSubPix afterwards).
    let with = ChessboardParams::default();
    let without = ChessboardParams {
        subpix: None,
        ..with
    };
    for (name, p) in [("with 23x23 subpix", with), ("detection only", without)] {
        let mut t: Vec<f64> = pool.install(|| {
            (0..30)
                .map(|_| {
                    let s = std::time::Instant::now();
                    let r = find_chessboard(&img.view(), &p);
                    let e = s.elapsed().as_secs_f64() * 1e3;
                    assert!(matches!(r, Ok(Ok(_))), "board not found");
                    e
                })
                .collect()
        });
        t.sort_by(f64::total_cmp);
        println!(
            "ours find_chessboard {}x{} ({name}): median {:.2} ms, min {:.2} ms",
            img.width(),
            img.height(),
            t[15],
            t[0]
        );
    }
    Ok(())
}
