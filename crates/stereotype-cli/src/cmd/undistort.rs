//! `stereotype undistort`: remove lens distortion from an image.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, bail};
use nalgebra::Matrix3;
use stereotype_calib::files::read_camera;
use stereotype_calib::{FixedMap, rectify_map, remap_fixed_rgb};
use stereotype_core::{Image, Rgb8};

/// Undistort an image with a calibrated camera (OpenCV cv::undistort: same camera matrix).
///
/// The camera file may be a `calibrate mono` output, an OpenCV calibration YAML
/// (camera_matrix / distortion_coefficients), a rig.yaml (its left camera) or a ROS
/// camera_info file.
///
/// Example:
///   stereotype undistort --camera left.yaml left01.jpg --out left01_undistorted.png
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// The camera file.
    #[arg(long)]
    camera: PathBuf,
    /// The input image.
    image: PathBuf,
    /// The output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Overwrite the output file.
    #[arg(long)]
    force: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let (cam, size) = read_camera(&a.camera)?;
    let img = stereotype_core::io::read_rgb8(&a.image)
        .with_context(|| format!("reading {}", a.image.display()))?;
    if let Some(s) = size
        && s != img.size()
    {
        bail!(
            "{} is {}, but the camera was calibrated at {s}",
            a.image.display(),
            img.size()
        );
    }
    crate::util::check_output(&a.out, a.force)?;
    let map = FixedMap::from_map(&rectify_map(
        &cam,
        &Matrix3::identity(),
        &cam.k(),
        img.size(),
    )?);
    let mut out = Image::<Rgb8>::new(img.width(), img.height());
    remap_fixed_rgb(&img.view(), &map, &mut out.view_mut(), [0, 0, 0])?;
    stereotype_core::io::save(&a.out, &out.view())
        .with_context(|| format!("writing {}", a.out.display()))?;
    writeln!(std::io::stdout(), "wrote {}", a.out.display())?;
    Ok(())
}
