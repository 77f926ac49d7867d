//! Row kernels of the fixed-point bilinear remap (private; see [`crate::remap`]).
//!
//! Design. OpenCV's 15-bit weight table for bilinear remap (`INTER_REMAP_COEF_BITS`) holds, for
//! sub-pixel indices `fx, fy ∈ 0..32`, the weights `(32−fx)(32−fy)·32, fx(32−fy)·32,
//! (32−fx)fy·32, fx·fy·32`: exact integers, so `(Σ p·w₁₅ + 2¹⁴) >> 15 = (Σ p·w₁₀ + 2⁹) >> 10`
//! with the 10-bit weights `w₁₀ = w₁₅ / 32 ≤ 1024`. These fit `i16`, so the SIMD kernels use
//! `pmaddwd` on (pixel, pixel) word pairs and are **bit-exact** with the scalar reference
//! ([`fixed_row_scalar`]), which keeps the 15-bit form.
//!
//! Each kernel has two stages per block of pixels: a scalar *staging* loop reads the four taps of
//! every output pixel through bounds-checked row slices (taps outside the source take the border
//! value, exactly as in the scalar kernel), then SIMD computes weights from the sub-pixel index,
//! blends, rounds and packs. Staging is sound safe code (no gathers through pointers that outlive
//! a row slice); the arithmetic, which is most of the scalar kernel's time, runs 4–8 pixels at a
//! time.

use stereotype_core::Rgb8;

/// Sub-pixel bits per axis (OpenCV `INTER_BITS`).
pub(crate) const INTER_BITS: u32 = 5;
pub(crate) const INTER_TAB: usize = 1 << INTER_BITS;
/// Weight precision of the scalar reference (OpenCV `INTER_REMAP_COEF_BITS`).
const COEF_BITS: u32 = 15;
const ROUND15: i32 = 1 << (COEF_BITS - 1);

/// The instruction set a kernel runs on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Isa {
    /// The reference.
    Scalar,
    /// SSE4.1 (x86-64).
    Sse41,
    /// AVX2 (x86-64).
    Avx2,
}

impl Isa {
    /// The best instruction set this CPU has (detected at run time).
    pub(crate) fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
            if is_x86_feature_detected!("sse4.1") {
                return Isa::Sse41;
            }
        }
        Isa::Scalar
    }
    /// Whether this CPU can run `self`.
    #[cfg(test)]
    pub(crate) fn available(self) -> bool {
        match self {
            Isa::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Sse41 => is_x86_feature_detected!("sse4.1"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => is_x86_feature_detected!("avx2"),
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }
}

/// The source rows of a remap, each at least `w` pixels long (the invariant the unchecked
/// loads of the SIMD fast paths rely on).
pub(crate) struct Rows<'a, P> {
    rows: Vec<&'a [P]>,
    w: usize,
}

impl<'a, P> Rows<'a, P> {
    /// The rows of `slices`; the width is the shortest row's length.
    pub(crate) fn new(slices: Vec<&'a [P]>) -> Self {
        let w = slices.iter().map(|r| r.len()).min().unwrap_or(0);
        Self { rows: slices, w }
    }
}

/// The 32×32 table of 15-bit bilinear weights (OpenCV's `BilinearTab_i` for 8-bit images).
fn weight_table() -> &'static [[i32; 4]; INTER_TAB * INTER_TAB] {
    static TAB: std::sync::OnceLock<Box<[[i32; 4]; INTER_TAB * INTER_TAB]>> =
        std::sync::OnceLock::new();
    TAB.get_or_init(|| {
        let mut t = Box::new([[0i32; 4]; INTER_TAB * INTER_TAB]);
        let scale = f64::from(1u32 << COEF_BITS);
        for fy in 0..INTER_TAB {
            for fx in 0..INTER_TAB {
                let a = fx as f64 / INTER_TAB as f64;
                let b = fy as f64 / INTER_TAB as f64;
                let w = [(1.0 - a) * (1.0 - b), a * (1.0 - b), (1.0 - a) * b, a * b];
                let mut iw = [0i32; 4];
                for k in 0..4 {
                    iw[k] = (w[k] * scale).round() as i32;
                }
                // Put any rounding residue on the largest weight (as OpenCV's initInterTab2D);
                // with 5-bit indices the weights are exact and the residue is zero.
                let sum: i32 = iw.iter().sum();
                let kmax = (0..4).max_by_key(|&k| iw[k]).unwrap_or(0);
                iw[kmax] += (1 << COEF_BITS) - sum;
                t[fy * INTER_TAB + fx] = iw;
            }
        }
        t
    })
}

/// The 10-bit weights `[w0, w1, w2, w3]` as four little-endian `u16` words in a `u64`.
fn weight_table_u64() -> &'static [u64; INTER_TAB * INTER_TAB] {
    static TAB: std::sync::OnceLock<Box<[u64; INTER_TAB * INTER_TAB]>> = std::sync::OnceLock::new();
    TAB.get_or_init(|| {
        let mut t = Box::new([0u64; INTER_TAB * INTER_TAB]);
        for (i, w) in weight_table().iter().enumerate() {
            let mut v = 0u64;
            for (k, &wk) in w.iter().enumerate() {
                v |= ((wk >> 5) as u64) << (16 * k);
            }
            t[i] = v;
        }
        t
    })
}

/// Channel access for the fixed-point kernel.
pub(crate) trait Channels<const C: usize>: Copy {
    fn get(&self) -> [u8; C];
    fn make(v: [u8; C]) -> Self;
}
impl Channels<1> for u8 {
    #[inline]
    fn get(&self) -> [u8; 1] {
        [*self]
    }
    #[inline]
    fn make(v: [u8; 1]) -> u8 {
        v[0]
    }
}
impl Channels<3> for Rgb8 {
    #[inline]
    fn get(&self) -> [u8; 3] {
        *self
    }
    #[inline]
    fn make(v: [u8; 3]) -> Rgb8 {
        v
    }
}

/// The four taps `(x, y), (x+1, y), (x, y+1), (x+1, y+1)` of one output pixel; taps outside
/// the source are `border`. `rows` are the source rows (each `w` pixels long).
#[inline(always)]
fn taps<P: Channels<C>, const C: usize>(
    rows: &[&[P]],
    w: usize,
    x: i16,
    y: i16,
    border: P,
) -> [[u8; C]; 4] {
    let h = rows.len();
    let (xi, yi) = (usize::from(x as u16), usize::from(y as u16));
    // Fast case: all four taps inside (one unsigned comparison per axis; negative values wrap).
    if x >= 0 && y >= 0 && xi + 1 < w && yi + 1 < h {
        let (r0, r1) = (&rows[yi][xi..xi + 2], &rows[yi + 1][xi..xi + 2]);
        return [r0[0].get(), r0[1].get(), r1[0].get(), r1[1].get()];
    }
    let (x, y) = (isize::from(x), isize::from(y));
    let t = |xx: isize, yy: isize| {
        if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
            rows[yy as usize][xx as usize].get()
        } else {
            border.get()
        }
    };
    [t(x, y), t(x + 1, y), t(x, y + 1), t(x + 1, y + 1)]
}

/// Scalar reference: fixed-point bilinear remap of one output row.
pub(crate) fn fixed_row_scalar<P: Channels<C>, const C: usize>(
    rows: &[&[P]],
    w: usize,
    xy: &[[i16; 2]],
    frac: &[u16],
    out: &mut [P],
    border: P,
) {
    let tab = weight_table();
    for ((o, s), &f) in out.iter_mut().zip(xy).zip(frac) {
        let wt = &tab[usize::from(f) & (INTER_TAB * INTER_TAB - 1)];
        let p = taps::<P, C>(rows, w, s[0], s[1], border);
        let mut v = [0u8; C];
        for (c, vc) in v.iter_mut().enumerate() {
            let acc = wt[0] * i32::from(p[0][c])
                + wt[1] * i32::from(p[1][c])
                + wt[2] * i32::from(p[2][c])
                + wt[3] * i32::from(p[3][c]);
            *vc = ((acc + ROUND15) >> COEF_BITS).clamp(0, 255) as u8;
        }
        *o = P::make(v);
    }
}

/// Fixed-point bilinear remap of one grey output row on `isa`.
pub(crate) fn gray_row(
    isa: Isa,
    src: &Rows<'_, u8>,
    xy: &[[i16; 2]],
    frac: &[u16],
    out: &mut [u8],
    border: u8,
) {
    let n = out.len().min(xy.len()).min(frac.len());
    let (xy, frac, out) = (&xy[..n], &frac[..n], &mut out[..n]);
    let (rows, w) = (&src.rows[..], src.w);
    match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Avx2` is only chosen when the CPU reports AVX2 (`Isa::detect`, or the
        // tests' `Isa::available`).
        Isa::Avx2 => unsafe { x86::gray_row_avx2(src, xy, frac, out, border) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above, for SSE4.1.
        Isa::Sse41 => unsafe { x86::gray_row_sse41(src, xy, frac, out, border) },
        _ => fixed_row_scalar::<u8, 1>(rows, w, xy, frac, out, border),
    }
}

/// Fixed-point bilinear remap of one RGB output row on `isa`.
pub(crate) fn rgb_row(
    isa: Isa,
    src: &Rows<'_, Rgb8>,
    xy: &[[i16; 2]],
    frac: &[u16],
    out: &mut [Rgb8],
    border: Rgb8,
) {
    let n = out.len().min(xy.len()).min(frac.len());
    let (xy, frac, out) = (&xy[..n], &frac[..n], &mut out[..n]);
    let (rows, w) = (&src.rows[..], src.w);
    match isa {
        // RGB runs the SSE4.1 kernel on AVX2 CPUs too: a two-pixels-per-register AVX2
        // version measured 1.7× slower here (building 256-bit registers from four staged
        // 64-bit halves costs more than the halved arithmetic saves).
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `Isa::Sse41` / `Isa::Avx2` are only chosen when the CPU reports SSE4.1 (AVX2
        // implies it on every x86-64 CPU, and `is_x86_feature_detected` agrees).
        Isa::Avx2 | Isa::Sse41 => unsafe { x86::rgb_row_sse41(src, xy, frac, out, border) },
        _ => fixed_row_scalar::<Rgb8, 3>(rows, w, xy, frac, out, border),
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    use super::{Rows, fixed_row_scalar, taps, weight_table_u64};

    /// How many map entries ahead the RGB kernel prefetches its taps.
    const PREFETCH_AHEAD: usize = 32;
    use stereotype_core::Rgb8;

    /// Stages 4 grey pixels into registers: the top pairs `(p00, p01)` and the bottom pairs
    /// `(p10, p11)`, each pair as the bytes of a `u16`, four pairs to a `u64` (built in
    /// integer registers, not through memory: small stores followed by a wide load would stall
    /// on store forwarding).
    #[inline(always)]
    fn stage_gray4(rows: &[&[u8]], w: usize, xy: &[[i16; 2]], border: u8) -> (u64, u64) {
        let (mut top, mut bot) = (0u64, 0u64);
        for (k, s) in xy.iter().take(4).enumerate() {
            let (t, b) = gray_pairs(rows, w, *s, border);
            top |= u64::from(t) << (16 * k);
            bot |= u64::from(b) << (16 * k);
        }
        (top, bot)
    }

    /// The top and bottom tap pairs of one grey pixel (two 16-bit loads when inside).
    #[inline(always)]
    fn gray_pairs(rows: &[&[u8]], w: usize, s: [i16; 2], border: u8) -> (u16, u16) {
        if s[0] >= 0 && s[1] >= 0 {
            let (x, y) = (s[0] as usize, s[1] as usize);
            if x + 1 < w && y + 1 < rows.len() {
                let a = rows[y].get(x..).and_then(<[u8]>::first_chunk::<2>);
                let b = rows[y + 1].get(x..).and_then(<[u8]>::first_chunk::<2>);
                if let (Some(a), Some(b)) = (a, b) {
                    return (u16::from_le_bytes(*a), u16::from_le_bytes(*b));
                }
            }
        }
        let p = taps::<u8, 1>(rows, w, s[0], s[1], border);
        (
            u16::from_le_bytes([p[0][0], p[1][0]]),
            u16::from_le_bytes([p[2][0], p[3][0]]),
        )
    }

    /// Stages one RGB pixel into a register: the top taps (6 bytes) in the low `u64`, the
    /// bottom taps in the high one.
    #[inline(always)]
    fn stage_rgb(rows: &[&[Rgb8]], w: usize, s: [i16; 2], border: Rgb8) -> (u64, u64) {
        if s[0] >= 0 && s[1] >= 0 {
            let (x, y) = (s[0] as usize, s[1] as usize);
            if x + 1 < w && y + 1 < rows.len() {
                // One 8-byte load per row where the row has 2 bytes to spare past the taps
                // (the shuffles ignore bytes 6 and 7), else 6 bytes.
                let load = |r: &[Rgb8]| -> Option<u64> {
                    let b = r.as_flattened().get(3 * x..)?;
                    match b.first_chunk::<8>() {
                        Some(c) => Some(u64::from_le_bytes(*c)),
                        None => {
                            let c = b.first_chunk::<6>()?;
                            Some(u64::from_le_bytes([
                                c[0], c[1], c[2], c[3], c[4], c[5], 0, 0,
                            ]))
                        }
                    }
                };
                if let (Some(t), Some(b)) = (load(rows[y]), load(rows[y + 1])) {
                    return (t, b);
                }
            }
        }
        let p = taps::<Rgb8, 3>(rows, w, s[0], s[1], border);
        let six =
            |a: [u8; 3], b: [u8; 3]| u64::from_le_bytes([a[0], a[1], a[2], b[0], b[1], b[2], 0, 0]);
        (six(p[0], p[1]), six(p[2], p[3]))
    }

    /// `(x_lim, y_lim)` packed as an `i32` of two `i16` (x low): a pixel is on the fast path
    /// when `0 ≤ x ≤ x_lim` and `0 ≤ y ≤ y_lim`, i.e. `x + 1 + spare_x < w` and `y + 1 < h`.
    fn limits(w: usize, h: usize, spare_x: usize) -> i32 {
        let lim = |n: usize, spare: usize| (n as i64 - 2 - spare as i64).clamp(-2, 32767) as i16;
        (i32::from(lim(h, 0)) << 16) | i32::from(lim(w, spare_x) as u16)
    }

    /// Grey staging of 4 pixels known to be inside (see [`limits`]): two 16-bit loads each.
    ///
    /// # Safety
    /// Every `(x, y)` of `xy[..4]` must satisfy `0 ≤ x`, `x + 1 < src.w`, `0 ≤ y`,
    /// `y + 1 < src.rows.len()`.
    #[inline(always)]
    unsafe fn stage_gray4_inside(src: &Rows<'_, u8>, xy: &[[i16; 2]]) -> (u64, u64) {
        let (mut top, mut bot) = (0u64, 0u64);
        for (k, s) in xy[..4].iter().enumerate() {
            let (x, y) = (s[0] as usize, s[1] as usize);
            // SAFETY: by the caller's contract y + 1 < rows.len() and x + 1 < w ≤ the length
            // of every row (`Rows` invariant), so both 2-byte reads are inside row slices.
            let (t, b) = unsafe {
                (
                    src.rows
                        .get_unchecked(y)
                        .as_ptr()
                        .add(x)
                        .cast::<u16>()
                        .read_unaligned(),
                    src.rows
                        .get_unchecked(y + 1)
                        .as_ptr()
                        .add(x)
                        .cast::<u16>()
                        .read_unaligned(),
                )
            };
            top |= u64::from(u16::from_le(t)) << (16 * k);
            bot |= u64::from(u16::from_le(b)) << (16 * k);
        }
        (top, bot)
    }

    /// RGB staging of one pixel known to be inside with one spare pixel (see [`limits`]):
    /// one 8-byte load per row.
    ///
    /// # Safety
    /// `0 ≤ x`, `x + 2 < src.w`, `0 ≤ y`, `y + 1 < src.rows.len()`.
    #[inline(always)]
    unsafe fn stage_rgb_inside(src: &Rows<'_, Rgb8>, s: [i16; 2]) -> (u64, u64) {
        let (x, y) = (s[0] as usize, s[1] as usize);
        // SAFETY: bytes 3x..3x + 8 lie within the first x + 3 ≤ w pixels of each row
        // (caller's contract and the `Rows` invariant); y + 1 < rows.len().
        unsafe {
            (
                u64::from_le(
                    src.rows
                        .get_unchecked(y)
                        .as_ptr()
                        .add(x)
                        .cast::<u64>()
                        .read_unaligned(),
                ),
                u64::from_le(
                    src.rows
                        .get_unchecked(y + 1)
                        .as_ptr()
                        .add(x)
                        .cast::<u64>()
                        .read_unaligned(),
                ),
            )
        }
    }

    /// Prefetches the taps of map entry `s` (both source rows) into the cache: the source of
    /// a full frame does not fit in L2, and the loads of the staging are what the kernel
    /// waits on. A prefetch never faults, so entries outside the image are simply skipped.
    #[inline(always)]
    fn prefetch<P>(rows: &[&[P]], s: [i16; 2]) {
        let (x, y) = (s[0].max(0) as usize, s[1].max(0) as usize);
        if let (Some(r0), Some(r1)) = (rows.get(y), rows.get(y + 1)) {
            // SAFETY: `_mm_prefetch` only hints the cache; it reads nothing and cannot fault,
            // and `wrapping_add` computes the address without any in-bounds requirement.
            unsafe {
                _mm_prefetch::<_MM_HINT_T0>(r0.as_ptr().wrapping_add(x).cast());
                _mm_prefetch::<_MM_HINT_T0>(r1.as_ptr().wrapping_add(x).cast());
            }
        }
    }

    /// Weights for 8 (AVX2) sub-pixel indices: `(w0 | w1 << 16, w2 | w3 << 16)` per lane.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn weights_avx2(f: __m256i) -> (__m256i, __m256i) {
        let m31 = _mm256_set1_epi32(31);
        let c32 = _mm256_set1_epi32(32);
        let fx = _mm256_and_si256(f, m31);
        let fy = _mm256_srli_epi32::<5>(f);
        let gx = _mm256_sub_epi32(c32, fx);
        let gy = _mm256_sub_epi32(c32, fy);
        let a = _mm256_or_si256(gx, _mm256_slli_epi32::<16>(fx));
        let by = _mm256_or_si256(gy, _mm256_slli_epi32::<16>(gy));
        let cy = _mm256_or_si256(fy, _mm256_slli_epi32::<16>(fy));
        (_mm256_mullo_epi16(a, by), _mm256_mullo_epi16(a, cy))
    }

    /// Weights for 4 (SSE4.1) sub-pixel indices, as [`weights_avx2`].
    #[inline]
    #[target_feature(enable = "sse4.1")]
    fn weights_sse41(f: __m128i) -> (__m128i, __m128i) {
        let m31 = _mm_set1_epi32(31);
        let c32 = _mm_set1_epi32(32);
        let fx = _mm_and_si128(f, m31);
        let fy = _mm_srli_epi32::<5>(f);
        let gx = _mm_sub_epi32(c32, fx);
        let gy = _mm_sub_epi32(c32, fy);
        let a = _mm_or_si128(gx, _mm_slli_epi32::<16>(fx));
        let by = _mm_or_si128(gy, _mm_slli_epi32::<16>(gy));
        let cy = _mm_or_si128(fy, _mm_slli_epi32::<16>(fy));
        (_mm_mullo_epi16(a, by), _mm_mullo_epi16(a, cy))
    }

    /// AVX2 grey row, 8 pixels per step; the tail goes to the scalar reference.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn gray_row_avx2(
        src: &Rows<'_, u8>,
        xy: &[[i16; 2]],
        frac: &[u16],
        out: &mut [u8],
        border: u8,
    ) {
        let n = out.len();
        let (rows, w) = (&src.rows[..], src.w);
        let round = _mm256_set1_epi32(512);
        let lim = _mm256_set1_epi32(limits(w, rows.len(), 0));
        let neg = _mm256_set1_epi16(-1);
        let mut i = 0;
        while i + 8 <= n {
            // SAFETY: `xy[i..i + 8]` is 32 bytes (i + 8 ≤ n ≤ xy.len()); unaligned load.
            let v = unsafe { _mm256_loadu_si256(xy.as_ptr().add(i).cast()) };
            let ok = _mm256_andnot_si256(_mm256_cmpgt_epi16(v, lim), _mm256_cmpgt_epi16(v, neg));
            let ((t0, b0), (t1, b1)) = if _mm256_movemask_epi8(ok) == -1 {
                // SAFETY: all 8 pixels passed the `limits` check, which is the contract.
                unsafe {
                    (
                        stage_gray4_inside(src, &xy[i..i + 4]),
                        stage_gray4_inside(src, &xy[i + 4..i + 8]),
                    )
                }
            } else {
                (
                    stage_gray4(rows, w, &xy[i..i + 4], border),
                    stage_gray4(rows, w, &xy[i + 4..i + 8], border),
                )
            };
            let t = _mm256_cvtepu8_epi16(_mm_set_epi64x(t1 as i64, t0 as i64));
            let b = _mm256_cvtepu8_epi16(_mm_set_epi64x(b1 as i64, b0 as i64));
            // SAFETY: `frac[i..i + 8]` is 16 bytes (i + 8 ≤ n ≤ frac.len()); unaligned load.
            let f = unsafe { _mm256_cvtepu16_epi32(_mm_loadu_si128(frac.as_ptr().add(i).cast())) };
            let (w01, w23) = weights_avx2(f);
            let acc = _mm256_add_epi32(
                _mm256_add_epi32(_mm256_madd_epi16(t, w01), _mm256_madd_epi16(b, w23)),
                round,
            );
            let v = _mm256_srli_epi32::<10>(acc);
            let v16 = _mm256_permute4x64_epi64::<0b1000>(_mm256_packs_epi32(v, v));
            let v8 = _mm256_packus_epi16(v16, v16);
            let bytes = _mm256_castsi256_si128(v8);
            // SAFETY: `out[i..i + 8]` is in bounds (i + 8 ≤ n); the store writes 8 bytes.
            unsafe { _mm_storel_epi64(out.as_mut_ptr().add(i).cast(), bytes) };
            i += 8;
        }
        fixed_row_scalar::<u8, 1>(rows, w, &xy[i..], &frac[i..], &mut out[i..], border);
    }

    /// SSE4.1 grey row, 4 pixels per step; the tail goes to the scalar reference.
    ///
    /// # Safety
    /// The CPU must support SSE4.1.
    #[target_feature(enable = "sse4.1")]
    pub(super) unsafe fn gray_row_sse41(
        src: &Rows<'_, u8>,
        xy: &[[i16; 2]],
        frac: &[u16],
        out: &mut [u8],
        border: u8,
    ) {
        let n = out.len();
        let (rows, w) = (&src.rows[..], src.w);
        let round = _mm_set1_epi32(512);
        let lim = _mm_set1_epi32(limits(w, rows.len(), 0));
        let neg = _mm_set1_epi16(-1);
        let mut i = 0;
        while i + 4 <= n {
            // SAFETY: `xy[i..i + 4]` is 16 bytes (i + 4 ≤ n ≤ xy.len()); unaligned load.
            let v = unsafe { _mm_loadu_si128(xy.as_ptr().add(i).cast()) };
            let ok = _mm_andnot_si128(_mm_cmpgt_epi16(v, lim), _mm_cmpgt_epi16(v, neg));
            let (t0, b0) = if _mm_movemask_epi8(ok) == 0xffff {
                // SAFETY: all 4 pixels passed the `limits` check, which is the contract.
                unsafe { stage_gray4_inside(src, &xy[i..i + 4]) }
            } else {
                stage_gray4(rows, w, &xy[i..i + 4], border)
            };
            let t = _mm_cvtepu8_epi16(_mm_cvtsi64_si128(t0 as i64));
            let b = _mm_cvtepu8_epi16(_mm_cvtsi64_si128(b0 as i64));
            // SAFETY: `frac[i..i + 4]` is 8 bytes (i + 4 ≤ n ≤ frac.len()).
            let f = unsafe { _mm_cvtepu16_epi32(_mm_loadl_epi64(frac.as_ptr().add(i).cast())) };
            let (w01, w23) = weights_sse41(f);
            let acc = _mm_add_epi32(
                _mm_add_epi32(_mm_madd_epi16(t, w01), _mm_madd_epi16(b, w23)),
                round,
            );
            let v = _mm_srli_epi32::<10>(acc);
            let v16 = _mm_packs_epi32(v, v);
            let v8 = _mm_packus_epi16(v16, v16);
            let word = _mm_cvtsi128_si32(v8).to_le_bytes();
            out[i..i + 4].copy_from_slice(&word);
            i += 4;
        }
        fixed_row_scalar::<u8, 1>(rows, w, &xy[i..], &frac[i..], &mut out[i..], border);
    }

    /// SSE4.1 RGB row, 4 pixels per step (one pixel per register); the tail goes to the
    /// scalar reference.
    ///
    /// Per pixel the staging gives `[t00 t01 | b00 b01]` as bytes `0..6` (top taps, RGBRGB)
    /// and `8..14` (bottom taps) of a register. Two shuffles make the word vectors
    /// `[r00 r01 g00 g01 b00 b01 0 0]` and `[r10 r11 g10 g11 b10 b11 0 0]`; `pmaddwd` with
    /// `[w0 w1]` and `[w2 w3]` repeated, and one add, give `[r g b 0]`.
    ///
    /// # Safety
    /// The CPU must support SSE4.1.
    #[target_feature(enable = "sse4.1")]
    pub(super) unsafe fn rgb_row_sse41(
        src: &Rows<'_, Rgb8>,
        xy: &[[i16; 2]],
        frac: &[u16],
        out: &mut [Rgb8],
        border: Rgb8,
    ) {
        let n = out.len();
        let (rows, w) = (&src.rows[..], src.w);
        let wtab = weight_table_u64();
        let ma = _mm_setr_epi8(0, -1, 3, -1, 1, -1, 4, -1, 2, -1, 5, -1, -1, -1, -1, -1);
        let mb = _mm_setr_epi8(8, -1, 11, -1, 9, -1, 12, -1, 10, -1, 13, -1, -1, -1, -1, -1);
        let pack = _mm_setr_epi8(0, 1, 2, 4, 5, 6, 8, 9, 10, 12, 13, 14, -1, -1, -1, -1);
        let round = _mm_set1_epi32(512);
        let lim = _mm_set1_epi32(limits(w, rows.len(), 1));
        let neg = _mm_set1_epi16(-1);
        let mut i = 0;
        while i + 4 <= n {
            // SAFETY: `xy[i..i + 4]` is 16 bytes (i + 4 ≤ n ≤ xy.len()); unaligned load.
            let v = unsafe { _mm_loadu_si128(xy.as_ptr().add(i).cast()) };
            let ok = _mm_andnot_si128(_mm_cmpgt_epi16(v, lim), _mm_cmpgt_epi16(v, neg));
            let inside = _mm_movemask_epi8(ok) == 0xffff;
            if let Some(&s) = xy.get(i + PREFETCH_AHEAD) {
                prefetch(rows, s);
            }
            let mut px = [_mm_setzero_si128(); 4];
            for k in 0..4 {
                let (top, bot) = if inside {
                    // SAFETY: the pixel passed the `limits` check (one spare pixel).
                    unsafe { stage_rgb_inside(src, xy[i + k]) }
                } else {
                    stage_rgb(rows, w, xy[i + k], border)
                };
                let v = _mm_set_epi64x(bot as i64, top as i64);
                let wv =
                    _mm_cvtsi64_si128(wtab[usize::from(frac[i + k]) & (wtab.len() - 1)] as i64);
                let (w01, w23) = (
                    _mm_shuffle_epi32::<0b0000_0000>(wv),
                    _mm_shuffle_epi32::<0b0101_0101>(wv),
                );
                let a = _mm_madd_epi16(_mm_shuffle_epi8(v, ma), w01);
                let b = _mm_madd_epi16(_mm_shuffle_epi8(v, mb), w23);
                px[k] = _mm_srli_epi32::<10>(_mm_add_epi32(_mm_add_epi32(a, b), round));
            }
            let v16a = _mm_packs_epi32(px[0], px[1]);
            let v16b = _mm_packs_epi32(px[2], px[3]);
            let v8 = _mm_shuffle_epi8(_mm_packus_epi16(v16a, v16b), pack);
            let lo = (_mm_cvtsi128_si64(v8) as u64).to_le_bytes();
            let hi = (_mm_extract_epi32::<2>(v8) as u32).to_le_bytes();
            let o = out[i..i + 4].as_flattened_mut();
            o[..8].copy_from_slice(&lo);
            o[8..12].copy_from_slice(&hi);
            i += 4;
        }
        fixed_row_scalar::<Rgb8, 3>(rows, w, &xy[i..], &frac[i..], &mut out[i..], border);
    }
}

#[cfg(test)]
mod tests {
    //! Every SIMD kernel must be bit-exact with the scalar reference (module doc: the 10-bit
    //! and 15-bit weight forms give identical integers), on random maps that cover the inside,
    //! the one-pixel border band (partial taps) and far outside, and on row lengths that leave
    //! tails of every size.
    use super::*;
    use rand::RngExt;

    /// Random rows and map entries; `margin` pixels outside the source on every side (0: the
    /// map stays inside, so whole blocks take the SIMD fast path, up to the last column/row
    /// where a tap leaves the image).
    fn case(
        seed: u64,
        w: usize,
        h: usize,
        n: usize,
        margin: i16,
    ) -> (Vec<Vec<u8>>, Vec<[i16; 2]>, Vec<u16>) {
        let mut r = stereotype_testkit::rng(seed);
        let rows: Vec<Vec<u8>> = (0..h)
            .map(|_| (0..w).map(|_| r.random::<u8>()).collect())
            .collect();
        let xy = (0..n)
            .map(|_| {
                [
                    r.random_range(-margin..w as i16 + margin),
                    r.random_range(-margin..h as i16 + margin),
                ]
            })
            .collect();
        let frac = (0..n).map(|_| r.random_range(0..1024u16)).collect();
        (rows, xy, frac)
    }

    #[test]
    fn simd_kernels_are_bit_exact_with_scalar() {
        let sizes = [(1u64, 1usize), (2, 7), (3, 8), (4, 13), (5, 64), (6, 1001)];
        for ((seed, n), margin) in sizes.into_iter().flat_map(|c| [(c, 3), (c, 0)]) {
            let (w, h) = (23, 17);
            let (rows, xy, frac) = case(seed, w, h, n, margin);
            let g: Vec<&[u8]> = rows.iter().map(Vec::as_slice).collect();
            let rgb_rows: Vec<Vec<Rgb8>> = rows
                .iter()
                .map(|r| r.iter().map(|&v| [v, v ^ 0x5a, 255 - v]).collect())
                .collect();
            let c: Vec<&[Rgb8]> = rgb_rows.iter().map(Vec::as_slice).collect();
            let mut want_g = vec![0u8; n];
            fixed_row_scalar::<u8, 1>(&g, w, &xy, &frac, &mut want_g, 77);
            let mut want_c = vec![[0u8; 3]; n];
            fixed_row_scalar::<Rgb8, 3>(&c, w, &xy, &frac, &mut want_c, [1, 2, 3]);
            for isa in [Isa::Sse41, Isa::Avx2] {
                if !isa.available() {
                    continue;
                }
                let mut got = vec![0u8; n];
                gray_row(isa, &Rows::new(g.clone()), &xy, &frac, &mut got, 77);
                assert_eq!(got, want_g, "grey {isa:?} n={n}");
                let mut got = vec![[0u8; 3]; n];
                rgb_row(isa, &Rows::new(c.clone()), &xy, &frac, &mut got, [1, 2, 3]);
                assert_eq!(got, want_c, "rgb {isa:?} n={n}");
            }
        }
    }

    #[test]
    fn ten_bit_weights_are_the_fifteen_bit_ones_over_32() {
        for (t15, &t10) in weight_table().iter().zip(weight_table_u64().iter()) {
            assert_eq!(t15.iter().sum::<i32>(), 1 << 15);
            for (k, &w) in t15.iter().enumerate() {
                assert_eq!(w % 32, 0);
                assert_eq!(((t10 >> (16 * k)) & 0xffff) as i32, w / 32);
            }
        }
    }
}
