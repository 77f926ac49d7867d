//! `stereotype detect`: objects found by an OpenCV cascade, drawn and listed.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use stereotype_core::{Rgb8, Size, color, draw, io};
use stereotype_detect::cascade::CascadeClassifier;
use stereotype_detect::gray::read_gray_like_opencv;
use stereotype_detect::window::{DetectParams, Grouping};

/// Find objects with a Viola–Jones cascade read from an OpenCV XML file (Haar or LBP, either
/// file format), as OpenCV's CascadeClassifier::detectMultiScale does.
///
/// Each IMAGE is read as grey the way cv2.imread(…, IMREAD_GRAYSCALE) decodes it; the boxes
/// are drawn in green on a copy written to OUT/NAME.png (NAME = the image file stem). --json writes one object per
/// image with its boxes ([x, y, w, h] in pixels, top-left origin) and cluster sizes.
///
/// Examples:
///   stereotype detect --cascade haarcascade_frontalface_default.xml messi5.jpg --out found/
///   stereotype detect --cascade lbpcascade_frontalface_improved.xml a.png b.png \
///       --scale 1.2 --neighbors 5 --min-size 40 --out found/ --json found/faces.json
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Cascade XML file (opencv_traincascade or old Haar format).
    #[arg(long)]
    cascade: PathBuf,
    /// Images to search (.png .jpg .pgm .ppm).
    #[arg(required = true)]
    images: Vec<PathBuf>,
    /// Ratio between pyramid scales (OpenCV scaleFactor, > 1).
    #[arg(long, default_value_t = 1.1)]
    scale: f64,
    /// Hits a detection needs beyond the first (OpenCV minNeighbors); 0 lists raw hits.
    #[arg(long, default_value_t = 3)]
    neighbors: usize,
    /// Smallest object searched, in pixels (both sides); default: the cascade's window.
    #[arg(long)]
    min_size: Option<usize>,
    /// Largest object searched, in pixels (both sides); default: the image.
    #[arg(long)]
    max_size: Option<usize>,
    /// Folder for the annotated images.
    #[arg(long)]
    out: PathBuf,
    /// Also write the boxes as JSON to this file (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long)]
    force: bool,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let params = DetectParams {
        scale_factor: args.scale,
        min_size: args.min_size.map(|s| Size::new(s, s)),
        max_size: args.max_size.map(|s| Size::new(s, s)),
        grouping: Grouping::OpenCv {
            min_neighbors: args.neighbors,
            eps: 0.2,
        },
        ..DetectParams::default()
    };
    if let Err(e) = params.validate() {
        let flag = match &e {
            stereotype_detect::DetectError::InvalidParam { name, .. } => match *name {
                "scale_factor" => "--scale",
                "min_size" => "--min-size",
                _ => "a flag",
            },
            _ => "a flag",
        };
        bail!("{flag}: {e}");
    }
    // Every output is checked before any work, so that an existing file refused halfway does
    // not leave some images done, and two images of one name do not write one file.
    let outputs = overlay_paths(&args.images, &args.out)?;
    for out in &outputs {
        crate::util::refuse_overwrite(out, args.force)?;
    }
    if let Some(j) = args.json.as_ref().filter(|j| j.as_os_str() != "-") {
        crate::util::check_output(j, args.force)?;
    }
    let classifier = CascadeClassifier::load(&args.cascade)?;
    let window = classifier.cascade().window_size();
    let mut detector = classifier.into_detector();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating folder {}", args.out.display()))?;
    let mut report = Vec::new();
    for (path, out) in args.images.iter().zip(outputs) {
        let gray = read_gray_like_opencv(path)?;
        let found = detector.detect(&gray.view(), &params)?;
        let mut img = match io::read(path)?.to_rgb8() {
            Some(rgb) => rgb,
            None => color::rgb_from_gray(&gray.view()),
        };
        let green: Rgb8 = [0, 255, 0];
        for d in &found {
            let r = d.rect;
            for t in 0..2i64 {
                draw::rectangle(
                    &mut img.view_mut(),
                    (r.x as i64 - t, r.y as i64 - t),
                    (r.width as i64 + 2 * t, r.height as i64 + 2 * t),
                    green,
                );
            }
        }
        io::save(&out, &img.view())?;
        println!(
            "{}: {} object{} ({}x{} window) -> {}",
            path.display(),
            found.len(),
            if found.len() == 1 { "" } else { "s" },
            window.width,
            window.height,
            out.display()
        );
        for d in &found {
            println!(
                "  {} {} {} {} ({} hits)",
                d.rect.x, d.rect.y, d.rect.width, d.rect.height, d.neighbors
            );
        }
        report.push(serde_json::json!({
            "image": path.display().to_string(),
            "size_wh": [gray.width(), gray.height()],
            "boxes_xywh": found.iter().map(|d| [d.rect.x, d.rect.y, d.rect.width, d.rect.height]).collect::<Vec<_>>(),
            "neighbors": found.iter().map(|d| d.neighbors).collect::<Vec<_>>(),
            "output": out.display().to_string(),
        }));
    }
    if let Some(j) = &args.json {
        let doc = serde_json::json!({
            "cascade": args.cascade.display().to_string(),
            "window_wh": [window.width, window.height],
            "scale_factor": args.scale,
            "min_neighbors": args.neighbors,
            "min_size": args.min_size,
            "max_size": args.max_size,
            "results": report,
        });
        crate::util::write_json(j, &doc)?;
    }
    Ok(())
}

/// The overlay of each image: OUT/NAME.png, NAME its file stem.
///
/// # Errors
/// Two images with one stem (their overlays would be one file).
fn overlay_paths(images: &[PathBuf], out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut paths: Vec<PathBuf> = Vec::with_capacity(images.len());
    for image in images {
        let stem = image
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "image".into());
        let path = out.join(format!("{stem}.png"));
        if let Some(j) = paths.iter().position(|p| *p == path) {
            bail!(
                "{} and {} would both be drawn to {}: give images of different names",
                images[j].display(),
                image.display(),
                path.display()
            );
        }
        paths.push(path);
    }
    Ok(paths)
}
