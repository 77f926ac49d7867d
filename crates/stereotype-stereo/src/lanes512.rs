//! AVX-512 helpers shared by the BM and SGM kernels: horizontal minimum and first-minimum lane
//! of `u16` lanes held in registers.

use std::arch::x86_64::*;

/// Minimum of the 32 `u16` lanes of `v`.
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
pub(crate) fn hmin_u16(v: __m512i) -> u16 {
    let m = _mm256_min_epu16(_mm512_castsi512_si256(v), _mm512_extracti64x4_epi64::<1>(v));
    let m = _mm_min_epu16(_mm256_castsi256_si128(m), _mm256_extracti128_si256::<1>(m));
    (_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xffff) as u16
}

/// The minimum of the `32·N` lanes of `a` and the first lane holding it.
///
/// The first lane: for up to 128 lanes from two 64-bit compare masks and one select (no
/// branch on where the minimum lies: measured 1–3 % faster in the BM band than scanning, and
/// the scan faster than a chain of selects over every register); above, the scan with an
/// early exit.
#[target_feature(enable = "avx512f,avx512bw")]
#[inline]
pub(crate) fn first_min_u16<const N: usize>(a: &[__m512i; N]) -> (u16, usize) {
    let mut v = a[0];
    for &x in &a[1..] {
        v = _mm512_min_epu16(v, x);
    }
    let mn = hmin_u16(v);
    let mv = _mm512_set1_epi16(mn as i16);
    if N <= 4 {
        let eq = |k: usize| {
            if k < N {
                u64::from(_mm512_cmpeq_epi16_mask(a[k], mv))
            } else {
                0
            }
        };
        let (lo, hi) = (eq(0) | eq(1) << 32, eq(2) | eq(3) << 32);
        let first = if N <= 2 || lo != 0 {
            lo.trailing_zeros() as usize
        } else {
            64 + hi.trailing_zeros() as usize
        };
        return (mn, first);
    }
    for (k, &x) in a.iter().enumerate() {
        let m = _mm512_cmpeq_epi16_mask(x, mv);
        if m != 0 {
            return (mn, 32 * k + m.trailing_zeros() as usize);
        }
    }
    (mn, 0)
}
