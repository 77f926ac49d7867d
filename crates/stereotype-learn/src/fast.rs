//! The inference path of the press verifier: a hand-written forward pass of [`PressNet`]'s
//! network in plain Rust, without candle's im2col + gemm and without any allocation per call.
//!
//! Same weights, same maths as [`PressNet::logits`] (mean downscale, three 3×3 conv + bias +
//! ReLU + 2×2 max-pool stages, dense + ReLU, dense, softmax); only the order of the sums
//! differs, so the outputs agree to float rounding (tests: within 1e-4).
//!
//! Layout. The file stores candle's NCHW / OIHW tensors; the activations here are
//! channels-last (HWC) with a one-pixel zero border, and the conv weights are re-ordered to
//! `[ky][kx][in][out]`, so the innermost loop runs over the output channels of one pixel
//! (8, 16, 32 … contiguous floats: one or a few SIMD registers) and the three horizontal taps
//! of a kernel row are one contiguous slice of the input. ReLU and the 2×2 max-pool are fused
//! into the conv: two conv rows go into a row scratch and only their pooled maximum is stored.
//! The first dense layer's columns are permuted from NCHW to HWC flattening at load time and
//! stored transposed, so it too loops over outputs innermost.
//!
//! Kernels: a scalar one (any x86-64 / other CPU) and, picked once at construction when the CPU
//! has them, the same code compiled for AVX2 + FMA (`#[target_feature]`), with the products
//! accumulated by fused multiply-adds.

use crate::LearnError;
use crate::model::{ModelSpec, PressNet};
use crate::patch::Patch;

/// Which kernel set runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FastIsa {
    /// Portable code (whatever the compiler vectorises for the baseline target).
    Scalar,
    /// x86-64 AVX2 + FMA.
    Avx2Fma,
}

impl FastIsa {
    /// The best kernel set this CPU supports.
    #[must_use]
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return FastIsa::Avx2Fma;
            }
        }
        FastIsa::Scalar
    }

    /// Whether this CPU can run the kernel set.
    #[must_use]
    pub fn is_supported(self) -> bool {
        match self {
            FastIsa::Scalar => true,
            FastIsa::Avx2Fma => Self::detect() == FastIsa::Avx2Fma,
        }
    }
}

/// One conv + ReLU + max-pool stage.
#[derive(Clone, Debug)]
struct Stage {
    /// Input channels.
    cin: usize,
    /// Output channels.
    cout: usize,
    /// Input side (square), px; the output side is `n / 2`.
    n: usize,
    /// Weights `[ky][kx][cin][cout]`.
    w: Vec<f32>,
    /// Bias `[cout]`.
    b: Vec<f32>,
}

/// The press verifier's network, ready for fast single-core inference.
///
/// Build it from a trained [`PressNet`] ([`Self::from_net`]) or a model folder
/// ([`Self::load`]); every buffer a forward pass needs is owned by the struct, so
/// [`Self::probabilities_into`] allocates nothing.
#[derive(Clone, Debug)]
pub struct FastPressNet {
    spec: ModelSpec,
    isa: FastIsa,
    stages: [Stage; 3],
    /// `fc1` transposed: `[flat][dense]`, rows in HWC flattening order.
    fc1_t: Vec<f32>,
    fc1_b: Vec<f32>,
    /// `fc2` transposed: `[dense][classes]`.
    fc2_t: Vec<f32>,
    fc2_b: Vec<f32>,
    /// Padded HWC inputs of the three stages, and the last stage's unpadded pooled output.
    act: [Vec<f32>; 4],
    /// Two conv rows before pooling (`2 × n × cout` of the widest stage).
    rows: Vec<f32>,
    hidden: Vec<f32>,
    logits: Vec<f32>,
    probs: Vec<f32>,
}

impl FastPressNet {
    /// A copy of `net`'s weights in the fast layout, with the best kernels of this CPU.
    ///
    /// # Errors
    /// Tensor read-back errors.
    pub fn from_net(net: &PressNet) -> Result<Self, LearnError> {
        Self::from_net_with_isa(net, FastIsa::detect())
    }

    /// As [`Self::from_net`] with a chosen kernel set (for tests and benches).
    ///
    /// # Errors
    /// [`LearnError::InvalidParam`] for a kernel set this CPU lacks; tensor read-back errors.
    pub fn from_net_with_isa(net: &PressNet, isa: FastIsa) -> Result<Self, LearnError> {
        if !isa.is_supported() {
            return Err(LearnError::InvalidParam {
                name: "isa",
                got: format!("{isa:?}"),
                expected: "a kernel set this CPU supports",
            });
        }
        let spec = net.spec().clone();
        let weights = net.weights()?;
        let cin0 = spec.input.channels.len();
        let n0 = spec.input.patch_size / spec.arch.downscale;
        let mut stages = Vec::with_capacity(3);
        let (mut cin, mut n) = (cin0, n0);
        for (i, &cout) in spec.arch.conv.iter().enumerate() {
            let (shape, w) = &weights[2 * i];
            debug_assert_eq!(shape.as_slice(), &[cout, cin, 3, 3]);
            // OIHW → [ky][kx][in][out].
            let mut wt = vec![0.0; w.len()];
            for o in 0..cout {
                for c in 0..cin {
                    for ky in 0..3 {
                        for kx in 0..3 {
                            wt[((ky * 3 + kx) * cin + c) * cout + o] =
                                w[((o * cin + c) * 3 + ky) * 3 + kx];
                        }
                    }
                }
            }
            stages.push(Stage {
                cin,
                cout,
                n,
                w: wt,
                b: weights[2 * i + 1].1.clone(),
            });
            cin = cout;
            n /= 2;
        }
        let (c3, n3) = (cin, n);
        let flat = c3 * n3 * n3;
        let d = spec.arch.dense;
        let k = spec.arch.classes.len();
        let fc1 = &weights[6].1;
        // fc1 is [d][flat] with NCHW flattening (c·n3² + y·n3 + x); store [hwc index][d].
        let mut fc1_t = vec![0.0; flat * d];
        for j in 0..d {
            for c in 0..c3 {
                for y in 0..n3 {
                    for x in 0..n3 {
                        let src = j * flat + (c * n3 + y) * n3 + x;
                        let dst = ((y * n3 + x) * c3 + c) * d + j;
                        fc1_t[dst] = fc1[src];
                    }
                }
            }
        }
        let fc2 = &weights[8].1;
        let mut fc2_t = vec![0.0; d * k];
        for o in 0..k {
            for j in 0..d {
                fc2_t[j * k + o] = fc2[o * d + j];
            }
        }
        let stages: [Stage; 3] = stages.try_into().map_err(|_| LearnError::InvalidParam {
            name: "arch.conv",
            got: format!("{:?}", spec.arch.conv),
            expected: "three conv stages",
        })?;
        let act = [
            vec![0.0; (stages[0].n + 2).pow(2) * stages[0].cin],
            vec![0.0; (stages[1].n + 2).pow(2) * stages[1].cin],
            vec![0.0; (stages[2].n + 2).pow(2) * stages[2].cin],
            vec![0.0; flat],
        ];
        let rows = vec![0.0; stages.iter().map(|s| 2 * s.n * s.cout).max().unwrap_or(0)];
        Ok(Self {
            isa,
            stages,
            fc1_t,
            fc1_b: weights[7].1.clone(),
            fc2_t,
            fc2_b: weights[9].1.clone(),
            act,
            rows,
            hidden: vec![0.0; d],
            logits: vec![0.0; k],
            probs: vec![0.0; k],
            spec,
        })
    }

    /// Loads a model folder ([`PressNet::load`]: the default input spec, this build's version).
    ///
    /// # Errors
    /// As [`PressNet::load`].
    pub fn load(dir: impl AsRef<std::path::Path>) -> Result<Self, LearnError> {
        Self::from_net(&PressNet::load(dir)?)
    }

    /// The spec.
    #[must_use]
    pub fn spec(&self) -> &ModelSpec {
        &self.spec
    }

    /// The kernel set in use.
    #[must_use]
    pub fn isa(&self) -> FastIsa {
        self.isa
    }

    /// Number of classes (the length of one probability row).
    #[must_use]
    pub fn classes(&self) -> usize {
        self.logits.len()
    }

    /// Writes the class probabilities of `patch` (in [`crate::ArchSpec::classes`] order) into
    /// `out[..classes]`. Allocates nothing.
    ///
    /// # Errors
    /// [`LearnError::PatchSize`] for a patch of another size; [`LearnError::InvalidParam`] when
    /// `out` is shorter than the class count.
    pub fn probabilities_into(&mut self, patch: &Patch, out: &mut [f32]) -> Result<(), LearnError> {
        let s = self.spec.input.patch_size;
        if !patch.is_square(s) {
            return Err(LearnError::PatchSize {
                index: 0,
                got: format!("{}x{}", patch.grey.width(), patch.grey.height()),
                expected: format!("{s}x{s} (both channels)"),
            });
        }
        let k = self.logits.len();
        if out.len() < k {
            return Err(LearnError::InvalidParam {
                name: "out",
                got: out.len().to_string(),
                expected: "at least one slot per class",
            });
        }
        self.forward(patch);
        let m = self
            .logits
            .iter()
            .copied()
            .fold(f32::NEG_INFINITY, f32::max);
        let mut sum = 0.0;
        for (o, &l) in out.iter_mut().zip(&self.logits) {
            *o = (l - m).exp();
            sum += *o;
        }
        for o in &mut out[..k] {
            *o /= sum;
        }
        Ok(())
    }

    /// Class probabilities of each patch (one row per patch).
    ///
    /// # Errors
    /// A patch of another size ([`LearnError::PatchSize`] with its index).
    pub fn probabilities(&mut self, patches: &[Patch]) -> Result<Vec<Vec<f32>>, LearnError> {
        let k = self.classes();
        let mut rows = Vec::with_capacity(patches.len());
        for (i, p) in patches.iter().enumerate() {
            let mut row = vec![0.0; k];
            self.probabilities_into(p, &mut row).map_err(|e| match e {
                LearnError::PatchSize { got, expected, .. } => LearnError::PatchSize {
                    index: i,
                    got,
                    expected,
                },
                e => e,
            })?;
            rows.push(row);
        }
        Ok(rows)
    }

    /// P(press) of each patch into `out` (cleared first; no allocation once `out` has room).
    ///
    /// # Errors
    /// A patch of another size.
    pub fn score_into(&mut self, patches: &[Patch], out: &mut Vec<f32>) -> Result<(), LearnError> {
        out.clear();
        let press = press_index(&self.spec);
        let mut probs = std::mem::take(&mut self.probs);
        let mut result = Ok(());
        for (i, p) in patches.iter().enumerate() {
            if let Err(e) = self.probabilities_into(p, &mut probs) {
                result = Err(match e {
                    LearnError::PatchSize { got, expected, .. } => LearnError::PatchSize {
                        index: i,
                        got,
                        expected,
                    },
                    e => e,
                });
                break;
            }
            out.push(probs[press]);
        }
        self.probs = probs;
        result
    }

    /// The forward pass up to the logits.
    fn forward(&mut self, patch: &Patch) {
        self.fill_input(patch);
        for i in 0..3 {
            let (src, dst) = self.act.split_at_mut(i + 1);
            let padded_out = i < 2;
            let st = &self.stages[i];
            run_stage(
                self.isa,
                st,
                &src[i],
                &mut dst[0],
                padded_out,
                &mut self.rows,
            );
        }
        dense(
            self.isa,
            &self.act[3],
            &self.fc1_t,
            &self.fc1_b,
            &mut self.hidden,
            true,
        );
        dense(
            self.isa,
            &self.hidden,
            &self.fc2_t,
            &self.fc2_b,
            &mut self.logits,
            false,
        );
    }

    /// Normalises (and mean-downscales) the patch into the interior of the first padded buffer.
    fn fill_input(&mut self, patch: &Patch) {
        let ds = self.spec.arch.downscale;
        let n = self.stages[0].n;
        let cin = self.stages[0].cin;
        let zero = f32::from(self.spec.input.height_zero);
        let inv = 1.0 / (ds * ds) as f32;
        let buf = &mut self.act[0];
        let pw = (n + 2) * cin;
        for y in 0..n {
            let row = &mut buf[(y + 1) * pw + cin..][..n * cin];
            for x in 0..n {
                let (mut g, mut h) = (0u32, 0u32);
                for dy in 0..ds {
                    let gr = &patch.grey.row(y * ds + dy)[x * ds..][..ds];
                    g += gr.iter().map(|&v| u32::from(v)).sum::<u32>();
                    if cin == 2 {
                        let hr = &patch.height.row(y * ds + dy)[x * ds..][..ds];
                        h += hr.iter().map(|&v| u32::from(v)).sum::<u32>();
                    }
                }
                row[x * cin] = g as f32 * inv / 255.0 - 0.5;
                if cin == 2 {
                    row[x * cin + 1] = (h as f32 * inv - zero) / 64.0;
                }
            }
        }
    }
}

fn press_index(spec: &ModelSpec) -> usize {
    let c = &spec.arch.classes;
    c.iter()
        .position(|n| n == "press")
        .unwrap_or(c.len().saturating_sub(1))
}

/// One conv stage with the chosen kernels.
fn run_stage(
    isa: FastIsa,
    st: &Stage,
    src: &[f32],
    dst: &mut [f32],
    padded_out: bool,
    rows: &mut [f32],
) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        FastIsa::Avx2Fma => {
            // SAFETY: `Avx2Fma` is only selected after `is_x86_feature_detected!` found both
            // AVX2 and FMA (`FastIsa::detect`, checked again in `from_net_with_isa`).
            unsafe { stage_avx2(st, src, dst, padded_out, rows) }
        }
        _ => stage_body::<false>(st, src, dst, padded_out, rows),
    }
}

/// The dense layer with the chosen kernels.
fn dense(isa: FastIsa, x: &[f32], wt: &[f32], b: &[f32], out: &mut [f32], relu: bool) {
    match isa {
        #[cfg(target_arch = "x86_64")]
        FastIsa::Avx2Fma => {
            // SAFETY: as in `run_stage`: AVX2 and FMA were detected at construction.
            unsafe { dense_avx2(x, wt, b, out, relu) }
        }
        _ => dense_body::<false>(x, wt, b, out, relu),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn stage_avx2(st: &Stage, src: &[f32], dst: &mut [f32], padded_out: bool, rows: &mut [f32]) {
    stage_body::<true>(st, src, dst, padded_out, rows);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dense_avx2(x: &[f32], wt: &[f32], b: &[f32], out: &mut [f32], relu: bool) {
    dense_body::<true>(x, wt, b, out, relu);
}

/// `a + w·v`, fused when `FMA` (then compiled where the `fma` feature is enabled).
#[inline(always)]
fn madd<const FMA: bool>(a: f32, w: f32, v: f32) -> f32 {
    if FMA { w.mul_add(v, a) } else { a + w * v }
}

#[inline(always)]
fn dense_body<const FMA: bool>(x: &[f32], wt: &[f32], b: &[f32], out: &mut [f32], relu: bool) {
    let d = out.len();
    out.copy_from_slice(b);
    for (&v, wr) in x.iter().zip(wt.chunks_exact(d)) {
        for (o, &w) in out.iter_mut().zip(wr) {
            *o = madd::<FMA>(*o, w, v);
        }
    }
    if relu {
        for o in out.iter_mut() {
            *o = o.max(0.0);
        }
    }
}

/// Conv + bias of output row `y` (padded input rows `y..y + 3`) into `out[..n·CO]`, with
/// `CO` output channels known at compile time, `PX` neighbouring output pixels at a time (their
/// accumulators are independent, so the multiply-add chains overlap instead of waiting on one
/// another). `n` must be a multiple of `PX`.
#[inline(always)]
fn conv_row_fixed<const CO: usize, const PX: usize, const FMA: bool>(
    src: &[f32],
    st: &Stage,
    y: usize,
    out: &mut [f32],
) {
    let cin = st.cin;
    let pw = (st.n + 2) * cin;
    let taps = 3 * cin;
    let mut bias = [0.0f32; CO];
    bias.copy_from_slice(&st.b[..CO]);
    for (xb, o) in out[..st.n * CO].chunks_exact_mut(PX * CO).enumerate() {
        let x = xb * PX;
        let mut acc = [bias; PX];
        for ky in 0..3 {
            let row = &src[(y + ky) * pw + x * cin..][..taps + (PX - 1) * cin];
            let wk = &st.w[ky * taps * CO..][..taps * CO];
            for (t, wr) in wk.chunks_exact(CO).enumerate() {
                for (p, a) in acc.iter_mut().enumerate() {
                    let v = row[p * cin + t];
                    for (a, &w) in a.iter_mut().zip(wr) {
                        *a = madd::<FMA>(*a, w, v);
                    }
                }
            }
        }
        for (d, a) in o.chunks_exact_mut(CO).zip(&acc) {
            d.copy_from_slice(a);
        }
    }
}

/// As [`conv_row_fixed`] for any channel count.
#[inline(always)]
fn conv_row_any<const FMA: bool>(src: &[f32], st: &Stage, y: usize, out: &mut [f32]) {
    let (cin, co) = (st.cin, st.cout);
    let pw = (st.n + 2) * cin;
    let taps = 3 * cin;
    for (x, acc) in out.chunks_exact_mut(co).take(st.n).enumerate() {
        acc.copy_from_slice(&st.b);
        for ky in 0..3 {
            let row = &src[(y + ky) * pw + x * cin..][..taps];
            let wk = &st.w[ky * taps * co..][..taps * co];
            for (&v, wr) in row.iter().zip(wk.chunks_exact(co)) {
                for (a, &w) in acc.iter_mut().zip(wr) {
                    *a = madd::<FMA>(*a, w, v);
                }
            }
        }
    }
}

#[inline(always)]
fn conv_row<const FMA: bool>(src: &[f32], st: &Stage, y: usize, out: &mut [f32]) {
    // Stage widths are even (the spec's patch size is a multiple of 8·downscale).
    let quad = st.n.is_multiple_of(4);
    match (st.cout, quad) {
        (8, true) => conv_row_fixed::<8, 4, FMA>(src, st, y, out),
        (8, false) => conv_row_fixed::<8, 2, FMA>(src, st, y, out),
        (16, true) => conv_row_fixed::<16, 4, FMA>(src, st, y, out),
        (16, false) => conv_row_fixed::<16, 2, FMA>(src, st, y, out),
        (32, _) => conv_row_fixed::<32, 2, FMA>(src, st, y, out),
        (64, _) => conv_row_fixed::<64, 1, FMA>(src, st, y, out),
        _ => conv_row_any::<FMA>(src, st, y, out),
    }
}

/// Conv + bias + ReLU + 2×2 max-pool of a whole stage: `src` is the padded HWC input, `dst`
/// the next stage's padded input (interior written, border left zero) or, for the last stage,
/// the unpadded pooled output.
#[inline(always)]
fn stage_body<const FMA: bool>(
    st: &Stage,
    src: &[f32],
    dst: &mut [f32],
    padded_out: bool,
    rows: &mut [f32],
) {
    let (n, co) = (st.n, st.cout);
    let m = n / 2;
    let row_len = n * co;
    let (r0, r1) = rows[..2 * row_len].split_at_mut(row_len);
    let (pad, dw) = if padded_out {
        (1, (m + 2) * co)
    } else {
        (0, m * co)
    };
    for py in 0..m {
        conv_row::<FMA>(src, st, 2 * py, r0);
        conv_row::<FMA>(src, st, 2 * py + 1, r1);
        let drow = &mut dst[(py + pad) * dw + pad * co..][..m * co];
        for (px, d) in drow.chunks_exact_mut(co).enumerate() {
            let a = &r0[2 * px * co..][..2 * co];
            let b = &r1[2 * px * co..][..2 * co];
            for c in 0..co {
                let v = a[c].max(a[co + c]).max(b[c].max(b[co + c]));
                d[c] = v.max(0.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    //! The fast path against candle's forward pass ([`PressNet::logits`]) on random weights
    //! (biases random too, so their handling is checked) and random byte patches.
    //!
    //! Tolerance: both compute the same f32 sums in different orders (candle: im2col + gemm
    //! blocks; here: taps in `[ky][kx][in]` order, fused multiply-adds on AVX2). With at most
    //! 9·64 = 576 terms of size ≲ 1 per conv output the difference is ≲ 576 · 2⁻²⁴ · |sum| ≈
    //! 3·10⁻⁵ relative per layer, so logits must agree within 1e-4 · max(1, |logit|) and
    //! probabilities within 1e-4. A layout error (a transposed kernel, NCHW vs HWC flattening,
    //! a missing bias or an off-by-one border) changes them by orders of magnitude more.

    use super::*;
    use crate::model::{ArchSpec, InputSpec};
    use candle_core::Tensor;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use stereotype_core::Image;

    fn random_net(spec: ModelSpec, seed: u64) -> PressNet {
        let net = PressNet::new(spec, seed).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
        for (i, v) in net.vars().iter().enumerate() {
            if i % 2 == 1 {
                let n = v.as_tensor().dims1().unwrap();
                let b: Vec<f32> = (0..n).map(|_| rng.random_range(-0.3..0.3f32)).collect();
                v.set(&Tensor::from_vec(b, n, net.device()).unwrap())
                    .unwrap();
            }
        }
        net
    }

    fn random_patches(size: usize, n: usize, seed: u64) -> Vec<Patch> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| Patch {
                grey: Image::from_fn(size, size, |_, _| rng.random_range(0..=255u8)),
                height: Image::from_fn(size, size, |_, _| rng.random_range(60..=200u8)),
            })
            .collect()
    }

    fn check(spec: ModelSpec, seed: u64) {
        let size = spec.input.patch_size;
        let net = random_net(spec, seed);
        let patches = random_patches(size, 4, seed + 7);
        let refs: Vec<&Patch> = patches.iter().collect();
        let x = net.input_tensor(&refs).unwrap();
        let logits: Vec<Vec<f32>> = net.logits(&x).unwrap().to_vec2().unwrap();
        let probs = net.probabilities(&patches).unwrap();
        for isa in [FastIsa::Scalar, FastIsa::detect()] {
            let mut fast = FastPressNet::from_net_with_isa(&net, isa).unwrap();
            for (i, p) in patches.iter().enumerate() {
                fast.forward(p);
                for (a, b) in fast.logits.iter().zip(&logits[i]) {
                    assert!(
                        (a - b).abs() <= 1e-4 * b.abs().max(1.0),
                        "{isa:?} patch {i}: logits {:?} vs candle {:?}",
                        fast.logits,
                        logits[i]
                    );
                }
            }
            let fp = fast.probabilities(&patches).unwrap();
            for (a, b) in fp.iter().flatten().zip(probs.iter().flatten()) {
                assert!((a - b).abs() <= 1e-4, "{isa:?}: {fp:?} vs {probs:?}");
            }
            let mut s = Vec::new();
            fast.score_into(&patches, &mut s).unwrap();
            assert_eq!(s.len(), patches.len());
            for (a, row) in s.iter().zip(&fp) {
                assert_eq!(*a, row[2]);
            }
        }
        // The logits are not all equal (the test would be weak on a dead network).
        let spread = logits.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
        assert!(spread > 1e-2, "{logits:?}");
    }

    #[test]
    fn fast_default_arch_matches_candle() {
        check(ModelSpec::new(InputSpec::default(), ArchSpec::fast()), 1);
    }

    #[test]
    fn fast_baseline_arch_matches_candle() {
        // The baseline layers (no downscale, 32/32/64, dense 128) on 32 px patches to keep the
        // test short; the code paths are those of 64 px.
        check(
            ModelSpec::new(
                InputSpec {
                    patch_size: 32,
                    ..InputSpec::default()
                },
                ArchSpec::baseline(),
            ),
            2,
        );
    }

    #[test]
    fn fast_odd_widths_grey_only_match_candle() {
        // Channel counts without a fixed-size kernel (the generic path) and a grey-only input.
        check(
            ModelSpec::new(
                InputSpec {
                    patch_size: 32,
                    channels: vec!["grey".into()],
                    ..InputSpec::default()
                },
                ArchSpec {
                    downscale: 2,
                    conv: [5, 7, 12],
                    dense: 9,
                    ..ArchSpec::default()
                },
            ),
            3,
        );
    }

    #[test]
    fn wrong_patch_size_is_an_error() {
        let net = random_net(ModelSpec::new(InputSpec::default(), ArchSpec::fast()), 4);
        let mut fast = FastPressNet::from_net(&net).unwrap();
        let mut out = Vec::new();
        let err = fast
            .score_into(&[Patch::blank(64), Patch::blank(32)], &mut out)
            .unwrap_err();
        assert!(
            matches!(err, LearnError::PatchSize { index: 1, .. }),
            "{err}"
        );
        let mut short = [0.0; 2];
        assert!(
            fast.probabilities_into(&Patch::blank(64), &mut short)
                .is_err()
        );
    }
}
