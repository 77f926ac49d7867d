//! Single-precision matrix product `C = act(A · B + bias)` with `B` packed once into panels of
//! 16 columns (and one 8-column panel where that covers the last columns) — the kernel behind
//! `CONV_2D` (1×1 directly, k×k through im2col) and `FULLY_CONNECTED`.
//!
//! The scalar kernel is the oracle; the AVX2+FMA kernel (picked at run time, once) computes
//! 6×16 (or 6×8) blocks in registers, with the bias loaded into the accumulators and the
//! activation clamp fused into the store. Rows of `A` go in blocks sized so that both the
//! block of `A` and the block of `C` it produces stay in L2 while every panel of `B` sweeps
//! over them: the block of `C` is then written back to memory once, whole cache lines, which
//! is what keeps the small-`K`, large-`M` layers (`K` = 16, 24 at 112×112) from being bound by
//! partial-line write traffic. The two kernels differ only by the rounding of fused
//! multiply-adds (tests bound the difference relative to `Σ|a·b|`).

use super::Activation;

/// Widest panel (two 8-lane AVX registers).
pub(crate) const NR: usize = 16;
/// Rows of `A` per micro-kernel call.
const MR: usize = 6;

/// One panel of packed `B`: columns `col..col + width` (some beyond `n` are zero).
#[derive(Clone, Copy, Debug)]
struct Panel {
    col: usize,
    /// 8 or 16.
    width: usize,
    /// Offset of the panel's `k × width` values in `data`.
    offset: usize,
}

/// `B` (`k × n`, row-major in the caller's view) packed as panels, each `k` rows of `width`
/// consecutive values (zero beyond column `n`).
#[derive(Clone, Debug)]
pub(crate) struct PackedB {
    pub(crate) k: usize,
    pub(crate) n: usize,
    data: Vec<f32>,
    panels: Vec<Panel>,
    /// Bias per output column, padded with zeros to the panels' total width.
    bias: Vec<f32>,
}

impl PackedB {
    /// Packs `B[kk][j] = get(kk, j)` for `kk < k`, `j < n`, with a bias per column.
    pub(crate) fn new(k: usize, n: usize, bias: &[f32], get: impl Fn(usize, usize) -> f32) -> Self {
        let mut panels = Vec::new();
        let (mut col, mut offset) = (0, 0);
        while col < n {
            let width = if n - col <= 8 { 8 } else { NR };
            panels.push(Panel { col, width, offset });
            col += width;
            offset += k * width;
        }
        let mut data = vec![0.0; offset];
        for p in &panels {
            for kk in 0..k {
                let row = &mut data[p.offset + kk * p.width..][..p.width];
                for (jj, v) in row.iter_mut().enumerate() {
                    let j = p.col + jj;
                    if j < n {
                        *v = get(kk, j);
                    }
                }
            }
        }
        let mut b = vec![0.0; col.max(n)];
        b[..n].copy_from_slice(&bias[..n]);
        Self {
            k,
            n,
            data,
            panels,
            bias: b,
        }
    }

    fn panel(&self, p: &Panel) -> &[f32] {
        &self.data[p.offset..][..self.k * p.width]
    }
}

/// What the store does after `act(bias + A·B)`, in this order: add a residual of `C`'s shape
/// and clamp to `res_act` (a fused `ADD`), then a per-column `PRELU` (`x ≥ 0 ? x : α·x`).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Epilogue<'a> {
    /// `m × n`, row-major like `C`.
    pub(crate) residual: Option<&'a [f32]>,
    /// Activation of the fused `ADD`.
    pub(crate) res_act: Activation,
    /// `n` slopes.
    pub(crate) alpha: Option<&'a [f32]>,
}

impl Epilogue<'_> {
    /// Plain `act(bias + A·B)`.
    pub(crate) const NONE: Epilogue<'static> = Epilogue {
        residual: None,
        res_act: Activation::None,
        alpha: None,
    };

    /// The scalar epilogue of one value in column `j` of row `i` (`n` columns).
    #[inline]
    fn apply(&self, v: f32, i: usize, j: usize, n: usize) -> f32 {
        let mut v = v;
        if let Some(r) = self.residual {
            v = self.res_act.apply(v + r[i * n + j]);
        }
        if let Some(al) = self.alpha {
            v = if v >= 0.0 { v } else { v * al[j] };
        }
        v
    }
}

/// Where the rows of `A` lie in its buffer. Row `i` starts at
/// `(i / group) · group_step + (i % group) · row_step` and is made of `segs` runs of
/// `seg_len` contiguous values, `seg_stride` apart (`segs · seg_len = k`).
///
/// A plain row-major matrix is one group per row and one run per row. A `kh×kw` convolution
/// over an (already padded) NHWC image reads its im2col matrix in place: a group is an output
/// row, a row is an output pixel (`row_step = sw·ic`), and the runs are the `kh` filter rows,
/// each `kw·ic` contiguous input values (`seg_stride = dh·iw·ic`) — the same `(ky, kx, c)`
/// order as the packed filter, so no im2col copy is made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ARows {
    pub(crate) group: usize,
    pub(crate) group_step: usize,
    pub(crate) row_step: usize,
    pub(crate) segs: usize,
    pub(crate) seg_len: usize,
    pub(crate) seg_stride: usize,
}

impl ARows {
    /// Row-major rows of `k` values, `lda` apart.
    pub(crate) fn dense(lda: usize, k: usize) -> Self {
        Self {
            group: 1,
            group_step: lda,
            row_step: 0,
            segs: 1,
            seg_len: k,
            seg_stride: 0,
        }
    }

    /// Offset of row `i`'s first value.
    #[inline]
    fn start(&self, i: usize) -> usize {
        (i / self.group) * self.group_step + (i % self.group) * self.row_step
    }

    /// Whether `m` rows of this layout read `k` values each within `len` values: the row
    /// starts never decrease and the runs of a row start further on one after the other (so
    /// the last run of the last row reads furthest), and that run ends inside the buffer.
    /// Runs may overlap (they are only read).
    fn fits(&self, m: usize, k: usize, len: usize) -> bool {
        self.group > 0
            && self.segs > 0
            && self.segs * self.seg_len == k
            && self.group_step >= (self.group - 1) * self.row_step
            && (m == 0
                || self.start(m - 1) + (self.segs - 1) * self.seg_stride + self.seg_len <= len)
    }
}

/// `c[i*n + j] = act(bias[j] + Σ_kk a[i*lda + kk] · B[kk][j])` for `i < m`.
pub(crate) fn gemm(a: &[f32], lda: usize, m: usize, b: &PackedB, act: Activation, c: &mut [f32]) {
    gemm_ep(a, lda, m, b, act, &Epilogue::NONE, c);
}

/// [`gemm`] followed by the epilogue `ep`. Does nothing when a buffer is shorter than the
/// shapes say (the plan guarantees they are not).
pub(crate) fn gemm_ep(
    a: &[f32],
    lda: usize,
    m: usize,
    b: &PackedB,
    act: Activation,
    ep: &Epilogue<'_>,
    c: &mut [f32],
) {
    debug_assert!(lda >= b.k);
    gemm_rows(a, &ARows::dense(lda, b.k), m, b, act, ep, c);
}

/// [`gemm_ep`] with the rows of `A` where `rows` says. Does nothing when a buffer is shorter
/// than the shapes say or the layout does not describe `b.k` values per row (the plan
/// guarantees neither happens).
pub(crate) fn gemm_rows(
    a: &[f32],
    rows: &ARows,
    m: usize,
    b: &PackedB,
    act: Activation,
    ep: &Epilogue<'_>,
    c: &mut [f32],
) {
    let short = |v: Option<&[f32]>, len: usize| v.is_some_and(|v| v.len() < len);
    if m == 0
        || b.n == 0
        || !rows.fits(m, b.k, a.len())
        || c.len() < m * b.n
        || short(ep.residual, m * b.n)
        || short(ep.alpha, b.n)
    {
        debug_assert!(m == 0 || b.n == 0, "gemm buffers shorter than the shapes");
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if super::cpu_has_avx2_fma() {
        // SAFETY: AVX2 and FMA were detected at run time; `rows.fits` checked that every
        // run of rows < m lies in `a`, the lengths of `c` and the epilogue's buffers were
        // checked above, and the kernel indexes rows < m of `a`, `c` and the residual, panels
        // of `b` and columns < n of the slopes only.
        unsafe { gemm_avx2(a, rows, m, b, act, ep, c) };
        return;
    }
    gemm_scalar(a, rows, m, b, act, ep, c);
}

/// The scalar oracle.
pub(crate) fn gemm_scalar(
    a: &[f32],
    rows: &ARows,
    m: usize,
    b: &PackedB,
    act: Activation,
    ep: &Epilogue<'_>,
    c: &mut [f32],
) {
    let n = b.n;
    let mut arow = Vec::with_capacity(b.k);
    for i in 0..m {
        arow.clear();
        for s in 0..rows.segs {
            arow.extend_from_slice(&a[rows.start(i) + s * rows.seg_stride..][..rows.seg_len]);
        }
        let crow = &mut c[i * n..][..n];
        for p in &b.panels {
            let panel = b.panel(p);
            let mut acc = [0.0f32; NR];
            let acc = &mut acc[..p.width];
            acc.copy_from_slice(&b.bias[p.col..][..p.width]);
            for (kk, &av) in arow.iter().enumerate() {
                let brow = &panel[kk * p.width..][..p.width];
                for (s, &bv) in acc.iter_mut().zip(brow) {
                    *s += av * bv;
                }
            }
            let w = (n - p.col).min(p.width);
            for (jj, (o, &s)) in crow[p.col..][..w].iter_mut().zip(acc.iter()).enumerate() {
                *o = ep.apply(act.apply(s), i, p.col + jj, n);
            }
        }
    }
}

/// Bytes of `A` rows kept in L2 while the panels of `B` sweep over them.
const A_BLOCK_BYTES: usize = 256 * 1024;
/// Bytes of `C` rows produced per block (kept in L2 until complete).
const C_BLOCK_BYTES: usize = 384 * 1024;

/// # Safety
/// The caller must have checked at run time that the CPU has AVX2 and FMA, that
/// `rows.fits(m, b.k, a.len())`, `c.len() >= m * b.n`, and for the epilogue that the residual
/// holds `m * b.n` values and the slopes `b.n`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn gemm_avx2(
    a: &[f32],
    rows: &ARows,
    m: usize,
    b: &PackedB,
    act: Activation,
    ep: &Epilogue<'_>,
    c: &mut [f32],
) {
    let by_a = A_BLOCK_BYTES / 4 / b.k.max(1);
    let by_c = C_BLOCK_BYTES / 4 / b.n.max(1);
    let mc = (by_a.min(by_c) / MR).max(1) * MR;
    let mut i0 = 0;
    while i0 < m {
        let i1 = (i0 + mc).min(m);
        for p in &b.panels {
            // SAFETY: rows i0..i1 <= m exist in `a` and `c` (checked by the caller); AVX2+FMA
            // are enabled in this function.
            unsafe {
                if p.width == NR {
                    rows_avx2::<2>(a, rows, (i0, i1), b, p, act, ep, c);
                } else {
                    rows_avx2::<1>(a, rows, (i0, i1), b, p, act, ep, c);
                }
            }
        }
        i0 = i1;
    }
}

/// Rows `i0..i1` of `C`, the `8·V` columns of panel `p`: blocks of [`MR`] rows, then one
/// block of the remaining 1–5.
///
/// # Safety
/// As [`block_avx2`] for every row in `i0..i1`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
unsafe fn rows_avx2<const V: usize>(
    a: &[f32],
    rows: &ARows,
    (i0, i1): (usize, usize),
    b: &PackedB,
    p: &Panel,
    act: Activation,
    ep: &Epilogue<'_>,
    c: &mut [f32],
) {
    let mut i = i0;
    // SAFETY (all calls): each block's rows lie in i0..i1 (the caller's guarantee).
    unsafe {
        while i + MR <= i1 {
            block_avx2::<MR, V>(a, rows, i, b, p, act, ep, c);
            i += MR;
        }
        match i1 - i {
            1 => block_avx2::<1, V>(a, rows, i, b, p, act, ep, c),
            2 => block_avx2::<2, V>(a, rows, i, b, p, act, ep, c),
            3 => block_avx2::<3, V>(a, rows, i, b, p, act, ep, c),
            4 => block_avx2::<4, V>(a, rows, i, b, p, act, ep, c),
            5 => block_avx2::<5, V>(a, rows, i, b, p, act, ep, c),
            _ => {}
        }
    }
}

/// Rows `i0..i0+R` of `C`, the `8·V` columns of panel `p` (`p.width == 8 * V`).
///
/// # Safety
/// The caller must have checked at run time that the CPU has AVX2 and FMA, that the runs of
/// rows `i0..i0 + R` lie in `a` (`rows.fits(i0 + R, k, a.len())`), that these rows exist in
/// `c` and in the epilogue's residual (`(i0 + R) * n <= len`), and that its slopes hold `n`
/// values.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
#[allow(clippy::too_many_arguments)]
unsafe fn block_avx2<const R: usize, const V: usize>(
    a: &[f32],
    rows: &ARows,
    i0: usize,
    b: &PackedB,
    p: &Panel,
    act: Activation,
    ep: &Epilogue<'_>,
    c: &mut [f32],
) {
    use std::arch::x86_64::*;
    debug_assert_eq!(p.width, 8 * V);
    let n = b.n;
    debug_assert_eq!(rows.segs * rows.seg_len, b.k);
    let (lo, hi) = act.bounds();
    let panel = b.panel(p);
    let bias = &b.bias[p.col..][..8 * V];
    let mut acc = [[_mm256_setzero_ps(); V]; R];
    for accr in &mut acc {
        for (v, a) in accr.iter_mut().enumerate() {
            // SAFETY: `bias` holds 8·V values; unaligned load.
            *a = unsafe { _mm256_loadu_ps(bias.as_ptr().add(8 * v)) };
        }
    }
    let pp = panel.as_ptr();
    // SAFETY: the caller guarantees the runs of the R rows lie in `a`; each row's first run
    // starts here.
    let ap: [*const f32; R] =
        std::array::from_fn(|r| unsafe { a.as_ptr().add(rows.start(i0 + r)) });
    // One term `kk` of the sum: the panel's row `kk` times column `j` of the R rows.
    // SAFETY (of each use): kk < k (segs · seg_len = k) and the panel holds k · 8V values;
    // j lies in a run of each row i0 + r, inside `a` (the caller's guarantee).
    let step = |acc: &mut [[__m256; V]; R], j: usize, kk: usize| unsafe {
        let w: [__m256; V] = std::array::from_fn(|v| _mm256_loadu_ps(pp.add(kk * 8 * V + 8 * v)));
        for r in 0..R {
            let av = _mm256_set1_ps(*ap[r].add(j));
            for v in 0..V {
                acc[r][v] = _mm256_fmadd_ps(av, w[v], acc[r][v]);
            }
        }
    };
    let mut kk = 0;
    for s in 0..rows.segs {
        let run = s * rows.seg_stride;
        let end = run + rows.seg_len;
        let mut j = run;
        // Two terms per iteration: the 6×16 block's 20 vector instructions per term leave
        // too little room in a 4-wide issue for the loop's own counters.
        while j + 2 <= end {
            step(&mut acc, j, kk);
            step(&mut acc, j + 1, kk + 1);
            j += 2;
            kk += 2;
        }
        if j < end {
            step(&mut acc, j, kk);
            kk += 1;
        }
    }
    let (vlo, vhi) = (_mm256_set1_ps(lo), _mm256_set1_ps(hi));
    let (rlo, rhi) = ep.res_act.bounds();
    let (vrlo, vrhi) = (_mm256_set1_ps(rlo), _mm256_set1_ps(rhi));
    let zero = _mm256_setzero_ps();
    let w = (n - p.col).min(8 * V);
    // Lane masks for the columns of each vector that lie before column n.
    let masks: [__m256i; V] = std::array::from_fn(|v| {
        let lanes = w.saturating_sub(8 * v).min(8);
        _mm256_cmpgt_epi32(
            _mm256_set1_epi32(lanes as i32),
            _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7),
        )
    });
    let full: [bool; V] = std::array::from_fn(|v| w >= 8 * v + 8);
    // Loads 8 values at `ptr` (all of them, or the masked lanes of a partial vector).
    // SAFETY (of each use): `ptr` points at column p.col + 8v of a row of n values; a full
    // vector lies within the row, a partial one touches only its masked lanes.
    let load = |ptr: *const f32, v: usize| unsafe {
        if full[v] {
            _mm256_loadu_ps(ptr)
        } else {
            _mm256_maskload_ps(ptr, masks[v])
        }
    };
    let alpha: [__m256; V] = std::array::from_fn(|v| match ep.alpha {
        // SAFETY: the slopes hold n values; column p.col + 8v (see `load`).
        Some(al) if 8 * v < w => load(unsafe { al.as_ptr().add(p.col + 8 * v) }, v),
        _ => zero,
    });
    for (r, accr) in acc.iter().enumerate() {
        let row = (i0 + r) * n + p.col;
        // SAFETY: row i0 + r of `c` holds n values; columns p.col..p.col + w < n.
        let dst = unsafe { c.as_mut_ptr().add(row) };
        for (v, a) in accr.iter().enumerate() {
            if 8 * v >= w {
                break;
            }
            let mut val = _mm256_min_ps(_mm256_max_ps(*a, vlo), vhi);
            if let Some(res) = ep.residual {
                // SAFETY: the residual has c's shape: same offsets as `dst`.
                let rv = load(unsafe { res.as_ptr().add(row + 8 * v) }, v);
                val = _mm256_min_ps(_mm256_max_ps(_mm256_add_ps(val, rv), vrlo), vrhi);
            }
            if ep.alpha.is_some() {
                let neg = _mm256_mul_ps(val, alpha[v]);
                let keep = _mm256_cmp_ps::<_CMP_GE_OQ>(val, zero);
                val = _mm256_blendv_ps(neg, val, keep);
            }
            if full[v] {
                // SAFETY: 8 values from column p.col + 8v lie within the row (see above).
                unsafe { _mm256_storeu_ps(dst.add(8 * v), val) };
            } else {
                // SAFETY: the mask enables only the lanes within the row; masked-off lanes
                // are not accessed.
                unsafe { _mm256_maskstore_ps(dst.add(8 * v), masks[v], val) };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(m: usize, k: usize, n: usize, lda: usize, seed: usize) {
        let a: Vec<f32> = (0..m * lda)
            .map(|i| (((i + seed) * 7919 % 201) as f32 - 100.0) / 50.0)
            .collect();
        let bm: Vec<f32> = (0..k * n)
            .map(|i| (((i + seed) * 104729 % 199) as f32 - 99.0) / 80.0)
            .collect();
        let bias: Vec<f32> = (0..n).map(|j| j as f32 * 0.1 - 2.0).collect();
        let b = PackedB::new(k, n, &bias, |kk, j| bm[kk * n + j]);
        for act in [Activation::None, Activation::Relu, Activation::Relu6] {
            // Sentinels past the end of C must survive (no store beyond m·n).
            let mut c0 = vec![7.0; m * n + 9];
            let mut c1 = vec![7.0; m * n + 9];
            gemm_scalar(
                &a,
                &ARows::dense(lda, k),
                m,
                &b,
                act,
                &Epilogue::NONE,
                &mut c0,
            );
            gemm(&a, lda, m, &b, act, &mut c1);
            assert!(
                c1[m * n..].iter().all(|&v| v == 7.0),
                "{m}x{k}x{n}: overrun"
            );
            for i in 0..m {
                for j in 0..n {
                    let exact: f64 = bias[j] as f64
                        + (0..k)
                            .map(|kk| a[i * lda + kk] as f64 * bm[kk * n + j] as f64)
                            .sum::<f64>();
                    let mag: f64 = (0..k)
                        .map(|kk| (a[i * lda + kk] * bm[kk * n + j]).abs() as f64)
                        .sum();
                    let want = act.apply(exact as f32) as f64;
                    let tol = 1e-5 * (mag + 1.0);
                    assert!(
                        (c0[i * n + j] as f64 - want).abs() <= tol,
                        "scalar {m}x{k}x{n} ({i},{j})"
                    );
                    assert!(
                        (c1[i * n + j] as f64 - want).abs() <= tol,
                        "simd {m}x{k}x{n} ({i},{j})"
                    );
                }
            }
        }
    }

    /// The SIMD kernel against the scalar oracle and an f64 reference on odd sizes (row
    /// tails 1–5, 8-wide tail panels for n = 24 and 40, masked stores for n = 1, 3, 13, 41),
    /// a row stride above k, and sizes that make several row blocks. FMA rounds once instead
    /// of twice per term: the difference is bounded by k · 2⁻²⁴ · Σ|a·b|; the test uses 1e-5
    /// relative to that sum.
    #[test]
    fn simd_matches_scalar() {
        check(23, 37, 41, 37, 0);
        for (m, k, n) in [(1, 1, 1), (5, 16, 24), (13, 24, 40), (7, 3, 3), (11, 9, 13)] {
            check(m, k, n, k, m);
        }
        check(9, 16, 8, 20, 3);
        // m·n·4 above the C block budget: several row blocks.
        check(1700, 4, 64, 4, 5);
        // The hand models' long rows (K up to 1152) with row tails and a masked panel.
        check(49, 600, 40, 600, 1);
        check(13, 257, 13, 260, 3);
        check(8, 1152, 24, 1152, 2);
    }

    /// The fused epilogue (residual `ADD` with its clamp, then `PRELU`) against the unfused
    /// sequence: the scalar kernel must equal "GEMM, then add and clamp, then PReLU" exactly
    /// (same f32 operations in the same order); the SIMD kernel within the FMA bound of
    /// `simd_matches_scalar` (the epilogue adds no rounding beyond the one add and multiply
    /// both do, applied to values that differ by that bound; slopes are below 1 in magnitude).
    #[test]
    fn epilogue_matches_unfused() {
        for (m, k, n) in [
            (13, 24, 40),
            (7, 16, 24),
            (5, 9, 13),
            (6, 32, 32),
            (19, 5, 3),
            (15, 520, 21),
        ] {
            let a: Vec<f32> = (0..m * k)
                .map(|i| ((i * 7919 % 201) as f32 - 100.0) / 50.0)
                .collect();
            let bm: Vec<f32> = (0..k * n)
                .map(|i| ((i * 104729 % 199) as f32 - 99.0) / 80.0)
                .collect();
            let bias: Vec<f32> = (0..n).map(|j| j as f32 * 0.05 - 1.0).collect();
            let res: Vec<f32> = (0..m * n)
                .map(|i| ((i * 31 % 17) as f32 - 8.0) / 3.0)
                .collect();
            let alpha: Vec<f32> = (0..n).map(|j| (j % 7) as f32 / 8.0 - 0.4).collect();
            let b = PackedB::new(k, n, &bias, |kk, j| bm[kk * n + j]);
            let mut plain = vec![0.0; m * n];
            let dense = ARows::dense(k, k);
            gemm_scalar(
                &a,
                &dense,
                m,
                &b,
                Activation::Relu6,
                &Epilogue::NONE,
                &mut plain,
            );
            for (use_res, res_act, use_alpha) in [
                (true, Activation::None, false),
                (false, Activation::None, true),
                (true, Activation::Relu, true),
                (true, Activation::None, true),
            ] {
                let ep = Epilogue {
                    residual: use_res.then_some(&res[..]),
                    res_act,
                    alpha: use_alpha.then_some(&alpha[..]),
                };
                let want: Vec<f32> = plain
                    .iter()
                    .enumerate()
                    .map(|(idx, &v)| {
                        let v = if use_res {
                            res_act.apply(v + res[idx])
                        } else {
                            v
                        };
                        if use_alpha && v < 0.0 {
                            v * alpha[idx % n]
                        } else {
                            v
                        }
                    })
                    .collect();
                let mut c0 = vec![0.0; m * n];
                let mut c1 = vec![0.0; m * n + 5];
                gemm_scalar(&a, &dense, m, &b, Activation::Relu6, &ep, &mut c0);
                gemm_ep(&a, k, m, &b, Activation::Relu6, &ep, &mut c1);
                assert_eq!(c0, want, "{m}x{k}x{n}");
                for i in 0..m {
                    for j in 0..n {
                        let mag: f32 = (0..k)
                            .map(|kk| (a[i * k + kk] * bm[kk * n + j]).abs())
                            .sum();
                        let (p, q) = (c1[i * n + j], want[i * n + j]);
                        assert!(
                            (p - q).abs() <= 1e-5 * (mag + 1.0),
                            "{m}x{k}x{n} ({i},{j}) {p} {q}"
                        );
                    }
                }
                assert!(c1[m * n..].iter().all(|&v| v == 0.0), "overrun");
            }
        }
    }

    /// Rows read in place as runs (the layout of a 3×3 stride-2 convolution over a 3-channel
    /// image, 4 output pixels per output row): both kernels against an f64 product of the
    /// gathered rows, within the bound of `simd_matches_scalar`.
    #[test]
    fn strided_rows_match_gathered() {
        let (iw, ic, ow, m, n) = (11usize, 3usize, 4usize, 13usize, 24usize);
        let rows = ARows {
            group: ow,
            group_step: 2 * iw * ic,
            row_step: 2 * ic,
            segs: 3,
            seg_len: 3 * ic,
            seg_stride: iw * ic,
        };
        let k = rows.segs * rows.seg_len;
        let len = rows.start(m - 1) + 2 * rows.seg_stride + rows.seg_len;
        assert!(rows.fits(m, k, len) && !rows.fits(m, k, len - 1));
        let a: Vec<f32> = (0..len)
            .map(|i| ((i * 7919 % 201) as f32 - 100.0) / 50.0)
            .collect();
        let bm: Vec<f32> = (0..k * n)
            .map(|i| ((i * 104729 % 199) as f32 - 99.0) / 80.0)
            .collect();
        let bias: Vec<f32> = (0..n).map(|j| j as f32 * 0.1 - 1.0).collect();
        let b = PackedB::new(k, n, &bias, |kk, j| bm[kk * n + j]);
        let (mut c0, mut c1) = (vec![0.0; m * n], vec![0.0; m * n]);
        gemm_scalar(&a, &rows, m, &b, Activation::None, &Epilogue::NONE, &mut c0);
        gemm_rows(&a, &rows, m, &b, Activation::None, &Epilogue::NONE, &mut c1);
        for i in 0..m {
            let g: Vec<f32> = (0..rows.segs)
                .flat_map(|s| a[rows.start(i) + s * rows.seg_stride..][..rows.seg_len].to_vec())
                .collect();
            for j in 0..n {
                let exact: f64 = bias[j] as f64
                    + (0..k)
                        .map(|kk| g[kk] as f64 * bm[kk * n + j] as f64)
                        .sum::<f64>();
                let mag: f64 = (0..k).map(|kk| (g[kk] * bm[kk * n + j]).abs() as f64).sum();
                for (c, what) in [(&c0, "scalar"), (&c1, "dispatched")] {
                    let got = c[i * n + j] as f64;
                    assert!(
                        (got - exact).abs() <= 1e-5 * (mag + 1.0),
                        "{what} ({i},{j})"
                    );
                }
            }
        }
        // A layout whose row starts would go backwards does not fit any buffer.
        let bad = ARows {
            group_step: 1,
            ..rows
        };
        assert!(!bad.fits(m, k, a.len() * 10));
    }

    /// Panel layout: 16-wide panels, then an 8-wide one when at most 8 columns remain.
    #[test]
    fn panel_widths() {
        let w = |n: usize| -> Vec<usize> {
            PackedB::new(2, n, &vec![0.0; n], |_, _| 1.0)
                .panels
                .iter()
                .map(|p| p.width)
                .collect()
        };
        assert_eq!(w(24), [16, 8]);
        assert_eq!(w(40), [16, 16, 8]);
        assert_eq!(w(13), [16]);
        assert_eq!(w(2), [8]);
        assert_eq!(w(64), [16, 16, 16, 16]);
    }
}
