//! A small interpreter for TensorFlow Lite flatbuffer models, enough for the MediaPipe hand
//! models (palm detector and 21-landmark model, lite and full) and graphs like them.
//!
//! The file is parsed with our own bounds-checked flatbuffer reader (`flatbuf.rs`) following
//! TensorFlow's `tensorflow/lite/schema/schema.fbs` (tables `Model`, `SubGraph`, `Tensor`,
//! `Operator`, `OperatorCode`, `Buffer` and the `…Options` tables of the operators below).
//! Only float graphs are run: `FLOAT32` tensors, `FLOAT16` constants (expanded to f32 at load
//! by folding their `DEQUANTIZE` operator) and `INT32` constants (shapes, paddings, axes).
//!
//! Operators: `CONV_2D`, `DEPTHWISE_CONV_2D`, `FULLY_CONNECTED`, `ADD`, `MUL`, `PRELU`,
//! `RELU`, `RELU6`, `LOGISTIC`, `MAX_POOL_2D`, `AVERAGE_POOL_2D`, `MEAN`, `PAD`, `RESHAPE`,
//! `CONCATENATION`, `RESIZE_BILINEAR` and `DEQUANTIZE` (fp16 → f32), with the fused
//! activations `NONE`, `RELU`, `RELU_N1_TO_1`, `RELU6`. Anything else is reported by name when
//! the model is loaded ([`ModelError::Unsupported`]), never at run time.
//!
//! Semantics follow the TFLite reference kernels (`tensorflow/lite/kernels/internal/reference/`):
//! `SAME` padding puts the extra pixel at the bottom/right, pooling ignores padded cells, `MEAN`
//! is an exact float mean (unlike `tract-tflite` 0.23, which rounds it), `RESIZE_BILINEAR`
//! honours `align_corners` and `half_pixel_centers`.
//!
//! ```no_run
//! # fn main() -> Result<(), stereotype_detect::tflite::ModelError> {
//! use stereotype_detect::tflite::Model;
//! let mut model = Model::load("hand_landmark_full.tflite")?;
//! let input = vec![0.5f32; 224 * 224 * 3];
//! model.run(&[&input])?;
//! let landmarks = model.output(0)?; // 63 values
//! # let _ = landmarks; Ok(()) }
//! ```

mod depthwise;
mod flatbuf;
pub(crate) mod gemm;
mod loader;
mod ops;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

pub use loader::OpKind;

/// Everything that can go wrong loading or running a TFLite model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// Reading the model file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a well-formed TFLite flatbuffer.
    #[error("malformed TFLite model: {what}")]
    Malformed {
        /// What is missing or inconsistent.
        what: String,
    },
    /// The model uses an operator, tensor type or option this interpreter does not implement.
    #[error("unsupported in TFLite model: {what}")]
    Unsupported {
        /// The operator (by schema name) or feature.
        what: String,
    },
    /// `run` was given the wrong number of inputs or an input of the wrong length.
    #[error("input {index}: got {got} values, expected {expected}")]
    InputSize {
        /// Input number.
        index: usize,
        /// Values given (or inputs given, for `index == usize::MAX`).
        got: usize,
        /// Values expected.
        expected: usize,
    },
    /// An output index past the model's outputs.
    #[error("output {index}: the model has {count} outputs")]
    NoSuchOutput {
        /// Index asked for.
        index: usize,
        /// Number of outputs.
        count: usize,
    },
    /// A required model file is not installed.
    #[error(
        "{path} not found: the MediaPipe hand models are not installed; run scripts/fetch-models.sh \
         (needs pip and network; installs into $STEREOTYPE_MODELS, default \
         ~/.cache/stereotype/models) or set STEREOTYPE_MODELS to the folder holding them"
    )]
    MissingModel {
        /// The file looked for.
        path: PathBuf,
    },
}

/// A fused activation (TFLite `ActivationFunctionType`) limited to the clamping ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Activation {
    None,
    Relu,
    ReluN1To1,
    Relu6,
}

impl Activation {
    /// `(lo, hi)` such that the activation is `clamp(x, lo, hi)`.
    pub(crate) fn bounds(self) -> (f32, f32) {
        match self {
            Self::None => (f32::NEG_INFINITY, f32::INFINITY),
            Self::Relu => (0.0, f32::INFINITY),
            Self::ReluN1To1 => (-1.0, 1.0),
            Self::Relu6 => (0.0, 6.0),
        }
    }

    #[inline]
    pub(crate) fn apply(self, x: f32) -> f32 {
        let (lo, hi) = self.bounds();
        x.max(lo).min(hi)
    }
}

/// Whether the CPU has AVX2 and FMA (probed once).
#[cfg(target_arch = "x86_64")]
pub(crate) fn cpu_has_avx2_fma() -> bool {
    static HAS: OnceLock<bool> = OnceLock::new();
    *HAS.get_or_init(|| is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"))
}

#[cfg(not(target_arch = "x86_64"))]
#[allow(dead_code)]
pub(crate) fn cpu_has_avx2_fma() -> bool {
    let _ = OnceLock::<bool>::new();
    false
}

/// Name, shape and length of an input or output tensor.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TensorInfo {
    /// The tensor's name in the graph (`input_1`, `Identity`, …).
    pub name: String,
    /// Its shape (NHWC for images).
    pub shape: Vec<usize>,
}

impl TensorInfo {
    /// Number of elements.
    #[must_use]
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// Whether the tensor has no elements.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A loaded model with its activation buffers: [`Model::run`] reuses them, so a stream of
/// calls allocates nothing after the first.
#[derive(Debug)]
pub struct Model {
    graph: loader::Graph,
    /// One buffer per tensor (constants filled at load, activations reused across runs).
    values: Vec<Vec<f32>>,
    /// im2col scratch.
    scratch: Vec<f32>,
}

impl Model {
    /// Loads a `.tflite` file.
    ///
    /// # Errors
    /// [`ModelError::MissingModel`] when the file does not exist, [`ModelError::Io`] when it
    /// cannot be read, [`ModelError::Malformed`] / [`ModelError::Unsupported`] from
    /// [`Model::from_bytes`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ModelError> {
        let path = path.as_ref();
        if !path.exists() {
            return Err(ModelError::MissingModel {
                path: path.to_path_buf(),
            });
        }
        let bytes = std::fs::read(path).map_err(|source| ModelError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_bytes(&bytes)
    }

    /// Parses a model from the bytes of a `.tflite` file.
    ///
    /// # Errors
    /// [`ModelError::Malformed`] when the flatbuffer or the graph is inconsistent,
    /// [`ModelError::Unsupported`] for operators, types or options outside the list above.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, ModelError> {
        let (graph, values) = loader::load(bytes)?;
        Ok(Self {
            graph,
            values,
            scratch: Vec::new(),
        })
    }

    /// The graph's inputs.
    #[must_use]
    pub fn inputs(&self) -> Vec<TensorInfo> {
        self.graph
            .inputs
            .iter()
            .map(|&t| self.graph.info(t))
            .collect()
    }

    /// The graph's outputs.
    #[must_use]
    pub fn outputs(&self) -> Vec<TensorInfo> {
        self.graph
            .outputs
            .iter()
            .map(|&t| self.graph.info(t))
            .collect()
    }

    /// The steps of the execution plan in order: the graph's operators, with folded
    /// `DEQUANTIZE`s left out and fused chains as one step (a `CONV_2D` that stores its
    /// `ADD` / `PRELU`, and [`OpKind::ConvBlock`] for a 1×1 → depthwise → 1×1 chain).
    #[must_use]
    pub fn operators(&self) -> Vec<OpKind> {
        self.graph.ops.iter().map(loader::Op::kind).collect()
    }

    /// One line per operator (as [`Model::operators`]) with the shapes that set its cost,
    /// e.g. `DepthwiseConv2d 112x112x24 -> 112x112x24 k5x5 s1` (for reading profiles).
    #[must_use]
    pub fn operator_summaries(&self) -> Vec<String> {
        self.graph.ops.iter().map(loader::Op::describe).collect()
    }

    /// Runs the graph on `inputs` (one flat NHWC slice per graph input).
    ///
    /// # Errors
    /// [`ModelError::InputSize`] when the count or a length does not match [`Model::inputs`].
    pub fn run(&mut self, inputs: &[&[f32]]) -> Result<(), ModelError> {
        if inputs.len() != self.graph.inputs.len() {
            return Err(ModelError::InputSize {
                index: usize::MAX,
                got: inputs.len(),
                expected: self.graph.inputs.len(),
            });
        }
        for (index, (&t, x)) in self.graph.inputs.iter().zip(inputs).enumerate() {
            let buf = &mut self.values[t];
            if x.len() != buf.len() {
                return Err(ModelError::InputSize {
                    index,
                    got: x.len(),
                    expected: buf.len(),
                });
            }
            buf.copy_from_slice(x);
        }
        for op in &self.graph.ops {
            ops::execute(op, &mut self.values, &mut self.scratch);
        }
        Ok(())
    }

    /// Like [`Model::run`], and returns the wall time of every operator (for profiling).
    ///
    /// # Errors
    /// As [`Model::run`].
    pub fn run_profiled(
        &mut self,
        inputs: &[&[f32]],
    ) -> Result<Vec<(OpKind, std::time::Duration)>, ModelError> {
        // Check and copy the inputs through `run` with no operators... simpler: validate here.
        if inputs.len() != self.graph.inputs.len() {
            return Err(ModelError::InputSize {
                index: usize::MAX,
                got: inputs.len(),
                expected: self.graph.inputs.len(),
            });
        }
        for (index, (&t, x)) in self.graph.inputs.iter().zip(inputs).enumerate() {
            let buf = &mut self.values[t];
            if x.len() != buf.len() {
                return Err(ModelError::InputSize {
                    index,
                    got: x.len(),
                    expected: buf.len(),
                });
            }
            buf.copy_from_slice(x);
        }
        let mut times = Vec::with_capacity(self.graph.ops.len());
        for op in &self.graph.ops {
            let t0 = std::time::Instant::now();
            ops::execute(op, &mut self.values, &mut self.scratch);
            times.push((op.kind(), t0.elapsed()));
        }
        Ok(times)
    }

    /// Output `index` of the last [`Model::run`] (flat, in the graph's layout).
    ///
    /// # Errors
    /// [`ModelError::NoSuchOutput`] when `index` is past the outputs.
    pub fn output(&self, index: usize) -> Result<&[f32], ModelError> {
        let count = self.graph.outputs.len();
        let t = *self
            .graph
            .outputs
            .get(index)
            .ok_or(ModelError::NoSuchOutput { index, count })?;
        Ok(&self.values[t])
    }
}

/// IEEE 754 binary16 → binary32 (exact: every half is a float).
#[must_use]
pub(crate) fn f32_from_f16(h: u16) -> f32 {
    let sign = u32::from(h >> 15) << 31;
    let exp = u32::from((h >> 10) & 0x1f);
    let man = u32::from(h & 0x3ff);
    let bits = match (exp, man) {
        (0, 0) => sign,
        (0, _) => {
            // Subnormal half: value = man · 2⁻²⁴; renormalise.
            let shift = man.leading_zeros() - 21; // bring the top set bit to bit 10
            let man = (man << shift) & 0x3ff;
            let exp = 127 - 15 + 1 - shift;
            sign | (exp << 23) | (man << 13)
        }
        (0x1f, _) => sign | 0x7f80_0000 | (man << 13),
        _ => sign | ((exp + 127 - 15) << 23) | (man << 13),
    };
    f32::from_bits(bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Halves with known values, including subnormals, infinities and the largest normal.
    #[test]
    fn f16_conversion_is_exact() {
        assert_eq!(f32_from_f16(0x3c00), 1.0);
        assert_eq!(f32_from_f16(0xc000), -2.0);
        assert_eq!(f32_from_f16(0x3555), 0.333_251_95);
        assert_eq!(f32_from_f16(0x7bff), 65504.0);
        assert_eq!(f32_from_f16(0x0001), 2f32.powi(-24));
        assert_eq!(f32_from_f16(0x03ff), 1023.0 * 2f32.powi(-24));
        assert_eq!(f32_from_f16(0x0400), 2f32.powi(-14));
        assert_eq!(f32_from_f16(0x7c00), f32::INFINITY);
        assert!(f32_from_f16(0x7e00).is_nan());
        assert_eq!(f32_from_f16(0x8000).to_bits(), 0x8000_0000);
    }

    #[test]
    fn garbage_is_malformed_not_a_panic() {
        for bytes in [
            &b""[..],
            b"abc",
            &[0xff; 64][..],
            &[4, 0, 0, 0, 0, 0, 0, 0][..],
        ] {
            assert!(matches!(
                Model::from_bytes(bytes),
                Err(ModelError::Malformed { .. })
            ));
        }
    }
}
