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

use nalgebra::{Point2, Vector2};
use stereotype_core::{Image, ImageView};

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

/// Separable Gaussian blur into f32 (replicated border).
///
/// Both passes run along rows so the inner loops vectorise: the horizontal pass convolves a
/// copy of the row padded with its edge values, the vertical pass accumulates whole rows.
fn gaussian(img: &ImageView<'_, u8>, sigma: f64) -> Image<f32> {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected just above.
        return unsafe { gaussian_avx2(img, sigma) };
    }
    gaussian_impl(img, sigma)
}

/// [`gaussian_impl`] compiled for AVX2 (wider vectors for the same loops; no FMA contraction,
/// so the results are bit-identical to the baseline build).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn gaussian_avx2(img: &ImageView<'_, u8>, sigma: f64) -> Image<f32> {
    gaussian_impl(img, sigma)
}

#[inline(always)]
fn gaussian_impl(img: &ImageView<'_, u8>, sigma: f64) -> Image<f32> {
    let r = (3.0 * sigma).ceil() as usize;
    let k: Vec<f32> = (0..=2 * r)
        .map(|i| {
            let d = i as f64 - r as f64;
            (-(d * d) / (2.0 * sigma * sigma)).exp() as f32
        })
        .collect();
    let s: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / s).collect();
    let (w, h) = (img.width(), img.height());
    let mut tmp = Image::<f32>::new(w, h);
    let mut pad = vec![0.0f32; w + 2 * r];
    for y in 0..h {
        let src = img.row(y);
        let (first, last) = (f32::from(src[0]), f32::from(src[w - 1]));
        pad[..r].fill(first);
        for (d, &v) in pad[r..r + w].iter_mut().zip(src) {
            *d = f32::from(v);
        }
        pad[r + w..].fill(last);
        let dst = tmp.row_mut(y);
        dst.fill(0.0);
        for (i, &kv) in k.iter().enumerate() {
            for (d, &v) in dst.iter_mut().zip(&pad[i..i + w]) {
                *d += kv * v;
            }
        }
    }
    let mut out = Image::<f32>::new(w, h);
    for y in 0..h {
        let dst = out.row_mut(y);
        for (i, &kv) in k.iter().enumerate() {
            let yy = (y + i).saturating_sub(r).min(h - 1);
            for (d, &v) in dst.iter_mut().zip(tmp.row(yy)) {
                *d += kv * v;
            }
        }
    }
    out
}

/// Number of ring samples of the X-junction test.
const RING: usize = 32;

/// Ring test: four sectors with contrast; returns the two edge directions.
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
    for (s, &(c, sn)) in v.iter_mut().zip(dirs) {
        *s = sample(img, p.x + radius * c, p.y + radius * sn);
    }
    let (lo, hi) = v
        .iter()
        .fold((f64::MAX, f64::MIN), |(l, h), &x| (l.min(x), h.max(x)));
    if hi - lo < min_contrast {
        return None;
    }
    let mid = 0.5 * (lo + hi);
    let bright: Vec<bool> = v.iter().map(|&x| x > mid).collect();
    let mut changes = Vec::new();
    for k in 0..RING {
        if bright[k] != bright[(k + 1) % RING] {
            // Interpolated angle of the crossing.
            let (a, b) = (v[k] - mid, v[(k + 1) % RING] - mid);
            let t = a / (a - b);
            changes.push((k as f64 + t) * std::f64::consts::TAU / RING as f64);
        }
    }
    if changes.len() != 4 {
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

/// The saddle response `max(fxy² − fxx·fyy, 0)` of the smoothed image and its maximum.
fn saddle_response(g: &Image<f32>) -> (Image<f32>, f32) {
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") {
        // SAFETY: AVX2 was detected just above.
        return unsafe { saddle_response_avx2(g) };
    }
    saddle_response_impl(g)
}

/// [`saddle_response_impl`] compiled for AVX2 (bit-identical results).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn saddle_response_avx2(g: &Image<f32>) -> (Image<f32>, f32) {
    saddle_response_impl(g)
}

#[inline(always)]
fn saddle_response_impl(g: &Image<f32>) -> (Image<f32>, f32) {
    let (w, h) = (g.width(), g.height());
    let mut resp = Image::<f32>::new(w, h);
    let mut max_r = 0.0f32;
    for y in 1..h.saturating_sub(1) {
        let (a, b, c) = (g.row(y - 1), g.row(y), g.row(y + 1));
        let out = &mut resp.row_mut(y)[1..w - 1];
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
        // Lane-wise maxima (a float max reduction does not vectorise, an element-wise one
        // does); the responses are ≥ 0 and finite, so the order does not matter.
        let mut lanes = [0.0f32; 8];
        let chunks = out.chunks_exact(8);
        for &v in chunks.remainder() {
            max_r = if v > max_r { v } else { max_r };
        }
        for ch in chunks {
            for (l, &v) in lanes.iter_mut().zip(ch) {
                *l = if v > *l { v } else { *l };
            }
        }
        for l in lanes {
            max_r = if l > max_r { l } else { max_r };
        }
    }
    (resp, max_r)
}

fn candidates(img: &ImageView<'_, u8>, params: &ChessboardParams) -> Vec<Cand> {
    let (w, h) = (img.width(), img.height());
    let g = gaussian(img, params.sigma_px);
    let (resp, max_r) = saddle_response(&g);
    let thresh = max_r * 0.01;
    let nms = 4isize;
    let mut out = Vec::new();
    let radius = (2.5 * params.sigma_px).max(4.0);
    for y in 2..h as isize - 2 {
        let row = &resp.row(y as usize)[..w - 2];
        let above = row.iter().enumerate().skip(2).filter(|&(_, &r)| r > thresh);
        for (x, &r) in above {
            let x = x as isize;
            // The 3×3 neighbourhood first (same rule as the full window below): most
            // pixels above the threshold are on the slopes of a peak and fail here.
            let beats = |dx: isize, dy: isize| {
                let o = resp.row((y + dy) as usize)[(x + dx) as usize];
                o > r || (o == r && (dy < 0 || (dy == 0 && dx < 0)))
            };
            if beats(-1, -1)
                || beats(0, -1)
                || beats(1, -1)
                || beats(-1, 0)
                || beats(1, 0)
                || beats(-1, 1)
                || beats(0, 1)
                || beats(1, 1)
            {
                continue;
            }
            let mut is_max = true;
            'n: for dy in -nms..=nms {
                let yy = y + dy;
                if yy < 0 || yy >= h as isize {
                    continue;
                }
                let row = resp.row(yy as usize);
                for dx in -nms..=nms {
                    let xx = x + dx;
                    if xx < 0 || xx >= w as isize || (dx == 0 && dy == 0) {
                        continue;
                    }
                    let o = row[xx as usize];
                    if o > r || (o == r && (dy < 0 || (dy == 0 && dx < 0))) {
                        is_max = false;
                        break 'n;
                    }
                }
            }
            if !is_max {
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
    }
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

/// Finds the board's inner corners in OpenCV order (row by row, `cols` per row), refined to
/// sub-pixel; `Ok(Err(reason))` when there is no complete board.
pub fn find_chessboard(
    img: &ImageView<'_, u8>,
    params: &ChessboardParams,
) -> Result<Result<Vec<Point2<f64>>, NotFound>, CalibError> {
    params.validate()?;
    let (w, h) = (img.width(), img.height());
    let needed = params.cols * params.rows;
    if w < 16 || h < 16 {
        return Ok(Err(NotFound::TooFewCorners { found: 0, needed }));
    }
    let cands = candidates(img, params);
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
