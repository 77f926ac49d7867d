//! From flatbuffer tables to an execution plan: tensors, constants (fp16 expanded, `DEQUANTIZE`
//! of constants folded away), and one prepared [`Op`] per operator with its weights packed.

use std::collections::HashMap;

use super::flatbuf::Table;
use super::gemm::PackedB;
use super::{Activation, ModelError, TensorInfo, f32_from_f16};

/// `TensorType` values of schema.fbs used here.
const FLOAT32: u8 = 0;
const FLOAT16: u8 = 1;
const INT32: u8 = 2;

/// Which operator a step of the plan is (schema names), for listing a graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[allow(missing_docs)]
pub enum OpKind {
    Conv2d,
    DepthwiseConv2d,
    FullyConnected,
    Add,
    Mul,
    Prelu,
    Relu,
    Relu6,
    ReluN1To1,
    Logistic,
    MaxPool2d,
    AveragePool2d,
    Mean,
    Pad,
    Reshape,
    Concatenation,
    ResizeBilinear,
    /// A `CONV_2D 1×1 → DEPTHWISE_CONV_2D → CONV_2D 1×1` chain (the first link optional) run
    /// as one step by row bands (fused by the loader; not a schema operator).
    ConvBlock,
}

/// Geometry of a 2-D window operator on NHWC tensors with batch 1.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geom {
    pub ih: usize,
    pub iw: usize,
    pub ic: usize,
    pub oh: usize,
    pub ow: usize,
    pub oc: usize,
    pub kh: usize,
    pub kw: usize,
    pub sh: usize,
    pub sw: usize,
    pub dh: usize,
    pub dw: usize,
    /// Padding before the first row / column.
    pub pt: usize,
    pub pl: usize,
}

/// Elementwise operators folded into a convolution's store by [`fuse`]: `ADD` of a residual
/// (with its activation), then `PRELU` with one slope per output channel.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Fused {
    pub residual: Option<usize>,
    pub res_act: Activation,
    pub alpha: Option<usize>,
}

impl Fused {
    const NONE: Fused = Fused {
        residual: None,
        res_act: Activation::None,
        alpha: None,
    };
}

/// A 1×1 stride-1 convolution inside a [`Block`].
#[derive(Debug)]
pub(crate) struct Pointwise {
    pub w: PackedB,
    pub act: Activation,
}

/// `x → [1×1 expand] → depthwise → 1×1 project (+ fused ADD / PRELU) → y`, run by bands of
/// output rows so that the intermediate maps stay in cache ([`fuse_blocks`]).
#[derive(Debug)]
pub(crate) struct Block {
    pub x: usize,
    pub y: usize,
    /// The expanding convolution; `None` when the depthwise convolution reads `x`.
    pub expand: Option<Pointwise>,
    /// Depthwise filter `[kh, kw, c]` (multiplier 1), bias, geometry and activation.
    pub dw_w: Vec<f32>,
    pub dw_bias: Vec<f32>,
    pub dw: Geom,
    pub dw_act: Activation,
    pub project: Pointwise,
    pub fused: Fused,
}

/// A prepared operator. Tensor fields are indices into the value table.
#[derive(Debug)]
pub(crate) enum Op {
    Block(Box<Block>),
    Conv {
        x: usize,
        y: usize,
        w: PackedB,
        g: Geom,
        act: Activation,
        fused: Fused,
    },
    Depthwise {
        x: usize,
        y: usize,
        w: Vec<f32>,
        bias: Vec<f32>,
        mult: usize,
        g: Geom,
        act: Activation,
    },
    FullyConnected {
        x: usize,
        y: usize,
        w: PackedB,
        rows: usize,
        act: Activation,
    },
    Binary {
        kind: OpKind,
        a: usize,
        b: usize,
        y: usize,
        bc: Broadcast,
        act: Activation,
    },
    Prelu {
        x: usize,
        alpha: usize,
        y: usize,
        bc: Broadcast,
    },
    Unary {
        kind: OpKind,
        x: usize,
        y: usize,
    },
    Pool {
        kind: OpKind,
        x: usize,
        y: usize,
        g: Geom,
        act: Activation,
    },
    Mean {
        x: usize,
        y: usize,
        dims: [usize; 4],
        reduce: [bool; 4],
    },
    Pad {
        x: usize,
        y: usize,
        dims: [usize; 4],
        before: [usize; 4],
        out: [usize; 4],
    },
    Reshape {
        x: usize,
        y: usize,
    },
    Concat {
        xs: Vec<usize>,
        y: usize,
        outer: usize,
        inner: Vec<usize>,
        act: Activation,
    },
    Resize {
        x: usize,
        y: usize,
        ih: usize,
        iw: usize,
        c: usize,
        oh: usize,
        ow: usize,
        align_corners: bool,
        half_pixel: bool,
    },
}

/// How the second operand of a binary operator maps onto the output.
#[derive(Clone, Debug)]
pub(crate) enum Broadcast {
    /// Same shape.
    Same,
    /// The second operand repeats with period `n` along the flat output (shape `[…, n]` with
    /// all leading dims 1, or a scalar with `n = 1`).
    Period(usize),
    /// General 4-D broadcast: output dims and the strides of `a` and `b` (0 on broadcast axes).
    General {
        out: [usize; 4],
        sa: [usize; 4],
        sb: [usize; 4],
    },
}

impl Op {
    pub(crate) fn kind(&self) -> OpKind {
        match self {
            Op::Block(_) => OpKind::ConvBlock,
            Op::Conv { .. } => OpKind::Conv2d,
            Op::Depthwise { .. } => OpKind::DepthwiseConv2d,
            Op::FullyConnected { .. } => OpKind::FullyConnected,
            Op::Binary { kind, .. } | Op::Unary { kind, .. } | Op::Pool { kind, .. } => *kind,
            Op::Prelu { .. } => OpKind::Prelu,
            Op::Mean { .. } => OpKind::Mean,
            Op::Pad { .. } => OpKind::Pad,
            Op::Reshape { .. } => OpKind::Reshape,
            Op::Concat { .. } => OpKind::Concatenation,
            Op::Resize { .. } => OpKind::ResizeBilinear,
        }
    }
}

impl Op {
    /// The tensors the operator reads (constants included).
    fn inputs(&self) -> Vec<usize> {
        match self {
            Op::Block(b) => std::iter::once(b.x)
                .chain(b.fused.residual)
                .chain(b.fused.alpha)
                .collect(),
            Op::Conv { x, fused, .. } => std::iter::once(*x)
                .chain(fused.residual)
                .chain(fused.alpha)
                .collect(),
            Op::Binary { a, b, .. } => vec![*a, *b],
            Op::Prelu { x, alpha, .. } => vec![*x, *alpha],
            Op::Concat { xs, .. } => xs.clone(),
            Op::Depthwise { x, .. }
            | Op::FullyConnected { x, .. }
            | Op::Unary { x, .. }
            | Op::Pool { x, .. }
            | Op::Mean { x, .. }
            | Op::Pad { x, .. }
            | Op::Reshape { x, .. }
            | Op::Resize { x, .. } => vec![*x],
        }
    }

    /// The tensor the operator writes.
    pub(crate) fn output(&self) -> usize {
        match self {
            Op::Block(b) => b.y,
            Op::Conv { y, .. }
            | Op::Depthwise { y, .. }
            | Op::FullyConnected { y, .. }
            | Op::Binary { y, .. }
            | Op::Prelu { y, .. }
            | Op::Unary { y, .. }
            | Op::Pool { y, .. }
            | Op::Mean { y, .. }
            | Op::Pad { y, .. }
            | Op::Reshape { y, .. }
            | Op::Concat { y, .. }
            | Op::Resize { y, .. } => *y,
        }
    }

    /// Renames every tensor the operator reads or writes.
    fn rename(&mut self, f: impl Fn(usize) -> usize) {
        let one = |t: &mut usize| *t = f(*t);
        match self {
            Op::Block(b) => {
                one(&mut b.x);
                one(&mut b.y);
                b.fused
                    .residual
                    .iter_mut()
                    .chain(b.fused.alpha.iter_mut())
                    .for_each(one);
            }
            Op::Conv { x, y, fused, .. } => {
                one(x);
                one(y);
                fused
                    .residual
                    .iter_mut()
                    .chain(fused.alpha.iter_mut())
                    .for_each(one);
            }
            Op::Binary { a, b, y, .. } => [a, b, y].into_iter().for_each(one),
            Op::Prelu { x, alpha, y, .. } => [x, alpha, y].into_iter().for_each(one),
            Op::Concat { xs, y, .. } => {
                xs.iter_mut().for_each(one);
                one(y);
            }
            Op::Depthwise { x, y, .. }
            | Op::FullyConnected { x, y, .. }
            | Op::Unary { x, y, .. }
            | Op::Pool { x, y, .. }
            | Op::Mean { x, y, .. }
            | Op::Pad { x, y, .. }
            | Op::Reshape { x, y, .. }
            | Op::Resize { x, y, .. } => [x, y].into_iter().for_each(one),
        }
    }

    /// A one-line description with the shapes that set the cost (for profiles).
    pub(crate) fn describe(&self) -> String {
        let geo = |g: &Geom| {
            format!(
                "{}x{}x{} -> {}x{}x{} k{}x{} s{}",
                g.ih, g.iw, g.ic, g.oh, g.ow, g.oc, g.kh, g.kw, g.sh
            )
        };
        let tail = |f: &Fused| {
            format!(
                "{}{}",
                if f.residual.is_some() { " +Add" } else { "" },
                if f.alpha.is_some() { " +Prelu" } else { "" }
            )
        };
        match self {
            Op::Block(b) => {
                let g = &b.dw;
                let expand = match &b.expand {
                    Some(e) => format!("{}x{}x{} 1x1 -> ", g.ih, g.iw, e.w.k),
                    None => String::new(),
                };
                format!(
                    "ConvBlock {expand}{}x{}x{} dw k{}x{} s{} -> {}x{}x{} 1x1 -> {}x{}x{}{}",
                    g.ih,
                    g.iw,
                    g.ic,
                    g.kh,
                    g.kw,
                    g.sh,
                    g.oh,
                    g.ow,
                    g.oc,
                    g.oh,
                    g.ow,
                    b.project.w.n,
                    tail(&b.fused)
                )
            }
            Op::Conv { g, fused, .. } => format!("Conv2d {}{}", geo(g), tail(fused)),
            Op::Depthwise { g, .. } | Op::Pool { g, .. } => {
                format!("{:?} {}", self.kind(), geo(g))
            }
            Op::FullyConnected { w, rows, .. } => {
                format!("FullyConnected {rows}x{} -> {}", w.k, w.n)
            }
            Op::Pad { dims, out, .. } => format!("Pad {dims:?} -> {out:?}"),
            Op::Resize {
                ih, iw, c, oh, ow, ..
            } => {
                format!("ResizeBilinear {ih}x{iw}x{c} -> {oh}x{ow}")
            }
            Op::Binary { bc, .. } | Op::Prelu { bc, .. } => {
                format!("{:?} {bc:?}", self.kind())
            }
            _ => format!("{:?}", self.kind()),
        }
    }
}

/// The parsed graph (without values).
#[derive(Debug)]
pub(crate) struct Graph {
    names: Vec<String>,
    shapes: Vec<Vec<usize>>,
    pub inputs: Vec<usize>,
    pub outputs: Vec<usize>,
    pub ops: Vec<Op>,
}

impl Graph {
    pub(crate) fn info(&self, t: usize) -> TensorInfo {
        TensorInfo {
            name: self.names[t].clone(),
            shape: self.shapes[t].clone(),
        }
    }
}

fn bad(what: impl Into<String>) -> ModelError {
    ModelError::Malformed { what: what.into() }
}

fn unsupported(what: impl Into<String>) -> ModelError {
    ModelError::Unsupported { what: what.into() }
}

/// Schema name of a builtin operator code (for messages).
fn op_name(code: i32) -> String {
    let known = [
        (0, "ADD"),
        (1, "AVERAGE_POOL_2D"),
        (2, "CONCATENATION"),
        (3, "CONV_2D"),
        (4, "DEPTHWISE_CONV_2D"),
        (6, "DEQUANTIZE"),
        (9, "FULLY_CONNECTED"),
        (14, "LOGISTIC"),
        (17, "MAX_POOL_2D"),
        (18, "MUL"),
        (19, "RELU"),
        (20, "RELU_N1_TO_1"),
        (21, "RELU6"),
        (22, "RESHAPE"),
        (23, "RESIZE_BILINEAR"),
        (25, "SOFTMAX"),
        (28, "TANH"),
        (34, "PAD"),
        (39, "TRANSPOSE"),
        (40, "MEAN"),
        (41, "SUB"),
        (42, "DIV"),
        (54, "PRELU"),
    ];
    known
        .iter()
        .find(|(c, _)| *c == code)
        .map_or(format!("builtin operator {code}"), |(_, n)| {
            (*n).to_string()
        })
}

fn activation(code: u8) -> Result<Activation, ModelError> {
    Ok(match code {
        0 => Activation::None,
        1 => Activation::Relu,
        2 => Activation::ReluN1To1,
        3 => Activation::Relu6,
        c => {
            return Err(unsupported(format!(
                "fused activation {c} (only NONE, RELU, RELU_N1_TO_1, RELU6)"
            )));
        }
    })
}

/// Loader state while walking the operators.
struct Ctx {
    shapes: Vec<Vec<usize>>,
    values: Vec<Vec<f32>>,
    is_const: Vec<bool>,
    ints: HashMap<usize, Vec<i32>>,
}

impl Ctx {
    fn shape(&self, t: usize) -> &[usize] {
        &self.shapes[t]
    }

    fn numel(&self, t: usize) -> usize {
        self.shapes[t].iter().product()
    }

    /// A 4-D NHWC shape with batch 1 as (h, w, c).
    fn hwc(&self, t: usize, what: &str) -> Result<(usize, usize, usize), ModelError> {
        match *self.shape(t) {
            [1, h, w, c] => Ok((h, w, c)),
            ref s => Err(unsupported(format!(
                "{what}: tensor shape {s:?} (expected [1, h, w, c])"
            ))),
        }
    }

    fn constant(&self, t: usize, what: &str) -> Result<&[f32], ModelError> {
        if self.is_const[t] {
            Ok(&self.values[t])
        } else {
            Err(unsupported(format!(
                "{what}: non-constant weights (tensor {t})"
            )))
        }
    }

    fn ints(&self, t: usize, what: &str) -> Result<&[i32], ModelError> {
        self.ints.get(&t).map(Vec::as_slice).ok_or_else(|| {
            unsupported(format!(
                "{what}: expected a constant INT32 tensor (tensor {t})"
            ))
        })
    }
}

/// Checked output size of a window along one axis (TFLite `ComputeOutSize`) and the padding
/// before it (`ComputePaddingHeightWidth`: the extra pixel of odd totals goes after).
fn window_axis(i: usize, k: usize, s: usize, d: usize, same: bool) -> Option<(usize, usize)> {
    let ke = (k.checked_sub(1)?) * d + 1;
    if s == 0 {
        return None;
    }
    if same {
        let o = i.div_ceil(s);
        let total = ((o - 1) * s + ke).saturating_sub(i);
        Some((o, total / 2))
    } else {
        Some(((i.checked_sub(ke)?) / s + 1, 0))
    }
}

#[allow(clippy::too_many_arguments)]
fn geom(
    cx: &Ctx,
    x: usize,
    y: usize,
    kh: usize,
    kw: usize,
    (sh, sw): (i32, i32),
    (dh, dw): (i32, i32),
    padding: u8,
    what: &str,
) -> Result<Geom, ModelError> {
    let (ih, iw, ic) = cx.hwc(x, what)?;
    let (oh_d, ow_d, oc) = cx.hwc(y, what)?;
    let pos = |v: i32, n: &str| {
        usize::try_from(v)
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| bad(format!("{what}: {n} = {v}")))
    };
    let (sh, sw, dh, dw) = (
        pos(sh, "stride_h")?,
        pos(sw, "stride_w")?,
        pos(dh, "dilation_h")?,
        pos(dw, "dilation_w")?,
    );
    let same = match padding {
        0 => true,
        1 => false,
        p => return Err(unsupported(format!("{what}: padding {p}"))),
    };
    let (oh, pt) = window_axis(ih, kh, sh, dh, same)
        .ok_or_else(|| bad(format!("{what}: window larger than input")))?;
    let (ow, pl) = window_axis(iw, kw, sw, dw, same)
        .ok_or_else(|| bad(format!("{what}: window larger than input")))?;
    if (oh, ow) != (oh_d, ow_d) {
        return Err(bad(format!(
            "{what}: output {oh_d}x{ow_d} declared, {oh}x{ow} computed"
        )));
    }
    Ok(Geom {
        ih,
        iw,
        ic,
        oh,
        ow,
        oc,
        kh,
        kw,
        sh,
        sw,
        dh,
        dw,
        pt,
        pl,
    })
}

fn dims4(s: &[usize]) -> Option<[usize; 4]> {
    if s.len() > 4 {
        return None;
    }
    let mut d = [1; 4];
    d[4 - s.len()..].copy_from_slice(s);
    Some(d)
}

fn broadcast(a: &[usize], b: &[usize], y: &[usize], what: &str) -> Result<Broadcast, ModelError> {
    let na: usize = a.iter().product();
    let nb: usize = b.iter().product();
    let ny: usize = y.iter().product();
    if a == b && na == ny {
        return Ok(Broadcast::Same);
    }
    let (da, db, dy) = match (dims4(a), dims4(b), dims4(y)) {
        (Some(da), Some(db), Some(dy)) => (da, db, dy),
        _ => return Err(unsupported(format!("{what}: rank above 4"))),
    };
    let mut out = [1; 4];
    for i in 0..4 {
        out[i] = match (da[i], db[i]) {
            (p, q) if p == q => p,
            (1, q) => q,
            (p, 1) => p,
            _ => {
                return Err(bad(format!(
                    "{what}: shapes {a:?} and {b:?} do not broadcast"
                )));
            }
        };
    }
    if out != dy {
        return Err(bad(format!(
            "{what}: output shape {y:?}, broadcast gives {out:?}"
        )));
    }
    if da == dy {
        for k in 0..=4 {
            if db[..k].iter().all(|&v| v == 1) && db[k..] == dy[k..] {
                return Ok(Broadcast::Period(nb));
            }
        }
    }
    let strides = |d: [usize; 4]| {
        let mut s = [0; 4];
        let mut acc = 1;
        for i in (0..4).rev() {
            s[i] = if d[i] == 1 { 0 } else { acc };
            acc *= d[i];
        }
        s
    };
    Ok(Broadcast::General {
        out,
        sa: strides(da),
        sb: strides(db),
    })
}

/// Parses `bytes` into a graph and its initial value table.
pub(crate) fn load(bytes: &[u8]) -> Result<(Graph, Vec<Vec<f32>>), ModelError> {
    let m = |what: &str| bad(format!("cannot read {what}"));
    let root = Table::root(bytes).ok_or_else(|| m("the root table"))?;
    let version = root.u32(0, 0).ok_or_else(|| m("Model.version"))?;
    if version != 3 {
        return Err(unsupported(format!(
            "schema version {version} (expected 3)"
        )));
    }
    // Operator codes.
    let codes_v = root.tables(1).map_err(|()| m("Model.operator_codes"))?;
    let mut codes = Vec::with_capacity(codes_v.len());
    for i in 0..codes_v.len() {
        let c = codes_v.get(i).ok_or_else(|| m("an OperatorCode"))?;
        let dep = i32::from(
            c.u8(0, 0)
                .ok_or_else(|| m("OperatorCode.deprecated_builtin_code"))? as i8,
        );
        let code = c.i32(3, 0).ok_or_else(|| m("OperatorCode.builtin_code"))?;
        codes.push(dep.max(code));
    }
    let buffers = root.tables(4).map_err(|()| m("Model.buffers"))?;
    let subgraphs = root.tables(2).map_err(|()| m("Model.subgraphs"))?;
    if subgraphs.len() != 1 {
        return Err(unsupported(format!(
            "{} subgraphs (expected 1)",
            subgraphs.len()
        )));
    }
    let sg = subgraphs.get(0).ok_or_else(|| m("SubGraph 0"))?;
    let tensors = sg.tables(0).map_err(|()| m("SubGraph.tensors"))?;
    let nt = tensors.len();
    let mut cx = Ctx {
        shapes: Vec::with_capacity(nt),
        values: Vec::with_capacity(nt),
        is_const: vec![false; nt],
        ints: HashMap::new(),
    };
    let mut names = Vec::with_capacity(nt);
    let mut types = Vec::with_capacity(nt);
    for i in 0..nt {
        let t = tensors.get(i).ok_or_else(|| m("a Tensor"))?;
        let shape = t.i32s(0).map_err(|()| m("Tensor.shape"))?;
        let shape: Vec<usize> = shape
            .iter()
            .map(|&d| {
                usize::try_from(d)
                    .map_err(|_| unsupported(format!("tensor {i}: dynamic dimension {d}")))
            })
            .collect::<Result<_, _>>()?;
        let ty = t.u8(1, 0).ok_or_else(|| m("Tensor.type"))?;
        let buf = t.u32(2, 0).ok_or_else(|| m("Tensor.buffer"))? as usize;
        names.push(t.string(3).map_err(|()| m("Tensor.name"))?);
        let numel: usize = shape.iter().product();
        let data: &[u8] = if buf == 0 {
            &[]
        } else {
            let b = buffers
                .get(buf)
                .ok_or_else(|| bad(format!("tensor {i}: buffer {buf} missing")))?;
            if b.has(1) && b.u32(1, 0) != Some(0) {
                return Err(unsupported(
                    "buffers stored outside the flatbuffer (Buffer.offset)",
                ));
            }
            b.bytes(0).map_err(|()| m("Buffer.data"))?
        };
        let mut value = Vec::new();
        if !data.is_empty() {
            let elem = match ty {
                FLOAT32 | INT32 => 4,
                FLOAT16 => 2,
                other => return Err(unsupported(format!("tensor {i}: constant of type {other}"))),
            };
            if data.len() != numel * elem {
                return Err(bad(format!(
                    "tensor {i}: {} bytes for {numel} elements",
                    data.len()
                )));
            }
            match ty {
                FLOAT32 => {
                    value = data
                        .chunks_exact(4)
                        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                        .collect()
                }
                FLOAT16 => {
                    value = data
                        .chunks_exact(2)
                        .map(|b| f32_from_f16(u16::from_le_bytes([b[0], b[1]])))
                        .collect()
                }
                _ => {
                    cx.ints.insert(
                        i,
                        data.chunks_exact(4)
                            .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                            .collect(),
                    );
                }
            }
            cx.is_const[i] = true;
        } else if ty == FLOAT32 {
            value = vec![0.0; numel];
        } else if ty != INT32 {
            return Err(unsupported(format!(
                "tensor {i} ({}): activation of type {ty} (only FLOAT32)",
                names[i]
            )));
        }
        types.push(ty);
        cx.shapes.push(shape);
        cx.values.push(value);
    }
    let idx = |v: Vec<i32>, what: &str| -> Result<Vec<usize>, ModelError> {
        v.into_iter()
            .map(|t| {
                usize::try_from(t)
                    .ok()
                    .filter(|&t| t < nt)
                    .ok_or_else(|| bad(format!("{what}: tensor index {t}")))
            })
            .collect()
    };
    let inputs = idx(
        sg.i32s(1).map_err(|()| m("SubGraph.inputs"))?,
        "SubGraph.inputs",
    )?;
    let outputs = idx(
        sg.i32s(2).map_err(|()| m("SubGraph.outputs"))?,
        "SubGraph.outputs",
    )?;
    for &t in inputs.iter().chain(&outputs) {
        if types[t] != FLOAT32 {
            return Err(unsupported(format!(
                "graph input/output {} is not FLOAT32",
                names[t]
            )));
        }
    }
    let operators = sg.tables(3).map_err(|()| m("SubGraph.operators"))?;
    let mut ops = Vec::with_capacity(operators.len());
    for i in 0..operators.len() {
        let o = operators.get(i).ok_or_else(|| m("an Operator"))?;
        let oc = o.u32(0, 0).ok_or_else(|| m("Operator.opcode_index"))? as usize;
        let code = *codes
            .get(oc)
            .ok_or_else(|| bad(format!("operator {i}: opcode index {oc}")))?;
        // Optional inputs are -1: keep them as None.
        let ins: Vec<Option<usize>> = o
            .i32s(1)
            .map_err(|()| m("Operator.inputs"))?
            .into_iter()
            .map(|t| {
                if t < 0 {
                    Ok(None)
                } else {
                    usize::try_from(t)
                        .ok()
                        .filter(|&t| t < nt)
                        .map(Some)
                        .ok_or_else(|| bad(format!("operator {i}: input {t}")))
                }
            })
            .collect::<Result<_, _>>()?;
        let outs = idx(
            o.i32s(2).map_err(|()| m("Operator.outputs"))?,
            "Operator.outputs",
        )?;
        let opts = o.table(4).map_err(|()| m("Operator.builtin_options"))?;
        let what = format!("operator {i} ({})", op_name(code));
        if let Some(op) = build(&mut cx, code, &ins, &outs, opts, &what)? {
            ops.push(op);
        }
    }
    let ops = fuse(ops, &outputs, &mut cx.values);
    let mut ops = fuse_blocks(ops, &outputs, &mut cx.values);
    share_buffers(&mut ops, &inputs, &outputs, &mut cx.values);
    let graph = Graph {
        names,
        shapes: cx.shapes,
        inputs,
        outputs,
        ops,
    };
    Ok((graph, cx.values))
}

/// Folds `CONV_2D → ADD → PRELU` chains (either link optional) into the convolution's store
/// (BlazePalm's residual blocks; MobileNet's linear bottlenecks end in `CONV_2D → ADD`).
///
/// A link is taken when the convolution's (or the add's) output has exactly one reader, not
/// a graph output, and that reader is an `ADD` of two same-shaped tensors (the other one is
/// the residual) or a `PRELU` with one slope per output channel. The fused operator runs at
/// the position of the chain's last member: every tensor it reads is produced before that
/// position (the convolution's input before its own, the residual and the slopes before
/// their readers), and nothing else reads the intermediate tensors, whose buffers are freed.
/// Results are those of the unfused sequence: the store applies the same f32 operations in
/// the same order.
fn fuse(ops: Vec<Op>, graph_outputs: &[usize], values: &mut [Vec<f32>]) -> Vec<Op> {
    let nt = values.len();
    let mut uses = vec![0usize; nt];
    let mut reader = vec![usize::MAX; nt];
    for (i, op) in ops.iter().enumerate() {
        for t in op.inputs() {
            uses[t] += 1;
            reader[t] = i;
        }
    }
    for &t in graph_outputs {
        uses[t] += 1;
    }
    let single = |t: usize| uses[t] == 1 && reader[t] != usize::MAX;
    let mut slots: Vec<Option<Op>> = ops.into_iter().map(Some).collect();
    let mut done = vec![false; slots.len()];
    for i in 0..slots.len() {
        if done[i] || !matches!(slots[i], Some(Op::Conv { .. })) {
            continue;
        }
        let Some(mut op) = slots[i].take() else {
            continue;
        };
        let mut at = i;
        if let Op::Conv { y, fused, g, .. } = &mut op {
            if single(*y) {
                let j = reader[*y];
                if let Some(Op::Binary {
                    kind: OpKind::Add,
                    a,
                    b,
                    y: ya,
                    bc: Broadcast::Same,
                    act,
                }) = slots[j]
                    && a != b
                {
                    fused.residual = Some(if a == *y { b } else { a });
                    fused.res_act = act;
                    values[*y] = Vec::new();
                    *y = ya;
                    slots[j] = None;
                    at = j;
                }
            }
            if single(*y) {
                let j = reader[*y];
                if let Some(Op::Prelu {
                    x,
                    alpha,
                    y: yp,
                    bc: Broadcast::Period(period),
                }) = slots[j]
                    && x == *y
                    && alpha != x
                    && period == g.oc
                {
                    fused.alpha = Some(alpha);
                    values[*y] = Vec::new();
                    *y = yp;
                    slots[j] = None;
                    at = j;
                }
            }
        }
        slots[at] = Some(op);
        done[at] = true;
    }
    slots.into_iter().flatten().collect()
}

/// Runs `CONV_2D 1×1 → DEPTHWISE_CONV_2D → CONV_2D 1×1` chains (MobileNet's inverted
/// residuals; without the first link, BlazePalm's blocks) as one [`Block`] step, so that the
/// expanded map is made and used a band of rows at a time instead of going through memory
/// whole (the full landmark model's first expansion is 112×112×64, 3.2 MB). Runs after
/// [`fuse`]: the projection keeps its fused `ADD` / `PRELU`.
///
/// A chain is taken when the depthwise convolution has multiplier 1 and every output row's
/// window starts inside the input or its top padding, and its output has exactly one reader,
/// not a graph output: a 1×1 stride-1 unpadded convolution that reads it as its input. The
/// expanding link is taken too when the depthwise input is written by a 1×1 stride-1
/// unpadded convolution with nothing fused and only the depthwise convolution reads it. The
/// block runs at the projection's position (every tensor it reads exists by then, as in
/// [`fuse`]) and the intermediate tensors' buffers are freed. Results are those of the
/// unfused chain bit for bit: every value is computed by the same kernels in the same order.
fn fuse_blocks(ops: Vec<Op>, graph_outputs: &[usize], values: &mut [Vec<f32>]) -> Vec<Op> {
    let nt = values.len();
    let mut uses = vec![0usize; nt];
    let mut reader = vec![usize::MAX; nt];
    let mut writer = vec![usize::MAX; nt];
    for (i, op) in ops.iter().enumerate() {
        for t in op.inputs() {
            uses[t] += 1;
            reader[t] = i;
        }
        writer[op.output()] = i;
    }
    for &t in graph_outputs {
        uses[t] += 1;
    }
    let single = |t: usize| uses[t] == 1 && reader[t] != usize::MAX;
    let pointwise =
        |g: &Geom| g.kh == 1 && g.kw == 1 && g.sh == 1 && g.sw == 1 && g.pt == 0 && g.pl == 0;
    let mut slots: Vec<Option<Op>> = ops.into_iter().map(Some).collect();
    for i in 0..slots.len() {
        let Some(Op::Depthwise {
            x, y, mult: 1, g, ..
        }) = &slots[i]
        else {
            continue;
        };
        let (x, y, dg) = (*x, *y, *g);
        if !single(y) || dg.oh == 0 || (dg.oh - 1) * dg.sh >= dg.ih + dg.pt {
            continue;
        }
        let j = reader[y];
        let project_ok = matches!(
            &slots[j],
            Some(Op::Conv { x: px, g: pg, .. }) if *px == y && pointwise(pg) && pg.ic == dg.oc
        );
        if !project_ok {
            continue;
        }
        let e = writer[x];
        let expand_ok = e != usize::MAX
            && single(x)
            && matches!(
                &slots[e],
                Some(Op::Conv { g: eg, fused, .. })
                    if pointwise(eg)
                        && eg.oc == dg.ic
                        && fused.residual.is_none()
                        && fused.alpha.is_none()
            );
        let (
            Some(Op::Depthwise {
                w: dw_w,
                bias: dw_bias,
                act: dw_act,
                ..
            }),
            Some(Op::Conv {
                y: py,
                w: pw,
                act: pact,
                fused,
                ..
            }),
        ) = (slots[i].take(), slots[j].take())
        else {
            unreachable!("both slots were matched above");
        };
        let (bx, expand) = match expand_ok.then(|| slots[e].take()).flatten() {
            Some(Op::Conv {
                x: ex,
                w: ew,
                act: eact,
                ..
            }) => {
                values[x] = Vec::new();
                (ex, Some(Pointwise { w: ew, act: eact }))
            }
            _ => (x, None),
        };
        values[y] = Vec::new();
        slots[j] = Some(Op::Block(Box::new(Block {
            x: bx,
            y: py,
            expand,
            dw_w,
            dw_bias,
            dw: dg,
            dw_act,
            project: Pointwise { w: pw, act: pact },
            fused,
        })));
    }
    slots.into_iter().flatten().collect()
}

/// Lets activations whose lifetimes do not overlap share one buffer, so that a call touches
/// a few buffers that stay in cache instead of one fresh buffer per tensor (the full landmark
/// model's activations are 20 MB one per tensor).
///
/// Walking the plan in order, the output of each operator takes a free buffer of exactly its
/// length (kernels write their whole output and some copy by length), or keeps its own; the
/// buffer is free again after the tensor's last reader has run — never before that reader
/// chooses its own output buffer, so no operator writes a buffer it reads. Graph inputs and
/// outputs keep their own buffers (the caller writes and reads them by tensor), as do
/// constants and any tensor written by more than one operator. Unused buffers are dropped.
fn share_buffers(ops: &mut [Op], inputs: &[usize], outputs: &[usize], values: &mut [Vec<f32>]) {
    let nt = values.len();
    let mut writers = vec![0usize; nt];
    let mut last_read = vec![0usize; nt];
    for (i, op) in ops.iter().enumerate() {
        writers[op.output()] += 1;
        for t in op.inputs() {
            last_read[t] = last_read[t].max(i);
        }
    }
    let mut pinned = vec![false; nt];
    for &t in inputs.iter().chain(outputs) {
        pinned[t] = true;
    }
    let mut name: Vec<usize> = (0..nt).collect();
    let mut free: Vec<usize> = Vec::new();
    let mut release: Vec<Vec<usize>> = vec![Vec::new(); ops.len()];
    for (i, op) in ops.iter().enumerate() {
        let y = op.output();
        if !pinned[y] && writers[y] == 1 {
            let len = values[y].len();
            if let Some(at) = free.iter().position(|&b| values[b].len() == len) {
                let b = free.swap_remove(at);
                name[y] = b;
                values[y] = Vec::new();
            }
            release[last_read[y].max(i)].push(name[y]);
        }
        free.append(&mut release[i]);
    }
    for op in ops.iter_mut() {
        op.rename(|t| name[t]);
    }
}

/// Reads an option (`None` when the options table is absent: all defaults).
fn opt_u8(t: Option<Table<'_>>, i: usize, d: u8, what: &str) -> Result<u8, ModelError> {
    match t {
        None => Ok(d),
        Some(t) => t.u8(i, d).ok_or_else(|| bad(format!("{what}: options"))),
    }
}

fn opt_i32(t: Option<Table<'_>>, i: usize, d: i32, what: &str) -> Result<i32, ModelError> {
    match t {
        None => Ok(d),
        Some(t) => t.i32(i, d).ok_or_else(|| bad(format!("{what}: options"))),
    }
}

fn build(
    cx: &mut Ctx,
    code: i32,
    ins: &[Option<usize>],
    outs: &[usize],
    opts: Option<Table<'_>>,
    what: &str,
) -> Result<Option<Op>, ModelError> {
    let input = |k: usize| {
        ins.get(k)
            .copied()
            .flatten()
            .ok_or_else(|| bad(format!("{what}: input {k} missing")))
    };
    let &[y] = outs else {
        return Err(unsupported(format!("{what}: {} outputs", outs.len())));
    };
    let same_len = |cx: &Ctx, x: usize| -> Result<(), ModelError> {
        if cx.numel(x) == cx.numel(y) {
            Ok(())
        } else {
            Err(bad(format!(
                "{what}: {} values in, {} out",
                cx.numel(x),
                cx.numel(y)
            )))
        }
    };
    let op = match code {
        // DEQUANTIZE of a constant: fold.
        6 => {
            let x = input(0)?;
            if !cx.is_const[x] {
                return Err(unsupported(format!(
                    "{what}: DEQUANTIZE of a non-constant tensor"
                )));
            }
            same_len(cx, x)?;
            cx.values[y] = cx.values[x].clone();
            cx.is_const[y] = true;
            return Ok(None);
        }
        3 => {
            let (x, wt) = (input(0)?, input(1)?);
            let ws = cx.shape(wt).to_vec();
            let &[o, kh, kw, ci] = ws.as_slice() else {
                return Err(bad(format!("{what}: filter shape {ws:?}")));
            };
            let g = geom(
                cx,
                x,
                y,
                kh,
                kw,
                (opt_i32(opts, 2, 1, what)?, opt_i32(opts, 1, 1, what)?),
                (opt_i32(opts, 5, 1, what)?, opt_i32(opts, 4, 1, what)?),
                opt_u8(opts, 0, 0, what)?,
                what,
            )?;
            if g.ic != ci || g.oc != o {
                return Err(bad(format!(
                    "{what}: filter {ws:?} for {} → {} channels",
                    g.ic, g.oc
                )));
            }
            let act = activation(opt_u8(opts, 3, 0, what)?)?;
            let w = cx.constant(wt, what)?;
            let bias = match ins.get(2).copied().flatten() {
                Some(b) => cx.constant(b, what)?.to_vec(),
                None => vec![0.0; o],
            };
            if bias.len() != o {
                return Err(bad(format!("{what}: bias length {}", bias.len())));
            }
            let k = kh * kw * ci;
            let w = PackedB::new(k, o, &bias, |kk, j| w[j * k + kk]);
            Op::Conv {
                x,
                y,
                w,
                g,
                act,
                fused: Fused::NONE,
            }
        }
        4 => {
            let (x, wt) = (input(0)?, input(1)?);
            let ws = cx.shape(wt).to_vec();
            let &[1, kh, kw, o] = ws.as_slice() else {
                return Err(bad(format!("{what}: filter shape {ws:?}")));
            };
            let g = geom(
                cx,
                x,
                y,
                kh,
                kw,
                (opt_i32(opts, 2, 1, what)?, opt_i32(opts, 1, 1, what)?),
                (opt_i32(opts, 6, 1, what)?, opt_i32(opts, 5, 1, what)?),
                opt_u8(opts, 0, 0, what)?,
                what,
            )?;
            if g.oc != o || g.ic == 0 || o % g.ic != 0 {
                return Err(bad(format!(
                    "{what}: filter {ws:?} for {} → {} channels",
                    g.ic, g.oc
                )));
            }
            let act = activation(opt_u8(opts, 4, 0, what)?)?;
            let w = cx.constant(wt, what)?.to_vec();
            let bias = match ins.get(2).copied().flatten() {
                Some(b) => cx.constant(b, what)?.to_vec(),
                None => vec![0.0; o],
            };
            if bias.len() != o {
                return Err(bad(format!("{what}: bias length {}", bias.len())));
            }
            Op::Depthwise {
                x,
                y,
                w,
                bias,
                mult: o / g.ic,
                g,
                act,
            }
        }
        9 => {
            let (x, wt) = (input(0)?, input(1)?);
            let ws = cx.shape(wt).to_vec();
            let &[o, k] = ws.as_slice() else {
                return Err(bad(format!("{what}: weights shape {ws:?}")));
            };
            if opt_u8(opts, 1, 0, what)? != 0 {
                return Err(unsupported(format!("{what}: shuffled weights format")));
            }
            let act = activation(opt_u8(opts, 0, 0, what)?)?;
            let n_in = cx.numel(x);
            if k == 0 || !n_in.is_multiple_of(k) || cx.numel(y) != (n_in / k) * o {
                return Err(bad(format!("{what}: {n_in} inputs for weights {ws:?}")));
            }
            let w = cx.constant(wt, what)?;
            let bias = match ins.get(2).copied().flatten() {
                Some(b) => cx.constant(b, what)?.to_vec(),
                None => vec![0.0; o],
            };
            let w = PackedB::new(k, o, &bias, |kk, j| w[j * k + kk]);
            Op::FullyConnected {
                x,
                y,
                w,
                rows: n_in / k,
                act,
            }
        }
        0 | 18 => {
            let (a, b) = (input(0)?, input(1)?);
            let kind = if code == 0 { OpKind::Add } else { OpKind::Mul };
            let act = activation(opt_u8(opts, 0, 0, what)?)?;
            let bc = broadcast(cx.shape(a), cx.shape(b), cx.shape(y), what)?;
            Op::Binary {
                kind,
                a,
                b,
                y,
                bc,
                act,
            }
        }
        54 => {
            let (x, alpha) = (input(0)?, input(1)?);
            let bc = broadcast(cx.shape(x), cx.shape(alpha), cx.shape(y), what)?;
            Op::Prelu { x, alpha, y, bc }
        }
        14 | 19 | 20 | 21 => {
            let x = input(0)?;
            same_len(cx, x)?;
            let kind = match code {
                14 => OpKind::Logistic,
                19 => OpKind::Relu,
                20 => OpKind::ReluN1To1,
                _ => OpKind::Relu6,
            };
            Op::Unary { kind, x, y }
        }
        1 | 17 => {
            let x = input(0)?;
            let (fw, fh) = (opt_i32(opts, 3, 0, what)?, opt_i32(opts, 4, 0, what)?);
            let (fh, fw) = match (usize::try_from(fh), usize::try_from(fw)) {
                (Ok(h), Ok(w)) if h > 0 && w > 0 => (h, w),
                _ => return Err(bad(format!("{what}: filter {fw}x{fh}"))),
            };
            let g = geom(
                cx,
                x,
                y,
                fh,
                fw,
                (opt_i32(opts, 2, 1, what)?, opt_i32(opts, 1, 1, what)?),
                (1, 1),
                opt_u8(opts, 0, 0, what)?,
                what,
            )?;
            if g.ic != g.oc {
                return Err(bad(format!("{what}: {} → {} channels", g.ic, g.oc)));
            }
            let act = activation(opt_u8(opts, 5, 0, what)?)?;
            let kind = if code == 1 {
                OpKind::AveragePool2d
            } else {
                OpKind::MaxPool2d
            };
            Op::Pool { kind, x, y, g, act }
        }
        40 => {
            let (x, ax) = (input(0)?, input(1)?);
            let xs = cx.shape(x).to_vec();
            let dims = dims4(&xs).ok_or_else(|| unsupported(format!("{what}: rank above 4")))?;
            let off = 4 - xs.len();
            let mut reduce = [false; 4];
            for &a in cx.ints(ax, what)? {
                let a = if a < 0 { a + xs.len() as i32 } else { a };
                let a = usize::try_from(a)
                    .ok()
                    .filter(|&a| a < xs.len())
                    .ok_or_else(|| bad(format!("{what}: axis {a}")))?;
                reduce[a + off] = true;
            }
            let kept: usize = (0..4).filter(|&i| !reduce[i]).map(|i| dims[i]).product();
            if kept != cx.numel(y) {
                return Err(bad(format!(
                    "{what}: output has {} values, expected {kept}",
                    cx.numel(y)
                )));
            }
            Op::Mean { x, y, dims, reduce }
        }
        34 => {
            let (x, p) = (input(0)?, input(1)?);
            let xs = cx.shape(x).to_vec();
            let dims = dims4(&xs).ok_or_else(|| unsupported(format!("{what}: rank above 4")))?;
            let pads = cx.ints(p, what)?.to_vec();
            if pads.len() != 2 * xs.len() || pads.iter().any(|&v| v < 0) {
                return Err(bad(format!("{what}: paddings {pads:?}")));
            }
            let off = 4 - xs.len();
            let mut before = [0; 4];
            let mut out = dims;
            for i in 0..xs.len() {
                before[i + off] = pads[2 * i] as usize;
                out[i + off] += (pads[2 * i] + pads[2 * i + 1]) as usize;
            }
            if Some(out) != dims4(cx.shape(y)) {
                return Err(bad(format!("{what}: output shape {:?}", cx.shape(y))));
            }
            Op::Pad {
                x,
                y,
                dims,
                before,
                out,
            }
        }
        22 => {
            let x = input(0)?;
            same_len(cx, x)?;
            Op::Reshape { x, y }
        }
        2 => {
            let xs: Vec<usize> = ins
                .iter()
                .map(|t| t.ok_or_else(|| bad(format!("{what}: missing input"))))
                .collect::<Result<_, _>>()?;
            let ys = cx.shape(y).to_vec();
            let rank = ys.len() as i32;
            let axis = opt_i32(opts, 0, 0, what)?;
            let axis = if axis < 0 { axis + rank } else { axis };
            let axis = usize::try_from(axis)
                .ok()
                .filter(|&a| a < ys.len())
                .ok_or_else(|| bad(format!("{what}: axis {axis}")))?;
            let outer: usize = ys[..axis].iter().product();
            let mut inner = Vec::new();
            let mut total = 0;
            for &t in &xs {
                let s = cx.shape(t);
                if s.len() != ys.len() || (0..ys.len()).any(|i| i != axis && s[i] != ys[i]) {
                    return Err(bad(format!("{what}: input shape {s:?} for output {ys:?}")));
                }
                let n: usize = s[axis..].iter().product();
                inner.push(n);
                total += s[axis];
            }
            if total != ys[axis] {
                return Err(bad(format!(
                    "{what}: inputs sum to {total} along axis {axis}, output {}",
                    ys[axis]
                )));
            }
            let act = activation(opt_u8(opts, 1, 0, what)?)?;
            Op::Concat {
                xs,
                y,
                outer,
                inner,
                act,
            }
        }
        23 => {
            let x = input(0)?;
            let (ih, iw, c) = cx.hwc(x, what)?;
            let (oh, ow, oc) = cx.hwc(y, what)?;
            if oc != c {
                return Err(bad(format!("{what}: {c} → {oc} channels")));
            }
            let align_corners = opt_u8(opts, 2, 0, what)? != 0;
            let half_pixel = opt_u8(opts, 3, 0, what)? != 0;
            Op::Resize {
                x,
                y,
                ih,
                iw,
                c,
                oh,
                ow,
                align_corners,
                half_pixel,
            }
        }
        other => return Err(unsupported(op_name(other))),
    };
    Ok(Some(op))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn relu(x: usize, y: usize) -> Op {
        Op::Unary {
            kind: OpKind::Relu,
            x,
            y,
        }
    }

    /// A 1×1 convolution `x → y` on a 6×6 map, `ic` channels in, `oc` out.
    fn pointwise(x: usize, y: usize, ic: usize, oc: usize, residual: Option<usize>) -> Op {
        let g = super::super::ops::tests::geom(6, 6, ic, 1, 1, 1, true);
        Op::Conv {
            x,
            y,
            w: PackedB::new(ic, oc, &vec![0.0; oc], |_, _| 0.0),
            g: Geom { oc, ..g },
            act: Activation::Relu6,
            fused: Fused {
                residual,
                ..Fused::NONE
            },
        }
    }

    /// `0 → expand → 1 → depthwise → 2 → project (+ residual 0) → 3`, with `extra` read
    /// by a `RELU` into tensor 4 (a graph output) or not at all.
    fn chain(extra: Option<usize>) -> (Vec<Op>, Vec<Vec<f32>>) {
        let values: Vec<Vec<f32>> = [4 * 36, 8 * 36, 8 * 36, 4 * 36, 8 * 36]
            .iter()
            .map(|&n| vec![0.0; n])
            .collect();
        let mut ops = vec![
            pointwise(0, 1, 4, 8, None),
            Op::Depthwise {
                x: 1,
                y: 2,
                w: vec![0.0; 9 * 8],
                bias: vec![0.0; 8],
                mult: 1,
                g: super::super::ops::tests::geom(6, 6, 8, 3, 1, 1, true),
                act: Activation::Relu6,
            },
            pointwise(2, 3, 8, 4, Some(0)),
        ];
        if let Some(t) = extra {
            ops.insert(2, relu(t, 4));
        }
        (ops, values)
    }

    /// The whole chain becomes one block that reads 0 and writes 3 (residual kept, the two
    /// intermediate buffers freed); a second reader of the expanded map leaves the expansion
    /// out of the block; a second reader of the depthwise output, or that output being a
    /// graph output, leaves the chain alone.
    #[test]
    fn blocks_fuse_only_single_reader_chains() {
        let (ops, mut values) = chain(None);
        let ops = fuse_blocks(ops, &[3], &mut values);
        let [Op::Block(b)] = &ops[..] else {
            panic!("{ops:?}");
        };
        assert!(b.x == 0 && b.y == 3 && b.expand.is_some() && b.fused.residual == Some(0));
        assert!(values[1].is_empty() && values[2].is_empty());

        let (ops, mut values) = chain(Some(1));
        let ops = fuse_blocks(ops, &[3, 4], &mut values);
        assert_eq!(ops.len(), 3, "{ops:?}");
        assert!(matches!(&ops[0], Op::Conv { y: 1, .. }));
        assert!(matches!(&ops[2], Op::Block(b) if b.x == 1 && b.expand.is_none()));
        assert!(!values[1].is_empty() && values[2].is_empty());

        for (extra, outputs) in [(Some(2), &[3, 4][..]), (None, &[2, 3][..])] {
            let (ops, mut values) = chain(extra);
            let n = ops.len();
            let ops = fuse_blocks(ops, outputs, &mut values);
            assert_eq!(ops.len(), n);
            assert!(ops.iter().all(|op| !matches!(op, Op::Block(_))));
        }
    }

    /// A chain 0 → 1 → 2 → 3 → 5 with a skip `4 = 5 + 1` (4 the graph output) and a constant
    /// 6 read by a `PRELU` at the end of another branch 1 → 7 (a different length): tensor 5
    /// takes the buffer of 2 (dead after the op that wrote 3), nothing else moves, and no
    /// operator reads the buffer it writes.
    #[test]
    fn dead_activations_lend_their_buffers() {
        let mut values: Vec<Vec<f32>> = (0..9).map(|_| vec![0.0; 4]).collect();
        values[6] = vec![0.5; 2];
        values[7] = vec![0.0; 2];
        values[8] = vec![0.0; 2];
        let mut ops = vec![
            relu(0, 1),
            relu(1, 2),
            relu(2, 3),
            relu(3, 5),
            Op::Binary {
                kind: OpKind::Add,
                a: 5,
                b: 1,
                y: 4,
                bc: Broadcast::Same,
                act: Activation::None,
            },
            Op::Mean {
                x: 1,
                y: 7,
                dims: [1, 2, 2, 1],
                reduce: [false, false, true, false],
            },
            Op::Prelu {
                x: 7,
                alpha: 6,
                y: 8,
                bc: Broadcast::Period(2),
            },
        ];
        share_buffers(&mut ops, &[0], &[4, 8], &mut values);
        let outs: Vec<usize> = ops.iter().map(Op::output).collect();
        assert_eq!(outs, [1, 2, 3, 2, 4, 7, 8]);
        assert!(values[5].is_empty());
        assert!(ops[4].inputs() == [2, 1] && ops[6].inputs() == [7, 6]);
        for op in &ops {
            assert!(!op.inputs().contains(&op.output()), "{op:?}");
        }
    }
}
