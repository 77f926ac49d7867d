//! `stereotype dataset presses|candidates|preview`: cut labelled fingertip patches from
//! recordings (at the truth's fingertips, or where the typing recogniser proposes presses), and
//! look at (augmented) samples.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, bail};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use stereotype_learn::{
    AugmentParams, Augmenter, CutParams, DatasetParams, LabelCounts, PatchDataset, PressLabel,
    PressVerifier, RecordingInfo, Sample, SampleInfo, build_dataset, preview_grid,
};
use stereotype_stereo::SgmParams;
use stereotype_typing::recognizer::RecognizerParams;
use stereotype_typing::score::{Truth, match_presses};
use stereotype_typing::source::RecordingSource;
use stereotype_typing::{EventKind, KeyEvent};

use crate::cmd::learn_session::{Collector, hand_of};
use crate::cmd::type_cmd::{RunOptions, resolve_rig_layout, run_recognizer};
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
    Candidates(CandidatesArgs),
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

/// Cut patches where the typing recogniser proposes presses, labelled from truth.json: the
/// training set of a verifier that is to judge what the geometry proposes.
///
/// The recogniser runs on each recording with the geometry alone (no verifier). Every press it
/// types is cut at the tracked fingertip it was typed from and labelled `press` when the scorer
/// matches it to a true press (within --window-ms, DESIGN.md §4), and `rest` or `hover` (by
/// the truth's fingertip height, above 3 mm: hover) when it matches none; one that lies within
/// a true press of its finger but was too late to match is left out. Every --every frames each
/// tracked fingertip is cut as well and labelled from the truth's contact (`press`, `touch`:
/// rest, none: rest or hover by height); those are capped per label and recording at the
/// recording's number of press candidates (--sampled-per-label). Writes DS/manifest.json and
/// DS/patches.bin in the format of `dataset presses` (`train press --data DS` reads it).
///
/// Examples:
///   stereotype dataset candidates --recordings rec/* --val qs-s9 --out ds-cand
///   stereotype dataset candidates --recordings rec/a rec/b --every 0 --out ds-hard
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct CandidatesArgs {
    /// Recording folders (rig.yaml, layout.json, left/, right/, truth.json).
    #[arg(long, num_args = 1.., required = true)]
    recordings: Vec<PathBuf>,
    /// Output dataset folder.
    #[arg(long)]
    out: PathBuf,
    /// Also cut every tracked fingertip every N frames (0: the press candidates only).
    #[arg(long, default_value_t = 6)]
    every: usize,
    /// Sampled (not candidate) patches kept per label and recording (default: the recording's
    /// number of press candidates).
    #[arg(long)]
    sampled_per_label: Option<usize>,
    /// Recording folder names held out for validation (default: none, all train).
    #[arg(long)]
    val: Vec<String>,
    /// Largest time between a typed and a true press that matches them (ms).
    #[arg(long, default_value_t = 80.0)]
    window_ms: f64,
    /// Seed of the sampling.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Replace an existing dataset.
    #[arg(long)]
    force: bool,
}

/// The parts of a truth.json frame the candidate labels read.
#[derive(serde::Deserialize)]
struct TruthFrames {
    frames: Vec<TruthFrame>,
}

#[derive(serde::Deserialize)]
struct TruthFrame {
    index: usize,
    fingertips: Vec<TruthTip>,
}

#[derive(serde::Deserialize)]
struct TruthTip {
    finger: String,
    height_mm: f64,
    contact: String,
}

/// Height above the key tops above which a fingertip that is not pressing hovers (mm), as in
/// the guided session.
const HOVER_MM: f64 = 3.0;

fn label_by_height(h: f64) -> PressLabel {
    if h > HOVER_MM {
        PressLabel::Hover
    } else {
        PressLabel::Rest
    }
}

fn candidates(a: CandidatesArgs) -> anyhow::Result<()> {
    if !(a.window_ms > 0.0 && a.window_ms.is_finite()) {
        bail!(
            "--window-ms = {}: expected a positive number of milliseconds",
            a.window_ms
        );
    }
    let names: Vec<String> = a.recordings.iter().map(|d| util::folder_name(d)).collect();
    if let Some(v) = a.val.iter().find(|v| !names.contains(v)) {
        bail!("--val {v}: no recording of that folder name was given");
    }
    if let Some((i, n)) = names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(n))
    {
        bail!(
            "--recordings: {} and an earlier recording are both named {n:?}; the split and the \
             manifest go by folder name",
            a.recordings[i].display()
        );
    }
    // Refused before any work; the folder itself is only made when the dataset is saved.
    util::refuse_overwrite(&a.out.join("manifest.json"), a.force)?;
    // The built-in verifier is only the patch cutter here (its input spec): no veto.
    let net = crate::cmd::type_cmd::builtin_press_net()?;
    let mut samples = Vec::new();
    let mut infos = Vec::new();
    let mut recordings = Vec::new();
    let bar = util::progress(a.recordings.len() as u64, "recordings");
    for (ri, (dir, name)) in a.recordings.iter().zip(&names).enumerate() {
        bar.set_message(name.clone());
        let truth_path = dir.join("truth.json");
        let truth = Truth::read(&truth_path)?;
        let text = std::fs::read_to_string(&truth_path)
            .with_context(|| format!("reading {}", truth_path.display()))?;
        let frames: TruthFrames = serde_json::from_str(&text)
            .with_context(|| format!("{}: reading the frames", truth_path.display()))?;
        let scenario = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v["scenario"]["name"].as_str().map(str::to_string))
            .unwrap_or_else(|| "unknown".into());
        let tip = |frame: usize, finger: &str| {
            frames
                .frames
                .get(frame)
                .filter(|f| f.index == frame)
                .or_else(|| frames.frames.iter().find(|f| f.index == frame))
                .and_then(|f| f.fingertips.iter().find(|t| t.finger == finger))
        };
        let d = dir.to_string_lossy().into_owned();
        let (rig, layout) = resolve_rig_layout(&d, None, None)?;
        let mut source = RecordingSource::open(dir)?;
        let mut collector = Collector::new(Some(PressVerifier::from_net(&net)?), a.every);
        let mut hook = |rec: &stereotype_typing::recognizer::Recognizer,
                        f: &stereotype_typing::source::StereoFrame,
                        new: &[KeyEvent]|
         -> anyhow::Result<()> { collector.on_frame(rec, f, new) };
        let run = run_recognizer(
            &mut source,
            RunOptions {
                rig: &rig,
                layout,
                params: RecognizerParams::default(),
                overlay: None,
                events_out: None,
                triggers: None,
                live: false,
                verifier: None,
                max_frames: None,
                on_frame: Some(&mut hook),
                hand_models: None,
            },
        )
        .with_context(|| format!("running the recogniser on {}", dir.display()))?;
        let matched = match_presses(&run.events, &truth, a.window_ms);
        let presses: Vec<&KeyEvent> = run
            .events
            .iter()
            .filter(|e| e.kind == EventKind::Press)
            .collect();
        let split = if a.val.contains(name) { "val" } else { "train" };
        let mut cand = Vec::new();
        let mut sampled = Vec::new();
        for cut in collector.cuts() {
            let label = match cut.event {
                Some(i) => match matched.get(i) {
                    Some(Some(_)) => Some(PressLabel::Press),
                    Some(None) => {
                        // A press of this finger under way: a late candidate, not a false one.
                        let late = truth.presses.iter().any(|t| {
                            t.finger == cut.finger
                                && cut.t_ms >= t.contact_ms - a.window_ms
                                && cut.t_ms <= t.release_ms + a.window_ms
                        });
                        let h = tip(cut.frame, &cut.finger).map_or(cut.height_mm, |t| t.height_mm);
                        (!late).then(|| label_by_height(h))
                    }
                    None => None,
                },
                None => tip(cut.frame, &cut.finger).map(|t| match t.contact.as_str() {
                    "press" => PressLabel::Press,
                    "touch" => PressLabel::Rest,
                    _ => label_by_height(t.height_mm),
                }),
            };
            let Some(label) = label else { continue };
            let sample = Sample {
                patch: cut.patch.clone(),
                label,
                hand: hand_of(&cut.finger),
                finger: cut.finger.clone(),
            };
            let info = SampleInfo {
                recording: name.clone(),
                frame: cut.frame,
                finger: cut.finger.clone(),
                hand: sample.hand,
                label,
                split: split.into(),
                x: cut.centre_px[0],
                y: cut.centre_px[1],
            };
            if cut.event.is_some() {
                cand.push((sample, info));
            } else {
                sampled.push((sample, info));
            }
        }
        // The sampled patches, at most `per` of each label (seeded choice, kept in frame order).
        let per = a.sampled_per_label.unwrap_or(presses.len());
        let mut order: Vec<usize> = (0..sampled.len()).collect();
        order.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(
            a.seed.wrapping_add(ri as u64),
        ));
        let mut n = [0usize; 3];
        let mut keep = vec![false; sampled.len()];
        for i in order {
            let l = sampled[i].0.label.index();
            if n[l] < per {
                n[l] += 1;
                keep[i] = true;
            }
        }
        for (s, i) in cand.into_iter().chain(
            sampled
                .into_iter()
                .zip(keep)
                .filter_map(|(x, k)| k.then_some(x)),
        ) {
            samples.push(s);
            infos.push(i);
        }
        recordings.push(RecordingInfo {
            name: name.clone(),
            path: d,
            scenario,
            split: split.into(),
            counts: LabelCounts::default(),
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    let ds = PatchDataset::from_cut(samples, infos, recordings, "typing-candidates", a.seed)?;
    ds.save(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    print_counts(&ds, &a.out)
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
        Sub::Candidates(a) => candidates(a),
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
    print_counts(&ds, &a.out)?;
    let m = &ds.manifest;
    if let Some(path) = &a.json {
        let v = serde_json::json!({
            "out": a.out.display().to_string(),
            "samples": m.samples.len(),
            "counts": m.counts,
            "by_scenario": m.by_scenario,
            "recordings": m.recordings,
        });
        crate::util::write_json(path, &v)?;
    }
    Ok(())
}

/// Prints a dataset's counts per recording and split.
fn print_counts(ds: &PatchDataset, dir: &std::path::Path) -> anyhow::Result<()> {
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
        dir.display()
    )?;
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
