//! Hand-written x86-64 SGM kernels, each a drop-in for the `_scalar` kernel of the same name
//! in [`super::kernels`] (same arguments, same output bit for bit; `tests` compares them):
//!
//! - `hamming_row`: AVX-512 `VPOPCNTQ` (8 census words per instruction) at `Isa::Avx512` when
//!   the CPU also has VPOPCNTDQ; otherwise, for disparity counts that are multiples of 32, AVX2
//!   nibble-table popcounts (`hamming_row_avx2`; AVX2 has no vector popcount), and the
//!   compiler's loop for the rest.
//! - `wta_row`: the per-pixel winner (first minimum), the runner-up more than one disparity
//!   away, and the right-image winners, in 16-lane `u16` AVX2 vectors with `_mm_minpos_epu16`
//!   for the horizontal minimum.
//! - `census_row`: byte compares and a byte transpose.
//! - The fused row passes of the aggregation: `down_row` / `horizontal_bwd` with path costs in
//!   16 `u16` lanes, `down_row8` / `horizontal_bwd8` in 32 `u8` lanes where P2 allows.

use std::arch::x86_64::*;

use super::kernels::{FinishRule, Winners};
use std::sync::OnceLock;

/// Whether this CPU has AVX-512F and AVX-512 VPOPCNTDQ (probed once).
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

/// Popcounts of the four `u64` lanes of `v`, each in the low byte of its lane (nibble table
/// and `psadbw`).
#[target_feature(enable = "avx2")]
#[inline]
fn popcnt4(v: __m256i) -> __m256i {
    let lut = _mm256_setr_epi8(
        0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3,
        3, 4,
    );
    let nib = _mm256_set1_epi8(0x0f);
    let lo = _mm256_shuffle_epi8(lut, _mm256_and_si256(v, nib));
    let hi = _mm256_shuffle_epi8(lut, _mm256_and_si256(_mm256_srli_epi16::<4>(v), nib));
    _mm256_sad_epu8(_mm256_add_epi8(lo, hi), _mm256_setzero_si256())
}

/// [`super::kernels::hamming_row_scalar`] in AVX2 for `nd` a multiple of 32: 32 candidates at
/// a time, eight 4-word popcounts ([`popcnt4`]) shifted into the bytes of one vector (byte
/// `8i + j` holds candidate `4j + i`), then one byte shuffle and two word unpacks put the 32
/// counts in candidate order. Fewer shuffles than the compiler's per-4-word packing.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn hamming_row_avx2(
    cl: &[u64],
    crr: &[u64],
    off: usize,
    nd: usize,
    cost: &mut [u8],
) {
    let w = cl.len();
    assert!(nd.is_multiple_of(32) && cost.len() >= w * nd);
    // Pixel x reads crr[off − x .. off − x + nd]: x = w − 1 needs off ≥ w − 1, x = 0 needs
    // off + nd ≤ crr.len().
    assert!(w == 0 || (off + 1 >= w && off + nd <= crr.len()));
    let pairs = _mm256_setr_epi8(
        0, 8, 1, 9, 2, 10, 3, 11, 4, 12, 5, 13, 6, 14, 7, 15, 0, 8, 1, 9, 2, 10, 3, 11, 4, 12, 5,
        13, 6, 14, 7, 15,
    );
    for (x, &l) in cl.iter().enumerate() {
        let lv = _mm256_set1_epi64x(l as i64);
        let rp = crr[off - x..off - x + nd].as_ptr();
        let cp = cost[x * nd..(x + 1) * nd].as_mut_ptr();
        for k0 in (0..nd).step_by(32) {
            // SAFETY: `k0 + 32 ≤ nd`: the eight loads read `rp[k0..k0 + 32]`, inside the `nd`
            // words of this pixel's slice; the two stores write `cp[k0..k0 + 32]`.
            unsafe {
                let pc = |j: usize| {
                    popcnt4(_mm256_xor_si256(
                        _mm256_loadu_si256(rp.add(k0 + 4 * j).cast()),
                        lv,
                    ))
                };
                let a = _mm256_or_si256(
                    _mm256_or_si256(pc(0), _mm256_slli_epi64::<8>(pc(1))),
                    _mm256_or_si256(
                        _mm256_slli_epi64::<16>(pc(2)),
                        _mm256_slli_epi64::<24>(pc(3)),
                    ),
                );
                let b = _mm256_or_si256(
                    _mm256_or_si256(
                        _mm256_slli_epi64::<32>(pc(4)),
                        _mm256_slli_epi64::<40>(pc(5)),
                    ),
                    _mm256_or_si256(
                        _mm256_slli_epi64::<48>(pc(6)),
                        _mm256_slli_epi64::<56>(pc(7)),
                    ),
                );
                // Half 0 now holds candidates (4j, 4j + 1) as byte pairs, half 1 (4j + 2, 4j + 3).
                let t = _mm256_shuffle_epi8(_mm256_or_si256(a, b), pairs);
                let (t0, t1) = (_mm256_castsi256_si128(t), _mm256_extracti128_si256::<1>(t));
                _mm_storeu_si128(cp.add(k0).cast(), _mm_unpacklo_epi16(t0, t1));
                _mm_storeu_si128(cp.add(k0 + 16).cast(), _mm_unpackhi_epi16(t0, t1));
            }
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

/// [`super::kernels::wta_row_scalar`] in AVX2 (`nd` a multiple of 16, as the matcher checks):
/// [`wta_row_window`] with the register window for up to 96 disparities, else with the right
/// winners updated in memory (1280×720, 1 thread: the window is 5 % faster at 96 disparities,
/// even at 112, and 3 % slower at 128, where its 16 vectors spill).
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn wta_row_avx2(
    s: &[u16],
    nd: usize,
    win: &mut Winners,
    rc: &mut [u16],
    rk: &mut [u16],
    roff: usize,
    idx: &[u16],
) {
    macro_rules! go {
        ($($n:literal)*) => {
            match nd / 16 {
                $( $n => wta_row_window::<$n, true>(s, nd, win, rc, rk, roff, idx), )*
                _ => wta_row_window::<1, false>(s, nd, win, rc, rk, roff, idx),
            }
        };
    }
    // SAFETY: AVX2 is this function's precondition; `nd = 16·N` in every `REG` arm.
    unsafe { go!(1 2 3 4 5 6) }
}

/// The per-pixel winners, and the right winners along the diagonals.
///
/// Pixel `x` updates the right winners `rc` / `rk` at `q = roff − x … q + nd − 1`, one lane
/// below the previous pixel's. Through memory that is two loads and two stores per vector, and
/// each load overlaps two stores the previous pixel has just made (which a CPU cannot forward).
/// With `REG`, the `nd` lanes the pixel touches are kept in `N` register pairs instead and
/// slide one lane per pixel (two shuffles per vector): the lane entering at `q` is read from
/// memory (no pixel of this row has written it yet), and the vector holding the lane that
/// leaves (`q + nd`, final once the previous pixel is done) is stored whole — the other lanes
/// that store writes are written again, later, by the pixels that finish them. Measured 5 %
/// faster per frame at 64 and 96 disparities (a variant keeping four copies in memory by
/// `x mod 4`, which removes the overlap but not the loads, gained nothing). Without `REG` the
/// updates go through memory.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn wta_row_window<const N: usize, const REG: bool>(
    s: &[u16],
    nd: usize,
    win: &mut Winners,
    rc: &mut [u16],
    rk: &mut [u16],
    roff: usize,
    idx: &[u16],
) {
    let w = win.len();
    assert!(nd.is_multiple_of(16) && nd > 0 && idx.len() >= nd && (!REG || nd == 16 * N));
    assert!(s.len() >= w * nd);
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
    let ones = _mm256_set1_epi16(-1);
    let nch = nd / 16;
    // `near[nd + d − k]` is all ones for |d − k| ≤ 1, zero otherwise: the runner-up's mask for
    // winner `k` is the window `near[nd − k..][..nd]`.
    if near.len() != 2 * nd + 16 {
        near.clear();
        near.resize(2 * nd + 16, 0);
        near[nd - 1..=nd + 1].fill(u16::MAX);
    }
    // The register window (`REG`): lanes `q .. q + nd` of `rc` / `rk` for the current pixel.
    let (mut wc, mut wk) = ([ones; N], [_mm256_setzero_si256(); N]);
    if REG && w > 0 {
        for j in 0..N {
            // SAFETY: lanes `roff + 16j .. roff + 16j + 16 ≤ roff + nd ≤ rc.len() = rk.len()`
            // (asserted).
            unsafe {
                wc[j] = ld(rc.as_ptr().add(roff + 16 * j));
                wk[j] = ld(rk.as_ptr().add(roff + 16 * j));
            }
        }
    }
    for x in 0..w {
        let sp = s[x * nd..(x + 1) * nd].as_ptr();
        let q = roff - x;
        if REG && x > 0 {
            // Slide one lane down: lane `q + nd` leaves with the top vector (stored whole at
            // `q + nd − 15 ≥ 1`, ending at `q + nd + 1 ≤ roff + nd`), lane `q` enters.
            // SAFETY: both stores write 16 lanes inside `rc` / `rk` (bounds above).
            unsafe {
                _mm256_storeu_si256(rc.as_mut_ptr().add(q + nd - 15).cast(), wc[N - 1]);
                _mm256_storeu_si256(rk.as_mut_ptr().add(q + nd - 15).cast(), wk[N - 1]);
            }
            let (ec, ek) = (
                _mm256_set1_epi16(rc[q] as i16),
                _mm256_set1_epi16(rk[q] as i16),
            );
            let (oc, ok) = (wc, wk);
            for j in 0..N {
                let (bc, bk) = if j == 0 {
                    (ec, ek)
                } else {
                    (oc[j - 1], ok[j - 1])
                };
                wc[j] =
                    _mm256_alignr_epi8::<14>(oc[j], _mm256_permute2x128_si256::<0x21>(bc, oc[j]));
                wk[j] =
                    _mm256_alignr_epi8::<14>(ok[j], _mm256_permute2x128_si256::<0x21>(bk, ok[j]));
            }
        }
        // SAFETY: `16k + 15 < nd` for `k < nch`: inside `s[x·nd..(x + 1)·nd]`, `idx` (`≥ nd`
        // lanes, asserted) and, at `q`, inside `rc` / `rk` (`q + nd ≤ roff + nd ≤ rc.len()`,
        // asserted); the `near` windows as noted below (`near` has `2·nd + 16` lanes).
        unsafe {
            let rcp = rc.as_mut_ptr().add(q);
            let rkp = rk.as_mut_ptr().add(q);
            let mut vmin = ones;
            for k in 0..nch {
                let o = 16 * k;
                let a = ld(sp.add(o));
                vmin = _mm256_min_epu16(vmin, a);
                let id = ld(idx.as_ptr().add(o));
                if REG {
                    // a < cur (unsigned) ⇔ max(a, cur) ≠ a: then the winner index is k·16 + lane.
                    let ge = _mm256_cmpeq_epi16(_mm256_max_epu16(a, wc[k]), a);
                    wk[k] = _mm256_blendv_epi8(id, wk[k], ge);
                    wc[k] = _mm256_min_epu16(a, wc[k]);
                } else {
                    let cur = ld(rcp.add(o));
                    let ge = _mm256_cmpeq_epi16(_mm256_max_epu16(a, cur), a);
                    let old = ld(rkp.add(o));
                    _mm256_storeu_si256(rkp.add(o).cast(), _mm256_blendv_epi8(id, old, ge));
                    _mm256_storeu_si256(rcp.add(o).cast(), _mm256_min_epu16(a, cur));
                }
            }
            let mn = hmin16(vmin);
            let mv = _mm256_set1_epi16(mn as i16);
            let mut kb = 0usize;
            for k in 0..nch {
                let m = _mm256_movemask_epi8(_mm256_cmpeq_epi16(ld(sp.add(16 * k)), mv)) as u32;
                if m != 0 {
                    kb = 16 * k + (m.trailing_zeros() / 2) as usize;
                    break;
                }
            }
            // Runner-up: the minimum with lanes kb − 1 ..= kb + 1 masked to u16::MAX. The
            // window `near[nd − kb + o..][..16]` lies in `1 ..= 2·nd − 1` (`kb < nd`, `o ≤ nd − 16`).
            let mut v2 = ones;
            let np = near.as_ptr().add(nd - kb);
            for k in 0..nch {
                let o = 16 * k;
                v2 = _mm256_min_epu16(v2, _mm256_or_si256(ld(sp.add(o)), ld(np.add(o))));
            }
            best[x] = kb as u16;
            minc[x] = mn;
            second[x] = hmin16(v2);
            // `kb < nd`: the neighbours read are inside this pixel's `nd` sums.
            cm[x] = if kb > 0 { *sp.add(kb - 1) } else { 0 };
            cp[x] = if kb + 1 < nd { *sp.add(kb + 1) } else { 0 };
        }
    }
    if REG && w > 0 {
        // The last pixel's window, lanes `q .. q + nd` with `q = roff − (w − 1)`.
        let q = roff + 1 - w;
        for j in 0..N {
            // SAFETY: `q + 16j + 16 ≤ q + nd ≤ rc.len()`.
            unsafe {
                _mm256_storeu_si256(rc.as_mut_ptr().add(q + 16 * j).cast(), wc[j]);
                _mm256_storeu_si256(rk.as_mut_ptr().add(q + 16 * j).cast(), wk[j]);
            }
        }
    }
}

/// Sixteen `u16` lanes at `p`.
///
/// # Safety
/// `p` must point at 16 readable `u16`s.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn ld(p: *const u16) -> __m256i {
    // SAFETY: the caller's contract; `loadu` has no alignment need.
    unsafe { _mm256_loadu_si256(p.cast()) }
}

/// [`super::kernels::finish_row`]'s rule in AVX2, eight pixels at a time in `i32` / `f32`
/// lanes: the uniqueness test as `S₂·(100 − ur) < S·100` in integers (no overflow: both sides
/// are below 2²³), the parabola with the scalar kernel's operations in the same order (`f32`
/// division and clamp are correctly rounded, so the result is the same bit for bit), masked
/// to 0 where it does not apply. The tail runs the scalar kernel.
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn finish_row_avx2(win: &Winners, rule: FinishRule, row: &mut [f32]) {
    let w = win.len().min(row.len());
    assert!(rule.nd < 1 << 16 && rule.uniqueness_ratio <= 100);
    let ur = rule.uniqueness_ratio as i32;
    let ld = |v: &[u16], x: usize| -> __m256i {
        let v = &v[x..x + 8];
        // SAFETY: `v` holds the 8 lanes read (the slice above is bounds-checked).
        _mm256_cvtepu16_epi32(unsafe { _mm_loadu_si128(v.as_ptr().cast()) })
    };
    let md = _mm256_set1_epi32(rule.min_disparity);
    let none = _mm256_set1_epi32(i32::from(u16::MAX));
    let (k100, kur) = (_mm256_set1_epi32(100), _mm256_set1_epi32(100 - ur));
    let (zero, last) = (
        _mm256_setzero_si256(),
        _mm256_set1_epi32(rule.nd as i32 - 1),
    );
    let (two, half) = (_mm256_set1_ps(2.0), _mm256_set1_ps(0.5));
    let nan = _mm256_set1_ps(f32::NAN);
    let n8 = w / 8 * 8;
    for x in (0..n8).step_by(8) {
        let (k, m) = (ld(&win.best, x), ld(&win.minc, x));
        let mut d = _mm256_cvtepi32_ps(_mm256_add_epi32(md, k));
        if rule.subpixel {
            let inner = _mm256_and_si256(_mm256_cmpgt_epi32(k, zero), _mm256_cmpgt_epi32(last, k));
            let cmf = _mm256_cvtepi32_ps(ld(&win.cm, x));
            let cpf = _mm256_cvtepi32_ps(ld(&win.cp, x));
            let mf = _mm256_cvtepi32_ps(m);
            let denom = _mm256_sub_ps(_mm256_add_ps(cmf, cpf), _mm256_mul_ps(two, mf));
            let off = _mm256_div_ps(_mm256_sub_ps(cmf, cpf), _mm256_mul_ps(two, denom));
            let off = _mm256_min_ps(_mm256_max_ps(off, _mm256_sub_ps(zero_ps(), half)), half);
            let apply = _mm256_and_ps(
                _mm256_castsi256_ps(inner),
                _mm256_cmp_ps::<_CMP_GT_OQ>(denom, zero_ps()),
            );
            d = _mm256_add_ps(d, _mm256_and_ps(off, apply));
        }
        if ur > 0 {
            let s2 = ld(&win.second, x);
            let fail = _mm256_andnot_si256(
                _mm256_cmpeq_epi32(s2, none),
                _mm256_cmpgt_epi32(_mm256_mullo_epi32(m, k100), _mm256_mullo_epi32(s2, kur)),
            );
            d = _mm256_blendv_ps(d, nan, _mm256_castsi256_ps(fail));
        }
        // SAFETY: `x + 8 ≤ w ≤ row.len()`.
        unsafe { _mm256_storeu_ps(row.as_mut_ptr().add(x), d) };
    }
    super::kernels::finish_row_from(win, rule, row, n8);
}

/// An all-zero `f32` vector.
#[target_feature(enable = "avx2")]
#[inline]
fn zero_ps() -> __m256 {
    _mm256_setzero_ps()
}

/// [`super::kernels::census_row_scalar`] in AVX2, 32 pixels at a time: each neighbour is one
/// signed byte compare of 32 pixels (the rows hold flipped grey values); eight neighbours OR into one byte (bits `8g ..= 8g + 7` of the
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
                    // The rows hold `v ^ 0x80`: n < c (grey) ⇔ c > n (signed bytes).
                    let lt = _mm256_cmpgt_epi8(c, n);
                    let b = _mm256_set1_epi8((1u8 << (bit % 8)) as i8);
                    g[bit / 8] = _mm256_or_si256(g[bit / 8], _mm256_and_si256(lt, b));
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

/// Minimum of `v`'s 32 `u8` lanes.
#[target_feature(enable = "avx2")]
#[inline]
fn hmin32(v: __m256i) -> u8 {
    let m = _mm_min_epu8(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
    // Each word's low byte becomes the minimum of its two bytes, its high byte 0.
    let m = _mm_min_epu8(m, _mm_srli_epi16::<8>(m));
    (_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xff) as u8
}

/// All lanes set to the minimum of `v`'s 32 `u8` lanes.
#[target_feature(enable = "avx2")]
#[inline]
fn bmin32(v: __m256i) -> __m256i {
    let m = _mm_min_epu8(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v));
    let m = _mm_min_epu8(m, _mm_srli_epi16::<8>(m));
    _mm256_broadcastb_epi8(_mm_minpos_epu16(m))
}

/// [`step16`] on 32 `u8` lanes. Exact when `p2 + C_max ≤ 255` (the caller's bound): every
/// path cost is then ≤ 255, the `+ p1` term saturates only above the centre lane `b` (so the
/// minimum is unchanged), `t ≥ m` and the result does not wrap.
#[target_feature(enable = "avx2")]
#[inline]
fn step32(
    a: __m256i,
    b: __m256i,
    e: __m256i,
    c: __m256i,
    p1: __m256i,
    m: __m256i,
    p2: __m256i,
) -> __m256i {
    let t = _mm256_min_epu8(b, _mm256_adds_epu8(_mm256_min_epu8(a, e), p1));
    _mm256_add_epi8(_mm256_min_epu8(_mm256_sub_epi8(t, m), p2), c)
}

/// [`shifted`] for 32 `u8` lanes.
#[target_feature(enable = "avx2")]
#[inline]
fn shifted8<const N: usize>(h: &[__m256i; N], k: usize, sent: __m256i) -> (__m256i, __m256i) {
    let before = if k == 0 { sent } else { h[k - 1] };
    let after = if k + 1 == N { sent } else { h[k + 1] };
    let t0 = _mm256_permute2x128_si256::<0x21>(before, h[k]);
    let t1 = _mm256_permute2x128_si256::<0x21>(h[k], after);
    (
        _mm256_alignr_epi8::<15>(h[k], t0),
        _mm256_alignr_epi8::<1>(t1, h[k]),
    )
}

/// The byte kernels keep a row's partial sums in *pair order*: within each block of 32
/// disparities, the first 16 `u16` lanes hold disparities `0..8` and `16..24` and the second
/// `8..16` and `24..32` — what the in-lane byte unpacks give, so that adding byte path costs
/// into `u16` sums takes no lane-crossing shuffle. The pass that writes a row's final sums
/// stores them in disparity order ([`disparity_order`]).
///
/// The `u16` sums of byte vectors `a` and `b`, lane by lane, in pair order
/// (`maddubs` of the interleaved bytes with ones: `a + b ≤ 510`, no saturation).
#[target_feature(enable = "avx2")]
#[inline]
fn sum_pair(a: __m256i, b: __m256i) -> (__m256i, __m256i) {
    let ones = _mm256_set1_epi8(1);
    (
        _mm256_maddubs_epi16(_mm256_unpacklo_epi8(a, b), ones),
        _mm256_maddubs_epi16(_mm256_unpackhi_epi8(a, b), ones),
    )
}

/// The byte vector `a` widened to `u16`, in pair order.
#[target_feature(enable = "avx2")]
#[inline]
fn widen_pair_order(a: __m256i) -> (__m256i, __m256i) {
    let z = _mm256_setzero_si256();
    (_mm256_unpacklo_epi8(a, z), _mm256_unpackhi_epi8(a, z))
}

/// Two pair-order vectors (one block of 32 disparities) in disparity order.
#[target_feature(enable = "avx2")]
#[inline]
fn disparity_order(lo: __m256i, hi: __m256i) -> (__m256i, __m256i) {
    (
        _mm256_permute2x128_si256::<0x20>(lo, hi),
        _mm256_permute2x128_si256::<0x31>(lo, hi),
    )
}

/// Adds the pair-order block `(lo, hi)` into the 32 sums at `so` by `mode` (pair order in
/// memory; disparity order once `last`).
///
/// # Safety
/// `so` must point to 32 writable `u16` lanes.
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn store_sums(so: *mut u16, lo: __m256i, hi: __m256i, mode: SumMode, last: bool) {
    // SAFETY: 32 lanes at `so`, the caller's contract.
    unsafe {
        let (p0, p1) = (so.cast::<__m256i>(), so.add(16).cast::<__m256i>());
        let (lo, hi) = match mode {
            SumMode::None => return,
            SumMode::Write => (lo, hi),
            SumMode::Add => (
                _mm256_adds_epu16(_mm256_loadu_si256(p0), lo),
                _mm256_adds_epu16(_mm256_loadu_si256(p1), hi),
            ),
        };
        let (lo, hi) = if last {
            disparity_order(lo, hi)
        } else {
            (lo, hi)
        };
        _mm256_storeu_si256(p0, lo);
        _mm256_storeu_si256(p1, hi);
    }
}

/// The path buffers of the byte kernels: per direction the previous and current row's path
/// costs (`nd + 2` lanes per pixel, [`super::kernels::SENTINEL8`] at both ends) and their per-pixel minima.
pub(crate) struct BytePaths<'a> {
    /// Previous row's path costs, per direction.
    pub prev: &'a [Vec<u8>; 3],
    /// Previous row's minima.
    pub prev_min: &'a [Vec<u8>; 3],
    /// This row's path costs (written).
    pub cur: &'a mut [Vec<u8>; 3],
    /// This row's minima (written).
    pub cur_min: &'a mut [Vec<u8>; 3],
    /// A path start: 0 for every disparity, sentinels at both ends.
    pub zero: &'a [u8],
}

/// [`down_row_avx2`] with the path costs in 32 `u8` lanes: the same recurrence, the same sums
/// (`u16`), bit for bit, when `p2 + 63 ≤ 255` (costs are ≤ 63, adaptive penalties ≤ `p2`), as
/// the caller checks. Half the path-cost memory and twice the lanes per instruction. The sums
/// in `s` are read (`Add`) in pair order ([`sum_pair`]) and written in pair order, or in
/// disparity order when `last` (the pass that completes the row).
///
/// # Safety
/// The CPU must have AVX2; `nd = 32·N`, `1 ≤ D ≤ 3`; `p1 < p2[·] ≤ 192`.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn down_row8_avx2<const N: usize, const D: usize, const HORIZ: bool>(
    cost: &[u8],
    paths: BytePaths<'_>,
    dx: &[i32],
    p1: u16,
    p2: &[Vec<u16>; 3],
    p2f: &[u16],
    first: bool,
    s: &mut [u16],
    mode: SumMode,
    last: bool,
) {
    let BytePaths {
        prev,
        prev_min,
        cur,
        cur_min,
        zero,
    } = paths;
    let nd = 32 * N;
    let nds = nd + 2;
    let w = cur_min[0].len();
    assert!(D >= 1 && D <= 3 && dx.len() >= D && zero.len() == nds && cost.len() >= w * nd);
    for i in 0..D {
        assert!(prev[i].len() == w * nds && cur[i].len() == w * nds);
        assert!(prev_min[i].len() == w && cur_min[i].len() == w && p2[i].len() >= w);
    }
    assert!(mode == SumMode::None || s.len() >= w * nd);
    assert!(!HORIZ || (p2f.len() >= w && mode != SumMode::None));
    let p1v = _mm256_set1_epi8(p1 as u8 as i8);
    let sent = _mm256_set1_epi8(super::kernels::SENTINEL8 as i8);
    let mut h = [_mm256_setzero_si256(); N];
    let mut hm = _mm256_setzero_si256();
    let sp = s.as_mut_ptr();
    for x in 0..w {
        let mut lp = [zero.as_ptr(); D];
        let mut mv = [_mm256_setzero_si256(); D];
        let mut p2v = [_mm256_setzero_si256(); D];
        let mut mn = [_mm256_set1_epi8(-1); D];
        let mut cp = [std::ptr::null_mut::<u8>(); D];
        for i in 0..D {
            let px = x as i64 + i64::from(dx[i]);
            if !first && (0..w as i64).contains(&px) {
                let px = px as usize;
                lp[i] = prev[i][px * nds..(px + 1) * nds].as_ptr();
                mv[i] = _mm256_set1_epi8(prev_min[i][px] as i8);
            }
            p2v[i] = _mm256_set1_epi8(p2[i][x] as u8 as i8);
            cp[i] = cur[i][x * nds..(x + 1) * nds].as_mut_ptr();
        }
        let p2h = if HORIZ {
            _mm256_set1_epi8(p2f[x] as u8 as i8)
        } else {
            p2v[0]
        };
        let mut hn = [_mm256_setzero_si256(); N];
        let mut hmn = _mm256_set1_epi8(-1);
        let cx = cost[x * nd..(x + 1) * nd].as_ptr();
        for k in 0..N {
            let o = 32 * k;
            // SAFETY: `o + 32 ≤ nd`: the cost load reads `cost[x·nd + o..][..32]`; each `lp` is a
            // padded row of `nds = nd + 2` bytes, so loads at `o`, `o + 1`, `o + 2` end by
            // `o + 34 ≤ nds`; the store at `1 + o` ends by `o + 33 ≤ nds`; `s` holds `w·nd`.
            unsafe {
                let c = _mm256_loadu_si256(cx.add(o).cast());
                // This pixel's path costs for the block (at most 3 + 1 vectors).
                let mut v = [_mm256_setzero_si256(); 4];
                for i in 0..D {
                    let a = _mm256_loadu_si256(lp[i].add(o).cast());
                    let b = _mm256_loadu_si256(lp[i].add(o + 1).cast());
                    let e = _mm256_loadu_si256(lp[i].add(o + 2).cast());
                    v[i] = step32(a, b, e, c, p1v, mv[i], p2v[i]);
                    _mm256_storeu_si256(cp[i].add(1 + o).cast(), v[i]);
                    mn[i] = _mm256_min_epu8(mn[i], v[i]);
                }
                if HORIZ {
                    let (a, e) = shifted8(&h, k, sent);
                    let hv = step32(a, h[k], e, c, p1v, hm, p2h);
                    hn[k] = hv;
                    hmn = _mm256_min_epu8(hmn, hv);
                    v[D] = hv;
                }
                if mode != SumMode::None {
                    // Pairs by `maddubs`, an odd one out widened; in pair order.
                    let n = D + usize::from(HORIZ);
                    let (mut lo, mut hi) = if n == 1 {
                        widen_pair_order(v[0])
                    } else {
                        sum_pair(v[0], v[1])
                    };
                    if n == 3 {
                        let (l2, h2) = widen_pair_order(v[2]);
                        (lo, hi) = (_mm256_add_epi16(lo, l2), _mm256_add_epi16(hi, h2));
                    } else if n == 4 {
                        let (l2, h2) = sum_pair(v[2], v[3]);
                        (lo, hi) = (_mm256_add_epi16(lo, l2), _mm256_add_epi16(hi, h2));
                    }
                    store_sums(sp.add(x * nd + o), lo, hi, mode, last);
                }
            }
        }
        for i in 0..D {
            cur_min[i][x] = hmin32(mn[i]);
        }
        if HORIZ {
            h = hn;
            hm = bmin32(hmn);
        }
    }
}

/// [`horizontal_bwd_avx2`] with the path costs in 32 `u8` lanes (exact under the bound of
/// [`down_row8_avx2`]); `s` in pair order, left in pair order or, when `last`, in disparity
/// order.
///
/// # Safety
/// The CPU must have AVX2; `32·N` disparities; `p1 < p2b[·] ≤ 192`.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn horizontal_bwd8_avx2<const N: usize>(
    cost: &[u8],
    s: &mut [u16],
    p1: u16,
    p2b: &[u16],
    last: bool,
) {
    let nd = 32 * N;
    let w = p2b.len();
    assert!(cost.len() >= w * nd && s.len() >= w * nd);
    let p1v = _mm256_set1_epi8(p1 as u8 as i8);
    let sent = _mm256_set1_epi8(super::kernels::SENTINEL8 as i8);
    let mut h = [_mm256_setzero_si256(); N];
    let mut hm = _mm256_setzero_si256();
    for x in (0..w).rev() {
        let p2h = _mm256_set1_epi8(p2b[x] as u8 as i8);
        let cx = cost[x * nd..(x + 1) * nd].as_ptr();
        let sx = s[x * nd..(x + 1) * nd].as_mut_ptr();
        let mut hn = [_mm256_setzero_si256(); N];
        let mut hmn = _mm256_set1_epi8(-1);
        for k in 0..N {
            // SAFETY: `32k + 32 ≤ nd`: inside this pixel's `nd` costs and sums.
            unsafe {
                let c = _mm256_loadu_si256(cx.add(32 * k).cast());
                let (a, e) = shifted8(&h, k, sent);
                let v = step32(a, h[k], e, c, p1v, hm, p2h);
                hn[k] = v;
                hmn = _mm256_min_epu8(hmn, v);
                let (vl, vh) = widen_pair_order(v);
                store_sums(sx.add(32 * k), vl, vh, SumMode::Add, last);
            }
        }
        h = hn;
        hm = bmin32(hmn);
    }
}

/// [`down_row8_avx2`] for `n = nd / 32` in `1..=4` and the 1 or 3 paths of `dx`.
///
/// # Safety
/// As [`down_row8_avx2`]; `n` in `1..=4` and `dx.len()` in `{1, 3}` (else it panics).
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn down_row8(
    n: usize,
    horiz: bool,
    cost: &[u8],
    paths: BytePaths<'_>,
    dx: &[i32],
    p1: u16,
    p2: &[Vec<u16>; 3],
    p2f: &[u16],
    first: bool,
    s: &mut [u16],
    mode: SumMode,
    last: bool,
) {
    macro_rules! go {
        ($($n:literal)*) => {
            match (n, dx.len(), horiz) {
                $(
                    ($n, 1, false) => down_row8_avx2::<$n, 1, false>(cost, paths, dx, p1, p2, p2f, first, s, mode, last),
                    ($n, 1, true) => down_row8_avx2::<$n, 1, true>(cost, paths, dx, p1, p2, p2f, first, s, mode, last),
                    ($n, 3, false) => down_row8_avx2::<$n, 3, false>(cost, paths, dx, p1, p2, p2f, first, s, mode, last),
                    ($n, 3, true) => down_row8_avx2::<$n, 3, true>(cost, paths, dx, p1, p2, p2f, first, s, mode, last),
                )*
                _ => unreachable!("byte SGM rows: nd / 32 = {n} paths {}", dx.len()),
            }
        };
    }
    // SAFETY: AVX2 and the sizes are this function's preconditions.
    unsafe { go!(1 2 3 4) }
}

/// [`horizontal_bwd8_avx2`] for `n = nd / 32` in `1..=4`.
///
/// # Safety
/// As [`horizontal_bwd8_avx2`]; `n` in `1..=4` (else it panics).
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn horizontal_bwd8(
    n: usize,
    cost: &[u8],
    s: &mut [u16],
    p1: u16,
    p2b: &[u16],
    last: bool,
) {
    macro_rules! go {
        ($($n:literal)*) => {
            match n {
                $( $n => horizontal_bwd8_avx2::<$n>(cost, s, p1, p2b, last), )*
                _ => unreachable!("byte SGM rows: nd / 32 = {n}"),
            }
        };
    }
    // SAFETY: AVX2 and the sizes are this function's preconditions.
    unsafe { go!(1 2 3 4) }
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

    /// `v` (sums of whole 32-disparity blocks) between disparity order and the byte kernels'
    /// pair order: the middle two quarters of each block swap places, so the map is its own
    /// inverse.
    fn swap_pair_order(v: &[u16]) -> Vec<u16> {
        assert_eq!(v.len() % 32, 0);
        let mut out = v.to_vec();
        for (o, i) in out.chunks_exact_mut(32).zip(v.chunks_exact(32)) {
            o[8..16].copy_from_slice(&i[16..24]);
            o[16..24].copy_from_slice(&i[8..16]);
        }
        out
    }

    /// The byte kernels against the 16-bit fused kernels on random rows at the bound
    /// (`p2 = 192`, costs up to 63, previous path costs up to `p2 + 63 = 255`), every width
    /// `N`, 1 and 3 directions, with and without the horizontal path, writing and adding.
    #[test]
    fn byte_kernels_match_word_kernels() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut g = stereotype_testkit::rng(23);
        let w = 37;
        let dxs = [-1i32, 0, 1];
        for n in 1..=4usize {
            let nd = 32 * n;
            let nds = nd + 2;
            for (d, horiz, mode, first, last) in [
                (1usize, false, SumMode::Write, false, false),
                (1, false, SumMode::Write, false, true),
                (3, true, SumMode::Add, false, false),
                (3, true, SumMode::Add, false, true),
                (3, false, SumMode::Add, false, true),
                (3, false, SumMode::None, false, true),
                (1, true, SumMode::Write, true, true),
                (1, true, SumMode::Add, false, false),
            ] {
                let (p1, p2max) = (g.random_range(1..40u16), 192u16);
                let cost: Vec<u8> = (0..w * nd).map(|_| g.random_range(0..=63)).collect();
                let p2: [Vec<u16>; 3] = std::array::from_fn(|_| {
                    (0..w).map(|_| g.random_range(p1 + 1..=p2max)).collect()
                });
                let p2f: Vec<u16> = (0..w).map(|_| g.random_range(p1 + 1..=p2max)).collect();
                let p2b: Vec<u16> = (0..w).map(|_| g.random_range(p1 + 1..=p2max)).collect();
                // Previous path rows: costs up to p2 + 63 over a per-pixel floor, some lanes equal.
                let prev8: [Vec<u8>; 3] = std::array::from_fn(|_| {
                    let mut v = vec![kernels::SENTINEL8; w * nds];
                    for x in 0..w {
                        let lo = g.random_range(0..=60u8);
                        for k in 1..=nd {
                            v[x * nds + k] = g.random_range(lo..=255);
                        }
                    }
                    v
                });
                let prev_min8: [Vec<u8>; 3] = std::array::from_fn(|i| {
                    (0..w)
                        .map(|x| {
                            *prev8[i][x * nds + 1..x * nds + nd + 1]
                                .iter()
                                .min()
                                .unwrap()
                        })
                        .collect()
                });
                let widen_row = |v: &[u8], sent: u16| -> Vec<u16> {
                    v.iter()
                        .enumerate()
                        .map(|(j, &b)| {
                            if j % nds == 0 || j % nds == nds - 1 {
                                sent
                            } else {
                                u16::from(b)
                            }
                        })
                        .collect()
                };
                let prev: [Vec<u16>; 3] =
                    std::array::from_fn(|i| widen_row(&prev8[i], kernels::SENTINEL));
                let prev_min: [Vec<u16>; 3] =
                    std::array::from_fn(|i| prev_min8[i].iter().map(|&m| u16::from(m)).collect());
                let s0: Vec<u16> = (0..w * nd).map(|_| g.random_range(0..2000)).collect();
                let mut zero = vec![0u16; nds];
                (zero[0], zero[nd + 1]) = (kernels::SENTINEL, kernels::SENTINEL);
                let mut zero8 = vec![0u8; nds];
                (zero8[0], zero8[nd + 1]) = (kernels::SENTINEL8, kernels::SENTINEL8);

                let mut cur: [Vec<u16>; 3] =
                    std::array::from_fn(|_| vec![kernels::SENTINEL; w * nds]);
                let mut cur_min: [Vec<u16>; 3] = std::array::from_fn(|_| vec![0; w]);
                let mut want = s0.clone();
                let mut cur8: [Vec<u8>; 3] =
                    std::array::from_fn(|_| vec![kernels::SENTINEL8; w * nds]);
                let mut cur_min8: [Vec<u8>; 3] = std::array::from_fn(|_| vec![0; w]);
                let mut got;
                let dx = if d == 1 { &dxs[1..2] } else { &dxs[..] };
                // SAFETY: AVX2 probed above; sizes as the kernels assert.
                unsafe {
                    down_row(
                        2 * n,
                        horiz,
                        &cost,
                        &prev,
                        &prev_min,
                        &mut cur,
                        &mut cur_min,
                        dx,
                        p1,
                        &p2,
                        &p2f,
                        &zero,
                        first,
                        &mut want,
                        mode,
                    );
                    let paths = BytePaths {
                        prev: &prev8,
                        prev_min: &prev_min8,
                        cur: &mut cur8,
                        cur_min: &mut cur_min8,
                        zero: &zero8,
                    };
                    // The byte kernels keep partial sums in pair order: the word kernels'
                    // starting sums go in reordered; what comes out is in disparity order
                    // when the last kernel was told so (and wrote), else in pair order.
                    got = swap_pair_order(&s0);
                    down_row8(
                        n,
                        horiz,
                        &cost,
                        paths,
                        dx,
                        p1,
                        &p2,
                        &p2f,
                        first,
                        &mut got,
                        mode,
                        last && !horiz,
                    );
                    if horiz {
                        horizontal_bwd(2 * n, &cost, &mut want, p1, &p2b);
                        horizontal_bwd8(n, &cost, &mut got, p1, &p2b, last);
                    }
                }
                if !(last && mode != SumMode::None) {
                    got = swap_pair_order(&got);
                }
                let what = format!("nd {nd} dirs {d} horiz {horiz} first {first} last {last}");
                assert_eq!(got, want, "{what}: sums");
                for i in 0..d {
                    assert_eq!(
                        widen_row(&cur8[i], kernels::SENTINEL),
                        cur[i],
                        "{what}: path {i}"
                    );
                    let m8: Vec<u16> = cur_min8[i].iter().map(|&m| u16::from(m)).collect();
                    assert_eq!(m8, cur_min[i], "{what}: minima {i}");
                }
            }
        }
    }

    #[test]
    fn hamming_avx2_matches_scalar() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut g = stereotype_testkit::rng(29);
        for nd in [32usize, 64, 96, 128, 256] {
            let w = 37;
            // Words with every popcount 0..=64 among them (all-zero and all-one included).
            fn word(g: &mut impl RngExt) -> u64 {
                match g.random_range(0..4) {
                    0 => 0,
                    1 => u64::MAX,
                    _ => g.random::<u64>() >> g.random_range(0..64),
                }
            }
            let cl: Vec<u64> = (0..w).map(|_| word(&mut g)).collect();
            let crr: Vec<u64> = (0..w + nd + 3).map(|_| word(&mut g)).collect();
            let off = w + 1;
            let mut want = vec![0u8; w * nd];
            kernels::hamming_row_scalar(&cl, &crr, off, nd, &mut want);
            let mut got = vec![1u8; w * nd];
            // SAFETY: probed above.
            unsafe { hamming_row_avx2(&cl, &crr, off, nd, &mut got) };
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
            // The definition on the grey values the flipped rows stand for: bit b (row-major
            // neighbour b, centre skipped) set when that neighbour is darker.
            for (x, &cw) in want.iter().enumerate() {
                let grey = |dy: usize, dx: usize| rows[dy][x + dx] ^ 0x80;
                let mut bit = 0;
                for dy in 0..7 {
                    for dx in 0..9 {
                        if (dy, dx) != (3, 4) {
                            let set = cw >> bit & 1 == 1;
                            assert_eq!(set, grey(dy, dx) < grey(3, 4), "w {w} x {x} bit {bit}");
                            bit += 1;
                        }
                    }
                }
            }
            let mut got = vec![7u64; w];
            // SAFETY: probed above.
            unsafe { census_row_avx2(&r, &mut got) };
            assert_eq!(got, want, "w {w}");
        }
    }

    /// The AVX2 finish against the scalar rule on random winners: `k` at both ends of the
    /// range and inside, flat and inverted parabolas (`denom ≤ 0`), runners-up absent
    /// (`u16::MAX`), equal to and just around the uniqueness threshold, costs up to `u16::MAX`;
    /// uniqueness 0, 10 and 100, sub-pixel on and off, negative and positive `min_disparity`,
    /// widths around the 8-pixel chunk.
    #[test]
    fn finish_matches_scalar() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut g = stereotype_testkit::rng(41);
        for case in 0..300 {
            let w = case % 37;
            let nd = [16usize, 64, 128][case % 3];
            let hi = [40u16, 2000, u16::MAX][case % 3 / 2 + case % 2];
            let mut win = Winners::default();
            win.resize(w);
            for x in 0..w {
                let k = match g.random_range(0..4) {
                    0 => 0,
                    1 => nd - 1,
                    _ => g.random_range(0..nd),
                };
                let m = g.random_range(0..=hi.min(60000));
                win.best[x] = k as u16;
                win.minc[x] = m;
                win.cm[x] = if k > 0 { g.random_range(m..=hi) } else { 0 };
                win.cp[x] = if k + 1 < nd {
                    g.random_range(m..=hi)
                } else {
                    0
                };
                win.second[x] = match g.random_range(0..4) {
                    0 => u16::MAX,
                    // Around m·100 / 90 (the threshold at ratio 10).
                    1 => (u32::from(m) * 100 / 90 + g.random_range(0..3)).min(65534) as u16,
                    _ => g.random_range(m..=hi),
                };
            }
            let rule = FinishRule {
                nd,
                min_disparity: [0, -7, 12][case % 3],
                uniqueness_ratio: [0, 10, 100, 10][case % 4],
                subpixel: case % 5 != 0,
            };
            let mut want = vec![1.5f32; w + 2];
            kernels::finish_row_from(&win, rule, &mut want, 0);
            let mut got = vec![1.5f32; w + 2];
            // SAFETY: probed above.
            unsafe { finish_row_avx2(&win, rule, &mut got) };
            let b = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(b(&got), b(&want), "case {case}: {rule:?}");
        }
    }

    #[test]
    fn wta_matches_scalar() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut g = stereotype_testkit::rng(18);
        let avx512 =
            std::is_x86_feature_detected!("avx512f") && std::is_x86_feature_detected!("avx512bw");
        for (nd, hi) in [
            (16usize, 5u16),
            (48, 40),
            (128, 3),
            (64, u16::MAX),
            (160, 50),
            (32, 4),
            (96, 30),
            (256, 6),
        ] {
            let w = 29;
            let s: Vec<u16> = (0..w * nd).map(|_| g.random_range(0..=hi)).collect();
            let idx: Vec<u16> = (0..nd as u16).collect();
            let roff = w + 3;
            // Right winners held before the row: mostly none, some beaten and some not (the
            // kernel must keep an entry that no cost of the row beats strictly).
            let rl = roff + nd + 5;
            let rc0: Vec<u16> = (0..rl)
                .map(|_| match g.random_range(0..3) {
                    0 => g.random_range(0..=hi),
                    _ => u16::MAX,
                })
                .collect();
            let rk0: Vec<u16> = (0..rl).map(|_| g.random_range(0..nd as u16)).collect();
            // 0: scalar, 1: AVX2, 2: AVX-512.
            let run = |level: u8| {
                let mut win = Winners::default();
                win.resize(w);
                let (mut rc, mut rk) = (rc0.clone(), rk0.clone());
                match level {
                    // SAFETY: probed above.
                    1 => unsafe { wta_row_avx2(&s, nd, &mut win, &mut rc, &mut rk, roff, &idx) },
                    // SAFETY: probed above (the caller checks `avx512`).
                    2 => unsafe {
                        super::super::simd512::wta_row(
                            &s, nd, &mut win, &mut rc, &mut rk, roff, &idx,
                        )
                    },
                    _ => kernels::wta_row_scalar(&s, nd, &mut win, &mut rc, &mut rk, roff, &idx),
                }
                let Winners {
                    best,
                    minc,
                    second,
                    cm,
                    cp,
                    ..
                } = win;
                (best, minc, second, cm, cp, rc, rk)
            };
            let want = run(0);
            assert!(run(1) == want, "nd {nd} hi {hi}");
            if avx512 && nd % 32 == 0 {
                assert!(run(2) == want, "nd {nd} hi {hi}: AVX-512");
            }
        }
    }
}
