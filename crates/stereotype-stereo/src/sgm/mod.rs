//! Semi-global matching (H. Hirschmüller, "Stereo processing by semiglobal matching and mutual
//! information", TPAMI 30(2), 2008): a pixel-wise matching cost (9×7 census Hamming distance, or
//! Birchfield–Tomasi), aggregated along 3, 4, 5 or 8 straight paths with penalties `P1` for a
//! one-disparity step and `P2` (optionally lowered across intensity edges) for larger jumps,
//! then winner-take-all with the uniqueness test, parabola sub-pixel, left–right check, optional
//! 3×3 median, speckle filter and optional hole filling.
//!
//! Compared with OpenCV's `StereoSGBM` (`calib3d/src/stereosgbm.cpp`): the cost is census instead
//! of block-summed BT; the left border is matched too (candidates that fall outside the right
//! image get the largest cost instead of the whole column range being dropped); paths restart at
//! fixed row bands after a warm-up of [`WARMUP_ROWS`] rows, so bands run in parallel and the
//! output does not depend on the thread count. Nothing is substituted silently: every
//! post-filter is a parameter.

pub(crate) mod kernels;
#[cfg(target_arch = "x86_64")]
mod simd;
#[cfg(target_arch = "x86_64")]
mod simd512;

use std::sync::Mutex;

use rayon::prelude::*;
use stereotype_core::{Image, ImageView, ImageViewMut};

use crate::bm::{check_ndisp, check_sizes};
use crate::cpu::{self, Isa};
use crate::error::{StereoError, invalid};
use crate::post::{self, SpeckleScratch};
use kernels::{SENTINEL, SENTINEL8};

/// Which aggregation paths run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SgmPaths {
    /// Left→right, right→left, top→bottom: one pass (like OpenCV `MODE_SGBM_3WAY`).
    Three,
    /// The four axis directions: two passes.
    Four,
    /// Both horizontals and the three from above: one pass (like OpenCV `MODE_SGBM`).
    Five,
    /// All eight: two passes (like OpenCV `MODE_HH`).
    Eight,
}

impl SgmPaths {
    /// Number of paths.
    #[must_use]
    pub fn count(self) -> u32 {
        match self {
            Self::Three => 3,
            Self::Four => 4,
            Self::Five => 5,
            Self::Eight => 8,
        }
    }
    fn down(self) -> &'static [i32] {
        match self {
            Self::Three | Self::Four => &[0],
            Self::Five | Self::Eight => &[-1, 0, 1],
        }
    }
    fn up(self) -> &'static [i32] {
        match self {
            Self::Three | Self::Five => &[],
            Self::Four => &[0],
            Self::Eight => &[-1, 0, 1],
        }
    }
}

/// The pixel-wise matching cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CostKind {
    /// Hamming distance of 9×7 census codes (0..=62).
    Census,
    /// Birchfield–Tomasi sampling-insensitive absolute difference, clamped to 0..=63.
    Bt,
}

/// Parameters of [`SgmMatcher`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SgmParams {
    /// Smallest disparity searched, px.
    pub min_disparity: i32,
    /// Number of disparities, a positive multiple of 16.
    pub num_disparities: u32,
    /// Matching cost.
    pub cost: CostKind,
    /// Penalty for a one-disparity step along a path, in cost units, 1..=1024.
    pub p1: u32,
    /// Penalty for a larger jump, in cost units, `p1 < p2 ≤ 4096`.
    pub p2: u32,
    /// Lower `p2` across intensity edges: `max(p1, p2·16 / (16 + |ΔI|))`, `ΔI` the grey step
    /// between the two pixels of the path.
    pub adaptive_p2: bool,
    /// Aggregation paths.
    pub paths: SgmPaths,
    /// Margin in percent by which the best cost must beat every disparity more than one away
    /// (OpenCV `uniquenessRatio`), 0..=100; 0 disables.
    pub uniqueness_ratio: u32,
    /// Parabola sub-pixel refinement.
    pub subpixel: bool,
    /// Left–right check tolerance, px (OpenCV `disp12MaxDiff`); `None` disables.
    pub lr_max_diff: Option<u32>,
    /// 3×3 median after matching (OpenCV SGBM always applies one).
    pub median: bool,
    /// Largest speckle region removed, px; 0 disables (OpenCV `speckleWindowSize`).
    pub speckle_window_size: u32,
    /// Largest disparity step inside a speckle region, px (OpenCV SGBM's `speckleRange`).
    pub speckle_range_px: f32,
    /// Fill invalid pixels along each row with the farther valid neighbour (dense output).
    pub fill_holes: bool,
}

impl Default for SgmParams {
    fn default() -> Self {
        // P1/P2 for 62-bit census costs as in libSGM (P1 = 10, P2 = 120); uniqueness 10,
        // disp12MaxDiff 1, speckle 100 px / 2 px and the median as the `eval stereo` protocol
        // configures OpenCV's SGBM (shared/tools/opencv_stereo_eval.py).
        Self {
            min_disparity: 0,
            num_disparities: 64,
            cost: CostKind::Census,
            p1: 10,
            p2: 120,
            adaptive_p2: false,
            paths: SgmPaths::Five,
            uniqueness_ratio: 10,
            subpixel: true,
            lr_max_diff: Some(1),
            median: true,
            speckle_window_size: 100,
            speckle_range_px: 2.0,
            fill_holes: false,
        }
    }
}

impl SgmParams {
    /// Checks every range and relation.
    ///
    /// # Errors
    /// [`StereoError::InvalidParam`] naming the field and its range.
    pub fn validate(&self) -> Result<(), StereoError> {
        check_ndisp(self.num_disparities, self.min_disparity)?;
        if !(1..=1024).contains(&self.p1) {
            return Err(invalid("p1", self.p1, "1..=1024 (cost units)"));
        }
        if self.p2 <= self.p1 || self.p2 > 4096 {
            return Err(invalid(
                "p2",
                self.p2,
                format!("p1 < p2 ≤ 4096, with p1 = {}", self.p1),
            ));
        }
        if self.uniqueness_ratio > 100 {
            return Err(invalid(
                "uniqueness_ratio",
                self.uniqueness_ratio,
                "0..=100 (percent)",
            ));
        }
        if !(self.speckle_range_px >= 0.0 && self.speckle_range_px.is_finite()) {
            return Err(invalid(
                "speckle_range_px",
                self.speckle_range_px,
                "a finite value ≥ 0 px",
            ));
        }
        if let Some(m) = self.lr_max_diff
            && m > 4096
        {
            return Err(invalid("lr_max_diff", m, "0..=4096 px"));
        }
        Ok(())
    }
}

/// Output rows per rayon task. 128 rows keep the warm-up overhead near 20 % and give 1080p
/// 9 bands. Fixed, so results do not depend on the thread count.
pub const BAND_ROWS: usize = 128;
/// Rows a band's vertical paths run before (and, in two-pass modes, after) its output rows.
pub const WARMUP_ROWS: usize = 24;

#[derive(Debug, Default)]
struct Scratch {
    cost: Vec<u8>,
    crr: Vec<u64>,
    prev: [Vec<u16>; 3],
    cur: [Vec<u16>; 3],
    prev_min: [Vec<u16>; 3],
    cur_min: [Vec<u16>; 3],
    p2: [Vec<u16>; 3],
    p2h: [Vec<u16>; 2],
    zero: Vec<u16>,
    /// The byte kernels' path rows (see [`Ctx::byte_chunks`]), as `prev` … `zero` above.
    prev8: [Vec<u8>; 3],
    cur8: [Vec<u8>; 3],
    prev_min8: [Vec<u8>; 3],
    cur_min8: [Vec<u8>; 3],
    zero8: Vec<u8>,
    hbuf: Vec<u16>,
    srow: Vec<u16>,
    vol: Vec<u16>,
    win: kernels::Winners,
    rc: Vec<u16>,
    rk: Vec<u16>,
    rdisp: Vec<i32>,
    idx: Vec<u16>,
}

/// A semi-global matcher: validated parameters plus reusable scratch.
#[derive(Debug)]
pub struct SgmMatcher {
    params: SgmParams,
    isa: Isa,
    census_l: Vec<u64>,
    census_r: Vec<u64>,
    padded: Vec<u8>,
    pool: Mutex<Vec<Scratch>>,
    speckle: SpeckleScratch,
    tmp: Vec<f32>,
}

impl SgmMatcher {
    /// A matcher for `params` using the best instruction set of this CPU.
    ///
    /// # Errors
    /// The parameters do not validate.
    pub fn new(params: SgmParams) -> Result<Self, StereoError> {
        params.validate()?;
        Ok(Self {
            params,
            isa: cpu::isa(),
            census_l: Vec::new(),
            census_r: Vec::new(),
            padded: Vec::new(),
            pool: Mutex::new(Vec::new()),
            speckle: SpeckleScratch::default(),
            tmp: Vec::new(),
        })
    }

    /// Forces an instruction-set level (for tests and benches).
    ///
    /// # Errors
    /// This CPU does not support `isa`.
    pub fn with_isa(mut self, isa: Isa) -> Result<Self, StereoError> {
        self.isa = isa.checked()?;
        Ok(self)
    }

    /// The parameters.
    #[must_use]
    pub fn params(&self) -> &SgmParams {
        &self.params
    }

    /// [`Self::compute`] into a new image.
    ///
    /// # Errors
    /// As [`Self::compute`].
    pub fn compute_alloc(
        &mut self,
        left: &ImageView<'_, u8>,
        right: &ImageView<'_, u8>,
    ) -> Result<Image<f32>, StereoError> {
        let mut out = Image::filled(left.width(), left.height(), f32::NAN);
        self.compute(left, right, &mut out.view_mut())?;
        Ok(out)
    }

    /// Matches a rectified grey pair into `out` (left-image disparity, px, NaN = no output).
    ///
    /// # Errors
    /// The images or `out` differ in size, or the disparity range is wider than the image.
    pub fn compute(
        &mut self,
        left: &ImageView<'_, u8>,
        right: &ImageView<'_, u8>,
        out: &mut ImageViewMut<'_, f32>,
    ) -> Result<(), StereoError> {
        let p = self.params;
        check_sizes(left, right, out)?;
        let (w, h) = (left.width(), left.height());
        let nd = p.num_disparities as usize;
        let max_d = i64::from(p.min_disparity) + nd as i64 - 1;
        if max_d >= w as i64 || i64::from(p.min_disparity) <= -(w as i64) || h == 0 {
            return Err(StereoError::RangeWiderThanImage {
                num_disparities: p.num_disparities,
                min_disparity: p.min_disparity,
                needed: (max_d + 1).max(1) as usize,
                width: w,
            });
        }
        if p.cost == CostKind::Census {
            census(self.isa, left, &mut self.padded, &mut self.census_l);
            census(self.isa, right, &mut self.padded, &mut self.census_r);
        }
        let ctx = Ctx {
            p,
            isa: self.isa,
            left,
            right,
            cl: &self.census_l,
            cr: &self.census_r,
            w,
            h,
            nd,
        };
        let pool = &self.pool;
        out.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
            let mut sc = pool
                .lock()
                .map(|mut v| v.pop())
                .unwrap_or(None)
                .unwrap_or_default();
            ctx.band(y0, &mut band, &mut sc);
            if let Ok(mut v) = pool.lock() {
                v.push(sc);
            }
        });
        if p.median {
            post::median3x3(out, &mut self.tmp);
        }
        post::speckle_filter(
            out,
            p.speckle_window_size,
            p.speckle_range_px,
            &mut self.speckle,
        );
        if p.fill_holes {
            for y in 0..h {
                post::fill_holes_row(out.row_mut(y));
            }
        }
        Ok(())
    }
}

fn census(isa: Isa, img: &ImageView<'_, u8>, padded: &mut Vec<u8>, out: &mut Vec<u64>) {
    let (w, h) = (img.width(), img.height());
    let pw = w + 8;
    // Every byte of `padded` and every word of `out` is written below: resized, not cleared.
    padded.resize(pw * (h + 6), 0);
    for py in 0..h + 6 {
        let y = py.saturating_sub(3).min(h - 1);
        let src = img.row(y);
        // Stored flipped (`kernels::flip_grey`): the census kernels compare signed bytes.
        let dst = &mut padded[py * pw..(py + 1) * pw];
        dst[..4].fill(kernels::flip_grey(src[0]));
        for (d, &v) in dst[4..4 + w].iter_mut().zip(src) {
            *d = kernels::flip_grey(v);
        }
        dst[4 + w..].fill(kernels::flip_grey(src[w - 1]));
    }
    out.resize(w * h, 0);
    let padded = &*padded;
    out.par_chunks_mut(w * BAND_ROWS)
        .enumerate()
        .for_each(|(b, chunk)| {
            for (i, row) in chunk.chunks_exact_mut(w).enumerate() {
                let y = b * BAND_ROWS + i;
                let rows: [&[u8]; 7] =
                    std::array::from_fn(|k| &padded[(y + k) * pw..(y + k + 1) * pw]);
                kernels::census_row(isa, &rows, row);
            }
        });
}

struct Ctx<'a> {
    p: SgmParams,
    isa: Isa,
    left: &'a ImageView<'a, u8>,
    right: &'a ImageView<'a, u8>,
    cl: &'a [u64],
    cr: &'a [u64],
    w: usize,
    h: usize,
    nd: usize,
}

/// `v` sized to `pixels` padded path rows of `nd + 2` lanes (refilled with `sentinel` when the
/// size changes; the kernels write every inner lane before reading it and never write the
/// padding).
fn resize_pad<T: Copy>(v: &mut Vec<T>, pixels: usize, nd: usize, sentinel: T) {
    let nds = nd + 2;
    if v.len() != pixels * nds {
        v.clear();
        v.resize(pixels * nds, sentinel);
    }
}

impl Ctx<'_> {
    /// `nd / 16` when the hand-written fused path passes run (AVX2, 16..=128 disparities).
    fn fused_chunks(&self) -> Option<usize> {
        #[cfg(target_arch = "x86_64")]
        if self.isa >= Isa::Avx2 && self.nd.is_multiple_of(16) && (1..=8).contains(&(self.nd / 16))
        {
            return Some(self.nd / 16);
        }
        None
    }

    /// `nd / 32` when the byte kernels run: AVX2, 32..=128 disparities in steps of 32, and
    /// `p2 + 63 ≤ 255`, so every path cost (`≤ C_max + P2`, costs `≤ 63`) fits a byte and the
    /// result equals the 16-bit kernels' bit for bit.
    fn byte_chunks(&self) -> Option<usize> {
        #[cfg(target_arch = "x86_64")]
        if self.isa >= Isa::Avx2
            && self.nd.is_multiple_of(32)
            && (1..=4).contains(&(self.nd / 32))
            && self.p.p2 + 63 <= 255
        {
            return Some(self.nd / 32);
        }
        None
    }

    fn pad(&self) -> usize {
        self.nd + self.p.min_disparity.unsigned_abs() as usize + 1
    }

    /// Matching costs of row `y` into `sc.cost` (`w·nd`).
    fn cost_row(&self, y: usize, sc: &mut Scratch) {
        let (w, nd) = (self.w, self.nd);
        let md = i64::from(self.p.min_disparity);
        sc.cost.resize(w * nd, 0);
        match self.p.cost {
            CostKind::Census => {
                let pad = self.pad();
                let cr = &self.cr[y * w..(y + 1) * w];
                // Only the image part is written: what the padding holds reaches costs of
                // out-of-image candidates alone, which the loop below overwrites.
                sc.crr.resize(2 * pad + w + nd, 0);
                for (xr, &c) in cr.iter().enumerate() {
                    sc.crr[pad + w - 1 - xr] = c;
                }
                let off = (pad as i64 + w as i64 - 1 + md) as usize;
                kernels::hamming_row(
                    self.isa,
                    &self.cl[y * w..(y + 1) * w],
                    &sc.crr,
                    off,
                    nd,
                    &mut sc.cost,
                );
            }
            CostKind::Bt => {
                let (l, r) = (self.left.row(y), self.right.row(y));
                for x in 0..w {
                    for k in 0..nd {
                        let xr = x as i64 - md - k as i64;
                        if (0..w as i64).contains(&xr) {
                            sc.cost[x * nd + k] = kernels::bt(l, r, x, xr as usize);
                        }
                    }
                }
            }
        }
        // Candidates whose right pixel is outside the image get the largest cost: `k > x − md`
        // (left border) or `k < x − md − w + 1` (right border, negative `md` only).
        // Only pixels with such candidates are visited: `k > x − md` needs `x < nd − 1 + md`,
        // `k < x − md − w + 1` needs `x > w − 1 + md`.
        let worst = 63u8;
        let (wi, ndi) = (w as i64, nd as i64);
        let left_end = (ndi - 1 + md).clamp(0, wi) as usize;
        let right_start = (wi + md).clamp(0, wi) as usize;
        for x in (0..left_end).chain(right_start.max(left_end)..w) {
            let xm = x as i64 - md;
            let lo = (xm + 1).clamp(0, ndi) as usize;
            let hi = (xm - wi + 1).clamp(0, ndi) as usize;
            let c = &mut sc.cost[x * nd..(x + 1) * nd];
            c[lo..].fill(worst);
            c[..hi].fill(worst);
        }
    }

    fn p2_row(&self, y: usize, py: Option<usize>, dx: i32, out: &mut Vec<u16>) {
        let w = self.w;
        out.clear();
        let p2 = self.p.p2 as u16;
        if !self.p.adaptive_p2 {
            out.resize(w, p2);
            return;
        }
        let p1 = self.p.p1;
        let row = self.left.row(y);
        let prow = py.map(|py| self.left.row(py)).unwrap_or(row);
        #[allow(clippy::needless_range_loop)]
        for x in 0..w {
            let px = (x as i64 + i64::from(dx)).clamp(0, w as i64 - 1) as usize;
            let di = u32::from(row[x].abs_diff(prow[px]));
            out.push((self.p.p2 * 16 / (16 + di)).max(p1) as u16);
        }
    }

    fn band(&self, y0: usize, out: &mut ImageViewMut<'_, f32>, sc: &mut Scratch) {
        let (w, h, nd) = (self.w, self.h, self.nd);
        let nds = nd + 2;
        let p = &self.p;
        let y1 = y0 + out.height();
        let two_pass = !p.paths.up().is_empty();
        let ys = y0.saturating_sub(WARMUP_ROWS);
        let ye = if two_pass {
            (y1 + WARMUP_ROWS).min(h)
        } else {
            y1
        };
        sc.zero.clear();
        sc.zero.resize(nds, 0);
        sc.zero[0] = SENTINEL;
        sc.zero[nd + 1] = SENTINEL;
        sc.hbuf.clear();
        sc.hbuf.resize(2 * nds, SENTINEL);
        let bytes = self.byte_chunks().is_some();
        if bytes {
            sc.zero8.clear();
            sc.zero8.resize(nds, 0);
            sc.zero8[0] = SENTINEL8;
            sc.zero8[nd + 1] = SENTINEL8;
        }
        for i in 0..3 {
            if bytes {
                resize_pad(&mut sc.prev8[i], w, nd, SENTINEL8);
                resize_pad(&mut sc.cur8[i], w, nd, SENTINEL8);
                sc.prev_min8[i].resize(w, 0);
                sc.cur_min8[i].resize(w, 0);
            } else {
                resize_pad(&mut sc.prev[i], w, nd, SENTINEL);
                resize_pad(&mut sc.cur[i], w, nd, SENTINEL);
                sc.prev_min[i].resize(w, 0);
                sc.cur_min[i].resize(w, 0);
            }
        }
        // Sizes only: the down pass writes every output row's sums before anything reads
        // them (`path_row` with `write`), so the old contents need no clearing.
        if two_pass {
            sc.vol.resize((y1 - y0) * w * nd, 0);
        } else {
            sc.srow.resize(w * nd, 0);
        }
        // Down pass.
        for (step, y) in (ys..ye).enumerate() {
            self.cost_row(y, sc);
            let is_out = (y0..y1).contains(&y);
            let rows = if !is_out {
                0..0
            } else if two_pass {
                (y - y0) * w * nd..(y - y0 + 1) * w * nd
            } else {
                0..w * nd
            };
            let mut sums = std::mem::take(if two_pass { &mut sc.vol } else { &mut sc.srow });
            let s = &mut sums[rows];
            self.path_row(
                sc,
                y,
                p.paths.down(),
                y.checked_sub(1),
                step == 0,
                is_out,
                s,
                true,
            );
            if is_out && !two_pass {
                self.finish_row(y, &sums, out.row_mut(y - y0), sc);
            }
            *(if two_pass { &mut sc.vol } else { &mut sc.srow }) = sums;
        }
        if !two_pass {
            return;
        }
        // Up pass.
        for (step, y) in (ys..ye).rev().enumerate() {
            self.cost_row(y, sc);
            let is_out = (y0..y1).contains(&y);
            let rows = if is_out {
                (y - y0) * w * nd..(y - y0 + 1) * w * nd
            } else {
                0..0
            };
            let mut vol = std::mem::take(&mut sc.vol);
            let next = (y + 1 < h).then_some(y + 1);
            self.path_row(
                sc,
                y,
                p.paths.up(),
                next,
                step == 0,
                false,
                &mut vol[rows.clone()],
                false,
            );
            if is_out {
                self.finish_row(y, &vol[rows], out.row_mut(y - y0), sc);
            }
            sc.vol = vol;
        }
    }

    /// One row `y` of the aggregation: the vertical / diagonal paths `dirs` (from row `py`, the
    /// row before in the pass's direction; `first` on the pass's first row) and, with `horiz`,
    /// both horizontal paths; the sum of their costs goes into `s` (empty on warm-up rows),
    /// replacing what it held when `write` (the row's first pass), added to it otherwise. The
    /// fused AVX2 passes where [`Self::fused_chunks`] allows, the reference kernels otherwise;
    /// then the path buffers rotate.
    #[allow(clippy::too_many_arguments)]
    fn path_row(
        &self,
        sc: &mut Scratch,
        y: usize,
        dirs: &[i32],
        py: Option<usize>,
        first: bool,
        horiz: bool,
        s: &mut [u16],
        write: bool,
    ) {
        let (nd, p1) = (self.nd, self.p.p1 as u16);
        let is_out = !s.is_empty();
        let Scratch {
            cost,
            prev,
            cur,
            prev_min,
            cur_min,
            p2,
            p2h: [pf, pb],
            zero,
            hbuf,
            prev8,
            cur8,
            prev_min8,
            cur_min8,
            zero8,
            ..
        } = sc;
        for (i, &dx) in dirs.iter().enumerate() {
            self.p2_row(y, py, dx, &mut p2[i]);
        }
        if horiz {
            self.p2_row(y, Some(y), -1, pf);
            self.p2_row(y, Some(y), 1, pb);
        }
        let done = 'fused: {
            #[cfg(target_arch = "x86_64")]
            let mode = match (is_out, write) {
                (false, _) => simd::SumMode::None,
                (true, true) => simd::SumMode::Write,
                (true, false) => simd::SumMode::Add,
            };
            #[cfg(target_arch = "x86_64")]
            if let Some(n) = self.byte_chunks() {
                let paths = simd::BytePaths {
                    prev: prev8,
                    prev_min: prev_min8,
                    cur: cur8,
                    cur_min: cur_min8,
                    zero: zero8,
                };
                // SAFETY: `byte_chunks` is `Some` only at `Isa::Avx2` (probed) with
                // `nd = 32·n`, `n ≤ 4`, and `p1 < p2 ≤ 192` (adaptive penalties are at most
                // `p2`); `dirs` has 1 or 3 directions; the byte buffers have the sizes the
                // kernels assert (set in `band`).
                // The byte kernels keep a row's partial sums in their pair order; the pass
                // that completes the row (not the down pass of a two-pass mode) writes them in
                // disparity order.
                let last = !write || self.p.paths.up().is_empty();
                unsafe {
                    simd::down_row8(
                        n,
                        horiz,
                        cost,
                        paths,
                        dirs,
                        p1,
                        p2,
                        pf,
                        first,
                        s,
                        mode,
                        last && !horiz,
                    );
                    if horiz {
                        simd::horizontal_bwd8(n, cost, s, p1, pb, last);
                    }
                }
                break 'fused true;
            }
            #[cfg(target_arch = "x86_64")]
            if let Some(n) = self.fused_chunks() {
                // SAFETY: `fused_chunks` is `Some` only at `Isa::Avx2` (probed) with
                // `nd = 16·n`, `n ≤ 8`; `dirs` has 1 or 3 directions (`SgmPaths`); the
                // buffers have the sizes the kernels assert (set in `band`).
                unsafe {
                    simd::down_row(
                        n, horiz, cost, prev, prev_min, cur, cur_min, dirs, p1, p2, pf, zero,
                        first, s, mode,
                    );
                    if horiz {
                        simd::horizontal_bwd(n, cost, s, p1, pb);
                    }
                }
                break 'fused true;
            }
            false
        };
        if !done {
            // The reference kernels add into `s`.
            if write {
                s.fill(0);
            }
            if horiz {
                kernels::horizontal(self.isa, cost, s, nd, p1, pf, pb, zero, hbuf);
            }
            for (i, &dx) in dirs.iter().enumerate() {
                kernels::row_step(
                    self.isa,
                    cost,
                    &prev[i],
                    &prev_min[i],
                    &mut cur[i],
                    &mut cur_min[i],
                    s,
                    nd,
                    dx,
                    p1,
                    &p2[i],
                    zero,
                    first,
                    is_out,
                );
            }
        }
        for i in 0..dirs.len() {
            std::mem::swap(&mut prev[i], &mut cur[i]);
            std::mem::swap(&mut prev_min[i], &mut cur_min[i]);
            std::mem::swap(&mut prev8[i], &mut cur8[i]);
            std::mem::swap(&mut prev_min8[i], &mut cur_min8[i]);
        }
    }

    /// Winner-take-all, uniqueness, sub-pixel and left–right check of one aggregated row.
    fn finish_row(&self, _y: usize, s: &[u16], row: &mut [f32], sc: &mut Scratch) {
        let (w, nd) = (self.w, self.nd);
        let p = &self.p;
        let md = i64::from(p.min_disparity);
        let pad = self.pad();
        sc.win.resize(w);
        let rl = 2 * pad + w + nd;
        sc.rc.clear();
        sc.rc.resize(rl, u16::MAX);
        sc.rk.clear();
        sc.rk.resize(rl, 0);
        let roff = (pad as i64 + w as i64 - 1 + md) as usize;
        if sc.idx.len() != nd {
            sc.idx = (0..nd as u16).collect();
        }
        kernels::wta_row(
            self.isa,
            s,
            nd,
            &mut sc.win,
            &mut sc.rc,
            &mut sc.rk,
            roff,
            &sc.idx,
        );
        let rule = kernels::FinishRule {
            nd,
            min_disparity: p.min_disparity,
            uniqueness_ratio: p.uniqueness_ratio,
            subpixel: p.subpixel,
        };
        kernels::finish_row(self.isa, &sc.win, rule, row);
        if let Some(maxdiff) = p.lr_max_diff {
            sc.rdisp.clear();
            sc.rdisp.resize(w, i32::MIN);
            for xr in 0..w {
                let q = pad + w - 1 - xr;
                if sc.rc[q] != u16::MAX {
                    sc.rdisp[xr] = (md + i64::from(sc.rk[q])) as i32;
                }
            }
            post::lr_check_row_isa(self.isa, row, &sc.rdisp, maxdiff);
        }
    }
}

#[cfg(test)]
mod tests;
