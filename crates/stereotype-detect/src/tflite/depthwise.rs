//! The AVX2+FMA `DEPTHWISE_CONV_2D` kernel for channel multiplier 1 (the scalar oracle is
//! `ops::depthwise1`).
//!
//! Output pixels whose filter window lies inside the input along x (the interior of each
//! row) go 8 at a time (stride 1) or 4 (stride 2): per block of 8 channels, one accumulator
//! per pixel starts from the bias; per filter row the weight vectors are loaded once, and each
//! input pixel the block reads is loaded once and multiplied into every output that uses it
//! (13 loads for 40 FMAs at 5×5 stride 1); the activation clamp is applied on the store.
//! Filter width and stride are const parameters for 3 and 5, 1 and 2 (the hand models'
//! shapes) so the tap loops unroll; rows whose window is cut at the top or bottom run fewer
//! filter rows. Border pixels, other shapes and the channels past the last multiple of 8 take
//! the per-pixel path. Differs from the scalar kernel by FMA rounding only.

use super::Activation;
use super::loader::Geom;
use super::ops::taps;

/// `[lo, hi)`: the output columns whose `kw` taps all fall inside the input row.
fn interior_x(g: &Geom) -> (usize, usize) {
    let lo = g.pl.div_ceil(g.sw).min(g.ow);
    let span = (g.kw - 1) * g.dw + 1;
    let hi = if g.iw + g.pl >= span {
        ((g.iw + g.pl - span) / g.sw + 1).min(g.ow)
    } else {
        0
    };
    (lo, hi.max(lo))
}

/// Runs the depthwise convolution (multiplier 1) with AVX2+FMA.
///
/// # Safety
/// The caller must have checked at run time that the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn depthwise1_avx2(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    g: &Geom,
    act: Activation,
    out: &mut [f32],
) {
    let c = g.oc;
    if g.ic != c
        || g.kh == 0
        || g.kw == 0
        || x.len() < g.ih * g.iw * c
        || w.len() < g.kh * g.kw * c
        || bias.len() < c
        || out.len() < g.oh * g.ow * c
    {
        debug_assert!(false, "depthwise buffers shorter than the geometry");
        return;
    }
    let (xlo, xhi) = interior_x(g);
    for oy in 0..g.oh {
        let (ylo, yhi) = taps(oy, g.sh, g.dh, g.pt, g.kh, g.ih);
        // SAFETY (all calls below): the buffer lengths were checked against the geometry
        // above; `oy < oh`, the columns passed are `< ow`, and `[xlo, xhi)` is the interior
        // range from `interior_x`; AVX2+FMA are enabled in this function.
        unsafe {
            for ox in (0..xlo).chain(xhi..g.ow) {
                pixel(x, w, bias, g, act, out, oy, ox, (ylo, yhi));
            }
            let (yr, xr) = ((ylo, yhi), (xlo, xhi));
            match (g.kw, g.sw, g.dw) {
                (3, 1, 1) => interior::<3, 1, 8>(x, w, bias, g, act, out, oy, yr, xr),
                (3, 2, 1) => interior::<3, 2, 4>(x, w, bias, g, act, out, oy, yr, xr),
                (5, 1, 1) => interior::<5, 1, 8>(x, w, bias, g, act, out, oy, yr, xr),
                (5, 2, 1) => interior::<5, 2, 4>(x, w, bias, g, act, out, oy, yr, xr),
                _ => {
                    for ox in xlo..xhi {
                        pixel(x, w, bias, g, act, out, oy, ox, (ylo, yhi));
                    }
                }
            }
        }
    }
}

/// One output pixel, all channels, any window position (taps clipped to the input).
///
/// # Safety
/// AVX2 and FMA present; buffers at least as long as the geometry needs (checked by
/// [`depthwise1_avx2`]); `oy < oh`, `ox < ow`, `(ylo, yhi)` from [`taps`] for `oy`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn pixel(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    g: &Geom,
    act: Activation,
    out: &mut [f32],
    oy: usize,
    ox: usize,
    (ylo, yhi): (usize, usize),
) {
    use std::arch::x86_64::*;
    let c = g.oc;
    let (lo, hi) = act.bounds();
    let (vlo, vhi) = (_mm256_set1_ps(lo), _mm256_set1_ps(hi));
    let (kxlo, kxhi) = taps(ox, g.sw, g.dw, g.pl, g.kw, g.iw);
    let (xp, wp, bp) = (x.as_ptr(), w.as_ptr(), bias.as_ptr());
    // SAFETY (whole block): offsets are `pixel * c + channel` with the pixel inside the input
    // (tap ranges from `taps`) or the output (oy < oh, ox < ow), and channel + 8 <= c in the
    // vector loop, < c in the tail; or `tap * c + channel` with tap < kh * kw: all within the
    // lengths the caller checked.
    unsafe {
        let op = out.as_mut_ptr().add((oy * g.ow + ox) * c);
        let mut cb = 0;
        // Four channel blocks side by side (four independent accumulator chains), then one.
        let at = |cb: usize| ((xp, wp), cb);
        while cb + 32 <= c {
            let a = std::array::from_fn(|q| _mm256_loadu_ps(bp.add(cb + 8 * q)));
            let a = pixel_taps::<4>(a, at(cb), g, (oy, ox), (ylo, yhi), (kxlo, kxhi));
            for (q, aq) in a.iter().enumerate() {
                let v = _mm256_min_ps(_mm256_max_ps(*aq, vlo), vhi);
                _mm256_storeu_ps(op.add(cb + 8 * q), v);
            }
            cb += 32;
        }
        while cb + 8 <= c {
            let a = [_mm256_loadu_ps(bp.add(cb))];
            let [a] = pixel_taps::<1>(a, at(cb), g, (oy, ox), (ylo, yhi), (kxlo, kxhi));
            _mm256_storeu_ps(op.add(cb), _mm256_min_ps(_mm256_max_ps(a, vlo), vhi));
            cb += 8;
        }
        for ch in cb..c {
            let mut a = *bp.add(ch);
            for ky in ylo..yhi {
                let iy = oy * g.sh + ky * g.dh - g.pt;
                for kx in kxlo..kxhi {
                    let ix = ox * g.sw + kx * g.dw - g.pl;
                    a = (*xp.add((iy * g.iw + ix) * c + ch))
                        .mul_add(*wp.add((ky * g.kw + kx) * c + ch), a);
                }
            }
            *op.add(ch) = a.max(lo).min(hi);
        }
    }
}

/// `acc[q] += Σ x · w` over the taps `(ky, kx)` in `ylo..yhi × kxlo..kxhi` of output pixel
/// `(oy, ox)`, for the `CB` blocks of 8 channels from `cb` (input at `xp`, weights at `wp`);
/// the accumulators are passed by value so that they stay in registers.
///
/// # Safety
/// As [`pixel`], with `cb + 8·CB <= c`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn pixel_taps<const CB: usize>(
    mut acc: [std::arch::x86_64::__m256; CB],
    ((xp, wp), cb): ((*const f32, *const f32), usize),
    g: &Geom,
    (oy, ox): (usize, usize),
    (ylo, yhi): (usize, usize),
    (kxlo, kxhi): (usize, usize),
) -> [std::arch::x86_64::__m256; CB] {
    use std::arch::x86_64::*;
    let c = g.oc;
    for ky in ylo..yhi {
        let iy = oy * g.sh + ky * g.dh - g.pt;
        for kx in kxlo..kxhi {
            let ix = ox * g.sw + kx * g.dw - g.pl;
            // SAFETY: the tap lies inside the input and the weights (see `pixel`); channels
            // cb + 8q + 8 <= c.
            unsafe {
                let xq = xp.add((iy * g.iw + ix) * c + cb);
                let wq = wp.add((ky * g.kw + kx) * c + cb);
                for (q, a) in acc.iter_mut().enumerate() {
                    let xv = _mm256_loadu_ps(xq.add(8 * q));
                    *a = _mm256_fmadd_ps(xv, _mm256_loadu_ps(wq.add(8 * q)), *a);
                }
            }
        }
    }
    acc
}

/// Output columns `[xlo, xhi)` of row `oy`, all of whose `KW` taps lie inside the input row
/// (stride `S`): [`interior_block`] over `PB` pixels at a time, then single pixels; the
/// channels past the last multiple of 8 by scalar code.
///
/// # Safety
/// As [`pixel`], with `KW == g.kw`, `S == g.sw`, `g.dw == 1` and `[xlo, xhi)` within
/// [`interior_x`]'s range.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn interior<const KW: usize, const S: usize, const PB: usize>(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    g: &Geom,
    act: Activation,
    out: &mut [f32],
    oy: usize,
    (ylo, yhi): (usize, usize),
    (xlo, xhi): (usize, usize),
) {
    debug_assert!(KW == g.kw && S == g.sw && g.dw == 1);
    let c = g.oc;
    let c8 = c / 8 * 8;
    let (lo, hi) = act.bounds();
    // SAFETY (whole block): for interior columns every tap `ox·S + kx − pl` lies in [0, iw)
    // (`interior_x`), rows `iy` come from `taps` so lie in [0, ih), channels `cb + 8 <= c8
    // <= c`; weights `(ky·kw + kx)·c + ch` with ky < kh, kx < KW = kw; outputs
    // `(oy·ow + ox)·c + ch` with ox < xhi <= ow: all within the lengths checked by the caller.
    unsafe {
        let yr = (ylo, yhi);
        let mut ox = xlo;
        while ox + PB <= xhi {
            interior_block::<KW, S, PB, 1>(x, w, bias, g, act, out, oy, yr, ox, (0, c8));
            ox += PB;
        }
        // The last columns in blocks of 4, 2 and 1 pixels; with fewer pixels per block,
        // several channel blocks run side by side so that enough independent accumulators
        // hide the latency of the fused multiply-adds.
        if PB > 4 && ox + 4 <= xhi {
            let cb = interior_block::<KW, S, 4, 2>(x, w, bias, g, act, out, oy, yr, ox, (0, c8));
            interior_block::<KW, S, 4, 1>(x, w, bias, g, act, out, oy, yr, ox, (cb, c8));
            ox += 4;
        }
        if PB > 2 && ox + 2 <= xhi {
            let cb = interior_block::<KW, S, 2, 4>(x, w, bias, g, act, out, oy, yr, ox, (0, c8));
            interior_block::<KW, S, 2, 1>(x, w, bias, g, act, out, oy, yr, ox, (cb, c8));
            ox += 2;
        }
        while ox < xhi {
            let cb = interior_block::<KW, S, 1, 4>(x, w, bias, g, act, out, oy, yr, ox, (0, c8));
            interior_block::<KW, S, 1, 1>(x, w, bias, g, act, out, oy, yr, ox, (cb, c8));
            ox += 1;
        }
        if c8 < c {
            let (xp, wp, bp) = (x.as_ptr(), w.as_ptr(), bias.as_ptr());
            let orow = out.as_mut_ptr().add(oy * g.ow * c);
            for ox in xlo..xhi {
                let base = (ox * S - g.pl) * c;
                for ch in c8..c {
                    let mut a = *bp.add(ch);
                    for ky in ylo..yhi {
                        let iy = oy * g.sh + ky * g.dh - g.pt;
                        for kx in 0..KW {
                            a = (*xp.add(iy * g.iw * c + base + kx * c + ch))
                                .mul_add(*wp.add((ky * KW + kx) * c + ch), a);
                        }
                    }
                    *orow.add(ox * c + ch) = a.max(lo).min(hi);
                }
            }
        }
    }
}

/// Output pixels `ox..ox + P` of row `oy`, channels `c0..c8` in groups of `CB` blocks of 8
/// (as many whole groups as fit; returns where they end). Per filter row, the `KW·CB` weight
/// vectors are loaded once and the `S·(P − 1) + KW` input pixels the `P` outputs read are
/// each loaded once per block and multiplied into every output that uses them.
///
/// # Safety
/// As [`interior`], with `ox + P <= xhi` and `c0 <= c8 <= c`, both multiples of 8.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
#[inline]
unsafe fn interior_block<const KW: usize, const S: usize, const P: usize, const CB: usize>(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    g: &Geom,
    act: Activation,
    out: &mut [f32],
    oy: usize,
    (ylo, yhi): (usize, usize),
    ox: usize,
    (c0, c8): (usize, usize),
) -> usize {
    use std::arch::x86_64::*;
    let c = g.oc;
    let (lo, hi) = act.bounds();
    let (vlo, vhi) = (_mm256_set1_ps(lo), _mm256_set1_ps(hi));
    // SAFETY (whole block): see `interior`; input pixels `ox·S − pl + j` for
    // j < S·(P − 1) + KW are the taps of outputs ox..ox + P, all interior; channels
    // cb + 8·CB <= c8 <= c.
    unsafe {
        let xbase = x.as_ptr().add((ox * S - g.pl) * c);
        let obase = out.as_mut_ptr().add((oy * g.ow + ox) * c);
        let mut cb = c0;
        while cb + 8 * CB <= c8 {
            let bv: [__m256; CB] =
                std::array::from_fn(|q| _mm256_loadu_ps(bias.as_ptr().add(cb + 8 * q)));
            let mut acc = [bv; P];
            for ky in ylo..yhi {
                let iy = oy * g.sh + ky * g.dh - g.pt;
                // The row pointer goes through `black_box` so that the compiler does not turn
                // each of the P·KW tap addresses into an induction variable of this loop
                // (they would not fit in registers); per row only `j·c` offsets remain.
                let xq = std::hint::black_box(xbase.add(iy * g.iw * c + cb));
                let wq = w.as_ptr().add(ky * KW * c + cb);
                let wv: [[__m256; CB]; KW] = std::array::from_fn(|kx| {
                    std::array::from_fn(|q| _mm256_loadu_ps(wq.add(kx * c + 8 * q)))
                });
                for j in 0..S * (P - 1) + KW {
                    for q in 0..CB {
                        let xv = _mm256_loadu_ps(xq.add(j * c + 8 * q));
                        for (p, a) in acc.iter_mut().enumerate() {
                            if j >= S * p && j - S * p < KW {
                                a[q] = _mm256_fmadd_ps(xv, wv[j - S * p][q], a[q]);
                            }
                        }
                    }
                }
            }
            for (p, a) in acc.iter().enumerate() {
                for (q, v) in a.iter().enumerate() {
                    _mm256_storeu_ps(
                        obase.add(p * c + cb + 8 * q),
                        _mm256_min_ps(_mm256_max_ps(*v, vlo), vhi),
                    );
                }
            }
            cb += 8 * CB;
        }
        cb
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::super::ops::depthwise1;
    use super::super::ops::tests::geom;
    use super::*;

    /// The AVX2 kernel against the scalar oracle on seeded random shapes: 3×3 and 5×5 at
    /// strides 1 and 2 (the unrolled interior path, with several 8- and 4-pixel blocks on
    /// the widths near 40), 1×1, 2×2 and 7×7 (the per-pixel path), strides 1 and 2,
    /// a dilation of 2, SAME and VALID padding, widths below the filter span (no interior),
    /// odd sizes (pixel tails after the 4-pixel blocks) and channel counts with a tail past
    /// the last multiple of 8. FMA rounds once per tap instead of twice: |Δ| ≤ taps · 2⁻²⁴ ·
    /// Σ|x·w|; the bound used is 1e-5 · (1 + Σ|x·w|), computed per output.
    #[test]
    fn avx2_matches_scalar_on_random_shapes() {
        if !super::super::cpu_has_avx2_fma() {
            return;
        }
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut cases = vec![
            (9, 11, 45, 5, 2, 1, true),
            (7, 7, 8, 3, 1, 1, true),
            (4, 3, 16, 5, 1, 1, true),
            (13, 17, 24, 3, 2, 1, false),
            (10, 12, 19, 3, 1, 2, true),
            (6, 9, 32, 1, 1, 1, true),
            (8, 8, 12, 2, 2, 1, true),
            (9, 10, 8, 7, 1, 1, true),
            (6, 40, 16, 5, 1, 1, true),
            (7, 41, 17, 3, 2, 1, true),
            (5, 37, 8, 5, 2, 1, true),
        ];
        for _ in 0..24 {
            let k = [3, 5][(next() % 2) as usize];
            let s = 1 + (next() % 2) as usize;
            let c = 1 + (next() % 40) as usize;
            let ih = k + (next() % 14) as usize;
            let iw = k + (next() % 14) as usize;
            cases.push((ih, iw, c, k, s, 1, next() % 4 != 0));
        }
        for (ih, iw, c, k, s, d, same) in cases {
            let g = geom(ih, iw, c, k, s, d, same);
            let x: Vec<f32> = (0..ih * iw * c)
                .map(|_| (next() % 2001) as f32 / 500.0 - 2.0)
                .collect();
            let w: Vec<f32> = (0..k * k * c)
                .map(|_| (next() % 2001) as f32 / 1000.0 - 1.0)
                .collect();
            let bias: Vec<f32> = (0..c)
                .map(|_| (next() % 201) as f32 / 100.0 - 1.0)
                .collect();
            let n = g.oh * g.ow * c;
            for act in [Activation::None, Activation::Relu6] {
                let (mut fast, mut slow) = (vec![f32::NAN; n], vec![f32::NAN; n]);
                // SAFETY: AVX2 and FMA checked at the top of the test.
                unsafe { depthwise1_avx2(&x, &w, &bias, &g, act, &mut fast) };
                depthwise1(&x, &w, &bias, &g, act, &mut slow);
                // Σ|x·w| per output, for the bound.
                for oy in 0..g.oh {
                    let (ylo, yhi) = taps(oy, g.sh, g.dh, g.pt, g.kh, g.ih);
                    for ox in 0..g.ow {
                        let (xlo, xhi) = taps(ox, g.sw, g.dw, g.pl, g.kw, g.iw);
                        for ch in 0..c {
                            let mut mag = 0.0f32;
                            for ky in ylo..yhi {
                                for kx in xlo..xhi {
                                    let iy = oy * g.sh + ky * g.dh - g.pt;
                                    let ix = ox * g.sw + kx * g.dw - g.pl;
                                    mag += (x[(iy * g.iw + ix) * c + ch]
                                        * w[(ky * g.kw + kx) * c + ch])
                                        .abs();
                                }
                            }
                            let i = (oy * g.ow + ox) * c + ch;
                            assert!(
                                (fast[i] - slow[i]).abs() <= 1e-5 * (1.0 + mag),
                                "{ih}x{iw}x{c} k{k} s{s} d{d} same={same} at ({oy},{ox},{ch}): \
                                 {} vs {}",
                                fast[i],
                                slow[i]
                            );
                        }
                    }
                }
            }
        }
    }

    /// The interior range: columns whose window fits, for SAME and VALID geometries.
    #[test]
    fn interior_columns() {
        // 3×3 SAME stride 1 on width 10: pad 1, interior 1..9.
        assert_eq!(interior_x(&geom(5, 10, 1, 3, 1, 1, true)), (1, 9));
        // 5×5 SAME stride 2 on width 11: out 6, pad (5*2+5-11)/2 = 2: ox·2−2 ≥ 0 → ox ≥ 1;
        // ox·2−2+4 < 11 → ox ≤ 4.
        assert_eq!(interior_x(&geom(5, 11, 1, 5, 2, 1, true)), (1, 5));
        // VALID: every column is interior.
        assert_eq!(interior_x(&geom(5, 9, 1, 3, 2, 1, false)), (0, 4));
        // Width below the span: empty.
        let (lo, hi) = interior_x(&geom(5, 3, 1, 5, 1, 1, true));
        assert_eq!(lo, hi);
    }
}
