//! The CNN press verifier: architecture, seeded initialisation, inference, and the versioned
//! safetensors + JSON file pair.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::LearnError;
use crate::error::io_err;
use crate::patch::{HEIGHT_ZERO, PATCH_SIZE, Patch, PressLabel};

/// Format name written into `spec.json`.
pub const MODEL_FORMAT: &str = "stereotype-press-verifier";
/// Version of the model file pair; a file of another version is refused. Version 2 added
/// [`ArchSpec::downscale`] and [`InputSpec::height_num_disparities`].
pub const MODEL_VERSION: u32 = 2;
/// File name of the weights inside a model folder.
pub const WEIGHTS_FILE: &str = "model.safetensors";
/// File name of the spec inside a model folder.
pub const SPEC_FILE: &str = "spec.json";

/// What the network expects as input: how patches are cut and scaled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InputSpec {
    /// Patch side, px (a multiple of 8: three 2× poolings).
    pub patch_size: usize,
    /// Channel names in order: `grey` (rectified left image) and `height` (relative disparity).
    pub channels: Vec<String>,
    /// Grey channel value = `grey / 255 − 0.5`.
    pub grey_scale: String,
    /// Height channel value = `(h − height_zero) / 64`, with `h` as [`Patch::height`] stores it.
    pub height_zero: u8,
    /// Grey levels of the height channel per pixel of disparity above the patch median.
    pub height_gain_per_px: f32,
    /// Disparities searched by the SGM matcher of the height channel (the cutter's
    /// `sgm.num_disparities`).
    pub height_num_disparities: u32,
}

impl Default for InputSpec {
    /// 64×64 grey + height patches, 16 levels per px of relative disparity.
    fn default() -> Self {
        Self {
            patch_size: PATCH_SIZE,
            channels: vec!["grey".into(), "height".into()],
            grey_scale: "grey/255-0.5".into(),
            height_zero: HEIGHT_ZERO,
            height_gain_per_px: crate::dataset::HEIGHT_GAIN_PER_PX,
            height_num_disparities: crate::dataset::HEIGHT_NUM_DISPARITIES,
        }
    }
}

/// The layers: an optional `downscale`×`downscale` mean pooling of the input, three 3×3 conv
/// (padding 1) + ReLU + 2×2 max-pool stages, a dense ReLU layer, and a softmax over the classes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArchSpec {
    /// Mean-pooling factor applied to the input before the first conv (1 = none; 2 turns a
    /// 64×64 patch into 32×32, a quarter of the work of every later layer).
    pub downscale: usize,
    /// Output channels of the three conv stages.
    pub conv: [usize; 3],
    /// Width of the dense layer.
    pub dense: usize,
    /// Class names in output order (`hover`, `rest`, `press`).
    pub classes: Vec<String>,
}

impl Default for ArchSpec {
    /// The fast verifier, [`ArchSpec::fast`].
    fn default() -> Self {
        Self::fast()
    }
}

impl ArchSpec {
    fn three_classes() -> Vec<String> {
        PressLabel::ALL
            .iter()
            .map(|l| l.name().to_string())
            .collect()
    }

    /// The fast verifier: a 2× mean downscale (64×64 → 32×32), 8, 16, 32 channels, dense 32.
    /// ≈ 0.75 M multiply-adds per 64×64 patch (see `docs/algorithms/learn.md` §6).
    #[must_use]
    pub fn fast() -> Self {
        Self {
            downscale: 2,
            conv: [8, 16, 32],
            dense: 32,
            classes: Self::three_classes(),
        }
    }

    /// The original design's baseline: full resolution, 32, 32, 64 channels and dense 128
    /// (≈ 17 M multiply-adds per 64×64 patch).
    #[must_use]
    pub fn baseline() -> Self {
        Self {
            downscale: 1,
            conv: [32, 32, 64],
            dense: 128,
            classes: Self::three_classes(),
        }
    }

    /// Multiply-adds of one forward pass on a `patch_size`² patch with `channels` inputs.
    #[must_use]
    pub fn multiply_adds(&self, patch_size: usize, channels: usize) -> usize {
        let mut n = patch_size / self.downscale.max(1);
        let mut cin = channels;
        let mut total = 0;
        for &c in &self.conv {
            total += n * n * c * cin * 9;
            n /= 2;
            cin = c;
        }
        total + n * n * cin * self.dense + self.dense * self.classes.len()
    }
}

/// Everything `spec.json` holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelSpec {
    /// Always [`MODEL_FORMAT`].
    pub format: String,
    /// [`MODEL_VERSION`] when written by this build.
    pub version: u32,
    /// Input.
    pub input: InputSpec,
    /// Layers.
    pub arch: ArchSpec,
    /// Free-form provenance (training command, dataset, accuracy).
    #[serde(default)]
    pub notes: serde_json::Value,
}

impl ModelSpec {
    /// A spec of this build's version.
    #[must_use]
    pub fn new(input: InputSpec, arch: ArchSpec) -> Self {
        Self {
            format: MODEL_FORMAT.into(),
            version: MODEL_VERSION,
            input,
            arch,
            notes: serde_json::Value::Null,
        }
    }

    /// Checks the sizes.
    ///
    /// # Errors
    /// A downscale outside 1..=4, a patch size not a positive multiple of 8·downscale, a zero
    /// layer width, fewer than two classes, or channels other than `grey`[, `height`].
    pub fn validate(&self) -> Result<(), LearnError> {
        let ds = self.arch.downscale;
        if !(1..=4).contains(&ds) {
            return Err(LearnError::InvalidParam {
                name: "arch.downscale",
                got: ds.to_string(),
                expected: "1..=4",
            });
        }
        let s = self.input.patch_size;
        if s == 0 || !s.is_multiple_of(8 * ds) || s > 512 {
            return Err(LearnError::InvalidParam {
                name: "input.patch_size",
                got: format!("{s} (arch.downscale {ds})"),
                expected: "a multiple of 8·downscale in 8..=512",
            });
        }
        let ch = &self.input.channels;
        if !(ch == &["grey"] || ch == &["grey", "height"]) {
            return Err(LearnError::InvalidParam {
                name: "input.channels",
                got: format!("{ch:?}"),
                expected: "[\"grey\"] or [\"grey\", \"height\"]",
            });
        }
        if self.arch.conv.contains(&0) || self.arch.dense == 0 {
            return Err(LearnError::InvalidParam {
                name: "arch",
                got: format!("{:?} dense {}", self.arch.conv, self.arch.dense),
                expected: "non-zero layer widths",
            });
        }
        if self.arch.classes.len() < 2 {
            return Err(LearnError::InvalidParam {
                name: "arch.classes",
                got: format!("{:?}", self.arch.classes),
                expected: "at least two classes",
            });
        }
        Ok(())
    }
}

/// The first field in which two input specs differ: its name, the file's value and the
/// expected one.
fn input_difference(got: &InputSpec, want: &InputSpec) -> Option<(&'static str, String, String)> {
    let pair = |name, a: String, b: String| (a != b).then_some((name, a, b));
    pair(
        "input.patch_size",
        got.patch_size.to_string(),
        want.patch_size.to_string(),
    )
    .or_else(|| {
        pair(
            "input.channels",
            format!("{:?}", got.channels),
            format!("{:?}", want.channels),
        )
    })
    .or_else(|| {
        pair(
            "input.grey_scale",
            got.grey_scale.clone(),
            want.grey_scale.clone(),
        )
    })
    .or_else(|| {
        pair(
            "input.height_zero",
            got.height_zero.to_string(),
            want.height_zero.to_string(),
        )
    })
    .or_else(|| {
        pair(
            "input.height_gain_per_px",
            got.height_gain_per_px.to_string(),
            want.height_gain_per_px.to_string(),
        )
    })
    .or_else(|| {
        pair(
            "input.height_num_disparities",
            got.height_num_disparities.to_string(),
            want.height_num_disparities.to_string(),
        )
    })
}

const NAMES: [&str; 10] = [
    "conv1.weight",
    "conv1.bias",
    "conv2.weight",
    "conv2.bias",
    "conv3.weight",
    "conv3.bias",
    "fc1.weight",
    "fc1.bias",
    "fc2.weight",
    "fc2.bias",
];

/// A tensor read back as its shape and its values in row-major order.
pub(crate) type FlatTensor = (Vec<usize>, Vec<f32>);

/// The network with its weights (CPU).
#[derive(Debug)]
pub struct PressNet {
    spec: ModelSpec,
    vars: Vec<Var>,
    device: Device,
}

fn shapes(spec: &ModelSpec) -> [Vec<usize>; 10] {
    let cin = spec.input.channels.len();
    let [c1, c2, c3] = spec.arch.conv;
    let s = spec.input.patch_size / (8 * spec.arch.downscale);
    let flat = c3 * s * s;
    let d = spec.arch.dense;
    let k = spec.arch.classes.len();
    [
        vec![c1, cin, 3, 3],
        vec![c1],
        vec![c2, c1, 3, 3],
        vec![c2],
        vec![c3, c2, 3, 3],
        vec![c3],
        vec![d, flat],
        vec![d],
        vec![k, d],
        vec![k],
    ]
}

impl PressNet {
    /// A network with He-uniform weights drawn from a ChaCha8 generator seeded with `seed`
    /// (candle's CPU generator cannot be seeded), biases zero.
    ///
    /// # Errors
    /// An invalid spec.
    pub fn new(spec: ModelSpec, seed: u64) -> Result<Self, LearnError> {
        spec.validate()?;
        let device = Device::Cpu;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut vars = Vec::with_capacity(NAMES.len());
        for (i, shape) in shapes(&spec).iter().enumerate() {
            let n: usize = shape.iter().product();
            let data: Vec<f32> = if i % 2 == 1 {
                vec![0.0; n]
            } else {
                let fan_in: usize = shape[1..].iter().product();
                let bound = (6.0 / fan_in as f64).sqrt();
                (0..n)
                    .map(|_| rng.random_range(-bound..bound) as f32)
                    .collect()
            };
            let t = Tensor::from_vec(data, shape.as_slice(), &device)?;
            vars.push(Var::from_tensor(&t)?);
        }
        Ok(Self { spec, vars, device })
    }

    /// The spec.
    #[must_use]
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// Mutable notes written into `spec.json` on save.
    pub fn notes_mut(&mut self) -> &mut serde_json::Value {
        &mut self.spec.notes
    }

    /// The trainable variables (for an optimiser), in [`NAMES`] order.
    pub(crate) fn vars(&self) -> &[Var] {
        &self.vars
    }

    /// The weights as flat f32 vectors in [`NAMES`] order, with their shapes (candle layout:
    /// conv `[out, in, 3, 3]`, dense `[out, in]`).
    pub(crate) fn weights(&self) -> Result<Vec<FlatTensor>, LearnError> {
        self.vars
            .iter()
            .map(|v| {
                let t = v.as_tensor();
                Ok((t.dims().to_vec(), t.flatten_all()?.to_vec1::<f32>()?))
            })
            .collect()
    }

    /// A copy of the current weights.
    pub(crate) fn snapshot(&self) -> Result<Vec<Tensor>, LearnError> {
        Ok(self
            .vars
            .iter()
            .map(|v| v.as_tensor().copy())
            .collect::<Result<_, _>>()?)
    }

    /// Restores weights from [`Self::snapshot`].
    pub(crate) fn restore(&self, snap: &[Tensor]) -> Result<(), LearnError> {
        for (v, t) in self.vars.iter().zip(snap) {
            v.set(t)?;
        }
        Ok(())
    }

    /// The device (CPU).
    pub(crate) fn device(&self) -> &Device {
        &self.device
    }

    /// Packs patches into the `[n, channels, s, s]` input tensor.
    ///
    /// # Errors
    /// A patch of another size.
    pub fn input_tensor(&self, patches: &[&Patch]) -> Result<Tensor, LearnError> {
        let s = self.spec.input.patch_size;
        let cin = self.spec.input.channels.len();
        let zero = f32::from(self.spec.input.height_zero);
        let mut data = Vec::with_capacity(patches.len() * cin * s * s);
        for (i, p) in patches.iter().enumerate() {
            if !p.is_square(s) {
                return Err(LearnError::PatchSize {
                    index: i,
                    got: format!("{}x{}", p.grey.width(), p.grey.height()),
                    expected: format!("{s}x{s} (both channels)"),
                });
            }
            data.extend(p.grey.rows().flatten().map(|&v| f32::from(v) / 255.0 - 0.5));
            if cin == 2 {
                data.extend(
                    p.height
                        .rows()
                        .flatten()
                        .map(|&v| (f32::from(v) - zero) / 64.0),
                );
            }
        }
        Ok(Tensor::from_vec(
            data,
            (patches.len(), cin, s, s),
            &self.device,
        )?)
    }

    /// Class logits `[n, classes]` of an input tensor.
    ///
    /// # Errors
    /// Tensor shape errors.
    pub fn logits(&self, x: &Tensor) -> Result<Tensor, LearnError> {
        let v: Vec<&Tensor> = self.vars.iter().map(Var::as_tensor).collect();
        let ds = self.spec.arch.downscale;
        let mut h = if ds > 1 { x.avg_pool2d(ds)? } else { x.clone() };
        for stage in 0..3 {
            let (w, b) = (v[2 * stage], v[2 * stage + 1]);
            let c = b.dims1()?;
            h = h
                .conv2d(w, 1, 1, 1, 1)?
                .broadcast_add(&b.reshape((1, c, 1, 1))?)?
                .relu()?
                .max_pool2d(2)?;
        }
        let h = h.flatten_from(1)?;
        let h = h.matmul(&v[6].t()?)?.broadcast_add(v[7])?.relu()?;
        Ok(h.matmul(&v[8].t()?)?.broadcast_add(v[9])?)
    }

    /// Class probabilities of each patch, rows in [`ArchSpec::classes`] order.
    ///
    /// # Errors
    /// A patch of another size.
    pub fn probabilities(&self, patches: &[Patch]) -> Result<Vec<Vec<f32>>, LearnError> {
        if patches.is_empty() {
            return Ok(Vec::new());
        }
        let refs: Vec<&Patch> = patches.iter().collect();
        let x = self.input_tensor(&refs)?;
        let p = candle_nn::ops::softmax_last_dim(&self.logits(&x)?)?;
        Ok(p.to_vec2::<f32>()?)
    }

    /// The probability that each patch shows a press, or an error for a patch of another size.
    ///
    /// # Errors
    /// A patch of another size.
    pub fn try_score(&self, patches: &[Patch]) -> Result<Vec<f32>, LearnError> {
        let k = self.press_index();
        Ok(self
            .probabilities(patches)?
            .into_iter()
            .map(|row| row.get(k).copied().unwrap_or(f32::NAN))
            .collect())
    }

    /// The probability in `[0, 1]` that each patch shows a press (the `PressVerifier` entry
    /// point). A batch that cannot be scored (a patch of another size) gives NaN for every
    /// patch; use [`Self::try_score`] for the reason.
    #[must_use]
    pub fn score(&self, patches: &[Patch]) -> Vec<f32> {
        self.try_score(patches)
            .unwrap_or_else(|_| vec![f32::NAN; patches.len()])
    }

    /// Output index of the `press` class (the last class when none is named so).
    #[must_use]
    pub fn press_index(&self) -> usize {
        let c = &self.spec.arch.classes;
        c.iter()
            .position(|n| n == "press")
            .unwrap_or(c.len().saturating_sub(1))
    }

    /// Writes `model.safetensors` and `spec.json` into `dir` (created if missing).
    ///
    /// # Errors
    /// The folder or files cannot be written.
    pub fn save(&self, dir: impl AsRef<Path>) -> Result<(), LearnError> {
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let map: HashMap<String, Tensor> = NAMES
            .iter()
            .zip(&self.vars)
            .map(|(n, v)| (n.to_string(), v.as_tensor().clone()))
            .collect();
        candle_core::safetensors::save(&map, dir.join(WEIGHTS_FILE))?;
        let spec_path = dir.join(SPEC_FILE);
        let json = serde_json::to_string_pretty(&self.spec).map_err(|e| LearnError::BadFile {
            path: spec_path.clone(),
            field: "spec".into(),
            expected: e.to_string(),
        })?;
        std::fs::write(&spec_path, json + "\n").map_err(io_err(&spec_path))?;
        Ok(())
    }

    /// Loads a model folder whose input spec must equal `InputSpec::default()` (what this
    /// build's patch cutter produces).
    ///
    /// # Errors
    /// As [`Self::load_expecting`].
    pub fn load(dir: impl AsRef<Path>) -> Result<Self, LearnError> {
        Self::load_expecting(dir, &InputSpec::default())
    }

    /// Loads a model folder, refusing another format, version or input spec than `expected`,
    /// and weights whose names or shapes disagree with the spec.
    ///
    /// # Errors
    /// Missing or unreadable files, [`LearnError::ModelMismatch`] for another version or input
    /// spec, [`LearnError::BadFile`] for missing or mis-shaped tensors.
    pub fn load_expecting(dir: impl AsRef<Path>, expected: &InputSpec) -> Result<Self, LearnError> {
        let dir = dir.as_ref();
        let spec_path = dir.join(SPEC_FILE);
        let text = std::fs::read_to_string(&spec_path).map_err(io_err(&spec_path))?;
        let wpath = dir.join(WEIGHTS_FILE);
        let weights = std::fs::read(&wpath).map_err(io_err(&wpath))?;
        Self::from_bytes(&text, &weights, dir, expected)
    }

    /// A network from the contents of a model folder's two files (`spec.json` text and
    /// `model.safetensors` bytes), checked as [`Self::load_expecting`] checks a folder; `origin`
    /// names the folder in errors. This is how a binary carries a model built in.
    ///
    /// # Errors
    /// As [`Self::load_expecting`].
    pub fn from_bytes(
        spec_json: &str,
        weights: &[u8],
        origin: &Path,
        expected: &InputSpec,
    ) -> Result<Self, LearnError> {
        let (spec_path, wpath) = (origin.join(SPEC_FILE), origin.join(WEIGHTS_FILE));
        let raw: serde_json::Value =
            serde_json::from_str(spec_json).map_err(|e| LearnError::BadFile {
                path: spec_path.clone(),
                field: "JSON".into(),
                expected: e.to_string(),
            })?;
        let format = raw.get("format").and_then(|v| v.as_str()).unwrap_or("");
        if format != MODEL_FORMAT {
            return Err(LearnError::ModelMismatch {
                path: spec_path,
                what: "format",
                got: format!("{format:?}"),
                expected: format!("{MODEL_FORMAT:?}"),
            });
        }
        let version = raw.get("version").and_then(serde_json::Value::as_u64);
        if version != Some(u64::from(MODEL_VERSION)) {
            return Err(LearnError::ModelMismatch {
                path: spec_path,
                what: "version",
                got: version.map_or("missing".into(), |v| v.to_string()),
                expected: MODEL_VERSION.to_string(),
            });
        }
        let spec: ModelSpec = serde_json::from_value(raw).map_err(|e| LearnError::BadFile {
            path: spec_path.clone(),
            field: "spec".into(),
            expected: e.to_string(),
        })?;
        if let Some((what, got, want)) = input_difference(&spec.input, expected) {
            return Err(LearnError::ModelMismatch {
                path: spec_path,
                what,
                got,
                expected: want,
            });
        }
        spec.validate()?;
        let device = Device::Cpu;
        let mut map = candle_core::safetensors::load_buffer(weights, &device).map_err(|e| {
            LearnError::BadFile {
                path: wpath.clone(),
                field: "safetensors".into(),
                expected: e.to_string(),
            }
        })?;
        let mut vars = Vec::with_capacity(NAMES.len());
        for (name, shape) in NAMES.iter().zip(shapes(&spec)) {
            let t = map.remove(*name).ok_or_else(|| LearnError::BadFile {
                path: wpath.clone(),
                field: (*name).into(),
                expected: "a tensor of that name".into(),
            })?;
            if t.dims() != shape.as_slice() || t.dtype() != DType::F32 {
                return Err(LearnError::BadFile {
                    path: wpath.clone(),
                    field: (*name).into(),
                    expected: format!("f32 {shape:?}, got {:?} {:?}", t.dtype(), t.dims()),
                });
            }
            vars.push(Var::from_tensor(&t)?);
        }
        Ok(Self { spec, vars, device })
    }
}
