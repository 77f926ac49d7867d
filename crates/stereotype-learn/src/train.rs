//! Training: seeded mini-batch AdamW on cross-entropy, per-epoch train/validation loss and
//! accuracy, early stopping on the validation loss, a confusion matrix at the end.

use std::time::Instant;

use candle_core::Tensor;
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::LearnError;
use crate::augment::{AugmentParams, Augmenter};
use crate::model::PressNet;
use crate::patch::{PressLabel, Sample};

/// Training settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainParams {
    /// Largest number of passes over the training set.
    pub epochs: usize,
    /// Mini-batch size.
    pub batch_size: usize,
    /// AdamW learning rate.
    pub learning_rate: f64,
    /// AdamW decoupled weight decay.
    pub weight_decay: f64,
    /// Stop after this many epochs without a lower validation loss (0 = never stop early).
    pub patience: usize,
    /// Seed of the shuffling and the augmentation (the weights' seed is [`PressNet::new`]'s).
    pub seed: u64,
    /// Augmentation of training batches; `None` trains on the patches as they are.
    pub augment: Option<AugmentParams>,
}

impl Default for TrainParams {
    /// Keras-like defaults: Adam 1e-3, batch 32, patience 5.
    fn default() -> Self {
        Self {
            epochs: 30,
            batch_size: 32,
            learning_rate: 1e-3,
            weight_decay: 1e-4,
            patience: 5,
            seed: 0,
            augment: Some(AugmentParams::default()),
        }
    }
}

impl TrainParams {
    /// Checks the settings.
    ///
    /// # Errors
    /// Zero epochs or batch, a learning rate outside `(0, 1]`, invalid augmentation ranges.
    pub fn validate(&self) -> Result<(), LearnError> {
        if self.epochs == 0 {
            return Err(LearnError::InvalidParam {
                name: "epochs",
                got: "0".into(),
                expected: "at least 1",
            });
        }
        if self.batch_size == 0 {
            return Err(LearnError::InvalidParam {
                name: "batch_size",
                got: "0".into(),
                expected: "at least 1",
            });
        }
        if !(self.learning_rate > 0.0 && self.learning_rate <= 1.0) {
            return Err(LearnError::InvalidParam {
                name: "learning_rate",
                got: self.learning_rate.to_string(),
                expected: "0 < lr ≤ 1",
            });
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            return Err(LearnError::InvalidParam {
                name: "weight_decay",
                got: self.weight_decay.to_string(),
                expected: "≥ 0",
            });
        }
        if let Some(a) = &self.augment {
            a.validate()?;
        }
        Ok(())
    }
}

/// Loss and accuracy of one epoch.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct EpochStats {
    /// 1-based epoch.
    pub epoch: usize,
    /// Mean training cross-entropy over the epoch's (augmented) batches.
    pub train_loss: f64,
    /// Training accuracy over the same batches, 0..1.
    pub train_accuracy: f64,
    /// Validation cross-entropy (no augmentation); `None` without a validation set.
    pub val_loss: Option<f64>,
    /// Validation accuracy, 0..1.
    pub val_accuracy: Option<f64>,
    /// Wall time of the epoch, s.
    pub seconds: f64,
}

/// What [`train`] reports while it runs.
#[derive(Clone, Copy, Debug)]
pub enum TrainEvent<'a> {
    /// One optimiser step done.
    Step {
        /// 1-based epoch.
        epoch: usize,
        /// Steps done in this epoch.
        step: usize,
        /// Steps per epoch.
        steps: usize,
        /// This batch's loss.
        loss: f64,
    },
    /// An epoch finished.
    Epoch(&'a EpochStats),
}

/// The result of [`train`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrainReport {
    /// Every epoch run.
    pub epochs: Vec<EpochStats>,
    /// The epoch whose weights were kept (lowest validation loss, or the last without one).
    pub best_epoch: usize,
    /// Whether early stopping ended the run.
    pub stopped_early: bool,
    /// `confusion[truth][predicted]` over the validation set (training set without one),
    /// classes in [`PressLabel::ALL`] order.
    pub confusion: [[usize; 3]; 3],
    /// Which set the confusion matrix counts (`val` or `train`).
    pub confusion_set: &'static str,
    /// Samples per class in the training set.
    pub train_counts: [usize; 3],
    /// Samples per class in the validation set.
    pub val_counts: [usize; 3],
}

fn counts(s: &[Sample]) -> [usize; 3] {
    let mut c = [0; 3];
    for x in s {
        c[x.label.index()] += 1;
    }
    c
}

/// Checks that a training set can train a classifier: non-empty, with at least two classes.
///
/// # Errors
/// [`LearnError::UnusableDataset`].
pub fn check_trainable(train: &[Sample]) -> Result<(), LearnError> {
    if train.is_empty() {
        return Err(LearnError::UnusableDataset {
            what: "train",
            detail: "no samples".into(),
        });
    }
    let c = counts(train);
    let present: Vec<&str> = PressLabel::ALL
        .iter()
        .filter(|l| c[l.index()] > 0)
        .map(|l| l.name())
        .collect();
    if present.len() < 2 {
        return Err(LearnError::UnusableDataset {
            what: "train",
            detail: format!(
                "one class only ({}: {} samples); a classifier needs at least two",
                present.first().copied().unwrap_or("-"),
                train.len()
            ),
        });
    }
    Ok(())
}

/// Loss sum, correct count and predictions over `samples` in batches, without augmentation.
fn evaluate(
    net: &PressNet,
    samples: &[Sample],
    batch: usize,
) -> Result<(f64, usize, Vec<usize>), LearnError> {
    let (mut loss, mut correct) = (0.0, 0usize);
    let mut preds = Vec::with_capacity(samples.len());
    for chunk in samples.chunks(batch.max(1)) {
        let refs: Vec<_> = chunk.iter().map(|s| &s.patch).collect();
        let x = net.input_tensor(&refs)?;
        let y = labels_tensor(net, chunk.iter().map(|s| s.label))?;
        let logits = net.logits(&x)?;
        let l = candle_nn::loss::cross_entropy(&logits, &y)?.to_scalar::<f32>()?;
        loss += f64::from(l) * chunk.len() as f64;
        let p: Vec<u32> = logits.argmax(1)?.to_vec1()?;
        for (s, &k) in chunk.iter().zip(&p) {
            correct += usize::from(s.label.index() == k as usize);
            preds.push(k as usize);
        }
    }
    Ok((loss, correct, preds))
}

fn labels_tensor(
    net: &PressNet,
    labels: impl Iterator<Item = PressLabel>,
) -> Result<Tensor, LearnError> {
    let v: Vec<u32> = labels.map(|l| l.index() as u32).collect();
    let n = v.len();
    Ok(Tensor::from_vec(v, n, net.device())?)
}

/// Trains `net` in place on `train`, validating on `val` after every epoch, and keeps the
/// weights of the epoch with the lowest validation loss. Deterministic for a given seed,
/// initial weights and data.
///
/// # Errors
/// Invalid params, an unusable training set ([`check_trainable`]), patches of the wrong size,
/// a model with fewer than three classes, tensor errors.
pub fn train(
    net: &mut PressNet,
    train: &[Sample],
    val: &[Sample],
    params: &TrainParams,
    mut on_event: impl FnMut(TrainEvent<'_>),
) -> Result<TrainReport, LearnError> {
    params.validate()?;
    check_trainable(train)?;
    if net.spec().arch.classes.len() != PressLabel::ALL.len() {
        return Err(LearnError::InvalidParam {
            name: "arch.classes",
            got: format!("{:?}", net.spec().arch.classes),
            expected: "the three classes hover, rest, press",
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut aug = match &params.augment {
        Some(a) => Some(Augmenter::new(*a, params.seed ^ 0x9e37_79b9_7f4a_7c15)?),
        None => None,
    };
    let mut opt = AdamW::new(
        net.vars().to_vec(),
        ParamsAdamW {
            lr: params.learning_rate,
            weight_decay: params.weight_decay,
            ..ParamsAdamW::default()
        },
    )?;
    let mut order: Vec<usize> = (0..train.len()).collect();
    let steps = train.len().div_ceil(params.batch_size);
    let mut epochs = Vec::new();
    let mut best: Option<(f64, usize, Vec<Tensor>)> = None;
    let mut since_best = 0;
    let mut stopped_early = false;
    for epoch in 1..=params.epochs {
        let t0 = Instant::now();
        order.shuffle(&mut rng);
        let (mut loss_sum, mut correct) = (0.0, 0usize);
        for (step, idx) in order.chunks(params.batch_size).enumerate() {
            let batch: Vec<Sample> = match aug.as_mut() {
                Some(a) => idx
                    .iter()
                    .map(|&i| a.augment(&train[i]))
                    .collect::<Result<_, _>>()?,
                None => idx.iter().map(|&i| train[i].clone()).collect(),
            };
            let refs: Vec<_> = batch.iter().map(|s| &s.patch).collect();
            let x = net.input_tensor(&refs)?;
            let y = labels_tensor(net, batch.iter().map(|s| s.label))?;
            let logits = net.logits(&x)?;
            let loss = candle_nn::loss::cross_entropy(&logits, &y)?;
            opt.backward_step(&loss)?;
            let l = f64::from(loss.to_scalar::<f32>()?);
            loss_sum += l * batch.len() as f64;
            let p: Vec<u32> = logits.argmax(1)?.to_vec1()?;
            correct += batch
                .iter()
                .zip(&p)
                .filter(|(s, k)| s.label.index() == **k as usize)
                .count();
            on_event(TrainEvent::Step {
                epoch,
                step: step + 1,
                steps,
                loss: l,
            });
        }
        let (val_loss, val_accuracy) = if val.is_empty() {
            (None, None)
        } else {
            let (l, c, _) = evaluate(net, val, params.batch_size)?;
            (
                Some(l / val.len() as f64),
                Some(c as f64 / val.len() as f64),
            )
        };
        let stats = EpochStats {
            epoch,
            train_loss: loss_sum / train.len() as f64,
            train_accuracy: correct as f64 / train.len() as f64,
            val_loss,
            val_accuracy,
            seconds: t0.elapsed().as_secs_f64(),
        };
        on_event(TrainEvent::Epoch(&stats));
        epochs.push(stats);
        if let Some(vl) = val_loss {
            if best.as_ref().is_none_or(|b| vl < b.0) {
                best = Some((vl, epoch, net.snapshot()?));
                since_best = 0;
            } else {
                since_best += 1;
                if params.patience > 0 && since_best >= params.patience {
                    stopped_early = true;
                    break;
                }
            }
        }
    }
    let best_epoch = match &best {
        Some((_, e, snap)) => {
            net.restore(snap)?;
            *e
        }
        None => epochs.len(),
    };
    let (set, name) = if val.is_empty() {
        (train, "train")
    } else {
        (val, "val")
    };
    let (_, _, preds) = evaluate(net, set, params.batch_size)?;
    let mut confusion = [[0usize; 3]; 3];
    for (s, p) in set.iter().zip(preds) {
        confusion[s.label.index()][p.min(2)] += 1;
    }
    Ok(TrainReport {
        epochs,
        best_epoch,
        stopped_early,
        confusion,
        confusion_set: name,
        train_counts: counts(train),
        val_counts: counts(val),
    })
}
