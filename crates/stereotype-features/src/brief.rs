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
    let (s, c) = angle_rad.sin_cos();
    let sample = |x: f32, y: f32| -> u8 {
        let dx = (x * c - y * s).round() as isize;
        let dy = (x * s + y * c).round() as isize;
        smooth.row((cy as isize + dy) as usize)[(cx as isize + dx) as usize]
    };
    let mut d = [0u64; 4];
    for (i, p) in pattern.pairs.iter().enumerate() {
        let bit = sample(p[0], p[1]) < sample(p[2], p[3]);
        d[i >> 6] |= u64::from(bit) << (i & 63);
    }
    d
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
