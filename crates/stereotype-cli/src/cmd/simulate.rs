//! `stereotype simulate`: render a synthetic stereo typing recording with exact ground truth.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use stereotype_sim::recording::{self, WriteOptions};
use stereotype_sim::{BUILTIN_SCENARIOS, Scenario, Simulator};

/// Render a synthetic stereo clip of hands typing on a keyboard, with exact ground truth.
///
/// Writes the recording folder: rig.yaml (OpenCV FileStorage), frames.csv, left/NNNNNN.png,
/// right/NNNNNN.png, layout.json and truth.json (true rig and keyboard pose, fingertips in 3D
/// and in both images per frame, every key press with its timing, the typed text).
///
/// rig.yaml is calibrated, as a user's would be: 20 chessboard pairs are rendered through the
/// same rig and calibrated as `stereotype calibrate stereo` does; the true rig is only in
/// truth.json (--true-rig writes the true one instead).
///
/// Built-in scenarios: quickstart (640x480, 60 fps, good light, a pangram), dim-light,
/// fast-typist (90 WPM), resting-hands (fingers rest on the home row: touches that are not
/// presses), printed-keyboard (a flat paper keyboard), numpad, noisy-webcam (30 fps, strong
/// noise, motion blur and JPEG loss), far-camera (1280x720 at 650 mm). Or a TOML file; every
/// field is optional (see docs/algorithms/sim.md).
///
/// Examples:
///   stereotype simulate --scenario quickstart --out rec/
///   stereotype simulate --scenario fast-typist --out rec/ --seconds 3 --seed 7 --preview p.png
///   stereotype simulate --scenario my.toml --out rec/ --rectified-gt 30 --force
///   stereotype simulate calibration --scenario quickstart --views 20 --out calib/
#[derive(Debug, clap::Args)]
#[command(
    verbatim_doc_comment,
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
pub struct Args {
    #[command(subcommand)]
    sub: Option<Sub>,
    /// A built-in scenario name or a TOML file.
    #[arg(long, default_value = "quickstart")]
    scenario: String,
    /// Output folder (created; an existing non-empty folder needs --force).
    #[arg(long, required_unless_present = "list")]
    out: Option<PathBuf>,
    /// Clip length in seconds (default: the scenario's).
    #[arg(long)]
    seconds: Option<f64>,
    /// Random seed (default: the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Also write the left depth map (truth/depth_NNNNNN.pfm, mm) every N frames.
    #[arg(long, value_name = "N", num_args = 0..=1, default_missing_value = "30")]
    depth: Option<usize>,
    /// Also write a rectified pair and its exact disparity (truth/rect_*.png, truth/disp_*.pfm)
    /// every N frames.
    #[arg(long, value_name = "N", num_args = 0..=1, default_missing_value = "30")]
    rectified_gt: Option<usize>,
    /// Write a preview PNG (left | right | depth) of one frame.
    #[arg(long)]
    preview: Option<PathBuf>,
    /// The frame shown in the preview (default: the middle one).
    #[arg(long)]
    preview_frame: Option<usize>,
    /// Write into an existing non-empty folder.
    #[arg(long)]
    force: bool,
    /// List the built-in scenarios and exit.
    #[arg(long)]
    list: bool,
    /// Write the simulator's true rig as rig.yaml instead of one calibrated from rendered
    /// chessboard pairs.
    #[arg(long)]
    true_rig: bool,
}

#[derive(Debug, clap::Subcommand)]
enum Sub {
    /// Render chessboard pairs through a scenario's rig, for `stereotype calibrate stereo`.
    ///
    /// Writes left/NNNNNN.png, right/NNNNNN.png, rig_true.yaml (the true rig) and truth.json
    /// (board, true rig, every board pose and the true corner pixels).
    ///
    /// Example:
    ///   stereotype simulate calibration --scenario quickstart --views 20 --out calib/
    ///   stereotype calibrate stereo --left 'calib/left/*.png' --right 'calib/right/*.png' --board 9x6 --square 25mm --out rig.yaml
    #[command(verbatim_doc_comment)]
    Calibration(CalibArgs),
}

#[derive(Debug, clap::Args)]
struct CalibArgs {
    /// A built-in scenario name or a TOML file (its rig and sensor are used).
    #[arg(long, default_value = "quickstart")]
    scenario: String,
    /// Output folder (created; an existing non-empty folder needs --force).
    #[arg(long)]
    out: PathBuf,
    /// Number of stereo pairs.
    #[arg(long, default_value_t = 20)]
    views: usize,
    /// Inner corners of the chessboard, COLSxROWS.
    #[arg(long, default_value = "9x6")]
    board: String,
    /// Square side in millimetres.
    #[arg(long, default_value_t = 25.0)]
    square_mm: f64,
    /// Samples per pixel.
    #[arg(long, default_value_t = 16)]
    spp: usize,
    /// Random seed of the poses and noise (default: the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Write into an existing non-empty folder.
    #[arg(long)]
    force: bool,
}

/// Replaces `dir/rig.yaml` (the true rig `recording::write` wrote) with one calibrated from
/// 20 chessboard pairs rendered through the simulator's rig; returns the stereo RMS (px).
///
/// # Errors
/// Rendering or calibration failures, or a file that cannot be written.
pub fn write_calibrated_rig(sim: &Simulator, dir: &Path) -> anyhow::Result<f64> {
    let p = stereotype_sim::calibration::CalibrationParams::default();
    let bar = crate::util::progress(p.views as u64, "calibrating the rig");
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let views = sim.render_calibration(&p, &mut |done, _| bar.set_position(done as u64))?;
    bar.finish_and_clear();
    let pairs: Vec<_> = views
        .iter()
        .map(|v| {
            (
                stereotype_core::color::gray_from_rgb(&v.left.view()),
                stereotype_core::color::gray_from_rgb(&v.right.view()),
            )
        })
        .collect();
    let (rig, rms) = crate::cmd::calibrate::rig_from_pairs(&pairs, p.cols, p.rows, p.square_mm)
        .context("calibrating the simulated rig from its chessboard pairs")?;
    let path = dir.join("rig.yaml");
    stereotype_calib::files::write_rig(&path, &rig)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(rms)
}

fn run_calibration(a: CalibArgs) -> anyhow::Result<()> {
    let (cols, rows) = a
        .board
        .split_once(['x', 'X'])
        .and_then(|(c, r)| Some((c.trim().parse().ok()?, r.trim().parse().ok()?)))
        .with_context(|| format!("--board {}: expected COLSxROWS such as 9x6", a.board))?;
    let p = stereotype_sim::calibration::CalibrationParams {
        views: a.views,
        cols,
        rows,
        square_mm: a.square_mm,
        spp: a.spp,
    };
    p.validate()?;
    let mut sc = Scenario::resolve(&a.scenario)?;
    // Only the rig and sensor matter: keep the typing plan short.
    sc.seconds = 0.1;
    let sim = Simulator::new(&sc, a.seed)?;
    check_dir(&a.out, a.force)?;
    let bar = crate::util::progress(p.views as u64, "calibration");
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let n = stereotype_sim::calibration::write_calibration(&sim, &a.out, &p, &mut |done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    println!(
        "{}: {n} chessboard pairs {}x{} ({cols}x{rows} inner corners, {} mm squares), true baseline {:.3} mm",
        a.out.display(),
        sim.rig.left.width,
        sim.rig.left.height,
        a.square_mm,
        sim.rig.right_from_left.t.norm()
    );
    if n < p.views {
        bail!("only {n} of {} poses fit the board in both images", p.views);
    }
    Ok(())
}

fn every(n: Option<usize>, frames: usize) -> anyhow::Result<Vec<usize>> {
    match n {
        None => Ok(Vec::new()),
        Some(0) => bail!("--depth / --rectified-gt N must be at least 1"),
        Some(n) => Ok((0..frames).step_by(n).collect()),
    }
}

fn check_dir(dir: &Path, force: bool) -> anyhow::Result<()> {
    if dir.exists() {
        if !dir.is_dir() {
            bail!("{} exists and is not a folder", dir.display());
        }
        let non_empty = std::fs::read_dir(dir)
            .with_context(|| format!("reading {}", dir.display()))?
            .next()
            .is_some();
        if non_empty && !force {
            bail!(
                "{} is not empty; pass --force to write into it",
                dir.display()
            );
        }
    }
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if let Some(Sub::Calibration(c)) = a.sub {
        return run_calibration(c);
    }
    if a.list {
        for n in BUILTIN_SCENARIOS {
            println!("{n}");
        }
        return Ok(());
    }
    let Some(out) = a.out else {
        bail!("--out is required")
    };
    let mut sc = Scenario::resolve(&a.scenario)?;
    if let Some(s) = a.seconds {
        sc.seconds = s;
    }
    sc.validate().context("--seconds")?;
    let sim = Simulator::new(&sc, a.seed)?;
    check_dir(&out, a.force)?;
    let opts = WriteOptions {
        depth_frames: every(a.depth, sim.frames)?,
        rectified_frames: every(a.rectified_gt, sim.frames)?,
        rectified_spp: 16,
    };
    let bar = crate::util::progress(sim.frames as u64, "simulate");
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    recording::write(&sim, &out, &opts, &mut |done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    let rig_note = if a.true_rig {
        "rig.yaml is the true rig".to_string()
    } else {
        let rms = write_calibrated_rig(&sim, &out)?;
        format!(
            "rig.yaml calibrated from 20 rendered chessboard pairs (stereo RMS {rms:.3} px; the true rig is in truth.json)"
        )
    };
    if let Some(p) = &a.preview {
        crate::util::check_output(p, a.force)?;
        let f = a
            .preview_frame
            .unwrap_or(sim.frames / 2)
            .min(sim.frames - 1);
        let img = recording::preview(&sim, f);
        stereotype_core::io::save(p, &img.view())?;
    }
    println!(
        "{}: {} frames {}x{} at {} fps, {} presses, text {:?}",
        out.display(),
        sim.frames,
        sim.rig.left.width,
        sim.rig.left.height,
        sim.scenario.rig.fps,
        sim.presses_in_clip().len(),
        sim.typed_text()
    );
    println!("{rig_note}");
    Ok(())
}
