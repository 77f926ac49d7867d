//! Patch datasets, augmentation and the CNN press verifier (train, save, load, infer) for
//! Stereotype.
//!
//! - [`dataset`]: cut 64×64 two-channel patches (rectified left grey + stereo height) around
//!   fingertip centres of recording folders, label them from `truth.json` (press / rest /
//!   hover), balance them, split by recording, and store them (`manifest.json`, `patches.bin`).
//! - [`augment`]: our own affine warp (rotation, shift, shear, zoom, flip with the hand swapped,
//!   fill "nearest") and photometric changes, seeded.
//! - [`model`]: the CNN (optional 2× mean downscale, three 3×3 conv + pool stages, dense,
//!   softmax over hover/rest/press) on candle, CPU only, for training, with versioned
//!   safetensors + JSON files; [`ArchSpec::fast`] (default, ≈ 0.75 M multiply-adds per patch)
//!   and the original [`ArchSpec::baseline`].
//! - [`fast`]: [`FastPressNet`], the hand-written allocation-free forward pass of the same
//!   weights (channels-last direct conv, AVX2 + FMA when present) used for inference.
//! - [`verifier`]: [`PressVerifier`], the typing system's entry point: `load(dir)`, then
//!   `score(left_rect, right_rect, x, y) -> PressScores` (cuts the patch as the dataset does).
//! - [`train`](mod@train): seeded AdamW training with early stopping and a confusion matrix.
//! - [`preview`]: a grid picture of (augmented) samples.
//!
//! ```
//! use stereotype_learn::{ArchSpec, InputSpec, ModelSpec, Patch, PressNet};
//! let spec = ModelSpec::new(InputSpec { patch_size: 16, ..InputSpec::default() },
//!                           ArchSpec { conv: [4, 4, 8], dense: 8, ..ArchSpec::default() });
//! let net = PressNet::new(spec, 1)?;
//! let p = net.score(&[Patch::blank(16), Patch::blank(16)]);
//! assert!(p.iter().all(|v| (0.0..=1.0).contains(v)));
//! # Ok::<(), stereotype_learn::LearnError>(())
//! ```

pub mod augment;
pub mod dataset;
mod error;
pub mod fast;
pub mod model;
pub mod patch;
pub mod preview;
pub mod train;
pub mod verifier;

pub use augment::{Affine2, AugmentParams, Augmenter, GeometricDraw, warp_affine};
pub use dataset::{
    CutParams, DatasetParams, LabelCounts, Manifest, PatchCentre, PatchCutter, PatchDataset,
    Recording, RecordingInfo, SampleInfo, build_dataset, split_recordings,
};
pub use error::LearnError;
pub use fast::{FastIsa, FastPressNet};
pub use model::{ArchSpec, InputSpec, MODEL_VERSION, ModelSpec, PressNet};
pub use patch::{HEIGHT_ZERO, Hand, PATCH_SIZE, Patch, PressLabel, Sample};
pub use preview::preview_grid;
pub use train::{EpochStats, TrainEvent, TrainParams, TrainReport, check_trainable, train};
pub use verifier::{PressScores, PressVerifier};
