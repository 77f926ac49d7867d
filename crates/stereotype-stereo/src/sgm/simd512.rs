//! Hand-written AVX-512 (F + BW) SGM kernels, drop-ins for the scalar kernels of
//! [`super::kernels`] (same arguments, same output bit for bit; `super::simd`'s tests compare
//! them):
//!
//! - `wta_row`: the per-pixel winner, runner-up and right winners of `simd::wta_row_avx2` in 32
//!   `u16` lanes, with the right winners' window in registers for every disparity count up to
//!   256 (AVX2 keeps it in registers only up to 96: its 16 registers spill beyond), the first
//!   minimum from compare masks.

use std::arch::x86_64::*;

use super::kernels::Winners;
use crate::lanes512::{first_min_u16, hmin_u16};

/// Thirty-two `u16` lanes at `p`.
///
/// # Safety
/// `p` must point at 32 readable `u16`s.
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
unsafe fn ld(p: *const u16) -> __m512i {
    // SAFETY: the caller's contract; `loadu` has no alignment need.
    unsafe { _mm512_loadu_si512(p.cast()) }
}

/// [`super::kernels::wta_row_scalar`] for `nd = 32·N`, `1 ≤ N ≤ 8`.
///
/// # Safety
/// The CPU must have AVX-512F and AVX-512BW; `nd` a multiple of 32 in `32..=256`.
#[target_feature(enable = "avx512f,avx512bw")]
pub(crate) unsafe fn wta_row(
    s: &[u16],
    nd: usize,
    win: &mut Winners,
    rc: &mut [u16],
    rk: &mut [u16],
    roff: usize,
    idx: &[u16],
) {
    // SAFETY (all arms): AVX-512F/BW are this function's precondition; `nd = 32·N`.
    unsafe {
        match nd / 32 {
            1 => wta_row_n::<1>(s, nd, win, rc, rk, roff, idx),
            2 => wta_row_n::<2>(s, nd, win, rc, rk, roff, idx),
            3 => wta_row_n::<3>(s, nd, win, rc, rk, roff, idx),
            4 => wta_row_n::<4>(s, nd, win, rc, rk, roff, idx),
            5 => wta_row_n::<5>(s, nd, win, rc, rk, roff, idx),
            6 => wta_row_n::<6>(s, nd, win, rc, rk, roff, idx),
            7 => wta_row_n::<7>(s, nd, win, rc, rk, roff, idx),
            8 => wta_row_n::<8>(s, nd, win, rc, rk, roff, idx),
            _ => unreachable!("AVX-512 winners: nd / 32 = {}", nd / 32),
        }
    }
}

/// The winners of one row, as `simd::wta_row_window` with `REG`: pixel `x` updates the right
/// winners at `q = roff − x … q + nd − 1`, one lane below the previous pixel's, so the `nd`
/// lanes live in `N` register pairs that slide one lane per pixel (`vpermt2w`: the lane
/// entering at `q` is read from memory, the register whose top lane leaves is stored whole).
///
/// # Safety
/// The CPU must have AVX-512F and AVX-512BW; `nd == 32·N`.
#[target_feature(enable = "avx512f,avx512bw")]
#[allow(clippy::too_many_arguments, clippy::too_many_lines)]
unsafe fn wta_row_n<const N: usize>(
    s: &[u16],
    nd: usize,
    win: &mut Winners,
    rc: &mut [u16],
    rk: &mut [u16],
    roff: usize,
    idx: &[u16],
) {
    let w = win.len();
    assert!(nd == 32 * N && idx.len() >= nd && s.len() >= w * nd);
    let Winners {
        best,
        minc,
        second,
        cm,
        cp,
        near,
    } = win;
    assert!(minc.len() == w && second.len() == w && cm.len() == w && cp.len() == w);
    // Right winners of x start at q = roff − x ≥ roff − (w − 1) and end below roff + nd.
    assert!(w == 0 || (roff + 1 >= w && roff + nd <= rc.len() && rc.len() == rk.len()));
    let ones = _mm512_set1_epi16(-1);
    // `near[nd + d − k]` is all ones for |d − k| ≤ 1: the runner-up's mask for winner `k` is the
    // window `near[nd − k..][..nd]` (as the AVX2 kernel builds it).
    if near.len() != 2 * nd + 16 {
        near.clear();
        near.resize(2 * nd + 16, 0);
        near[nd - 1..=nd + 1].fill(u16::MAX);
    }
    // Lane 0 of a slid register is lane 31 of the one below, lane i > 0 its own lane i − 1.
    let mut up = [0u16; 32];
    up[0] = 63;
    for (i, v) in up.iter_mut().enumerate().skip(1) {
        *v = i as u16 - 1;
    }
    // SAFETY: `up` holds 32 lanes.
    let up = unsafe { ld(up.as_ptr()) };
    let (mut wc, mut wk) = ([ones; N], [_mm512_setzero_si512(); N]);
    if w > 0 {
        for j in 0..N {
            // SAFETY: lanes `roff + 32j .. + 32 ≤ roff + nd ≤ rc.len() = rk.len()` (asserted).
            unsafe {
                wc[j] = ld(rc.as_ptr().add(roff + 32 * j));
                wk[j] = ld(rk.as_ptr().add(roff + 32 * j));
            }
        }
    }
    for x in 0..w {
        let sp = s[x * nd..(x + 1) * nd].as_ptr();
        let q = roff - x;
        if x > 0 {
            // Lane `q + nd` leaves with the top register (stored whole at `q + nd − 31 ≥ 1`,
            // ending at `q + nd + 1 ≤ roff + nd`), lane `q` enters.
            // SAFETY: both stores write 32 lanes inside `rc` / `rk` (bounds above).
            unsafe {
                _mm512_storeu_si512(rc.as_mut_ptr().add(q + nd - 31).cast(), wc[N - 1]);
                _mm512_storeu_si512(rk.as_mut_ptr().add(q + nd - 31).cast(), wk[N - 1]);
            }
            let (ec, ek) = (
                _mm512_set1_epi16(rc[q] as i16),
                _mm512_set1_epi16(rk[q] as i16),
            );
            for j in (0..N).rev() {
                let (bc, bk) = if j == 0 {
                    (ec, ek)
                } else {
                    (wc[j - 1], wk[j - 1])
                };
                wc[j] = _mm512_permutex2var_epi16(wc[j], up, bc);
                wk[j] = _mm512_permutex2var_epi16(wk[j], up, bk);
            }
        }
        // SAFETY: `32k + 31 < nd` for `k < N`: inside `s[x·nd..(x + 1)·nd]` and `idx` (`≥ nd`
        // lanes); the `near` window as noted below (`near` has `2·nd + 16` lanes).
        unsafe {
            let a: [__m512i; N] = std::array::from_fn(|k| ld(sp.add(32 * k)));
            for (k, &a) in a.iter().enumerate() {
                let lt = _mm512_cmplt_epu16_mask(a, wc[k]);
                wk[k] = _mm512_mask_blend_epi16(lt, wk[k], ld(idx.as_ptr().add(32 * k)));
                wc[k] = _mm512_min_epu16(a, wc[k]);
            }
            let (mn, kb) = first_min_u16(&a);
            // Runner-up: the minimum with lanes kb − 1 ..= kb + 1 masked to u16::MAX. The
            // window `near[nd − kb + o..][..32]` lies in `1 ..= 2·nd − 1` (`kb < nd`).
            let mut v2 = ones;
            let np = near.as_ptr().add(nd - kb);
            for (k, &a) in a.iter().enumerate() {
                v2 = _mm512_min_epu16(v2, _mm512_or_si512(a, ld(np.add(32 * k))));
            }
            best[x] = kb as u16;
            minc[x] = mn;
            second[x] = hmin_u16(v2);
            // `kb < nd`: the neighbours read are inside this pixel's `nd` sums.
            cm[x] = if kb > 0 { *sp.add(kb - 1) } else { 0 };
            cp[x] = if kb + 1 < nd { *sp.add(kb + 1) } else { 0 };
        }
    }
    if w > 0 {
        // The last pixel's window, lanes `q .. q + nd` with `q = roff − (w − 1)`.
        let q = roff + 1 - w;
        for j in 0..N {
            // SAFETY: `q + 32j + 32 ≤ q + nd ≤ rc.len()`.
            unsafe {
                _mm512_storeu_si512(rc.as_mut_ptr().add(q + 32 * j).cast(), wc[j]);
                _mm512_storeu_si512(rk.as_mut_ptr().add(q + 32 * j).cast(), wk[j]);
            }
        }
    }
}
