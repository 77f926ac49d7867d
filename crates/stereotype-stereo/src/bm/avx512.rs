//! Hand-written AVX-512 (F + BW) block-matching band: the AVX2 register band of
//! [`super::avx2`] with 32 `u16` disparity lanes per register (up to 256 disparities in eight
//! of the 32 registers) and the per-pixel winner taken from compare masks instead of
//! horizontal scans:
//!
//! - first minimum: one `vpcmpeqw` mask per register, for up to 128 disparities two 64-bit
//!   masks and one select, above that the lowest non-empty mask (`crate::lanes512`);
//! - uniqueness: one `vpcmpuw ≤ threshold` mask per register, the winner's three lanes OR-ed
//!   to `u16::MAX` first by a window of `avx2::NEAR`; the pixel is rejected when any bit is
//!   set;
//! - the left border (`match_left_border`): lanes of disparities whose window leaves the right
//!   image are set to `u16::MAX` by a mask, then the same winner runs (the scalar reference
//!   handled those pixels in the AVX2 band).
//!
//! Every operation is exact integer arithmetic on the same sums, so the output equals the
//! reference band ([`super::run_band`] with `Isa::Scalar`) bit for bit; `tests` checks it.

use std::arch::x86_64::*;

use stereotype_core::{Image, ImageViewMut};

use super::avx2::{NEAR, RowBufs, band_setup, candidates, row_start, texture_step, write_winner};
use super::{Band, BlockMatchParams, Geometry};
use crate::cpu::Isa;
use crate::lanes512::first_min_u16;
use crate::post;
use crate::post::RightDisparities;

/// Whether this band handles `g`'s disparity count (a multiple of 32, at most 256).
pub(crate) fn fits(g: &Geometry) -> bool {
    g.nd.is_multiple_of(32) && (32..=256).contains(&g.nd)
}

/// One 32-lane chunk of `|l − r|` for `r` at `p` (32 bytes) and a broadcast `l`.
///
/// # Safety
/// `p` must point at 32 readable bytes.
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
unsafe fn absdiff32(p: *const u8, l: __m512i) -> __m512i {
    // SAFETY: the caller guarantees 32 readable bytes at `p`; `loadu` has no alignment need.
    let r = unsafe { _mm512_cvtepu8_epi16(_mm256_loadu_si256(p.cast())) };
    _mm512_abs_epi16(_mm512_sub_epi16(r, l))
}

/// The AVX-512 band of [`super::run_band`] for `u16` lanes (same arguments, same output), for
/// the disparity counts [`fits`] accepts.
///
/// # Safety
/// The CPU must support AVX-512F and AVX-512BW (callers hold an `Isa::Avx512` from
/// `Isa::available`), and `fits(g)` must hold.
#[target_feature(enable = "avx512f,avx512bw")]
pub(crate) unsafe fn run_band_u16(
    p: &BlockMatchParams,
    g: &Geometry,
    pf_l: &Image<u8>,
    pf_r: &Image<u8>,
    y0: usize,
    out: &mut ImageViewMut<'_, f32>,
    b: &mut Band<u16>,
) {
    assert!(fits(g), "AVX-512 band for {} disparities", g.nd);
    // SAFETY (all arms): AVX-512F/BW are available (this function's own precondition).
    unsafe {
        match g.nd / 32 {
            1 => run_band_reg::<1>(p, g, pf_l, pf_r, y0, out, b),
            2 => run_band_reg::<2>(p, g, pf_l, pf_r, y0, out, b),
            3 => run_band_reg::<3>(p, g, pf_l, pf_r, y0, out, b),
            4 => run_band_reg::<4>(p, g, pf_l, pf_r, y0, out, b),
            5 => run_band_reg::<5>(p, g, pf_l, pf_r, y0, out, b),
            6 => run_band_reg::<6>(p, g, pf_l, pf_r, y0, out, b),
            7 => run_band_reg::<7>(p, g, pf_l, pf_r, y0, out, b),
            _ => run_band_reg::<8>(p, g, pf_l, pf_r, y0, out, b),
        }
    }
}

/// The winner of one pixel from its box sums `a` (lanes below `jlo` already `u16::MAX`):
/// `(bj, min cost, sub-pixel offset)`, or `None` when the uniqueness test rejects it. The
/// reference is `super::wta`: first minimum, no other sum (more than one lane away) within
/// `ur` percent of it, parabola through the two neighbours when both are inside `jlo..nd`.
///
/// Sums are at most 65534 (`use_u16`: `block² · 2 · cap ≤ 65535`, and that product is even),
/// so `u16::MAX` marks a lane that is not a candidate.
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
fn pick<const N: usize>(
    a: &[__m512i; N],
    jlo: usize,
    ur: u32,
    subpixel: bool,
    spill: &mut [u16; 256],
) -> Option<(usize, u32, f32)> {
    let nd = 32 * N;
    let (minv, bj) = first_min_u16(a);
    let mu = u32::from(minv);
    if ur > 0 {
        // A lane ≤ the threshold that is a candidate (≠ u16::MAX), away from the winner.
        let th = (mu + mu * ur / 100).min(u32::from(u16::MAX) - 1);
        let tv = _mm512_set1_epi16(th as u16 as i16);
        // The winner's three lanes are OR-ed to `u16::MAX` (above any threshold).
        let near = &NEAR.0[256 - bj..256 - bj + nd];
        let mut any = 0u32;
        for (k, &x) in a.iter().enumerate() {
            // SAFETY: `32k + 31 < nd = near.len()`.
            let e = unsafe { _mm512_loadu_si512(near.as_ptr().add(32 * k).cast()) };
            any |= _mm512_cmple_epu16_mask(_mm512_or_si512(x, e), tv);
        }
        if any != 0 {
            return None;
        }
    }
    let mut off = 0.0;
    if subpixel && bj > jlo && bj + 1 < nd {
        for (k, &x) in a.iter().enumerate() {
            // SAFETY: `32k + 31 < nd ≤ 256 = spill.len()`.
            unsafe { _mm512_storeu_si512(spill.as_mut_ptr().add(32 * k).cast(), x) };
        }
        off = post::parabola_offset(
            f32::from(spill[bj + 1]),
            mu as f32,
            f32::from(spill[bj - 1]),
        );
    }
    Some((bj, mu, off))
}

/// The register variant: `N` = `nd / 32` box-sum registers stay in registers along the row.
///
/// # Safety
/// The CPU must support AVX-512F and AVX-512BW, and `g.nd == 32·N`.
#[target_feature(enable = "avx512f,avx512bw")]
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
    assert!(nd == 32 * N);
    let bs = 2 * half + 1;
    let ncols = g.x1 - g.x0;
    let cap = p.prefilter_cap as u8;
    let ur = p.uniqueness_ratio;
    let all_costs = p.lr_max_diff.is_some() && p.lr_right == RightDisparities::AllCosts;
    let ones = _mm512_set1_epi16(-1);
    let mut iota_w = [0u16; 32];
    for (i, v) in iota_w.iter_mut().enumerate() {
        *v = i as u16;
    }
    // SAFETY: `iota_w` holds 32 `u16` (64 bytes).
    let iota = unsafe { _mm512_loadu_si512(iota_w.as_ptr().cast()) };
    let mut spill = [0u16; 256];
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
        let mut acc = [_mm512_setzero_si512(); N];
        let mut tsum = 0u32;
        for c in 0..ncols {
            texture_step(tex, c, l_add, sub, cap, bs, &mut tsum);
            let la = _mm512_set1_epi16(i16::from(l_add[c]));
            // SAFETY: `c < ncols` and `k < N` give `c·nd + 32k + 31 < ncols·nd` (column sums),
            // `(c − bs)·nd + 32k + 31` likewise, and `rstart + c + 32k + 31 ≤
            // rstart + ncols + nd − 2` (right rows), all asserted above.
            unsafe {
                let cs = cs0.add(c * nd);
                if let Some(s) = sub {
                    let ls = _mm512_set1_epi16(i16::from(s[c]));
                    for (k, a) in acc.iter_mut().enumerate() {
                        let o = 32 * k;
                        let mut v = _mm512_loadu_si512(cs.add(o).cast());
                        v = _mm512_add_epi16(v, absdiff32(ra.add(c + o), la));
                        v = _mm512_sub_epi16(v, absdiff32(rs.add(c + o), ls));
                        _mm512_storeu_si512(cs.add(o).cast(), v);
                        *a = _mm512_add_epi16(*a, v);
                    }
                } else {
                    for (k, a) in acc.iter_mut().enumerate() {
                        let o = 32 * k;
                        let mut v = _mm512_loadu_si512(cs.add(o).cast());
                        v = _mm512_add_epi16(v, absdiff32(ra.add(c + o), la));
                        _mm512_storeu_si512(cs.add(o).cast(), v);
                        *a = _mm512_add_epi16(*a, v);
                    }
                }
                if c >= bs {
                    let old = cs0.add((c - bs) * nd);
                    for (k, a) in acc.iter_mut().enumerate() {
                        *a = _mm512_sub_epi16(*a, _mm512_loadu_si512(old.add(32 * k).cast()));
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
                // SAFETY: `xr0 + nd ≤ rcost.len() = rj.len()` (asserted) and `32k + 31 < nd`.
                unsafe {
                    let rc = rcost.as_mut_ptr().add(xr0);
                    let rj = rj.as_mut_ptr().add(xr0);
                    for (k, &a) in acc.iter().enumerate() {
                        let o = 32 * k;
                        let cur = _mm512_loadu_si512(rc.add(o).cast());
                        let lt = _mm512_cmplt_epu16_mask(a, cur);
                        let idx = _mm512_add_epi16(iota, _mm512_set1_epi16(o as i16));
                        let oldj = _mm512_loadu_si512(rj.add(o).cast());
                        _mm512_storeu_si512(
                            rj.add(o).cast(),
                            _mm512_mask_blend_epi16(lt, oldj, idx),
                        );
                        _mm512_storeu_si512(rc.add(o).cast(), _mm512_min_epu16(a, cur));
                    }
                }
            }
            let Some(jlo) = candidates(p, g, x, tsum) else {
                continue;
            };
            let won = if jlo > 0 {
                // Left border: lanes below `jlo` are no candidates.
                let mut m = acc;
                for (k, v) in m.iter_mut().enumerate() {
                    let n = jlo.saturating_sub(32 * k).min(32);
                    let below = if n == 32 { u32::MAX } else { (1u32 << n) - 1 };
                    *v = _mm512_mask_mov_epi16(*v, below, ones);
                }
                pick::<N>(&m, jlo, ur, p.subpixel, &mut spill)
            } else {
                pick::<N>(&acc, 0, ur, p.subpixel, &mut spill)
            };
            if let Some((bj, mu, off)) = won {
                write_winner(g, row, rwcost, rdisp, x, bj, mu, off);
            }
        }
        b.lr_finish_row(Isa::Avx512, p, g, row);
    }
}
