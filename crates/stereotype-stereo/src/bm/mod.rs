//! Block matching with OpenCV `StereoBM` semantics (`calib3d/src/stereobm.cpp`): a prefilter,
//! sum of absolute differences over a square window computed with incremental box sums (O(1) per
//! pixel and disparity), low-texture rejection, the uniqueness test, parabola sub-pixel
//! refinement, an optional left–right check and the speckle filter.
//!
//! Differences from OpenCV, on purpose: sub-pixel uses the parabola through the three costs
//! (OpenCV uses a V fit); `speckle_range_px` is in pixels (OpenCV's BM compares its `speckleRange`
//! with 16× fixed-point values, so OpenCV's `speckleRange = 2` is `0.125` here); the valid
//! region on the right border is `x < width − h` for `min_disparity ≥ 0` (OpenCV stops at
//! `width − min_disparity − h`).

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;
mod kernels;

use rayon::prelude::*;
use stereotype_core::{Image, ImageView, ImageViewMut};

use crate::cpu::{self, Isa};
use crate::error::{StereoError, invalid};
use crate::post::{self, RightDisparities, SpeckleScratch, first_eq};
use kernels::{Acc, AccKernels};

/// The image the SAD is computed on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Prefilter {
    /// Horizontal Sobel, clamped to `±prefilter_cap` (OpenCV `PREFILTER_XSOBEL`, its default).
    XSobel,
    /// Local contrast normalisation over a `size`×`size` window, odd in 5..=255 (OpenCV
    /// `PREFILTER_NORMALIZED_RESPONSE` with `preFilterSize`).
    NormalizedResponse {
        /// Window side in pixels (OpenCV default 9).
        size: u32,
    },
}

/// Parameters of [`BlockMatcher`]; `Default` gives OpenCV 4.x `StereoBM::create()`'s values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BlockMatchParams {
    /// Smallest disparity searched, px (OpenCV `minDisparity`, default 0).
    pub min_disparity: i32,
    /// Number of disparities searched, a positive multiple of 16 (OpenCV `numDisparities`, 64).
    pub num_disparities: u32,
    /// Window side, odd in 5..=255 (OpenCV `blockSize`, default 21).
    pub block_size: u32,
    /// Prefilter (OpenCV `preFilterType`, default x-Sobel).
    pub prefilter: Prefilter,
    /// Prefilter clamp, 1..=63 (OpenCV `preFilterCap`, default 31).
    pub prefilter_cap: u32,
    /// Minimum window texture `Σ|prefiltered − cap|`; below it the pixel is invalid
    /// (OpenCV `textureThreshold`, default 10).
    pub texture_threshold: u32,
    /// Margin in percent by which the best cost must beat every disparity more than one away
    /// (OpenCV `uniquenessRatio`, default 15; 0 disables).
    pub uniqueness_ratio: u32,
    /// Largest speckle (connected region, px) removed; 0 disables (OpenCV `speckleWindowSize`, 0).
    pub speckle_window_size: u32,
    /// Largest disparity step inside one speckle region, px (see the module docs).
    pub speckle_range_px: f32,
    /// Left–right check tolerance, px; `None` disables (OpenCV `disp12MaxDiff = −1`).
    pub lr_max_diff: Option<u32>,
    /// The right disparities the left–right check compares with (default
    /// [`RightDisparities::LeftWinners`], OpenCV `StereoBM`'s rule; `AllCosts` is the exact
    /// right-image winner, one more vector compare-and-select per disparity and pixel).
    pub lr_right: RightDisparities,
    /// Parabola sub-pixel refinement (OpenCV always refines).
    pub subpixel: bool,
    /// Also match the left border, `x < min_disparity + num_disparities − 1 + block_size/2`,
    /// over the disparities whose window still fits in the right image (`d ≤ x − block_size/2`).
    /// OpenCV leaves that band invalid (`false`, the default).
    pub match_left_border: bool,
}

impl Default for BlockMatchParams {
    fn default() -> Self {
        // OpenCV 4.x StereoBMParams defaults (stereobm.cpp): numDisparities 64, SADWindowSize 21,
        // preFilterType XSOBEL, preFilterSize 9, preFilterCap 31, textureThreshold 10,
        // uniquenessRatio 15, speckleWindowSize 0, speckleRange 0, disp12MaxDiff −1.
        Self {
            min_disparity: 0,
            num_disparities: 64,
            block_size: 21,
            prefilter: Prefilter::XSobel,
            prefilter_cap: 31,
            texture_threshold: 10,
            uniqueness_ratio: 15,
            speckle_window_size: 0,
            speckle_range_px: 0.0,
            lr_max_diff: None,
            lr_right: RightDisparities::LeftWinners,
            subpixel: true,
            match_left_border: false,
        }
    }
}

pub(crate) fn check_block(name: &'static str, v: u32, lo: u32) -> Result<(), StereoError> {
    if v.is_multiple_of(2) || !(lo..=255).contains(&v) {
        return Err(invalid(name, v, format!("an odd number in {lo}..=255")));
    }
    Ok(())
}

pub(crate) fn check_ndisp(nd: u32, min_d: i32) -> Result<(), StereoError> {
    if nd == 0 || !nd.is_multiple_of(16) || nd > 4096 {
        return Err(invalid(
            "num_disparities",
            nd,
            "a positive multiple of 16, at most 4096",
        ));
    }
    if !(-4096..=4096).contains(&min_d) {
        return Err(invalid("min_disparity", min_d, "-4096..=4096"));
    }
    Ok(())
}

impl BlockMatchParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`StereoError::InvalidParam`] naming the first field out of range and its range.
    pub fn validate(&self) -> Result<(), StereoError> {
        check_ndisp(self.num_disparities, self.min_disparity)?;
        check_block("block_size", self.block_size, 5)?;
        if let Prefilter::NormalizedResponse { size } = self.prefilter {
            check_block("prefilter size", size, 5)?;
        }
        if !(1..=63).contains(&self.prefilter_cap) {
            return Err(invalid("prefilter_cap", self.prefilter_cap, "1..=63"));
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

/// Rows per rayon task of the prefilter (a row-local filter, so any split gives the same output).
const BAND_ROWS: usize = 64;

/// The fewest rows of a matching band ([`band_rows`]): below that the re-initialisation of the
/// column sums (`block_size − 1` rows) outweighs the load balance.
const MIN_BAND_ROWS: usize = 32;

/// Rows per band for an image `h` rows high: two bands per thread of the current rayon pool
/// (each band first sums `block_size − 1` rows that the band above also sums, so fewer bands
/// are less work; two per thread let a thread that finishes early take one more), at least
/// [`MIN_BAND_ROWS`]. The band height does not change the output: every sum is exact integer
/// arithmetic, whatever row it starts from (`tests` compares 1 and 2 threads, which split the
/// image differently).
fn band_rows(h: usize) -> usize {
    h.div_ceil(2 * rayon::current_num_threads().max(1))
        .max(MIN_BAND_ROWS)
}

#[derive(Debug, Default)]
pub(crate) struct Band<T> {
    colsum: Vec<T>,
    acc: Vec<T>,
    tex: Vec<u32>,
    rcost: Vec<T>,
    rp: Vec<u8>,
    rp2: Vec<u8>,
    idx: Vec<u16>,
    rj: Vec<u16>,
    rdisp: Vec<i32>,
    /// [`RightDisparities::LeftWinners`]: the cost of the left winner each right pixel holds
    /// in `rdisp`.
    rwcost: Vec<u32>,
}

/// A block matcher: validated parameters plus scratch buffers reused from frame to frame.
///
/// ```
/// use stereotype_stereo::{BlockMatchParams, BlockMatcher};
/// use stereotype_core::Image;
/// let (l, r) = (Image::<u8>::from_fn(96, 32, |x, y| ((x * 7 + y * 13) % 31 * 8) as u8),
///               Image::<u8>::from_fn(96, 32, |x, y| (((x + 4) * 7 + y * 13) % 31 * 8) as u8));
/// let mut bm = BlockMatcher::new(BlockMatchParams { num_disparities: 16, block_size: 5,
///                                                   ..Default::default() })?;
/// let d = bm.compute_alloc(&l.view(), &r.view())?;
/// assert_eq!(d.size(), l.size());
/// # Ok::<(), stereotype_stereo::StereoError>(())
/// ```
#[derive(Debug)]
pub struct BlockMatcher {
    params: BlockMatchParams,
    isa: Isa,
    pf_l: Image<u8>,
    pf_r: Image<u8>,
    bands16: Vec<Band<u16>>,
    bands32: Vec<Band<u32>>,
    speckle: SpeckleScratch,
    integral: Vec<u32>,
}

impl BlockMatcher {
    /// A matcher for `params`, using the best instruction set of this CPU.
    ///
    /// # Errors
    /// The parameters do not validate.
    pub fn new(params: BlockMatchParams) -> Result<Self, StereoError> {
        params.validate()?;
        Ok(Self {
            params,
            isa: cpu::isa(),
            pf_l: Image::new(0, 0),
            pf_r: Image::new(0, 0),
            bands16: Vec::new(),
            bands32: Vec::new(),
            speckle: SpeckleScratch::default(),
            integral: Vec::new(),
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
    pub fn params(&self) -> &BlockMatchParams {
        &self.params
    }

    /// Matches a rectified grey pair into `out` (left-image disparity, px, NaN = no output).
    ///
    /// # Errors
    /// The images or `out` differ in size, the disparity range does not fit the width, or the
    /// image is smaller than the window.
    pub fn compute(
        &mut self,
        left: &ImageView<'_, u8>,
        right: &ImageView<'_, u8>,
        out: &mut ImageViewMut<'_, f32>,
    ) -> Result<(), StereoError> {
        let p = self.params;
        check_sizes(left, right, out)?;
        let (w, h) = (left.width(), left.height());
        let bs = p.block_size as usize;
        if h < bs || w < bs {
            return Err(StereoError::ImageTooSmall {
                size: left.size(),
                window: bs,
                name: "block_size",
            });
        }
        let geo = Geometry::new(&p, w)?;
        self.prefilter(left, right);
        let use_u16 = u64::from(p.block_size).pow(2) * 2 * u64::from(p.prefilter_cap) <= 65535;
        let rows = band_rows(h);
        let nbands = h.div_ceil(rows);
        let (pf_l, pf_r, isa) = (&self.pf_l, &self.pf_r, self.isa);
        if use_u16 {
            self.bands16.resize_with(nbands, Band::default);
            out.par_row_bands_mut(rows)
                .zip(self.bands16.par_iter_mut())
                .for_each(|((y0, mut o), band)| {
                    #[cfg(target_arch = "x86_64")]
                    if isa >= Isa::Avx512 && avx512::fits(&geo) {
                        // SAFETY: `Isa::Avx512` is only held after `Isa::available` probed
                        // AVX-512F and AVX-512BW; `fits` was checked.
                        unsafe { avx512::run_band_u16(&p, &geo, pf_l, pf_r, y0, &mut o, band) };
                        return;
                    }
                    #[cfg(target_arch = "x86_64")]
                    if isa >= Isa::Avx2 {
                        // SAFETY: `Isa::Avx2` is only held after `Isa::available` probed AVX2.
                        unsafe { avx2::run_band_u16(&p, &geo, pf_l, pf_r, y0, &mut o, band) };
                        return;
                    }
                    band_u16(isa, isa, &p, &geo, pf_l, pf_r, y0, &mut o, band);
                });
        } else {
            self.bands32.resize_with(nbands, Band::default);
            out.par_row_bands_mut(rows)
                .zip(self.bands32.par_iter_mut())
                .for_each(|((y0, mut o), band)| {
                    band_u32(isa, isa, &p, &geo, pf_l, pf_r, y0, &mut o, band)
                });
        }
        post::speckle_filter(
            out,
            p.speckle_window_size,
            p.speckle_range_px,
            &mut self.speckle,
        );
        Ok(())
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

    fn prefilter(&mut self, left: &ImageView<'_, u8>, right: &ImageView<'_, u8>) {
        let (w, h) = (left.width(), left.height());
        if self.pf_l.size() != left.size() {
            self.pf_l = Image::new(w, h);
            self.pf_r = Image::new(w, h);
        }
        let cap = self.params.prefilter_cap as i32;
        let isa = self.isa;
        for (src, dst) in [(left, &mut self.pf_l), (right, &mut self.pf_r)] {
            match self.params.prefilter {
                Prefilter::XSobel => {
                    dst.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
                        for i in 0..band.height() {
                            let y = y0 + i;
                            let (p, n) = (y.saturating_sub(1), (y + 1).min(h - 1));
                            kernels::xsobel_row(
                                isa,
                                src.row(p),
                                src.row(y),
                                src.row(n),
                                cap,
                                band.row_mut(i),
                            );
                        }
                    });
                }
                Prefilter::NormalizedResponse { size } => {
                    normalized_response(src, dst, size as usize, cap, &mut self.integral);
                }
            }
        }
    }
}

/// OpenCV `prefilterNorm`: `((4c + 4-neighbours)·g·s − Σwindow·s) >> 10`, clamped to ±cap
/// and offset by cap, with `g = size²/8`, `s = (1024 + g)/(2g)` (integer divisions;
/// `8·g·s ≈ size²·s`, so the response is the pixel's contrast with its window's mean);
/// borders are replicated for the neighbours and the window alike.
fn normalized_response(
    src: &ImageView<'_, u8>,
    dst: &mut Image<u8>,
    size: usize,
    cap: i32,
    ii: &mut Vec<u32>,
) {
    let (w, h) = (src.width(), src.height());
    if w == 0 || h == 0 {
        return;
    }
    let r = size / 2;
    // Integral image of the source padded by `r` replicated pixels on every side. Sums wrap
    // (`u32`); a window's sum is far below 2³², so the wrapped differences are exact.
    let (pw, ph) = (w + 2 * r, h + 2 * r);
    let w1 = pw + 1;
    ii.clear();
    ii.resize(w1 * (ph + 1), 0);
    let clamp = |v: usize, n: usize| v.saturating_sub(r).min(n - 1);
    for py in 0..ph {
        let row = src.row(clamp(py, h));
        let mut s = 0u32;
        for px in 0..pw {
            s = s.wrapping_add(u32::from(row[clamp(px, w)]));
            ii[(py + 1) * w1 + px + 1] = ii[py * w1 + px + 1].wrapping_add(s);
        }
    }
    let g = (size * size / 8) as i64;
    let scale_s = (1024 + g) / (g * 2);
    let scale_g = g * scale_s;
    let at = |x: usize, y: usize| i64::from(src.row(y)[x]);
    for y in 0..h {
        let (up, down) = (y.saturating_sub(1), (y + 1).min(h - 1));
        let out = dst.row_mut(y);
        #[allow(clippy::needless_range_loop)]
        for x in 0..w {
            // Padded rows y..=y + 2r, columns x..=x + 2r: the window around (x, y).
            let (x1, y1) = (x + 2 * r + 1, y + 2 * r + 1);
            let sum = ii[y1 * w1 + x1]
                .wrapping_sub(ii[y * w1 + x1])
                .wrapping_sub(ii[y1 * w1 + x])
                .wrapping_add(ii[y * w1 + x]);
            let c = at(x, y) * 4
                + at(x.saturating_sub(1), y)
                + at((x + 1).min(w - 1), y)
                + at(x, up)
                + at(x, down);
            let v = ((c * scale_g - i64::from(sum) * scale_s) >> 10) as i32;
            out[x] = (v.clamp(-cap, cap) + cap) as u8;
        }
    }
}

pub(crate) fn check_sizes(
    left: &ImageView<'_, u8>,
    right: &ImageView<'_, u8>,
    out: &ImageViewMut<'_, f32>,
) -> Result<(), StereoError> {
    if left.size() != right.size() {
        return Err(StereoError::SizeMismatch {
            what: "left/right images",
            left: left.size(),
            right: right.size(),
        });
    }
    if out.size() != left.size() {
        return Err(StereoError::SizeMismatch {
            what: "left image/output",
            left: left.size(),
            right: out.size(),
        });
    }
    Ok(())
}

/// Where costs are computed: left columns `x0..x1` see only right pixels inside the image for
/// every disparity (OpenCV `getValidDisparityROI`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Geometry {
    nd: usize,
    min_d: i64,
    x0: usize,
    x1: usize,
    half: usize,
    /// Padding of the right rows (and right winners) so that `x − d` may be negative.
    pad: usize,
}

impl Geometry {
    fn new(p: &BlockMatchParams, w: usize) -> Result<Self, StereoError> {
        let nd = p.num_disparities as usize;
        let min_d = i64::from(p.min_disparity);
        let max_d = min_d + nd as i64 - 1;
        let x0 = if p.match_left_border { 0 } else { max_d.max(0) };
        let x1 = (w as i64).min(w as i64 + min_d);
        let half = (p.block_size / 2) as usize;
        if x1 - x0 < p.block_size as i64 {
            return Err(StereoError::RangeWiderThanImage {
                num_disparities: p.num_disparities,
                min_disparity: p.min_disparity,
                needed: (x0 + p.block_size as i64 + (w as i64 - x1)) as usize,
                width: w,
            });
        }
        let pad = nd + p.min_disparity.unsigned_abs() as usize + 1;
        Ok(Self {
            nd,
            min_d,
            x0: x0 as usize,
            x1: x1 as usize,
            half,
            pad,
        })
    }
}

#[inline(always)]
fn band_u16_impl(
    isa: Isa,
    p: &BlockMatchParams,
    g: &Geometry,
    pf_l: &Image<u8>,
    pf_r: &Image<u8>,
    y0: usize,
    out: &mut ImageViewMut<'_, f32>,
    b: &mut Band<u16>,
) {
    run_band(isa, p, g, pf_l, pf_r, y0, out, b);
}
#[inline(always)]
fn band_u32_impl(
    isa: Isa,
    p: &BlockMatchParams,
    g: &Geometry,
    pf_l: &Image<u8>,
    pf_r: &Image<u8>,
    y0: usize,
    out: &mut ImageViewMut<'_, f32>,
    b: &mut Band<u32>,
) {
    run_band(isa, p, g, pf_l, pf_r, y0, out, b);
}
// The whole band loop (winner search, uniqueness, texture) is compiled per instruction set too.
cpu::kernels!(band_u16_impl => band_u16_scalar, band_u16_sse41, band_u16_avx2, band_u16;
    (isa2: Isa, p: &BlockMatchParams, g: &Geometry, pf_l: &Image<u8>, pf_r: &Image<u8>, y0: usize, out: &mut ImageViewMut<'_, f32>, b: &mut Band<u16>));
cpu::kernels!(band_u32_impl => band_u32_scalar, band_u32_sse41, band_u32_avx2, band_u32;
    (isa2: Isa, p: &BlockMatchParams, g: &Geometry, pf_l: &Image<u8>, pf_r: &Image<u8>, y0: usize, out: &mut ImageViewMut<'_, f32>, b: &mut Band<u32>));

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn run_band<T: AccKernels>(
    isa: Isa,
    p: &BlockMatchParams,
    g: &Geometry,
    pf_l: &Image<u8>,
    pf_r: &Image<u8>,
    y0: usize,
    out: &mut ImageViewMut<'_, f32>,
    b: &mut Band<T>,
) {
    let (w, h) = (pf_l.width(), pf_l.height());
    let (nd, half) = (g.nd, g.half);
    let ncols = g.x1 - g.x0;
    let cap = p.prefilter_cap as u8;
    b.colsum.clear();
    b.colsum.resize(ncols * nd, T::default());
    b.tex.clear();
    b.tex.resize(ncols, 0);
    b.acc.resize(nd, T::default());
    let pad = g.pad;
    b.rcost.resize(w + 2 * pad, T::MAX);
    b.rj.resize(w + 2 * pad, 0);
    b.rp.resize(w + 2 * pad, 0);
    if b.idx.len() != nd {
        b.idx = (0..nd as u16).collect();
    }
    b.lr_resize(w);
    let bh = out.height();
    for i in 0..bh {
        out.row_mut(i).fill(f32::NAN);
    }
    let ylo = y0.max(half);
    let yhi = (y0 + bh).min(h - half);
    if ylo >= yhi {
        return;
    }
    // The right pixel compared with left column x0 at j = 0 is x0 − max_d, at `pad + x0 − max_d`
    // in the padded (border-replicated) right row.
    let rstart = (pad as i64 + g.x0 as i64 - (g.min_d + nd as i64 - 1)) as usize;
    let add_row = |b: &mut Band<T>, y: usize, add: bool| {
        let l = &pf_l.row(y)[g.x0..g.x1];
        let src = pf_r.row(y);
        b.rp[..pad].fill(src[0]);
        b.rp[pad..pad + w].copy_from_slice(src);
        b.rp[pad + w..].fill(src[w - 1]);
        let r = &b.rp[rstart..rstart + ncols + nd - 1];
        T::colsum(isa, &mut b.colsum, l, r, nd, add);
        for (t, &v) in b.tex.iter_mut().zip(l) {
            let a = u32::from(v.abs_diff(cap));
            *t = if add { *t + a } else { *t - a };
        }
    };
    for y in ylo - half..=ylo + half {
        add_row(b, y, true);
    }
    for y in ylo..yhi {
        if y > ylo {
            add_row(b, y + half, true);
            add_row(b, y - half - 1, false);
        }
        let row = out.row_mut(y - y0);
        b.lr_row_start(p);
        // Horizontal box: acc = Σ colsum over columns c−half..=c+half (c relative to x0).
        b.acc.fill(T::default());
        let mut tsum = 0u32;
        for c in 0..2 * half {
            let (acc, cs) = (&mut b.acc, &b.colsum[c * nd..(c + 1) * nd]);
            for (a, &v) in acc.iter_mut().zip(cs) {
                *a = a.wadd(v);
            }
            tsum += b.tex[c];
        }
        for c in half..ncols - half {
            let addc = c + half;
            let add = &b.colsum[addc * nd..(addc + 1) * nd];
            tsum += b.tex[addc];
            let minv = if c > half {
                let subc = c - half - 1;
                tsum -= b.tex[subc];
                let sub = &b.colsum[subc * nd..(subc + 1) * nd];
                T::box_step(isa, &mut b.acc, add, sub)
            } else {
                let mut m = T::MAX;
                for (a, &v) in b.acc.iter_mut().zip(add) {
                    *a = a.wadd(v);
                    m = m.min(*a);
                }
                m
            };
            let x = g.x0 + c;
            // Right-image winners over the contiguous right pixels x − max_d ..= x − min_d.
            if p.lr_max_diff.is_some() && p.lr_right == RightDisparities::AllCosts {
                let xr0 = (pad as i64 + x as i64 - (g.min_d + nd as i64 - 1)) as usize;
                T::right_update(
                    isa,
                    &mut b.rcost[xr0..xr0 + nd],
                    &mut b.rj[xr0..xr0 + nd],
                    &b.acc,
                    &b.idx,
                );
            }
            if tsum < p.texture_threshold {
                continue;
            }
            if let Some(win) = wta_at(p, g, &b.acc, x, minv) {
                row[x] = win.d;
                b.note_winner(x, win);
            }
        }
        b.lr_finish_row(isa, p, g, row);
    }
}

/// A pixel's output: sub-pixel disparity `d`, integer winner `k` and its cost.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Win {
    pub(crate) d: f32,
    pub(crate) k: i32,
    pub(crate) cost: u32,
}

impl<T: Acc> Band<T> {
    /// Sizes the left–right buffers for rows `w` wide.
    fn lr_resize(&mut self, w: usize) {
        self.rdisp.resize(w, i32::MIN);
        self.rwcost.resize(w, u32::MAX);
    }

    /// Clears the left–right bookkeeping before a row.
    fn lr_row_start(&mut self, p: &BlockMatchParams) {
        if p.lr_max_diff.is_none() {
            return;
        }
        self.rdisp.fill(i32::MIN);
        match p.lr_right {
            RightDisparities::AllCosts => self.rcost.fill(T::MAX),
            RightDisparities::LeftWinners => self.rwcost.fill(u32::MAX),
        }
    }

    /// Records the output of pixel `x` for [`RightDisparities::LeftWinners`]: it claims right
    /// pixel `x − k` if its cost is below the holder's (the leftmost wins a tie, as `x` grows).
    #[inline(always)]
    fn note_winner(&mut self, x: usize, win: Win) {
        claim(&mut self.rwcost, &mut self.rdisp, x, win);
    }

    /// The left–right check of a finished row (nothing when it is off).
    fn lr_finish_row(&mut self, isa: Isa, p: &BlockMatchParams, g: &Geometry, row: &mut [f32]) {
        let Some(maxdiff) = p.lr_max_diff else {
            return;
        };
        if p.lr_right == RightDisparities::AllCosts {
            let (nd, pad) = (g.nd, g.pad);
            for (xr, r) in self.rdisp.iter_mut().enumerate() {
                if self.rcost[pad + xr] != T::MAX {
                    *r = (g.min_d + (nd - 1 - self.rj[pad + xr] as usize) as i64) as i32;
                }
            }
        }
        post::lr_check_row_isa(isa, row, &self.rdisp, maxdiff);
    }
}

/// [`Band::note_winner`] on the band's `rwcost` / `rdisp` borrowed apart from the rest (so that
/// a kernel holding other fields of the band can call it).
#[inline(always)]
fn claim(rwcost: &mut [u32], rdisp: &mut [i32], x: usize, win: Win) {
    // A right pixel outside the row (none for this matcher's winners) wraps to an index
    // `get_mut` rejects.
    let xr = (x as i64 - i64::from(win.k)) as usize;
    if let Some(c) = rwcost.get_mut(xr)
        && win.cost < *c
    {
        *c = win.cost;
        rdisp[xr] = win.k;
    }
}

/// The reference winner of pixel `x` from its box sums `acc` (`minv = min acc`): the left-border
/// cut, the first minimum, the uniqueness test and parabola sub-pixel; `None` = no output.
#[inline(always)]
fn wta_at<T: Acc>(p: &BlockMatchParams, g: &Geometry, acc: &[T], x: usize, minv: T) -> Option<Win> {
    let nd = g.nd;
    // Left border: only disparities with the right window inside the image (j ≥ jlo).
    let kmax = x as i64 - g.half as i64 - g.min_d;
    if kmax < 1 {
        return None;
    }
    let jlo = (nd as i64 - 1 - kmax).max(0) as usize;
    wta(p, g, acc, jlo, minv)
}

/// [`wta_at`] after the left-border cut: the winner among `acc[jlo..]`.
#[inline(always)]
fn wta<T: Acc>(p: &BlockMatchParams, g: &Geometry, acc: &[T], jlo: usize, minv: T) -> Option<Win> {
    let nd = g.nd;
    let acc = &acc[jlo..];
    let minv = if jlo > 0 {
        acc.iter().copied().min().unwrap_or(minv)
    } else {
        minv
    };
    let bj = first_eq(acc, minv)?;
    let mu = minv.to_u32();
    let ur = p.uniqueness_ratio;
    if ur > 0 {
        let thresh = mu + mu * ur / 100;
        let mut second = T::MAX;
        for &v in &acc[..bj.saturating_sub(1)] {
            second = second.min(v);
        }
        for &v in acc.get(bj + 2..).unwrap_or(&[]) {
            second = second.min(v);
        }
        if second != T::MAX && second.to_u32() <= thresh {
            return None;
        }
    }
    let k = g.min_d + (nd - 1 - (bj + jlo)) as i64;
    let mut d = k as f32;
    if p.subpixel && bj > 0 && bj + 1 < acc.len() {
        // Cost at d − 1 is j + 1; at d + 1 is j − 1.
        d += post::parabola_offset(
            acc[bj + 1].to_u32() as f32,
            mu as f32,
            acc[bj - 1].to_u32() as f32,
        );
    }
    Some(Win {
        d,
        k: k as i32,
        cost: mu,
    })
}

#[cfg(test)]
pub(crate) mod tests;
