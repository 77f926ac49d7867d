//! BRIEF binary descriptors (Calonder et al. 2010) with our own deterministic test pattern, and
//! the steered variant ORB uses (Rublee et al. 2011).
//!
//! The pattern is 256 point pairs drawn i.i.d. from an isotropic Gaussian of σ = S/5 around the
//! keypoint (BRIEF's "G II" sampling, the best of the paper's five), S = 31 the patch size, with
//! points rejected outside the disc of radius 15 so that any rotation keeps them inside the
//! patch. The generator is a SplitMix64 stream with a fixed seed and Box–Muller, so the pattern
//! is identical on every platform and does not depend on any crate's RNG. We do not use
//! OpenCV's learned table. Each test compares the smoothed intensities at the two points:
//! bit `i` (bit `i % 64` of word `i / 64`) is `I(a_i) < I(b_i)`.

use stereotype_core::ImageView;

/// A 256-bit binary descriptor as four little-endian words (bit `i` = test `i`).
pub type Descriptor = [u64; 4];

/// Number of tests in the pattern.
pub const N_TESTS: usize = 256;
/// Radius (px) the pattern points stay within, for any rotation.
pub const PATTERN_RADIUS: f32 = 15.0;
/// Seed of the pattern stream ("BRIEF256" in ASCII).
const PATTERN_SEED: u64 = 0x4252_4945_4632_3536;

/// A test pattern: point pairs `(ax, ay, bx, by)` relative to the keypoint, pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct Pattern {
    /// The `N_TESTS` pairs.
    pub pairs: Vec<[f32; 4]>,
}

struct SplitMix64(u64);
impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in (0, 1].
    fn unit(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64
    }
}

impl Pattern {
    /// The default pattern: Gaussian σ = 31/5, inside radius 15, rounded to whole pixels (the
    /// unrotated pattern then samples pixel centres exactly, as BRIEF does).
    #[must_use]
    pub fn gaussian() -> Self {
        Self::gaussian_with(PATTERN_SEED, 31.0 / 5.0, PATTERN_RADIUS)
    }

    /// A Gaussian pattern from `seed` with standard deviation `sigma` within `radius`.
    #[must_use]
    pub fn gaussian_with(seed: u64, sigma: f64, radius: f32) -> Self {
        let mut rng = SplitMix64(seed);
        let mut point = || loop {
            let (u1, u2) = (rng.unit(), rng.unit());
            let m = (-2.0 * u1.ln()).sqrt() * sigma;
            let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
            let (x, y) = ((m * c).round() as f32, (m * s).round() as f32);
            if x * x + y * y <= radius * radius {
                return (x, y);
            }
        };
        let mut pairs = Vec::with_capacity(N_TESTS);
        while pairs.len() < N_TESTS {
            let (ax, ay) = point();
            let (bx, by) = point();
            if (ax, ay) != (bx, by) {
                pairs.push([ax, ay, bx, by]);
            }
        }
        Self { pairs }
    }
}

/// The pattern in structure-of-arrays form, for the AVX2 kernel (8 tests per vector). Only a
/// pattern of exactly [`N_TESTS`] pairs has one.
#[derive(Clone, Debug)]
pub(crate) struct PatternSoa {
    ax: [f32; N_TESTS],
    ay: [f32; N_TESTS],
    bx: [f32; N_TESTS],
    by: [f32; N_TESTS],
}

impl PatternSoa {
    /// The transposed `pattern`, or `None` when it does not have [`N_TESTS`] pairs or has a
    /// coordinate beyond ±2²⁰ (the kernel's i32 rounding then cannot overflow).
    pub(crate) fn new(pattern: &Pattern) -> Option<Box<Self>> {
        let small = |v: f32| v.abs() <= (1u32 << 20) as f32;
        if pattern.pairs.len() != N_TESTS || !pattern.pairs.iter().flatten().all(|&v| small(v)) {
            return None;
        }
        let mut s = Box::new(Self {
            ax: [0.0; N_TESTS],
            ay: [0.0; N_TESTS],
            bx: [0.0; N_TESTS],
            by: [0.0; N_TESTS],
        });
        for (i, p) in pattern.pairs.iter().enumerate() {
            (s.ax[i], s.ay[i], s.bx[i], s.by[i]) = (p[0], p[1], p[2], p[3]);
        }
        Some(s)
    }
}

/// The descriptor at integer centre `(cx, cy)` of the smoothed image, with the pattern rotated by
/// `angle_rad` (0 for plain BRIEF). The caller guarantees a margin of `PATTERN_RADIUS + 1` px.
///
/// Runs the AVX2 kernel when the CPU has it and `soa` (the transposed `pattern`) is given, else
/// the scalar reference; both give the same bits (tested below).
pub(crate) fn describe_at(
    smooth: &ImageView<'_, u8>,
    pattern: &Pattern,
    soa: Option<&PatternSoa>,
    cx: usize,
    cy: usize,
    angle_rad: f32,
) -> Descriptor {
    #[cfg(target_arch = "x86_64")]
    if let Some(soa) = soa
        && crate::have_avx2()
    {
        // SAFETY: AVX2 support was probed at runtime (have_avx2).
        if let Some(d) = unsafe { describe_at_avx2(smooth, soa, cx, cy, angle_rad) } {
            return d;
        }
    }
    let _ = soa;
    describe_at_scalar(smooth, pattern, cx, cy, angle_rad)
}

/// Side of the square neighbourhood the kernels copy (`2·PATCH_RADIUS + 1`).
const PATCH: usize = 2 * PATCH_RADIUS + 1;

/// Copies the `PATCH × PATCH` neighbourhood of `(cx, cy)` into `patch` (row-major, stride
/// `PATCH`); the bytes after `PATCH²` are left as they are.
#[inline(always)]
fn copy_patch(smooth: &ImageView<'_, u8>, cx: usize, cy: usize, patch: &mut [u8]) {
    const R: usize = PATCH_RADIUS;
    for (j, dst) in patch[..PATCH * PATCH].chunks_exact_mut(PATCH).enumerate() {
        let row = smooth.row(cy + j - R);
        let src: &[u8; PATCH] = row[cx - R..cx - R + PATCH]
            .try_into()
            .unwrap_or(&[0; PATCH]);
        dst.copy_from_slice(src);
    }
}

/// Scalar reference of [`describe_at`].
pub(crate) fn describe_at_scalar(
    smooth: &ImageView<'_, u8>,
    pattern: &Pattern,
    cx: usize,
    cy: usize,
    angle_rad: f32,
) -> Descriptor {
    // Copy the (2·16 + 1)² neighbourhood once, then index it flat: a rotated pattern point
    // stays within radius 15 (rotation keeps the norm, rounding cannot pass 15).
    const R: usize = PATCH_RADIUS;
    const P: usize = PATCH;
    let (s, c) = angle_rad.sin_cos();
    let mut patch = [0u8; P * P];
    copy_patch(smooth, cx, cy, &mut patch);
    // Direct sampling, for a caller's pattern wider than the default.
    let direct = |x: f32, y: f32| -> u8 {
        let dx = round_half_away(x * c - y * s);
        let dy = round_half_away(x * s + y * c);
        smooth.row((cy as isize + dy) as usize)[(cx as isize + dx) as usize]
    };
    let mut d = [0u64; 4];
    // 32 tests at a time: first the patch indices of both points (a branch-free loop), then
    // the comparisons.
    for (ci, chunk) in pattern.pairs.chunks(32).enumerate() {
        let mut ia = [0u32; 32];
        let mut ib = [0u32; 32];
        let mut inside = true;
        for (j, p) in chunk.iter().enumerate() {
            let r = R as isize;
            let ax = round_half_away(p[0] * c - p[1] * s) + r;
            let ay = round_half_away(p[0] * s + p[1] * c) + r;
            let bx = round_half_away(p[2] * c - p[3] * s) + r;
            let by = round_half_away(p[2] * s + p[3] * c) + r;
            inside &=
                (ax as usize) < P && (ay as usize) < P && (bx as usize) < P && (by as usize) < P;
            ia[j] = (ay * P as isize + ax) as u32;
            ib[j] = (by * P as isize + bx) as u32;
        }
        for (j, p) in chunk.iter().enumerate() {
            let i = ci * 32 + j;
            let bit = if inside {
                patch[ia[j] as usize] < patch[ib[j] as usize]
            } else {
                direct(p[0], p[1]) < direct(p[2], p[3])
            };
            d[i >> 6] |= u64::from(bit) << (i & 63);
        }
    }
    d
}

/// AVX2 kernel of [`describe_at`]: 8 tests per step. The rotated coordinates are computed with
/// the same f32 operations as the scalar code (a multiply each, then one add or subtract; no
/// fused multiply-add) and rounded half away from zero exactly as [`round_half_away`], so the
/// sampled pixels, and the bits, are the scalar ones. Returns `None` (the caller then runs the
/// scalar code) when a rotated point falls outside the copied patch, which the default pattern
/// never does.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn describe_at_avx2(
    smooth: &ImageView<'_, u8>,
    soa: &PatternSoa,
    cx: usize,
    cy: usize,
    angle_rad: f32,
) -> Option<Descriptor> {
    use std::arch::x86_64::*;
    const P: usize = PATCH;
    let (s, c) = angle_rad.sin_cos();
    let mut patch = [0u8; P * P];
    copy_patch(smooth, cx, cy, &mut patch);
    let vs = _mm256_set1_ps(s);
    let vc = _mm256_set1_ps(c);
    let r = _mm256_set1_epi32(PATCH_RADIUS as i32);
    let pv = _mm256_set1_epi32(P as i32);
    let lo = _mm256_set1_epi32(-1);
    let hi = _mm256_set1_epi32(P as i32);
    // round_half_away on 8 lanes: truncate, then add trunc(2·f) of the exact remainder
    // f = v − trunc(v) ∈ (−1, 1): doubling is exact, and trunc(2f) is 1 iff f ≥ ½, −1 iff
    // f ≤ −½, else 0, the scalar's step.
    let round = |v: __m256| {
        let t = _mm256_cvttps_epi32(v);
        let f = _mm256_sub_ps(v, _mm256_cvtepi32_ps(t));
        _mm256_add_epi32(t, _mm256_cvttps_epi32(_mm256_add_ps(f, f)))
    };
    // Patch index of the rotated points (x, y), and the lanes outside the patch.
    let index = |x: __m256, y: __m256| {
        let ix = _mm256_add_epi32(
            round(_mm256_sub_ps(_mm256_mul_ps(x, vc), _mm256_mul_ps(y, vs))),
            r,
        );
        let iy = _mm256_add_epi32(
            round(_mm256_add_ps(_mm256_mul_ps(x, vs), _mm256_mul_ps(y, vc))),
            r,
        );
        let inside = _mm256_and_si256(
            _mm256_and_si256(_mm256_cmpgt_epi32(ix, lo), _mm256_cmpgt_epi32(hi, ix)),
            _mm256_and_si256(_mm256_cmpgt_epi32(iy, lo), _mm256_cmpgt_epi32(hi, iy)),
        );
        (_mm256_add_epi32(_mm256_mullo_epi32(iy, pv), ix), inside)
    };
    // Pass 1: the patch indices of all points, 8 tests per step.
    let mut ia = [0u16; N_TESTS];
    let mut ib = [0u16; N_TESTS];
    let mut inside = _mm256_set1_epi32(-1);
    for g in 0..N_TESTS / 8 {
        let o = 8 * g;
        // SAFETY: o + 8 <= N_TESTS, the length of every coordinate and index array; the
        // 16-byte stores write ia[o .. o + 8] and ib[o .. o + 8].
        unsafe {
            let (va, in_a) = index(
                _mm256_loadu_ps(soa.ax.as_ptr().add(o)),
                _mm256_loadu_ps(soa.ay.as_ptr().add(o)),
            );
            let (vb, in_b) = index(
                _mm256_loadu_ps(soa.bx.as_ptr().add(o)),
                _mm256_loadu_ps(soa.by.as_ptr().add(o)),
            );
            inside = _mm256_and_si256(inside, _mm256_and_si256(in_a, in_b));
            // Indices of inside lanes are < P² < 2¹⁵: packing to u16 keeps them (the others
            // are never used).
            let pack = |v: __m256i| {
                _mm_packus_epi32(_mm256_castsi256_si128(v), _mm256_extracti128_si256::<1>(v))
            };
            _mm_storeu_si128(ia.as_mut_ptr().add(o) as *mut __m128i, pack(va));
            _mm_storeu_si128(ib.as_mut_ptr().add(o) as *mut __m128i, pack(vb));
        }
    }
    if _mm256_movemask_epi8(inside) != -1 {
        return None;
    }
    // Pass 2: the comparisons (every index is inside the patch; indexing stays checked).
    let mut d = [0u64; 4];
    for (w, (a8, b8)) in d
        .iter_mut()
        .zip(ia.chunks_exact(64).zip(ib.chunks_exact(64)))
    {
        let mut word = 0u64;
        for (j, (&a, &b)) in a8.iter().zip(b8).enumerate() {
            word |= u64::from(patch[usize::from(a)] < patch[usize::from(b)]) << j;
        }
        *w = word;
    }
    Some(d)
}

/// Half-width of the neighbourhood [`describe_at`] copies (`PATTERN_RADIUS + 1`).
pub(crate) const PATCH_RADIUS: usize = 16;

/// `v.round() as isize` (half away from zero) without the libm call `f32::round` becomes on
/// x86-64 without SSE4.1: truncate, then step by one when the exact remainder `v − trunc(v)`
/// reaches ±½. Exact for |v| < 2³¹ (the remainder of an f32 and its truncation is
/// representable); pattern coordinates are within ±16.
#[inline]
pub(crate) fn round_half_away(v: f32) -> isize {
    let t = v as i32;
    let f = v - t as f32;
    // Branch free: the comparisons are unpredictable for steered patterns.
    (t + i32::from(f >= 0.5) - i32::from(f <= -0.5)) as isize
}

/// Whether `(x, y)` is far enough from the border of a `w × h` image to be described.
pub(crate) fn describable(x: f32, y: f32, w: usize, h: usize) -> bool {
    let m = PATTERN_RADIUS + 1.0;
    x >= m && y >= m && x + m < w as f32 && y + m < h as f32
}

/// Plain (unsteered) BRIEF on keypoints of the full-resolution image: smooths with the 7×7
/// Gaussian (σ = 2) and describes every keypoint far enough from the border. Returns the kept
/// keypoints with their descriptors (keypoints too near the border are dropped).
#[must_use]
pub fn brief(
    img: &ImageView<'_, u8>,
    keypoints: &[crate::KeyPoint],
    pattern: &Pattern,
) -> (Vec<crate::KeyPoint>, Vec<Descriptor>) {
    let smooth = crate::imgops::gaussian7(img);
    let soa = PatternSoa::new(pattern);
    let (w, h) = (img.width(), img.height());
    let mut kps = Vec::new();
    let mut desc = Vec::new();
    for k in keypoints {
        let (x, y) = (k.x.round(), k.y.round());
        if describable(x, y, w, h) {
            kps.push(*k);
            desc.push(describe_at(
                &smooth.view(),
                pattern,
                soa.as_deref(),
                x as usize,
                y as usize,
                0.0,
            ));
        }
    }
    (kps, desc)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pattern is deterministic, inside its disc and has balanced, mostly distinct tests.
    #[test]
    fn pattern_is_deterministic_and_in_disc() {
        let p = Pattern::gaussian();
        assert_eq!(p, Pattern::gaussian());
        assert_eq!(p.pairs.len(), N_TESTS);
        for q in &p.pairs {
            assert!(q[0].hypot(q[1]) <= PATTERN_RADIUS && q[2].hypot(q[3]) <= PATTERN_RADIUS);
        }
        // Gaussian σ = 6.2: the mean squared radius of points is ≈ 2σ² (less after clipping).
        let ms: f32 = p
            .pairs
            .iter()
            .map(|q| q[0] * q[0] + q[1] * q[1])
            .sum::<f32>()
            / 256.0;
        assert!((40.0..90.0).contains(&ms), "{ms}");
    }

    /// [`round_half_away`] equals `f32::round` on every f32 in ±20 at a 2⁻¹⁰ grid and on the
    /// neighbours of each half-integer (where a naive `floor(v + 0.5)` fails).
    #[test]
    fn fast_round_is_exact() {
        let mut vals = Vec::new();
        for i in -20 * 1024..=20 * 1024 {
            vals.push(i as f32 / 1024.0);
        }
        for h in -40..=40 {
            let v = h as f32 * 0.5;
            vals.extend([v, v.next_up(), v.next_down()]);
        }
        vals.extend([0.499_999_97f32, -0.499_999_97]);
        for v in vals {
            assert_eq!(round_half_away(v), v.round() as isize, "{v}");
        }
    }

    /// The patch-indexed [`describe_at`] equals direct sampling of the image (the definition)
    /// at many angles, including the exact half-integer cases of 30° multiples.
    #[test]
    fn describe_at_equals_direct_sampling() {
        let img = stereotype_testkit::textured_gray(60, 60, 9);
        let p = Pattern::gaussian();
        let soa = PatternSoa::new(&p);
        assert!(soa.is_some());
        for k in 0..720 {
            let angle = (k as f32) * std::f32::consts::PI / 360.0;
            let (s, c) = angle.sin_cos();
            let sample = |x: f32, y: f32| -> u8 {
                let dx = (x * c - y * s).round() as isize;
                let dy = (x * s + y * c).round() as isize;
                img.row((30 + dy) as usize)[(29 + dx) as usize]
            };
            let mut want = [0u64; 4];
            for (i, q) in p.pairs.iter().enumerate() {
                let bit = sample(q[0], q[1]) < sample(q[2], q[3]);
                want[i >> 6] |= u64::from(bit) << (i & 63);
            }
            assert_eq!(
                describe_at_scalar(&img.view(), &p, 29, 30, angle),
                want,
                "angle {angle}"
            );
            assert_eq!(
                describe_at(&img.view(), &p, soa.as_deref(), 29, 30, angle),
                want,
                "angle {angle} (dispatched)"
            );
        }
    }

    /// Rotating the image by 90° and the pattern by 90° gives the same descriptor.
    #[test]
    fn steering_by_90_degrees_commutes_with_image_rotation() {
        let img = stereotype_testkit::textured_gray(41, 41, 3);
        // rot(x, y) = img(y, 40 - x): the image turned by +90° about the centre (20, 20).
        let rot =
            stereotype_core::Image::<u8>::from_fn(41, 41, |x, y| *img.get(y, 40 - x).unwrap_or(&0));
        let p = Pattern::gaussian();
        let a = describe_at_scalar(&img.view(), &p, 20, 20, 0.0);
        let b = describe_at_scalar(&rot.view(), &p, 20, 20, std::f32::consts::FRAC_PI_2);
        let dist: u32 = a.iter().zip(&b).map(|(x, y)| (x ^ y).count_ones()).sum();
        assert_eq!(dist, 0);
    }

    /// The AVX2 kernel equals the scalar reference bit for bit at many angles (continuous,
    /// and the multiples of 7.5° where rotated points land on exact half-integers), on
    /// texture and saturated images; a wide pattern makes it decline (`None`).
    #[test]
    fn avx2_describe_matches_scalar() {
        #[cfg(target_arch = "x86_64")]
        {
            if !std::is_x86_feature_detected!("avx2") {
                return;
            }
            let tex = stereotype_testkit::textured_gray(70, 64, 21);
            let checker = stereotype_core::Image::<u8>::from_fn(70, 64, |x, y| {
                if (x / 2 + y / 3) % 2 == 0 { 255 } else { 0 }
            });
            let pats = [
                Pattern::gaussian(),
                Pattern::gaussian_with(7, 31.0 / 5.0, PATTERN_RADIUS),
            ];
            for p in &pats {
                let soa = PatternSoa::new(p).expect("256 pairs");
                for img in [&tex, &checker] {
                    for k in 0..2000 {
                        let angle = if k % 2 == 0 {
                            (k as f32) * 0.003_141_6 - 3.2
                        } else {
                            (k as f32) * std::f32::consts::PI / 24.0
                        };
                        let (cx, cy) = (17 + k % 37, 17 + (k / 37) % 30);
                        let want = describe_at_scalar(&img.view(), p, cx, cy, angle);
                        // SAFETY: AVX2 was detected above.
                        let got = unsafe { describe_at_avx2(&img.view(), &soa, cx, cy, angle) };
                        assert_eq!(got, Some(want), "angle {angle} at ({cx}, {cy})");
                    }
                }
            }
            // Points at radius 20 leave the 33 × 33 patch: the kernel declines.
            let wide = Pattern {
                pairs: vec![[20.0, 0.0, 0.0, 1.0]; N_TESTS],
            };
            let soa = PatternSoa::new(&wide).expect("256 pairs");
            // SAFETY: AVX2 was detected above.
            let got = unsafe { describe_at_avx2(&tex.view(), &soa, 32, 32, 0.3) };
            assert_eq!(got, None);
            assert_eq!(
                describe_at(&tex.view(), &wide, Some(&soa), 32, 32, 0.3),
                describe_at_scalar(&tex.view(), &wide, 32, 32, 0.3)
            );
        }
    }
}
