//! Data augmentation on our own affine warp: geometric (rotation, shift, shear, zoom, horizontal
//! flip with the hand swapped, fill mode "nearest") and photometric (brightness, contrast, noise,
//! blur), seeded.
//!
//! The geometric part follows Keras' `ImageDataGenerator` ranges (the original design's
//! augmentation), with one difference written down: `shear` is a shear *factor* (`x' = x + k·y`),
//! not an angle in degrees; `0.2` is about 11.3°.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stereotype_core::{Image, ImageView};

use crate::LearnError;
use crate::patch::{Patch, Sample, mirrored_finger};

/// A 2D affine map `p ↦ A·p + t`, stored row-major as `[a00, a01, t0, a10, a11, t1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Affine2 {
    /// Row-major 2×3 matrix.
    pub m: [f64; 6],
}

impl Affine2 {
    /// The identity.
    #[must_use]
    pub fn identity() -> Self {
        Self {
            m: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        }
    }

    /// A translation by `(tx, ty)`.
    #[must_use]
    pub fn translation(tx: f64, ty: f64) -> Self {
        Self {
            m: [1.0, 0.0, tx, 0.0, 1.0, ty],
        }
    }

    /// A linear map (no translation) `[[a, b], [c, d]]`.
    #[must_use]
    pub fn linear(a: f64, b: f64, c: f64, d: f64) -> Self {
        Self {
            m: [a, b, 0.0, c, d, 0.0],
        }
    }

    /// Rotation by `deg` degrees, counter-clockwise on screen (y down), about the origin.
    #[must_use]
    pub fn rotation_deg(deg: f64) -> Self {
        let (s, c) = deg.to_radians().sin_cos();
        // y points down, so a visually counter-clockwise turn is a clockwise one in (x, y).
        Self::linear(c, s, -s, c)
    }

    /// `self ∘ other`: first `other`, then `self`.
    #[must_use]
    pub fn then_after(&self, other: &Affine2) -> Self {
        let a = &self.m;
        let b = &other.m;
        Self {
            m: [
                a[0] * b[0] + a[1] * b[3],
                a[0] * b[1] + a[1] * b[4],
                a[0] * b[2] + a[1] * b[5] + a[2],
                a[3] * b[0] + a[4] * b[3],
                a[3] * b[1] + a[4] * b[4],
                a[3] * b[2] + a[4] * b[5] + a[5],
            ],
        }
    }

    /// Applies the map to a point.
    #[must_use]
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let m = &self.m;
        (m[0] * x + m[1] * y + m[2], m[3] * x + m[4] * y + m[5])
    }

    /// The inverse map, `None` when singular.
    #[must_use]
    pub fn inverse(&self) -> Option<Self> {
        let m = &self.m;
        let det = m[0] * m[4] - m[1] * m[3];
        if det.abs() < 1e-12 || !det.is_finite() {
            return None;
        }
        let (a, b, c, d) = (m[4] / det, -m[1] / det, -m[3] / det, m[0] / det);
        Some(Self {
            m: [a, b, -(a * m[2] + b * m[5]), c, d, -(c * m[2] + d * m[5])],
        })
    }
}

/// Warps `src` into a new `width`×`height` image so that `dst(A·p) = src(p)` for the forward map
/// `src_to_dst`: each destination pixel samples the source bilinearly at `A⁻¹·q`, and positions
/// outside the source take the nearest edge pixel (Keras `fill_mode="nearest"`, OpenCV
/// `BORDER_REPLICATE`).
///
/// # Errors
/// `src_to_dst` is singular, or `src` is empty.
pub fn warp_affine(
    src: &ImageView<'_, u8>,
    src_to_dst: &Affine2,
    width: usize,
    height: usize,
) -> Result<Image<u8>, LearnError> {
    let inv = src_to_dst.inverse().ok_or(LearnError::InvalidParam {
        name: "affine map",
        got: format!("{:?}", src_to_dst.m),
        expected: "an invertible map",
    })?;
    if src.width() == 0 || src.height() == 0 {
        return Err(LearnError::InvalidParam {
            name: "source image",
            got: format!("{}x{}", src.width(), src.height()),
            expected: "a non-empty image",
        });
    }
    let (sw, sh) = (src.width() as f64, src.height() as f64);
    let mut out = Image::<u8>::new(width, height);
    for y in 0..height {
        let row = out.row_mut(y);
        for (x, o) in row.iter_mut().enumerate() {
            let (sx, sy) = inv.apply(x as f64, y as f64);
            let sx = sx.clamp(0.0, sw - 1.0);
            let sy = sy.clamp(0.0, sh - 1.0);
            let (x0, y0) = (sx.floor() as usize, sy.floor() as usize);
            let (x1, y1) = (
                (x0 + 1).min(src.width() - 1),
                (y0 + 1).min(src.height() - 1),
            );
            let (fx, fy) = (sx - x0 as f64, sy - y0 as f64);
            let (r0, r1) = (src.row(y0), src.row(y1));
            let top = f64::from(r0[x0]) * (1.0 - fx) + f64::from(r0[x1]) * fx;
            let bot = f64::from(r1[x0]) * (1.0 - fx) + f64::from(r1[x1]) * fx;
            *o = (top * (1.0 - fy) + bot * fy).round().clamp(0.0, 255.0) as u8;
        }
    }
    Ok(out)
}

/// Ranges of the random augmentation (each drawn uniformly per sample).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AugmentParams {
    /// Rotation range, degrees: angle in `[-r, r]`.
    pub rotation_deg: f64,
    /// Horizontal shift as a fraction of the width: `[-s, s]·w`.
    pub width_shift: f64,
    /// Vertical shift as a fraction of the height.
    pub height_shift: f64,
    /// Shear factor range: `k` in `[-s, s]`, `x' = x + k·y`.
    pub shear: f64,
    /// Zoom range: scale in `[1 − z, 1 + z]`.
    pub zoom: f64,
    /// Mirror horizontally with probability ½ (the hand label is swapped).
    pub horizontal_flip: bool,
    /// Brightness offset range, grey levels: `[-b, b]`.
    pub brightness: f64,
    /// Contrast range: gain in `[1 − c, 1 + c]` about the patch mean.
    pub contrast: f64,
    /// Largest standard deviation of added Gaussian noise, grey levels (σ in `[0, n]`).
    pub noise_sigma: f64,
    /// Probability of a 3×3 binomial blur.
    pub blur_probability: f64,
}

impl Default for AugmentParams {
    /// The original design's ranges (Keras `ImageDataGenerator(rotation_range=20,
    /// width_shift_range=0.2, height_shift_range=0.2, shear_range=0.2, zoom_range=0.2,
    /// horizontal_flip=True, fill_mode="nearest")`), plus photometric ranges of our own.
    fn default() -> Self {
        Self {
            rotation_deg: 20.0,
            width_shift: 0.2,
            height_shift: 0.2,
            shear: 0.2,
            zoom: 0.2,
            horizontal_flip: true,
            brightness: 25.0,
            contrast: 0.2,
            noise_sigma: 4.0,
            blur_probability: 0.3,
        }
    }
}

impl AugmentParams {
    /// Milder geometry for the press verifier: rotation ±10°, shift ±5 %, shear 0.05, zoom
    /// ±10 %, flip; photometric brightness ±20, contrast ±15 %, noise σ ≤ 3, blur p 0.2.
    /// The verifier's patch is centred on the fingertip it judges: the default ±20 % shift
    /// (±13 px of a 64 px patch, about a finger's width) often centres a neighbour instead, and
    /// on the built-in scenarios it trained to 0.73 validation accuracy against 0.81 without
    /// augmentation (`docs/bench/2026-12-13-learn.md`).
    #[must_use]
    pub fn mild() -> Self {
        Self {
            rotation_deg: 10.0,
            width_shift: 0.05,
            height_shift: 0.05,
            shear: 0.05,
            zoom: 0.1,
            horizontal_flip: true,
            brightness: 20.0,
            contrast: 0.15,
            noise_sigma: 3.0,
            blur_probability: 0.2,
        }
    }

    /// No augmentation at all.
    #[must_use]
    pub fn none() -> Self {
        Self {
            rotation_deg: 0.0,
            width_shift: 0.0,
            height_shift: 0.0,
            shear: 0.0,
            zoom: 0.0,
            horizontal_flip: false,
            brightness: 0.0,
            contrast: 0.0,
            noise_sigma: 0.0,
            blur_probability: 0.0,
        }
    }

    /// Checks every range.
    ///
    /// # Errors
    /// A range is negative, not finite, or too large to keep the map invertible.
    pub fn validate(&self) -> Result<(), LearnError> {
        let checks: [(&'static str, f64, f64, &'static str); 9] = [
            ("rotation_deg", self.rotation_deg, 180.0, "0..=180 degrees"),
            ("width_shift", self.width_shift, 1.0, "0..=1 (fraction)"),
            ("height_shift", self.height_shift, 1.0, "0..=1 (fraction)"),
            ("shear", self.shear, 1.0, "0..=1 (shear factor)"),
            ("zoom", self.zoom, 0.9, "0..=0.9"),
            ("brightness", self.brightness, 255.0, "0..=255 grey levels"),
            ("contrast", self.contrast, 0.9, "0..=0.9"),
            ("noise_sigma", self.noise_sigma, 64.0, "0..=64 grey levels"),
            (
                "blur_probability",
                self.blur_probability,
                1.0,
                "a probability 0..=1",
            ),
        ];
        for (name, v, max, expected) in checks {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(LearnError::InvalidParam {
                    name,
                    got: v.to_string(),
                    expected,
                });
            }
        }
        Ok(())
    }
}

/// The geometric part of one draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeometricDraw {
    /// Rotation, degrees.
    pub rotation_deg: f64,
    /// Shift, px.
    pub shift: (f64, f64),
    /// Shear factor.
    pub shear: f64,
    /// Zoom (content scale).
    pub zoom: f64,
    /// Mirrored horizontally.
    pub flip: bool,
}

impl GeometricDraw {
    /// The forward (source → destination) map of this draw for a `size`×`size` patch: about the
    /// patch centre `c`, `q = c + shift + F·R·Sh·Z·(p − c)`.
    #[must_use]
    pub fn affine(&self, size: usize) -> Affine2 {
        let c = (size as f64 - 1.0) / 2.0;
        let to_c = Affine2::translation(-c, -c);
        let zoom = Affine2::linear(self.zoom, 0.0, 0.0, self.zoom);
        let shear = Affine2::linear(1.0, self.shear, 0.0, 1.0);
        let rot = Affine2::rotation_deg(self.rotation_deg);
        let flip = if self.flip {
            Affine2::linear(-1.0, 0.0, 0.0, 1.0)
        } else {
            Affine2::identity()
        };
        let back = Affine2::translation(c + self.shift.0, c + self.shift.1);
        back.then_after(
            &flip.then_after(&rot.then_after(&shear.then_after(&zoom.then_after(&to_c)))),
        )
    }
}

/// A seeded random augmenter.
#[derive(Clone, Debug)]
pub struct Augmenter {
    params: AugmentParams,
    rng: ChaCha8Rng,
}

fn sym(rng: &mut ChaCha8Rng, r: f64) -> f64 {
    if r > 0.0 {
        rng.random_range(-r..=r)
    } else {
        0.0
    }
}

impl Augmenter {
    /// An augmenter with validated ranges and a seed.
    ///
    /// # Errors
    /// As [`AugmentParams::validate`].
    pub fn new(params: AugmentParams, seed: u64) -> Result<Self, LearnError> {
        params.validate()?;
        Ok(Self {
            params,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The ranges.
    #[must_use]
    pub fn params(&self) -> &AugmentParams {
        &self.params
    }

    /// Draws the geometric part for a `size`×`size` patch.
    pub fn draw_geometry(&mut self, size: usize) -> GeometricDraw {
        let p = self.params;
        let rng = &mut self.rng;
        GeometricDraw {
            rotation_deg: sym(rng, p.rotation_deg),
            shift: (
                sym(rng, p.width_shift) * size as f64,
                sym(rng, p.height_shift) * size as f64,
            ),
            shear: sym(rng, p.shear),
            zoom: 1.0 + sym(rng, p.zoom),
            flip: p.horizontal_flip && rng.random_bool(0.5),
        }
    }

    /// One augmented copy of `sample`: the same warp on both channels, photometric changes on the
    /// grey channel only, and a flip swaps the hand and the finger's `L`/`R`.
    ///
    /// # Errors
    /// The patch is not square with both channels the same size.
    pub fn augment(&mut self, sample: &Sample) -> Result<Sample, LearnError> {
        let size = sample.patch.size();
        if !sample.patch.is_square(size) || size == 0 {
            return Err(LearnError::PatchSize {
                index: 0,
                got: format!(
                    "{}x{} / {}x{}",
                    sample.patch.grey.width(),
                    sample.patch.grey.height(),
                    sample.patch.height.width(),
                    sample.patch.height.height()
                ),
                expected: "square channels of one size".into(),
            });
        }
        let g = self.draw_geometry(size);
        let a = g.affine(size);
        let mut grey = warp_affine(&sample.patch.grey.view(), &a, size, size)?;
        let height = warp_affine(&sample.patch.height.view(), &a, size, size)?;
        self.photometric(&mut grey);
        let (hand, finger) = if g.flip {
            (sample.hand.mirrored(), mirrored_finger(&sample.finger))
        } else {
            (sample.hand, sample.finger.clone())
        };
        Ok(Sample {
            patch: Patch { grey, height },
            label: sample.label,
            hand,
            finger,
        })
    }

    /// Brightness, contrast, Gaussian noise and blur, in place.
    pub fn photometric(&mut self, img: &mut Image<u8>) {
        let p = self.params;
        let bright = sym(&mut self.rng, p.brightness);
        let gain = 1.0 + sym(&mut self.rng, p.contrast);
        let sigma = if p.noise_sigma > 0.0 {
            self.rng.random_range(0.0..=p.noise_sigma)
        } else {
            0.0
        };
        let blur = p.blur_probability > 0.0 && self.rng.random_bool(p.blur_probability);
        if blur {
            blur3(img);
        }
        let n = (img.width() * img.height()).max(1) as f64;
        let mean = img.rows().flatten().map(|&v| f64::from(v)).sum::<f64>() / n;
        for y in 0..img.height() {
            for v in img.row_mut(y) {
                let mut f = mean + (f64::from(*v) - mean) * gain + bright;
                if sigma > 0.0 {
                    f += sigma * gaussian(&mut self.rng);
                }
                *v = f.round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// A standard normal draw (Box–Muller).
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// 3×3 binomial blur ([1 2 1]/4 in x then y), replicated border.
fn blur3(img: &mut Image<u8>) {
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 {
        return;
    }
    let src: Vec<u16> = img.rows().flatten().map(|&v| u16::from(v)).collect();
    let mut tmp = vec![0u16; w * h];
    for y in 0..h {
        let r = &src[y * w..(y + 1) * w];
        for x in 0..w {
            let l = r[x.saturating_sub(1)];
            let c = r[x];
            let rr = r[(x + 1).min(w - 1)];
            tmp[y * w + x] = l + 2 * c + rr;
        }
    }
    for y in 0..h {
        let up = &tmp[y.saturating_sub(1) * w..][..w];
        let mid = &tmp[y * w..][..w];
        let dn = &tmp[(y + 1).min(h - 1) * w..][..w];
        for (x, v) in img.row_mut(y).iter_mut().enumerate() {
            *v = ((up[x] + 2 * mid[x] + dn[x] + 8) / 16) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    //! Geometry against the analytic map: a single bright pixel at `p` must move to `A·p` (its
    //! intensity-weighted centroid lands within 0.05 px, the bilinear splat of one pixel being
    //! symmetric about the true position); the inverse composes to the identity to 1e-12; a flip
    //! swaps the hand and finger; the same seed gives the same output and another seed differs.
    use super::*;
    use crate::patch::{Hand, PressLabel};

    fn centroid(img: &Image<u8>) -> (f64, f64) {
        let (mut sx, mut sy, mut s) = (0.0, 0.0, 0.0);
        for y in 0..img.height() {
            for (x, &v) in img.row(y).iter().enumerate() {
                let v = f64::from(v);
                sx += v * x as f64;
                sy += v * y as f64;
                s += v;
            }
        }
        (sx / s, sy / s)
    }

    #[test]
    fn warped_dot_lands_where_the_affine_says() {
        let mut src = Image::<u8>::new(64, 64);
        // A 3×3 blob centred at (20, 25) (a single pixel would be split by bilinear sampling).
        for dy in 0..3 {
            for dx in 0..3 {
                *src.get_mut(19 + dx, 24 + dy).unwrap() = 200;
            }
        }
        let g = GeometricDraw {
            rotation_deg: 17.0,
            shift: (3.5, -2.0),
            shear: 0.15,
            zoom: 1.1,
            flip: false,
        };
        let a = g.affine(64);
        let out = warp_affine(&src.view(), &a, 64, 64).unwrap();
        let (ex, ey) = a.apply(20.0, 25.0);
        let (cx, cy) = centroid(&out);
        assert!(
            (cx - ex).abs() < 0.05 && (cy - ey).abs() < 0.05,
            "{cx},{cy} vs {ex},{ey}"
        );
        let id = a.then_after(&a.inverse().unwrap());
        for (v, e) in id.m.iter().zip(Affine2::identity().m) {
            assert!((v - e).abs() < 1e-12);
        }
    }

    #[test]
    fn rotation_is_counter_clockwise_on_screen() {
        // +90° maps a point right of the centre to above it (y decreases on screen).
        let a = GeometricDraw {
            rotation_deg: 90.0,
            shift: (0.0, 0.0),
            shear: 0.0,
            zoom: 1.0,
            flip: false,
        }
        .affine(65);
        let (x, y) = a.apply(42.0, 32.0);
        assert!(
            (x - 32.0).abs() < 1e-9 && (y - 22.0).abs() < 1e-9,
            "{x},{y}"
        );
    }

    #[test]
    fn flip_mirrors_and_swaps_hand() {
        let mut s = Sample {
            patch: Patch::blank(16),
            label: PressLabel::Press,
            hand: Hand::Left,
            finger: "L3".into(),
        };
        *s.patch.grey.get_mut(2, 5).unwrap() = 255;
        let params = AugmentParams {
            horizontal_flip: true,
            ..AugmentParams::none()
        };
        let mut aug = Augmenter::new(params, 7).unwrap();
        let mut flipped = 0;
        for _ in 0..40 {
            let o = aug.augment(&s).unwrap();
            assert_eq!(o.label, PressLabel::Press);
            if o.hand == Hand::Right {
                flipped += 1;
                assert_eq!(o.finger, "R3");
                // x = 2 mirrors to 15 − 2 = 13 about the centre 7.5.
                assert_eq!(*o.patch.grey.get(13, 5).unwrap(), 255);
                assert_eq!(*o.patch.grey.get(2, 5).unwrap(), 128);
            } else {
                assert_eq!(o.finger, "L3");
                assert_eq!(o.patch, s.patch);
            }
        }
        // 40 fair coin flips: P(outside 8..=32) < 1e-4.
        assert!((8..=32).contains(&flipped), "{flipped}");
    }

    #[test]
    fn fill_nearest_replicates_the_edge() {
        let src = Image::from_fn(8, 8, |x, _| (x * 30) as u8);
        let out = warp_affine(&src.view(), &Affine2::translation(3.0, 0.0), 8, 8).unwrap();
        // Columns 0..3 sample x < 0 → the edge value 0; column 5 samples x = 2.
        assert_eq!(out.row(4)[..3], [0, 0, 0]);
        assert_eq!(out.row(4)[5], 60);
    }

    #[test]
    fn seeded_and_valid() {
        let s = Sample {
            patch: Patch {
                grey: Image::from_fn(32, 32, |x, y| ((x * 7 + y * 3) % 256) as u8),
                height: Image::from_fn(32, 32, |x, _| (100 + x) as u8),
            },
            label: PressLabel::Hover,
            hand: Hand::Right,
            finger: "R2".into(),
        };
        let run = |seed| {
            let mut a = Augmenter::new(AugmentParams::default(), seed).unwrap();
            (0..3).map(|_| a.augment(&s).unwrap()).collect::<Vec<_>>()
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1), run(2));
        let bad = AugmentParams {
            zoom: -0.1,
            ..AugmentParams::default()
        };
        assert!(matches!(
            Augmenter::new(bad, 0),
            Err(LearnError::InvalidParam { name: "zoom", .. })
        ));
    }
}
