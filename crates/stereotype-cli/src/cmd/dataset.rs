//! `stereotype dataset presses|preview`: cut labelled fingertip patches from recordings, and
//! look at (augmented) samples.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, bail};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use stereotype_learn::{
    AugmentParams, Augmenter, CutParams, DatasetParams, PatchDataset, build_dataset, preview_grid,
};
use stereotype_stereo::SgmParams;

use crate::util;

/// Patch datasets for the CNN press verifier.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(Debug, clap::Subcommand)]
enum Sub {
    Presses(PressesArgs),
    Preview(PreviewArgs),
}

/// Cut 64×64 grey + height patches around every fingertip of simulator recordings, labelled
/// press / rest / hover from truth.json, balanced, split into train / val by recording.
///
/// Centres are truth.json's left_px mapped into the rectified left image; the height channel is
/// SGM disparity on the rectified pair relative to the patch median (docs/algorithms/learn.md).
/// Writes DS/manifest.json (counts per label, split and scenario; one entry per patch) and
/// DS/patches.bin.
///
/// Examples:
///   stereotype dataset presses --recordings rec/qs rec/noisy --out ds
///   stereotype dataset presses --recordings rec/* --val rec-noisy --out ds --seed 3
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct PressesArgs {
    /// Recording folders (rig.yaml, left/, right/, truth.json).
    #[arg(long, num_args = 1.., required = true)]
    recordings: Vec<PathBuf>,
    /// Output dataset folder.
    #[arg(long)]
    out: PathBuf,
    /// Samples kept per label and recording (default: the press count, so hover and rest are
    /// cut down to it).
    #[arg(long)]
    per_label: Option<usize>,
    /// Fraction of the recordings held out for validation (with at least 2 recordings).
    #[arg(long, default_value_t = 0.25)]
    val_fraction: f64,
    /// Recording folder names to hold out for validation (overrides --val-fraction).
    #[arg(long)]
    val: Vec<String>,
    /// Seed of the sampling and the split.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Patch side, px.
    #[arg(long, default_value_t = 64)]
    patch_size: usize,
    /// Disparities searched by SGM for the height channel (multiple of 16).
    #[arg(long, default_value_t = 128)]
    num_disparities: u32,
    /// Replace an existing dataset.
    #[arg(long)]
    force: bool,
    /// Also write the manifest's counts as JSON to FILE (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Draw a grid of (augmented) samples of a dataset: grey patch, height channel (turbo), label.
///
/// Examples:
///   stereotype dataset preview ds --out grid.png
///   stereotype dataset preview ds --out raw.png --no-augment --count 64
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct PreviewArgs {
    /// Dataset folder.
    dataset: PathBuf,
    /// Output PNG.
    #[arg(long)]
    out: PathBuf,
    /// Samples drawn.
    #[arg(long, default_value_t = 32)]
    count: usize,
    /// Cells per row.
    #[arg(long, default_value_t = 8)]
    cols: usize,
    /// Seed of the choice and of the augmentation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Show the patches as stored, without augmentation.
    #[arg(long)]
    no_augment: bool,
    /// Replace an existing file.
    #[arg(long)]
    force: bool,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Sub::Presses(a) => presses(a),
        Sub::Preview(a) => preview(a),
    }
}

fn presses(a: PressesArgs) -> anyhow::Result<()> {
    let manifest = a.out.join("manifest.json");
    util::check_output(&manifest, a.force)?;
    let params = DatasetParams {
        cut: CutParams {
            patch_size: a.patch_size,
            sgm: SgmParams {
                num_disparities: a.num_disparities,
                ..CutParams::default().sgm
            },
            ..CutParams::default()
        },
        per_label: a.per_label,
        val_fraction: a.val_fraction,
        val_recordings: a.val.clone(),
        seed: a.seed,
    };
    let bar = util::progress(0, "frames");
    let ds = build_dataset(&a.recordings, &params, |p| {
        bar.set_length(p.frames.1 as u64);
        bar.set_position(p.frames.0 as u64);
        bar.set_message(format!(
            "{} ({}/{})",
            p.recording,
            p.recording_index.0 + 1,
            p.recording_index.1
        ));
    })
    .context("building the dataset")?;
    bar.finish_and_clear();
    ds.save(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    let m = &ds.manifest;
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{:<24} {:>6} {:>7} {:>6} {:>6}",
        "recording", "split", "press", "rest", "hover"
    )?;
    for r in &m.recordings {
        writeln!(
            out,
            "{:<24} {:>6} {:>7} {:>6} {:>6}",
            r.name, r.split, r.counts.press, r.counts.rest, r.counts.hover
        )?;
    }
    for (split, c) in &m.counts {
        writeln!(
            out,
            "{split:<24} {:>6} {:>7} {:>6} {:>6}",
            "", c.press, c.rest, c.hover
        )?;
    }
    writeln!(
        out,
        "wrote {} patches to {}",
        m.samples.len(),
        a.out.display()
    )?;
    if let Some(path) = &a.json {
        let v = serde_json::json!({
            "out": a.out.display().to_string(),
            "samples": m.samples.len(),
            "counts": m.counts,
            "by_scenario": m.by_scenario,
            "recordings": m.recordings,
        });
        let text = serde_json::to_string_pretty(&v)? + "\n";
        if path.as_os_str() == "-" {
            out.write_all(text.as_bytes())?;
        } else {
            std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
        }
    }
    Ok(())
}

fn preview(a: PreviewArgs) -> anyhow::Result<()> {
    util::check_output(&a.out, a.force)?;
    let ds = PatchDataset::load(&a.dataset)
        .with_context(|| format!("reading dataset {}", a.dataset.display()))?;
    if ds.samples.is_empty() {
        bail!("{} holds no samples", a.dataset.display());
    }
    let mut idx: Vec<usize> = (0..ds.samples.len()).collect();
    idx.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(a.seed));
    idx.truncate(a.count.max(1));
    idx.sort_unstable();
    let picked: Vec<_> = if a.no_augment {
        idx.iter().map(|&i| ds.samples[i].clone()).collect()
    } else {
        let mut aug = Augmenter::new(AugmentParams::default(), a.seed)?;
        idx.iter()
            .map(|&i| aug.augment(&ds.samples[i]))
            .collect::<Result<_, _>>()?
    };
    let img = preview_grid(&picked, a.cols);
    stereotype_core::io::save(&a.out, &img.view())
        .with_context(|| format!("writing {}", a.out.display()))?;
    println!(
        "wrote {} ({} samples, {}x{})",
        a.out.display(),
        picked.len(),
        img.width(),
        img.height()
    );
    Ok(())
}
