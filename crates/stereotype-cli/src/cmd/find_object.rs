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
///
/// Example:
///   stereotype find-object --template box.png --scene box_in_scene.png --out found.png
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
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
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
    crate::util::check_output(&args.out, args.force)?;
    let t = io::read_gray8(&args.template)?;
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
        });
        let text = serde_json::to_string_pretty(&report)?;
        if j.as_os_str() == "-" {
            println!("{text}");
        } else {
            crate::util::check_output(j, args.force)?;
            std::fs::write(j, text + "\n").with_context(|| format!("writing {}", j.display()))?;
        }
    }
    Ok(())
}
