//! Hand-written x86-64 SGM kernels, each a drop-in for the `_scalar` kernel of the same name
//! in [`super::kernels`] (same arguments, same output bit for bit; `tests` compares them):
//!
//! - `hamming_row`: AVX-512 `VPOPCNTQ` (8 census words per instruction) when the crate is built
//!   with the `avx512` feature (AVX-512 intrinsics need Rust ≥ 1.89, above the workspace MSRV
//!   1.85) and the CPU has AVX-512F + VPOPCNTDQ; otherwise the compiler's `POPCNT` loop (AVX2
//!   has no vector popcount).
//! - `wta_row`: the per-pixel winner (first minimum), the runner-up more than one disparity
//!   away, and the right-image winners, in 16-lane `u16` AVX2 vectors with `_mm_minpos_epu16`
//!   for the horizontal minimum.

use std::arch::x86_64::*;
#[cfg(feature = "avx512")]
use std::sync::OnceLock;

/// Whether this CPU has AVX-512F and AVX-512 VPOPCNTDQ (probed once).
#[cfg(feature = "avx512")]
pub(crate) fn has_vpopcntdq() -> bool {
    static F: OnceLock<bool> = OnceLock::new();
    *F.get_or_init(|| {
        std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512vpopcntdq")
    })
}

/// [`super::kernels::hamming_row_scalar`] with `VPOPCNTQ`.
///
/// # Safety
/// The CPU must have AVX-512F and AVX-512 VPOPCNTDQ ([`has_vpopcntdq`]).
#[cfg(feature = "avx512")]
#[allow(clippy::incompatible_msrv)] // Behind the opt-in `avx512` feature, which needs Rust ≥ 1.89.
#[target_feature(enable = "avx512f,avx512vpopcntdq")]
pub(crate) unsafe fn hamming_row_avx512(
    cl: &[u64],
    crr: &[u64],
    off: usize,
    nd: usize,
    cost: &mut [u8],
) {
    let w = cl.len();
    let cost = &mut cost[..w * nd];
    let n8 = nd / 8 * 8;
    for (x, (c, &l)) in cost.chunks_exact_mut(nd).zip(cl).enumerate() {
        let r = &crr[off - x..off - x + nd];
        let lv = _mm512_set1_epi64(l as i64);
        let mut k = 0;
        while k < n8 {
            // SAFETY: `k + 8 ≤ n8 ≤ nd = r.len() = c.len()`: 8 words read, 8 bytes written.
            unsafe {
                let v = _mm512_loadu_si512(r.as_ptr().add(k).cast());
                let p = _mm512_popcnt_epi64(_mm512_xor_si512(v, lv));
                _mm_storel_epi64(c.as_mut_ptr().add(k).cast(), _mm512_cvtepi64_epi8(p));
            }
            k += 8;
        }
        for (o, &rv) in c[n8..].iter_mut().zip(&r[n8..]) {
            *o = (l ^ rv).count_ones() as u8;
        }
    }
}

/// Horizontal minimum of 16 `u16` lanes (a safe `#[target_feature]` function, Rust ≥ 1.86 as
/// the rest of the workspace's SIMD code; callable only from AVX2 code).
#[target_feature(enable = "avx2")]
#[inline]
fn hmin16(v: __m256i) -> u16 {
    let m = _mm_min_epu16(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
    (_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xffff) as u16
}

/// [`super::kernels::wta_row_scalar`] in AVX2 (`nd` a multiple of 16, as the matcher checks).
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn wta_row_avx2(
    s: &[u16],
    nd: usize,
    best: &mut [u16],
    minc: &mut [u16],
    second: &mut [u16],
    rc: &mut [u16],
    rk: &mut [u16],
    roff: usize,
    idx: &[u16],
) {
    let w = best.len();
    assert!(nd % 16 == 0 && nd > 0);
    assert!(s.len() >= w * nd && minc.len() >= w && second.len() >= w && idx.len() >= nd);
    // Right winners of x start at q = roff − x ≥ roff − (w − 1) and end below roff + nd.
    assert!(w == 0 || (roff + 1 >= w && roff + nd <= rc.len() && rc.len() == rk.len()));
    let ones = _mm256_set1_epi16(-1);
    let iota = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let nch = nd / 16;
    for x in 0..w {
        let sp = s[x * nd..(x + 1) * nd].as_ptr();
        let q = roff - x;
        // SAFETY: `16k + 15 < nd` for `k < nch`: inside `s[x·nd..(x + 1)·nd]` and, at `q`,
        // inside `rc` / `rk` (`q + nd ≤ roff + nd ≤ rc.len()`, asserted).
        unsafe {
            let rcp = rc.as_mut_ptr().add(q);
            let rkp = rk.as_mut_ptr().add(q);
            let mut vmin = ones;
            for k in 0..nch {
                let o = 16 * k;
                let a = _mm256_loadu_si256(sp.add(o).cast());
                vmin = _mm256_min_epu16(vmin, a);
                let cur = _mm256_loadu_si256(rcp.add(o).cast());
                // a < cur (unsigned) ⇔ max(a, cur) ≠ a: then the winner index is k·16 + lane.
                let ge = _mm256_cmpeq_epi16(_mm256_max_epu16(a, cur), a);
                let id = _mm256_add_epi16(iota, _mm256_set1_epi16(o as i16));
                let old = _mm256_loadu_si256(rkp.add(o).cast());
                _mm256_storeu_si256(rkp.add(o).cast(), _mm256_blendv_epi8(id, old, ge));
                _mm256_storeu_si256(rcp.add(o).cast(), _mm256_min_epu16(a, cur));
            }
            let mn = hmin16(vmin);
            let mv = _mm256_set1_epi16(mn as i16);
            let mut kb = 0usize;
            for k in 0..nch {
                let a = _mm256_loadu_si256(sp.add(16 * k).cast());
                let m = _mm256_movemask_epi8(_mm256_cmpeq_epi16(a, mv)) as u32;
                if m != 0 {
                    kb = 16 * k + (m.trailing_zeros() / 2) as usize;
                    break;
                }
            }
            // Runner-up: the minimum with lanes kb − 1 ..= kb + 1 masked to u16::MAX.
            let mut v2 = ones;
            for k in 0..nch {
                let o = 16 * k;
                let a = _mm256_loadu_si256(sp.add(o).cast());
                let id = _mm256_add_epi16(iota, _mm256_set1_epi16(o as i16));
                // |id − kb| ≤ 1 ⇔ id − (kb − 1) ∈ {0, 1, 2} (unsigned; kb − 1 may wrap to −1).
                let rel = _mm256_sub_epi16(id, _mm256_set1_epi16((kb as i16).wrapping_sub(1)));
                let near = _mm256_cmpeq_epi16(_mm256_min_epu16(rel, _mm256_set1_epi16(2)), rel);
                v2 = _mm256_min_epu16(v2, _mm256_or_si256(a, near));
            }
            best[x] = kb as u16;
            minc[x] = mn;
            second[x] = hmin16(v2);
        }
    }
}

/// [`super::kernels::census_row_scalar`] in AVX2, 32 pixels at a time: each neighbour is one
/// byte compare of 32 pixels; eight neighbours OR into one byte (bits `8g ..= 8g + 7` of the
/// census word); the eight byte vectors are transposed into 32 little-endian `u64`s. The tail
/// (`w mod 32` pixels) runs the scalar kernel.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn census_row_avx2(rows: &[&[u8]; 7], out: &mut [u64]) {
    let w = out.len();
    for r in rows {
        assert!(r.len() >= w + 8);
    }
    let n32 = w / 32 * 32;
    for x0 in (0..n32).step_by(32) {
        // SAFETY: `x0 + 32 ≤ w` and the rows hold `w + 8` bytes, so the loads at
        // `x0 + dx ≤ x0 + 8` read 32 bytes inside them; the stores write `out[x0..x0 + 32]`.
        unsafe {
            let c = _mm256_loadu_si256(rows[3].as_ptr().add(x0 + 4).cast());
            let mut g = [_mm256_setzero_si256(); 8];
            let mut bit = 0usize;
            for (dy, row) in rows.iter().enumerate() {
                for dx in 0..9 {
                    if dy == 3 && dx == 4 {
                        continue;
                    }
                    let n = _mm256_loadu_si256(row.as_ptr().add(x0 + dx).cast());
                    // n < c (unsigned) ⇔ max(n, c) ≠ n.
                    let ge = _mm256_cmpeq_epi8(_mm256_max_epu8(n, c), n);
                    let b = _mm256_set1_epi8((1u8 << (bit % 8)) as i8);
                    g[bit / 8] = _mm256_or_si256(g[bit / 8], _mm256_andnot_si256(ge, b));
                    bit += 1;
                }
            }
            // Transpose bytes: pixel p gets g[0][p], …, g[7][p] as bytes 0..8 of its word.
            let a = [
                _mm256_unpacklo_epi8(g[0], g[1]),
                _mm256_unpackhi_epi8(g[0], g[1]),
                _mm256_unpacklo_epi8(g[2], g[3]),
                _mm256_unpackhi_epi8(g[2], g[3]),
                _mm256_unpacklo_epi8(g[4], g[5]),
                _mm256_unpackhi_epi8(g[4], g[5]),
                _mm256_unpacklo_epi8(g[6], g[7]),
                _mm256_unpackhi_epi8(g[6], g[7]),
            ];
            // a[2i + h]: pixels 8h..8h + 7 (lane 0) and 16 + 8h.. (lane 1), byte pair i.
            for h in 0..2 {
                let b0 = _mm256_unpacklo_epi16(a[h], a[2 + h]);
                let b1 = _mm256_unpackhi_epi16(a[h], a[2 + h]);
                let b2 = _mm256_unpacklo_epi16(a[4 + h], a[6 + h]);
                let b3 = _mm256_unpackhi_epi16(a[4 + h], a[6 + h]);
                // b0: pixels 8h + 0..4 (bytes 0..4), b1: 8h + 4..8; b2/b3 bytes 4..8.
                for (q, (lo, hi)) in [(b0, b2), (b1, b3)].into_iter().enumerate() {
                    let c0 = _mm256_unpacklo_epi32(lo, hi); // pixels +0, +1 | 16 + (+0, +1)
                    let c1 = _mm256_unpackhi_epi32(lo, hi); // pixels +2, +3 | 16 + (+2, +3)
                    let p = x0 + 8 * h + 4 * q;
                    let op = out.as_mut_ptr();
                    _mm256_storeu_si256(
                        op.add(p).cast(),
                        _mm256_permute2x128_si256::<0x20>(c0, c1),
                    );
                    _mm256_storeu_si256(
                        op.add(p + 16).cast(),
                        _mm256_permute2x128_si256::<0x31>(c0, c1),
                    );
                }
            }
        }
    }
    if n32 < w {
        let tail: [&[u8]; 7] = std::array::from_fn(|k| &rows[k][n32..]);
        super::kernels::census_row_scalar(&tail, &mut out[n32..]);
    }
}

/// How a fused row pass treats the aggregated costs `s` of its row.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(crate) enum SumMode {
    /// Warm-up row: no output, `s` untouched.
    None,
    /// `s = Σ L` over the pass's paths (the first pass of a row: no clearing needed).
    Write,
    /// `s += Σ L` (saturating; the sums never reach the bound, see `kernels`).
    Add,
}

/// All lanes set to the minimum of `v`'s 16 `u16` lanes.
#[target_feature(enable = "avx2")]
#[inline]
fn bmin16(v: __m256i) -> __m256i {
    let m = _mm_min_epu16(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
    _mm256_broadcastw_epi16(_mm_minpos_epu16(m))
}

/// One recurrence step on 16 lanes: `min(min(b, min(a, e) + p1) − m, p2) + c`, which equals
/// the reference `min(b, min(a, e) + p1, m + p2) − m + c` because every term is ≥ `m`.
#[target_feature(enable = "avx2")]
#[inline]
fn step16(
    a: __m256i,
    b: __m256i,
    e: __m256i,
    c: __m256i,
    p1: __m256i,
    m: __m256i,
    p2: __m256i,
) -> __m256i {
    let t = _mm256_min_epu16(b, _mm256_add_epi16(_mm256_min_epu16(a, e), p1));
    _mm256_add_epi16(_mm256_min_epu16(_mm256_sub_epi16(t, m), p2), c)
}

/// The previous pixel's horizontal path costs shifted by one disparity: `(lane − 1, lane + 1)`
/// of vector `k`, with the padding sentinel beyond both ends of the range.
#[target_feature(enable = "avx2")]
#[inline]
fn shifted<const N: usize>(h: &[__m256i; N], k: usize, sent: __m256i) -> (__m256i, __m256i) {
    let before = if k == 0 { sent } else { h[k - 1] };
    let after = if k + 1 == N { sent } else { h[k + 1] };
    // [before.hi, h.lo] and [h.hi, after.lo] feed the byte alignments across the 128-bit halves.
    let t0 = _mm256_permute2x128_si256::<0x21>(before, h[k]);
    let t1 = _mm256_permute2x128_si256::<0x21>(h[k], after);
    (
        _mm256_alignr_epi8::<14>(h[k], t0),
        _mm256_alignr_epi8::<2>(t1, h[k]),
    )
}

/// A row of the vertical / diagonal paths (`D` of them, directions `dx`, as
/// [`super::kernels::row_step_scalar`] each) fused into one pass over the costs, with the
/// left-to-right horizontal path when `HORIZ` ([`super::kernels::horizontal_scalar`]'s first
/// half); the sum of the paths' costs goes into `s` by `mode`. One load of the costs and one
/// update of `s` per pixel instead of one per path. The horizontal path keeps the previous
/// pixel's costs in registers (`N` vectors), so no load waits on the store just made.
///
/// # Safety
/// The CPU must have AVX2; `nd = 16·N`, `1 ≤ D ≤ 3`.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn down_row_avx2<const N: usize, const D: usize, const HORIZ: bool>(
    cost: &[u8],
    prev: &[Vec<u16>; 3],
    prev_min: &[Vec<u16>; 3],
    cur: &mut [Vec<u16>; 3],
    cur_min: &mut [Vec<u16>; 3],
    dx: &[i32],
    p1: u16,
    p2: &[Vec<u16>; 3],
    p2f: &[u16],
    zero: &[u16],
    first: bool,
    s: &mut [u16],
    mode: SumMode,
) {
    let nd = 16 * N;
    let nds = nd + 2;
    let w = cur_min[0].len();
    assert!(D >= 1 && D <= 3 && dx.len() >= D && zero.len() == nds && cost.len() >= w * nd);
    for i in 0..D {
        assert!(prev[i].len() == w * nds && cur[i].len() == w * nds);
        assert!(prev_min[i].len() == w && cur_min[i].len() == w && p2[i].len() >= w);
    }
    assert!(mode == SumMode::None || s.len() >= w * nd);
    assert!(!HORIZ || (p2f.len() >= w && mode != SumMode::None));
    let p1v = _mm256_set1_epi16(p1 as i16);
    let sent = _mm256_set1_epi16(super::kernels::SENTINEL as i16);
    let mut h = [_mm256_setzero_si256(); N];
    let mut hm = _mm256_setzero_si256();
    let sp = s.as_mut_ptr();
    for x in 0..w {
        let mut lp = [zero.as_ptr(); D];
        let mut mv = [_mm256_setzero_si256(); D];
        let mut p2v = [_mm256_setzero_si256(); D];
        let mut mn = [_mm256_set1_epi16(-1); D];
        let mut cp = [std::ptr::null_mut::<u16>(); D];
        for i in 0..D {
            let px = x as i64 + i64::from(dx[i]);
            if !first && (0..w as i64).contains(&px) {
                let px = px as usize;
                lp[i] = prev[i][px * nds..(px + 1) * nds].as_ptr();
                mv[i] = _mm256_set1_epi16(prev_min[i][px] as i16);
            }
            p2v[i] = _mm256_set1_epi16(p2[i][x] as i16);
            cp[i] = cur[i][x * nds..(x + 1) * nds].as_mut_ptr();
        }
        let p2h = if HORIZ {
            _mm256_set1_epi16(p2f[x] as i16)
        } else {
            p2v[0]
        };
        let mut hn = [_mm256_setzero_si256(); N];
        let mut hmn = _mm256_set1_epi16(-1);
        let cx = cost[x * nd..(x + 1) * nd].as_ptr();
        for k in 0..N {
            let o = 16 * k;
            // SAFETY: `o + 16 ≤ nd`: the cost load reads `cost[x·nd + o..][..16]`; each `lp` is a
            // padded row of `nds = nd + 2` lanes, so loads at `o`, `o + 1`, `o + 2` end by
            // `o + 18 ≤ nds`; the store at `1 + o` ends by `o + 17 ≤ nds`; `s` holds `w·nd`.
            unsafe {
                let c = _mm256_cvtepu8_epi16(_mm_loadu_si128(cx.add(o).cast()));
                let mut sum = _mm256_setzero_si256();
                for i in 0..D {
                    let a = _mm256_loadu_si256(lp[i].add(o).cast());
                    let b = _mm256_loadu_si256(lp[i].add(o + 1).cast());
                    let e = _mm256_loadu_si256(lp[i].add(o + 2).cast());
                    let v = step16(a, b, e, c, p1v, mv[i], p2v[i]);
                    _mm256_storeu_si256(cp[i].add(1 + o).cast(), v);
                    mn[i] = _mm256_min_epu16(mn[i], v);
                    sum = if i == 0 { v } else { _mm256_add_epi16(sum, v) };
                }
                if HORIZ {
                    let (a, e) = shifted(&h, k, sent);
                    let v = step16(a, h[k], e, c, p1v, hm, p2h);
                    hn[k] = v;
                    hmn = _mm256_min_epu16(hmn, v);
                    sum = _mm256_add_epi16(sum, v);
                }
                let so = sp.add(x * nd + o).cast::<__m256i>();
                match mode {
                    SumMode::None => {}
                    SumMode::Write => _mm256_storeu_si256(so, sum),
                    SumMode::Add => {
                        _mm256_storeu_si256(so, _mm256_adds_epu16(_mm256_loadu_si256(so), sum));
                    }
                }
            }
        }
        for i in 0..D {
            cur_min[i][x] = hmin16(mn[i]);
        }
        if HORIZ {
            h = hn;
            hm = bmin16(hmn);
        }
    }
}

/// The right-to-left horizontal path of one row ([`super::kernels::horizontal_scalar`]'s
/// second half), added into `s`, with the previous pixel's costs in registers.
///
/// # Safety
/// The CPU must have AVX2; `16·N` disparities.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn horizontal_bwd_avx2<const N: usize>(
    cost: &[u8],
    s: &mut [u16],
    p1: u16,
    p2b: &[u16],
) {
    let nd = 16 * N;
    let w = p2b.len();
    assert!(cost.len() >= w * nd && s.len() >= w * nd);
    let p1v = _mm256_set1_epi16(p1 as i16);
    let sent = _mm256_set1_epi16(super::kernels::SENTINEL as i16);
    let mut h = [_mm256_setzero_si256(); N];
    let mut hm = _mm256_setzero_si256();
    for x in (0..w).rev() {
        let p2h = _mm256_set1_epi16(p2b[x] as i16);
        let cx = cost[x * nd..(x + 1) * nd].as_ptr();
        let sx = s[x * nd..(x + 1) * nd].as_mut_ptr();
        let mut hn = [_mm256_setzero_si256(); N];
        let mut hmn = _mm256_set1_epi16(-1);
        for k in 0..N {
            // SAFETY: `16k + 16 ≤ nd`: inside this pixel's `nd` costs and sums.
            unsafe {
                let c = _mm256_cvtepu8_epi16(_mm_loadu_si128(cx.add(16 * k).cast()));
                let (a, e) = shifted(&h, k, sent);
                let v = step16(a, h[k], e, c, p1v, hm, p2h);
                hn[k] = v;
                hmn = _mm256_min_epu16(hmn, v);
                let so = sx.add(16 * k).cast::<__m256i>();
                _mm256_storeu_si256(so, _mm256_adds_epu16(_mm256_loadu_si256(so), v));
            }
        }
        h = hn;
        hm = bmin16(hmn);
    }
}

/// [`down_row_avx2`] for `n = nd / 16` in `1..=8` and the 1 or 3 paths of `dx`.
///
/// # Safety
/// As [`down_row_avx2`]; `n` in `1..=8` and `dx.len()` in `{1, 3}` (else it panics).
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn down_row(
    n: usize,
    horiz: bool,
    cost: &[u8],
    prev: &[Vec<u16>; 3],
    prev_min: &[Vec<u16>; 3],
    cur: &mut [Vec<u16>; 3],
    cur_min: &mut [Vec<u16>; 3],
    dx: &[i32],
    p1: u16,
    p2: &[Vec<u16>; 3],
    p2f: &[u16],
    zero: &[u16],
    first: bool,
    s: &mut [u16],
    mode: SumMode,
) {
    macro_rules! go {
        ($($n:literal)*) => {
            match (n, dx.len(), horiz) {
                $(
                    ($n, 1, false) => down_row_avx2::<$n, 1, false>(cost, prev, prev_min, cur, cur_min, dx, p1, p2, p2f, zero, first, s, mode),
                    ($n, 1, true) => down_row_avx2::<$n, 1, true>(cost, prev, prev_min, cur, cur_min, dx, p1, p2, p2f, zero, first, s, mode),
                    ($n, 3, false) => down_row_avx2::<$n, 3, false>(cost, prev, prev_min, cur, cur_min, dx, p1, p2, p2f, zero, first, s, mode),
                    ($n, 3, true) => down_row_avx2::<$n, 3, true>(cost, prev, prev_min, cur, cur_min, dx, p1, p2, p2f, zero, first, s, mode),
                )*
                _ => unreachable!("fused SGM rows: nd / 16 = {n} paths {}", dx.len()),
            }
        };
    }
    // SAFETY: AVX2 and the sizes are this function's preconditions.
    unsafe { go!(1 2 3 4 5 6 7 8) }
}

/// [`horizontal_bwd_avx2`] for `n = nd / 16` in `1..=8`.
///
/// # Safety
/// As [`horizontal_bwd_avx2`]; `n` in `1..=8` (else it panics).
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn horizontal_bwd(n: usize, cost: &[u8], s: &mut [u16], p1: u16, p2b: &[u16]) {
    macro_rules! go {
        ($($n:literal)*) => {
            match n {
                $( $n => horizontal_bwd_avx2::<$n>(cost, s, p1, p2b), )*
                _ => unreachable!("fused SGM rows: nd / 16 = {n}"),
            }
        };
    }
    // SAFETY: AVX2 and the sizes are this function's preconditions.
    unsafe { go!(1 2 3 4 5 6 7 8) }
}

#[cfg(test)]
mod tests {
    //! Bit-exact against the scalar kernels on random rows (ties included: costs drawn from a
    //! small range so equal minima are common).
    use super::super::kernels;
    use super::*;
    use rand::RngExt;

    #[cfg(feature = "avx512")]
    #[test]
    fn hamming_matches_scalar() {
        if !has_vpopcntdq() {
            return;
        }
        let mut g = stereotype_testkit::rng(17);
        for nd in [8usize, 16, 40, 64, 128] {
            let w = 37;
            let cl: Vec<u64> = (0..w).map(|_| g.random()).collect();
            let crr: Vec<u64> = (0..w + nd + 3).map(|_| g.random()).collect();
            let off = w + 1;
            let mut want = vec![0u8; w * nd];
            kernels::hamming_row_scalar(&cl, &crr, off, nd, &mut want);
            let mut got = vec![1u8; w * nd];
            // SAFETY: probed just above.
            unsafe { hamming_row_avx512(&cl, &crr, off, nd, &mut got) };
            assert_eq!(got, want, "nd {nd}");
        }
    }

    #[test]
    fn census_matches_scalar() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut g = stereotype_testkit::rng(19);
        for w in [1usize, 31, 32, 33, 64, 101] {
            // Few grey levels: many equal neighbours (the strict comparison matters).
            let rows: Vec<Vec<u8>> = (0..7)
                .map(|_| (0..w + 8).map(|_| g.random_range(0..4u8) * 60).collect())
                .collect();
            let r: [&[u8]; 7] = std::array::from_fn(|k| &rows[k][..]);
            let mut want = vec![0u64; w];
            kernels::census_row_scalar(&r, &mut want);
            let mut got = vec![7u64; w];
            // SAFETY: probed above.
            unsafe { census_row_avx2(&r, &mut got) };
            assert_eq!(got, want, "w {w}");
        }
    }

    #[test]
    fn wta_matches_scalar() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut g = stereotype_testkit::rng(18);
        for (nd, hi) in [(16usize, 5u16), (48, 40), (128, 3), (64, u16::MAX)] {
            let w = 29;
            let s: Vec<u16> = (0..w * nd).map(|_| g.random_range(0..=hi)).collect();
            let idx: Vec<u16> = (0..nd as u16).collect();
            let roff = w + 3;
            let run = |avx: bool| {
                let (mut b, mut m, mut s2) = (vec![0u16; w], vec![0u16; w], vec![0u16; w]);
                let (mut rc, mut rk) = (vec![u16::MAX; roff + nd + 5], vec![0u16; roff + nd + 5]);
                if avx {
                    // SAFETY: probed above.
                    unsafe {
                        wta_row_avx2(
                            &s, nd, &mut b, &mut m, &mut s2, &mut rc, &mut rk, roff, &idx,
                        )
                    };
                } else {
                    kernels::wta_row_scalar(
                        &s, nd, &mut b, &mut m, &mut s2, &mut rc, &mut rk, roff, &idx,
                    );
                }
                (b, m, s2, rc, rk)
            };
            assert!(run(true) == run(false), "nd {nd} hi {hi}");
        }
    }
}
