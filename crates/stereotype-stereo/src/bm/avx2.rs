//! Hand-written AVX2 block-matching band (16-bit lanes, OpenCV's layout): for each row the
//! column sums over the whole disparity range live in `u16` vectors, 16 disparities per
//! register. One fused pass per row updates a column's sums with the entering and the leaving
//! image row, adds them into the horizontal box and subtracts the column that leaves the box,
//! and tracks the running minimum; the winner-take-all (first minimum, uniqueness, sub-pixel)
//! and the right-image winners for the left–right check then read the box sums of that pixel.
//!
//! Every operation is exact integer arithmetic (the `u16` sums never leave the lane range, see
//! the `use_u16` rule in `BlockMatcher::compute`), so the output equals the reference band
//! ([`super::run_band`] with `Isa::Scalar`) bit for bit; `tests` checks it on random and
//! Middlebury data.

use std::arch::x86_64::*;

use stereotype_core::{Image, ImageViewMut};

use super::{Band, BlockMatchParams, Geometry, Win, claim};
use crate::cpu::Isa;
use crate::post;
use crate::post::RightDisparities;

/// One 16-lane chunk of `|l − r|` for `r` at `p` (16 bytes) and a broadcast `l`.
///
/// # Safety
/// `p` must point at 16 readable bytes.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn absdiff16(p: *const u8, l: __m256i) -> __m256i {
    // SAFETY: the caller guarantees 16 readable bytes at `p`; `loadu` has no alignment need.
    let r = unsafe { _mm256_cvtepu8_epi16(_mm_loadu_si128(p.cast())) };
    _mm256_abs_epi16(_mm256_sub_epi16(r, l))
}

/// All-ones at 255..=257, zero elsewhere: the window `NEAR[256 − bj ..]` over the disparity
/// lanes is all-ones exactly at the winner `bj` and its two neighbours (lane `j` reads
/// `NEAR[256 − bj + j]`); `bj < nd ≤ 256` keeps the window inside the table. The register
/// bands (AVX2 and AVX-512) OR it into the sums to leave those lanes out of the uniqueness test.
#[repr(align(64))]
pub(super) struct Near(pub(super) [u16; 512]);
pub(super) static NEAR: Near = {
    let mut t = [0u16; 512];
    t[255] = u16::MAX;
    t[256] = u16::MAX;
    t[257] = u16::MAX;
    Near(t)
};

/// Horizontal minimum of 16 `u16` lanes (a safe `#[target_feature]` function, Rust ≥ 1.86 as
/// the rest of the workspace's SIMD code; callable only from AVX2 code).
#[target_feature(enable = "avx2")]
#[inline]
fn hmin16(v: __m256i) -> u16 {
    let m = _mm_min_epu16(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
    (_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xffff) as u16
}

/// The AVX2 band of [`super::run_band`] for `u16` lanes (same arguments, same output): the
/// register version for up to 128 disparities, else the one keeping the box sums in memory.
///
/// # Safety
/// The CPU must support AVX2 (callers hold an `Isa::Avx2` from `Isa::available`).
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn run_band_u16(
    p: &BlockMatchParams,
    g: &Geometry,
    pf_l: &Image<u8>,
    pf_r: &Image<u8>,
    y0: usize,
    out: &mut ImageViewMut<'_, f32>,
    b: &mut Band<u16>,
) {
    // SAFETY (all arms): AVX2 is available (this function's own precondition).
    unsafe {
        match g.nd / 16 {
            1 => run_band_reg::<1>(p, g, pf_l, pf_r, y0, out, b),
            2 => run_band_reg::<2>(p, g, pf_l, pf_r, y0, out, b),
            3 => run_band_reg::<3>(p, g, pf_l, pf_r, y0, out, b),
            4 => run_band_reg::<4>(p, g, pf_l, pf_r, y0, out, b),
            5 => run_band_reg::<5>(p, g, pf_l, pf_r, y0, out, b),
            6 => run_band_reg::<6>(p, g, pf_l, pf_r, y0, out, b),
            7 => run_band_reg::<7>(p, g, pf_l, pf_r, y0, out, b),
            8 => run_band_reg::<8>(p, g, pf_l, pf_r, y0, out, b),
            _ => run_band_mem(p, g, pf_l, pf_r, y0, out, b),
        }
    }
}

/// The memory variant: box sums of any disparity count in `b.acc`.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments, clippy::too_many_lines)]
pub(crate) unsafe fn run_band_mem(
    p: &BlockMatchParams,
    g: &Geometry,
    pf_l: &Image<u8>,
    pf_r: &Image<u8>,
    y0: usize,
    out: &mut ImageViewMut<'_, f32>,
    b: &mut Band<u16>,
) {
    let Some((ylo, yhi, rstart)) = band_setup(p, g, pf_l, pf_r, y0, out, b) else {
        return;
    };
    let (nd, half, pad) = (g.nd, g.half, g.pad);
    let bs = 2 * half + 1;
    let nch = nd / 16;
    let ncols = g.x1 - g.x0;
    let cap = p.prefilter_cap as u8;
    b.acc.clear();
    b.acc.resize(nd, 0);
    let ur = p.uniqueness_ratio;
    let all_costs = p.lr_max_diff.is_some() && p.lr_right == RightDisparities::AllCosts;
    let ones = _mm256_set1_epi16(-1);
    let iota = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    for y in ylo..yhi {
        let (l_add, sub, bufs) = row_start(p, g, pf_l, pf_r, y, ylo, rstart, b);
        let RowBufs {
            tex,
            rcost,
            rj,
            rdisp,
            rwcost,
            ra,
            rs,
            cs0,
            acc,
        } = bufs;
        let row = out.row_mut(y - y0);
        acc.fill(0);
        // The accumulator holds `nd` lanes (the column sums and right rows: `row_start`).
        assert!(acc.len() == nd && nd.is_multiple_of(16));
        let accp = acc.as_mut_ptr();
        let mut tsum = 0u32;
        for c in 0..ncols {
            texture_step(tex, c, l_add, sub, cap, bs, &mut tsum);
            let la = _mm256_set1_epi16(i16::from(l_add[c]));
            let ls = _mm256_set1_epi16(i16::from(sub.map_or(0, |s| s[c])));
            let mut vmin = ones;
            // SAFETY: `c < ncols` and `k < nch` give `c·nd + 16k + 15 < ncols·nd` (column sums),
            // `(c − bs)·nd + 16k + 15` likewise, `16k + 15 < nd` (accumulator) and
            // `rstart + c + 16k + 15 ≤ rstart + ncols + nd − 2` (right rows), all asserted above.
            unsafe {
                let cs = cs0.add(c * nd);
                for k in 0..nch {
                    let o = 16 * k;
                    let mut v = _mm256_loadu_si256(cs.add(o).cast());
                    v = _mm256_add_epi16(v, absdiff16(ra.add(c + o), la));
                    if sub.is_some() {
                        v = _mm256_sub_epi16(v, absdiff16(rs.add(c + o), ls));
                    }
                    _mm256_storeu_si256(cs.add(o).cast(), v);
                    let mut a = _mm256_add_epi16(_mm256_loadu_si256(accp.add(o).cast()), v);
                    if c >= bs {
                        let old = _mm256_loadu_si256(cs0.add((c - bs) * nd + o).cast());
                        a = _mm256_sub_epi16(a, old);
                    }
                    _mm256_storeu_si256(accp.add(o).cast(), a);
                    vmin = _mm256_min_epu16(vmin, a);
                }
            }
            if c + 1 < bs {
                continue;
            }
            let x = g.x0 + c - half;
            if all_costs {
                let xr0 = (pad as i64 + x as i64 - (g.min_d + nd as i64 - 1)) as usize;
                assert!(xr0 + nd <= rcost.len());
                // SAFETY: `xr0 + nd ≤ rcost.len() = rj.len()` (asserted) and `16k + 15 < nd`.
                unsafe {
                    let rc = rcost.as_mut_ptr().add(xr0);
                    let rj = rj.as_mut_ptr().add(xr0);
                    for k in 0..nch {
                        let o = 16 * k;
                        let a = _mm256_loadu_si256(accp.add(o).cast());
                        let cur = _mm256_loadu_si256(rc.add(o).cast());
                        // a < cur (unsigned) ⇔ max(a, cur) ≠ a.
                        let lt =
                            _mm256_xor_si256(_mm256_cmpeq_epi16(_mm256_max_epu16(a, cur), a), ones);
                        let idx = _mm256_add_epi16(iota, _mm256_set1_epi16(o as i16));
                        let oldj = _mm256_loadu_si256(rj.add(o).cast());
                        _mm256_storeu_si256(rj.add(o).cast(), _mm256_blendv_epi8(oldj, idx, lt));
                        _mm256_storeu_si256(rc.add(o).cast(), _mm256_min_epu16(a, cur));
                    }
                }
            }
            let Some(jlo) = candidates(p, g, x, tsum) else {
                continue;
            };
            let acc = &acc[..];
            if jlo > 0 {
                // Left border (`match_left_border`): the reference winner over `acc[jlo..]`.
                if let Some(win) = super::wta(p, g, acc, jlo, hmin16(vmin)) {
                    row[x] = win.d;
                    claim(rwcost, rdisp, x, win);
                }
                continue;
            }
            let minv = hmin16(vmin);
            let mv = _mm256_set1_epi16(minv as i16);
            let mut bj = usize::MAX;
            // SAFETY: `16k + 15 < nd = acc.len()`.
            unsafe {
                for k in 0..nch {
                    let a = _mm256_loadu_si256(acc.as_ptr().add(16 * k).cast());
                    let m = _mm256_movemask_epi8(_mm256_cmpeq_epi16(a, mv)) as u32;
                    if m != 0 {
                        bj = 16 * k + (m.trailing_zeros() / 2) as usize;
                        break;
                    }
                }
            }
            if bj == usize::MAX {
                continue;
            }
            let mu = u32::from(minv);
            if ur > 0 {
                let th = _mm256_set1_epi16((mu + mu * ur / 100).min(65535) as u16 as i16);
                let mut reject = false;
                // SAFETY: as above.
                unsafe {
                    for k in 0..nch {
                        let a = _mm256_loadu_si256(acc.as_ptr().add(16 * k).cast());
                        // a ≤ th and a ≠ u16::MAX (the reference's "no second" sentinel).
                        let le = _mm256_cmpeq_epi16(_mm256_min_epu16(a, th), a);
                        let m = _mm256_andnot_si256(_mm256_cmpeq_epi16(a, ones), le);
                        let mut bits = _mm256_movemask_epi8(m) as u32;
                        let base = 16 * k;
                        if base <= bj + 1 && bj < base + 17 {
                            for e in [bj.wrapping_sub(1), bj, bj + 1] {
                                if (base..base + 16).contains(&e) {
                                    bits &= !(3u32 << (2 * (e - base)));
                                }
                            }
                        }
                        if bits != 0 {
                            reject = true;
                            break;
                        }
                    }
                }
                if reject {
                    continue;
                }
            }
            let mut off = 0.0;
            if p.subpixel && bj > 0 && bj + 1 < nd {
                off = post::parabola_offset(
                    f32::from(acc[bj + 1]),
                    mu as f32,
                    f32::from(acc[bj - 1]),
                );
            }
            write_winner(g, row, rwcost, rdisp, x, bj, mu, off);
        }
        b.lr_finish_row(Isa::Avx2, p, g, row);
    }
}

/// Everything of a band before the first row's fused pass: buffer sizes, NaN rows, and the
/// column sums of rows `ylo − half .. ylo + half − 1`. Returns `(ylo, yhi, rstart)`, or `None`
/// when the band has no output row.
pub(super) fn band_setup(
    p: &BlockMatchParams,
    g: &Geometry,
    pf_l: &Image<u8>,
    pf_r: &Image<u8>,
    y0: usize,
    out: &mut ImageViewMut<'_, f32>,
    b: &mut Band<u16>,
) -> Option<(usize, usize, usize)> {
    let (w, h) = (pf_l.width(), pf_l.height());
    let (nd, half, pad) = (g.nd, g.half, g.pad);
    let ncols = g.x1 - g.x0;
    let cap = p.prefilter_cap as u8;
    b.colsum.clear();
    b.colsum.resize(ncols * nd, 0);
    b.tex.clear();
    b.tex.resize(ncols, 0);
    b.rcost.resize(w + 2 * pad, u16::MAX);
    b.rj.resize(w + 2 * pad, 0);
    b.rp.resize(w + 2 * pad, 0);
    b.rp2.resize(w + 2 * pad, 0);
    b.lr_resize(w);
    for i in 0..out.height() {
        out.row_mut(i).fill(f32::NAN);
    }
    let ylo = y0.max(half);
    let yhi = (y0 + out.height()).min(h - half);
    if ylo >= yhi {
        return None;
    }
    let rstart = (pad as i64 + g.x0 as i64 - (g.min_d + nd as i64 - 1)) as usize;
    for y in ylo - half..ylo + half {
        fill_padded(&mut b.rp, pf_r, y, pad);
        let l = &pf_l.row(y)[g.x0..g.x1];
        let r = &b.rp[rstart..rstart + ncols + nd - 1];
        super::kernels::colsum_u16(crate::cpu::Isa::Avx2, &mut b.colsum, l, r, nd, true);
        for (t, &v) in b.tex.iter_mut().zip(l) {
            *t += u32::from(v.abs_diff(cap));
        }
    }
    Some((ylo, yhi, rstart))
}

/// Row `y` of the prefiltered right image with `pad` replicated pixels on each side.
fn fill_padded(dst: &mut [u8], pf_r: &Image<u8>, y: usize, pad: usize) {
    let src = pf_r.row(y);
    let w = src.len();
    dst[..pad].fill(src[0]);
    dst[pad..pad + w].copy_from_slice(src);
    dst[pad + w..].fill(src[w - 1]);
}

/// All-ones below index 128, zero from there: the window `BORDER[128 − jlo ..]` over the
/// disparity lanes is all-ones exactly at the lanes `j < jlo` of the left border
/// (`1 ≤ jlo < nd ≤ 128`).
#[repr(align(32))]
struct Border([u16; 256]);
static BORDER: Border = {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 128 {
        t[i] = u16::MAX;
        i += 1;
    }
    Border(t)
};

/// The winner of one pixel from its box sums `a` (lanes below `jlo` already `u16::MAX`):
/// `(bj, min cost, sub-pixel offset)`, or `None` when the uniqueness test rejects it — the
/// reference `super::wta` (first minimum, no other sum more than one lane away within `ur`
/// percent, parabola through both neighbours when they lie in `jlo..nd`). Sums are at most
/// 65534 (`use_u16`: `block² · 2 · cap ≤ 65535`, an even product), so `u16::MAX` marks a lane
/// that is no candidate, as it is the reference's "no second" value.
///
/// With `BORDER`, lane `j` is OR-ed with `bw[j]` wherever it is read (`bw` all-ones below
/// `jlo`), so the sums themselves stay in their registers.
#[target_feature(enable = "avx2")]
#[inline]
fn pick<const N: usize, const BORDER: bool>(
    acc: &[__m256i; N],
    bw: &[u16],
    jlo: usize,
    ur: u32,
    subpixel: bool,
    spill: &mut [u16; 128],
) -> Option<(usize, u32, f32)> {
    let nd = 16 * N;
    assert!(!BORDER || bw.len() == nd);
    let lane = |k: usize| {
        if BORDER {
            // SAFETY: `16k + 15 < nd = bw.len()` (asserted).
            let e = unsafe { _mm256_loadu_si256(bw.as_ptr().add(16 * k).cast()) };
            _mm256_or_si256(acc[k], e)
        } else {
            acc[k]
        }
    };
    let a: [__m256i; N] = std::array::from_fn(lane);
    let mut vmin = a[0];
    for &x in &a[1..] {
        vmin = _mm256_min_epu16(vmin, x);
    }
    let minv = hmin16(vmin);
    let mv = _mm256_set1_epi16(minv as i16);
    let mut bj = usize::MAX;
    for (k, &x) in a.iter().enumerate() {
        let m = _mm256_movemask_epi8(_mm256_cmpeq_epi16(x, mv)) as u32;
        if m != 0 {
            bj = 16 * k + (m.trailing_zeros() / 2) as usize;
            break;
        }
    }
    if bj == usize::MAX {
        return None;
    }
    let mu = u32::from(minv);
    if ur > 0 {
        // The smallest sum outside `bj − 1 ..= bj + 1`: those three lanes are OR-ed to
        // `u16::MAX` with a window of `NEAR`, so the minimum is `u16::MAX` when no other sum
        // exists — the reference's "no second" case.
        let ex = &NEAR.0[256 - bj..256 - bj + nd];
        let ones = _mm256_set1_epi16(-1);
        let mut m = ones;
        for (k, &x) in a.iter().enumerate() {
            // SAFETY: `16k + 15 < nd = ex.len()`.
            let e = unsafe { _mm256_loadu_si256(ex.as_ptr().add(16 * k).cast()) };
            m = _mm256_min_epu16(m, _mm256_or_si256(x, e));
        }
        let second = u32::from(hmin16(m));
        if second != u32::from(u16::MAX) && second <= mu + mu * ur / 100 {
            return None;
        }
    }
    let mut off = 0.0;
    if subpixel && bj > jlo && bj + 1 < nd {
        for (k, &x) in a.iter().enumerate() {
            // SAFETY: `16k + 15 < nd ≤ 128 = spill.len()`.
            unsafe { _mm256_storeu_si256(spill.as_mut_ptr().add(16 * k).cast(), x) };
        }
        off = post::parabola_offset(
            f32::from(spill[bj + 1]),
            mu as f32,
            f32::from(spill[bj - 1]),
        );
    }
    Some((bj, mu, off))
}

/// One row's working set of a register band: the band's buffers borrowed apart (so the
/// compiler may keep their pointers in registers across the kernels' raw stores) and the
/// pointers the fused pass walks.
pub(super) struct RowBufs<'a> {
    pub(super) tex: &'a mut [u32],
    pub(super) rcost: &'a mut [u16],
    pub(super) rj: &'a mut [u16],
    pub(super) rdisp: &'a mut [i32],
    pub(super) rwcost: &'a mut [u32],
    /// The padded right rows entering (`ra`) and leaving (`rs`) the window, from `rstart`.
    pub(super) ra: *const u8,
    pub(super) rs: *const u8,
    /// The column sums, `ncols · nd` lanes.
    pub(super) cs0: *mut u16,
    /// The box sums of the memory band (the register bands keep theirs in registers).
    pub(super) acc: &'a mut [u16],
}

/// The start of output row `y` of a register band: the padded right rows entering (`y + half`)
/// and, past the band's first row, leaving (`y − half − 1`) filled, the left–right bookkeeping
/// cleared, every length the fused pass relies on asserted. Returns the left rows entering and
/// leaving and the row's buffers.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn row_start<'a, 'b>(
    p: &BlockMatchParams,
    g: &Geometry,
    pf_l: &'a Image<u8>,
    pf_r: &Image<u8>,
    y: usize,
    ylo: usize,
    rstart: usize,
    b: &'b mut Band<u16>,
) -> (&'a [u8], Option<&'a [u8]>, RowBufs<'b>) {
    let (w, nd, half, pad) = (pf_l.width(), g.nd, g.half, g.pad);
    let ncols = g.x1 - g.x0;
    fill_padded(&mut b.rp, pf_r, y + half, pad);
    let l_add = &pf_l.row(y + half)[g.x0..g.x1];
    let sub = if y > ylo {
        fill_padded(&mut b.rp2, pf_r, y - half - 1, pad);
        Some(&pf_l.row(y - half - 1)[g.x0..g.x1])
    } else {
        None
    };
    b.lr_row_start(p);
    assert!(rstart + ncols + nd - 1 <= b.rp.len() && b.rp.len() == b.rp2.len());
    assert!(b.colsum.len() == ncols * nd && b.tex.len() == ncols);
    assert!(l_add.len() == ncols && sub.is_none_or(|s| s.len() == ncols));
    assert!(b.rcost.len() == w + 2 * pad && b.rj.len() == w + 2 * pad);
    let Band {
        colsum,
        tex,
        rcost,
        rj,
        rp,
        rp2,
        rdisp,
        rwcost,
        acc,
        ..
    } = b;
    let bufs = RowBufs {
        acc,
        tex: &mut tex[..ncols],
        rcost,
        rj,
        rdisp,
        rwcost,
        ra: rp[rstart..].as_ptr(),
        rs: rp2[rstart..].as_ptr(),
        cs0: colsum.as_mut_ptr(),
    };
    (l_add, sub, bufs)
}

/// Column `c`'s texture sum (`Σ |prefiltered − cap|` over the window's rows) updated with the
/// rows entering and leaving, and the window's total `tsum` slid to it.
#[inline(always)]
pub(super) fn texture_step(
    tex: &mut [u32],
    c: usize,
    l_add: &[u8],
    sub: Option<&[u8]>,
    cap: u8,
    bs: usize,
    tsum: &mut u32,
) {
    let t = tex[c] + u32::from(l_add[c].abs_diff(cap));
    let t = match sub {
        Some(s) => t - u32::from(s[c].abs_diff(cap)),
        None => t,
    };
    tex[c] = t;
    *tsum += t;
    if c >= bs {
        *tsum -= tex[c - bs];
    }
}

/// `Some(jlo)` when pixel `x` gets a winner: its window has texture, and some disparity keeps
/// its right window inside the image (`jlo` the first such lane; 0 away from the left border).
#[inline(always)]
pub(super) fn candidates(p: &BlockMatchParams, g: &Geometry, x: usize, tsum: u32) -> Option<usize> {
    if tsum < p.texture_threshold {
        return None;
    }
    let kmax = x as i64 - g.half as i64 - g.min_d;
    if kmax < 1 {
        return None;
    }
    Some((g.nd as i64 - 1 - kmax).max(0) as usize)
}

/// Writes pixel `x`'s output from its winner lane `bj` (cost `mu`, sub-pixel offset `off`) and
/// lets it claim its right pixel.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn write_winner(
    g: &Geometry,
    row: &mut [f32],
    rwcost: &mut [u32],
    rdisp: &mut [i32],
    x: usize,
    bj: usize,
    mu: u32,
    off: f32,
) {
    let k = g.min_d + (g.nd - 1 - bj) as i64;
    let d = k as f32 + off;
    row[x] = d;
    claim(
        rwcost,
        rdisp,
        x,
        Win {
            d,
            k: k as i32,
            cost: mu,
        },
    );
}

/// The register variant: `N` = `nd / 16` box-sum vectors stay in registers along the row.
///
/// # Safety
/// The CPU must support AVX2, and `g.nd == 16·N`.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments, clippy::too_many_lines)]
unsafe fn run_band_reg<const N: usize>(
    p: &BlockMatchParams,
    g: &Geometry,
    pf_l: &Image<u8>,
    pf_r: &Image<u8>,
    y0: usize,
    out: &mut ImageViewMut<'_, f32>,
    b: &mut Band<u16>,
) {
    let Some((ylo, yhi, rstart)) = band_setup(p, g, pf_l, pf_r, y0, out, b) else {
        return;
    };
    let (nd, half, pad) = (g.nd, g.half, g.pad);
    assert!(nd == 16 * N);
    let bs = 2 * half + 1;
    let ncols = g.x1 - g.x0;
    let cap = p.prefilter_cap as u8;
    let ur = p.uniqueness_ratio;
    let all_costs = p.lr_max_diff.is_some() && p.lr_right == RightDisparities::AllCosts;
    let iota = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let mut spill = [0u16; 128];
    for y in ylo..yhi {
        let (l_add, sub, bufs) = row_start(p, g, pf_l, pf_r, y, ylo, rstart, b);
        let RowBufs {
            tex,
            rcost,
            rj,
            rdisp,
            rwcost,
            ra,
            rs,
            cs0,
            ..
        } = bufs;
        let row = out.row_mut(y - y0);
        let mut acc = [_mm256_setzero_si256(); N];
        let mut tsum = 0u32;
        for c in 0..ncols {
            texture_step(tex, c, l_add, sub, cap, bs, &mut tsum);
            let la = _mm256_set1_epi16(i16::from(l_add[c]));
            // SAFETY: `c < ncols` and `k < N` give `c·nd + 16k + 15 < ncols·nd` (column sums),
            // `(c − bs)·nd + 16k + 15` likewise, and `rstart + c + 16k + 15 ≤
            // rstart + ncols + nd − 2` (right rows), all asserted above.
            unsafe {
                let cs = cs0.add(c * nd);
                if let Some(s) = sub {
                    let ls = _mm256_set1_epi16(i16::from(s[c]));
                    for (k, a) in acc.iter_mut().enumerate() {
                        let o = 16 * k;
                        let mut v = _mm256_loadu_si256(cs.add(o).cast());
                        v = _mm256_add_epi16(v, absdiff16(ra.add(c + o), la));
                        v = _mm256_sub_epi16(v, absdiff16(rs.add(c + o), ls));
                        _mm256_storeu_si256(cs.add(o).cast(), v);
                        *a = _mm256_add_epi16(*a, v);
                    }
                } else {
                    for (k, a) in acc.iter_mut().enumerate() {
                        let o = 16 * k;
                        let mut v = _mm256_loadu_si256(cs.add(o).cast());
                        v = _mm256_add_epi16(v, absdiff16(ra.add(c + o), la));
                        _mm256_storeu_si256(cs.add(o).cast(), v);
                        *a = _mm256_add_epi16(*a, v);
                    }
                }
                if c >= bs {
                    let old = cs0.add((c - bs) * nd);
                    for (k, a) in acc.iter_mut().enumerate() {
                        *a = _mm256_sub_epi16(*a, _mm256_loadu_si256(old.add(16 * k).cast()));
                    }
                }
            }
            if c + 1 < bs {
                continue;
            }
            let x = g.x0 + c - half;
            if all_costs {
                let xr0 = (pad as i64 + x as i64 - (g.min_d + nd as i64 - 1)) as usize;
                assert!(xr0 + nd <= rcost.len());
                // SAFETY: `xr0 + nd ≤ rcost.len() = rj.len()` (asserted) and `16k + 15 < nd`.
                unsafe {
                    let rc = rcost.as_mut_ptr().add(xr0);
                    let rj = rj.as_mut_ptr().add(xr0);
                    for (k, &a) in acc.iter().enumerate() {
                        let o = 16 * k;
                        let cur = _mm256_loadu_si256(rc.add(o).cast());
                        // a < cur (unsigned) ⇔ max(a, cur) ≠ a.
                        let ge = _mm256_cmpeq_epi16(_mm256_max_epu16(a, cur), a);
                        let idx = _mm256_add_epi16(iota, _mm256_set1_epi16(o as i16));
                        let oldj = _mm256_loadu_si256(rj.add(o).cast());
                        _mm256_storeu_si256(rj.add(o).cast(), _mm256_blendv_epi8(idx, oldj, ge));
                        _mm256_storeu_si256(rc.add(o).cast(), _mm256_min_epu16(a, cur));
                    }
                }
            }
            let Some(jlo) = candidates(p, g, x, tsum) else {
                continue;
            };
            let won = if jlo > 0 {
                // Left border: lanes below `jlo` are no candidates (`u16::MAX`, which no sum
                // reaches), read from a window of `BORDER`: lane j reads `BORDER[128 − jlo + j]`.
                let bw = &BORDER.0[128 - jlo..128 - jlo + nd];
                pick::<N, true>(&acc, bw, jlo, ur, p.subpixel, &mut spill)
            } else {
                pick::<N, false>(&acc, &[], 0, ur, p.subpixel, &mut spill)
            };
            let Some((bj, mu, off)) = won else {
                continue;
            };
            write_winner(g, row, rwcost, rdisp, x, bj, mu, off);
        }
        b.lr_finish_row(Isa::Avx2, p, g, row);
    }
}
