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

/// The descriptor at integer centre `(cx, cy)` of the smoothed image, with the pattern rotated by
/// `angle_rad` (0 for plain BRIEF). The caller guarantees a margin of `PATTERN_RADIUS + 1` px.
pub(crate) fn describe_at(
    smooth: &ImageView<'_, u8>,
    pattern: &Pattern,
    cx: usize,
    cy: usize,
    angle_rad: f32,
) -> Descriptor {
    // Copy the (2·16 + 1)² neighbourhood once, then index it flat: a rotated pattern point
    // stays within radius 15 (rotation keeps the norm, rounding cannot pass 15).
    const R: usize = PATCH_RADIUS;
    const P: usize = 2 * R + 1;
    let (s, c) = angle_rad.sin_cos();
    let mut patch = [0u8; P * P];
    for (j, dst) in patch.chunks_exact_mut(P).enumerate() {
        let row = smooth.row(cy + j - R);
        dst.copy_from_slice(&row[cx - R..=cx + R]);
    }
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

/// Half-width of the neighbourhood [`describe_at`] copies (`PATTERN_RADIUS + 1`).
const PATCH_RADIUS: usize = 16;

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
                describe_at(&img.view(), &p, 29, 30, angle),
                want,
                "angle {angle}"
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
        let a = describe_at(&img.view(), &p, 20, 20, 0.0);
        let b = describe_at(&rot.view(), &p, 20, 20, std::f32::consts::FRAC_PI_2);
        let dist: u32 = a.iter().zip(&b).map(|(x, y)| (x ^ y).count_ones()).sum();
        assert_eq!(dist, 0);
    }
}
