//! Block-matching kernels: prefilters, the incremental column-sum update, the horizontal box
//! step and the right-image winner update. Each is one safe `#[inline(always)]` body
//! instantiated by [`kernels!`] as `_scalar` (the oracle), `_sse41` and `_avx2`.
//!
//! Layout: costs of one pixel are `nd` consecutive entries indexed by `j = nd − 1 − k`, where
//! disparity `d = min_disparity + k`. With that reversed index the right-image pixels a left
//! pixel `x` is compared with, `x − d`, are contiguous and increasing in `j`, so the inner loops
//! are plain slice zips that vectorise.

use crate::cpu::kernels;

/// Accumulator lanes of the SAD volume: `u16` when `block² · 2·cap ≤ 65535` (OpenCV's `useShorts`
/// rule), else `u32`.
pub(crate) trait Acc: Copy + Default + Ord + Send + Sync + 'static {
    const MAX: Self;
    fn from_u8(v: u8) -> Self;
    fn wadd(self, o: Self) -> Self;
    fn wsub(self, o: Self) -> Self;
    fn to_u32(self) -> u32;
}
impl Acc for u16 {
    const MAX: Self = u16::MAX;
    #[inline(always)]
    fn from_u8(v: u8) -> Self {
        u16::from(v)
    }
    #[inline(always)]
    fn wadd(self, o: Self) -> Self {
        self.wrapping_add(o)
    }
    #[inline(always)]
    fn wsub(self, o: Self) -> Self {
        self.wrapping_sub(o)
    }
    #[inline(always)]
    fn to_u32(self) -> u32 {
        u32::from(self)
    }
}
impl Acc for u32 {
    const MAX: Self = u32::MAX;
    #[inline(always)]
    fn from_u8(v: u8) -> Self {
        u32::from(v)
    }
    #[inline(always)]
    fn wadd(self, o: Self) -> Self {
        self.wrapping_add(o)
    }
    #[inline(always)]
    fn wsub(self, o: Self) -> Self {
        self.wrapping_sub(o)
    }
    #[inline(always)]
    fn to_u32(self) -> u32 {
        self
    }
}

/// `cs[i·nd + j] (+/−)= |l[i] − r[i + j]|` for every column `i` of `l` (the window of left
/// columns) and every `j < nd`; `r` starts at the right pixel matched by column 0 with `j = 0`.
/// `sign_add` adds, else subtracts (wrapping: the true sums never leave the lane range).
#[inline(always)]
fn colsum_impl<T: Acc>(cs: &mut [T], l: &[u8], r: &[u8], nd: usize, sign_add: bool) {
    let n = l.len();
    let cs = &mut cs[..n * nd];
    let r = &r[..n + nd - 1];
    for (i, (c, &lv)) in cs.chunks_exact_mut(nd).zip(l).enumerate() {
        let rr = &r[i..i + nd];
        if sign_add {
            for (a, &rv) in c.iter_mut().zip(rr) {
                *a = a.wadd(T::from_u8(lv.abs_diff(rv)));
            }
        } else {
            for (a, &rv) in c.iter_mut().zip(rr) {
                *a = a.wsub(T::from_u8(lv.abs_diff(rv)));
            }
        }
    }
}

#[inline(always)]
fn colsum_u16_impl(cs: &mut [u16], l: &[u8], r: &[u8], nd: usize, add: bool) {
    colsum_impl(cs, l, r, nd, add);
}
#[inline(always)]
fn colsum_u32_impl(cs: &mut [u32], l: &[u8], r: &[u8], nd: usize, add: bool) {
    colsum_impl(cs, l, r, nd, add);
}
kernels!(colsum_u16_impl => colsum_u16_scalar, colsum_u16_sse41, colsum_u16_avx2, colsum_u16;
    (cs: &mut [u16], l: &[u8], r: &[u8], nd: usize, add: bool));
kernels!(colsum_u32_impl => colsum_u32_scalar, colsum_u32_sse41, colsum_u32_avx2, colsum_u32;
    (cs: &mut [u32], l: &[u8], r: &[u8], nd: usize, add: bool));

/// One horizontal box step: `acc += add − sub`; returns `min(acc)`.
#[inline(always)]
fn box_step_impl<T: Acc>(acc: &mut [T], add: &[T], sub: &[T]) -> T {
    let n = acc.len();
    let (add, sub) = (&add[..n], &sub[..n]);
    let mut m = T::MAX;
    for ((a, &p), &q) in acc.iter_mut().zip(add).zip(sub) {
        *a = a.wadd(p).wsub(q);
        m = m.min(*a);
    }
    m
}
#[inline(always)]
fn box_step_u16_impl(acc: &mut [u16], add: &[u16], sub: &[u16]) -> u16 {
    box_step_impl(acc, add, sub)
}
#[inline(always)]
fn box_step_u32_impl(acc: &mut [u32], add: &[u32], sub: &[u32]) -> u32 {
    box_step_impl(acc, add, sub)
}
kernels!(box_step_u16_impl => box_step_u16_scalar, box_step_u16_sse41, box_step_u16_avx2, box_step_u16;
    (acc: &mut [u16], add: &[u16], sub: &[u16]) -> u16);
kernels!(box_step_u32_impl => box_step_u32_scalar, box_step_u32_sse41, box_step_u32_avx2, box_step_u32;
    (acc: &mut [u32], add: &[u32], sub: &[u32]) -> u32);

/// Right-image winners: `rc[j] = min(rc[j], acc[j])`, `rj[j] = idx[j]` (= j) where `acc` won
/// (strictly).
#[inline(always)]
fn right_update_impl<T: Acc>(rc: &mut [T], rj: &mut [u16], acc: &[T], idx: &[u16]) {
    let n = acc.len();
    let (rc, rj, idx) = (&mut rc[..n], &mut rj[..n], &idx[..n]);
    for (((c, d), &a), &i) in rc.iter_mut().zip(rj.iter_mut()).zip(acc).zip(idx) {
        // Branch-free select (mask arithmetic), so LLVM vectorises it.
        let m = 0u16.wrapping_sub(u16::from(a < *c));
        *d = (i & m) | (*d & !m);
        *c = a.min(*c);
    }
}
#[inline(always)]
fn right_update_u16_impl(rc: &mut [u16], rj: &mut [u16], acc: &[u16], idx: &[u16]) {
    right_update_impl(rc, rj, acc, idx);
}
#[inline(always)]
fn right_update_u32_impl(rc: &mut [u32], rj: &mut [u16], acc: &[u32], idx: &[u16]) {
    right_update_impl(rc, rj, acc, idx);
}
kernels!(right_update_u16_impl => right_update_u16_scalar, right_update_u16_sse41, right_update_u16_avx2, right_update_u16;
    (rc: &mut [u16], rj: &mut [u16], acc: &[u16], idx: &[u16]));
kernels!(right_update_u32_impl => right_update_u32_scalar, right_update_u32_sse41, right_update_u32_avx2, right_update_u32;
    (rc: &mut [u32], rj: &mut [u16], acc: &[u32], idx: &[u16]));

/// Lane-type dispatch used by the matcher.
pub(crate) trait AccKernels: Acc {
    fn colsum(isa: crate::cpu::Isa, cs: &mut [Self], l: &[u8], r: &[u8], nd: usize, add: bool);
    fn box_step(isa: crate::cpu::Isa, acc: &mut [Self], add: &[Self], sub: &[Self]) -> Self;
    fn right_update(
        isa: crate::cpu::Isa,
        rc: &mut [Self],
        rj: &mut [u16],
        acc: &[Self],
        idx: &[u16],
    );
}
impl AccKernels for u16 {
    fn colsum(isa: crate::cpu::Isa, cs: &mut [u16], l: &[u8], r: &[u8], nd: usize, add: bool) {
        colsum_u16(isa, cs, l, r, nd, add);
    }
    fn box_step(isa: crate::cpu::Isa, acc: &mut [u16], add: &[u16], sub: &[u16]) -> u16 {
        box_step_u16(isa, acc, add, sub)
    }
    fn right_update(
        isa: crate::cpu::Isa,
        rc: &mut [u16],
        rj: &mut [u16],
        acc: &[u16],
        idx: &[u16],
    ) {
        right_update_u16(isa, rc, rj, acc, idx);
    }
}
impl AccKernels for u32 {
    fn colsum(isa: crate::cpu::Isa, cs: &mut [u32], l: &[u8], r: &[u8], nd: usize, add: bool) {
        colsum_u32(isa, cs, l, r, nd, add);
    }
    fn box_step(isa: crate::cpu::Isa, acc: &mut [u32], add: &[u32], sub: &[u32]) -> u32 {
        box_step_u32(isa, acc, add, sub)
    }
    fn right_update(
        isa: crate::cpu::Isa,
        rc: &mut [u32],
        rj: &mut [u16],
        acc: &[u32],
        idx: &[u16],
    ) {
        right_update_u32(isa, rc, rj, acc, idx);
    }
}

/// OpenCV's x-Sobel prefilter of one row: `clamp(gx, −cap, cap) + cap` with
/// `gx = (p[x+1] − p[x−1]) + 2(c[x+1] − c[x−1]) + (n[x+1] − n[x−1])`, border columns set to `cap`.
/// `|gx| ≤ 1020`, so 16-bit lanes hold it (the loop vectorises 16 pixels per AVX2 register).
#[inline(always)]
fn xsobel_row_impl(p: &[u8], c: &[u8], n: &[u8], cap: i32, out: &mut [u8]) {
    let w = out.len();
    if w < 3 {
        out.fill(cap as u8);
        return;
    }
    let (p, c, n) = (&p[..w], &c[..w], &n[..w]);
    out[0] = cap as u8;
    out[w - 1] = cap as u8;
    let cap = cap as i16;
    let inner = &mut out[1..w - 1];
    for (i, o) in inner.iter_mut().enumerate() {
        let g = (i16::from(p[i + 2]) - i16::from(p[i]))
            + 2 * (i16::from(c[i + 2]) - i16::from(c[i]))
            + (i16::from(n[i + 2]) - i16::from(n[i]));
        *o = (g.clamp(-cap, cap) + cap) as u8;
    }
}
kernels!(xsobel_row_impl => xsobel_row_scalar, xsobel_row_sse41, xsobel_row_avx2, xsobel_row;
    (p: &[u8], c: &[u8], n: &[u8], cap: i32, out: &mut [u8]));

#[cfg(test)]
mod tests {
    //! The vectorised builds must equal the baseline bit for bit (integer kernels).
    use super::*;
    use crate::cpu::Isa;
    use rand::RngExt;

    #[test]
    fn simd_builds_match_scalar() {
        let mut r = stereotype_testkit::rng(7);
        let nd = 48;
        let n = 37;
        let l: Vec<u8> = (0..n).map(|_| r.random()).collect();
        let rr: Vec<u8> = (0..n + nd).map(|_| r.random()).collect();
        let base: Vec<u16> = (0..n * nd).map(|_| r.random_range(0..30000)).collect();
        let mut want = base.clone();
        colsum_u16_scalar(&mut want, &l, &rr, nd, true);
        let add: Vec<u16> = (0..nd).map(|_| r.random_range(0..1000)).collect();
        let sub: Vec<u16> = (0..nd).map(|_| r.random_range(0..1000)).collect();
        let mut acc0: Vec<u16> = (0..nd).map(|_| r.random_range(1000..2000)).collect();
        let m0 = box_step_u16_scalar(&mut acc0, &add, &sub);
        for isa in Isa::available() {
            let mut got = base.clone();
            colsum_u16(isa, &mut got, &l, &rr, nd, true);
            assert_eq!(got, want, "{isa:?}");
            let mut acc: Vec<u16> = (0..nd).map(|_| 0).collect();
            acc.copy_from_slice(&acc0);
            // acc0 already stepped once: step both again from the same state.
            let mut a1 = acc0.clone();
            let m1 = box_step_u16_scalar(&mut a1, &add, &sub);
            let m2 = box_step_u16(isa, &mut acc, &add, &sub);
            assert_eq!((a1, m1), (acc, m2), "{isa:?}");
            assert!(m0 <= 2000);
        }
    }

    #[test]
    fn xsobel_builds_match_scalar() {
        let mut r = stereotype_testkit::rng(8);
        for w in [1usize, 2, 3, 17, 64, 101] {
            let rows: Vec<Vec<u8>> = (0..3)
                .map(|_| (0..w).map(|_| r.random()).collect())
                .collect();
            for cap in [1, 31, 63] {
                let mut want = vec![0u8; w];
                xsobel_row_scalar(&rows[0], &rows[1], &rows[2], cap, &mut want);
                // The reference formula in `i32`.
                for x in 1..w.saturating_sub(1) {
                    let d = |v: &[u8]| i32::from(v[x + 1]) - i32::from(v[x - 1]);
                    let g = d(&rows[0]) + 2 * d(&rows[1]) + d(&rows[2]);
                    assert_eq!(i32::from(want[x]), g.clamp(-cap, cap) + cap);
                }
                for isa in Isa::available() {
                    let mut got = vec![7u8; w];
                    xsobel_row(isa, &rows[0], &rows[1], &rows[2], cap, &mut got);
                    assert_eq!(got, want, "{isa:?} w {w} cap {cap}");
                }
            }
        }
    }
}
