//! `stereotype match`: features in two images, matched and verified by a robust model.

use std::path::PathBuf;

use anyhow::{Context, bail};
use nalgebra::{Matrix3, Point2};
use rand_chacha::rand_core::SeedableRng;
use stereotype_core::{Image, Rgb8, color, draw, io};
use stereotype_features::{
    Descriptor, FastDetector, FastParams, KeyPoint, Match, Orb, OrbParams, Pattern, brief,
    knn_hamming, matcher, ratio_test, retain_best,
};
use stereotype_geom::fundamental::find_fundamental_robust;
use stereotype_geom::homography::transfer;
use stereotype_geom::homography_subpixel::{
    SubpixelHomography, SubpixelParams, refine_homography_subpixel,
};
use stereotype_geom::ransac::RansacParams;
use stereotype_geom::robust_homography::{RobustHomographyParams, find_homography_robust};

/// Which detector + descriptor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Features {
    /// ORB: pyramid FAST + Harris, oriented, steered BRIEF.
    Orb,
    /// FAST-9 (threshold 20) on the full image + plain BRIEF (no rotation or scale invariance).
    FastBrief,
}

/// Which model verifies the matches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelKind {
    /// A plane or a rotating camera: `b ~ H a`.
    Homography,
    /// General 3-D scene: `bᵀ F a = 0`.
    Fundamental,
}

/// Match features between two images and verify them with a robust model.
///
/// Draws the inlier matches side by side (green) and writes counts, the inlier ratio and the
/// model (`H` or `F`, 3×3 rows) as JSON.
///
/// Examples:
///   stereotype match graf1.png graf3.png --out matches.png --json -
///   stereotype match left.png right.png --model fundamental --cross-check --out m.png
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// First image.
    pub a: PathBuf,
    /// Second image.
    pub b: PathBuf,
    /// Detector and descriptor.
    #[arg(long, value_enum, default_value = "orb")]
    pub features: Features,
    /// Features per image.
    #[arg(long, default_value_t = 2000)]
    pub n: usize,
    /// Lowe ratio (best < ratio · second best); ignored with --cross-check.
    #[arg(long, default_value_t = 0.8)]
    pub ratio: f32,
    /// Mutual nearest neighbours instead of the ratio test.
    #[arg(long)]
    pub cross_check: bool,
    /// Model to verify with.
    #[arg(long, value_enum, default_value = "homography")]
    pub model: ModelKind,
    /// Inlier threshold, pixels (transfer error for H, Sampson distance for F).
    #[arg(long, default_value_t = 3.0)]
    pub threshold: f64,
    /// Seed of the RANSAC sampler.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Keep RANSAC's homography as it is. By default it is refined: matches are searched again
    /// near where it predicts them, aligned to sub-pixel through it and refitted (see
    /// `stereotype_geom::homography_subpixel`).
    #[arg(long)]
    pub no_refine: bool,
    /// Output image with the inlier matches.
    #[arg(long)]
    pub out: PathBuf,
    /// JSON report (`-` for stdout).
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
}

/// Keypoints and descriptors of one image.
pub fn extract(
    img: &Image<u8>,
    features: Features,
    n: usize,
) -> anyhow::Result<(Vec<KeyPoint>, Vec<Descriptor>)> {
    Ok(match features {
        Features::Orb => {
            let mut orb = Orb::new(OrbParams {
                n_features: n,
                ..Default::default()
            })
            .context("--n")?;
            orb.detect_and_compute(&img.view())
        }
        Features::FastBrief => {
            let mut fast = FastDetector::new(FastParams {
                threshold: 20,
                nonmax: true,
            })?;
            let mut kps = fast.detect(&img.view());
            // Keep the strongest n that BRIEF can describe.
            kps.retain(|k| {
                k.x >= 16.0
                    && k.y >= 16.0
                    && k.x + 16.0 < img.width() as f32
                    && k.y + 16.0 < img.height() as f32
            });
            retain_best(&mut kps, n);
            brief::brief(&img.view(), &kps, &Pattern::gaussian())
        }
    })
}

/// Putative matches a → b.
pub fn putative(da: &[Descriptor], db: &[Descriptor], ratio: f32, cross_check: bool) -> Vec<Match> {
    if cross_check {
        matcher::cross_check_hamming(da, db)
    } else {
        ratio_test(&knn_hamming(da, db, 2), ratio)
    }
}

/// Refines a RANSAC homography `h0` (a → b): matches are searched again only within
/// `3 · threshold` of where `h0` predicts them (ratio test among those candidates), kept within
/// `threshold` of the prediction, then aligned to sub-pixel and refitted.
///
/// Errors: as [`refine_homography_subpixel`] (e.g. fewer than four matches survive).
pub fn refine_homography(
    h0: &Matrix3<f64>,
    (a, ka, da): (&Image<u8>, &[KeyPoint], &[Descriptor]),
    (b, kb, db): (&Image<u8>, &[KeyPoint], &[Descriptor]),
    ratio: f32,
    threshold: f64,
) -> anyhow::Result<(Vec<Match>, SubpixelHomography)> {
    let pa: Vec<Point2<f64>> = ka
        .iter()
        .map(|k| Point2::new(f64::from(k.x), f64::from(k.y)))
        .collect();
    let pb: Vec<Point2<f64>> = kb
        .iter()
        .map(|k| Point2::new(f64::from(k.x), f64::from(k.y)))
        .collect();
    // A point mapped to infinity is predicted far outside image b: it gets no candidates.
    let predicted: Vec<(f32, f32)> = pa
        .iter()
        .map(|p| transfer(h0, p).map_or((-1e9, -1e9), |q| (q.x as f32, q.y as f32)))
        .collect();
    let kb_pts: Vec<(f32, f32)> = kb.iter().map(|k| (k.x, k.y)).collect();
    let knn =
        matcher::knn_hamming_windowed(da, &predicted, db, &kb_pts, (3.0 * threshold) as f32, 2)?;
    let guided: Vec<Match> = ratio_test(&knn, ratio)
        .into_iter()
        .filter(|m| {
            transfer(h0, &pa[m.query]).is_some_and(|q| (q - pb[m.train]).norm() <= threshold)
        })
        .collect();
    let src: Vec<Point2<f64>> = guided.iter().map(|m| pa[m.query]).collect();
    let dst: Vec<Point2<f64>> = guided.iter().map(|m| pb[m.train]).collect();
    let r = refine_homography_subpixel(
        &a.view(),
        &b.view(),
        h0,
        &src,
        &dst,
        &SubpixelParams::default(),
    )
    .context("refining the homography")?;
    let kept = r.kept.iter().map(|&i| guided[i]).collect();
    Ok((kept, r))
}

fn rows(m: &Matrix3<f64>) -> Vec<Vec<f64>> {
    let m = if m[(2, 2)].abs() > 1e-12 {
        m / m[(2, 2)]
    } else {
        *m
    };
    (0..3)
        .map(|r| (0..3).map(|c| m[(r, c)]).collect())
        .collect()
}

/// Side-by-side drawing of the matches `pairs` (indices into ka / kb).
pub fn draw_matches(
    a: &Image<u8>,
    b: &Image<u8>,
    ka: &[KeyPoint],
    kb: &[KeyPoint],
    pairs: &[Match],
) -> Image<Rgb8> {
    let (w, h) = (a.width() + b.width(), a.height().max(b.height()));
    let mut out = Image::<Rgb8>::filled(w, h, [0, 0, 0]);
    let ra = color::rgb_from_gray(&a.view());
    let rb = color::rgb_from_gray(&b.view());
    for y in 0..a.height() {
        out.row_mut(y)[..a.width()].copy_from_slice(ra.row(y));
    }
    for y in 0..b.height() {
        out.row_mut(y)[a.width()..].copy_from_slice(rb.row(y));
    }
    let off = a.width() as f32;
    let mut v = out.view_mut();
    for m in pairs {
        let (p, q) = (ka[m.query], kb[m.train]);
        let pa = (p.x.round() as i64, p.y.round() as i64);
        let pb = ((q.x + off).round() as i64, q.y.round() as i64);
        draw::line(&mut v, pa, pb, [0, 220, 0]);
        draw::circle(&mut v, pa, 3, [255, 200, 0]);
        draw::circle(&mut v, pb, 3, [255, 200, 0]);
    }
    out
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.ratio > 0.0 && args.ratio <= 1.0) {
        bail!("--ratio {}: expected in (0, 1]", args.ratio);
    }
    if args.n == 0 {
        bail!("--n 0: expected >= 1");
    }
    crate::util::check_output(&args.out, args.force)?;
    if let Some(j) = args.json.as_ref().filter(|p| p.as_os_str() != "-") {
        crate::util::check_output(j, args.force)?;
    }
    let a = io::read_gray8(&args.a)?;
    let b = io::read_gray8(&args.b)?;
    let (ka, da) = extract(&a, args.features, args.n)?;
    let (kb, db) = extract(&b, args.features, args.n)?;
    let matches = putative(&da, &db, args.ratio, args.cross_check);
    let src: Vec<Point2<f64>> = matches
        .iter()
        .map(|m| Point2::new(f64::from(ka[m.query].x), f64::from(ka[m.query].y)))
        .collect();
    let dst: Vec<Point2<f64>> = matches
        .iter()
        .map(|m| Point2::new(f64::from(kb[m.train].x), f64::from(kb[m.train].y)))
        .collect();
    let ransac = RansacParams {
        threshold: args.threshold,
        ..Default::default()
    };
    let rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let mut refined = None;
    let (model_json, inliers, reason) = match args.model {
        ModelKind::Homography => {
            match find_homography_robust(
                &src,
                &dst,
                &RobustHomographyParams {
                    ransac,
                    ..Default::default()
                },
                rng,
            ) {
                Ok(r) if !args.no_refine => {
                    match refine_homography(
                        &r.h,
                        (&a, &ka, &da),
                        (&b, &kb, &db),
                        args.ratio,
                        args.threshold,
                    ) {
                        Ok((kept, s)) => {
                            let json = serde_json::json!({"H": rows(&s.h), "H_ransac": rows(&r.h)});
                            refined = Some((kept, s.rms_px));
                            (json, r.inliers, None)
                        }
                        // RANSAC's model stands; say why it was not refined.
                        Err(e) => {
                            eprintln!("note: homography not refined: {e:#}");
                            (serde_json::json!({"H": rows(&r.h)}), r.inliers, None)
                        }
                    }
                }
                Ok(r) => (serde_json::json!({"H": rows(&r.h)}), r.inliers, None),
                Err(e) => (
                    serde_json::json!({"H": null}),
                    Vec::new(),
                    Some(e.to_string()),
                ),
            }
        }
        ModelKind::Fundamental => match find_fundamental_robust(&src, &dst, &ransac, rng) {
            Ok(r) => (serde_json::json!({"F": rows(&r.f)}), r.inliers, None),
            Err(e) => (
                serde_json::json!({"F": null}),
                Vec::new(),
                Some(e.to_string()),
            ),
        },
    };
    let inlier_matches: Vec<Match> = inliers.iter().map(|&i| matches[i]).collect();
    let img = draw_matches(&a, &b, &ka, &kb, &inlier_matches);
    io::save(&args.out, &img.view())?;
    let ratio = if matches.is_empty() {
        0.0
    } else {
        inliers.len() as f64 / matches.len() as f64
    };
    let mut report = serde_json::json!({
        "keypoints": [ka.len(), kb.len()],
        "matches": matches.len(),
        "inliers": inliers.len(),
        "inlier_ratio": ratio,
        "model": match args.model { ModelKind::Homography => "homography", ModelKind::Fundamental => "fundamental" },
        "reason": reason,
        "refined_matches": refined.as_ref().map(|r| r.0.len()),
        "refined_rms_px": refined.as_ref().map(|r| r.1),
    });
    if let (Some(o), Some(m)) = (report.as_object_mut(), model_json.as_object()) {
        for (k, v) in m {
            o.insert(k.clone(), v.clone());
        }
    }
    if let Some((kept, rms)) = &refined {
        println!(
            "homography refined on {} guided matches aligned to sub-pixel (RMS {rms:.2} px)",
            kept.len()
        );
    }
    println!(
        "{}: {} keypoints, {}: {} keypoints, {} matches, {} inliers ({:.1}%){}",
        args.a.display(),
        ka.len(),
        args.b.display(),
        kb.len(),
        matches.len(),
        inliers.len(),
        100.0 * ratio,
        report["reason"]
            .as_str()
            .map(|r| format!(", no model: {r}"))
            .unwrap_or_default()
    );
    if let Some(j) = &args.json {
        crate::util::write_json(j, &report)?;
    }
    Ok(())
}
