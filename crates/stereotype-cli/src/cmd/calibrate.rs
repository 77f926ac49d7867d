//! `stereotype calibrate mono|stereo`: chessboard calibration of one camera or a stereo rig.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use nalgebra::Vector3;
use serde_json::json;
use stereotype_calib::files::{Rig, camera_to_yaml, write_rig};
use stereotype_calib::rectify::rectify_point;
use stereotype_calib::{
    Camera, ChessboardParams, DistortionModel, MonoCalibParams, MonoCalibration, RectifyParams,
    StereoCalibParams, StereoCalibration, View, calibrate_mono, calibrate_stereo,
    chessboard_points, find_chessboard, stereo_rectify,
};
use stereotype_core::{Image, Rgb8, Size, draw};

/// Calibrate a camera or a stereo rig from chessboard photos.
///
/// Examples:
///   stereotype calibrate mono 'calib/left*.jpg' --board 9x6 --square 25mm --out left.yaml
///   stereotype calibrate stereo --left 'calib/left*.jpg' --right 'calib/right*.jpg' --out rig.yaml --json -
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    #[command(subcommand)]
    mode: Mode,
}

#[derive(Debug, clap::Subcommand)]
enum Mode {
    /// Calibrate one camera (Zhang's method, OpenCV calibrateCamera).
    Mono(MonoArgs),
    /// Calibrate a stereo rig (OpenCV stereoCalibrate + stereoRectify).
    Stereo(StereoArgs),
}

#[derive(Debug, clap::Args)]
struct BoardArgs {
    /// Inner corners of the chessboard, COLSxROWS.
    #[arg(long, default_value = "9x6")]
    board: String,
    /// Square side with unit (mm, cm, m; a bare number is mm).
    #[arg(long, default_value = "25mm")]
    square: String,
    /// Keep cx, cy at the image centre (CALIB_FIX_PRINCIPAL_POINT).
    #[arg(long)]
    fix_principal_point: bool,
    /// Keep fx/fy = 1 (CALIB_FIX_ASPECT_RATIO).
    #[arg(long)]
    fix_aspect_ratio: bool,
    /// p1 = p2 = 0 (CALIB_ZERO_TANGENT_DIST).
    #[arg(long)]
    zero_tangential: bool,
    /// k3 = 0 (CALIB_FIX_K3).
    #[arg(long)]
    fix_k3: bool,
    /// Rational model k1..k6 (CALIB_RATIONAL_MODEL).
    #[arg(long)]
    rational: bool,
    /// Drop views whose RMS exceeds 3x the median and calibrate again.
    #[arg(long)]
    reject: bool,
    /// Write the machine-readable report here (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long)]
    force: bool,
}

#[derive(Debug, clap::Args)]
struct MonoArgs {
    /// Images (files or glob patterns such as 'left*.jpg').
    #[arg(required = true)]
    images: Vec<String>,
    #[command(flatten)]
    board: BoardArgs,
    /// Output camera file (OpenCV FileStorage YAML).
    #[arg(long, default_value = "camera.yaml")]
    out: PathBuf,
    /// PNG of the per-view reprojection residuals (×50) drawn on the first image.
    #[arg(long)]
    residuals: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct StereoArgs {
    /// Left images (files or globs), paired in sorted order with --right.
    #[arg(long, required = true, num_args = 1..)]
    left: Vec<String>,
    /// Right images (files or globs).
    #[arg(long, required = true, num_args = 1..)]
    right: Vec<String>,
    #[command(flatten)]
    board: BoardArgs,
    /// Refine both cameras' intrinsics jointly with the extrinsics.
    #[arg(long)]
    refine_intrinsics: bool,
    /// Rectification alpha (0 = only valid pixels, 1 = all pixels).
    #[arg(long, default_value_t = 0.0)]
    alpha: f64,
    /// Output rig file (OpenCV FileStorage YAML).
    #[arg(long, default_value = "rig.yaml")]
    out: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.mode {
        Mode::Mono(a) => run_mono(a),
        Mode::Stereo(a) => run_stereo(a),
    }
}

/// Expands `*` / `?` patterns in the file-name part; plain paths pass through.
pub(crate) fn expand(patterns: &[String]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in patterns {
        if !p.contains('*') && !p.contains('?') {
            out.push(PathBuf::from(p));
            continue;
        }
        let path = Path::new(p);
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let pat = path.file_name().and_then(|f| f.to_str()).unwrap_or("");
        let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
            .with_context(|| format!("listing {}", dir.display()))?
            .filter_map(|e| e.ok())
            .filter(|e| {
                e.file_name()
                    .to_str()
                    .is_some_and(|n| wildcard(pat.as_bytes(), n.as_bytes()))
            })
            .map(|e| e.path())
            .collect();
        if found.is_empty() {
            bail!("no file matches {p}");
        }
        found.sort();
        out.extend(found);
    }
    Ok(out)
}

fn wildcard(p: &[u8], s: &[u8]) -> bool {
    match (p.first(), s.first()) {
        (None, None) => true,
        (Some(b'*'), _) => wildcard(&p[1..], s) || (!s.is_empty() && wildcard(p, &s[1..])),
        (Some(b'?'), Some(_)) => wildcard(&p[1..], &s[1..]),
        (Some(a), Some(b)) if a == b => wildcard(&p[1..], &s[1..]),
        _ => false,
    }
}

fn parse_board(s: &str) -> anyhow::Result<(usize, usize)> {
    let (a, b) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--board {s}: expected COLSxROWS, e.g. 9x6"))?;
    let (c, r) = (a.trim().parse::<usize>(), b.trim().parse::<usize>());
    match (c, r) {
        (Ok(c), Ok(r)) if c >= 3 && r >= 3 => Ok((c, r)),
        _ => bail!("--board {s}: expected COLSxROWS with at least 3x3 inner corners"),
    }
}

fn parse_square_mm(s: &str) -> anyhow::Result<f64> {
    let t = s.trim();
    let (num, scale) = if let Some(v) = t.strip_suffix("mm") {
        (v, 1.0)
    } else if let Some(v) = t.strip_suffix("cm") {
        (v, 10.0)
    } else if let Some(v) = t.strip_suffix('m') {
        (v, 1000.0)
    } else {
        (t, 1.0)
    };
    let v: f64 = num
        .trim()
        .parse()
        .with_context(|| format!("--square {s}: expected a length such as 25mm"))?;
    if !(v.is_finite() && v > 0.0) {
        bail!("--square {s}: expected a positive length");
    }
    Ok(v * scale)
}

fn mono_params(b: &BoardArgs) -> MonoCalibParams {
    MonoCalibParams {
        model: if b.rational {
            DistortionModel::Rational
        } else {
            DistortionModel::BrownConrady
        },
        fix_principal_point: b.fix_principal_point,
        fix_aspect_ratio: b.fix_aspect_ratio,
        zero_tangential: b.zero_tangential,
        fix_k3: b.fix_k3,
        reject_outliers: b.reject,
        ..Default::default()
    }
}

struct Detected {
    path: PathBuf,
    size: Size,
    corners: Result<Vec<nalgebra::Point2<f64>>, String>,
}

fn detect_all(
    paths: &[PathBuf],
    cols: usize,
    rows: usize,
    what: &str,
) -> anyhow::Result<Vec<Detected>> {
    let bar = crate::util::progress(paths.len() as u64, what);
    let params = ChessboardParams {
        cols,
        rows,
        ..Default::default()
    };
    let mut out = Vec::with_capacity(paths.len());
    for p in paths {
        let img = stereotype_core::io::read_gray8(p)
            .with_context(|| format!("reading {}", p.display()))?;
        let r = find_chessboard(&img.view(), &params)?;
        out.push(Detected {
            path: p.clone(),
            size: img.size(),
            corners: r.map_err(|e| e.to_string()),
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    if let Some(d) = out.iter().find(|d| d.size != out[0].size) {
        bail!(
            "{} is {}, but {} is {}: all images must have one size",
            d.path.display(),
            d.size,
            out[0].path.display(),
            out[0].size
        );
    }
    Ok(out)
}

fn cam_json(c: &Camera) -> serde_json::Value {
    json!({"fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy, "dist": c.distortion(), "model": format!("{:?}", c.model)})
}

fn sigma_json(s: &[f64]) -> serde_json::Value {
    json!({"fx": s[0], "fy": s[1], "cx": s[2], "cy": s[3], "dist": &s[4..]})
}

fn write_json(path: &Path, v: &serde_json::Value, force: bool) -> anyhow::Result<()> {
    let text = serde_json::to_string_pretty(v)?;
    if path == Path::new("-") {
        writeln!(std::io::stdout(), "{text}")?;
    } else {
        crate::util::check_output(path, force)?;
        std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn print_params(out: &mut impl Write, c: &Camera, s: &[f64]) -> std::io::Result<()> {
    let names: &[&str] = match c.model {
        DistortionModel::Rational => &[
            "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6",
        ],
        DistortionModel::KannalaBrandt => &["fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"],
        _ => &["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"],
    };
    for ((n, v), sg) in names.iter().zip(c.params()).zip(s) {
        writeln!(out, "  {n:>3} = {v:>14.6} ± {sg:.6}")?;
    }
    Ok(())
}

/// Runs detection + mono calibration; returns the detections, the used-view mapping and result.
fn mono_core(
    det: &[Detected],
    cols: usize,
    rows: usize,
    square: f64,
    params: &MonoCalibParams,
) -> anyhow::Result<(Vec<usize>, Vec<View>, MonoCalibration)> {
    let obj = chessboard_points(cols, rows, square);
    let mut idx = Vec::new();
    let mut views = Vec::new();
    for (k, d) in det.iter().enumerate() {
        if let Ok(c) = &d.corners {
            idx.push(k);
            views.push(View {
                object: obj.clone(),
                image: c.clone(),
            });
        }
    }
    if views.len() < 3 {
        bail!(
            "the board was found in {} of {} images; calibration needs at least 3",
            views.len(),
            det.len()
        );
    }
    let cal = calibrate_mono(&views, det[0].size, params, None)?;
    Ok((idx, views, cal))
}

fn per_view_table(
    out: &mut impl Write,
    det: &[Detected],
    idx: &[usize],
    cal: &MonoCalibration,
) -> anyhow::Result<Vec<serde_json::Value>> {
    let mut rows = Vec::new();
    writeln!(out, "{:<28} {:>6} {:>9}  note", "image", "found", "rms_px")?;
    for (k, d) in det.iter().enumerate() {
        let name = d
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let v = idx.iter().position(|&i| i == k);
        match (&d.corners, v) {
            (Ok(_), Some(v)) => {
                let rejected = cal.rejected.contains(&v);
                let outlier = cal.outliers.contains(&v);
                let note = if rejected {
                    "rejected: RMS > 3x median"
                } else if outlier {
                    "outlier: RMS > 3x median (use --reject to drop)"
                } else {
                    ""
                };
                writeln!(
                    out,
                    "{name:<28} {:>6} {:>9.4}  {note}",
                    "yes", cal.per_view_rms_px[v]
                )?;
                rows.push(json!({"image": name, "found": true, "rms_px": cal.per_view_rms_px[v], "rejected": rejected, "outlier": outlier}));
            }
            (Err(reason), _) => {
                writeln!(out, "{name:<28} {:>6} {:>9}  {reason}", "no", "-")?;
                rows.push(json!({"image": name, "found": false, "rms_px": null, "rejected": false, "reason": reason}));
            }
            (Ok(_), None) => {}
        }
    }
    Ok(rows)
}

fn residual_png(
    path: &Path,
    first: &Path,
    views: &[View],
    cal: &MonoCalibration,
    force: bool,
) -> anyhow::Result<()> {
    crate::util::check_output(path, force)?;
    let grey = stereotype_core::io::read_gray8(first)?;
    let mut img: Image<Rgb8> = grey.map(|v| {
        let g = v / 2 + 64;
        [g, g, g]
    });
    let palette: [Rgb8; 6] = [
        [255, 60, 60],
        [60, 220, 60],
        [80, 120, 255],
        [255, 200, 0],
        [255, 0, 255],
        [0, 220, 220],
    ];
    for (v, view) in views.iter().enumerate() {
        let Some(pose) = cal.camera_from_board[v] else {
            continue;
        };
        let col = palette[v % palette.len()];
        for (o, q) in view.object.iter().zip(&view.image) {
            let Some(p) = cal.camera.project(&pose.transform(&o.coords)) else {
                continue;
            };
            let e = (q - p) * 50.0;
            let mut vm = img.view_mut();
            draw::line(
                &mut vm,
                (q.x.round() as i64, q.y.round() as i64),
                ((q.x + e.x).round() as i64, (q.y + e.y).round() as i64),
                col,
            );
            draw::put(
                &mut vm,
                q.x.round() as i64,
                q.y.round() as i64,
                [255, 255, 255],
            );
        }
    }
    let mut vm = img.view_mut();
    draw::text(
        &mut vm,
        (4, 4),
        "reprojection residuals x50",
        1,
        [255, 255, 255],
    );
    stereotype_core::io::save(path, &img.view())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn run_mono(a: MonoArgs) -> anyhow::Result<()> {
    let (cols, rows) = parse_board(&a.board.board)?;
    let square = parse_square_mm(&a.board.square)?;
    crate::util::check_output(&a.out, a.board.force)?;
    let paths = expand(&a.images)?;
    let det = detect_all(&paths, cols, rows, "chessboard")?;
    let params = mono_params(&a.board);
    let (idx, views, cal) = mono_core(&det, cols, rows, square, &params)?;
    let to_stdout = a.board.json.as_deref() == Some(Path::new("-"));
    let mut out: Box<dyn Write> = if to_stdout {
        Box::new(std::io::stderr())
    } else {
        Box::new(std::io::stdout())
    };
    let rows_json = per_view_table(&mut out, &det, &idx, &cal)?;
    writeln!(
        out,
        "RMS {:.4} px over {} views",
        cal.rms_px,
        views.len() - cal.rejected.len()
    )?;
    print_params(&mut out, &cal.camera, &cal.sigma)?;
    std::fs::write(
        &a.out,
        camera_to_yaml(&cal.camera, det[0].size, Some(cal.rms_px)),
    )
    .with_context(|| format!("writing {}", a.out.display()))?;
    writeln!(out, "wrote {}", a.out.display())?;
    if let Some(p) = &a.residuals {
        residual_png(p, &det[idx[0]].path, &views, &cal, a.board.force)?;
        writeln!(out, "wrote {}", p.display())?;
    }
    if let Some(j) = &a.board.json {
        let v = json!({"rms_px": cal.rms_px, "per_view": rows_json, "camera": cam_json(&cal.camera), "sigma": sigma_json(&cal.sigma)});
        write_json(j, &v, a.board.force)?;
    }
    Ok(())
}

/// A rig calibrated from chessboard pairs already in memory, as `calibrate stereo` does with
/// its defaults (OpenCV's default flags, intrinsics fixed in the stereo step, alpha 0): each
/// camera by Zhang's method, the extrinsics, the rectification. Returns the rig and the stereo
/// RMS (px). Pairs where either view has no board are skipped.
///
/// # Errors
/// No pair with the board in both views, or a calibration that fails.
pub fn rig_from_pairs(
    pairs: &[(Image<u8>, Image<u8>)],
    cols: usize,
    rows: usize,
    square_mm: f64,
) -> anyhow::Result<(Rig, f64)> {
    let cb = ChessboardParams {
        cols,
        rows,
        ..Default::default()
    };
    let obj = chessboard_points(cols, rows, square_mm);
    let (mut lv, mut rv) = (Vec::new(), Vec::new());
    for (l, r) in pairs {
        if let (Ok(a), Ok(b)) = (
            find_chessboard(&l.view(), &cb)?,
            find_chessboard(&r.view(), &cb)?,
        ) {
            lv.push(View {
                object: obj.clone(),
                image: a,
            });
            rv.push(View {
                object: obj.clone(),
                image: b,
            });
        }
    }
    let Some((l0, _)) = pairs.first() else {
        bail!("no chessboard pairs");
    };
    if lv.len() < 3 {
        bail!(
            "the board was found in both views of {} of {} pairs; calibration needs 3 or more",
            lv.len(),
            pairs.len()
        );
    }
    let size = l0.size();
    let params = MonoCalibParams::default();
    let lcal = calibrate_mono(&lv, size, &params, None)?;
    let rcal = calibrate_mono(&rv, size, &params, None)?;
    let sp = StereoCalibParams {
        fix_intrinsics: true,
        intrinsic_flags: params,
        ..Default::default()
    };
    let s = calibrate_stereo(&lv, &rv, &lcal.camera, &rcal.camera, &sp)?;
    Ok((rectified_rig(&s, size, 0.0)?, s.rms_px))
}

/// The rig file's content for a stereo calibration: cameras, extrinsics, E, F and the
/// rectification `stereo_rectify` computes with `alpha`.
fn rectified_rig(s: &StereoCalibration, size: Size, alpha: f64) -> anyhow::Result<Rig> {
    let rect = stereo_rectify(
        &s.left,
        &s.right,
        &s.right_from_left,
        size,
        &RectifyParams {
            alpha: Some(alpha),
            ..Default::default()
        },
    )?;
    Ok(Rig {
        left: s.left,
        right: s.right,
        right_from_left: s.right_from_left,
        essential: s.essential,
        fundamental: s.fundamental,
        rectification: Some(rect),
        image_size: size,
    })
}

fn run_stereo(a: StereoArgs) -> anyhow::Result<()> {
    let (cols, rows) = parse_board(&a.board.board)?;
    let square = parse_square_mm(&a.board.square)?;
    if !(0.0..=1.0).contains(&a.alpha) {
        bail!("--alpha {}: expected a value in 0..=1", a.alpha);
    }
    crate::util::check_output(&a.out, a.board.force)?;
    let (lp, rp) = (expand(&a.left)?, expand(&a.right)?);
    if lp.len() != rp.len() {
        bail!(
            "{} left images but {} right images: they are paired in sorted order",
            lp.len(),
            rp.len()
        );
    }
    let ld = detect_all(&lp, cols, rows, "left")?;
    let rd = detect_all(&rp, cols, rows, "right")?;
    if ld[0].size != rd[0].size {
        bail!(
            "left images are {}, right images {}: a rig needs one size",
            ld[0].size,
            rd[0].size
        );
    }
    let params = mono_params(&a.board);
    let (li, _, lcal) = mono_core(&ld, cols, rows, square, &params)?;
    let (ri, _, rcal) = mono_core(&rd, cols, rows, square, &params)?;
    let obj = chessboard_points(cols, rows, square);
    let (mut lv, mut rv, mut names) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..ld.len() {
        let (Ok(l), Ok(r)) = (&ld[k].corners, &rd[k].corners) else {
            continue;
        };
        let lr = li
            .iter()
            .position(|&i| i == k)
            .is_some_and(|v| lcal.rejected.contains(&v));
        let rr = ri
            .iter()
            .position(|&i| i == k)
            .is_some_and(|v| rcal.rejected.contains(&v));
        if lr || rr {
            continue;
        }
        lv.push(View {
            object: obj.clone(),
            image: l.clone(),
        });
        rv.push(View {
            object: obj.clone(),
            image: r.clone(),
        });
        names.push(
            ld[k]
                .path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        );
    }
    if lv.is_empty() {
        bail!("no image pair has the board in both views");
    }
    let sp = StereoCalibParams {
        fix_intrinsics: !a.refine_intrinsics,
        intrinsic_flags: params,
        ..Default::default()
    };
    let s = calibrate_stereo(&lv, &rv, &lcal.camera, &rcal.camera, &sp)?;
    let size = ld[0].size;
    let rig = rectified_rig(&s, size, a.alpha)?;
    let rect = rig.rectification.as_ref().context("rectification")?;
    let mut dy = Vec::new();
    for (l, r) in lv.iter().zip(&rv) {
        for (p, q) in l.image.iter().zip(&r.image) {
            if let (Some(a), Some(b)) = (
                rectify_point(&s.left, &rect.r1, &rect.p1, p),
                rectify_point(&s.right, &rect.r2, &rect.p2, q),
            ) {
                dy.push((a.y - b.y).abs());
            }
        }
    }
    dy.sort_by(f64::total_cmp);
    let (med, max) = (
        dy.get(dy.len() / 2).copied().unwrap_or(f64::NAN),
        dy.last().copied().unwrap_or(f64::NAN),
    );
    let to_stdout = a.board.json.as_deref() == Some(Path::new("-"));
    let mut out: Box<dyn Write> = if to_stdout {
        Box::new(std::io::stderr())
    } else {
        Box::new(std::io::stdout())
    };
    writeln!(out, "{:<28} {:>9}", "pair", "rms_px")?;
    for (n, r) in names.iter().zip(&s.per_view_rms_px) {
        writeln!(out, "{n:<28} {r:>9.4}")?;
    }
    let t = s.right_from_left.translation;
    writeln!(
        out,
        "left  mono RMS {:.4} px, right mono RMS {:.4} px",
        lcal.rms_px, rcal.rms_px
    )?;
    writeln!(
        out,
        "stereo RMS {:.4} px over {} pairs",
        s.rms_px,
        names.len()
    )?;
    writeln!(
        out,
        "T = [{:.4}, {:.4}, {:.4}] mm ± [{:.4}, {:.4}, {:.4}], baseline {:.4} mm",
        t.x,
        t.y,
        t.z,
        s.sigma_t_mm.x,
        s.sigma_t_mm.y,
        s.sigma_t_mm.z,
        t.norm()
    )?;
    let rv3: Vector3<f64> = s.right_from_left.rvec();
    writeln!(
        out,
        "R (Rodrigues) = [{:.6}, {:.6}, {:.6}] rad",
        rv3.x, rv3.y, rv3.z
    )?;
    writeln!(
        out,
        "rectified epipolar |dy|: median {med:.4} px, max {max:.4} px"
    )?;
    write_rig(&a.out, &rig)?;
    writeln!(out, "wrote {}", a.out.display())?;
    if let Some(j) = &a.board.json {
        let l_rows = per_view_table(&mut std::io::sink(), &ld, &li, &lcal)?;
        let r = s.right_from_left.rotation;
        let v = json!({
            "rms_px": s.rms_px,
            "per_view": names.iter().zip(&s.per_view_rms_px).map(|(n, r)| json!({"image": n, "found": true, "rms_px": r, "rejected": false})).collect::<Vec<_>>(),
            "left_per_view": l_rows,
            "camera": cam_json(&s.left),
            "camera_right": cam_json(&s.right),
            "sigma": sigma_json(&lcal.sigma),
            "sigma_right": sigma_json(&rcal.sigma),
            "baseline_mm": t.norm(),
            "R": [[r[(0,0)], r[(0,1)], r[(0,2)]], [r[(1,0)], r[(1,1)], r[(1,2)]], [r[(2,0)], r[(2,1)], r[(2,2)]]],
            "T_mm": [t.x, t.y, t.z],
            "sigma_T_mm": [s.sigma_t_mm.x, s.sigma_t_mm.y, s.sigma_t_mm.z],
            "epipolar_dy_px": {"median": med, "max": max},
        });
        write_json(j, &v, a.board.force)?;
    }
    Ok(())
}
