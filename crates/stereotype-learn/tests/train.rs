//! Training, saving and loading the CNN on a tiny synthetic problem.
//!
//! The three classes differ in mean brightness (hover ≈ 60, rest ≈ 128, press ≈ 196 grey
//! levels, uniform per-pixel noise ±20) and in the height channel (±40 levels), so they are linearly
//! separable by the patch mean with class means 68 levels apart against a noise of the 256-pixel mean below 1 level; any working
//! conv + dense + softmax stack trained with Adam must therefore exceed 95 % validation
//! accuracy within a few epochs (the threshold the issue asks for). Round trips must be
//! bit-identical (same f32 weights, same kernels); training twice with one seed must give
//! identical losses (candle's CPU kernels reduce in a fixed order for a fixed thread count).

use stereotype_core::Image;
use stereotype_learn::{
    ArchSpec, Hand, InputSpec, LearnError, ModelSpec, Patch, PressLabel, PressNet, Sample,
    TrainParams, train,
};
use stereotype_testkit::rng;

use rand::RngExt;

const S: usize = 16;

fn spec() -> ModelSpec {
    ModelSpec::new(
        InputSpec {
            patch_size: S,
            ..InputSpec::default()
        },
        ArchSpec {
            downscale: 1,
            conv: [4, 4, 8],
            dense: 16,
            ..ArchSpec::default()
        },
    )
}

fn synthetic(n_per_class: usize, seed: u64) -> Vec<Sample> {
    let mut r = rng(seed);
    let mut out = Vec::new();
    for i in 0..n_per_class {
        for (label, mean, h) in [
            (PressLabel::Hover, 60.0, 168.0),
            (PressLabel::Rest, 128.0, 128.0),
            (PressLabel::Press, 196.0, 88.0),
        ] {
            let grey = Image::from_fn(S, S, |_, _| {
                (mean + r.random_range(-20.0..20.0f64)).clamp(0.0, 255.0) as u8
            });
            let height = Image::from_fn(S, S, |_, _| {
                (h + r.random_range(-10.0..10.0f64)).clamp(0.0, 255.0) as u8
            });
            let hand = if i % 2 == 0 { Hand::Left } else { Hand::Right };
            out.push(Sample {
                patch: Patch { grey, height },
                label,
                hand,
                finger: if i % 2 == 0 { "L2".into() } else { "R2".into() },
            });
        }
    }
    out
}

fn params(seed: u64) -> TrainParams {
    TrainParams {
        epochs: 12,
        batch_size: 16,
        learning_rate: 3e-3,
        patience: 4,
        seed,
        augment: None,
        ..TrainParams::default()
    }
}

#[test]
fn separable_data_trains_above_95_percent() {
    let (tr, va) = (synthetic(40, 1), synthetic(20, 2));
    let mut net = PressNet::new(spec(), 3).unwrap();
    let mut steps = 0;
    let rep = train(&mut net, &tr, &va, &params(4), |_| steps += 1).unwrap();
    let best = &rep.epochs[rep.best_epoch - 1];
    let acc = best.val_accuracy.unwrap();
    assert!(acc > 0.95, "val accuracy {acc} ({:?})", rep.epochs);
    // The confusion matrix counts the validation set with the kept weights.
    let total: usize = rep.confusion.iter().flatten().sum();
    assert_eq!(total, va.len());
    let diag: usize = (0..3).map(|i| rep.confusion[i][i]).sum();
    assert!(diag as f64 / total as f64 > 0.95);
    assert_eq!(rep.val_counts, [20, 20, 20]);
    // Press patches score high, hover patches low.
    let press: Vec<Patch> = va
        .iter()
        .filter(|s| s.label == PressLabel::Press)
        .map(|s| s.patch.clone())
        .collect();
    let hover: Vec<Patch> = va
        .iter()
        .filter(|s| s.label == PressLabel::Hover)
        .map(|s| s.patch.clone())
        .collect();
    let mp = net.score(&press).iter().sum::<f32>() / press.len() as f32;
    let mh = net.score(&hover).iter().sum::<f32>() / hover.len() as f32;
    assert!(mp > 0.8 && mh < 0.2, "press {mp} hover {mh}");
    assert!(steps > rep.epochs.len());
}

#[test]
fn same_seed_same_training() {
    let (tr, va) = (synthetic(8, 5), synthetic(4, 6));
    let p = TrainParams {
        epochs: 2,
        augment: Some(stereotype_learn::AugmentParams::default()),
        ..params(9)
    };
    let run = || {
        let mut net = PressNet::new(spec(), 11).unwrap();
        let rep = train(&mut net, &tr, &va, &p, |_| {}).unwrap();
        let losses: Vec<f64> = rep.epochs.iter().map(|e| e.train_loss).collect();
        (
            losses,
            net.score(&[va[0].patch.clone(), va[1].patch.clone()]),
        )
    };
    assert_eq!(run(), run());
}

#[test]
fn save_load_round_trip_and_refusals() {
    let dir = tempfile::tempdir().unwrap();
    let net = PressNet::new(spec(), 21).unwrap();
    net.save(dir.path()).unwrap();
    let expect = InputSpec {
        patch_size: S,
        ..InputSpec::default()
    };
    let back = PressNet::load_expecting(dir.path(), &expect).unwrap();
    let batch: Vec<Patch> = synthetic(3, 7).into_iter().map(|s| s.patch).collect();
    assert_eq!(net.score(&batch), back.score(&batch));
    assert_eq!(net.spec(), back.spec());

    // The default input spec (64×64) differs: refused, naming the file and the field.
    let err = PressNet::load(dir.path()).unwrap_err();
    assert!(
        matches!(
            err,
            LearnError::ModelMismatch {
                what: "input.patch_size",
                ..
            }
        ),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("spec.json") && msg.contains("input.patch_size") && msg.contains("64"),
        "{msg}"
    );

    // Another version: refused with both numbers in the message.
    let sp = dir.path().join("spec.json");
    let text = std::fs::read_to_string(&sp).unwrap();
    assert!(text.contains("\"version\": 2"), "{text}");
    std::fs::write(&sp, text.replace("\"version\": 2", "\"version\": 1")).unwrap();
    let err = PressNet::load_expecting(dir.path(), &expect).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(
            err,
            LearnError::ModelMismatch {
                what: "version",
                ..
            }
        ),
        "{msg}"
    );
    assert!(
        msg.contains("version is 1") && msg.contains("reads 2") && msg.contains("spec.json"),
        "{msg}"
    );
}

#[test]
fn wrong_patch_size_is_an_error_not_a_panic() {
    let net = PressNet::new(spec(), 1).unwrap();
    let err = net
        .try_score(&[Patch::blank(S), Patch::blank(S + 8)])
        .unwrap_err();
    assert!(
        matches!(err, LearnError::PatchSize { index: 1, .. }),
        "{err}"
    );
    let s = net.score(&[Patch::blank(S + 8)]);
    assert!(s[0].is_nan());
    assert!(net.score(&[]).is_empty());
}

#[test]
fn empty_or_one_class_dataset_is_refused_before_training() {
    let mut net = PressNet::new(spec(), 1).unwrap();
    let mut called = false;
    let err = train(&mut net, &[], &[], &params(0), |_| called = true).unwrap_err();
    assert!(matches!(err, LearnError::UnusableDataset { .. }), "{err}");
    let one: Vec<Sample> = synthetic(5, 1)
        .into_iter()
        .filter(|s| s.label == PressLabel::Press)
        .collect();
    let err = train(&mut net, &one, &[], &params(0), |_| called = true).unwrap_err();
    assert!(err.to_string().contains("one class"), "{err}");
    assert!(!called, "no step may run on an unusable dataset");
}
