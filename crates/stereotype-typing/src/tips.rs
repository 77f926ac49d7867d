//! Stage 4a: fingertips in 3D from a rectified pair.
//!
//! Over the keyboard the background is keys (dark caps, or white paper with dark legends) and
//! the hands are skin, so a chroma score `2R − G − B` separates them (a hand is never grey).
//! In each column of the keyboard's footprint the first skin pixel from the far edge gives the
//! hands' upper contour `y_top(x)`; fingertips are its prominent local minima.
//!
//! **Why the tip point triangulates exactly.** At a local minimum of `y_top` the silhouette is
//! tangent to an image row, i.e. to an epipolar line of the rectified pair: the point is a
//! *frontier point*, the same surface point in both views (where the epipolar plane touches the
//! fingertip). Its disparity comes from matching the silhouette patch around the tip along the
//! row (SSD on the skin score, parabola sub-pixel) inside the band of disparities the keyboard
//! plane allows. A neighbour nearer the camera (the hand beside a thumb) moves farther between
//! the views than the tip and enters one side of the right view's window; with
//! [`TipParams::occlusion_ratio`] set, when one half of the patch matches much worse than the
//! other, the clean half alone gives the disparity. The fingertip is a sphere of radius `r`
//! (measured from the silhouette width), so its centre is the frontier point moved by `r`
//! against the epipolar plane's normal, and the pad is `r` below the centre.

// `!(x > t)` is deliberate throughout: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Point3, Vector3};
use stereotype_core::{Image, Rect, Rgb8};
use stereotype_layout::Layout;

use crate::TypingError;
use crate::rectify::StereoGeometry;
use crate::register::KeyboardPose;

/// Parameters of [`TipDetector`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TipParams {
    /// Skin when `2R − G − B` exceeds this (default 40: grey keys and paper give |·| < 15,
    /// skin under any white light 100 or more).
    pub chroma_threshold: i32,
    /// Typical finger width (mm), the scale of the contour analysis (default 16).
    pub finger_width_mm: f64,
    /// A tip must stand this far above the contour on both sides (mm, default 5).
    pub prominence_mm: f64,
    /// A tip that stands `prominence_mm` above the contour on one side needs only this much
    /// (mm, default 1) on the other, where it meets a touching neighbour's outline. A finger
    /// that curls to press a key nearer the typist sits lower in the image than the finger
    /// beside it, and where the two touch the contour dips only by the crease between them:
    /// without these *shoulder* tips the left middle finger pressing `c` was lost in most
    /// simulated pangrams (docs/bench/2026-12-13-typing.md). A value ≥ `prominence_mm`
    /// keeps only free-standing tips.
    pub shoulder_mm: f64,
    /// Margin around the layout's keys that still counts as keyboard (mm, default 3).
    pub margin_mm: f64,
    /// Heights searched above the key tops (mm): the disparity band.
    pub height_range_mm: [f64; 2],
    /// Fingertip radius used when the silhouette width cannot be measured (mm, default 7.5).
    pub default_radius_mm: f64,
    /// Whether the skin score is smoothed (3×3 box) before the contour and the tip disparity
    /// are taken from it (default: when the camera is noisy, see [`ScoreSmoothing::Auto`]).
    pub smoothing: ScoreSmoothing,
    /// When the best SSD of one half of a tip's silhouette patch exceeds the other half's by
    /// this factor, the cleaner half alone gives the disparity if it is the smaller: a
    /// neighbour nearer the camera than the tip shifts farther between the views and enters
    /// one side of the right view's window (module docs). Default 3 (the best of 2, 3, 4 on
    /// the simulated clips): it takes the right hand out of the right thumb's match, its
    /// height error 5–8 → 1–3 mm; it goes with thumbs that learn no floor
    /// ([`crate::adapt::AdaptParams::learn_thumbs`]; docs/bench/2026-12-13-typing.md).
    /// `f64::INFINITY` matches the whole patch always.
    pub occlusion_ratio: f64,
}

/// When [`TipDetector`] smooths the skin score.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ScoreSmoothing {
    /// Never: the sharpest contour (a clean camera).
    Off,
    /// Always.
    On,
    /// When the image noise (of the luma `(R + 2G + B) / 4`, standard deviation in grey
    /// levels), measured on every frame and averaged over frames, exceeds `noise_above`
    /// (switched off again 0.2 below it). The default 3.8 lies between the simulator's clean
    /// cameras (2.6–3.7, texture included) and its dim-light and noisy-webcam ones (3.9–5.2).
    /// Per-pixel noise makes the contour's first skin pixel jump between rows and the
    /// silhouette patches disagree; the 3×3 mean cuts it threefold, at the price of a softer
    /// outline, which on a clean image moves tips and thumbs (measured: it loses presses on
    /// low-noise clips, see docs/bench/2026-12-13-typing.md).
    Auto {
        /// Threshold, grey levels (σ).
        noise_above: f64,
    },
}

impl Default for TipParams {
    fn default() -> Self {
        Self {
            chroma_threshold: 40,
            finger_width_mm: 16.0,
            prominence_mm: 5.0,
            shoulder_mm: 1.0,
            margin_mm: 3.0,
            height_range_mm: [-30.0, 150.0],
            default_radius_mm: 7.5,
            smoothing: ScoreSmoothing::Auto { noise_above: 3.8 },
            occlusion_ratio: 3.0,
        }
    }
}

impl TipParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`TypingError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), TypingError> {
        let bad = |name, got: f64, expected| {
            Err(TypingError::InvalidParam {
                name,
                got: got.to_string(),
                expected,
            })
        };
        if !(0..=400).contains(&self.chroma_threshold) {
            return bad(
                "chroma_threshold",
                f64::from(self.chroma_threshold),
                "0..=400",
            );
        }
        if !(self.finger_width_mm > 4.0 && self.finger_width_mm < 40.0) {
            return bad("finger_width_mm", self.finger_width_mm, "4 < value < 40 mm");
        }
        if !(self.prominence_mm > 0.0 && self.prominence_mm < 50.0) {
            return bad("prominence_mm", self.prominence_mm, "0 < value < 50 mm");
        }
        if !(self.shoulder_mm > 0.0 && self.shoulder_mm.is_finite()) {
            return bad("shoulder_mm", self.shoulder_mm, "a finite value > 0 mm");
        }
        if !(self.margin_mm >= 0.0 && self.margin_mm < 100.0) {
            return bad("margin_mm", self.margin_mm, "0 ≤ value < 100 mm");
        }
        let [lo, hi] = self.height_range_mm;
        if !(lo < 0.0 && hi > 0.0 && hi < 500.0 && lo > -100.0) {
            return bad("height_range_mm", lo, "−100 < low < 0 < high < 500 mm");
        }
        if !(self.default_radius_mm > 2.0 && self.default_radius_mm < 20.0) {
            return bad(
                "default_radius_mm",
                self.default_radius_mm,
                "2 < value < 20 mm",
            );
        }
        if !(self.occlusion_ratio >= 1.0) {
            return bad(
                "occlusion_ratio",
                self.occlusion_ratio,
                "a value ≥ 1 (infinite: never split the patch)",
            );
        }
        if let ScoreSmoothing::Auto { noise_above } = self.smoothing
            && !(noise_above > 0.0 && noise_above < 100.0)
        {
            return bad(
                "smoothing.noise_above",
                noise_above,
                "0 < value < 100 grey levels",
            );
        }
        Ok(())
    }
}

/// One fingertip found in a frame (no identity yet).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tip {
    /// Tip point in the rectified left image (full-image pixels).
    pub left_px: [f64; 2],
    /// Its disparity (px).
    pub disparity: f64,
    /// Fingertip radius (mm), measured from the silhouette width.
    pub radius_mm: f64,
    /// Centre of the fingertip, rectified left camera frame (mm).
    pub center: Point3<f64>,
    /// The frontier point the pair triangulated (top of the tip), camera frame (mm).
    pub frontier: Point3<f64>,
    /// Layout position `(u, v)` of the centre (mm).
    pub pos_mm: [f64; 2],
    /// Height of the pad above the key tops (mm, + up).
    pub height_mm: f64,
}

impl Tip {
    /// Re-derives centre, position and pad height for fingertip radius `r` (mm).
    pub fn set_radius(&mut self, r: f64, pose: &KeyboardPose) {
        let f = self.frontier;
        // The epipolar plane through the baseline (x axis) and the frontier point; its normal
        // points up in the image.
        let n_epi = Vector3::new(0.0, -f.z, f.y).normalize();
        self.radius_mm = r;
        self.center = Point3::from(f.coords - n_epi * r);
        let [u, v, hc] = pose.to_keyboard(&self.center);
        self.pos_mm = [u, v];
        self.height_mm = hc - r;
    }
}

/// Finds fingertips in rectified ROI pairs; owns its buffers (no allocation per frame once the
/// ROI is fixed).
#[derive(Clone, Debug)]
pub struct TipDetector {
    params: TipParams,
    score_l: Image<u8>,
    score_r: Image<u8>,
    /// The smoothed scores (used while `smooth` is on) and the chroma scratch behind them.
    smooth_l: Image<u8>,
    smooth_r: Image<u8>,
    chroma: Vec<i16>,
    colsum: Vec<i16>,
    /// Image noise averaged over frames, and whether smoothing is on.
    gate: NoiseGate,
    smooth: bool,
    span: Vec<(usize, usize)>,
    ytop: Vec<f64>,
    /// The contour columns [`contour_minima`] found this frame.
    minima: Vec<usize>,
    tips: Vec<Tip>,
    /// Patch costs per disparity, reused by every tip ([`patch_disparity`]).
    costs: Vec<(isize, [f64; 3])>,
    px_per_mm: f64,
}

const SCORE_CAP: i32 = 60;

/// The [`ScoreSmoothing::Auto`] decision: the per-frame noise averaged over frames
/// (exponentially, weight 0.2 for the newest), on above the threshold, off 0.2 below it, so a
/// camera near the threshold does not flip between frames.
#[derive(Clone, Copy, Debug, Default)]
struct NoiseGate {
    avg: Option<f64>,
    on: bool,
}

impl NoiseGate {
    fn update(&mut self, now: f64, above: f64) -> bool {
        let avg = self.avg.map_or(now, |a| a + 0.2 * (now - a));
        self.avg = Some(avg);
        self.on = if self.on {
            avg > above - 0.2
        } else {
            avg > above
        };
        self.on
    }
}

/// Noise of `img`'s luma `(R + 2G + B) / 4` in grey levels (σ): the median absolute difference
/// of horizontally adjacent luma values (every second row and pixel pair), which a textured but
/// mostly flat scene — key caps, paper — leaves to the sensor, scaled to a standard deviation
/// (`MAD / (0.6745·√2)`).
fn luma_noise(img: &Image<Rgb8>) -> f64 {
    // Luma as R + 2G + B: four times the grey level.
    let luma = |p: Rgb8| i32::from(p[0]) + 2 * i32::from(p[1]) + i32::from(p[2]);
    let mut hist = [0u32; 1024];
    let mut n = 0u32;
    for y in (0..img.height()).step_by(2) {
        for pair in img.row(y).chunks_exact(2) {
            hist[(luma(pair[0]) - luma(pair[1])).unsigned_abs().min(1023) as usize] += 1;
            n += 1;
        }
    }
    let mut acc = 0;
    let med = hist
        .iter()
        .position(|&c| {
            acc += c;
            acc * 2 >= n
        })
        .unwrap_or(0);
    med as f64 / 4.0 / (0.6745 * std::f64::consts::SQRT_2)
}

/// [`skin_score`] of the 3×3 mean chroma (edges replicated).
fn smoothed_skin_score(
    img: &Image<Rgb8>,
    out: &mut Image<u8>,
    threshold: i32,
    chroma: &mut Vec<i16>,
    colsum: &mut Vec<i16>,
) {
    let (w, h) = (img.width(), img.height());
    if out.width() != w || out.height() != h {
        *out = Image::new(w, h);
    }
    if w == 0 || h == 0 {
        return;
    }
    chroma.clear();
    for y in 0..h {
        chroma.extend(
            img.row(y)
                .iter()
                .map(|p| 2 * i16::from(p[0]) - i16::from(p[1]) - i16::from(p[2])),
        );
    }
    colsum.resize(w, 0);
    for y in 0..h {
        let rows = [y.saturating_sub(1), y, (y + 1).min(h - 1)].map(|r| &chroma[r * w..][..w]);
        // |chroma| ≤ 510, so three of them fit i16, and nine in i32 below.
        for (x, c) in colsum.iter_mut().enumerate() {
            *c = rows[0][x] + rows[1][x] + rows[2][x];
        }
        for (x, o) in out.row_mut(y).iter_mut().enumerate() {
            let s = i32::from(colsum[x.saturating_sub(1)])
                + i32::from(colsum[x])
                + i32::from(colsum[(x + 1).min(w - 1)]);
            *o = (s / 9 - threshold).clamp(0, SCORE_CAP) as u8;
        }
    }
}

fn skin_score(img: &Image<Rgb8>, out: &mut Image<u8>, threshold: i32) {
    if out.width() != img.width() || out.height() != img.height() {
        *out = Image::new(img.width(), img.height());
    }
    for y in 0..img.height() {
        for (o, p) in out.row_mut(y).iter_mut().zip(img.row(y)) {
            let s = 2 * i32::from(p[0]) - i32::from(p[1]) - i32::from(p[2]) - threshold;
            *o = s.clamp(0, SCORE_CAP) as u8;
        }
    }
}

/// The fingertip columns of the hands' upper contour `ytop` (sub-pixel rows per column, NaN
/// where there is no skin; `span` the footprint's rows per column), appended to `out` (cleared
/// first).
///
/// A tip is a local minimum of `ytop` within `w` columns each side that stands `prom` pixels
/// above the contour on both sides: walking away from it, the contour must drop that far (or
/// end) before it comes back above the tip. Where two fingers touch, the lower one's top meets
/// the taller one's side with no background between them, and the contour drops only by the
/// crease between the two outlines; such a *shoulder* tip is kept when that drop is at least
/// `shoulder` pixels and the other side drops the full `prom` (`shoulder ≥ prom` keeps
/// only free-standing tips). A contour that starts at the footprint's far edge is something
/// entering from beyond the keyboard (an arm, the desk), not a fingertip.
fn contour_minima(
    ytop: &[f64],
    span: &[(usize, usize)],
    w: usize,
    prom: f64,
    shoulder: f64,
    out: &mut Vec<usize>,
) {
    out.clear();
    let n = ytop.len();
    // How far the contour drops (rises in y) walking along `range` before it comes back above
    // `y`; infinite where it ends.
    let side = |y: f64, range: &mut dyn Iterator<Item = usize>| {
        let mut rise: f64 = 0.0;
        for j in range {
            let v = ytop[j];
            if !v.is_finite() {
                return f64::INFINITY;
            }
            if v < y {
                break;
            }
            rise = rise.max(v - y);
        }
        rise
    };
    let mut i = 0;
    while i < n {
        let y = ytop[i];
        if !y.is_finite() {
            i += 1;
            continue;
        }
        let lo = i.saturating_sub(w);
        let hi = (i + w).min(n - 1);
        let is_min = (lo..i).all(|j| !(ytop[j] <= y)) && (i + 1..=hi).all(|j| !(ytop[j] < y));
        if !is_min {
            i += 1;
            continue;
        }
        let reach = 4 * w;
        let left = side(y, &mut (i.saturating_sub(reach)..i).rev());
        let right = side(y, &mut (i + 1..(i + reach).min(n)));
        let (low, high) = (left.min(right), left.max(right));
        let at_edge = y < span[i].0 as f64 + 1.5;
        if !at_edge && high >= prom && low >= prom.min(shoulder) {
            out.push(i);
        }
        i += w;
    }
}

/// The silhouette patch a tip's disparity is matched with (ROI pixels, inclusive): columns
/// `x0..=x1` around the tip's column `cx`, rows `y0..=y1` from just above the tip down.
#[derive(Clone, Copy, Debug)]
struct Patch {
    x0: isize,
    x1: isize,
    cx: isize,
    y0: isize,
    y1: isize,
}

/// The disparity (sub-pixel) that best matches `patch` of the left score image in the right
/// one, searched over the integer disparities `d_range` (inclusive); `None` when the best is at
/// either end of the range or the patch leaves the image. `costs` is scratch, reused across
/// calls so that no tip allocates.
///
/// The SSD is summed over each half of the patch (the tip's column in both) as well as over the
/// whole. When one half's best cost is more than `occlusion_ratio` times the other's and the
/// cleaner half reads a smaller disparity, that half alone decides: a neighbour nearer the
/// camera than the tip (the hand beside a thumb, a raised finger) shifts farther between the
/// views than the tip does and enters that side of the right view's window, which pulls the
/// whole patch's match toward the neighbour's (larger) disparity — the right thumb on the space
/// bar, beside the right hand's index finger, read 5–8 mm high on every simulated scenario with
/// keys, 1–3 mm with the split (docs/bench/2026-12-13-typing.md).
fn patch_disparity(
    left: &Image<u8>,
    right: &Image<u8>,
    patch: Patch,
    d_range: (isize, isize),
    occlusion_ratio: f64,
    costs: &mut Vec<(isize, [f64; 3])>,
) -> Option<f64> {
    let Patch { x0, x1, cx, y0, y1 } = patch;
    let (w, h) = (left.width() as isize, left.height() as isize);
    if x0 < 0 || x1 >= w || y0 < 0 || y1 >= h || right.width() != left.width() {
        return None;
    }
    // Costs per disparity: [left half, right half, whole].
    let ssd = |d: isize| -> Option<[f64; 3]> {
        if x0 - d < 0 || x1 - d >= w {
            return None;
        }
        let mut s = [0.0; 3];
        for yy in y0..=y1 {
            let rl = left.row(yy as usize);
            let rr = right.row(yy as usize);
            for xx in x0..=x1 {
                let e = f64::from(rl[xx as usize]) - f64::from(rr[(xx - d) as usize]);
                let e = e * e;
                if xx <= cx {
                    s[0] += e;
                }
                if xx >= cx {
                    s[1] += e;
                }
                s[2] += e;
            }
        }
        Some(s)
    };
    costs.clear();
    costs.extend((d_range.0..=d_range.1).filter_map(|d| ssd(d).map(|c| (d, c))));
    let costs = &*costs;
    // Sub-pixel minimum of cost `k`, and the cost there; `None` at the range's ends.
    let best = |k: usize| -> Option<(f64, f64)> {
        let (bi, &(bd, bc)) = costs
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.1[k].total_cmp(&b.1.1[k]))?;
        if bi == 0 || bi + 1 >= costs.len() {
            return None;
        }
        let (cm, cp) = (costs[bi - 1].1[k], costs[bi + 1].1[k]);
        let den = cm - 2.0 * bc[k] + cp;
        let frac = if den > 1e-9 {
            (cm - cp) / (2.0 * den)
        } else {
            0.0
        };
        Some((bd as f64 + frac, bc[k]))
    };
    let whole = best(2).map(|b| b.0);
    if occlusion_ratio.is_infinite() {
        return whole;
    }
    let half = match (best(0), best(1)) {
        (Some(l), Some(r)) if r.1 > occlusion_ratio * l.1 => Some(l.0),
        (Some(l), Some(r)) if l.1 > occlusion_ratio * r.1 => Some(r.0),
        _ => None,
    };
    match (whole, half) {
        // A nearer neighbour pulls the match up; a half that reads higher than the whole is
        // the other case, a touching neighbour at the tip's own depth (a shoulder tip), where
        // the whole patch is the better estimate.
        (Some(w), Some(h)) if h > w => Some(w),
        (_, Some(h)) => Some(h),
        (w, None) => w,
    }
}

impl TipDetector {
    /// A detector for `layout` seen at `pose`, working on the rectified region `roi`.
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn new(params: TipParams) -> Result<Self, TypingError> {
        params.validate()?;
        Ok(Self {
            params,
            score_l: Image::new(0, 0),
            score_r: Image::new(0, 0),
            smooth_l: Image::new(0, 0),
            smooth_r: Image::new(0, 0),
            chroma: Vec::new(),
            colsum: Vec::new(),
            gate: NoiseGate::default(),
            smooth: false,
            span: Vec::new(),
            ytop: Vec::new(),
            minima: Vec::new(),
            costs: Vec::new(),
            tips: Vec::new(),
            px_per_mm: 1.0,
        })
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &TipParams {
        &self.params
    }

    /// The keyboard's footprint per ROI column: the rows `[y0, y1)` (ROI coordinates) between
    /// the far and near edges of the layout (plus margin) on the key-top plane.
    fn footprint(
        &mut self,
        geometry: &StereoGeometry,
        pose: &KeyboardPose,
        layout: &Layout,
        roi: Rect,
    ) {
        let b = layout.bounds();
        let m = self.params.margin_mm;
        let corners = [
            (b.u - m, b.v - m),
            (b.u + b.w + m, b.v - m),
            (b.u + b.w + m, b.v + b.h + m),
            (b.u - m, b.v + b.h + m),
        ];
        let px: Vec<(f64, f64)> = corners
            .iter()
            .filter_map(|&(u, v)| geometry.project(&pose.to_camera(u, v, 0.0)))
            .map(|(x, y, _)| (x - roi.x as f64, y - roi.y as f64))
            .collect();
        let centre = pose.to_camera(b.u + b.w / 2.0, b.v + b.h / 2.0, 0.0);
        self.px_per_mm = geometry.f / centre.z.max(1.0);
        self.span.clear();
        self.span.resize(roi.width, (0, 0));
        if px.len() < 4 {
            return;
        }
        for (x, s) in self.span.iter_mut().enumerate() {
            let xf = x as f64;
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for i in 0..4 {
                let (a, c) = (px[i], px[(i + 1) % 4]);
                if (a.0 - xf) * (c.0 - xf) <= 0.0 && (a.0 - c.0).abs() > 1e-9 {
                    let t = (xf - a.0) / (c.0 - a.0);
                    let y = a.1 + t * (c.1 - a.1);
                    lo = lo.min(y);
                    hi = hi.max(y);
                }
            }
            if lo.is_finite() {
                let y0 = lo.max(0.0).ceil() as usize;
                let y1 = (hi.min(roi.height as f64).floor().max(0.0) as usize).min(roi.height);
                *s = (y0.min(y1), y1);
            }
        }
    }

    /// Finds the hands' upper contour in the left view (sub-pixel rows, NaN = no skin).
    fn trace_contour(&mut self) {
        let sc = if self.smooth {
            &self.smooth_l
        } else {
            &self.score_l
        };
        self.ytop.clear();
        for (x, &(y0, y1)) in self.span.iter().enumerate() {
            let mut found = f64::NAN;
            let mut y = y0;
            while y + 2 < y1 {
                if sc.row(y)[x] > 0 && sc.row(y + 1)[x] > 0 && sc.row(y + 2)[x] > 0 {
                    // Sub-pixel: where the score rises through half its cap.
                    let below = f64::from(sc.row(y + 1)[x]);
                    let at = f64::from(sc.row(y)[x]);
                    let above = if y > 0 {
                        f64::from(sc.row(y - 1)[x])
                    } else {
                        0.0
                    };
                    let half = f64::from(SCORE_CAP) / 2.0;
                    found = if at >= half && above < half {
                        y as f64 - (at - half) / (at - above).max(1e-9)
                    } else if at < half && below >= half {
                        y as f64 + (half - at) / (below - at).max(1e-9)
                    } else {
                        y as f64
                    };
                    break;
                }
                y += 1;
            }
            self.ytop.push(found);
        }
    }

    /// Detects the fingertips of one rectified ROI pair (`left`/`right` cover `roi` of the
    /// rectified images).
    pub fn detect(
        &mut self,
        left: &Image<Rgb8>,
        right: &Image<Rgb8>,
        roi: Rect,
        geometry: &StereoGeometry,
        pose: &KeyboardPose,
        layout: &Layout,
    ) -> &[Tip] {
        let p = self.params;
        skin_score(left, &mut self.score_l, p.chroma_threshold);
        skin_score(right, &mut self.score_r, p.chroma_threshold);
        self.smooth = match p.smoothing {
            ScoreSmoothing::Off => false,
            ScoreSmoothing::On => true,
            ScoreSmoothing::Auto { noise_above } => self.gate.update(luma_noise(left), noise_above),
        };
        if self.smooth {
            for (img, out) in [(left, &mut self.smooth_l), (right, &mut self.smooth_r)] {
                smoothed_skin_score(
                    img,
                    out,
                    p.chroma_threshold,
                    &mut self.chroma,
                    &mut self.colsum,
                );
            }
        }
        self.footprint(geometry, pose, layout, roi);
        self.trace_contour();
        self.tips.clear();
        let w = ((p.finger_width_mm * 0.4 * self.px_per_mm).round() as usize).max(2);
        let mut minima = std::mem::take(&mut self.minima);
        let mut costs = std::mem::take(&mut self.costs);
        contour_minima(
            &self.ytop,
            &self.span,
            w,
            p.prominence_mm * self.px_per_mm,
            p.shoulder_mm * self.px_per_mm,
            &mut minima,
        );
        for &i in &minima {
            if let Some(t) = self.tip_at(i, roi, geometry, pose, &mut costs) {
                self.tips.push(t);
            }
        }
        self.minima = minima;
        self.costs = costs;
        &self.tips
    }

    /// The hands' upper contour of the last [`Self::detect`]: per column of its region of
    /// interest (the first at the ROI's left edge), the first skin row in the left view
    /// (sub-pixel, ROI rows), NaN where the column has none over the keyboard.
    #[must_use]
    pub fn contour(&self) -> &[f64] {
        &self.ytop
    }

    fn tip_at(
        &self,
        i: usize,
        roi: Rect,
        geometry: &StereoGeometry,
        pose: &KeyboardPose,
        costs: &mut Vec<(isize, [f64; 3])>,
    ) -> Option<Tip> {
        let p = self.params;
        let n = self.ytop.len();
        let k = 3usize;
        let y = self.ytop[i];
        let xs = if i >= k && i + k < n {
            let (a, c) = (self.ytop[i - k], self.ytop[i + k]);
            let den = a - 2.0 * y + c;
            if a.is_finite() && c.is_finite() && den > 1e-6 {
                (i as f64 + k as f64 * (a - c) / (2.0 * den)).clamp(i as f64 - 1.0, i as f64 + 1.0)
            } else {
                i as f64
            }
        } else {
            i as f64
        };
        let (xf, yf) = (xs + roi.x as f64, y + roi.y as f64);
        // Disparity band from the key-top plane at this pixel.
        let ray = geometry.ray(xf, yf);
        let up = pose.up();
        let o = pose.cam_from_keyboard.translation;
        let band = |h: f64| {
            let den = up.dot(&ray);
            let t = (up.dot(&o) + h) / den;
            (den.abs() > 1e-9 && t > 0.0)
                .then(|| geometry.project(&Point3::from(ray * t)).map(|q| q.2))?
        };
        let (d_lo, d_hi) = match (band(p.height_range_mm[0]), band(p.height_range_mm[1])) {
            (Some(a), Some(b)) => (a.min(b), a.max(b)),
            _ => return None,
        };
        // Silhouette patch: half a finger wide each side, from just above the tip down.
        let pw = ((p.finger_width_mm * 0.6 * self.px_per_mm).round() as isize).max(3);
        let ph = ((p.finger_width_mm * 0.7 * self.px_per_mm).round() as isize).max(3);
        let (cx, cy) = (i as isize, y.round() as isize);
        let (rw, rh) = (roi.width as isize, roi.height as isize);
        let y0 = (cy - 3).max(0);
        let y1 = (cy + ph).min(rh - 1);
        let x0 = cx - pw;
        let x1 = cx + pw;
        if x0 < 0 || x1 >= rw || y1 <= y0 {
            return None;
        }
        let (matched_l, matched_r) = if self.smooth {
            (&self.smooth_l, &self.smooth_r)
        } else {
            (&self.score_l, &self.score_r)
        };
        let d = patch_disparity(
            matched_l,
            matched_r,
            Patch { x0, x1, cx, y0, y1 },
            (d_lo.floor() as isize, d_hi.ceil() as isize),
            p.occlusion_ratio,
            costs,
        )?;
        let frontier = geometry.point(xf, yf, d)?;
        // Radius from the silhouette width well below the tip (the finger's cylinder).
        let r_guess = p.default_radius_mm;
        let row = (y + 1.6 * r_guess * self.px_per_mm).round() as usize;
        let radius = if row < roi.height {
            let sr = self.score_l.row(row);
            let half = SCORE_CAP as u8 / 2;
            let (mut a, mut b) = (i, i);
            while a > 0 && sr[a - 1] >= half {
                a -= 1;
            }
            while b + 1 < sr.len() && sr[b + 1] >= half {
                b += 1;
            }
            let w_mm = (b + 1 - a) as f64 * frontier.z / geometry.f;
            if sr[i] >= half && w_mm > 8.0 && w_mm < 22.0 {
                w_mm / 2.0
            } else {
                r_guess
            }
        } else {
            r_guess
        };
        // The epipolar plane through the baseline (x axis) and the frontier point; its normal
        // points up in the image.
        let mut t = Tip {
            left_px: [xf, yf],
            disparity: d,
            radius_mm: radius,
            center: frontier,
            frontier,
            pos_mm: [0.0, 0.0],
            height_mm: 0.0,
        };
        t.set_radius(radius, pose);
        Some(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    /// A flat grey image with Gaussian grey noise `sigma` (the same on all three channels, so
    /// the luma carries all of it), rounded to 8 bits.
    fn noisy_grey(w: usize, h: usize, sigma: f64, seed: u64) -> Image<Rgb8> {
        let mut g = stereotype_testkit::rng(seed);
        Image::from_fn(w, h, |_, _| {
            // Box–Muller.
            let (u1, u2): (f64, f64) = (g.random_range(1e-12..1.0), g.random());
            let n = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            let v = (128.0 + sigma * n).round().clamp(0.0, 255.0) as u8;
            [v, v, v]
        })
    }

    /// The upper contour of fingers seen from above, one pixel per mm: each finger a round
    /// cap `(centre column, top row, radius)` over a palm whose edge lies at row 60.
    fn fingers_contour(fingers: &[(f64, f64, f64)]) -> Vec<f64> {
        (0..90)
            .map(|x| {
                let x = f64::from(x);
                fingers
                    .iter()
                    .filter(|&&(c, _, r)| (x - c).abs() <= r)
                    .map(|&(c, top, r)| top + r - (r * r - (x - c) * (x - c)).sqrt())
                    .fold(60.0, f64::min)
            })
            .collect()
    }

    fn minima(ytop: &[f64], shoulder: f64) -> Vec<usize> {
        let span = vec![(0, 80); ytop.len()];
        let mut out = vec![99];
        // The detector's scale at one pixel per mm: w = 0.4 finger widths, 5 mm prominence.
        contour_minima(ytop, &span, 6, 5.0, shoulder, &mut out);
        out
    }

    #[test]
    fn a_finger_curled_beside_a_touching_neighbour_is_a_shoulder_tip() {
        // Two free-standing fingers (the palm's edge between them): both tips, shoulders or not.
        let apart = fingers_contour(&[(20.0, 10.0, 8.0), (45.0, 18.0, 8.0)]);
        assert_eq!(minima(&apart, 1.0), [20, 45]);
        assert_eq!(minima(&apart, 5.0), [20, 45]);
        // Touching (centres 15 mm apart, radius 8): the curled finger's cap meets the taller
        // one's at row 18, and walking from its top (row 18, column 45) toward the taller
        // finger the contour dips only to row 18 + 8 − √(8² − 6²) = 20.7 before climbing the
        // taller cap: a 2.7 mm crease.
        let touching = fingers_contour(&[(30.0, 10.0, 8.0), (45.0, 18.0, 8.0)]);
        assert_eq!(minima(&touching, 1.0), [30, 45]);
        assert_eq!(minima(&touching, 2.5), [30, 45]);
        assert_eq!(
            minima(&touching, 3.0),
            [30],
            "a crease of 2.7 mm is below 3"
        );
        assert_eq!(
            minima(&touching, 5.0),
            [30],
            "no shoulders: free-standing tips only"
        );
        // Overlapping further (centres 12 mm apart) the crease is 0.6 mm, a bump on the taller
        // finger's side rather than a finger of its own.
        let merged = fingers_contour(&[(30.0, 10.0, 8.0), (42.0, 18.0, 8.0)]);
        assert_eq!(minima(&merged, 1.0), [30]);
    }

    /// Skin score images of a fingertip (a disc of radius 10 px on a finger as wide, its top at
    /// row 20) at disparity `d_tip`, and optionally a nearer hand (everything right of column
    /// `edge` in the left view, from row 10 down) at disparity `d_hand`; 4×4 supersampled edges.
    fn tip_scene(d_tip: f64, hand: Option<(f64, f64)>) -> [Image<u8>; 2] {
        let (cx, cy, r) = (60.0, 30.0, 10.0);
        [0.0, 1.0].map(|view: f64| {
            Image::from_fn(140, 60, |x, y| {
                let mut n = 0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let px = x as f64 + (f64::from(sx) + 0.5) / 4.0;
                        let py = y as f64 + (f64::from(sy) + 0.5) / 4.0;
                        let tx = px + view * d_tip - cx;
                        let tip = tx.hypot(py - cy) < r || (tx.abs() < r && py > cy);
                        let near = hand.is_some_and(|(edge, d)| px + view * d > edge && py > 10.0);
                        n += u8::from(tip || near);
                    }
                }
                (u16::from(n) * u16::from(SCORE_CAP as u8) / 16) as u8
            })
        })
    }

    fn tip_patch() -> Patch {
        // The detector's patch at 1.35 px/mm: ±13 columns, from 3 rows above the tip to 15 below.
        Patch {
            x0: 47,
            x1: 73,
            cx: 60,
            y0: 17,
            y1: 35,
        }
    }

    #[test]
    fn a_nearer_neighbour_on_one_side_does_not_pull_the_tip_disparity() {
        // The parabola through three SSD samples of anti-aliased edges is exact to well under
        // 0.1 px; a clean tip gives its disparity whether or not the patch may be split.
        let d_tip = 20.3;
        let [l, r] = tip_scene(d_tip, None);
        for ratio in [1.0, 3.0, f64::INFINITY] {
            let d = patch_disparity(&l, &r, tip_patch(), (5, 40), ratio, &mut Vec::new()).unwrap();
            assert!((d - d_tip).abs() < 0.1, "clean tip, ratio {ratio}: {d}");
        }
        // The hand starts 16 columns right of the tip's centre in the left view, outside the
        // patch; 7 px nearer in disparity, it covers the right view's window from 9 columns
        // right of the tip. The whole patch follows it by 0.3 px (≈ 2.5 mm of height at
        // 450 mm); the clean left half keeps the tip's disparity.
        let [l, r] = tip_scene(d_tip, Some((76.0, d_tip + 7.0)));
        let whole =
            patch_disparity(&l, &r, tip_patch(), (5, 40), f64::INFINITY, &mut Vec::new()).unwrap();
        assert!(whole - d_tip > 0.2, "the whole patch is pulled: {whole}");
        let split = patch_disparity(&l, &r, tip_patch(), (5, 40), 3.0, &mut Vec::new()).unwrap();
        assert!((split - d_tip).abs() < 0.1, "split patch: {split}");
    }

    #[test]
    fn occlusion_ratio_must_be_at_least_one() {
        for bad in [0.5, -1.0, f64::NAN] {
            let p = TipParams {
                occlusion_ratio: bad,
                ..TipParams::default()
            };
            assert!(p.validate().is_err(), "{bad}");
        }
        let off = TipParams {
            occlusion_ratio: f64::INFINITY,
            ..TipParams::default()
        };
        assert!(off.validate().is_ok());
    }

    #[test]
    fn shoulder_must_be_positive() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let p = TipParams {
                shoulder_mm: bad,
                ..TipParams::default()
            };
            assert!(p.validate().is_err(), "{bad}");
        }
    }

    #[test]
    fn luma_noise_reads_the_sensor_sigma() {
        // The median of |a − b| of two N(0, σ²) draws is 0.6745·√2·σ; the estimate's own
        // spread on 320×240 pixels is far below 10 %, and the median of integer differences
        // is quantised to 0.25 grey levels, 0.26 σ-units after scaling (≤ 10 % at σ ≥ 3).
        for sigma in [3.0, 5.0, 8.0] {
            let got = luma_noise(&noisy_grey(320, 240, sigma, 4));
            assert!((got - sigma).abs() < 0.1 * sigma + 0.3, "σ {sigma}: {got}");
        }
        assert_eq!(luma_noise(&noisy_grey(64, 64, 0.0, 1)), 0.0);
    }

    #[test]
    fn noise_gate_averages_and_holds() {
        let mut g = NoiseGate::default();
        assert!(!g.update(3.0, 3.8));
        // One noisy frame moves the average by a fifth: not enough.
        assert!(!g.update(5.0, 3.8));
        for _ in 0..10 {
            g.update(5.0, 3.8);
        }
        assert!(g.on);
        // Slightly below the threshold, inside the 0.2 hysteresis: stays on.
        for _ in 0..30 {
            g.update(3.7, 3.8);
        }
        assert!(g.on, "{:?}", g.avg);
        for _ in 0..30 {
            g.update(3.5, 3.8);
        }
        assert!(!g.on, "{:?}", g.avg);
    }

    #[test]
    fn smoothed_score_is_the_three_by_three_mean() {
        let mut g = stereotype_testkit::rng(5);
        for (w, h) in [(1usize, 1usize), (2, 5), (17, 9)] {
            let img: Image<Rgb8> =
                Image::from_fn(w, h, |_, _| [g.random(), g.random(), g.random()]);
            let (mut out, mut c, mut cs) = (Image::new(0, 0), Vec::new(), Vec::new());
            smoothed_skin_score(&img, &mut out, 40, &mut c, &mut cs);
            let chroma = |x: usize, y: usize| {
                let p = img.row(y)[x];
                2 * i32::from(p[0]) - i32::from(p[1]) - i32::from(p[2])
            };
            for y in 0..h {
                for x in 0..w {
                    let mut s = 0;
                    for yy in [y.saturating_sub(1), y, (y + 1).min(h - 1)] {
                        for xx in [x.saturating_sub(1), x, (x + 1).min(w - 1)] {
                            s += chroma(xx, yy);
                        }
                    }
                    let want = (s / 9 - 40).clamp(0, SCORE_CAP) as u8;
                    assert_eq!(out.row(y)[x], want, "{w}x{h} ({x},{y})");
                }
            }
        }
    }
}
