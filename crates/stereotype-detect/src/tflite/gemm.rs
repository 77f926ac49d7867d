//! Single-precision matrix product `C = act(A · B + bias)` with `B` packed once into panels of
//! [`NR`] columns — the kernel behind `CONV_2D` (1×1 directly, k×k through im2col) and
//! `FULLY_CONNECTED`.
//!
//! The scalar kernel is the oracle; the AVX2+FMA kernel (picked at run time, once) computes
//! 6×16 blocks in 12 accumulator registers. The two differ only by the rounding of fused
//! multiply-adds (tests bound the difference relative to `Σ|a·b|`).

use super::Activation;

/// Columns per packed panel of `B` (two 8-lane AVX registers).
pub(crate) const NR: usize = 16;
/// Rows of `A` per micro-kernel call.
const MR: usize = 6;

/// `B` (`k × n`, row-major in the caller's view) packed as `n.div_ceil(NR)` panels, each `k`
/// rows of `NR` consecutive values (zero beyond column `n`).
#[derive(Clone, Debug)]
pub(crate) struct PackedB {
    pub(crate) k: usize,
    pub(crate) n: usize,
    data: Vec<f32>,
    /// Bias per output column, padded with zeros to a multiple of `NR`.
    bias: Vec<f32>,
}

impl PackedB {
    /// Packs `B[kk][j] = get(kk, j)` for `kk < k`, `j < n`, with a bias per column.
    pub(crate) fn new(k: usize, n: usize, bias: &[f32], get: impl Fn(usize, usize) -> f32) -> Self {
        let panels = n.div_ceil(NR);
        let mut data = vec![0.0; panels * k * NR];
        for p in 0..panels {
            for kk in 0..k {
                let row = &mut data[(p * k + kk) * NR..][..NR];
                for (jj, v) in row.iter_mut().enumerate() {
                    let j = p * NR + jj;
                    if j < n {
                        *v = get(kk, j);
                    }
                }
            }
        }
        let mut b = vec![0.0; panels * NR];
        b[..n].copy_from_slice(&bias[..n]);
        Self {
            k,
            n,
            data,
            bias: b,
        }
    }

    fn panel(&self, p: usize) -> &[f32] {
        &self.data[p * self.k * NR..][..self.k * NR]
    }
}

/// `c[i*n + j] = act(bias[j] + Σ_kk a[i*lda + kk] · B[kk][j])` for `i < m`.
pub(crate) fn gemm(a: &[f32], lda: usize, m: usize, b: &PackedB, act: Activation, c: &mut [f32]) {
    debug_assert!(lda >= b.k && c.len() >= m * b.n);
    debug_assert!(m == 0 || a.len() >= (m - 1) * lda + b.k);
    #[cfg(target_arch = "x86_64")]
    if super::cpu_has_avx2_fma() {
        // SAFETY: AVX2 and FMA were detected at run time; the kernel indexes only within the
        // lengths checked above (rows < m of `a`, panels of `b`, `m * n` of `c`).
        unsafe { gemm_avx2(a, lda, m, b, act, c) };
        return;
    }
    gemm_scalar(a, lda, m, b, act, c);
}

/// The scalar oracle.
pub(crate) fn gemm_scalar(
    a: &[f32],
    lda: usize,
    m: usize,
    b: &PackedB,
    act: Activation,
    c: &mut [f32],
) {
    let (k, n) = (b.k, b.n);
    for i in 0..m {
        let arow = &a[i * lda..][..k];
        let crow = &mut c[i * n..][..n];
        for p in 0..n.div_ceil(NR) {
            let panel = b.panel(p);
            let mut acc = [0.0f32; NR];
            acc.copy_from_slice(&b.bias[p * NR..][..NR]);
            for (kk, &av) in arow.iter().enumerate() {
                let brow = &panel[kk * NR..][..NR];
                for (s, &bv) in acc.iter_mut().zip(brow) {
                    *s += av * bv;
                }
            }
            let w = (n - p * NR).min(NR);
            for (o, &s) in crow[p * NR..][..w].iter_mut().zip(&acc) {
                *o = act.apply(s);
            }
        }
    }
}

/// Bytes of `A` rows kept hot while one panel of `B` sweeps over them (half of a 1 MiB L2).
const A_BLOCK_BYTES: usize = 512 * 1024;

///
/// # Safety
/// The caller must have checked at run time that the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gemm_avx2(a: &[f32], lda: usize, m: usize, b: &PackedB, act: Activation, c: &mut [f32]) {
    // Rows in blocks that fit the cache; within a block, panel by panel (the panel, k × 16
    // floats, stays in L1 while the block's rows stream past it).
    let mc = ((A_BLOCK_BYTES / 4 / b.k.max(1)) / MR).max(1) * MR;
    let panels = b.n.div_ceil(NR);
    let mut i0 = 0;
    while i0 < m {
        let i1 = (i0 + mc).min(m);
        for p in 0..panels {
            let mut i = i0;
            while i + MR <= i1 {
                // SAFETY: rows i..i+MR < m exist; AVX2+FMA enabled here.
                unsafe { block_avx2::<MR>(a, lda, i, b, p, act, c) };
                i += MR;
            }
            // SAFETY: as above for the remaining i1 - i < MR rows.
            unsafe {
                match i1 - i {
                    1 => block_avx2::<1>(a, lda, i, b, p, act, c),
                    2 => block_avx2::<2>(a, lda, i, b, p, act, c),
                    3 => block_avx2::<3>(a, lda, i, b, p, act, c),
                    4 => block_avx2::<4>(a, lda, i, b, p, act, c),
                    5 => block_avx2::<5>(a, lda, i, b, p, act, c),
                    _ => {}
                }
            }
        }
        i0 = i1;
    }
}

/// Rows `i0..i0+R` of `C`, columns of panel `p`.
///
/// # Safety
/// The caller must have checked at run time that the CPU has AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn block_avx2<const R: usize>(
    a: &[f32],
    lda: usize,
    i0: usize,
    b: &PackedB,
    p: usize,
    act: Activation,
    c: &mut [f32],
) {
    use std::arch::x86_64::*;
    let (k, n) = (b.k, b.n);
    let arows: [&[f32]; R] = std::array::from_fn(|r| &a[(i0 + r) * lda..][..k]);
    let (lo, hi) = act.bounds();
    let panel = b.panel(p);
    let bias = &b.bias[p * NR..][..NR];
    // SAFETY: `bias` holds NR = 16 values; unaligned loads.
    let (b0, b1) = unsafe {
        (
            _mm256_loadu_ps(bias.as_ptr()),
            _mm256_loadu_ps(bias.as_ptr().add(8)),
        )
    };
    let mut acc = [[b0, b1]; R];
    let pp = panel.as_ptr();
    for kk in 0..k {
        // SAFETY: kk < k and the panel holds k * NR values.
        let (w0, w1) = unsafe {
            (
                _mm256_loadu_ps(pp.add(kk * NR)),
                _mm256_loadu_ps(pp.add(kk * NR + 8)),
            )
        };
        for r in 0..R {
            // SAFETY: kk < k = arows[r].len().
            let av = _mm256_set1_ps(unsafe { *arows[r].get_unchecked(kk) });
            acc[r][0] = _mm256_fmadd_ps(av, w0, acc[r][0]);
            acc[r][1] = _mm256_fmadd_ps(av, w1, acc[r][1]);
        }
    }
    let (vlo, vhi) = (_mm256_set1_ps(lo), _mm256_set1_ps(hi));
    let w = (n - p * NR).min(NR);
    for (r, accr) in acc.iter().enumerate() {
        let v0 = _mm256_min_ps(_mm256_max_ps(accr[0], vlo), vhi);
        let v1 = _mm256_min_ps(_mm256_max_ps(accr[1], vlo), vhi);
        let dst = &mut c[(i0 + r) * n + p * NR..][..w];
        if w == NR {
            // SAFETY: `dst` holds 16 values.
            unsafe {
                _mm256_storeu_ps(dst.as_mut_ptr(), v0);
                _mm256_storeu_ps(dst.as_mut_ptr().add(8), v1);
            }
        } else {
            let mut out = [0.0f32; NR];
            // SAFETY: `out` holds 16 values.
            unsafe {
                _mm256_storeu_ps(out.as_mut_ptr(), v0);
                _mm256_storeu_ps(out.as_mut_ptr().add(8), v1);
            }
            dst.copy_from_slice(&out[..w]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The SIMD kernel against the scalar oracle on odd sizes (row and column tails). FMA
    /// rounds once instead of twice per term: the difference is bounded by k · 2⁻²⁴ · Σ|a·b|;
    /// the test uses 1e-5 relative to that sum.
    #[test]
    fn simd_matches_scalar() {
        let (m, k, n) = (23, 37, 41);
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i * 7919 % 201) as f32 - 100.0) / 50.0)
            .collect();
        let bm: Vec<f32> = (0..k * n)
            .map(|i| ((i * 104729 % 199) as f32 - 99.0) / 80.0)
            .collect();
        let bias: Vec<f32> = (0..n).map(|j| j as f32 * 0.1 - 2.0).collect();
        let b = PackedB::new(k, n, &bias, |kk, j| bm[kk * n + j]);
        for act in [Activation::None, Activation::Relu, Activation::Relu6] {
            let mut c0 = vec![0.0; m * n];
            let mut c1 = vec![0.0; m * n];
            gemm_scalar(&a, k, m, &b, act, &mut c0);
            gemm(&a, k, m, &b, act, &mut c1);
            for i in 0..m {
                for j in 0..n {
                    let exact: f64 = bias[j] as f64
                        + (0..k)
                            .map(|kk| a[i * k + kk] as f64 * bm[kk * n + j] as f64)
                            .sum::<f64>();
                    let mag: f64 = (0..k)
                        .map(|kk| (a[i * k + kk] * bm[kk * n + j]).abs() as f64)
                        .sum();
                    let want = act.apply(exact as f32) as f64;
                    let tol = 1e-5 * (mag + 1.0);
                    assert!(
                        (c0[i * n + j] as f64 - want).abs() <= tol,
                        "scalar ({i},{j})"
                    );
                    assert!((c1[i * n + j] as f64 - want).abs() <= tol, "simd ({i},{j})");
                }
            }
        }
    }
}
