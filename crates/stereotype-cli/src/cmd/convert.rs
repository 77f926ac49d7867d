//! `stereotype convert`: between image formats, and between disparity encodings.

use std::path::PathBuf;

use anyhow::{Context, bail};
use stereotype_core::colormap::{ColorRange, colorize_disparity};
use stereotype_core::io::{self, DynImage};

/// Convert an image or a disparity map between formats.
///
/// Images: PNG, JPEG, PGM/PPM and PFM by extension. Disparity (input .pfm, or --disparity for a
/// 16-bit PNG): to .pfm (NaN invalid), to a 16-bit disparity .png (value = d x scale, 0 invalid),
/// or with --color to a colour-mapped picture (turbo, invalid pixels black).
/// An existing OUT is never replaced unless --force is given.
///
/// Examples:
///   stereotype convert disp_gt.pfm disp16.png --scale 256
///   stereotype convert disp16.png back.pfm --disparity
///   stereotype convert disp_gt.pfm disp_color.png --color
///   stereotype convert left.ppm left.png --gray
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Input file.
    input: PathBuf,
    /// Output file; its extension picks the format.
    output: PathBuf,
    /// Read a PNG input as a disparity map (PFM inputs always are).
    #[arg(long)]
    disparity: bool,
    /// Scale of a 16-bit disparity PNG, in and out (pixels = value / scale). Default: the input
    /// file's own scale, else 256 (KITTI); 256 on output.
    #[arg(long)]
    scale: Option<f32>,
    /// Write a disparity map as a colour-mapped picture.
    #[arg(long)]
    color: bool,
    /// Disparity shown as the low end of the colour map (default: the smallest valid value).
    #[arg(long, requires = "color")]
    min: Option<f32>,
    /// Disparity shown as the high end of the colour map (default: the largest valid value).
    #[arg(long, requires = "color")]
    max: Option<f32>,
    /// Convert an image to 8-bit grey (OpenCV's RGB → grey weights).
    #[arg(long, conflicts_with_all = ["disparity", "color"])]
    gray: bool,
    /// Replace OUT if it exists.
    #[arg(long)]
    force: bool,
}

fn ext_is(p: &std::path::Path, e: &str) -> bool {
    p.extension().is_some_and(|x| x.eq_ignore_ascii_case(e))
}

/// Runs `stereotype convert`.
pub fn run(a: Args) -> anyhow::Result<()> {
    crate::util::check_output(&a.output, a.force)?;
    let (inp, out) = (
        a.input.display().to_string(),
        a.output.display().to_string(),
    );
    let is_disp = a.disparity || ext_is(&a.input, "pfm") || a.color;
    if is_disp {
        let d = io::load_disparity(
            &a.input,
            if ext_is(&a.input, "png") {
                a.scale
            } else {
                None
            },
        )
        .with_context(|| format!("reading disparity {inp}"))?;
        if a.color {
            let rgb = colorize_disparity(
                &d.view(),
                ColorRange {
                    min: a.min,
                    max: a.max,
                },
            );
            io::save(&a.output, &rgb.view()).with_context(|| format!("writing {out}"))?;
        } else if ext_is(&a.output, "pfm") || ext_is(&a.output, "png") {
            io::save_disparity(&a.output, &d.view(), a.scale.unwrap_or(256.0))
                .with_context(|| format!("writing {out}"))?;
        } else {
            bail!(
                "{out}: a disparity map is written as .pfm, as a 16-bit .png, or with --color as a picture"
            );
        }
        return Ok(());
    }
    let img = io::read(&a.input).with_context(|| format!("reading {inp}"))?;
    let saved = if a.gray {
        let g = img
            .to_gray8()
            .with_context(|| format!("{inp}: cannot convert {} to grey", img.kind()))?;
        io::save(&a.output, &g.view())
    } else {
        match &img {
            DynImage::Gray8(i) => io::save(&a.output, &i.view()),
            DynImage::Gray16(i) => io::save(&a.output, &i.view()),
            DynImage::Rgb8(i) => io::save(&a.output, &i.view()),
            DynImage::Rgb16(i) => io::save(&a.output, &i.view()),
            DynImage::F32(i) => io::save(&a.output, &i.view()),
            other => bail!("{inp}: {} images cannot be converted yet", other.kind()),
        }
    };
    saved.with_context(|| format!("writing {out}"))?;
    Ok(())
}
