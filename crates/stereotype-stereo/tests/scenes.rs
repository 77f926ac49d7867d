//! Golden and target tests on the shared real scenes (`$STEREOTYPE_DATA/stereo`), with the
//! protocol of `shared/tools/opencv_stereo_eval.py` (ndisp from meta.json rounded up to 16,
//! KITTI 192; bad-N counts invalid output as bad).
//!
//! - `golden_subset`: four small scenes, per-scene bad-2 / bad-2-among-output / density pinned
//!   in `tests/golden/scenes.json` (bless with `STEREOTYPE_BLESS=1`). Tolerance 0.05 percentage
//!   points: the algorithms are deterministic (fixed bands, integer costs), so any change beyond
//!   float summation noise is a behaviour change that must be re-blessed on purpose.
//! - `all_scenes_meet_targets` (`#[ignore]`, ~1 min in release): the means over all 41 scenes
//!   against the targets, which are OpenCV 5.1's own means on the same scenes
//!   (SGBM block 5: bad-2 26.1 %, among output 8.2 %, density 80.0 %; BM block 15: among output
//!   5.1 %, density 58.7 %).

use std::path::{Path, PathBuf};

use stereotype_core::{Image, io};
use stereotype_stereo::metrics::{StereoScores, score};
use stereotype_stereo::{BlockMatchParams, BlockMatcher, SgmMatcher, SgmParams};
use stereotype_testkit::golden::{self, Check};

type Res<T> = Result<T, Box<dyn std::error::Error>>;

#[derive(Clone, Copy, Debug)]
enum Algo {
    Bm,
    Sgm { fill: bool },
}

fn scenes(root: &Path) -> Res<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        if d.join("meta.json").is_file() && d.join("left.png").is_file() {
            out.push(d.clone());
        }
        for e in std::fs::read_dir(&d)? {
            let p = e?.path();
            if p.is_dir() {
                stack.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

fn load_gt(scene: &Path, meta: &serde_json::Value) -> Res<Image<f32>> {
    let file = meta["gt"]["file"].as_str().ok_or("gt.file")?;
    let path = scene.join(file);
    if file.ends_with(".pfm") {
        return Ok(io::load_disparity(&path, None)?);
    }
    let scale = meta["gt"]["disp_scale"].as_f64().ok_or("disp_scale")? as f32;
    Ok(io::read_disparity_png(&path, Some(scale))?)
}

fn eval(scene: &Path, algo: Algo) -> Res<StereoScores> {
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(scene.join("meta.json"))?)?;
    let kitti = meta["collection"]
        .as_str()
        .unwrap_or("")
        .starts_with("kitti");
    let nd = if kitti {
        192
    } else {
        meta["ndisp"].as_u64().unwrap_or(64) as u32
    }
    .div_ceil(16)
        * 16;
    let l = io::read_gray8(scene.join("left.png"))?;
    let r = io::read_gray8(scene.join("right.png"))?;
    let gt = load_gt(scene, &meta)?;
    let mask_p = scene.join("mask_nonocc.png");
    let mask = if mask_p.is_file() {
        Some(io::read_gray8(&mask_p)?)
    } else {
        None
    };
    let d = match algo {
        Algo::Bm => BlockMatcher::new(bm_protocol(nd))?.compute_alloc(&l.view(), &r.view())?,
        Algo::Sgm { fill } => SgmMatcher::new(SgmParams {
            num_disparities: nd,
            fill_holes: fill,
            ..Default::default()
        })?
        .compute_alloc(&l.view(), &r.view())?,
    };
    Ok(score(
        &d.view(),
        &gt.view(),
        mask.as_ref().map(|m| m.view()).as_ref(),
    )?)
}

/// OpenCV's BM as opencv_stereo_eval.py configures it (speckleRange 2 on 16× values = 0.125 px).
fn bm_protocol(nd: u32) -> BlockMatchParams {
    BlockMatchParams {
        num_disparities: nd,
        block_size: 15,
        uniqueness_ratio: 15,
        texture_threshold: 10,
        speckle_window_size: 100,
        speckle_range_px: 0.125,
        lr_max_diff: Some(1),
        match_left_border: true,
        ..Default::default()
    }
}

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/scenes.json")
}

#[test]
fn golden_subset() -> Res<()> {
    let Some(root) = stereotype_testkit::data_dir("stereo")? else {
        return Ok(());
    };
    for name in [
        "middlebury2001/tsukuba",
        "middlebury2001/venus",
        "middlebury2003/cones",
        "middlebury2014q/Teddy",
    ] {
        let scene = root.join(name);
        for (tag, algo) in [
            ("bm", Algo::Bm),
            ("sgm", Algo::Sgm { fill: false }),
            ("sgm_fill", Algo::Sgm { fill: true }),
        ] {
            let s = eval(&scene, algo)?;
            let g = golden_path();
            golden::check(
                &g,
                &format!("{name}.{tag}.bad2"),
                s.bad2,
                Check::Close(0.05),
            )?;
            golden::check(
                &g,
                &format!("{name}.{tag}.bad2_among_output"),
                s.bad2_among_output,
                Check::Close(0.05),
            )?;
            golden::check(
                &g,
                &format!("{name}.{tag}.density"),
                s.density,
                Check::Close(0.05),
            )?;
        }
    }
    Ok(())
}

fn means(root: &Path, algo: Algo) -> Res<[f64; 3]> {
    let all = scenes(root)?;
    assert_eq!(
        all.len(),
        41,
        "the shared data has 41 scenes with ground truth"
    );
    let mut m = [0.0; 3];
    for s in &all {
        let r = eval(s, algo)?;
        println!(
            "{:?} {:40} bad2 {:6.2} out {:6.2} dens {:5.1}",
            algo,
            s.strip_prefix(root)?.display(),
            r.bad2,
            r.bad2_among_output,
            r.density
        );
        m[0] += r.bad2 / 41.0;
        m[1] += r.bad2_among_output / 41.0;
        m[2] += r.density / 41.0;
    }
    println!(
        "{algo:?} MEAN bad2 {:.2} among output {:.2} density {:.1}",
        m[0], m[1], m[2]
    );
    Ok(m)
}

#[test]
#[ignore = "all 41 scenes: run with --release -- --ignored"]
fn all_scenes_meet_targets() -> Res<()> {
    let Some(root) = stereotype_testkit::data_dir("stereo")? else {
        return Ok(());
    };
    let bm = means(&root, Algo::Bm)?;
    let sgm = means(&root, Algo::Sgm { fill: false })?;
    let fill = means(&root, Algo::Sgm { fill: true })?;
    assert!(
        fill[0] <= 16.0,
        "SGM with filling: bad-2 {:.2} > 16",
        fill[0]
    );
    assert!(
        sgm[1] <= 7.0 && sgm[2] >= 80.0,
        "SGM: among output {:.2} (≤ 7), density {:.1} (≥ 80)",
        sgm[1],
        sgm[2]
    );
    assert!(
        bm[1] <= 5.1 && bm[2] >= 58.7,
        "BM: among output {:.2} (≤ 5.1), density {:.1} (≥ 58.7)",
        bm[1],
        bm[2]
    );
    Ok(())
}
