//! `stereotype hands`: the MediaPipe hand models on one image or a rectified stereo pair.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use stereotype_core::{RgbImage, draw};
use stereotype_detect::hands::stereo::{
    RectifiedRig, StereoHand, StereoMatchParams, match_and_triangulate,
};
use stereotype_detect::hands::{
    CONNECTIONS, Hand, HandParams, HandTracker, Handedness, Variant, models,
};

/// Find hands (21 landmarks each) with the MediaPipe hand models and draw their skeletons.
///
/// With two images (a rectified stereo pair, left then right) the hands of both views are
/// matched by their rows and triangulated when the rig is given (--calibration or --rig).
/// The model files come from scripts/fetch-models.sh (into $STEREOTYPE_MODELS, default
/// ~/.cache/stereotype/models).
///
/// Examples:
///   stereotype hands hand.jpg --out overlay.png
///   stereotype hands left.png right.png --calibration calibration.json --out pair.png --json -
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// One image, or the left and right images of a rectified pair.
    #[arg(required = true, num_args = 1..=2)]
    images: Vec<PathBuf>,
    /// Overlay PNG (the image, or the pair side by side, with the skeletons).
    #[arg(long)]
    out: PathBuf,
    /// Write the hands as JSON to this file (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Folder with the .tflite files (default: $STEREOTYPE_MODELS or ~/.cache/stereotype/models).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Use the lite palm and landmark models (faster, less accurate).
    #[arg(long)]
    lite: bool,
    /// Most hands per view.
    #[arg(long, default_value_t = 2)]
    max_hands: usize,
    /// Rectified rig as a JSON file with fx, fy, cx0, cx1, cy, baseline_meters (the OAK-D
    /// stereodemo calibration.json format).
    #[arg(long, conflicts_with = "rig")]
    calibration: Option<PathBuf>,
    /// Rectified rig as FX,CX,CY,BASELINE_MM (fy = fx, same cx in both views).
    #[arg(long, value_delimiter = ',', num_args = 4)]
    rig: Option<Vec<f64>>,
    /// The camera faces the person (unmirrored): swap the handedness labels.
    #[arg(long)]
    facing_user: bool,
    /// Overwrite existing output files.
    #[arg(long)]
    force: bool,
}

fn read_rig(args: &Args) -> anyhow::Result<Option<RectifiedRig>> {
    if let Some(v) = &args.rig {
        let &[fx, cx, cy, b] = v.as_slice() else {
            bail!("--rig takes FX,CX,CY,BASELINE_MM")
        };
        return Ok(Some(RectifiedRig {
            fx,
            fy: fx,
            cx_left: cx,
            cx_right: cx,
            cy,
            baseline_mm: b,
        }));
    }
    let Some(p) = &args.calibration else {
        return Ok(None);
    };
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    let j: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", p.display()))?;
    let num = |k: &str| {
        j[k].as_f64()
            .with_context(|| format!("{}: field {k} (a number) is missing", p.display()))
    };
    Ok(Some(RectifiedRig {
        fx: num("fx")?,
        fy: num("fy")?,
        cx_left: num("cx0")?,
        cx_right: num("cx1")?,
        cy: num("cy")?,
        baseline_mm: num("baseline_meters")? * 1000.0,
    }))
}

fn draw_hand(img: &mut RgbImage, h: &Hand, dx: i64) {
    let color = if h.handedness == Handedness::Left {
        [40, 220, 40]
    } else {
        [255, 140, 0]
    };
    let pt = |k: usize| {
        (
            h.landmarks[k][0].round() as i64 + dx,
            h.landmarks[k][1].round() as i64,
        )
    };
    let mut v = img.view_mut();
    for &(a, b) in &CONNECTIONS {
        draw::thick_line(&mut v, pt(a), pt(b), 2, color);
    }
    for k in 0..h.landmarks.len() {
        draw::filled_circle(&mut v, pt(k), 3, [230, 30, 30]);
    }
    let label = format!("{:?} {:.2}", h.handedness, h.presence);
    let (x, y) = pt(0);
    draw::text(&mut v, (x - 20, y + 8), &label, 1, color);
}

fn hand_json(h: &Hand) -> serde_json::Value {
    serde_json::json!({
        "handedness": format!("{:?}", h.handedness),
        "presence": h.presence,
        "right_score": h.right_score,
        "landmarks_px": h.landmarks,
        "world_landmarks_m": h.world_m,
        "roi": {"cx": h.roi.cx, "cy": h.roi.cy, "size": h.roi.size, "rotation_rad": h.roi.rotation},
    })
}

fn stereo_json(s: &StereoHand) -> serde_json::Value {
    serde_json::json!({"left": s.left, "right": s.right, "row_error_px": s.row_error_px, "points_mm": s.points_mm})
}

/// The folder of the hand models (`--models`, else $STEREOTYPE_MODELS or the default), checked
/// to hold all of them.
///
/// # Errors
/// A model file is missing (the message says how to fetch them).
pub fn models_dir(flag: Option<&Path>) -> anyhow::Result<PathBuf> {
    let dir = flag.map_or_else(models::default_dir, Path::to_path_buf);
    if !models::missing(&dir).is_empty() {
        bail!(
            "the hand models are not in {}: {}",
            dir.display(),
            models::FETCH_HINT
        );
    }
    Ok(dir)
}

/// Runs `stereotype hands`.
pub fn run(args: Args) -> anyhow::Result<()> {
    util_check(&args)?;
    let dir = models_dir(args.models.as_deref())?;
    let variant = if args.lite {
        Variant::Lite
    } else {
        Variant::Full
    };
    let params = HandParams {
        palm: variant,
        landmark: variant,
        max_hands: args.max_hands,
        camera_faces_user: args.facing_user,
        ..Default::default()
    };
    let mut tracker = HandTracker::new(&dir, params)?;
    let rig = read_rig(&args)?;
    let mut views = Vec::new();
    for p in &args.images {
        let img = stereotype_core::io::read_rgb8(p)
            .with_context(|| format!("reading {}", p.display()))?;
        tracker.reset();
        let hands = tracker.process(&img.view())?;
        views.push((p.clone(), img, hands));
    }
    let stereo = match (&views[..], rig) {
        ([l, r], Some(rig)) => {
            match_and_triangulate(&rig, &l.2, &r.2, &StereoMatchParams::default())
        }
        _ => Vec::new(),
    };
    // Overlay: the views side by side.
    let (w, h) = (
        views.iter().map(|v| v.1.width()).sum::<usize>(),
        views.iter().map(|v| v.1.height()).max().unwrap_or(0),
    );
    let mut canvas = RgbImage::new(w, h);
    let mut x0 = 0usize;
    for (_, img, hands) in &views {
        for y in 0..img.height() {
            canvas.row_mut(y)[x0..x0 + img.width()].copy_from_slice(img.row(y));
        }
        for hand in hands {
            draw_hand(&mut canvas, hand, x0 as i64);
        }
        x0 += img.width();
    }
    stereotype_core::io::save(&args.out, &canvas.view())
        .with_context(|| format!("writing {}", args.out.display()))?;
    let mut out = std::io::stdout().lock();
    for (p, _, hands) in &views {
        writeln!(out, "{}: {} hand(s)", p.display(), hands.len())?;
        for (i, hnd) in hands.iter().enumerate() {
            writeln!(
                out,
                "  {i}: {:?}, presence {:.3}, wrist at ({:.1}, {:.1}) px",
                hnd.handedness, hnd.presence, hnd.landmarks[0][0], hnd.landmarks[0][1]
            )?;
        }
    }
    for s in &stereo {
        let wrist = s.points_mm[0].map_or("no depth".to_string(), |p| {
            format!("({:.0}, {:.0}, {:.0}) mm", p[0], p[1], p[2])
        });
        writeln!(
            out,
            "stereo: left {} <-> right {}, row error {:.2} px, wrist {wrist}",
            s.left, s.right, s.row_error_px
        )?;
    }
    writeln!(out, "overlay: {}", args.out.display())?;
    if let Some(j) = &args.json {
        let report = serde_json::json!({
            "views": views.iter().map(|(p, _, hs)| serde_json::json!({"image": p, "hands": hs.iter().map(hand_json).collect::<Vec<_>>()})).collect::<Vec<_>>(),
            "stereo": stereo.iter().map(stereo_json).collect::<Vec<_>>(),
        });
        let text = serde_json::to_string_pretty(&report)?;
        if j == Path::new("-") {
            writeln!(out, "{text}")?;
        } else {
            std::fs::write(j, text + "\n").with_context(|| format!("writing {}", j.display()))?;
        }
    }
    Ok(())
}

fn util_check(args: &Args) -> anyhow::Result<()> {
    crate::util::check_output(&args.out, args.force)?;
    if let Some(j) = args.json.as_ref().filter(|j| *j != Path::new("-")) {
        crate::util::check_output(j, args.force)?;
    }
    Ok(())
}
