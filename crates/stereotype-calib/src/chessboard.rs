//! Chessboard detection: the `cols × rows` inner corners of a chessboard in a photo, in
//! OpenCV's order, refined to sub-pixel.
//!
//! Method (not OpenCV's quad-based one; see `docs/algorithms/calibration.md`):
//! 1. Saddle response `fxy² − fxx·fyy` of the Hessian of a Gaussian-smoothed image (large at
//!    X-junctions, where the two principal curvatures have opposite signs), non-maximum
//!    suppression.
//! 2. Each candidate is checked on a ring of samples around it: an X-junction shows exactly
//!    four dark/bright sectors with enough contrast. The sector boundaries give the two edge
//!    directions. Candidates are refined with a small [`corner_subpix`] window.
//! 3. A grid grows from a seed corner: its neighbours along the two edge directions define the
//!    first steps; every further node is predicted by linear extrapolation from its
//!    neighbours and accepted if a candidate lies within 30% of the local step.
//! 4. The grid must be exactly `cols × rows` (either orientation). Then it is ordered as
//!    OpenCV does on the reference set: rows of `cols` corners, `(p₁ − p₀) × (p_cols − p₀) > 0`,
//!    and (when the board is not symmetric under a half turn) the square between the first
//!    four corners dark; symmetric boards start with the corner of smaller y.
//! 5. Final refinement with [`SubPixParams`] (OpenCV sample: 23×23 window).
//!
//! A board that is not found comes with a [`NotFound`] reason.
//!
//! Speed: step 1 is one streaming pass over the rows (blur, response and 9×9 maxima through
//! rings of a few rows, so the working set stays in cache and nothing image-sized is
//! allocated; [`ChessboardDetector`] or, for [`find_chessboard`], a per-thread buffer set is
//! reused between calls), compiled for AVX2 when the CPU has it. Every kernel keeps the
//! floating-point operations and their order of the plain formulation, so the corners are
//! bit-identical on every path; the unit tests compare the stage with that formulation.

use nalgebra::{Point2, Vector2};
use stereotype_core::ImageView;

use crate::CalibError;
use crate::subpix::{SubPixParams, corner_subpix, sample};

/// Parameters of [`find_chessboard`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChessboardParams {
    /// Inner corners per row (OpenCV `patternSize.width`).
    pub cols: usize,
    /// Inner corners per column (OpenCV `patternSize.height`).
    pub rows: usize,
    /// Gaussian σ of the saddle response, pixels.
    pub sigma_px: f64,
    /// Minimum contrast (grey levels) between the bright and dark sectors of a corner.
    pub min_contrast: f64,
    /// Corners closer than this to the image border make the board "partly outside".
    pub border_px: f64,
    /// The final sub-pixel refinement (`None` to skip it).
    pub subpix: Option<SubPixParams>,
}

impl Default for ChessboardParams {
    fn default() -> Self {
        Self {
            cols: 9,
            rows: 6,
            sigma_px: 1.5,
            min_contrast: 20.0,
            border_px: 3.0,
            subpix: Some(SubPixParams::default()),
        }
    }
}

impl ChessboardParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), CalibError> {
        if self.cols < 3 || self.rows < 3 {
            return Err(CalibError::InvalidParam {
                name: "board",
                got: format!("{}x{}", self.cols, self.rows),
                expected: "at least 3x3 inner corners",
            });
        }
        if !(self.sigma_px.is_finite() && self.sigma_px >= 0.5 && self.sigma_px <= 10.0) {
            return Err(CalibError::InvalidParam {
                name: "sigma_px",
                got: self.sigma_px.to_string(),
                expected: "0.5..=10",
            });
        }
        if !(self.min_contrast.is_finite() && self.min_contrast >= 0.0) {
            return Err(CalibError::InvalidParam {
                name: "min_contrast",
                got: self.min_contrast.to_string(),
                expected: "a finite value >= 0",
            });
        }
        if !(self.border_px.is_finite() && self.border_px >= 0.0) {
            return Err(CalibError::InvalidParam {
                name: "border_px",
                got: self.border_px.to_string(),
                expected: "a finite value >= 0",
            });
        }
        if let Some(s) = &self.subpix {
            s.validate()?;
        }
        Ok(())
    }
}

/// Why no board was reported.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum NotFound {
    /// Too few X-junctions in the image (no board, blurred, or too small).
    TooFewCorners {
        /// X-junctions found.
        found: usize,
        /// Corners the board needs.
        needed: usize,
    },
    /// A grid was found but it is not `cols × rows` (board partly hidden, outside, or a
    /// different board).
    WrongGrid {
        /// Largest grid found, as (cols, rows) extents.
        cols: usize,
        /// See `cols`.
        rows: usize,
        /// Corners in it.
        corners: usize,
    },
    /// The board touches the image border (partly outside).
    AtBorder,
}

impl std::fmt::Display for NotFound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NotFound::TooFewCorners { found, needed } => write!(
                f,
                "only {found} chessboard corners found, {needed} needed (no board, blurred or too small)"
            ),
            NotFound::WrongGrid {
                cols,
                rows,
                corners,
            } => write!(
                f,
                "largest corner grid is {cols}x{rows} ({corners} corners): board incomplete or partly outside"
            ),
            NotFound::AtBorder => write!(f, "board touches the image border (partly outside)"),
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Cand {
    p: Point2<f64>,
    dirs: [Vector2<f64>; 2],
    resp: f64,
}

/// Reusable buffers of the candidate stage (kept between calls, so a detection allocates
/// nothing image-sized once warm; every buffer is a few rows, so they stay in L1/L2).
#[derive(Default)]
struct Scratch {
    /// Horizontal Gaussian pass: the last `taps` rows (row y in slot y % taps).
    tmp: Vec<f32>,
    /// Three rows of the smoothed image (row y in slot y % 3).
    g3: Vec<f32>,
    /// Saddle response: the last [`WIN`] rows (row y in slot y % WIN), zero on the border.
    resp: Vec<f32>,
    /// Horizontal 9-wide maximum of `resp`, same ring as `resp`.
    hmax: Vec<f32>,
    /// One block of the vertical maximum.
    vmax: Vec<f32>,
    /// The edge-padded source row.
    pad: Vec<f32>,
    /// 9×9 maxima `(x, y, response)` above the provisional threshold.
    peaks: Vec<(usize, usize, f32)>,
}

/// Normalised Gaussian taps for `sigma` (radius `⌈3σ⌉`).
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let r = (3.0 * sigma).ceil() as usize;
    let k: Vec<f32> = (0..=2 * r)
        .map(|i| {
            let d = i as f64 - r as f64;
            (-(d * d) / (2.0 * sigma * sigma)).exp() as f32
        })
        .collect();
    let s: f32 = k.iter().sum();
    k.iter().map(|v| v / s).collect()
}

/// The most Gaussian taps (σ ≤ 10 px: radius ⌈3σ⌉ ≤ 30).
const MAX_TAPS: usize = 61;

/// Lanes per register block of the row loops (two AVX2 registers of f32).
const LANES: usize = 16;

/// Half size of the non-maximum suppression window (9×9).
const NMS: usize = 4;

/// Rows of the response ring: a 9×9 window's rows.
const WIN: usize = 2 * NMS + 1;

/// `dst[x] = Σ_i k[i]·src_i[x]` over `rows` (one slice per tap, each at least `dst.len()`
/// long), accumulated in tap order from 0.0 — the same sum, bit for bit, as adding one
/// tap-weighted row at a time, but kept in registers over blocks of [`LANES`].
#[inline(always)]
fn convolve_rows(dst: &mut [f32], k: &[f32], src: &[&[f32]]) {
    let n = dst.len();
    let full = n - n % LANES;
    for x0 in (0..full).step_by(LANES) {
        let mut acc = [0.0f32; LANES];
        for (&kv, row) in k.iter().zip(src) {
            let s: &[f32; LANES] = row[x0..x0 + LANES].try_into().unwrap_or(&[0.0; LANES]);
            for l in 0..LANES {
                acc[l] += kv * s[l];
            }
        }
        dst[x0..x0 + LANES].copy_from_slice(&acc);
    }
    for x in full..n {
        let mut acc = 0.0f32;
        for (&kv, row) in k.iter().zip(src) {
            acc += kv * row[x];
        }
        dst[x] = acc;
    }
}

/// `a` or `b`, whichever is larger (`maxps`; the responses are finite).
#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if b > a { b } else { a }
}

/// `dst[x] = max_s src_s[x]` over the given slices (each at least `dst.len()` long), in
/// register blocks of [`LANES`].
#[inline(always)]
fn max_rows(dst: &mut [f32], src: &[&[f32]]) {
    let n = dst.len();
    let full = n - n % LANES;
    for x0 in (0..full).step_by(LANES) {
        let mut acc = [0.0f32; LANES];
        for row in src {
            let s: &[f32; LANES] = row[x0..x0 + LANES].try_into().unwrap_or(&[0.0; LANES]);
            for l in 0..LANES {
                acc[l] = fmax(acc[l], s[l]);
            }
        }
        dst[x0..x0 + LANES].copy_from_slice(&acc);
    }
    for x in full..n {
        dst[x] = src.iter().fold(0.0, |m, row| fmax(m, row[x]));
    }
}

/// `dst[x]` = the maximum of `src` over columns `x − NMS ..= x + NMS` (clipped).
#[inline(always)]
fn horizontal_max_row(src: &[f32], dst: &mut [f32]) {
    let w = src.len();
    if w > 2 * NMS {
        let taps: [&[f32]; WIN] = std::array::from_fn(|s| &src[s..]);
        max_rows(&mut dst[NMS..w - NMS], &taps);
    }
    for x in (0..NMS.min(w)).chain(w.saturating_sub(NMS).max(NMS.min(w))..w) {
        let lo = x.saturating_sub(NMS);
        let hi = (x + NMS).min(w - 1);
        dst[x] = src[lo..=hi].iter().copied().fold(0.0, fmax);
    }
}

/// The first stage of detection in one streaming pass over the rows: Gaussian blur
/// (separable, replicated border), the saddle response `max(fxy² − fxx·fyy, 0)` of the
/// blurred image, and its 9×9 maxima. Fills `sc.peaks` with the pixels `(x, y, r)`,
/// `2 ≤ x < w − 2`, `2 ≤ y < h − 2`, in raster order, whose response is the maximum of their
/// (clipped) 9×9 window (ties going to the first in raster order) and exceeds 1% of the
/// running maximum; returns the response's maximum over the image. The caller keeps the
/// peaks above 1% of that maximum: the running maximum never exceeds it, so this is every
/// 9×9 maximum above the final threshold.
///
/// Every intermediate lives in a ring of rows. Both blur passes accumulate in registers
/// ([`convolve_rows`]) in the order of a row-at-a-time accumulation, so the values are those
/// of the plain two-pass blur, bit for bit; the maxima go through separable 9-wide max
/// filters, and the window rule runs only where a pixel equals its window's maximum.
fn saddle_peaks(img: &ImageView<'_, u8>, k: &[f32], sc: &mut Scratch) -> f32 {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected just above.
        return unsafe { saddle_peaks_avx2(img, k, sc) };
    }
    saddle_peaks_impl(img, k, sc)
}

/// [`saddle_peaks_impl`] compiled for AVX2 (wider vectors for the same loops; no FMA
/// contraction, so the results are bit-identical to the baseline build).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn saddle_peaks_avx2(img: &ImageView<'_, u8>, k: &[f32], sc: &mut Scratch) -> f32 {
    saddle_peaks_impl(img, k, sc)
}

#[inline(always)]
fn saddle_peaks_impl(img: &ImageView<'_, u8>, k: &[f32], sc: &mut Scratch) -> f32 {
    let r = k.len() / 2;
    let nk = k.len();
    let (w, h) = (img.width(), img.height());
    sc.tmp.resize(nk * w, 0.0);
    sc.pad.resize(w + 2 * r, 0.0);
    sc.g3.resize(3 * w, 0.0);
    sc.resp.resize(WIN * w, 0.0);
    sc.hmax.resize(WIN * w, 0.0);
    sc.vmax.resize(LANES, 0.0);
    sc.peaks.clear();
    let mut max_r = 0.0f32;
    let mut done_h = 0; // horizontal-pass rows computed
    let mut done_nms = 2; // next row of the maxima scan
    // Response row 0 is zero.
    sc.resp[..w].fill(0.0);
    horizontal_max_row(&sc.resp[..w], &mut sc.hmax[..w]);
    for y in 0..h {
        // Horizontal pass over the edge-padded rows smoothed row y needs (y + r, clamped).
        while done_h <= (y + r).min(h - 1) {
            let src = img.row(done_h);
            let pad = &mut sc.pad;
            let (first, last) = (f32::from(src[0]), f32::from(src[w - 1]));
            pad[..r].fill(first);
            for (d, &v) in pad[r..r + w].iter_mut().zip(src) {
                *d = f32::from(v);
            }
            pad[r + w..].fill(last);
            let mut taps: [&[f32]; MAX_TAPS] = [&[]; MAX_TAPS];
            for (i, t) in taps.iter_mut().enumerate().take(nk) {
                *t = &pad[i..i + w];
            }
            let slot = done_h % nk;
            convolve_rows(&mut sc.tmp[slot * w..(slot + 1) * w], k, &taps[..nk]);
            done_h += 1;
        }
        // Vertical pass: smoothed row y (reads rows y − r ..= y + r, clamped, of the ring).
        let mut taps: [&[f32]; MAX_TAPS] = [&[]; MAX_TAPS];
        for (i, t) in taps.iter_mut().enumerate().take(nk) {
            let slot = (y + i).saturating_sub(r).min(h - 1) % nk;
            *t = &sc.tmp[slot * w..(slot + 1) * w];
        }
        convolve_rows(&mut sc.g3[(y % 3) * w..(y % 3 + 1) * w], k, &taps[..nk]);
        if y < 2 {
            continue;
        }
        // Response of row yr = y − 1 from smoothed rows y − 2, y − 1, y (and, after the last
        // smoothed row, the zero row h − 1).
        for yr in [y - 1, h - 1] {
            if yr == h - 1 && y != h - 1 {
                continue;
            }
            let slot = yr % WIN;
            {
                let row = &mut sc.resp[slot * w..(slot + 1) * w];
                if yr == h - 1 {
                    row.fill(0.0);
                } else {
                    let g3 = &sc.g3;
                    let a = &g3[((yr - 1) % 3) * w..((yr - 1) % 3 + 1) * w];
                    let b = &g3[(yr % 3) * w..(yr % 3 + 1) * w];
                    let c = &g3[(y % 3) * w..(y % 3 + 1) * w];
                    row[0] = 0.0;
                    row[w - 1] = 0.0;
                    let out = &mut row[1..w - 1];
                    // Zipped shifted slices (no bounds checks) so the loop vectorises.
                    let it = out
                        .iter_mut()
                        .zip(a.windows(3))
                        .zip(b.windows(3))
                        .zip(c.windows(3));
                    for (((o, a), b), c) in it {
                        let fxx = b[2] - 2.0 * b[1] + b[0];
                        let fyy = c[1] - 2.0 * b[1] + a[1];
                        let fxy = 0.25 * (c[2] - c[0] - a[2] + a[0]);
                        let r = fxy * fxy - fxx * fyy;
                        *o = if r > 0.0 { r } else { 0.0 };
                    }
                    // Lane-wise maxima (a float max reduction does not vectorise, an
                    // element-wise one does); the responses are ≥ 0 and finite, so the order
                    // does not matter.
                    let mut lanes = [0.0f32; 8];
                    let chunks = out.chunks_exact(8);
                    for &v in chunks.remainder() {
                        max_r = fmax(max_r, v);
                    }
                    for ch in chunks {
                        for (l, &v) in lanes.iter_mut().zip(ch) {
                            *l = fmax(*l, v);
                        }
                    }
                    for l in lanes {
                        max_r = fmax(max_r, l);
                    }
                }
            }
            horizontal_max_row(
                &sc.resp[slot * w..(slot + 1) * w],
                &mut sc.hmax[slot * w..(slot + 1) * w],
            );
            // Maxima of every row whose window (rows up to +NMS, clipped) is now complete.
            while done_nms < h.saturating_sub(2) && (done_nms + NMS).min(h - 1) <= yr {
                window_maxima_row(w, h, done_nms, max_r * 0.01, sc);
                done_nms += 1;
            }
        }
    }
    max_r
}

/// The 9×9 maxima of response row `y` above `thresh` (see [`saddle_peaks`]), appended to
/// `sc.peaks`; the rings hold rows `y − NMS ..= y + NMS`.
#[inline(always)]
fn window_maxima_row(w: usize, h: usize, y: usize, thresh: f32, sc: &mut Scratch) {
    let (lo, hi) = (y.saturating_sub(NMS), (y + NMS).min(h - 1));
    let ring_row = |yy: usize| (yy % WIN) * w;
    let row = &sc.resp[ring_row(y)..ring_row(y) + w];
    for x0 in (2..w - 2).step_by(LANES) {
        let x1 = (x0 + LANES).min(w - 2);
        // Most blocks have no response above the threshold: skip their window maximum.
        let mut above = false;
        for &r in &row[x0..x1] {
            above |= r > thresh;
        }
        if !above {
            continue;
        }
        // The vertical maximum of the horizontal maxima over this block.
        let mut taps: [&[f32]; WIN] = [&[]; WIN];
        for (t, yy) in taps.iter_mut().zip(lo..=hi) {
            *t = &sc.hmax[ring_row(yy) + x0..ring_row(yy) + x1];
        }
        let vmax = &mut sc.vmax[..x1 - x0];
        max_rows(vmax, &taps[..=hi - lo]);
        let mut hits = 0u32;
        for (l, (&r, &m)) in row[x0..x1].iter().zip(vmax.iter()).enumerate() {
            hits |= u32::from((r > thresh) & (r >= m)) << l;
        }
        while hits != 0 {
            let x = x0 + hits.trailing_zeros() as usize;
            hits &= hits - 1;
            let r = row[x];
            // No pixel of the window exceeds r (it equals the window maximum), so r loses
            // only to an equal pixel earlier in raster order: in the rows above, or left of it.
            let (xa, xb) = (x.saturating_sub(NMS), (x + NMS).min(w - 1));
            let tied_before = (lo..y).any(|yy| {
                let off = ring_row(yy);
                sc.resp[off + xa..=off + xb].contains(&r)
            }) || row[xa..x].contains(&r);
            if !tied_before {
                sc.peaks.push((x, y, r));
            }
        }
    }
}

/// Number of ring samples of the X-junction test.
const RING: usize = 32;

/// Ring test: four sectors with contrast; returns the two edge directions.
#[inline(always)]
fn ring_test(
    img: &ImageView<'_, u8>,
    p: Point2<f64>,
    radius: f64,
    min_contrast: f64,
) -> Option<[Vector2<f64>; 2]> {
    static DIRS: std::sync::OnceLock<[(f64, f64); RING]> = std::sync::OnceLock::new();
    let dirs = DIRS.get_or_init(|| {
        std::array::from_fn(|k| {
            let a = k as f64 * std::f64::consts::TAU / RING as f64;
            (a.cos(), a.sin())
        })
    });
    let mut v = [0.0f64; RING];
    // Every sample's bilinear taps lie in [x0, x0 + 1] × [y0, y0 + 1] of floor(p ± radius).
    let inside = p.x - radius >= 0.0
        && p.y - radius >= 0.0
        && p.x + radius + 1.0 < (img.width() - 1) as f64
        && p.y + radius + 1.0 < (img.height() - 1) as f64;
    if inside {
        // `sample` without its clamps (no-ops here), in passes over the ring so that the
        // coordinate and weight arithmetic vectorises: the same operations per sample, and
        // `f64::floor` equals `sample`'s floor.
        let mut xs = [0.0f64; RING];
        let mut ys = [0.0f64; RING];
        for ((x, y), &(c, sn)) in xs.iter_mut().zip(ys.iter_mut()).zip(dirs) {
            *x = p.x + radius * c;
            *y = p.y + radius * sn;
        }
        let mut taps = [[0.0f64; RING]; 4];
        for k in 0..RING {
            let (x0, y0) = (xs[k].floor() as usize, ys[k].floor() as usize);
            let (r0, r1) = (&img.row(y0)[x0..x0 + 2], &img.row(y0 + 1)[x0..x0 + 2]);
            taps[0][k] = f64::from(r0[0]);
            taps[1][k] = f64::from(r0[1]);
            taps[2][k] = f64::from(r1[0]);
            taps[3][k] = f64::from(r1[1]);
        }
        for k in 0..RING {
            let ax = xs[k] - xs[k].floor();
            let ay = ys[k] - ys[k].floor();
            let top = taps[0][k] * (1.0 - ax) + taps[1][k] * ax;
            let bot = taps[2][k] * (1.0 - ax) + taps[3][k] * ax;
            v[k] = top * (1.0 - ay) + bot * ay;
        }
    } else {
        for (s, &(c, sn)) in v.iter_mut().zip(dirs) {
            *s = sample(img, p.x + radius * c, p.y + radius * sn);
        }
    }
    let (lo, hi) = v
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
    if hi - lo < min_contrast {
        return None;
    }
    let mid = 0.5 * (lo + hi);
    let bright: [bool; RING] = std::array::from_fn(|k| v[k] > mid);
    let mut changes = [0.0f64; 4];
    let mut n = 0;
    for k in 0..RING {
        if bright[k] != bright[(k + 1) % RING] {
            if n == 4 {
                return None;
            }
            // Interpolated angle of the crossing.
            let (a, b) = (v[k] - mid, v[(k + 1) % RING] - mid);
            let t = a / (a - b);
            changes[n] = (k as f64 + t) * std::f64::consts::TAU / RING as f64;
            n += 1;
        }
    }
    if n != 4 {
        return None;
    }
    // Each sector at least 3 samples wide, and opposite boundaries roughly opposite.
    for i in 0..4 {
        let d = (changes[(i + 1) % 4] - changes[i]).rem_euclid(std::f64::consts::TAU);
        if d < 3.0 * std::f64::consts::TAU / RING as f64 {
            return None;
        }
    }
    let dir = |a: f64, b: f64| {
        let v1 = Vector2::new(a.cos(), a.sin());
        let v2 = -Vector2::new(b.cos(), b.sin());
        let m = v1 + v2;
        if m.norm() < 1e-6 { v1 } else { m.normalize() }
    };
    let d1 = dir(changes[0], changes[2]);
    let d2 = dir(changes[1], changes[3]);
    // Opposite boundaries must be nearly collinear (within ~25° under perspective).
    let c1 = Vector2::new(changes[0].cos(), changes[0].sin())
        .dot(&Vector2::new(changes[2].cos(), changes[2].sin()));
    let c2 = Vector2::new(changes[1].cos(), changes[1].sin())
        .dot(&Vector2::new(changes[3].cos(), changes[3].sin()));
    if c1 > -0.85 || c2 > -0.85 {
        return None;
    }
    Some([d1, d2])
}

/// The peaks above `thresh` that pass the ring test, in order.
fn ring_tests(
    img: &ImageView<'_, u8>,
    peaks: &[(usize, usize, f32)],
    thresh: f32,
    params: &ChessboardParams,
) -> Vec<Cand> {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected just above.
        return unsafe { ring_tests_avx2(img, peaks, thresh, params) };
    }
    ring_tests_impl(img, peaks, thresh, params)
}

/// [`ring_tests_impl`] compiled for AVX2 (no FMA contraction: the same results).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn ring_tests_avx2(
    img: &ImageView<'_, u8>,
    peaks: &[(usize, usize, f32)],
    thresh: f32,
    params: &ChessboardParams,
) -> Vec<Cand> {
    ring_tests_impl(img, peaks, thresh, params)
}

#[inline(always)]
fn ring_tests_impl(
    img: &ImageView<'_, u8>,
    peaks: &[(usize, usize, f32)],
    thresh: f32,
    params: &ChessboardParams,
) -> Vec<Cand> {
    let radius = (2.5 * params.sigma_px).max(4.0);
    let mut out = Vec::new();
    for &(x, y, r) in peaks {
        if r <= thresh {
            continue;
        }
        let p = Point2::new(x as f64, y as f64);
        if let Some(dirs) = ring_test(img, p, radius, params.min_contrast) {
            out.push(Cand {
                p,
                dirs,
                resp: f64::from(r),
            });
        }
    }
    out
}

fn candidates(img: &ImageView<'_, u8>, params: &ChessboardParams, sc: &mut Scratch) -> Vec<Cand> {
    let k = gaussian_kernel(params.sigma_px);
    let max_r = saddle_peaks(img, &k, sc);
    let thresh = max_r * 0.01;
    let mut out = ring_tests(img, &sc.peaks, thresh, params);
    let mut pts: Vec<Point2<f64>> = out.iter().map(|c| c.p).collect();
    let sp = SubPixParams {
        half_win: 3,
        max_iterations: 10,
        epsilon_px: 0.05,
    };
    if corner_subpix(img, &mut pts, &sp).is_ok() {
        for (c, p) in out.iter_mut().zip(pts) {
            c.p = p;
        }
    }
    out.sort_by(|a, b| b.resp.total_cmp(&a.resp));
    out
}

/// The index of the candidate nearest `target` within `tol`, not yet used.
fn nearest(cands: &[Cand], used: &[bool], target: Point2<f64>, tol: f64) -> Option<usize> {
    let mut best = None;
    let mut bd = tol * tol;
    for (i, c) in cands.iter().enumerate() {
        if used[i] {
            continue;
        }
        let d = (c.p - target).norm_squared();
        if d < bd {
            bd = d;
            best = Some(i);
        }
    }
    best
}

/// The nearest candidate from `from` within 20° of direction `dir`.
fn neighbour_along(cands: &[Cand], from: usize, dir: Vector2<f64>, max_dist: f64) -> Option<usize> {
    let p = cands[from].p;
    let cos_tol = 20f64.to_radians().cos();
    let mut best = None;
    let mut bd = max_dist;
    for (i, c) in cands.iter().enumerate() {
        if i == from {
            continue;
        }
        let d = c.p - p;
        let n = d.norm();
        if n < 4.0 || n >= bd {
            continue;
        }
        if d.dot(&dir) / n > cos_tol {
            bd = n;
            best = Some(i);
        }
    }
    best
}

/// A grown grid: node (i, j) → candidate index.
type Grid = std::collections::HashMap<(i32, i32), usize>;

fn grow(cands: &[Cand], seed: usize, max_dist: f64, limit: usize) -> Option<Grid> {
    let c = &cands[seed];
    let a = neighbour_along(cands, seed, c.dirs[0], max_dist)?;
    let b = neighbour_along(cands, seed, c.dirs[1], max_dist)?;
    let mut grid = Grid::new();
    let mut used = vec![false; cands.len()];
    grid.insert((0, 0), seed);
    grid.insert((1, 0), a);
    grid.insert((0, 1), b);
    used[seed] = true;
    used[a] = true;
    used[b] = true;
    // Per-node step vectors along i and j.
    let mut steps = std::collections::HashMap::new();
    let (su, sv) = (cands[a].p - c.p, cands[b].p - c.p);
    if su.norm() < 1e-9
        || sv.norm() < 1e-9
        || (su.x * sv.y - su.y * sv.x).abs() < 0.3 * su.norm() * sv.norm()
    {
        return None;
    }
    steps.insert((0, 0), (su, sv));
    steps.insert((1, 0), (su, sv));
    steps.insert((0, 1), (su, sv));
    let mut queue: std::collections::VecDeque<(i32, i32)> =
        [(0, 0), (1, 0), (0, 1)].into_iter().collect();
    while let Some((i, j)) = queue.pop_front() {
        if grid.len() > limit {
            break;
        }
        let p = cands[grid[&(i, j)]].p;
        let (su, sv) = steps[&(i, j)];
        for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let nk = (i + di, j + dj);
            if grid.contains_key(&nk) {
                continue;
            }
            let step = if di != 0 {
                su * f64::from(di)
            } else {
                sv * f64::from(dj)
            };
            let pred = match grid.get(&(i - di, j - dj)) {
                Some(&prev) => p + (p - cands[prev].p),
                None => p + step,
            };
            let tol = 0.3 * step.norm();
            if let Some(k) = nearest(cands, &used, pred, tol) {
                used[k] = true;
                grid.insert(nk, k);
                let d = cands[k].p - p;
                let s = if di != 0 {
                    (d * f64::from(di), sv)
                } else {
                    (su, d * f64::from(dj))
                };
                steps.insert(nk, s);
                queue.push_back(nk);
            }
        }
    }
    Some(grid)
}

/// A chessboard detector that owns its image-sized scratch buffers, for repeated detection
/// (a camera stream, a calibration capture) without allocating them per image.
///
/// Gives exactly the results of [`find_chessboard`] (which keeps one such buffer set per
/// thread).
pub struct ChessboardDetector {
    params: ChessboardParams,
    scratch: Scratch,
}

impl ChessboardDetector {
    /// A detector for `params` (checked by [`ChessboardParams::validate`]).
    pub fn new(params: ChessboardParams) -> Result<Self, CalibError> {
        params.validate()?;
        Ok(Self {
            params,
            scratch: Scratch::default(),
        })
    }

    /// The parameters this detector was built with.
    pub fn params(&self) -> &ChessboardParams {
        &self.params
    }

    /// Finds the board in `img`; see [`find_chessboard`].
    pub fn detect(
        &mut self,
        img: &ImageView<'_, u8>,
    ) -> Result<Result<Vec<Point2<f64>>, NotFound>, CalibError> {
        detect_with(img, &self.params, &mut self.scratch)
    }
}

thread_local! {
    /// The scratch buffers of [`find_chessboard`] on this thread.
    static SCRATCH: std::cell::RefCell<Scratch> = std::cell::RefCell::new(Scratch::default());
}

/// Finds the board's inner corners in OpenCV order (row by row, `cols` per row), refined to
/// sub-pixel; `Ok(Err(reason))` when there is no complete board.
///
/// Reuses one set of scratch buffers per thread ([`ChessboardDetector`] owns its own).
pub fn find_chessboard(
    img: &ImageView<'_, u8>,
    params: &ChessboardParams,
) -> Result<Result<Vec<Point2<f64>>, NotFound>, CalibError> {
    params.validate()?;
    SCRATCH.with(|sc| match sc.try_borrow_mut() {
        Ok(mut sc) => detect_with(img, params, &mut sc),
        // Re-entered on this thread (not done by this crate): use fresh buffers.
        Err(_) => detect_with(img, params, &mut Scratch::default()),
    })
}

fn detect_with(
    img: &ImageView<'_, u8>,
    params: &ChessboardParams,
    sc: &mut Scratch,
) -> Result<Result<Vec<Point2<f64>>, NotFound>, CalibError> {
    params.validate()?;
    let (w, h) = (img.width(), img.height());
    let needed = params.cols * params.rows;
    if w < 16 || h < 16 {
        return Ok(Err(NotFound::TooFewCorners { found: 0, needed }));
    }
    let cands = candidates(img, params, sc);
    if cands.len() < needed {
        return Ok(Err(NotFound::TooFewCorners {
            found: cands.len(),
            needed,
        }));
    }
    let max_dist = w.max(h) as f64 / 3.0;
    let mut best: Option<(usize, usize, usize)> = None;
    let mut found = None;
    for seed in 0..cands.len().min(40) {
        let Some(grid) = grow(&cands, seed, max_dist, 4 * needed) else {
            continue;
        };
        let (imin, imax) = grid
            .keys()
            .fold((i32::MAX, i32::MIN), |(a, b), k| (a.min(k.0), b.max(k.0)));
        let (jmin, jmax) = grid
            .keys()
            .fold((i32::MAX, i32::MIN), |(a, b), k| (a.min(k.1), b.max(k.1)));
        let (ni, nj) = ((imax - imin + 1) as usize, (jmax - jmin + 1) as usize);
        if let Some(win) = find_window(img, &cands, &grid, (imin, imax, jmin, jmax), params) {
            found = Some((grid, win));
            break;
        }
        if best.is_none_or(|b| grid.len() > b.2) {
            best = Some((ni, nj, grid.len()));
        }
    }
    let Some((grid, (i0, j0, transpose))) = found else {
        let (cols, rows, corners) = best.unwrap_or((0, 0, 0));
        return Ok(Err(NotFound::WrongGrid {
            cols,
            rows,
            corners,
        }));
    };
    // Lay out as (col, row) with `cols` along the axis of that length.
    let at = |c: usize, r: usize| -> Point2<f64> {
        let (i, j) = if transpose {
            (r as i32, c as i32)
        } else {
            (c as i32, r as i32)
        };
        cands[grid[&(i0 + i, j0 + j)]].p
    };
    let (nc, nr) = (params.cols, params.rows);
    let mut pts: Vec<Point2<f64>> = Vec::with_capacity(needed);
    for r in 0..nr {
        for c in 0..nc {
            pts.push(at(c, r));
        }
    }
    order_like_opencv(img, &mut pts, nc, nr);
    for p in &pts {
        let b = params.border_px;
        if p.x < b || p.y < b || p.x > w as f64 - 1.0 - b || p.y > h as f64 - 1.0 - b {
            return Ok(Err(NotFound::AtBorder));
        }
    }
    if let Some(sp) = &params.subpix {
        corner_subpix(img, &mut pts, sp)?;
    }
    Ok(Ok(pts))
}

/// Finds a fully populated `cols × rows` window of the grid whose squares alternate in colour
/// (which rejects rows of false corners along the board's margin): `(i0, j0, transposed)`.
fn find_window(
    img: &ImageView<'_, u8>,
    cands: &[Cand],
    grid: &Grid,
    (imin, imax, jmin, jmax): (i32, i32, i32, i32),
    params: &ChessboardParams,
) -> Option<(i32, i32, bool)> {
    let cell = |i: i32, j: i32| -> Option<f64> {
        let a = cands[*grid.get(&(i, j))?].p;
        let b = cands[*grid.get(&(i + 1, j))?].p;
        let c = cands[*grid.get(&(i, j + 1))?].p;
        let d = cands[*grid.get(&(i + 1, j + 1))?].p;
        let q = (a.coords + b.coords + c.coords + d.coords) * 0.25;
        Some(sample(img, q.x, q.y))
    };
    let thr = 0.5 * params.min_contrast;
    for transpose in [false, true] {
        let (wi, wj) = if transpose {
            (params.rows, params.cols)
        } else {
            (params.cols, params.rows)
        };
        let (wi, wj) = (wi as i32, wj as i32);
        if imax - imin + 1 < wi || jmax - jmin + 1 < wj {
            continue;
        }
        for i0 in imin..=imax - wi + 1 {
            'win: for j0 in jmin..=jmax - wj + 1 {
                for i in i0..i0 + wi {
                    for j in j0..j0 + wj {
                        if !grid.contains_key(&(i, j)) {
                            continue 'win;
                        }
                    }
                }
                let (Some(c00), Some(c10)) = (cell(i0, j0), cell(i0 + 1, j0)) else {
                    continue;
                };
                let s = if c00 > c10 { 1.0 } else { -1.0 };
                for i in i0..i0 + wi - 1 {
                    for j in j0..j0 + wj - 1 {
                        let Some(c) = cell(i, j) else { continue 'win };
                        let par = if (i - i0 + j - j0) % 2 == 0 { s } else { -s };
                        for (ni, nj) in [(i + 1, j), (i, j + 1)] {
                            if ni >= i0 + wi - 1 || nj >= j0 + wj - 1 {
                                continue;
                            }
                            let Some(n) = cell(ni, nj) else { continue 'win };
                            if (c - n) * par < thr {
                                continue 'win;
                            }
                        }
                    }
                }
                return Some((i0, j0, transpose));
            }
        }
    }
    None
}

/// Applies the ordering convention (module docs, step 4) to a `cols × rows` grid.
fn order_like_opencv(img: &ImageView<'_, u8>, pts: &mut [Point2<f64>], nc: usize, nr: usize) {
    let idx = |c: usize, r: usize| r * nc + c;
    let cross = |p: &[Point2<f64>]| {
        let u = p[idx(1, 0)] - p[0];
        let v = p[idx(0, 1)] - p[0];
        u.x * v.y - u.y * v.x
    };
    if cross(pts) < 0.0 {
        // Mirror the row order (reverse rows) to fix the handedness.
        let copy = pts.to_vec();
        for r in 0..nr {
            for c in 0..nc {
                pts[idx(c, r)] = copy[idx(c, nr - 1 - r)];
            }
        }
    }
    let half_turn = |p: &mut [Point2<f64>]| p.reverse();
    // Squares along the diagonal alternate colour; the far corner cell has the same colour as
    // the first one iff (cols + rows) is even: then the board is symmetric under a half turn.
    if (nc + nr) % 2 == 1 {
        let cell = |p: &[Point2<f64>], c: usize, r: usize| {
            let q = (p[idx(c, r)].coords
                + p[idx(c + 1, r)].coords
                + p[idx(c, r + 1)].coords
                + p[idx(c + 1, r + 1)].coords)
                * 0.25;
            sample(img, q.x, q.y)
        };
        if cell(pts, 0, 0) > cell(pts, 1, 0) {
            half_turn(pts);
        }
    } else if pts[idx(0, nr - 1)].y < pts[0].y {
        half_turn(pts);
    }
}

#[cfg(test)]
mod tests {
    //! The fast candidate stage (register-blocked blur fused with the saddle response, 9×9
    //! maxima through separable max filters) must give exactly the values of the plain
    //! formulation it replaced: a two-pass blur with clamped indices accumulated tap by tap
    //! from 0.0, the response on the stored blurred image, and a full 9×9 window scan with
    //! ties broken by raster order. Same operations in the same order, so the comparison is
    //! bitwise (`==` on every f32), on odd sizes (vector remainders) and on images with
    //! plateaus (ties). Detection itself is checked against OpenCV in tests/.
    use super::*;
    use stereotype_core::Image;

    fn reference_resp(img: &Image<u8>, k: &[f32]) -> (Vec<f32>, f32) {
        let (w, h) = (img.width(), img.height());
        let r = k.len() / 2;
        let at = |x: isize, y: isize| {
            f32::from(
                img.row(y.clamp(0, h as isize - 1) as usize)[x.clamp(0, w as isize - 1) as usize],
            )
        };
        let mut tmp = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0f32;
                for (i, &kv) in k.iter().enumerate() {
                    acc += kv * at(x as isize + i as isize - r as isize, y as isize);
                }
                tmp[y * w + x] = acc;
            }
        }
        let mut g = vec![0.0f32; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0f32;
                for (i, &kv) in k.iter().enumerate() {
                    let yy = (y as isize + i as isize - r as isize).clamp(0, h as isize - 1);
                    acc += kv * tmp[yy as usize * w + x];
                }
                g[y * w + x] = acc;
            }
        }
        let mut resp = vec![0.0f32; w * h];
        let mut max_r = 0.0f32;
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let v = |dx: isize, dy: isize| {
                    g[(y as isize + dy) as usize * w + (x as isize + dx) as usize]
                };
                let fxx = v(1, 0) - 2.0 * v(0, 0) + v(-1, 0);
                let fyy = v(0, 1) - 2.0 * v(0, 0) + v(0, -1);
                let fxy = 0.25 * (v(1, 1) - v(-1, 1) - v(1, -1) + v(-1, -1));
                let rr = (fxy * fxy - fxx * fyy).max(0.0);
                resp[y * w + x] = rr;
                max_r = max_r.max(rr);
            }
        }
        (resp, max_r)
    }

    fn reference_maxima(resp: &[f32], w: usize, h: usize, thresh: f32) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for y in 2..h - 2 {
            for x in 2..w - 2 {
                let r = resp[y * w + x];
                if r <= thresh {
                    continue;
                }
                let mut is_max = true;
                for dy in -4isize..=4 {
                    for dx in -4isize..=4 {
                        let (xx, yy) = (x as isize + dx, y as isize + dy);
                        if xx < 0 || yy < 0 || xx >= w as isize || yy >= h as isize {
                            continue;
                        }
                        if dx == 0 && dy == 0 {
                            continue;
                        }
                        let o = resp[yy as usize * w + xx as usize];
                        if o > r || (o == r && (dy < 0 || (dy == 0 && dx < 0))) {
                            is_max = false;
                        }
                    }
                }
                if is_max {
                    out.push((x, y));
                }
            }
        }
        out
    }

    fn images() -> Vec<Image<u8>> {
        vec![
            stereotype_testkit::textured_gray(97, 61, 5),
            stereotype_testkit::textured_gray(64, 48, 9),
            // Plateaus and exact ties: a blocky pattern with repeated identical corners.
            Image::from_fn(
                83,
                57,
                |x, y| if (x / 9 + y / 7) % 2 == 0 { 40 } else { 210 },
            ),
            Image::from_fn(40, 33, |x, y| ((x * 37 + y * 11) % 7 * 30) as u8),
        ]
    }

    #[test]
    fn fast_candidate_stage_matches_the_reference() {
        let mut sc = Scratch::default();
        let mut total = 0;
        for sigma in [1.5, 0.8, 2.7] {
            let k = gaussian_kernel(sigma);
            for img in images() {
                let (w, h) = (img.width(), img.height());
                let max_r = saddle_peaks(&img.view(), &k, &mut sc);
                let (want, want_max) = reference_resp(&img, &k);
                assert_eq!(max_r, want_max);
                let thresh = max_r * 0.01;
                let got: Vec<(usize, usize, f32)> =
                    sc.peaks.iter().copied().filter(|p| p.2 > thresh).collect();
                let want_peaks: Vec<(usize, usize, f32)> = reference_maxima(&want, w, h, thresh)
                    .into_iter()
                    .map(|(x, y)| (x, y, want[y * w + x]))
                    .collect();
                total += want_peaks.len();
                assert_eq!(got, want_peaks, "{w}x{h} σ {sigma}");
            }
        }
        assert!(
            total > 100,
            "{total} maxima: the images must exercise the scan"
        );
    }

    /// A rendered 9×6 board (4×4 supersampling), slightly rotated.
    fn board(w: usize, h: usize, sq: f64, x0: f64, y0: f64) -> Image<u8> {
        let (s, c) = 0.1f64.sin_cos();
        Image::from_fn(w, h, |x, y| {
            let mut acc = 0.0f64;
            for sy in 0..4 {
                for sx in 0..4 {
                    let px = x as f64 + (sx as f64 + 0.5) / 4.0 - 0.5 - x0;
                    let py = y as f64 + (sy as f64 + 0.5) / 4.0 - 0.5 - y0;
                    let (u, v) = ((c * px + s * py) / sq, (-s * px + c * py) / sq);
                    let inside = (-1.0..9.0).contains(&u) && (-1.0..6.0).contains(&v);
                    let dark = inside && (u.floor() + v.floor()) as i64 % 2 == 0;
                    acc += if dark { 25.0 } else { 225.0 };
                }
            }
            (acc / 16.0).round() as u8
        })
    }

    #[test]
    fn detector_reuses_its_buffers_across_sizes() {
        let big = board(400, 300, 30.0, 70.0, 50.0);
        let small = board(260, 200, 18.0, 60.0, 40.0);
        let mut det = ChessboardDetector::new(ChessboardParams::default()).unwrap();
        for img in [&big, &small, &big, &small] {
            let a = det.detect(&img.view()).unwrap();
            let b = find_chessboard(&img.view(), det.params()).unwrap();
            let fresh = detect_with(&img.view(), det.params(), &mut Scratch::default()).unwrap();
            assert!(a.is_ok(), "{a:?}");
            assert_eq!(a, b);
            assert_eq!(a, fresh);
        }
        assert!(
            ChessboardDetector::new(ChessboardParams {
                rows: 1,
                ..Default::default()
            })
            .is_err()
        );
    }
}
