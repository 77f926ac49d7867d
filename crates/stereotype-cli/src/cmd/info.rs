//! `stereotype info`: what is in an image or disparity file.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, bail};
use stereotype_core::io::{self, DynImage};
use stereotype_core::stats::{ImageStats, stats};
use stereotype_core::{Image, Pixel, draw};

/// Show size, pixel type, min/max/mean and (for disparity files) the valid fraction.
///
/// PFM files are shown as disparity (finite pixels valid). Pass --disparity to read PNG files as
/// 16-bit disparity (0 = invalid, value / scale; the scale comes from the file, else 256).
///
/// Examples:
///   stereotype info left.png disp_gt.pfm
///   stereotype info --disparity --scale 256 kitti/disp_gt.png
///   stereotype info --example
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Image or disparity files (.png .jpg .pgm .ppm .pnm .pfm).
    #[arg(required_unless_present = "example")]
    files: Vec<PathBuf>,
    /// Read PNG files as disparity maps.
    #[arg(long)]
    disparity: bool,
    /// Scale of 8/16-bit disparity PNGs (pixels = value / scale); default: the file's, else 256.
    #[arg(long, requires = "disparity")]
    scale: Option<f32>,
    /// Describe two generated images (an RGB test card and a disparity ramp with holes) instead
    /// of files.
    #[arg(long, conflicts_with = "files")]
    example: bool,
}

fn line(
    out: &mut impl Write,
    name: &str,
    size: stereotype_core::Size,
    kind: &str,
    s: Option<ImageStats>,
    disparity: bool,
) -> std::io::Result<()> {
    write!(out, "{name}: {size} {kind}")?;
    match s {
        None => writeln!(out, ", no valid pixels"),
        Some(s) => {
            let channels = if kind.contains("RGB") { 3 } else { 1 };
            let fmt = |v: [f64; 3]| {
                v[..channels]
                    .iter()
                    .map(|x| format!("{x:.3}"))
                    .collect::<Vec<_>>()
                    .join("/")
            };
            write!(
                out,
                ", min {} max {} mean {}",
                fmt(s.min),
                fmt(s.max),
                fmt(s.mean)
            )?;
            if disparity {
                write!(
                    out,
                    ", valid {:.2}% ({} of {})",
                    100.0 * s.valid_fraction(),
                    s.valid,
                    s.total
                )?;
            }
            writeln!(out)
        }
    }
}

fn describe<P: Pixel>(out: &mut impl Write, name: &str, img: &Image<P>) -> std::io::Result<()> {
    line(
        out,
        name,
        img.size(),
        &P::KIND.to_string(),
        stats(&img.view(), |_| true),
        false,
    )
}

fn example_images() -> (Image<[u8; 3]>, Image<f32>) {
    let (w, h) = (640, 480);
    let mut card = Image::from_fn(w, h, |x, _| {
        stereotype_core::colormap::turbo(x as f32 / (w - 1) as f32)
    });
    let mut v = card.view_mut();
    draw::filled_circle(&mut v, (320, 240), 100, [255, 255, 255]);
    draw::rectangle(&mut v, (20, 20), (600, 440), [0, 0, 0]);
    draw::text(&mut v, (200, 40), "STEREOTYPE", 3, [0, 0, 0]);
    // A ramp from 0 to 63.75 px with a square of invalid pixels in the middle.
    let disp = Image::from_fn(w, h, |x, y| {
        if (280..360).contains(&x) && (200..280).contains(&y) {
            f32::NAN
        } else {
            x as f32 / 10.0
        }
    });
    (card, disp)
}

/// Runs `stereotype info`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    if args.example {
        let (card, disp) = example_images();
        describe(&mut out, "example test card", &card)?;
        let s = stats(&disp.view(), f32::is_finite);
        line(
            &mut out,
            "example disparity",
            disp.size(),
            "32-bit float",
            s,
            true,
        )?;
        return Ok(());
    }
    for path in &args.files {
        let name = path.display().to_string();
        let is_pfm = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("pfm"));
        if args.disparity || is_pfm {
            let is_png = path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("png"));
            if !is_pfm && !is_png {
                bail!("{name}: --disparity reads .png or .pfm files");
            }
            let d =
                io::load_disparity(path, args.scale).with_context(|| format!("reading {name}"))?;
            line(
                &mut out,
                &name,
                d.size(),
                "disparity (f32)",
                stats(&d.view(), f32::is_finite),
                true,
            )?;
            continue;
        }
        match io::read(path).with_context(|| format!("reading {name}"))? {
            DynImage::Gray8(i) => describe(&mut out, &name, &i)?,
            DynImage::Gray16(i) => describe(&mut out, &name, &i)?,
            DynImage::Rgb8(i) => describe(&mut out, &name, &i)?,
            DynImage::Rgb16(i) => describe(&mut out, &name, &i)?,
            DynImage::F32(i) => describe(&mut out, &name, &i)?,
            other => bail!("{name}: {} images are not described yet", other.kind()),
        }
    }
    Ok(())
}
