//! `stereotype rectify`: rectify a stereo pair with a calibrated rig.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, bail};
use stereotype_calib::files::read_rig;
use stereotype_calib::{FixedMap, RectifyParams, rectify_map, remap_fixed_rgb, stereo_rectify};
use stereotype_core::{Image, Rgb8, draw};

/// Rectify a stereo pair: writes left.png, right.png and side_by_side.png (with horizontal
/// lines every 32 rows, so corresponding points can be checked by eye).
///
/// The rig's R1 R2 P1 P2 are used when present; otherwise they are computed with --alpha.
///
/// Example:
///   stereotype rectify --rig rig.yaml left01.jpg right01.jpg --out rectified/
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// The rig file (OpenCV FileStorage YAML with K1 D1 K2 D2 R T).
    #[arg(long)]
    rig: PathBuf,
    /// Left image.
    left: PathBuf,
    /// Right image.
    right: PathBuf,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Rectification alpha when the rig has no R1/P1 (0 = only valid pixels, 1 = all pixels).
    #[arg(long, default_value_t = 0.0)]
    alpha: f64,
    /// Overwrite existing output files.
    #[arg(long)]
    force: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let rig = read_rig(&a.rig)?;
    let rect = match rig.rectification {
        Some(r) => r,
        None => {
            if !(0.0..=1.0).contains(&a.alpha) {
                bail!("--alpha {}: expected a value in 0..=1", a.alpha);
            }
            stereo_rectify(
                &rig.left,
                &rig.right,
                &rig.right_from_left,
                rig.image_size,
                &RectifyParams {
                    alpha: Some(a.alpha),
                    ..Default::default()
                },
            )?
        }
    };
    let l = stereotype_core::io::read_rgb8(&a.left)
        .with_context(|| format!("reading {}", a.left.display()))?;
    let r = stereotype_core::io::read_rgb8(&a.right)
        .with_context(|| format!("reading {}", a.right.display()))?;
    for (img, p) in [(&l, &a.left), (&r, &a.right)] {
        if img.size() != rig.image_size {
            bail!(
                "{} is {}, but the rig was calibrated at {}",
                p.display(),
                img.size(),
                rig.image_size
            );
        }
    }
    let outs = ["left.png", "right.png", "side_by_side.png"].map(|n| a.out.join(n));
    for o in &outs {
        crate::util::check_output(o, a.force)?;
    }
    let mut rectified = Vec::new();
    for (img, cam, r, p) in [
        (&l, &rig.left, &rect.r1, &rect.p1),
        (&r, &rig.right, &rect.r2, &rect.p2),
    ] {
        let k = p.fixed_view::<3, 3>(0, 0).into_owned();
        let map = FixedMap::from_map(&rectify_map(cam, r, &k, rect.size)?);
        let mut out = Image::<Rgb8>::new(rect.size.width, rect.size.height);
        remap_fixed_rgb(&img.view(), &map, &mut out.view_mut(), [0, 0, 0])?;
        rectified.push(out);
    }
    let (w, h) = (rect.size.width, rect.size.height);
    let mut sbs = Image::<Rgb8>::new(2 * w, h);
    for y in 0..h {
        sbs.row_mut(y)[..w].copy_from_slice(rectified[0].row(y));
        sbs.row_mut(y)[w..].copy_from_slice(rectified[1].row(y));
    }
    let mut vm = sbs.view_mut();
    for y in (16..h).step_by(32) {
        draw::line(
            &mut vm,
            (0, y as i64),
            (2 * w as i64 - 1, y as i64),
            [0, 255, 0],
        );
    }
    stereotype_core::io::save(&outs[0], &rectified[0].view())?;
    stereotype_core::io::save(&outs[1], &rectified[1].view())?;
    stereotype_core::io::save(&outs[2], &sbs.view())?;
    let mut so = std::io::stdout();
    for o in &outs {
        writeln!(so, "wrote {}", o.display())?;
    }
    Ok(())
}
