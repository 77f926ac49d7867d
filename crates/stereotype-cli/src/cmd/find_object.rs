//! `stereotype find-object`: find a textured planar template in a scene (ORB + ratio test +
//! RANSAC homography) and draw its outline.

use std::path::PathBuf;

use anyhow::Context;
use nalgebra::Point2;
use rand_chacha::rand_core::SeedableRng;
use stereotype_core::{Image, Rgb8, color, draw, io};
use stereotype_geom::homography::transfer;
use stereotype_geom::ransac::RansacParams;
use stereotype_geom::robust_homography::{RobustHomographyParams, find_homography_robust};

use super::match_cmd::{Features, extract, putative};

/// Find a planar, textured object (a box cover, a printed keyboard) in a scene image.
///
/// Reports "found" with the template's corners in the scene, or "not found". The decision
/// needs at least --min-inliers RANSAC inliers and an outline that is a convex quadrilateral.
/// With --camera (the scene camera's calibration) and --size-mm (the template's physical
/// size) it also reports the pose `cam_from_template` (template frame: origin at the
/// template's top-left corner, x right, y down, z into the object; millimetres) by PnP
/// (EPnP + Levenberg-Marquardt) on the undistorted RANSAC inliers.
///
/// Example:
///   stereotype find-object --template box.png --scene box_in_scene.png --out found.png
///   stereotype find-object --template box.png --scene box_in_scene.png --out found.png \
///       --camera camera.yaml --size-mm 120x90 --json -
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// The object's image.
    #[arg(long)]
    pub template: PathBuf,
    /// The scene to search.
    #[arg(long)]
    pub scene: PathBuf,
    /// Output image: the scene with the outline drawn.
    #[arg(long)]
    pub out: PathBuf,
    /// ORB features per image.
    #[arg(long, default_value_t = 2000)]
    pub n: usize,
    /// Lowe ratio.
    #[arg(long, default_value_t = 0.8)]
    pub ratio: f32,
    /// RANSAC threshold, scene pixels.
    #[arg(long, default_value_t = 5.0)]
    pub threshold: f64,
    /// Minimum inliers to report the object as found.
    #[arg(long, default_value_t = 15)]
    pub min_inliers: usize,
    /// JSON report (`-` for stdout).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Scene camera calibration (OpenCV FileStorage YAML/XML with camera_matrix and
    /// distortion_coefficients, or a rig file: its first camera); needs --size-mm.
    #[arg(long, requires = "size_mm")]
    pub camera: Option<PathBuf>,
    /// The template's physical size in mm, `WxH` (or `W`: the height follows the template
    /// image's aspect ratio); needs --camera.
    #[arg(long, requires = "camera")]
    pub size_mm: Option<String>,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
}

/// `(width, height)` in mm from `WxH` or `W` (height from the template's aspect ratio).
fn parse_size_mm(text: &str, template_w: usize, template_h: usize) -> anyhow::Result<(f64, f64)> {
    let num = |s: &str| -> anyhow::Result<f64> {
        let v: f64 = s
            .trim()
            .parse()
            .with_context(|| format!("--size-mm: {s:?} is not a number"))?;
        anyhow::ensure!(v.is_finite() && v > 0.0, "--size-mm: {v} must be > 0");
        Ok(v)
    };
    match text.split_once(['x', 'X']) {
        Some((w, h)) => Ok((num(w)?, num(h)?)),
        None => {
            let w = num(text)?;
            Ok((w, w * template_h as f64 / template_w as f64))
        }
    }
}

/// The pose `cam_from_template` by PnP on the inlier matches: template pixel `(u, v)` is the
/// point `((u + ½)·W/width, (v + ½)·H/height, 0)` mm (the image covers the object edge to edge);
/// scene pixels are undistorted with the camera model first. Returns the pose and the RMS
/// reprojection error (px, undistorted) over the points used.
fn template_pose(
    camera: &stereotype_calib::Camera,
    size_mm: (f64, f64),
    template_size: (usize, usize),
    pairs: &[(Point2<f64>, Point2<f64>)],
) -> anyhow::Result<(stereotype_geom::Pose, f64, usize)> {
    let (sx, sy) = (
        size_mm.0 / template_size.0 as f64,
        size_mm.1 / template_size.1 as f64,
    );
    let k = camera.k();
    let mut world = Vec::with_capacity(pairs.len());
    let mut image = Vec::with_capacity(pairs.len());
    for (t, s) in pairs {
        // Points where the undistortion does not converge are left out.
        let Ok(n) = camera.undistort_point(s) else {
            continue;
        };
        world.push(nalgebra::Point3::new(
            (t.x + 0.5) * sx,
            (t.y + 0.5) * sy,
            0.0,
        ));
        image.push(Point2::new(
            k[(0, 0)] * n.x + k[(0, 2)],
            k[(1, 1)] * n.y + k[(1, 2)],
        ));
    }
    let pose = stereotype_geom::pnp::solve_pnp(&world, &image, &k).context("PnP on the inliers")?;
    let sq: f64 = world
        .iter()
        .zip(&image)
        .map(|(w, m)| stereotype_geom::pnp::reprojection_error(&pose, &k, w, m).powi(2))
        .sum();
    Ok((pose, (sq / world.len() as f64).sqrt(), world.len()))
}

fn convex(q: &[(f64, f64); 4]) -> bool {
    let mut sign = 0.0;
    for i in 0..4 {
        let (a, b, c) = (q[i], q[(i + 1) % 4], q[(i + 2) % 4]);
        let z = (b.0 - a.0) * (c.1 - b.1) - (b.1 - a.1) * (c.0 - b.0);
        if z.abs() < 1e-9 || (sign != 0.0 && z.signum() != sign) {
            return false;
        }
        sign = z.signum();
    }
    true
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    // Every output is checked before any work: an existing file refused after the matching
    // would waste it.
    crate::util::check_output(&args.out, args.force)?;
    if let Some(j) = args.json.as_ref().filter(|j| j.as_os_str() != "-") {
        crate::util::check_output(j, args.force)?;
    }
    let camera = match &args.camera {
        Some(p) => Some(
            stereotype_calib::files::read_camera(p)
                .with_context(|| format!("reading camera {}", p.display()))?
                .0,
        ),
        None => None,
    };
    let t = io::read_gray8(&args.template)?;
    let size_mm = match &args.size_mm {
        Some(text) => Some(parse_size_mm(text, t.width(), t.height())?),
        None => None,
    };
    let s = io::read_gray8(&args.scene)?;
    let (kt, dt) = extract(&t, Features::Orb, args.n)?;
    let (ks, ds) = extract(&s, Features::Orb, args.n)?;
    let matches = putative(&dt, &ds, args.ratio, false);
    let src: Vec<_> = matches
        .iter()
        .map(|m| Point2::new(f64::from(kt[m.query].x), f64::from(kt[m.query].y)))
        .collect();
    let dst: Vec<_> = matches
        .iter()
        .map(|m| Point2::new(f64::from(ks[m.train].x), f64::from(ks[m.train].y)))
        .collect();
    let params = RobustHomographyParams {
        ransac: RansacParams {
            threshold: args.threshold,
            ..Default::default()
        },
        ..Default::default()
    };
    let r = find_homography_robust(
        &src,
        &dst,
        &params,
        rand_chacha::ChaCha8Rng::seed_from_u64(0),
    );
    let (tw, th) = (t.width() as f64 - 1.0, t.height() as f64 - 1.0);
    let mut corners = None;
    let mut inliers = 0;
    let mut reason = String::new();
    match &r {
        Ok(h) => {
            inliers = h.inliers.len();
            let q: Option<Vec<(f64, f64)>> = [(0.0, 0.0), (tw, 0.0), (tw, th), (0.0, th)]
                .iter()
                .map(|&(x, y)| transfer(&h.h, &Point2::new(x, y)).map(|p| (p.x, p.y)))
                .collect();
            match q {
                Some(q) if inliers >= args.min_inliers => {
                    let q4 = [q[0], q[1], q[2], q[3]];
                    if convex(&q4) {
                        corners = Some(q4);
                    } else {
                        reason = "the outline is not a convex quadrilateral".into();
                    }
                }
                Some(_) => {
                    reason = format!("{inliers} inliers < --min-inliers {}", args.min_inliers)
                }
                None => reason = "a corner maps to infinity".into(),
            }
        }
        Err(e) => reason = e.to_string(),
    }
    let mut pose = None;
    if let (Some(cam), Some(size), Some(_), Ok(h)) = (&camera, size_mm, corners, &r) {
        let pairs: Vec<_> = h.inliers.iter().map(|&i| (src[i], dst[i])).collect();
        match template_pose(cam, size, (t.width(), t.height()), &pairs) {
            Ok(p) => pose = Some(p),
            Err(e) => println!("pose: not available ({e:#})"),
        }
    }
    let mut img: Image<Rgb8> = color::rgb_from_gray(&s.view());
    if let Some(q) = corners {
        let mut v = img.view_mut();
        for i in 0..4 {
            let (a, b) = (q[i], q[(i + 1) % 4]);
            draw::thick_line(
                &mut v,
                (a.0.round() as i64, a.1.round() as i64),
                (b.0.round() as i64, b.1.round() as i64),
                3,
                [0, 255, 0],
            );
        }
        println!(
            "found: {inliers} inliers of {} matches; corners {}",
            matches.len(),
            q.iter()
                .map(|c| format!("({:.1}, {:.1})", c.0, c.1))
                .collect::<Vec<_>>()
                .join(" ")
        );
        if let Some((p, rms, n)) = &pose {
            let tr = p.translation;
            println!(
                "pose cam_from_template: t = ({:.1}, {:.1}, {:.1}) mm, rvec = {:.4?}, {n} points, RMS {rms:.2} px",
                tr.x,
                tr.y,
                tr.z,
                p.rvec().as_slice()
            );
        }
    } else {
        println!("not found: {reason} ({} matches)", matches.len());
    }
    io::save(&args.out, &img.view())?;
    if let Some(j) = &args.json {
        let report = serde_json::json!({
            "found": corners.is_some(),
            "corners": corners.map(|q| q.iter().map(|c| vec![c.0, c.1]).collect::<Vec<_>>()),
            "matches": matches.len(),
            "inliers": inliers,
            "reason": if corners.is_some() { None } else { Some(reason) },
            "cam_from_template": pose.as_ref().map(|(p, rms, n)| serde_json::json!({
                "rvec": p.rvec().as_slice(),
                "t_mm": p.translation.as_slice(),
                "points": n,
                "rms_px": rms,
            })),
        });
        crate::util::write_json(j, &report)?;
    }
    Ok(())
}
