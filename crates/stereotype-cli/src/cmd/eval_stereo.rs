//! `stereotype eval stereo`: scores a matcher on every scene under a folder with the protocol
//! of shared/tools/opencv_stereo_eval.py, so rows compare one to one with OpenCV's.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use stereotype_core::Image;
use stereotype_core::io::{self, DynImage};
use stereotype_stereo::metrics::{StereoScores, score};

use crate::cmd::disparity::MatcherArgs;
use crate::util::progress;

/// Score a stereo matcher on scenes with ground truth.
///
/// Walks DIR for scene folders (left.png, right.png, disp_gt.{png,pfm}, meta.json, optional
/// mask_nonocc.png; see shared/data/README.md). Protocol (opencv_stereo_eval.py): ndisp =
/// meta.json's ndisp rounded up to 16 (KITTI: 192); grey input; bad-N counts a valid-GT pixel as
/// bad when the output is invalid or |d − gt| > N; bad2_among_output uses pixels with an
/// output; density = % of valid-GT pixels with an output; ms = one timed run after a warm-up.
///
/// Examples:
///   stereotype eval stereo --data ../shared/data/stereo --algo sgm --json sgm.json
///   stereotype eval stereo --data ../shared/data/stereo --algo sgm --fill
///   stereotype eval stereo --data ../shared/data/stereo --algo bm --block 15
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Root folder of the scenes.
    #[arg(long)]
    data: PathBuf,
    #[command(flatten)]
    matcher: MatcherArgs,
    /// Machine-readable results (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
}

/// One scene's row.
#[derive(Debug, Clone)]
pub struct Row {
    /// Scene path relative to the root.
    pub scene: String,
    /// Disparities searched.
    pub ndisp: u32,
    /// Scores.
    pub s: StereoScores,
    /// Milliseconds of the timed run.
    pub ms: f64,
}

fn scenes_under(root: &Path, out: &mut Vec<PathBuf>) -> anyhow::Result<()> {
    if root.join("meta.json").is_file() && root.join("left.png").is_file() {
        out.push(root.to_path_buf());
    }
    let mut subs: Vec<PathBuf> = std::fs::read_dir(root)
        .with_context(|| format!("reading folder {}", root.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    subs.sort();
    for s in subs {
        scenes_under(&s, out)?;
    }
    Ok(())
}

fn load_gt(scene: &Path, meta: &serde_json::Value) -> anyhow::Result<Image<f32>> {
    let g = &meta["gt"];
    let file = g["file"]
        .as_str()
        .with_context(|| format!("{}: meta.json gt.file missing", scene.display()))?;
    let path = scene.join(file);
    if file.ends_with(".pfm") {
        let mut d = io::read_pfm(&path).with_context(|| format!("reading {}", path.display()))?;
        d.rows_mut().flatten().for_each(|v| {
            if !v.is_finite() {
                *v = f32::NAN;
            }
        });
        return Ok(d);
    }
    let scale = g["disp_scale"]
        .as_f64()
        .with_context(|| format!("{}: meta.json gt.disp_scale missing", scene.display()))?
        as f32;
    let raw = io::read(&path).with_context(|| format!("reading {}", path.display()))?;
    let f = |v: f32| if v > 0.0 { v / scale } else { f32::NAN };
    Ok(match raw {
        DynImage::Gray8(i) => i.map(|v| f(f32::from(v))),
        DynImage::Gray16(i) => i.map(|v| f(f32::from(v))),
        other => bail!(
            "{}: ground truth must be 8/16-bit grey, got {:?}",
            path.display(),
            other.kind()
        ),
    })
}

/// Runs `stereotype eval stereo`.
pub fn run(a: Args) -> anyhow::Result<()> {
    let mut scenes = Vec::new();
    scenes_under(&a.data, &mut scenes)?;
    if scenes.is_empty() {
        bail!(
            "no scene folders (meta.json + left.png) under {}",
            a.data.display()
        );
    }
    let bar = progress(scenes.len() as u64, "eval stereo");
    let mut rows = Vec::new();
    for scene in &scenes {
        let name = scene
            .strip_prefix(&a.data)
            .unwrap_or(scene)
            .display()
            .to_string();
        bar.set_message(name.clone());
        rows.push(eval_scene(&a.matcher, scene, name)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}", a.matcher.label())?;
    writeln!(
        out,
        "{:40} {:>7} {:>6} {:>6} {:>6} {:>10} {:>8} {:>7} {:>7}",
        "scene", "bad0.5", "bad1", "bad2", "bad4", "bad2nonocc", "bad2|out", "density", "ms"
    )?;
    for r in &rows {
        let nn =
            r.s.bad2_nonocc
                .map_or_else(|| format!("{:>10}", "-"), |v| format!("{v:10.2}"));
        writeln!(
            out,
            "{:40} {:7.2} {:6.2} {:6.2} {:6.2} {nn} {:8.2} {:7.1} {:7.1}",
            r.scene,
            r.s.bad0_5,
            r.s.bad1,
            r.s.bad2,
            r.s.bad4,
            r.s.bad2_among_output,
            r.s.density,
            r.ms
        )?;
    }
    let m = mean(&rows);
    let g = |k: &str| {
        m.get(k)
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(f64::NAN)
    };
    writeln!(
        out,
        "{:40} {:7.2} {:6.2} {:6.2} {:6.2} {:>10} {:8.2} {:7.1} {:7.1}",
        format!("MEAN over {} scenes", rows.len()),
        g("bad0.5"),
        g("bad1"),
        g("bad2"),
        g("bad4"),
        "",
        g("bad2_among_output"),
        g("density"),
        g("ms")
    )?;
    if let Some(p) = &a.json {
        let j = serde_json::json!({
            "algo": a.matcher.label(),
            "rows": rows.iter().map(row_json).collect::<Vec<_>>(),
            "mean": m,
        });
        crate::util::write_json(p, &j)?;
    }
    Ok(())
}

/// Matches and scores one scene.
pub fn eval_scene(m: &MatcherArgs, scene: &Path, name: String) -> anyhow::Result<Row> {
    let meta_path = scene.join("meta.json");
    let meta: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(&meta_path)
            .with_context(|| format!("reading {}", meta_path.display()))?,
    )
    .with_context(|| format!("parsing {}", meta_path.display()))?;
    let kitti = meta["collection"]
        .as_str()
        .unwrap_or("")
        .starts_with("kitti");
    let scene_nd = if kitti {
        192
    } else {
        meta["ndisp"].as_u64().unwrap_or(64) as u32
    };
    let nd = m.ndisp_or(scene_nd);
    let l = io::read_gray8(scene.join("left.png"))
        .with_context(|| format!("reading {}/left.png", scene.display()))?;
    let r = io::read_gray8(scene.join("right.png"))
        .with_context(|| format!("reading {}/right.png", scene.display()))?;
    let gt = load_gt(scene, &meta)?;
    let mask_path = scene.join("mask_nonocc.png");
    let mask = if mask_path.is_file() {
        Some(io::read_gray8(&mask_path)?)
    } else {
        None
    };
    let mut matcher = m.build(nd)?;
    let mut disp = Image::filled(l.width(), l.height(), f32::NAN);
    matcher
        .compute(&l.view(), &r.view(), &mut disp.view_mut())
        .with_context(|| format!("matching {name}"))?;
    let t = Instant::now();
    matcher.compute(&l.view(), &r.view(), &mut disp.view_mut())?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    let s = score(
        &disp.view(),
        &gt.view(),
        mask.as_ref().map(|m| m.view()).as_ref(),
    )
    .with_context(|| format!("scoring {name}"))?;
    Ok(Row {
        scene: name,
        ndisp: nd,
        s,
        ms,
    })
}

fn row_json(r: &Row) -> serde_json::Value {
    serde_json::json!({
        "scene": r.scene, "ndisp": r.ndisp,
        "bad0.5": r.s.bad0_5, "bad1": r.s.bad1, "bad2": r.s.bad2, "bad4": r.s.bad4,
        "bad2_nonocc": r.s.bad2_nonocc, "bad2_among_output": r.s.bad2_among_output,
        "density": r.s.density, "avg_abs_err": r.s.avg_abs_err, "ms": r.ms,
    })
}

/// Means over rows (bad2_nonocc over the rows that have it; null when none does).
pub fn mean(rows: &[Row]) -> serde_json::Map<String, serde_json::Value> {
    let n = rows.len().max(1) as f64;
    let avg = |f: &dyn Fn(&Row) -> f64| rows.iter().map(f).sum::<f64>() / n;
    let mut m = serde_json::Map::new();
    let put = |m: &mut serde_json::Map<String, serde_json::Value>, k: &str, v: f64| {
        m.insert(k.into(), serde_json::json!(v));
    };
    put(&mut m, "bad0.5", avg(&|r| r.s.bad0_5));
    put(&mut m, "bad1", avg(&|r| r.s.bad1));
    put(&mut m, "bad2", avg(&|r| r.s.bad2));
    put(&mut m, "bad4", avg(&|r| r.s.bad4));
    put(&mut m, "bad2_among_output", avg(&|r| r.s.bad2_among_output));
    put(&mut m, "density", avg(&|r| r.s.density));
    put(&mut m, "avg_abs_err", avg(&|r| r.s.avg_abs_err));
    put(&mut m, "ms", avg(&|r| r.ms));
    let nn: Vec<f64> = rows.iter().filter_map(|r| r.s.bad2_nonocc).collect();
    m.insert(
        "bad2_nonocc".into(),
        if nn.is_empty() {
            serde_json::Value::Null
        } else {
            serde_json::json!(nn.iter().sum::<f64>() / nn.len() as f64)
        },
    );
    m
}
