//! Operator kernels on flat f32 buffers (NHWC, batch 1), following the TFLite reference
//! kernels' semantics. Each kernel writes its whole output.

use super::Activation;
use super::gemm::{self, Epilogue, PackedB};
use super::loader::{Block, Broadcast, Geom, Op, OpKind};

/// Runs one operator, reading its inputs from `values` and replacing its output buffer.
pub(crate) fn execute(op: &Op, values: &mut [Vec<f32>], scratch: &mut Vec<f32>) {
    let y = op.output();
    let mut out = std::mem::take(&mut values[y]);
    let v = &*values;
    match op {
        Op::Block(b) => {
            let ep = Epilogue {
                residual: b.fused.residual.map(|t| &v[t][..]),
                res_act: b.fused.res_act,
                alpha: b.fused.alpha.map(|t| &v[t][..]),
            };
            block(b, &v[b.x], &ep, block_band(b), scratch, &mut out);
        }
        Op::Conv {
            x,
            w,
            g,
            act,
            fused,
            ..
        } => {
            let ep = Epilogue {
                residual: fused.residual.map(|t| &v[t][..]),
                res_act: fused.res_act,
                alpha: fused.alpha.map(|t| &v[t][..]),
            };
            conv(&v[*x], w, g, *act, &ep, scratch, &mut out);
        }
        Op::Depthwise {
            x,
            w,
            bias,
            mult,
            g,
            act,
            ..
        } => depthwise(&v[*x], w, bias, *mult, g, *act, &mut out),
        Op::FullyConnected {
            x, w, rows, act, ..
        } => gemm::gemm(&v[*x], w.k, *rows, w, *act, &mut out),
        Op::Binary {
            kind,
            a,
            b,
            bc,
            act,
            ..
        } => {
            let (lo, hi) = act.bounds();
            if *kind == OpKind::Add {
                binary(&v[*a], &v[*b], bc, &mut out, |p, q| (p + q).max(lo).min(hi));
            } else {
                binary(&v[*a], &v[*b], bc, &mut out, |p, q| (p * q).max(lo).min(hi));
            }
        }
        Op::Prelu { x, alpha, bc, .. } => binary(&v[*x], &v[*alpha], bc, &mut out, |p, a| {
            if p >= 0.0 { p } else { p * a }
        }),
        Op::Unary { kind, x, .. } => {
            let f: fn(f32) -> f32 = match kind {
                OpKind::Logistic => |p| 1.0 / (1.0 + (-p).exp()),
                OpKind::Relu => |p| p.max(0.0),
                OpKind::ReluN1To1 => |p| p.clamp(-1.0, 1.0),
                _ => |p| p.clamp(0.0, 6.0),
            };
            for (o, &p) in out.iter_mut().zip(&v[*x]) {
                *o = f(p);
            }
        }
        Op::Pool {
            kind, x, g, act, ..
        } => pool(&v[*x], *kind == OpKind::MaxPool2d, g, *act, &mut out),
        Op::Mean {
            x, dims, reduce, ..
        } => mean(&v[*x], *dims, *reduce, &mut out),
        Op::Pad {
            x,
            dims,
            before,
            out: od,
            ..
        } => pad(&v[*x], *dims, *before, *od, &mut out),
        Op::Reshape { x, .. } => out.copy_from_slice(&v[*x]),
        Op::Concat {
            xs,
            outer,
            inner,
            act,
            ..
        } => {
            let total: usize = inner.iter().sum();
            for o in 0..*outer {
                let mut at = o * total;
                for (&t, &n) in xs.iter().zip(inner) {
                    let src = &v[t][o * n..][..n];
                    for (d, &s) in out[at..at + n].iter_mut().zip(src) {
                        *d = act.apply(s);
                    }
                    at += n;
                }
            }
        }
        Op::Resize {
            x,
            ih,
            iw,
            c,
            oh,
            ow,
            align_corners,
            half_pixel,
            ..
        } => {
            resize_bilinear(
                &v[*x],
                (*ih, *iw, *c),
                (*oh, *ow),
                *align_corners,
                *half_pixel,
                &mut out,
            );
        }
    }
    values[y] = out;
}

/// `CONV_2D`: 1×1 stride-1 convolutions multiply the input directly; other convolutions whose
/// filter taps are contiguous along a row (no horizontal dilation) read their im2col matrix in
/// place from the input, zero-padded into `scratch` first when the window reaches past it
/// ([`gemm::ARows`]); the rest go through an explicit im2col (rows of `kh·kw·ic` values in the
/// filter's `(ky, kx, c)` order, zeros for padding).
fn conv(
    x: &[f32],
    w: &PackedB,
    g: &Geom,
    act: Activation,
    ep: &Epilogue<'_>,
    scratch: &mut Vec<f32>,
    out: &mut [f32],
) {
    let m = g.oh * g.ow;
    if m == 0 {
        return;
    }
    if g.kh == 1 && g.kw == 1 && g.sh == 1 && g.sw == 1 && g.pt == 0 && g.pl == 0 {
        gemm::gemm_ep(x, g.ic, m, w, act, ep, out);
        return;
    }
    if g.dw == 1 {
        // The input extent the windows read, padding included.
        let ph = (g.oh - 1) * g.sh + (g.kh - 1) * g.dh + 1;
        let pw = (g.ow - 1) * g.sw + g.kw;
        let (src, iw): (&[f32], usize) = if g.pt > 0 || g.pl > 0 || ph > g.ih || pw > g.iw {
            pad_window(x, g, (ph, pw), scratch);
            (scratch, pw)
        } else {
            (x, g.iw)
        };
        let rows = gemm::ARows {
            group: g.ow,
            group_step: g.sh * iw * g.ic,
            row_step: g.sw * g.ic,
            segs: g.kh,
            seg_len: g.kw * g.ic,
            seg_stride: g.dh * iw * g.ic,
        };
        gemm::gemm_rows(src, &rows, m, w, act, ep, out);
        return;
    }
    let k = g.kh * g.kw * g.ic;
    // im2col a band of output rows at a time, small enough to stay in L2 while the GEMM
    // reads it back (the whole 112×112×27 matrix of the first layer is 1.4 MB).
    let band = (IM2COL_BYTES / 4 / (k * g.ow).max(1)).clamp(1, g.oh.max(1));
    scratch.clear();
    scratch.resize(band * g.ow * k, 0.0);
    let mut oy0 = 0;
    while oy0 < g.oh {
        let oy1 = (oy0 + band).min(g.oh);
        for oy in oy0..oy1 {
            for ox in 0..g.ow {
                let row = &mut scratch[((oy - oy0) * g.ow + ox) * k..][..k];
                let ix0 = (ox * g.sw) as isize - g.pl as isize;
                let x_inside = ix0 >= 0 && ix0 as usize + (g.kw - 1) * g.dw < g.iw;
                for ky in 0..g.kh {
                    let iy = (oy * g.sh + ky * g.dh) as isize - g.pt as isize;
                    let dst = &mut row[ky * g.kw * g.ic..][..g.kw * g.ic];
                    if iy < 0 || iy as usize >= g.ih {
                        dst.fill(0.0);
                        continue;
                    }
                    if x_inside && g.dw == 1 {
                        // The kw taps of this filter row are contiguous in the input row.
                        dst.copy_from_slice(
                            &x[(iy as usize * g.iw + ix0 as usize) * g.ic..][..g.kw * g.ic],
                        );
                        continue;
                    }
                    for kx in 0..g.kw {
                        let ix = (ox * g.sw + kx * g.dw) as isize - g.pl as isize;
                        let dst = &mut row[(ky * g.kw + kx) * g.ic..][..g.ic];
                        if iy >= 0 && (iy as usize) < g.ih && ix >= 0 && (ix as usize) < g.iw {
                            dst.copy_from_slice(
                                &x[(iy as usize * g.iw + ix as usize) * g.ic..][..g.ic],
                            );
                        } else {
                            dst.fill(0.0);
                        }
                    }
                }
            }
        }
        let rows = (oy1 - oy0) * g.ow;
        let first = oy0 * g.ow * g.oc;
        let band_ep = Epilogue {
            residual: ep.residual.map(|r| r.get(first..).unwrap_or_default()),
            ..*ep
        };
        gemm::gemm_ep(
            scratch,
            k,
            rows,
            w,
            act,
            &band_ep,
            &mut out[first..][..rows * g.oc],
        );
        oy0 = oy1;
    }
}

/// Bytes of the depthwise input rows a [`Block`] band reads (expanded rows held in scratch):
/// with the band's depthwise output and the weights, well inside a 1 MiB L2.
const BAND_BYTES: usize = 256 * 1024;

/// Output rows per band of `b`: bands sized by [`band_rows`] where the map is large against
/// the weights, which every band reads again; otherwise one band (the 14×14 and 7×7 blocks of
/// the landmark models, whose 0.3–1.8 MB of weights outweigh their maps).
fn block_band(b: &Block) -> usize {
    let g = &b.dw;
    let expand = b.expand.as_ref().map_or(0, |e| e.w.k * e.w.n);
    let weights = (expand + b.project.w.k * b.project.w.n) * 4;
    if 4 * weights >= g.ih * g.iw * g.ic * 4 {
        g.oh.max(1)
    } else {
        band_rows(g, BAND_BYTES)
    }
}

/// Output rows per [`Block`] band: as many as keep the input rows their depthwise windows
/// read within `bytes` (at least one).
fn band_rows(g: &Geom, bytes: usize) -> usize {
    let fit = bytes / (g.iw * g.ic * 4).max(1);
    let span = (g.kh - 1) * g.dh + 1;
    (fit.saturating_sub(span) / g.sh + 1).clamp(1, g.oh.max(1))
}

/// Runs a fused [`Block`] by bands of `band` output rows: the expanding convolution makes the
/// depthwise input rows the band reads (keeping the rows it shares with the previous band),
/// the depthwise convolution makes the band's rows, and the projection writes them to `out`
/// through the epilogue. Per value the same kernels and order as the unfused chain.
fn block(
    b: &Block,
    x: &[f32],
    ep: &Epilogue<'_>,
    band: usize,
    scratch: &mut Vec<f32>,
    out: &mut [f32],
) {
    let g = &b.dw;
    let (row, n) = (g.iw * g.ic, b.project.w.n);
    let cin = b.expand.as_ref().map_or(g.ic, |e| e.w.k);
    let band = band.max(1);
    // Input rows `[a, z)` read by output rows `[oy0, oy1)` (the fuser checked that every
    // window starts inside the input or its top padding).
    let reads = |oy0: usize, oy1: usize| {
        let z = ((oy1 - 1) * g.sh + (g.kh - 1) * g.dh + 1)
            .saturating_sub(g.pt)
            .min(g.ih);
        ((oy0 * g.sh).saturating_sub(g.pt).min(z), z)
    };
    let most = (band - 1) * g.sh + (g.kh - 1) * g.dh + 1;
    let mid_len = if b.expand.is_some() {
        most.min(g.ih) * row
    } else {
        0
    };
    let dw_len = band.min(g.oh) * g.ow * g.oc;
    if g.oh == 0
        || x.len() < g.ih * g.iw * cin
        || out.len() < g.oh * g.ow * n
        || b.project.w.k != g.oc
    {
        debug_assert!(g.oh == 0, "block buffers shorter than the geometry");
        return;
    }
    if scratch.len() < mid_len + dw_len {
        scratch.resize(mid_len + dw_len, 0.0);
    }
    let (mid, dwo) = scratch.split_at_mut(mid_len);
    let mut held = (0, 0);
    let mut oy0 = 0;
    while oy0 < g.oh {
        let oy1 = (oy0 + band).min(g.oh);
        let (a, z) = reads(oy0, oy1);
        let src: &[f32] = match &b.expand {
            Some(e) => {
                // Rows of the previous band that this one reads again move to the front.
                let keep = if held.0 <= a && a < held.1 {
                    (held.1 - a).min(z - a)
                } else {
                    0
                };
                if keep > 0 {
                    let from = (a - held.0) * row;
                    mid.copy_within(from..from + keep * row, 0);
                }
                let fresh = z - a - keep;
                gemm::gemm_ep(
                    &x[(a + keep) * g.iw * cin..],
                    cin,
                    fresh * g.iw,
                    &e.w,
                    e.act,
                    &Epilogue::NONE,
                    &mut mid[keep * row..],
                );
                held = (a, z);
                &mid[..(z - a) * row]
            }
            None => &x[a * row..z * row],
        };
        // The band as a convolution of its own: rows `a..z` are its input, and the padding
        // above its first row is what remains of the top padding there.
        let gb = Geom {
            ih: z - a,
            oh: oy1 - oy0,
            pt: g.pt + a - oy0 * g.sh,
            ..*g
        };
        let m = (oy1 - oy0) * g.ow;
        depthwise(
            src,
            &b.dw_w,
            &b.dw_bias,
            1,
            &gb,
            b.dw_act,
            &mut dwo[..m * g.oc],
        );
        let first = oy0 * g.ow * n;
        let band_ep = Epilogue {
            residual: ep.residual.map(|r| r.get(first..).unwrap_or_default()),
            ..*ep
        };
        gemm::gemm_ep(
            &dwo[..m * g.oc],
            g.oc,
            m,
            &b.project.w,
            b.project.act,
            &band_ep,
            &mut out[first..][..m * n],
        );
        oy0 = oy1;
    }
}

/// Copies the input into `buf` as a `ph × pw` image with the convolution's padding (zeros):
/// input pixel `(iy, ix)` goes to `(pt + iy, pl + ix)`; input beyond the extent is left out.
fn pad_window(x: &[f32], g: &Geom, (ph, pw): (usize, usize), buf: &mut Vec<f32>) {
    let c = g.ic;
    buf.clear();
    buf.resize(ph * pw * c, 0.0);
    let cols = g.iw.min(pw.saturating_sub(g.pl));
    for iy in 0..g.ih.min(ph.saturating_sub(g.pt)) {
        buf[((g.pt + iy) * pw + g.pl) * c..][..cols * c]
            .copy_from_slice(&x[iy * g.iw * c..][..cols * c]);
    }
}

/// Bytes of im2col rows built per GEMM call.
const IM2COL_BYTES: usize = 192 * 1024;

/// Valid filter taps `[lo, hi)` along one axis for output `o` (no branch in the tap loop).
#[inline]
pub(crate) fn taps(o: usize, s: usize, d: usize, pad: usize, k: usize, n: usize) -> (usize, usize) {
    let start = (o * s) as isize - pad as isize;
    let mut lo = 0;
    while lo < k && start + ((lo * d) as isize) < 0 {
        lo += 1;
    }
    let mut hi = k;
    while hi > lo && start + ((hi - 1) * d) as isize >= n as isize {
        hi -= 1;
    }
    (lo, hi)
}

/// `DEPTHWISE_CONV_2D`, filter `[kh, kw, ic · mult]`, output channel `c · mult + m` reads input
/// channel `c`.
fn depthwise(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    mult: usize,
    g: &Geom,
    act: Activation,
    out: &mut [f32],
) {
    if mult == 1 {
        #[cfg(target_arch = "x86_64")]
        if super::cpu_has_avx2_fma() {
            // SAFETY: AVX2 and FMA were detected at run time (the kernel's only requirement).
            unsafe { super::depthwise::depthwise1_avx2(x, w, bias, g, act, out) };
            return;
        }
        depthwise1(x, w, bias, g, act, out);
        return;
    }
    let oc = g.oc;
    for oy in 0..g.oh {
        let (ylo, yhi) = taps(oy, g.sh, g.dh, g.pt, g.kh, g.ih);
        for ox in 0..g.ow {
            let (xlo, xhi) = taps(ox, g.sw, g.dw, g.pl, g.kw, g.iw);
            let o = &mut out[(oy * g.ow + ox) * oc..][..oc];
            o.copy_from_slice(bias);
            for ky in ylo..yhi {
                let iy = oy * g.sh + ky * g.dh - g.pt;
                for kx in xlo..xhi {
                    let ix = ox * g.sw + kx * g.dw - g.pl;
                    let xi = &x[(iy * g.iw + ix) * g.ic..][..g.ic];
                    let wk = &w[(ky * g.kw + kx) * oc..][..oc];
                    for (c, &xv) in xi.iter().enumerate() {
                        for mm in 0..mult {
                            o[c * mult + mm] += xv * wk[c * mult + mm];
                        }
                    }
                }
            }
            for v in o.iter_mut() {
                *v = act.apply(*v);
            }
        }
    }
}

/// The scalar depthwise kernel (multiplier 1), the oracle of the AVX2 one.
pub(crate) fn depthwise1(
    x: &[f32],
    w: &[f32],
    bias: &[f32],
    g: &Geom,
    act: Activation,
    out: &mut [f32],
) {
    let c = g.oc;
    let (lo, hi) = act.bounds();
    for oy in 0..g.oh {
        let (ylo, yhi) = taps(oy, g.sh, g.dh, g.pt, g.kh, g.ih);
        for ox in 0..g.ow {
            let (xlo, xhi) = taps(ox, g.sw, g.dw, g.pl, g.kw, g.iw);
            let o = &mut out[(oy * g.ow + ox) * c..][..c];
            o.copy_from_slice(bias);
            for ky in ylo..yhi {
                let iy = oy * g.sh + ky * g.dh - g.pt;
                for kx in xlo..xhi {
                    let ix = ox * g.sw + kx * g.dw - g.pl;
                    let xi = &x[(iy * g.iw + ix) * c..][..c];
                    let wk = &w[(ky * g.kw + kx) * c..][..c];
                    for ((ov, &xv), &wv) in o.iter_mut().zip(xi).zip(wk) {
                        *ov += xv * wv;
                    }
                }
            }
            for v in o.iter_mut() {
                *v = v.max(lo).min(hi);
            }
        }
    }
}

/// Elementwise `f(a, b)` with `b` broadcast as planned.
fn binary(a: &[f32], b: &[f32], bc: &Broadcast, out: &mut [f32], f: impl Fn(f32, f32) -> f32) {
    match bc {
        Broadcast::Same => {
            for ((o, &p), &q) in out.iter_mut().zip(a).zip(b) {
                *o = f(p, q);
            }
        }
        Broadcast::Period(n) => {
            for (oc, ac) in out.chunks_exact_mut(*n).zip(a.chunks_exact(*n)) {
                for ((o, &p), &q) in oc.iter_mut().zip(ac).zip(b) {
                    *o = f(p, q);
                }
            }
        }
        Broadcast::General { out: d, sa, sb } => {
            let mut i = 0;
            for i0 in 0..d[0] {
                for i1 in 0..d[1] {
                    for i2 in 0..d[2] {
                        for i3 in 0..d[3] {
                            let ia = i0 * sa[0] + i1 * sa[1] + i2 * sa[2] + i3 * sa[3];
                            let ib = i0 * sb[0] + i1 * sb[1] + i2 * sb[2] + i3 * sb[3];
                            out[i] = f(a[ia], b[ib]);
                            i += 1;
                        }
                    }
                }
            }
        }
    }
}

/// `MAX_POOL_2D` / `AVERAGE_POOL_2D`: padded cells are ignored (the average divides by the
/// number of valid cells, as TFLite's reference kernel does).
fn pool(x: &[f32], is_max: bool, g: &Geom, act: Activation, out: &mut [f32]) {
    let c = g.ic;
    for oy in 0..g.oh {
        let (ylo, yhi) = taps(oy, g.sh, 1, g.pt, g.kh, g.ih);
        for ox in 0..g.ow {
            let (xlo, xhi) = taps(ox, g.sw, 1, g.pl, g.kw, g.iw);
            let o = &mut out[(oy * g.ow + ox) * c..][..c];
            o.fill(if is_max { f32::NEG_INFINITY } else { 0.0 });
            for ky in ylo..yhi {
                let iy = oy * g.sh + ky - g.pt;
                for kx in xlo..xhi {
                    let ix = ox * g.sw + kx - g.pl;
                    let xi = &x[(iy * g.iw + ix) * c..][..c];
                    if is_max {
                        // TFLite's `std::max(o, x)`; a plain compare vectorises (`f32::max`
                        // handles NaN and does not).
                        for (ov, &xv) in o.iter_mut().zip(xi) {
                            *ov = if *ov < xv { xv } else { *ov };
                        }
                    } else {
                        for (ov, &xv) in o.iter_mut().zip(xi) {
                            *ov += xv;
                        }
                    }
                }
            }
            let n = ((yhi - ylo) * (xhi - xlo)).max(1) as f32;
            for v in o.iter_mut() {
                *v = act.apply(if is_max { *v } else { *v / n });
            }
        }
    }
}

/// `MEAN` over the flagged axes of a 4-D tensor, accumulated in f64 (exact enough that the
/// order of summation does not matter at f32 precision).
fn mean(x: &[f32], d: [usize; 4], reduce: [bool; 4], out: &mut [f32]) {
    let mut sums = vec![0.0f64; out.len()];
    let od: [usize; 4] = std::array::from_fn(|i| if reduce[i] { 1 } else { d[i] });
    let mut i = 0;
    for i0 in 0..d[0] {
        for i1 in 0..d[1] {
            for i2 in 0..d[2] {
                for i3 in 0..d[3] {
                    let idx = [i0, i1, i2, i3];
                    let mut o = 0;
                    for k in 0..4 {
                        o = o * od[k] + if reduce[k] { 0 } else { idx[k] };
                    }
                    sums[o] += f64::from(x[i]);
                    i += 1;
                }
            }
        }
    }
    let n: usize = (0..4).filter(|&k| reduce[k]).map(|k| d[k]).product();
    for (o, s) in out.iter_mut().zip(sums) {
        *o = (s / n.max(1) as f64) as f32;
    }
}

/// `PAD` with zeros.
fn pad(x: &[f32], d: [usize; 4], before: [usize; 4], od: [usize; 4], out: &mut [f32]) {
    out.fill(0.0);
    let row = d[3];
    for i0 in 0..d[0] {
        for i1 in 0..d[1] {
            for i2 in 0..d[2] {
                let src = &x[((i0 * d[1] + i1) * d[2] + i2) * row..][..row];
                let o = (((i0 + before[0]) * od[1] + i1 + before[1]) * od[2] + i2 + before[2])
                    * od[3]
                    + before[3];
                out[o..o + row].copy_from_slice(src);
            }
        }
    }
}

/// `RESIZE_BILINEAR` (TFLite reference: scale = in/out, or (in−1)/(out−1) with
/// `align_corners`; source = (dst + ½)·scale − ½ with `half_pixel_centers`, else dst·scale;
/// the low index is clamped at 0, the high one at size − 1).
fn resize_bilinear(
    x: &[f32],
    (ih, iw, c): (usize, usize, usize),
    (oh, ow): (usize, usize),
    align: bool,
    half: bool,
    out: &mut [f32],
) {
    let scale = |i: usize, o: usize| {
        if align && o > 1 {
            (i - 1) as f32 / (o - 1) as f32
        } else {
            i as f32 / o as f32
        }
    };
    let (sy, sx) = (scale(ih, oh), scale(iw, ow));
    let src = |d: usize, s: f32, n: usize| -> (usize, usize, f32) {
        let v = if half {
            (d as f32 + 0.5) * s - 0.5
        } else {
            d as f32 * s
        };
        let lo_f = v.floor();
        let lo = (lo_f.max(0.0) as usize).min(n - 1);
        let hi = (v.ceil().max(0.0) as usize).min(n - 1);
        (lo, hi, v - lo_f)
    };
    for oy in 0..oh {
        let (y0, y1, fy) = src(oy, sy, ih);
        for ox in 0..ow {
            let (x0, x1, fx) = src(ox, sx, iw);
            let o = &mut out[(oy * ow + ox) * c..][..c];
            let p00 = &x[(y0 * iw + x0) * c..][..c];
            let p01 = &x[(y0 * iw + x1) * c..][..c];
            let p10 = &x[(y1 * iw + x0) * c..][..c];
            let p11 = &x[(y1 * iw + x1) * c..][..c];
            for k in 0..c {
                o[k] = p00[k] * (1.0 - fy) * (1.0 - fx)
                    + p01[k] * (1.0 - fy) * fx
                    + p10[k] * fy * (1.0 - fx)
                    + p11[k] * fy * fx;
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The geometry of a `k`×`k` window, stride `s`, dilation `d`, `c` channels in and out,
    /// SAME (TFLite's padding split) or VALID.
    pub(crate) fn geom(
        ih: usize,
        iw: usize,
        c: usize,
        k: usize,
        s: usize,
        d: usize,
        same: bool,
    ) -> Geom {
        let ke = (k - 1) * d + 1;
        let axis = |i: usize| {
            if same {
                let o = i.div_ceil(s);
                (o, ((o - 1) * s + ke).saturating_sub(i) / 2)
            } else {
                ((i - ke) / s + 1, 0)
            }
        };
        let ((oh, pt), (ow, pl)) = (axis(ih), axis(iw));
        Geom {
            ih,
            iw,
            ic: c,
            oh,
            ow,
            oc: c,
            kh: k,
            kw: k,
            sh: s,
            sw: s,
            dh: d,
            dw: d,
            pt,
            pl,
        }
    }

    fn g(ih: usize, iw: usize, c: usize, k: usize, s: usize, same: bool) -> Geom {
        geom(ih, iw, c, k, s, 1, same)
    }

    /// A 3×3 SAME depthwise convolution of a one-channel ramp against a hand computation,
    /// including the zero padding at the borders; and the scalar kernel against the dispatcher.
    #[test]
    fn depthwise_same_padding() {
        let x: Vec<f32> = (0..16).map(|v| v as f32).collect();
        let w = [0.0, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 1.0, 0.0]; // a plus-shaped sum
        let geo = g(4, 4, 1, 3, 1, true);
        let mut out = vec![0.0; 16];
        depthwise(&x, &w, &[0.5], 1, &geo, Activation::None, &mut out);
        // corner (0,0): 0 + 1 + 4 + 0.5
        assert_eq!(out[0], 5.5);
        // centre (1,1) = 5: 1 + 4 + 5 + 6 + 9 + 0.5
        assert_eq!(out[5], 25.5);
    }

    /// The dispatched (AVX2+FMA where available) depthwise kernel against the scalar one: 45
    /// channels (a 32-block, an 8-block and a 5-channel tail) 5×5 stride 2 with padding, and
    /// the small maps of the hand models (5×5 on 7×7 and 14×14: border pixels in groups of 4
    /// channel blocks, interior pixel blocks of 8, 4, 2 and 1 with groups of 2 and 4 channel
    /// blocks and their remainders) beside a 28×28 map. FMA rounds once per tap instead of twice: |Δ| ≤ 25 taps ·
    /// 2⁻²⁴ · Σ|x·w|; the bound used is 25 · 1e-5 · (1 + |value|).
    #[test]
    fn depthwise_simd_matches_scalar() {
        for (ih, iw, c, k, s) in [
            (9, 11, 45, 5, 2),
            (7, 7, 72, 5, 1),
            (14, 14, 40, 5, 1),
            (13, 15, 24, 3, 1),
            (14, 14, 24, 5, 2),
            (28, 28, 16, 3, 1),
        ] {
            let geo = g(ih, iw, c, k, s, true);
            let x: Vec<f32> = (0..ih * iw * c)
                .map(|i| ((i * 7919 % 211) as f32 - 105.0) / 50.0)
                .collect();
            let w: Vec<f32> = (0..k * k * c)
                .map(|i| ((i * 104729 % 97) as f32 - 48.0) / 40.0)
                .collect();
            let bias: Vec<f32> = (0..c).map(|i| i as f32 * 0.01).collect();
            let n = geo.oh * geo.ow * c;
            let (mut a, mut b) = (vec![f32::NAN; n], vec![f32::NAN; n]);
            depthwise(&x, &w, &bias, 1, &geo, Activation::Relu6, &mut a);
            depthwise1(&x, &w, &bias, &geo, Activation::Relu6, &mut b);
            assert!(b.iter().any(|&v| v > 0.0 && v < 6.0));
            for (i, (p, q)) in a.iter().zip(&b).enumerate() {
                assert!(
                    (p - q).abs() <= 25.0 * 1e-5 * (1.0 + q.abs()),
                    "{ih}x{iw}x{c} k{k} s{s} at {i}: {p} vs {q}"
                );
            }
        }
    }

    /// `CONV_2D` through each of its paths (1×1 direct, the in-place im2col with and without
    /// zero padding, stride 2, vertical dilation, the explicit im2col for horizontal dilation,
    /// a strided 1×1) against a direct f64 convolution with TFLite's padding. Both GEMM kernels
    /// round each product once or twice in f32: |Δ| ≤ k · 2⁻²³ · Σ|x·w| with k ≤ 75 terms here,
    /// so the bound used is 1e-5 · (1 + Σ|x·w|).
    /// A fused [`Block`] against the unfused chain (1×1 expansion over the whole map, the
    /// depthwise convolution, the 1×1 projection with a residual, its clamp and slopes),
    /// bit for bit: the same kernels make every value in the same order, only by bands. Bands
    /// of 1, 2, 3 rows (row sharing between bands at stride 1 and 2, a last band shorter
    /// than the others), the size [`band_rows`] picks, and one band; with and without the
    /// expansion; 3×3 and 5×5, SAME and VALID, stride 1 and 2, odd sizes.
    #[test]
    fn blocks_match_the_unfused_chain() {
        use super::super::loader::{Fused, Pointwise};
        // (ih, iw, cin, cmid, cout, k, s, same)
        let cases = [
            (9, 11, 5, 24, 7, 3, 1, true),
            (10, 9, 4, 16, 8, 3, 2, true),
            (11, 12, 3, 40, 9, 5, 1, true),
            (13, 7, 6, 24, 5, 5, 2, true),
            (9, 10, 8, 17, 6, 3, 1, false),
            (12, 11, 3, 8, 16, 5, 2, false),
        ];
        let val = |i: usize, p: usize, q: usize| ((i * p % q) as f32 - (q / 2) as f32) / q as f32;
        for (n, &(ih, iw, cin, cmid, cout, k, s, same)) in cases.iter().enumerate() {
            let dg = geom(ih, iw, cmid, k, s, 1, same);
            let x: Vec<f32> = (0..ih * iw * cin)
                .map(|i| 2.0 * val(i + n, 7919, 211))
                .collect();
            let packed = |kk: usize, nn: usize, salt: usize| {
                let w: Vec<f32> = (0..kk * nn).map(|i| val(i + salt, 104_729, 97)).collect();
                let bias: Vec<f32> = (0..nn).map(|j| val(j + salt, 31, 17)).collect();
                PackedB::new(kk, nn, &bias, |a, b| w[a * nn + b])
            };
            let dw_w: Vec<f32> = (0..k * k * cmid).map(|i| val(i + n, 613, 89)).collect();
            let dw_bias: Vec<f32> = (0..cmid).map(|j| val(j, 13, 11)).collect();
            let m_out = dg.oh * dg.ow;
            let residual: Vec<f32> = (0..m_out * cout).map(|i| val(i, 211, 101)).collect();
            let alpha: Vec<f32> = (0..cout).map(|j| 0.1 + 0.05 * j as f32).collect();
            let ep = Epilogue {
                residual: Some(&residual),
                res_act: Activation::Relu6,
                alpha: Some(&alpha),
            };
            for expanded in [true, false] {
                let src = if expanded { &x[..] } else { &x[..0] };
                // The unfused chain.
                let mid: Vec<f32> = if expanded {
                    let mut mid = vec![f32::NAN; ih * iw * cmid];
                    let e = packed(cin, cmid, 1);
                    gemm::gemm(src, cin, ih * iw, &e, Activation::Relu6, &mut mid);
                    mid
                } else {
                    (0..ih * iw * cmid).map(|i| val(i + n, 7919, 211)).collect()
                };
                let mut dwo = vec![f32::NAN; m_out * cmid];
                depthwise(&mid, &dw_w, &dw_bias, 1, &dg, Activation::Relu, &mut dwo);
                let p = packed(cmid, cout, 2);
                let mut want = vec![f32::NAN; m_out * cout];
                gemm::gemm_ep(&dwo, cmid, m_out, &p, Activation::None, &ep, &mut want);
                let b = Block {
                    x: 0,
                    y: 1,
                    expand: expanded.then(|| Pointwise {
                        w: packed(cin, cmid, 1),
                        act: Activation::Relu6,
                    }),
                    dw_w: dw_w.clone(),
                    dw_bias: dw_bias.clone(),
                    dw: dg,
                    dw_act: Activation::Relu,
                    project: Pointwise {
                        w: p,
                        act: Activation::None,
                    },
                    fused: Fused {
                        residual: None,
                        res_act: Activation::None,
                        alpha: None,
                    },
                };
                let input = if expanded { &x[..] } else { &mid[..] };
                for band in [1, 2, 3, band_rows(&dg, 4 * iw * cmid * 4), dg.oh] {
                    let mut scratch = Vec::new();
                    let mut got = vec![f32::NAN; m_out * cout];
                    block(&b, input, &ep, band, &mut scratch, &mut got);
                    let bad = got
                        .iter()
                        .zip(&want)
                        .position(|(g, w)| g.to_bits() != w.to_bits());
                    if let Some(i) = bad {
                        panic!(
                            "case {n} expanded={expanded} band {band}: value {i} (pixel {}, \
                             channel {}) {} vs {}",
                            i / cout,
                            i % cout,
                            got[i],
                            want[i]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn conv_paths_match_direct() {
        // (ih, iw, ic, oc, k, s, dh, dw, same)
        let cases = [
            (9, 11, 3, 24, 3, 2, 1, 1, true),
            (10, 10, 3, 32, 5, 2, 1, 1, true),
            (8, 9, 5, 13, 3, 1, 1, 1, false),
            (12, 7, 4, 9, 3, 1, 2, 1, true),
            (9, 9, 3, 8, 3, 1, 2, 2, true),
            (7, 8, 6, 17, 1, 2, 1, 1, true),
            (6, 5, 7, 40, 1, 1, 1, 1, true),
        ];
        for (n, &(ih, iw, ic, oc, k, s, dh, dw, same)) in cases.iter().enumerate() {
            let base = geom(ih, iw, ic, k, s, dh.max(dw), same);
            let ke = |d: usize| (k - 1) * d + 1;
            let axis = |i: usize, d: usize| {
                if same {
                    let o = i.div_ceil(s);
                    (o, ((o - 1) * s + ke(d)).saturating_sub(i) / 2)
                } else {
                    ((i - ke(d)) / s + 1, 0)
                }
            };
            let ((oh, pt), (ow, pl)) = (axis(ih, dh), axis(iw, dw));
            let geo = Geom {
                oc,
                oh,
                ow,
                pt,
                pl,
                dh,
                dw,
                ..base
            };
            let x: Vec<f32> = (0..ih * iw * ic)
                .map(|i| (((i + n) * 7919 % 211) as f32 - 105.0) / 50.0)
                .collect();
            let kk = k * k * ic;
            let wt: Vec<f32> = (0..oc * kk)
                .map(|i| (((i + n) * 104729 % 97) as f32 - 48.0) / 40.0)
                .collect();
            let bias: Vec<f32> = (0..oc).map(|j| j as f32 * 0.03 - 0.2).collect();
            let packed = PackedB::new(kk, oc, &bias, |t, j| wt[j * kk + t]);
            let mut out = vec![f32::NAN; oh * ow * oc + 3];
            let mut scratch = Vec::new();
            conv(
                &x,
                &packed,
                &geo,
                Activation::None,
                &Epilogue::NONE,
                &mut scratch,
                &mut out[..oh * ow * oc],
            );
            assert!(
                out[oh * ow * oc..].iter().all(|v| v.is_nan()),
                "case {n}: overrun"
            );
            for oy in 0..oh {
                for ox in 0..ow {
                    for j in 0..oc {
                        let (mut sum, mut mag) = (bias[j] as f64, 0.0f64);
                        for ky in 0..k {
                            for kx in 0..k {
                                let iy = (oy * s + ky * dh) as isize - pt as isize;
                                let ix = (ox * s + kx * dw) as isize - pl as isize;
                                if iy < 0 || ix < 0 || iy as usize >= ih || ix as usize >= iw {
                                    continue;
                                }
                                for c in 0..ic {
                                    let xv = x[(iy as usize * iw + ix as usize) * ic + c] as f64;
                                    let wv = wt[j * kk + (ky * k + kx) * ic + c] as f64;
                                    sum += xv * wv;
                                    mag += (xv * wv).abs();
                                }
                            }
                        }
                        let got = out[(oy * ow + ox) * oc + j] as f64;
                        assert!(
                            (got - sum).abs() <= 1e-5 * (1.0 + mag),
                            "case {n} ({oy},{ox},{j}): {got} vs {sum}"
                        );
                    }
                }
            }
        }
    }

    /// Max pool 2×2 stride 2 and a SAME pool on an odd size (the last window is cut).
    #[test]
    fn pools() {
        let x: Vec<f32> = (0..9).map(|v| v as f32).collect();
        let geo = g(3, 3, 1, 2, 2, true);
        assert_eq!((geo.oh, geo.pt), (2, 0));
        let mut out = vec![0.0; 4];
        pool(&x, true, &geo, Activation::None, &mut out);
        assert_eq!(out, [4.0, 5.0, 7.0, 8.0]);
        pool(&x, false, &geo, Activation::None, &mut out);
        assert_eq!(out, [2.0, 3.5, 6.5, 8.0]);
    }

    /// 2×2 → 4×4 bilinear with and without half-pixel centres (values worked out by hand from
    /// the TFLite formulas).
    #[test]
    fn resize_bilinear_formulas() {
        let x = [0.0, 1.0, 2.0, 3.0];
        let mut out = vec![0.0; 16];
        resize_bilinear(&x, (2, 2, 1), (4, 4), false, false, &mut out);
        // row 0: src x = 0, 0.5, 1, 1.5 → 0, 0.5, 1, 1 (clamped)
        assert_eq!(&out[..4], &[0.0, 0.5, 1.0, 1.0]);
        resize_bilinear(&x, (2, 2, 1), (4, 4), false, true, &mut out);
        // half pixel: src x = -0.25, 0.25, 0.75, 1.25 → lo clamps to 0 with frac from floor
        assert_eq!(&out[..4], &[0.0, 0.25, 0.75, 1.0]);
    }

    #[test]
    fn mean_and_pad() {
        let x: Vec<f32> = (0..12).map(|v| v as f32).collect(); // [1, 2, 3, 2]
        let mut out = vec![0.0; 2];
        mean(&x, [1, 2, 3, 2], [false, true, true, false], &mut out);
        assert_eq!(out, [5.0, 6.0]);
        let mut p = vec![0.0; 2 * 3 * 4];
        pad(&x, [1, 2, 3, 2], [0, 0, 0, 1], [1, 2, 3, 4], &mut p);
        assert_eq!(&p[..8], &[0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 3.0, 0.0]);
    }
}
