//! SGM kernels: census transform, matching costs, the path recurrence and the per-row
//! winner-take-all. Each hot kernel is one safe `#[inline(always)]` body instantiated by
//! [`kernels!`] as `_scalar` (the oracle), `_sse41` and `_avx2`.
//!
//! 16-bit bound: a path cost satisfies `L ≤ C_max + P2` (the recurrence subtracts the previous
//! minimum), with `C_max ≤ 255` and `P2 ≤ 4096` checked by `SgmParams::validate`, so
//! `L < 4352`; eight paths sum to below 34 816 < 65 535. The sum is still accumulated with
//! saturating adds. The padding sentinel [`SENTINEL`] plus `P1 ≤ 1024` stays below 65 535.

use crate::cpu::kernels;

/// Value of the two padding lanes around each pixel's path costs (index 0 and `nd + 1`).
pub(crate) const SENTINEL: u16 = 0x7000;

/// [`SENTINEL`] of the byte path rows (`super::simd`'s 8-bit kernels): above every path cost
/// they hold (`≤ 255` by their bound), and `+ P1` saturates at it.
pub(crate) const SENTINEL8: u8 = u8::MAX;

/// Census bits of one row: bit `b` is set when the `b`-th neighbour of the 9×7 window (row
/// major, centre skipped) is darker than the centre. `rows` are the 7 rows `y−3..=y+3` of the
/// image padded by 4 replicated columns on each side, each grey value stored as `v ^ 0x80`
/// (so that "darker" is a signed byte compare, one instruction in AVX2, see
/// [`flip_grey`]); `out.len()` is the image width.
#[inline(always)]
fn census_row_impl(rows: &[&[u8]; 7], out: &mut [u64]) {
    let w = out.len();
    out.fill(0);
    let centre = &rows[3][4..4 + w];
    let mut bit = 0u32;
    for (dy, row) in rows.iter().enumerate() {
        for dx in 0..9 {
            if dy == 3 && dx == 4 {
                continue;
            }
            let nb = &row[dx..dx + w];
            for ((o, &n), &c) in out.iter_mut().zip(nb).zip(centre) {
                *o |= u64::from((n as i8) < (c as i8)) << bit;
            }
            bit += 1;
        }
    }
}
/// A grey value as the census rows store it: `v ^ 0x80`, so that `a < b` (unsigned) is
/// `flip_grey(a) as i8 < flip_grey(b) as i8`.
#[inline]
pub(crate) fn flip_grey(v: u8) -> u8 {
    v ^ 0x80
}
kernels!(census_row_impl => census_row_scalar, census_row_sse41, census_row_avx2_auto, census_row_auto;
    (rows: &[&[u8]; 7], out: &mut [u64]));

/// [`census_row_impl`] at `isa`; at AVX2 the hand-written byte-compare kernel of `super::simd`
/// (equal output).
pub(crate) fn census_row(isa: crate::cpu::Isa, rows: &[&[u8]; 7], out: &mut [u64]) {
    #[cfg(target_arch = "x86_64")]
    if isa >= crate::cpu::Isa::Avx2 {
        // SAFETY: an `Isa::Avx2` value is only handed out after probing AVX2.
        unsafe { super::simd::census_row_avx2(rows, out) };
        return;
    }
    census_row_auto(isa, rows, out);
}

/// Hamming costs of one row: `cost[x·nd + k] = popcount(cl[x] ^ crr[base(x) + k])`, where `crr`
/// is the right census row reversed and padded so that `base(x) = off − x` indexes right pixel
/// `x − min_d − k`. Out-of-image candidates are fixed up by the caller.
#[inline(always)]
fn hamming_row_impl(cl: &[u64], crr: &[u64], off: usize, nd: usize, cost: &mut [u8]) {
    let w = cl.len();
    let cost = &mut cost[..w * nd];
    for (x, (c, &l)) in cost.chunks_exact_mut(nd).zip(cl).enumerate() {
        let r = &crr[off - x..off - x + nd];
        for (o, &rv) in c.iter_mut().zip(r) {
            *o = (l ^ rv).count_ones() as u8;
        }
    }
}
kernels!(hamming_row_impl => hamming_row_scalar, hamming_row_sse41, hamming_row_avx2_auto, hamming_row_auto;
    (cl: &[u64], crr: &[u64], off: usize, nd: usize, cost: &mut [u8]));

/// [`hamming_row_impl`] at `isa`; from AVX2 up the hand-written kernels of `super::simd` (equal
/// output): at `Isa::Avx512` on a CPU with AVX-512 VPOPCNTDQ the `VPOPCNTQ` one, otherwise for
/// `nd` a multiple of 32 the nibble-table one.
pub(crate) fn hamming_row(
    isa: crate::cpu::Isa,
    cl: &[u64],
    crr: &[u64],
    off: usize,
    nd: usize,
    cost: &mut [u8],
) {
    #[cfg(target_arch = "x86_64")]
    if isa >= crate::cpu::Isa::Avx512 && super::simd::has_vpopcntdq() {
        // SAFETY: `has_vpopcntdq` probed AVX-512F and VPOPCNTDQ.
        unsafe { super::simd::hamming_row_avx512(cl, crr, off, nd, cost) };
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if isa >= crate::cpu::Isa::Avx2 && nd.is_multiple_of(32) {
        // SAFETY: an `Isa::Avx2` value is only handed out after probing AVX2.
        unsafe { super::simd::hamming_row_avx2(cl, crr, off, nd, cost) };
        return;
    }
    hamming_row_auto(isa, cl, crr, off, nd, cost);
}

/// One step of Hirschmüller's recurrence for one pixel:
/// `L[k] = C[k] + min(Lp[k], Lp[k−1] + P1, Lp[k+1] + P1, min Lp + P2) − min Lp`.
/// `lp` and `out` are padded (`nd + 2`, sentinels at both ends); `s += L` (saturating) when
/// `acc`. Returns `min L`.
#[inline(always)]
fn step_impl(
    c: &[u8],
    lp: &[u16],
    mprev: u16,
    p1: u16,
    p2: u16,
    out: &mut [u16],
    s: &mut [u16],
    acc: bool,
) -> u16 {
    let nd = c.len();
    let lp = &lp[..nd + 2];
    let (a, b, e) = (&lp[..nd], &lp[1..nd + 1], &lp[2..nd + 2]);
    let o = &mut out[1..nd + 1];
    let mp2 = mprev + p2;
    let mut mn = u16::MAX;
    if acc {
        let s = &mut s[..nd];
        for k in 0..nd {
            let v = b[k].min(a[k].min(e[k]) + p1).min(mp2) - mprev + u16::from(c[k]);
            o[k] = v;
            s[k] = s[k].saturating_add(v);
            mn = mn.min(v);
        }
    } else {
        for k in 0..nd {
            let v = b[k].min(a[k].min(e[k]) + p1).min(mp2) - mprev + u16::from(c[k]);
            o[k] = v;
            mn = mn.min(v);
        }
    }
    mn
}

/// The recurrence along one image row for a vertical or diagonal direction: pixel `x` continues
/// the path from pixel `x + dx` of the previous row (`prev`, `prev_min`), or starts it (`L = C`)
/// when that pixel is outside the image or `first`. `p2[x]` is the penalty per pixel.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn row_step_impl(
    cost: &[u8],
    prev: &[u16],
    prev_min: &[u16],
    cur: &mut [u16],
    cur_min: &mut [u16],
    s: &mut [u16],
    nd: usize,
    dx: i32,
    p1: u16,
    p2: &[u16],
    zero: &[u16],
    first: bool,
    acc: bool,
) {
    let w = cur_min.len();
    let nds = nd + 2;
    for x in 0..w {
        let px = x as i64 + i64::from(dx);
        let c = &cost[x * nd..(x + 1) * nd];
        let (lp, m) = if first || px < 0 || px >= w as i64 {
            (zero, 0)
        } else {
            let px = px as usize;
            (&prev[px * nds..(px + 1) * nds], prev_min[px])
        };
        let sx = if acc {
            &mut s[x * nd..(x + 1) * nd]
        } else {
            &mut s[..0]
        };
        cur_min[x] = step_impl(
            c,
            lp,
            m,
            p1,
            p2[x],
            &mut cur[x * nds..(x + 1) * nds],
            sx,
            acc,
        );
    }
}
kernels!(row_step_impl => row_step_scalar, row_step_sse41, row_step_avx2, row_step;
    (cost: &[u8], prev: &[u16], prev_min: &[u16], cur: &mut [u16], cur_min: &mut [u16], s: &mut [u16],
     nd: usize, dx: i32, p1: u16, p2: &[u16], zero: &[u16], first: bool, acc: bool));

/// Both horizontal paths of one row, added into `s`. `p2f[x]` / `p2b[x]` are the penalties for
/// reaching `x` from `x − 1` / `x + 1`. `buf` holds `2·(nd + 2)` lanes with sentinels.
#[inline(always)]
fn horizontal_impl(
    cost: &[u8],
    s: &mut [u16],
    nd: usize,
    p1: u16,
    p2f: &[u16],
    p2b: &[u16],
    zero: &[u16],
    buf: &mut [u16],
) {
    let w = p2f.len();
    let nds = nd + 2;
    let (mut b0, mut b1) = buf.split_at_mut(nds);
    let mut m = 0u16;
    for x in 0..w {
        let lp: &[u16] = if x == 0 { zero } else { b0 };
        let mp = if x == 0 { 0 } else { m };
        m = step_impl(
            &cost[x * nd..(x + 1) * nd],
            lp,
            mp,
            p1,
            p2f[x],
            b1,
            &mut s[x * nd..(x + 1) * nd],
            true,
        );
        std::mem::swap(&mut b0, &mut b1);
    }
    for x in (0..w).rev() {
        let lp: &[u16] = if x + 1 == w { zero } else { b0 };
        let mp = if x + 1 == w { 0 } else { m };
        m = step_impl(
            &cost[x * nd..(x + 1) * nd],
            lp,
            mp,
            p1,
            p2b[x],
            b1,
            &mut s[x * nd..(x + 1) * nd],
            true,
        );
        std::mem::swap(&mut b0, &mut b1);
    }
}
kernels!(horizontal_impl => horizontal_scalar, horizontal_sse41, horizontal_avx2, horizontal;
    (cost: &[u8], s: &mut [u16], nd: usize, p1: u16, p2f: &[u16], p2b: &[u16], zero: &[u16], buf: &mut [u16]));

/// Winner-take-all of one aggregated pixel: `(k, min, second)`, where `second` is the smallest
/// cost more than one disparity away from `k` (`u16::MAX` when none).
#[inline(always)]
fn wta_impl(s: &[u16]) -> (usize, u16, u16) {
    let mut mn = u16::MAX;
    for &v in s {
        mn = mn.min(v);
    }
    let k = crate::post::first_eq(s, mn).unwrap_or(0);
    let mut second = u16::MAX;
    for &v in &s[..k.saturating_sub(1)] {
        second = second.min(v);
    }
    for &v in s.get(k + 2..).unwrap_or(&[]) {
        second = second.min(v);
    }
    (k, mn, second)
}

/// Right-image winners along the diagonals: `rc[q + k] = min(rc[q + k], s[k])`, `rk = idx[k]`
/// (= k) where `s` won strictly.
#[inline(always)]
fn right_update_impl(rc: &mut [u16], rk: &mut [u16], s: &[u16], idx: &[u16]) {
    let n = s.len();
    let (rc, rk, idx) = (&mut rc[..n], &mut rk[..n], &idx[..n]);
    for (((c, d), &a), &i) in rc.iter_mut().zip(rk.iter_mut()).zip(s).zip(idx) {
        // Branch-free select (mask arithmetic), so LLVM vectorises it.
        let m = 0u16.wrapping_sub(u16::from(a < *c));
        *d = (i & m) | (*d & !m);
        *c = a.min(*c);
    }
}

/// The winners of one aggregated row, per pixel: the best disparity index `k`, its cost, the
/// smallest cost more than one index away (`u16::MAX` when none), and the costs at `k − 1` and
/// `k + 1` (0 where `k` is at an end of the range) for the parabola.
#[derive(Debug, Default)]
pub(crate) struct Winners {
    pub(crate) best: Vec<u16>,
    pub(crate) minc: Vec<u16>,
    pub(crate) second: Vec<u16>,
    pub(crate) cm: Vec<u16>,
    pub(crate) cp: Vec<u16>,
    /// Scratch of the AVX2 kernel: the runner-up's lane mask (`2·nd + 16` lanes).
    pub(crate) near: Vec<u16>,
}

impl Winners {
    /// Sized for rows `w` pixels wide (every entry is written by [`wta_row`]).
    pub(crate) fn resize(&mut self, w: usize) {
        for v in [
            &mut self.best,
            &mut self.minc,
            &mut self.second,
            &mut self.cm,
            &mut self.cp,
        ] {
            v.resize(w, 0);
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.best.len()
    }
}

/// Per-row winners of the aggregated costs `s` (`w·nd`) into `win`, and the right winners
/// (`rc`, `rk`, reversed index, `q(x) = roff − x`); `idx` is `0..nd`.
#[inline(always)]
fn wta_row_impl(
    s: &[u16],
    nd: usize,
    win: &mut Winners,
    rc: &mut [u16],
    rk: &mut [u16],
    roff: usize,
    idx: &[u16],
) {
    for x in 0..win.len() {
        let sx = &s[x * nd..(x + 1) * nd];
        let (k, m, s2) = wta_impl(sx);
        win.best[x] = k as u16;
        win.minc[x] = m;
        win.second[x] = s2;
        win.cm[x] = if k > 0 { sx[k - 1] } else { 0 };
        win.cp[x] = if k + 1 < nd { sx[k + 1] } else { 0 };
        let q = roff - x;
        right_update_impl(&mut rc[q..q + nd], &mut rk[q..q + nd], sx, idx);
    }
}
kernels!(wta_row_impl => wta_row_scalar, wta_row_sse41, wta_row_avx2_auto, wta_row_auto;
    (s: &[u16], nd: usize, win: &mut Winners, rc: &mut [u16], rk: &mut [u16], roff: usize, idx: &[u16]));

/// [`wta_row_impl`] at `isa`; from AVX2 up the hand-written kernels (equal output): at AVX-512
/// `super::simd512`'s for multiples of 32 disparities up to 256, else at AVX2 `super::simd`'s
/// for multiples of 16.
#[allow(clippy::too_many_arguments)]
pub(crate) fn wta_row(
    isa: crate::cpu::Isa,
    s: &[u16],
    nd: usize,
    win: &mut Winners,
    rc: &mut [u16],
    rk: &mut [u16],
    roff: usize,
    idx: &[u16],
) {
    #[cfg(target_arch = "x86_64")]
    if isa >= crate::cpu::Isa::Avx512 && nd.is_multiple_of(32) && (32..=256).contains(&nd) {
        // SAFETY: an `Isa::Avx512` value is only handed out after probing AVX-512F/BW/VL.
        unsafe { super::simd512::wta_row(s, nd, win, rc, rk, roff, idx) };
        return;
    }
    #[cfg(target_arch = "x86_64")]
    if isa >= crate::cpu::Isa::Avx2 && nd.is_multiple_of(16) && nd > 0 {
        // SAFETY: an `Isa::Avx2` value is only handed out after probing AVX2.
        unsafe { super::simd::wta_row_avx2(s, nd, win, rc, rk, roff, idx) };
        return;
    }
    wta_row_auto(isa, s, nd, win, rc, rk, roff, idx);
}

/// What [`finish_row`] applies to the winners.
#[derive(Clone, Copy, Debug)]
pub(crate) struct FinishRule {
    /// Number of disparities.
    pub(crate) nd: usize,
    /// Smallest disparity, px.
    pub(crate) min_disparity: i32,
    /// OpenCV `uniquenessRatio`, 0..=100 (0: off).
    pub(crate) uniqueness_ratio: u32,
    /// Parabola sub-pixel refinement.
    pub(crate) subpixel: bool,
}

/// The disparities of one row from its winners, pixels `x0..` (all of them from 0; the AVX2
/// kernel's tail from its last chunk): NaN where the uniqueness test fails (OpenCV: some cost
/// more than one disparity away has `S·(100 − ur) < S_min·100`), else `min_disparity + k`,
/// plus the parabola offset when `k` is inside the range. The reference of the AVX2 kernel.
#[inline(always)]
pub(crate) fn finish_row_from(win: &Winners, rule: FinishRule, row: &mut [f32], x0: usize) {
    let ur = rule.uniqueness_ratio;
    for (x, out) in row.iter_mut().enumerate().take(win.len()).skip(x0) {
        let (k, m, s2) = (
            win.best[x] as usize,
            u32::from(win.minc[x]),
            u32::from(win.second[x]),
        );
        if ur > 0 && s2 != u32::from(u16::MAX) && s2 * (100 - ur) < m * 100 {
            *out = f32::NAN;
            continue;
        }
        let mut d = (i64::from(rule.min_disparity) + k as i64) as f32;
        if rule.subpixel && k > 0 && k + 1 < rule.nd {
            d += crate::post::parabola_offset(f32::from(win.cm[x]), m as f32, f32::from(win.cp[x]));
        }
        *out = d;
    }
}

/// [`finish_row_from`] (from pixel 0) at `isa`: at AVX2 the hand-written eight-pixel kernel of `super::simd`
/// (equal output bit for bit), the scalar loop otherwise (it does not vectorise: the early
/// `continue` and the conditional parabola are branches).
pub(crate) fn finish_row(isa: crate::cpu::Isa, win: &Winners, rule: FinishRule, row: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    if isa >= crate::cpu::Isa::Avx2 {
        // SAFETY: an `Isa::Avx2` value is only handed out after probing AVX2.
        unsafe { super::simd::finish_row_avx2(win, rule, row) };
        return;
    }
    let _ = isa;
    finish_row_from(win, rule, row, 0);
}

/// Pixel-wise Birchfield–Tomasi dissimilarity of left `l[x]` and right `r[xr]` (grey), clamped
/// to 63 so census-scale penalties apply.
#[inline]
pub(crate) fn bt(l: &[u8], r: &[u8], x: usize, xr: usize) -> u8 {
    let half = |v: &[u8], i: usize| -> (i32, i32) {
        let c = i32::from(v[i]);
        let a = if i > 0 {
            (c + i32::from(v[i - 1])) / 2
        } else {
            c
        };
        let b = if i + 1 < v.len() {
            (c + i32::from(v[i + 1])) / 2
        } else {
            c
        };
        (a.min(b).min(c), a.max(b).max(c))
    };
    let (il, ir) = (i32::from(l[x]), i32::from(r[xr]));
    let (rmin, rmax) = half(r, xr);
    let (lmin, lmax) = half(l, x);
    let d1 = (il - rmax).max(rmin - il).max(0);
    let d2 = (ir - lmax).max(lmin - ir).max(0);
    d1.min(d2).min(63) as u8
}

#[cfg(test)]
mod tests {
    //! The vectorised builds must equal the baseline bit for bit; the recurrence is checked
    //! against its definition on a hand-sized case.
    use super::*;
    use crate::cpu::Isa;
    use rand::RngExt;

    #[test]
    fn recurrence_matches_definition() {
        let c = [3u8, 0, 5, 9];
        let lp = [SENTINEL, 10, 4, 30, 7, SENTINEL];
        let mut out = [SENTINEL; 6];
        let mut s = [1u16; 4];
        let m = step_impl(&c, &lp, 4, 2, 10, &mut out, &mut s, true);
        // k=0: min(10, 4+2, 14) − 4 + 3 = 5; k=1: min(4, 10+2, 14) − 4 + 0 = 0;
        // k=2: min(30, 4+2, 14) − 4 + 5 = 7; k=3: min(7, 30+2, 14) − 4 + 9 = 12.
        assert_eq!(&out[1..5], &[5, 0, 7, 12]);
        assert_eq!(s, [6, 1, 8, 13]);
        assert_eq!(m, 0);
    }

    #[test]
    fn simd_builds_match_scalar() {
        let mut r = stereotype_testkit::rng(3);
        let (w, nd) = (41, 32);
        let nds = nd + 2;
        let cost: Vec<u8> = (0..w * nd).map(|_| r.random_range(0..63)).collect();
        let mut prev: Vec<u16> = (0..w * nds).map(|_| r.random_range(0..300)).collect();
        for x in 0..w {
            prev[x * nds] = SENTINEL;
            prev[x * nds + nd + 1] = SENTINEL;
        }
        let prev_min: Vec<u16> = (0..w)
            .map(|x| *prev[x * nds + 1..x * nds + nd + 1].iter().min().unwrap())
            .collect();
        let p2: Vec<u16> = (0..w).map(|_| r.random_range(20..120)).collect();
        let mut zero = vec![0u16; nds];
        zero[0] = SENTINEL;
        zero[nd + 1] = SENTINEL;
        let run = |isa: Isa| {
            let mut cur = vec![SENTINEL; w * nds];
            let mut cm = vec![0u16; w];
            let mut s = vec![0u16; w * nd];
            row_step(
                isa, &cost, &prev, &prev_min, &mut cur, &mut cm, &mut s, nd, -1, 7, &p2, &zero,
                false, true,
            );
            let mut buf = vec![SENTINEL; 2 * nds];
            horizontal(isa, &cost, &mut s, nd, 7, &p2, &p2, &zero, &mut buf);
            let mut win = Winners::default();
            win.resize(w);
            let (mut rc, mut rk) = (vec![u16::MAX; w + nd], vec![0u16; w + nd]);
            let idx: Vec<u16> = (0..nd as u16).collect();
            wta_row(isa, &s, nd, &mut win, &mut rc, &mut rk, w - 1, &idx);
            let Winners {
                best,
                minc,
                second,
                cm: wm,
                cp: wp,
                ..
            } = win;
            (cur, cm, s, best, minc, second, wm, wp, rc, rk)
        };
        let want = run(Isa::Scalar);
        for isa in Isa::available() {
            assert!(run(isa) == want, "{isa:?}");
        }
    }
}
