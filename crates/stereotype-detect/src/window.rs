//! Sliding-window detection over an image pyramid, for any window classifier.
//!
//! The [`WindowClassifier`] trait is the one thing a detector has to provide: the size of the
//! window it looks at, how to prepare one pyramid level (integral images for a cascade, a cell
//! grid for HOG, nothing for a CNN that reads pixels) and a verdict for the window at a given
//! position of a prepared level. [`SlidingWindowDetector`] does the rest the way OpenCV's
//! `CascadeClassifier::detectMultiScale` does it:
//!
//! 1. **Scales** `1, f, f², …` (`f = scale_factor`, accumulated in double); a scale is used when
//!    its window `round(window · s)` lies within `[min_size, max_size]`, and the loop stops at
//!    the first window larger than `max_size` or the image.
//! 2. **Levels**: the image is *resized* to `round(w / s) × round(h / s)` (OpenCV's
//!    `INTER_LINEAR_EXACT`, bit for bit, see [`crate::resize`]) and the window slides over every level at a step of
//!    2 pixels below scale 2 and 1 pixel from scale 2 on ([`Step::OpenCv`]). A window rejected
//!    at once ([`Verdict::RejectSkip`]) also skips the next column, as OpenCV does when the
//!    first cascade stage fails.
//! 3. **Candidates** map back to `round(x · s), round(y · s)` with size `round(window · s)`
//!    (float arithmetic, rounding half to even, as `cvRound`).
//! 4. **Grouping**: OpenCV's [`group_rectangles`] (similarity `eps = 0.2`, at least
//!    `min_neighbors + 1` members) or score-based [`non_max_suppression`].
//!
//! Levels are prepared in parallel, then scanned in parallel over fixed bands of
//! [`BAND_ROWS`] rows of every level; the candidate list is concatenated in (level, band)
//! order, so the output does not depend on the number of threads.

use rayon::prelude::*;
use stereotype_core::{Image, ImageView, Rect, Size};

use crate::DetectError;
use crate::resize::LinearResizer;

/// Rows of a pyramid level scanned by one rayon task. Sixteen rows of a VGA level are about
/// 2 500 windows at step 2: enough work to amortise scheduling, small enough to balance the
/// few large levels against the many small ones.
pub const BAND_ROWS: usize = 16;

/// What a classifier says about one window.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// An object; the score orders detections for non-maximum suppression (for a cascade it
    /// is the last stage's sum).
    Accept(f64),
    /// Not an object.
    Reject,
    /// Not an object, and clearly so: the scan skips the next position along the row
    /// (OpenCV's rule for windows that fail the first cascade stage).
    RejectSkip,
}

/// A classifier of fixed-size windows, the part of a sliding-window detector that varies.
///
/// Implementations: [`crate::cascade::CascadeClassifier`]; a HOG + linear model or a CNN
/// implement the same three methods. `prepare` receives each pyramid level already resized,
/// and `classify` is called from several threads at once on prepared levels.
pub trait WindowClassifier: Sync {
    /// Per-level state built by [`prepare`](Self::prepare) and reused from frame to frame.
    type Level: Default + Send + Sync;

    /// The window size, in pixels of a pyramid level.
    fn window_size(&self) -> Size;

    /// Called once per frame before any level is prepared, with the size of the largest level
    /// (to size shared tables, e.g. feature offsets for a common integral-image stride).
    fn begin_frame(&mut self, largest_level: Size) {
        let _ = largest_level;
    }

    /// Builds the state for one level from its pixels.
    fn prepare(&self, image: &ImageView<'_, u8>, level: &mut Self::Level);

    /// The verdict for the window whose top-left corner is `(x, y)` on a prepared level; the
    /// window always lies inside the level.
    fn classify(&self, level: &Self::Level, x: usize, y: usize) -> Verdict;
}

/// How far the window moves between positions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Step {
    /// OpenCV's cascade rule: 2 pixels of the level while the scale is below 2, then 1.
    #[default]
    OpenCv,
    /// The same step (≥ 1 pixel of the level) at every scale.
    Fixed(usize),
}

/// How raw window hits become detections.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Grouping {
    /// OpenCV's `groupRectangles`: clusters of similar rectangles with more than
    /// `min_neighbors` members are averaged; `min_neighbors = 0` returns the raw hits.
    OpenCv {
        /// Hits a cluster needs beyond the first (OpenCV's `minNeighbors`, default 3).
        min_neighbors: usize,
        /// Similarity tolerance (OpenCV's `GROUP_EPS = 0.2`).
        eps: f64,
    },
    /// Greedy non-maximum suppression by score: a hit is dropped when it overlaps a kept,
    /// higher-scoring one with intersection-over-union above `iou`.
    Nms {
        /// Overlap threshold in `[0, 1]`.
        iou: f64,
    },
    /// Every hit.
    None,
}

/// Multi-scale scan parameters. `Default` is OpenCV's `detectMultiScale(image)`:
/// `scaleFactor = 1.1`, `minNeighbors = 3`, no minimum or maximum size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetectParams {
    /// Ratio between consecutive scales (> 1).
    pub scale_factor: f64,
    /// Smallest object size searched (both sides); `None` is the classifier's window.
    pub min_size: Option<Size>,
    /// Largest object size searched; `None` is the image size.
    pub max_size: Option<Size>,
    /// Window step.
    pub step: Step,
    /// How hits are grouped.
    pub grouping: Grouping,
}

impl Default for DetectParams {
    fn default() -> Self {
        Self {
            // OpenCV CascadeClassifier::detectMultiScale defaults (objdetect.hpp).
            scale_factor: 1.1,
            min_size: None,
            max_size: None,
            step: Step::OpenCv,
            grouping: Grouping::OpenCv {
                min_neighbors: 3,
                eps: 0.2,
            },
        }
    }
}

impl DetectParams {
    /// Checks every field.
    ///
    /// # Errors
    /// [`DetectError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), DetectError> {
        if !(self.scale_factor > 1.0 && self.scale_factor.is_finite()) {
            return Err(DetectError::InvalidParam {
                name: "scale_factor",
                got: self.scale_factor.to_string(),
                expected: "a finite number > 1",
            });
        }
        if let Step::Fixed(0) = self.step {
            return Err(DetectError::InvalidParam {
                name: "step",
                got: "0".into(),
                expected: "at least 1 pixel",
            });
        }
        if let (Some(a), Some(b)) = (self.min_size, self.max_size)
            && (a.width > b.width || a.height > b.height)
        {
            return Err(DetectError::InvalidParam {
                name: "min_size",
                got: format!("{a} with max_size {b}"),
                expected: "no larger than max_size",
            });
        }
        match self.grouping {
            Grouping::OpenCv { eps, .. } if !(eps >= 0.0 && eps.is_finite()) => {
                Err(DetectError::InvalidParam {
                    name: "grouping.eps",
                    got: eps.to_string(),
                    expected: "a finite number ≥ 0",
                })
            }
            Grouping::Nms { iou } if !(0.0..=1.0).contains(&iou) => {
                Err(DetectError::InvalidParam {
                    name: "grouping.iou",
                    got: iou.to_string(),
                    expected: "a number in [0, 1]",
                })
            }
            _ => Ok(()),
        }
    }
}

/// A detected object in image pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Detection {
    /// The box.
    pub rect: Rect,
    /// For OpenCV grouping: hits in the cluster; otherwise 1.
    pub neighbors: usize,
    /// The classifier's score (cluster maximum after grouping).
    pub score: f64,
}

/// One pyramid level: its scale, size and step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Level {
    /// Scale factor from the level to the image (≥ 1), as the `f32` OpenCV stores.
    pub scale: f32,
    /// Size of the resized image.
    pub size: Size,
    /// Window step in level pixels.
    pub step: usize,
}

/// The pyramid levels OpenCV's `detectMultiScale` visits for an image of `image` size.
#[must_use]
pub fn pyramid_levels(image: Size, window: Size, params: &DetectParams) -> Vec<Level> {
    let mut out = Vec::new();
    if image.width == 0 || image.height == 0 || window.width == 0 || window.height == 0 {
        return out;
    }
    let max = params.max_size.unwrap_or(image);
    let min = params.min_size.unwrap_or_default();
    let mut factor = 1.0f64;
    // The loop ends when the window outgrows the image; the bound guards odd parameters.
    for _ in 0..10_000 {
        let ww = round_f64(window.width as f64 * factor);
        let wh = round_f64(window.height as f64 * factor);
        if ww > max.width as i64
            || wh > max.height as i64
            || ww > image.width as i64
            || wh > image.height as i64
        {
            break;
        }
        if ww >= min.width as i64 && wh >= min.height as i64 {
            let scale = factor as f32;
            let w = round_f32(image.width as f32 / scale).max(0) as usize;
            let h = round_f32(image.height as f32 / scale).max(0) as usize;
            let step = match params.step {
                Step::OpenCv => {
                    if scale >= 2.0 {
                        1
                    } else {
                        2
                    }
                }
                Step::Fixed(n) => n.max(1),
            };
            if w >= window.width && h >= window.height {
                out.push(Level {
                    scale,
                    size: Size::new(w, h),
                    step,
                });
            }
        }
        factor *= params.scale_factor;
    }
    out
}

/// `cvRound` for doubles: round half to even.
fn round_f64(v: f64) -> i64 {
    v.round_ties_even() as i64
}

/// `cvRound` for floats.
fn round_f32(v: f32) -> i64 {
    v.round_ties_even() as i64
}

struct LevelSlot<L> {
    image: Image<u8>,
    resizer: LinearResizer,
    state: L,
}

impl<L: Default> Default for LevelSlot<L> {
    fn default() -> Self {
        Self {
            image: Image::new(0, 0),
            resizer: LinearResizer::new(),
            state: L::default(),
        }
    }
}

/// A sliding-window detector: a classifier plus the per-level buffers it reuses.
pub struct SlidingWindowDetector<C: WindowClassifier> {
    classifier: C,
    levels: Vec<LevelSlot<C::Level>>,
}

impl<C: WindowClassifier> SlidingWindowDetector<C> {
    /// A detector around `classifier`.
    pub fn new(classifier: C) -> Self {
        Self {
            classifier,
            levels: Vec::new(),
        }
    }

    /// The classifier.
    pub fn classifier(&self) -> &C {
        &self.classifier
    }

    /// Raw window hits over the pyramid, in (level, row, column) order, before grouping.
    ///
    /// # Errors
    /// Invalid `params`.
    pub fn detect_raw(
        &mut self,
        image: &ImageView<'_, u8>,
        params: &DetectParams,
    ) -> Result<Vec<Detection>, DetectError> {
        params.validate()?;
        let window = self.classifier.window_size();
        let levels = pyramid_levels(image.size(), window, params);
        if levels.is_empty() {
            return Ok(Vec::new());
        }
        self.classifier.begin_frame(levels[0].size);
        if self.levels.len() < levels.len() {
            self.levels.resize_with(levels.len(), LevelSlot::default);
        }
        let classifier = &self.classifier;
        self.levels[..levels.len()]
            .par_iter_mut()
            .zip(levels.par_iter())
            .for_each(|(slot, lv)| {
                if slot.image.size() != lv.size {
                    slot.image = Image::new(lv.size.width, lv.size.height);
                }
                slot.resizer.resize_exact(image, &mut slot.image.view_mut());
                classifier.prepare(&slot.image.view(), &mut slot.state);
            });
        // Fixed (level, band) tasks; each returns its hits in scan order.
        let mut tasks = Vec::new();
        for (li, lv) in levels.iter().enumerate() {
            let ny = lv.size.height + 1 - window.height;
            for b in 0..ny.div_ceil(BAND_ROWS) {
                tasks.push((li, b * BAND_ROWS, ((b + 1) * BAND_ROWS).min(ny)));
            }
        }
        let slots = &self.levels;
        let hits: Vec<Vec<Detection>> = tasks
            .par_iter()
            .map(|&(li, y0, y1)| {
                let lv = &levels[li];
                let state = &slots[li].state;
                let nx = lv.size.width + 1 - window.width;
                let win_w = round_f32(window.width as f32 * lv.scale) as usize;
                let win_h = round_f32(window.height as f32 * lv.scale) as usize;
                let mut out = Vec::new();
                let first = y0.div_ceil(lv.step) * lv.step;
                for y in (first..y1).step_by(lv.step) {
                    let mut x = 0;
                    while x < nx {
                        match classifier.classify(state, x, y) {
                            Verdict::Accept(score) => out.push(Detection {
                                rect: Rect::new(
                                    round_f32(x as f32 * lv.scale) as usize,
                                    round_f32(y as f32 * lv.scale) as usize,
                                    win_w,
                                    win_h,
                                ),
                                neighbors: 1,
                                score,
                            }),
                            Verdict::Reject => {}
                            Verdict::RejectSkip => x += lv.step,
                        }
                        x += lv.step;
                    }
                }
                out
            })
            .collect();
        Ok(hits.into_iter().flatten().collect())
    }

    /// Detections: the raw hits grouped as `params.grouping` says and clipped to the image.
    ///
    /// # Errors
    /// Invalid `params`.
    pub fn detect(
        &mut self,
        image: &ImageView<'_, u8>,
        params: &DetectParams,
    ) -> Result<Vec<Detection>, DetectError> {
        let raw = self.detect_raw(image, params)?;
        let grouped = match params.grouping {
            Grouping::OpenCv { min_neighbors, eps } => group_rectangles(&raw, min_neighbors, eps),
            Grouping::Nms { iou } => non_max_suppression(&raw, iou),
            Grouping::None => raw,
        };
        let bounds = Rect::of_size(image.size());
        Ok(grouped
            .into_iter()
            .filter_map(|d| {
                bounds
                    .intersect(&d.rect)
                    .filter(|r| r.width > 0 && r.height > 0)
                    .map(|rect| Detection { rect, ..d })
            })
            .collect())
    }
}

/// OpenCV's rectangle similarity: every edge within `eps · (min widths + min heights) / 2`.
#[must_use]
pub fn similar(a: &Rect, b: &Rect, eps: f64) -> bool {
    let delta = eps * (a.width.min(b.width) + a.height.min(b.height)) as f64 * 0.5;
    let d = |p: usize, q: usize| (p as f64 - q as f64).abs() <= delta;
    d(a.x, b.x) && d(a.y, b.y) && d(a.right(), b.right()) && d(a.bottom(), b.bottom())
}

/// Union–find labels of the similarity classes, numbered in order of first appearance (as
/// OpenCV's `partition`).
fn partition(rects: &[Rect], eps: f64) -> (Vec<usize>, usize) {
    let n = rects.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for i in 0..n {
        for j in 0..i {
            if similar(&rects[i], &rects[j], eps) {
                let (ri, rj) = (find(&mut parent, i), find(&mut parent, j));
                if ri != rj {
                    parent[ri.max(rj)] = ri.min(rj);
                }
            }
        }
    }
    let mut label = vec![usize::MAX; n];
    let mut labels = vec![0; n];
    let mut count = 0;
    for (i, l) in labels.iter_mut().enumerate() {
        let r = find(&mut parent, i);
        if label[r] == usize::MAX {
            label[r] = count;
            count += 1;
        }
        *l = label[r];
    }
    (labels, count)
}

/// OpenCV's `groupRectangles(rects, groupThreshold = min_neighbors, eps)`.
///
/// Hits are clustered by [`similar`]; each cluster with more than `min_neighbors` members
/// becomes its average rectangle (coordinates summed in integers, multiplied by the `f32`
/// reciprocal of the count and rounded half to even). A cluster is then dropped when it lies
/// inside another cluster (grown by `eps` of that cluster's size) that has more than
/// `max(3, n)` members, or inside any qualifying cluster if it has fewer than 3 members.
/// `min_neighbors = 0` returns the hits unchanged.
#[must_use]
pub fn group_rectangles(hits: &[Detection], min_neighbors: usize, eps: f64) -> Vec<Detection> {
    if min_neighbors == 0 || hits.is_empty() {
        return hits.to_vec();
    }
    let rects: Vec<Rect> = hits.iter().map(|d| d.rect).collect();
    let (labels, nclasses) = partition(&rects, eps);
    let mut sums = vec![[0usize; 4]; nclasses];
    let mut counts = vec![0usize; nclasses];
    let mut scores = vec![f64::NEG_INFINITY; nclasses];
    for (d, &c) in hits.iter().zip(&labels) {
        let s = &mut sums[c];
        s[0] += d.rect.x;
        s[1] += d.rect.y;
        s[2] += d.rect.width;
        s[3] += d.rect.height;
        counts[c] += 1;
        scores[c] = scores[c].max(d.score);
    }
    let avg: Vec<Rect> = sums
        .iter()
        .zip(&counts)
        .map(|(s, &n)| {
            let k = 1.0f32 / n as f32;
            let r = |v: usize| (v as f32 * k).round_ties_even() as usize;
            Rect::new(r(s[0]), r(s[1]), r(s[2]), r(s[3]))
        })
        .collect();
    let mut out = Vec::new();
    for i in 0..nclasses {
        let (r1, n1) = (avg[i], counts[i]);
        if n1 <= min_neighbors {
            continue;
        }
        let swallowed = (0..nclasses).any(|j| {
            let n2 = counts[j];
            if j == i || n2 <= min_neighbors {
                return false;
            }
            let r2 = avg[j];
            let dx = (r2.width as f64 * eps).round_ties_even() as i64;
            let dy = (r2.height as f64 * eps).round_ties_even() as i64;
            let (x1, y1) = (r1.x as i64, r1.y as i64);
            let (x2, y2) = (r2.x as i64, r2.y as i64);
            x1 >= x2 - dx
                && y1 >= y2 - dy
                && x1 + r1.width as i64 <= x2 + r2.width as i64 + dx
                && y1 + r1.height as i64 <= y2 + r2.height as i64 + dy
                && (n2 > n1.max(3) || n1 < 3)
        });
        if !swallowed {
            out.push(Detection {
                rect: r1,
                neighbors: n1,
                score: scores[i],
            });
        }
    }
    out
}

/// Intersection over union of two rectangles (0 when either is empty).
#[must_use]
pub fn iou(a: &Rect, b: &Rect) -> f64 {
    let inter = a.intersect(b).map_or(0, |r| r.width * r.height) as f64;
    let union = (a.width * a.height + b.width * b.height) as f64 - inter;
    if union > 0.0 { inter / union } else { 0.0 }
}

/// Greedy non-maximum suppression: hits sorted by descending score (ties keep scan order);
/// a hit survives unless it overlaps an already kept one with IoU above `iou_threshold`.
#[must_use]
pub fn non_max_suppression(hits: &[Detection], iou_threshold: f64) -> Vec<Detection> {
    let mut order: Vec<usize> = (0..hits.len()).collect();
    order.sort_by(|&a, &b| hits[b].score.total_cmp(&hits[a].score).then(a.cmp(&b)));
    let mut kept: Vec<Detection> = Vec::new();
    for i in order {
        let d = hits[i];
        if kept.iter().all(|k| iou(&k.rect, &d.rect) <= iou_threshold) {
            kept.push(d);
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    //! Grouping and pyramid rules checked against hand-worked OpenCV behaviour; the scan is
    //! checked with a toy classifier whose hits are known exactly.
    use super::*;

    fn det(x: usize, y: usize, w: usize, h: usize) -> Detection {
        Detection {
            rect: Rect::new(x, y, w, h),
            neighbors: 1,
            score: 0.0,
        }
    }

    #[test]
    fn similarity_uses_min_sizes() {
        // delta = 0.2 · (20 + 20) / 2 = 4.
        let a = Rect::new(0, 0, 20, 20);
        assert!(similar(&a, &Rect::new(4, 4, 20, 20), 0.2));
        assert!(!similar(&a, &Rect::new(5, 0, 20, 20), 0.2));
        assert!(!similar(&a, &Rect::new(0, 0, 25, 20), 0.2));
    }

    #[test]
    fn groups_average_and_threshold() {
        let hits = vec![
            det(10, 10, 20, 20),
            det(11, 10, 20, 20),
            det(12, 11, 21, 21),
            det(10, 12, 20, 20),
            det(200, 200, 20, 20), // alone: dropped with min_neighbors 3
        ];
        let g = group_rectangles(&hits, 3, 0.2);
        assert_eq!(g.len(), 1);
        // x: (10+11+12+10)/4 = 10.75 → 11; y: 43/4 = 10.75 → 11; w: 81/4 = 20.25 → 20.
        assert_eq!(g[0].rect, Rect::new(11, 11, 20, 20));
        assert_eq!(g[0].neighbors, 4);
        assert_eq!(group_rectangles(&hits, 4, 0.2).len(), 0);
        assert_eq!(group_rectangles(&hits, 0, 0.2), hits);
    }

    #[test]
    fn small_cluster_inside_big_strong_one_is_dropped() {
        let mut hits: Vec<Detection> = (0..6).map(|i| det(100 + i % 2, 100, 100, 100)).collect();
        hits.extend((0..2).map(|_| det(130, 130, 30, 30)));
        let g = group_rectangles(&hits, 1, 0.2);
        assert_eq!(g.len(), 1);
        assert_eq!(g[0].neighbors, 6);
    }

    #[test]
    fn pyramid_follows_opencv_scale_rules() {
        let p = DetectParams::default();
        let lv = pyramid_levels(Size::new(100, 80), Size::new(24, 24), &p);
        // Windows round(24·1.1^k) ≤ 80: k = 0..=12 (24·1.1^12 = 75.3; 1.1^13 → 82.8).
        assert_eq!(lv.len(), 13);
        assert_eq!(lv[0].size, Size::new(100, 80));
        assert_eq!(lv[0].step, 2);
        // 1.1^8 = 2.14 ≥ 2: step 1 from there on.
        assert_eq!(lv[7].step, 2);
        assert_eq!(lv[8].step, 1);
        assert_eq!(lv[1].size, Size::new(91, 73));
        let q = DetectParams {
            min_size: Some(Size::new(40, 40)),
            max_size: Some(Size::new(60, 60)),
            ..p
        };
        let lv = pyramid_levels(Size::new(100, 80), Size::new(24, 24), &q);
        // round(24·1.1^k) in [40, 60]: k = 6 (42.5) .. 9 (56.6).
        assert_eq!(lv.len(), 4);
    }

    /// Accepts windows whose top-left pixel is 255.
    struct Toy;
    #[derive(Default)]
    struct ToyLevel(Option<Image<u8>>);
    impl WindowClassifier for Toy {
        type Level = ToyLevel;
        fn window_size(&self) -> Size {
            Size::new(8, 8)
        }
        fn prepare(&self, image: &ImageView<'_, u8>, level: &mut ToyLevel) {
            level.0 = Some(image.to_image());
        }
        fn classify(&self, level: &ToyLevel, x: usize, y: usize) -> Verdict {
            if level.0.as_ref().and_then(|i| i.get(x, y)) == Some(&255) {
                Verdict::Accept(1.0)
            } else {
                Verdict::Reject
            }
        }
    }

    #[test]
    fn scan_visits_even_positions_at_small_scales() {
        let mut img = Image::<u8>::filled(20, 12, 0);
        for (x, y) in [(4, 2), (5, 2), (6, 3), (12, 4)] {
            *img.get_mut(x, y).unwrap() = 255;
        }
        let mut d = SlidingWindowDetector::new(Toy);
        let p = DetectParams {
            max_size: Some(Size::new(8, 8)),
            grouping: Grouping::None,
            ..Default::default()
        };
        let hits = d.detect(&img.view(), &p).unwrap();
        let rects: Vec<_> = hits.iter().map(|h| h.rect).collect();
        assert_eq!(rects, vec![Rect::new(4, 2, 8, 8), Rect::new(12, 4, 8, 8)]);
    }

    #[test]
    fn nms_keeps_best_of_overlapping() {
        let mut a = det(0, 0, 10, 10);
        a.score = 1.0;
        let mut b = det(1, 1, 10, 10);
        b.score = 2.0;
        let mut c = det(50, 50, 10, 10);
        c.score = 0.5;
        let k = non_max_suppression(&[a, b, c], 0.3);
        assert_eq!(k.len(), 2);
        assert_eq!(k[0].rect, b.rect);
        assert!((iou(&a.rect, &b.rect) - 81.0 / 119.0).abs() < 1e-12);
    }

    #[test]
    fn invalid_params_are_named() {
        let p = DetectParams {
            scale_factor: 1.0,
            ..Default::default()
        };
        assert!(matches!(
            p.validate(),
            Err(DetectError::InvalidParam {
                name: "scale_factor",
                ..
            })
        ));
        let p = DetectParams {
            step: Step::Fixed(0),
            ..Default::default()
        };
        assert!(p.validate().is_err());
    }
}
