//! Sub-pixel correspondences under a homography, and the homography refitted on them.
//!
//! Feature points are located to about a pixel at their pyramid level (several pixels in the
//! full image for coarse levels), and a homography fitted to them extrapolates that error to the
//! image corners. Given a homography `H` that is already right to a pixel or two, each
//! correspondence `(a, b)` is refined by *direct alignment*: a `(2r+1)²` patch around `a` in
//! image A is compared (normalised cross-correlation) with image B sampled at `H(a + δ) + t`
//! for every patch offset `δ`, over translations `t` on a grid within `search_px` of `b − H(a)`'s
//! start at zero; the best `t` is refined by a parabola through its neighbours in x and in y,
//! and `b' = H(a) + t`. Because the patch is warped by `H` itself, perspective foreshortening
//! does not bias the peak. A correspondence whose best correlation is below `min_ncc` (no
//! texture, an occlusion, a repetitive pattern matched to the wrong copy) is dropped.
//!
//! [`refine_homography_subpixel`] alternates: refine the correspondences, refit `H` by
//! Levenberg–Marquardt ([`crate::homography::refine`]) on those within `keep_px` of the
//! refit, for `rounds` rounds.
//!
//! ```
//! use nalgebra::{Matrix3, Point2};
//! use stereotype_core::Image;
//! use stereotype_geom::homography_subpixel::{SubpixelParams, refine_homography_subpixel};
//! // A smooth texture and the same texture shifted by (2.3, -1.4) px.
//! let f = |x: f64, y: f64| 128.0 + 60.0 * (x * 0.21).sin() * (y * 0.17).cos() + 40.0 * ((x + y) * 0.09).sin();
//! let a = Image::from_fn(160, 120, |x, y| f(x as f64, y as f64) as u8);
//! let b = Image::from_fn(160, 120, |x, y| f(x as f64 - 2.3, y as f64 + 1.4) as u8);
//! let src: Vec<Point2<f64>> = (0..20).map(|i| Point2::new(30.0 + 5.0 * i as f64, 40.0 + 2.0 * i as f64)).collect();
//! let dst: Vec<Point2<f64>> = src.iter().map(|p| Point2::new(p.x + 2.0, p.y - 1.0)).collect();
//! let h0 = Matrix3::new(1.0, 0.0, 2.0, 0.0, 1.0, -1.0, 0.0, 0.0, 1.0); // off by (0.3, -0.4)
//! let r = refine_homography_subpixel(&a.view(), &b.view(), &h0, &src, &dst, &SubpixelParams::default())?;
//! assert!((r.h[(0, 2)] / r.h[(2, 2)] - 2.3).abs() < 0.1 && (r.h[(1, 2)] / r.h[(2, 2)] + 1.4).abs() < 0.1);
//! # Ok::<(), stereotype_geom::GeomError>(())
//! ```

use nalgebra::{Matrix3, Point2};
use stereotype_core::ImageView;

use crate::GeomError;
use crate::homography::{refine, transfer};
use crate::lm::LmParams;

/// Settings of [`refine_correspondences`] and [`refine_homography_subpixel`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubpixelParams {
    /// Patch half-size `r` (the patch is `(2r+1)²` pixels of image A). Default 10: large
    /// enough to hold texture at every ORB level, small enough that the scene is planar over it.
    pub half_window: usize,
    /// Largest translation searched around the homography's prediction (px). Default 3.
    pub search_px: f64,
    /// Grid step of that search (px); the peak is then refined by a parabola. Default 0.5.
    pub step_px: f64,
    /// Lowest normalised cross-correlation kept. Default 0.8.
    pub min_ncc: f64,
    /// Refined correspondences farther than this from the refitted homography are dropped
    /// (px). Default 1.
    pub keep_px: f64,
    /// Rounds of refine-and-refit. Default 3.
    pub rounds: usize,
}

impl Default for SubpixelParams {
    fn default() -> Self {
        Self {
            half_window: 10,
            search_px: 3.0,
            step_px: 0.5,
            min_ncc: 0.8,
            keep_px: 1.0,
            rounds: 3,
        }
    }
}

impl SubpixelParams {
    /// Checks every field.
    ///
    /// # Errors
    /// [`GeomError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), GeomError> {
        let bad = |field, reason: String| Err(GeomError::InvalidParam { field, reason });
        if !(1..=64).contains(&self.half_window) {
            return bad(
                "half_window",
                format!("{}: expected 1..=64", self.half_window),
            );
        }
        if !(self.step_px > 0.0 && self.step_px.is_finite()) {
            return bad("step_px", format!("{}: expected > 0", self.step_px));
        }
        if !(self.search_px >= self.step_px && self.search_px <= 50.0) {
            return bad(
                "search_px",
                format!("{}: expected step_px ≤ value ≤ 50", self.search_px),
            );
        }
        if !(self.min_ncc >= -1.0 && self.min_ncc <= 1.0) {
            return bad("min_ncc", format!("{}: expected -1..=1", self.min_ncc));
        }
        if !(self.keep_px > 0.0 && self.keep_px.is_finite()) {
            return bad("keep_px", format!("{}: expected > 0", self.keep_px));
        }
        if self.rounds == 0 {
            return bad("rounds", "0: expected at least 1".into());
        }
        Ok(())
    }
}

/// Bilinear sample of `img` at `(x, y)`; `None` outside the pixel-centre hull.
fn bilinear(img: &ImageView<'_, u8>, x: f64, y: f64) -> Option<f64> {
    if !(x >= 0.0 && y >= 0.0 && x < img.width() as f64 - 1.0 && y < img.height() as f64 - 1.0) {
        return None;
    }
    let (x0, y0) = (x as usize, y as usize);
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let (r0, r1) = (img.row(y0), img.row(y0 + 1));
    let top = f64::from(r0[x0]) * (1.0 - fx) + f64::from(r0[x0 + 1]) * fx;
    let bottom = f64::from(r1[x0]) * (1.0 - fx) + f64::from(r1[x0 + 1]) * fx;
    Some(top * (1.0 - fy) + bottom * fy)
}

/// One correspondence's patch in A and where `h` sends its pixels in B.
struct Patch {
    values: Vec<f64>,
    mean: f64,
    norm: f64,
    mapped: Vec<Point2<f64>>,
}

impl Patch {
    fn new(a: &ImageView<'_, u8>, h: &Matrix3<f64>, p: &Point2<f64>, r: usize) -> Option<Self> {
        let r = r as i64;
        let n = ((2 * r + 1) * (2 * r + 1)) as usize;
        let (mut values, mut mapped) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for j in -r..=r {
            for i in -r..=r {
                let q = Point2::new(p.x + i as f64, p.y + j as f64);
                values.push(bilinear(a, q.x, q.y)?);
                mapped.push(transfer(h, &q)?);
            }
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let norm = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>();
        (norm > 1e-6).then_some(Self {
            values,
            mean,
            norm,
            mapped,
        })
    }

    /// Normalised cross-correlation with B shifted by `t`.
    fn ncc(&self, b: &ImageView<'_, u8>, t: (f64, f64), scratch: &mut Vec<f64>) -> Option<f64> {
        scratch.clear();
        for q in &self.mapped {
            scratch.push(bilinear(b, q.x + t.0, q.y + t.1)?);
        }
        let mb = scratch.iter().sum::<f64>() / scratch.len() as f64;
        let (mut ab, mut bb) = (0.0, 0.0);
        for (va, vb) in self.values.iter().zip(scratch.iter()) {
            ab += (va - self.mean) * (vb - mb);
            bb += (vb - mb) * (vb - mb);
        }
        (bb > 1e-6).then(|| ab / (self.norm * bb).sqrt())
    }
}

/// The sub-pixel position in B of each `src` point of A under `h`, searched around `dst`
/// (see the module docs); `None` where the patch leaves an image, has no texture, or its best
/// correlation is below `min_ncc`.
///
/// # Errors
/// Invalid params; `src` and `dst` of different lengths.
pub fn refine_correspondences(
    a: &ImageView<'_, u8>,
    b: &ImageView<'_, u8>,
    h: &Matrix3<f64>,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    params: &SubpixelParams,
) -> Result<Vec<Option<Point2<f64>>>, GeomError> {
    params.validate()?;
    if src.len() != dst.len() {
        return Err(GeomError::LengthMismatch {
            what: "refine_correspondences",
            a: src.len(),
            b: dst.len(),
        });
    }
    let steps = (params.search_px / params.step_px).floor() as i64;
    let s = params.step_px;
    let mut scratch = Vec::new();
    let out = src
        .iter()
        .zip(dst)
        .map(|(pa, pb)| {
            let patch = Patch::new(a, h, pa, params.half_window)?;
            let hp = transfer(h, pa)?;
            // Start the search at the matched point when it is within reach, else at H(a).
            let start = pb - hp;
            let start = if start.norm() <= params.search_px {
                (start.x, start.y)
            } else {
                (0.0, 0.0)
            };
            let mut best = (f64::NEG_INFINITY, start);
            for jy in -steps..=steps {
                for jx in -steps..=steps {
                    let t = (start.0 + jx as f64 * s, start.1 + jy as f64 * s);
                    if let Some(c) = patch.ncc(b, t, &mut scratch)
                        && c > best.0
                    {
                        best = (c, t);
                    }
                }
            }
            let (c0, t) = best;
            if c0 < params.min_ncc {
                return None;
            }
            let mut vertex = |dx: f64, dy: f64| -> Option<f64> {
                let m = patch.ncc(b, (t.0 - dx * s, t.1 - dy * s), &mut scratch)?;
                let p = patch.ncc(b, (t.0 + dx * s, t.1 + dy * s), &mut scratch)?;
                let den = m - 2.0 * c0 + p;
                Some(if den < 0.0 {
                    (0.5 * (m - p) / den).clamp(-0.5, 0.5) * s
                } else {
                    0.0
                })
            };
            let ox = vertex(1.0, 0.0)?;
            let oy = vertex(0.0, 1.0)?;
            Some(Point2::new(hp.x + t.0 + ox, hp.y + t.1 + oy))
        })
        .collect();
    Ok(out)
}

/// The result of [`refine_homography_subpixel`].
#[derive(Clone, Debug, PartialEq)]
pub struct SubpixelHomography {
    /// The refitted homography (B ~ H·A).
    pub h: Matrix3<f64>,
    /// Indices of the correspondences kept in the last round.
    pub kept: Vec<usize>,
    /// Their refined positions in B (same order as `kept`).
    pub refined: Vec<Point2<f64>>,
    /// RMS transfer error of the kept correspondences under `h` (px).
    pub rms_px: f64,
}

/// Refines correspondences to sub-pixel and refits the homography on them (see the module
/// docs).
///
/// # Errors
/// Invalid params or lengths; fewer than four correspondences survive a round
/// ([`GeomError::TooFewPoints`]); the refit fails.
pub fn refine_homography_subpixel(
    a: &ImageView<'_, u8>,
    b: &ImageView<'_, u8>,
    h0: &Matrix3<f64>,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    params: &SubpixelParams,
) -> Result<SubpixelHomography, GeomError> {
    let mut h = *h0;
    let mut last = None;
    for _ in 0..params.rounds {
        let refined = refine_correspondences(a, b, &h, src, dst, params)?;
        let (mut idx, mut s, mut d): (Vec<usize>, Vec<Point2<f64>>, Vec<Point2<f64>>) =
            (Vec::new(), Vec::new(), Vec::new());
        for (i, q) in refined.iter().enumerate() {
            if let Some(q) = q {
                idx.push(i);
                s.push(src[i]);
                d.push(*q);
            }
        }
        // Refit, drop what the refit does not explain, refit again on the rest.
        for _ in 0..3 {
            if s.len() < 4 {
                return Err(GeomError::TooFewPoints {
                    what: "refine_homography_subpixel",
                    needed: 4,
                    got: s.len(),
                });
            }
            let hr = refine(&h, &s, &d, &LmParams::default())?;
            let keep: Vec<bool> = s
                .iter()
                .zip(&d)
                .map(|(p, q)| transfer(&hr, p).is_some_and(|m| (m - q).norm() <= params.keep_px))
                .collect();
            h = hr;
            if keep.iter().all(|k| *k) {
                break;
            }
            let mut k = keep.iter();
            idx.retain(|_| *k.next().unwrap_or(&false));
            let mut k = keep.iter();
            s.retain(|_| *k.next().unwrap_or(&false));
            let mut k = keep.iter();
            d.retain(|_| *k.next().unwrap_or(&false));
        }
        last = Some((idx, s, d));
    }
    let (kept, s, refined) = last.unwrap_or_default();
    if s.len() < 4 {
        return Err(GeomError::TooFewPoints {
            what: "refine_homography_subpixel",
            needed: 4,
            got: s.len(),
        });
    }
    let h = refine(&h, &s, &refined, &LmParams::default())?;
    let rms_px = crate::homography::rms_transfer_error(&h, &s, &refined);
    Ok(SubpixelHomography {
        h,
        kept,
        refined,
        rms_px,
    })
}

#[cfg(test)]
mod tests {
    //! Ground truth: image B is rendered from the same continuous texture as A through a known
    //! perspective homography (no interpolation error), so the refined correspondences must
    //! land on `H_true(a)` to a small fraction of a pixel. Tolerances: correspondences start up
    //! to 1.5 px off (uniform noise) under a start homography whose corners are several pixels
    //! off; after refinement the corners must be within 0.15 px (a tenth of the start noise,
    //! well above the parabola's ≈ 0.02 px bias on this texture).
    use super::*;
    use rand::RngExt;

    fn map(h: &Matrix3<f64>, x: f64, y: f64) -> Point2<f64> {
        transfer(h, &Point2::new(x, y)).unwrap()
    }

    #[test]
    fn recovers_a_perspective_homography_to_a_tenth_of_a_pixel() {
        let tex = stereotype_testkit::Texture::new(3);
        let (w, hgt) = (320usize, 240usize);
        let h_true = Matrix3::new(0.93, -0.12, 18.0, 0.08, 1.02, -6.0, 2.0e-4, -1.0e-4, 1.0);
        let inv = h_true.try_inverse().unwrap();
        let a = stereotype_core::Image::from_fn(w, hgt, |x, y| tex.gray(x as f64, y as f64));
        let b = stereotype_core::Image::from_fn(w, hgt, |x, y| {
            let p = map(&inv, x as f64, y as f64);
            tex.gray(p.x, p.y)
        });
        let mut rng = stereotype_testkit::rng(9);
        let mut src = Vec::new();
        let mut dst = Vec::new();
        for _ in 0..150 {
            let p = Point2::new(rng.random_range(30.0..290.0), rng.random_range(30.0..210.0));
            let q = map(&h_true, p.x, p.y);
            src.push(p);
            dst.push(Point2::new(
                q.x + rng.random_range(-1.5..1.5),
                q.y + rng.random_range(-1.5..1.5),
            ));
        }
        let h0 = crate::homography::find_homography(&src, &dst).unwrap();
        let corners = [(0.0, 0.0), (319.0, 0.0), (319.0, 239.0), (0.0, 239.0)];
        let worst = |h: &Matrix3<f64>| {
            corners
                .iter()
                .map(|&(x, y)| (map(h, x, y) - map(&h_true, x, y)).norm())
                .fold(0.0f64, f64::max)
        };
        let before = worst(&h0);
        let r = refine_homography_subpixel(
            &a.view(),
            &b.view(),
            &h0,
            &src,
            &dst,
            &SubpixelParams::default(),
        )
        .unwrap();
        let after = worst(&r.h);
        assert!(
            after < 0.15,
            "worst corner {after:.3} px (start {before:.3} px)"
        );
        assert!(r.kept.len() > 120, "{} kept", r.kept.len());
        for (k, q) in r.kept.iter().zip(&r.refined) {
            let t = map(&h_true, src[*k].x, src[*k].y);
            assert!((q - t).norm() < 0.25, "correspondence {k}: {q} vs {t}");
        }
    }

    #[test]
    fn bad_input_is_an_error() {
        let img = stereotype_core::Image::<u8>::new(40, 40);
        let h = Matrix3::identity();
        let p = [Point2::new(20.0, 20.0)];
        let bad = SubpixelParams {
            step_px: 0.0,
            ..SubpixelParams::default()
        };
        assert!(matches!(
            refine_correspondences(&img.view(), &img.view(), &h, &p, &p, &bad),
            Err(GeomError::InvalidParam {
                field: "step_px",
                ..
            })
        ));
        assert!(matches!(
            refine_correspondences(
                &img.view(),
                &img.view(),
                &h,
                &p,
                &[],
                &SubpixelParams::default()
            ),
            Err(GeomError::LengthMismatch { .. })
        ));
        // A flat image has no texture: nothing refines, so the refit has too few points.
        assert!(matches!(
            refine_homography_subpixel(
                &img.view(),
                &img.view(),
                &h,
                &p,
                &p,
                &SubpixelParams::default()
            ),
            Err(GeomError::TooFewPoints { .. })
        ));
    }
}
