//! `stereotype train press`: train the CNN press verifier on a patch dataset.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use stereotype_learn::{
    ArchSpec, AugmentParams, InputSpec, ModelSpec, PatchDataset, PressLabel, PressNet, TrainEvent,
    TrainParams, check_trainable, train,
};

use crate::util;

/// Train models.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Sub,
}

#[derive(Debug, clap::Subcommand)]
enum Sub {
    Press(PressArgs),
}

/// Train the CNN press verifier on a dataset from `stereotype dataset presses`: input grey +
/// height, 3 conv + pool stages, dense, softmax over hover / rest / press. --arch fast (default):
/// 2x mean downscale, 8/16/32 channels, dense 32 (~0.75 M multiply-adds per patch); --arch
/// baseline: the original design's 32/32/64, dense 128 at full resolution (~17 M).
///
/// Prints train / validation loss and accuracy per epoch, stops early when the validation loss
/// has not improved for --patience epochs, keeps the best epoch's weights, and prints the
/// confusion matrix. Writes OUT/model.safetensors and OUT/spec.json (versioned input spec).
/// Deterministic for a given --seed.
///
/// Examples:
///   stereotype train press --data ds --epochs 20 --out model
///   stereotype train press --data ds --epochs 5 --out m --no-augment --seed 7 --json -
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct PressArgs {
    /// Dataset folder.
    #[arg(long)]
    data: PathBuf,
    /// Largest number of epochs.
    #[arg(long, default_value_t = 20)]
    epochs: usize,
    /// Output model folder.
    #[arg(long)]
    out: PathBuf,
    /// Mini-batch size.
    #[arg(long, default_value_t = 32)]
    batch: usize,
    /// AdamW learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Epochs without a better validation loss before stopping (0 = never).
    #[arg(long, default_value_t = 5)]
    patience: usize,
    /// Seed of the weights, the shuffling and the augmentation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Train on the patches as stored (same as --augment none).
    #[arg(long)]
    no_augment: bool,
    /// Augmentation: `mild` (rotation ±10°, shift ±5 %, zoom ±10 %, flip, photometric), `full`
    /// (the original design's Keras ranges: ±20°, ±20 %, shear 0.2, zoom ±20 %) or `none`.
    #[arg(long, default_value = "mild", value_parser = ["mild", "full", "none"])]
    augment: String,
    /// Network: `fast` (the verifier's default) or `baseline` (the original design's).
    #[arg(long, default_value = "fast", value_parser = ["fast", "baseline"])]
    arch: String,
    /// Replace an existing model.
    #[arg(long)]
    force: bool,
    /// Also write the report (epochs, confusion) as JSON to FILE (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Runs the subcommand.
pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        Sub::Press(a) => press(a),
    }
}

fn press(a: PressArgs) -> anyhow::Result<()> {
    util::check_output(&a.out.join("spec.json"), a.force)?;
    let ds = PatchDataset::load(&a.data)
        .with_context(|| format!("reading dataset {}", a.data.display()))?;
    let (tr, va) = ds.split();
    check_trainable(&tr).with_context(|| format!("dataset {}", a.data.display()))?;
    let input = InputSpec {
        patch_size: ds.manifest.patch_size,
        height_gain_per_px: ds.manifest.height_gain_per_px,
        height_num_disparities: ds.manifest.height_num_disparities,
        ..InputSpec::default()
    };
    let arch = if a.arch == "baseline" {
        ArchSpec::baseline()
    } else {
        ArchSpec::fast()
    };
    let mut net = PressNet::new(ModelSpec::new(input, arch), a.seed)?;
    let params = TrainParams {
        epochs: a.epochs,
        batch_size: a.batch,
        learning_rate: a.lr,
        patience: a.patience,
        seed: a.seed,
        augment: match (a.no_augment, a.augment.as_str()) {
            (true, _) | (_, "none") => None,
            (_, "full") => Some(AugmentParams::default()),
            _ => Some(AugmentParams::mild()),
        },
        ..TrainParams::default()
    };
    params.validate()?;
    eprintln!(
        "train {} samples, val {} samples ({} recordings)",
        tr.len(),
        va.len(),
        ds.manifest.recordings.len()
    );
    let bar = util::progress(tr.len().div_ceil(a.batch.max(1)) as u64, "epoch 1");
    let report = train(&mut net, &tr, &va, &params, |ev| match ev {
        TrainEvent::Step { epoch, step, .. } => {
            bar.set_message(format!("epoch {epoch}"));
            bar.set_position(step as u64);
        }
        TrainEvent::Epoch(s) => {
            let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
            // `suspend` + eprintln, not `bar.println`: the lines must also reach a log file
            // (the bar hides itself when stderr is not a terminal, and its println with it).
            bar.suspend(|| {
                eprintln!(
                    "epoch {:>3}  train loss {:.4} acc {:.3}  val loss {} acc {}  {:.1}s",
                    s.epoch,
                    s.train_loss,
                    s.train_accuracy,
                    f(s.val_loss),
                    f(s.val_accuracy),
                    s.seconds
                );
            });
            bar.reset();
        }
    })?;
    bar.finish_and_clear();
    let best = report
        .epochs
        .get(report.best_epoch.saturating_sub(1))
        .copied();
    *net.notes_mut() = serde_json::json!({
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "dataset": a.data.display().to_string(),
        "train_counts": report.train_counts,
        "val_counts": report.val_counts,
        "best_epoch": report.best_epoch,
        "val_accuracy": best.and_then(|b| b.val_accuracy),
        "confusion": report.confusion,
        "confusion_set": report.confusion_set,
        "recordings": ds.manifest.recordings.iter().map(|r| serde_json::json!({
            "name": r.name, "scenario": r.scenario, "split": r.split,
        })).collect::<Vec<_>>(),
        "augment": if a.no_augment { "none" } else { a.augment.as_str() },
        "seed": a.seed,
    });
    net.save(&a.out)
        .with_context(|| format!("writing {}", a.out.display()))?;
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "kept epoch {} of {}{}",
        report.best_epoch,
        report.epochs.len(),
        if report.stopped_early {
            " (stopped early)"
        } else {
            ""
        }
    )?;
    writeln!(
        out,
        "confusion on {} (rows truth, columns predicted):",
        report.confusion_set
    )?;
    write!(out, "{:>8}", "")?;
    for l in PressLabel::ALL {
        write!(out, "{:>8}", l.name())?;
    }
    writeln!(out)?;
    for (i, row) in report.confusion.iter().enumerate() {
        write!(out, "{:>8}", PressLabel::ALL[i].name())?;
        for v in row {
            write!(out, "{v:>8}")?;
        }
        writeln!(out)?;
    }
    writeln!(out, "wrote {}", a.out.display())?;
    if let Some(path) = &a.json {
        crate::util::write_json(path, &report)?;
    }
    Ok(())
}
