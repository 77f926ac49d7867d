//! Cascade evaluation on integral images, with OpenCV's arithmetic.
//!
//! The cascade is compiled for one integral-image row stride into flat tables of corner
//! offsets (OpenCV's `OptFeature::setOffsets`), so a feature costs 4 loads per rectangle.
//! Numbers follow OpenCV's `HaarEvaluator`/`LBPEvaluator` and `predict*` templates:
//!
//! - Haar window normaliser over the inner rectangle `(1, 1, w − 2, h − 2)`:
//!   `nf = area·Σq − (Σs)²` in double (sums in wrapping 32-bit); `nf ≤ 0` or
//!   `area / √nf ≥ 0.1` rejects the window (a flat patch), otherwise `vnf = (float)(1/√nf)`.
//! - Haar feature value `(w₀·S₀ + w₁·S₁ [+ w₂·S₂]) · vnf` in `f32`, compared with the node's
//!   `f32` threshold (`value < t` goes left).
//! - LBP code: 8 neighbour blocks compared (`≥`) with the centre block, bits 128 … 1 clockwise
//!   from the top-left; the node goes left when bit `code` of its 256-bit subset is set.
//! - Stage sums in `f64`; a stage fails when `sum < threshold − 1e-5` (the `f32`
//!   `THRESHOLD_EPS` OpenCV subtracts on load). Failing stage 0 asks the scan to skip a column.

use super::model::{Cascade, Child, Features, Split};
use crate::integral::IntegralImages;
use crate::window::Verdict;

/// OpenCV subtracts this from every stage threshold on load (`CascadeClassifierImpl::Data::read`).
const THRESHOLD_EPS: f32 = 1e-5;

/// One rectangle as four corner offsets from the window origin and a weight.
#[derive(Clone, Copy, Debug, Default)]
struct RectOfs {
    o: [u32; 4],
    w: f32,
}

#[derive(Clone, Copy, Debug, Default)]
struct HaarOpt {
    r: [RectOfs; 3],
    third: bool,
    tilted: bool,
}

#[derive(Clone, Copy, Debug)]
struct LbpOpt {
    o: [u32; 16],
}

/// A compiled node: feature index, the test, children as signed indices
/// (`> 0` node, `≤ 0` leaf `−c`) like OpenCV's `DTreeNode`.
#[derive(Clone, Copy, Debug)]
struct CNode {
    feature: u32,
    threshold: f32,
    subset: u32,
    left: i32,
    right: i32,
}

#[derive(Clone, Copy, Debug)]
struct CStage {
    first_tree: u32,
    ntrees: u32,
    threshold: f32,
}

#[derive(Clone, Copy, Debug)]
struct CTree {
    first_node: u32,
    first_leaf: u32,
}

/// A stump with its feature inlined (the hot path of most cascades).
#[derive(Clone, Copy, Debug)]
struct HaarStump {
    f: HaarOpt,
    threshold: f32,
    left: f32,
    right: f32,
}

#[derive(Clone, Copy, Debug)]
struct LbpStump {
    f: LbpOpt,
    subset: [u32; 8],
    left: f32,
    right: f32,
}

#[derive(Clone, Debug)]
enum Program {
    HaarStumps(Vec<HaarStump>),
    LbpStumps(Vec<LbpStump>),
    HaarTrees(Vec<HaarOpt>),
    LbpTrees(Vec<LbpOpt>),
}

/// A cascade compiled for one integral-image stride.
#[derive(Clone, Debug)]
pub(crate) struct Compiled {
    stride: usize,
    win_w: usize,
    win_h: usize,
    norm: [u32; 4],
    norm_area: f64,
    stages: Vec<CStage>,
    trees: Vec<CTree>,
    nodes: Vec<CNode>,
    leaves: Vec<f32>,
    subsets: Vec<[u32; 8]>,
    program: Program,
    needs_tilted: bool,
    /// Every corner offset fits in `u32` (false only for levels over ~1e9 table entries).
    offsets_fit: bool,
}

/// Offset of window corner `(x, y)`. Validated on load: every corner lies inside the
/// `(w + 1) × (h + 1)` window of the tables, so `0 ≤ offset ≤ h·stride + w`.
fn corner(x: i64, y: i64, stride: usize) -> u32 {
    (x + stride as i64 * y) as u32
}

fn sum_ofs(x: i32, y: i32, w: i32, h: i32, stride: usize) -> [u32; 4] {
    let (x, y, w, h) = (i64::from(x), i64::from(y), i64::from(w), i64::from(h));
    [
        corner(x, y, stride),
        corner(x + w, y, stride),
        corner(x, y + h, stride),
        corner(x + w, y + h, stride),
    ]
}

fn tilted_ofs(x: i32, y: i32, w: i32, h: i32, stride: usize) -> [u32; 4] {
    let (x, y, w, h) = (i64::from(x), i64::from(y), i64::from(w), i64::from(h));
    [
        corner(x, y, stride),
        corner(x - h, y + h, stride),
        corner(x + w, y + w, stride),
        corner(x + w - h, y + w + h, stride),
    ]
}

impl Compiled {
    pub(crate) fn new(c: &Cascade, stride: usize) -> Self {
        let (ww, wh) = (c.window.width as i32, c.window.height as i32);
        let haar: Vec<HaarOpt> = match &c.features {
            Features::Haar(fs) => fs
                .iter()
                .map(|f| {
                    let mut o = HaarOpt {
                        tilted: f.tilted,
                        ..HaarOpt::default()
                    };
                    for (dst, r) in o.r.iter_mut().zip(&f.rects) {
                        dst.o = if f.tilted {
                            tilted_ofs(r.x, r.y, r.width, r.height, stride)
                        } else {
                            sum_ofs(r.x, r.y, r.width, r.height, stride)
                        };
                        dst.w = r.weight;
                    }
                    o.third = f.rects.len() == 3 && f.rects[2].weight != 0.0;
                    o
                })
                .collect(),
            Features::Lbp(_) => Vec::new(),
        };
        let lbp: Vec<LbpOpt> = match &c.features {
            Features::Lbp(fs) => fs
                .iter()
                .map(|f| {
                    let mut o = [0u32; 16];
                    // The 4 × 4 grid of block corners, row-major.
                    for j in 0..4 {
                        for i in 0..4 {
                            o[j * 4 + i] = sum_ofs(
                                f.x + i as i32 * f.width,
                                f.y + j as i32 * f.height,
                                0,
                                0,
                                stride,
                            )[0];
                        }
                    }
                    LbpOpt { o }
                })
                .collect(),
            Features::Haar(_) => Vec::new(),
        };
        let mut stages = Vec::new();
        let mut trees = Vec::new();
        let mut nodes = Vec::new();
        let mut leaves = Vec::new();
        let mut subsets = Vec::new();
        for s in &c.stages {
            stages.push(CStage {
                first_tree: trees.len() as u32,
                ntrees: s.trees.len() as u32,
                threshold: s.threshold - THRESHOLD_EPS,
            });
            for t in &s.trees {
                trees.push(CTree {
                    first_node: nodes.len() as u32,
                    first_leaf: leaves.len() as u32,
                });
                let enc = |ch: Child| match ch {
                    Child::Node(i) => i as i32,
                    Child::Leaf(i) => -(i as i32),
                };
                for n in &t.nodes {
                    let (threshold, subset) = match &n.split {
                        Split::Ordered { threshold } => (*threshold, 0),
                        Split::Categorical { subset } => {
                            subsets.push(*subset);
                            (0.0, subsets.len() as u32 - 1)
                        }
                    };
                    nodes.push(CNode {
                        feature: n.feature as u32,
                        threshold,
                        subset,
                        left: enc(n.left),
                        right: enc(n.right),
                    });
                }
                leaves.extend_from_slice(&t.leaves);
            }
        }
        let stumps = c.is_stump_based();
        let program = match (&c.features, stumps) {
            (Features::Haar(_), true) => Program::HaarStumps(
                trees
                    .iter()
                    .map(|t| {
                        let n = nodes[t.first_node as usize];
                        let l = t.first_leaf as usize;
                        HaarStump {
                            f: haar[n.feature as usize],
                            threshold: n.threshold,
                            // OpenCV's stump path reads the two leaves in file order.
                            left: leaves[l],
                            right: leaves[l + 1],
                        }
                    })
                    .collect(),
            ),
            (Features::Lbp(_), true) => Program::LbpStumps(
                trees
                    .iter()
                    .map(|t| {
                        let n = nodes[t.first_node as usize];
                        let l = t.first_leaf as usize;
                        LbpStump {
                            f: lbp[n.feature as usize],
                            subset: subsets[n.subset as usize],
                            // OpenCV's stump path reads the two leaves in file order.
                            left: leaves[l],
                            right: leaves[l + 1],
                        }
                    })
                    .collect(),
            ),
            (Features::Haar(_), false) => Program::HaarTrees(haar),
            (Features::Lbp(_), false) => Program::LbpTrees(lbp),
        };
        let norm = sum_ofs(1, 1, ww - 2, wh - 2, stride);
        Self {
            stride,
            win_w: c.window.width,
            win_h: c.window.height,
            norm,
            norm_area: f64::from((ww - 2) * (wh - 2)),
            stages,
            trees,
            nodes,
            leaves,
            subsets,
            program,
            needs_tilted: c.has_tilted_features(),
            offsets_fit: c.window.height * stride + c.window.width <= u32::MAX as usize,
        }
    }

    pub(crate) fn stride(&self) -> usize {
        self.stride
    }

    pub(crate) fn needs_squares(&self) -> bool {
        matches!(self.program, Program::HaarStumps(_) | Program::HaarTrees(_))
    }

    pub(crate) fn needs_tilted(&self) -> bool {
        self.needs_tilted
    }

    /// Classifies the window at `(x, y)` of a level whose integrals were computed with this
    /// stride; a window that does not fit (or tables of another stride) is rejected.
    pub(crate) fn classify(&self, ii: &IntegralImages, x: usize, y: usize) -> Verdict {
        let Some(w) = self.window(ii, x, y) else {
            return Verdict::Reject;
        };
        match &self.program {
            Program::HaarStumps(stumps) => {
                let Some(vnf) = self.variance_norm(&w) else {
                    return Verdict::Reject;
                };
                if self.needs_tilted {
                    self.haar_stumps::<true>(stumps, &w, vnf)
                } else {
                    self.haar_stumps::<false>(stumps, &w, vnf)
                }
            }
            Program::LbpStumps(stumps) => {
                let mut k = 0usize;
                let mut acc = 0.0f64;
                for (si, st) in self.stages.iter().enumerate() {
                    acc = 0.0;
                    for s in &stumps[k..k + st.ntrees as usize] {
                        let c = w.lbp(&s.f.o);
                        let hit = s.subset[(c >> 5) as usize] & (1u32 << (c & 31)) != 0;
                        acc += f64::from(if hit { s.left } else { s.right });
                    }
                    k += st.ntrees as usize;
                    if acc < f64::from(st.threshold) {
                        return reject_at(si);
                    }
                }
                Verdict::Accept(acc)
            }
            Program::HaarTrees(feats) => {
                let Some(vnf) = self.variance_norm(&w) else {
                    return Verdict::Reject;
                };
                self.run_trees(|node| {
                    w.haar::<true>(&feats[node.feature as usize]) * vnf < node.threshold
                })
            }
            Program::LbpTrees(feats) => self.run_trees(|node| {
                let c = w.lbp(&feats[node.feature as usize].o);
                let subset = &self.subsets[node.subset as usize];
                subset[(c >> 5) as usize] & (1u32 << (c & 31)) != 0
            }),
        }
    }

    /// The stump cascade of Haar features; `TILTED = false` drops the per-feature table choice
    /// for cascades without tilted features.
    #[inline]
    fn haar_stumps<const TILTED: bool>(
        &self,
        stumps: &[HaarStump],
        w: &Window<'_>,
        vnf: f32,
    ) -> Verdict {
        let mut k = 0usize;
        let mut acc = 0.0f64;
        for (si, st) in self.stages.iter().enumerate() {
            acc = 0.0;
            for s in &stumps[k..k + st.ntrees as usize] {
                let v = w.haar::<TILTED>(&s.f) * vnf;
                acc += f64::from(if v < s.threshold { s.left } else { s.right });
            }
            k += st.ntrees as usize;
            if acc < f64::from(st.threshold) {
                return reject_at(si);
            }
        }
        Verdict::Accept(acc)
    }

    /// The window's table views, after every check that makes the unchecked loads sound.
    fn window<'a>(&self, ii: &'a IntegralImages, x: usize, y: usize) -> Option<Window<'a>> {
        if !self.offsets_fit
            || ii.stride() != self.stride
            || x + self.win_w > ii.width()
            || y + self.win_h > ii.height()
        {
            return None;
        }
        let p = y * self.stride + x;
        // Largest offset of any corner of the window (validated on load).
        let end = p + self.win_h * self.stride + self.win_w + 1;
        let sum = ii.sum().get(p..end)?;
        let sq = if self.needs_squares() {
            ii.sq_sum().get(p..end)?
        } else {
            &[]
        };
        let tilted = if self.needs_tilted {
            ii.tilted().get(p..end)?
        } else {
            &[]
        };
        Some(Window { sum, sq, tilted })
    }

    fn run_trees(&self, mut go_left: impl FnMut(&CNode) -> bool) -> Verdict {
        let mut acc = 0.0f64;
        for (si, st) in self.stages.iter().enumerate() {
            acc = 0.0;
            let t0 = st.first_tree as usize;
            for t in &self.trees[t0..t0 + st.ntrees as usize] {
                let root = t.first_node as usize;
                let mut idx = 0i32;
                loop {
                    let node = &self.nodes[root + idx as usize];
                    idx = if go_left(node) { node.left } else { node.right };
                    if idx <= 0 {
                        break;
                    }
                }
                acc += f64::from(self.leaves[t.first_leaf as usize + (-idx) as usize]);
            }
            if acc < f64::from(st.threshold) {
                return reject_at(si);
            }
        }
        Verdict::Accept(acc)
    }

    /// OpenCV's `HaarEvaluator::setWindow` normaliser; `None` rejects the window.
    fn variance_norm(&self, w: &Window<'_>) -> Option<f32> {
        let o = &self.norm;
        let valsum = corner_sum(w.sum, o);
        // SAFETY: `w.sq` is the window's `p..end` range (checked in `window`) and every corner
        // offset is < end − p (validated on load).
        let valsq = unsafe {
            let q = |i: usize| *w.sq.get_unchecked(o[i] as usize);
            q(0).wrapping_sub(q(1))
                .wrapping_sub(q(2))
                .wrapping_add(q(3))
        };
        let area = self.norm_area;
        let nf = area * f64::from(valsq) - f64::from(valsum) * f64::from(valsum);
        if nf > 0.0 {
            let vnf = (1.0 / nf.sqrt()) as f32;
            (area * f64::from(vnf) < 0.1).then_some(vnf)
        } else {
            None
        }
    }
}

/// The tables of one window: slices from the window origin to its far corner, so every
/// feature offset of this compiled cascade is in range.
struct Window<'a> {
    sum: &'a [i32],
    sq: &'a [u32],
    tilted: &'a [i32],
}

impl Window<'_> {
    /// A Haar feature's raw value; with `TILTED = false` the feature must be upright.
    #[inline]
    fn haar<const TILTED: bool>(&self, f: &HaarOpt) -> f32 {
        let t = if TILTED && f.tilted {
            self.tilted
        } else {
            self.sum
        };
        let r = &f.r;
        let mut v = r[0].w * corner_sum(t, &r[0].o) as f32 + r[1].w * corner_sum(t, &r[1].o) as f32;
        if f.third {
            v += r[2].w * corner_sum(t, &r[2].o) as f32;
        }
        v
    }

    #[inline]
    fn lbp(&self, o: &[u32; 16]) -> u32 {
        lbp_code(self.sum, o)
    }
}

fn reject_at(stage: usize) -> Verdict {
    if stage == 0 {
        Verdict::RejectSkip
    } else {
        Verdict::Reject
    }
}

/// `t[o₀] − t[o₁] − t[o₂] + t[o₃]` in wrapping 32-bit arithmetic.
#[inline]
fn corner_sum(t: &[i32], o: &[u32; 4]) -> i32 {
    debug_assert!(o.iter().all(|&i| (i as usize) < t.len()));
    // SAFETY: `t` is a window slice from `Compiled::window` (origin to far corner) and every
    // offset of the compiled cascade lies within it (corners validated inside the window on
    // load, offsets ≤ h·stride + w).
    unsafe {
        let g = |i: usize| *t.get_unchecked(o[i] as usize);
        g(0).wrapping_sub(g(1))
            .wrapping_sub(g(2))
            .wrapping_add(g(3))
    }
}

/// OpenCV's `LBPEvaluator::OptFeature::calc`: corners `o` are the 4 × 4 grid, row-major.
#[inline]
fn lbp_code(p: &[i32], o: &[u32; 16]) -> u32 {
    debug_assert!(o.iter().all(|&i| (i as usize) < p.len()));
    // SAFETY: as for `corner_sum`: the 16 grid corners lie inside the window slice `p`.
    let g = |i: usize| unsafe { *p.get_unchecked(o[i] as usize) };
    let block = |a: usize, b: usize, c: usize, d: usize| {
        g(a).wrapping_sub(g(b))
            .wrapping_sub(g(c))
            .wrapping_add(g(d))
    };
    let c = block(5, 6, 9, 10);
    u32::from(block(0, 1, 4, 5) >= c) << 7
        | u32::from(block(1, 2, 5, 6) >= c) << 6
        | u32::from(block(2, 3, 6, 7) >= c) << 5
        | u32::from(block(6, 7, 10, 11) >= c) << 4
        | u32::from(block(10, 11, 14, 15) >= c) << 3
        | u32::from(block(9, 10, 13, 14) >= c) << 2
        | u32::from(block(8, 9, 12, 13) >= c) << 1
        | u32::from(block(4, 5, 8, 9) >= c)
}
