//! Robust homography: the normalised 4-point DLT of [`crate::homography`] inside
//! [`crate::ransac::Consensus`] (MSAC + local optimisation, optional PROSAC), then
//! Levenberg–Marquardt on the inliers' transfer error (OpenCV `findHomography(RANSAC)`'s
//! pipeline).
//!
//! Minimal samples are rejected before solving when two of the four points are within 1e-9 of
//! each other or when the orientation of a point triple differs between source and destination
//! (a homography of a plane seen from the front keeps it; OpenCV `checkSubset` does the same).

use nalgebra::{Matrix3, Point2};
use rand::Rng;

use crate::GeomError;
use crate::homography::{dlt, transfer};
use crate::homography_fast;
use crate::ransac::{Consensus, Estimator, Model, RansacParams};

/// A correspondence `src → dst`.
pub type Correspondence = (Point2<f64>, Point2<f64>);

/// A homography as a consensus model; residual = forward transfer error ‖π(H·src) − dst‖.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HomographyModel(pub Matrix3<f64>);

impl Model<Correspondence> for HomographyModel {
    fn residual(&self, d: &Correspondence) -> f64 {
        let h = &self.0;
        let (x, y) = (d.0.x, d.0.y);
        let w = h[(2, 0)] * x + h[(2, 1)] * y + h[(2, 2)];
        if w.abs() < 1e-12 {
            return f64::INFINITY;
        }
        let u = (h[(0, 0)] * x + h[(0, 1)] * y + h[(0, 2)]) / w - d.1.x;
        let v = (h[(1, 0)] * x + h[(1, 1)] * y + h[(1, 2)]) / w - d.1.y;
        let r = u.hypot(v);
        if r.is_nan() { f64::INFINITY } else { r }
    }

    fn residual_sq(&self, d: &Correspondence) -> f64 {
        let h = &self.0;
        let (x, y) = (d.0.x, d.0.y);
        let w = h[(2, 0)] * x + h[(2, 1)] * y + h[(2, 2)];
        if w.abs() < 1e-12 {
            return f64::INFINITY;
        }
        let iw = 1.0 / w;
        let u = (h[(0, 0)] * x + h[(0, 1)] * y + h[(0, 2)]) * iw - d.1.x;
        let v = (h[(1, 0)] * x + h[(1, 1)] * y + h[(1, 2)]) * iw - d.1.y;
        let r2 = u * u + v * v;
        if r2.is_nan() { f64::INFINITY } else { r2 }
    }
}

/// The 4-point homography estimator.
#[derive(Clone, Copy, Debug, Default)]
pub struct HomographyEstimator;

fn orient(a: &Point2<f64>, b: &Point2<f64>, c: &Point2<f64>) -> f64 {
    (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x)
}

impl Estimator<Correspondence> for HomographyEstimator {
    type Model = HomographyModel;
    fn min_samples(&self) -> usize {
        4
    }
    fn estimate(&self, s: &[Correspondence], out: &mut Vec<HomographyModel>) {
        if s.len() < 4 {
            return;
        }
        for (i, j, k) in [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)] {
            let a = orient(&s[i].0, &s[j].0, &s[k].0);
            let b = orient(&s[i].1, &s[j].1, &s[k].1);
            if a * b <= 0.0 {
                return;
            }
        }
        if let Some(h) = homography_fast::solve4(s) {
            out.push(HomographyModel(h));
        }
    }
    fn refit(
        &self,
        inliers: &[Correspondence],
        current: &HomographyModel,
    ) -> Option<HomographyModel> {
        // A few Levenberg–Marquardt steps on the geometric transfer error from the current
        // model (it is within the threshold of every inlier, so close to the optimum); the
        // normalised DLT only when that start fails. The algebraic fit alone is biased and
        // lets local optimisation drift.
        let mut scratch = Vec::with_capacity(inliers.len());
        if let Some(h) = homography_fast::refine_lm(&current.0, inliers, 5, &mut scratch) {
            return Some(HomographyModel(h));
        }
        let src: Vec<Point2<f64>> = inliers.iter().map(|c| c.0).collect();
        let dst: Vec<Point2<f64>> = inliers.iter().map(|c| c.1).collect();
        let h = dlt(&src, &dst).ok()?;
        let r = homography_fast::refine_lm(&h, inliers, 5, &mut scratch).unwrap_or(h);
        Some(HomographyModel(r))
    }
}

/// Parameters of [`find_homography_robust`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobustHomographyParams {
    /// The consensus settings (threshold in destination pixels; OpenCV default 3).
    pub ransac: RansacParams,
    /// Treat the input order as quality order and sample with PROSAC.
    pub prosac: bool,
    /// Levenberg–Marquardt on the final inliers (OpenCV does it; default on).
    pub refine: bool,
}

impl Default for RobustHomographyParams {
    fn default() -> Self {
        Self {
            ransac: RansacParams::default(),
            prosac: false,
            refine: true,
        }
    }
}

/// The result of [`find_homography_robust`].
#[derive(Clone, Debug, PartialEq)]
pub struct RobustHomography {
    /// `dst ~ h · src`, scaled to `‖h‖_F = 1`.
    pub h: Matrix3<f64>,
    /// Indices of the inlier correspondences.
    pub inliers: Vec<usize>,
    /// Consensus iterations run.
    pub iterations: usize,
}

/// Robust homography from putative correspondences (`src[i] ↔ dst[i]`).
///
/// # Errors
/// [`GeomError::LengthMismatch`], [`GeomError::NonFinite`], [`GeomError::TooFewPoints`]
/// (fewer than 4), [`GeomError::InvalidParam`], or [`GeomError::Degenerate`] when no model has
/// support (all points collinear, pure noise).
pub fn find_homography_robust<R: Rng>(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    params: &RobustHomographyParams,
    rng: R,
) -> Result<RobustHomography, GeomError> {
    if src.len() != dst.len() {
        return Err(GeomError::LengthMismatch {
            what: "find_homography_robust",
            a: src.len(),
            b: dst.len(),
        });
    }
    if src
        .iter()
        .chain(dst)
        .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(GeomError::NonFinite {
            what: "find_homography_robust",
        });
    }
    let data: Vec<Correspondence> = src.iter().copied().zip(dst.iter().copied()).collect();
    let mut c = Consensus::new(params.ransac, rng)?;
    let r = if params.prosac {
        c.run_prosac(&HomographyEstimator, &data)?
    } else {
        c.run(&HomographyEstimator, &data)?
    };
    let mut h = r.model.0;
    let mut inliers = r.inliers;
    if params.refine && inliers.len() > 4 {
        let sub: Vec<Correspondence> = inliers.iter().map(|&i| data[i]).collect();
        let mut scratch = Vec::with_capacity(sub.len());
        // OpenCV refines with 10 LM iterations; 20 with a relative-cost stop reaches the
        // optimum to rounding here.
        if let Some(hr) = homography_fast::refine_lm(&h, &sub, 20, &mut scratch) {
            let m = HomographyModel(hr);
            let t2 = params.ransac.threshold * params.ransac.threshold;
            let new_inl: Vec<usize> = (0..data.len())
                .filter(|&i| m.residual_sq(&data[i]) <= t2)
                .collect();
            if new_inl.len() >= inliers.len() && hr.iter().all(|v| v.is_finite()) {
                h = hr;
                inliers = new_inl;
            }
        }
    }
    if transfer(&h, &Point2::origin()).is_none() && h.iter().any(|v| !v.is_finite()) {
        return Err(GeomError::Degenerate {
            what: "find_homography_robust",
            reason: "non-finite model".into(),
        });
    }
    Ok(RobustHomography {
        h,
        inliers,
        iterations: r.iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    fn truth() -> Matrix3<f64> {
        Matrix3::new(0.9, -0.2, 30.0, 0.15, 1.1, -12.0, 2e-4, -1e-4, 1.0)
    }

    /// 2000 matches, 50 % outliers, σ = 0.5 px noise on the inliers: the corners of a
    /// 640×480 image map within 1 px of the truth (noise averaged over ~1000 inliers), and at
    /// least 97 % of the true inliers are found (3 px ≈ 4.2σ of the 2-D residual).
    #[test]
    fn recovers_homography_with_half_outliers() -> Result<(), GeomError> {
        let mut rng = stereotype_testkit::rng(5);
        let h = truth();
        let (mut src, mut dst, mut is_in) = (vec![], vec![], vec![]);
        for i in 0..2000 {
            let p = Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0));
            let q = if i % 2 == 0 {
                let q = transfer(&h, &p).ok_or(GeomError::NonFinite { what: "t" })?;
                // Box–Muller-free noise: sum of uniforms, σ ≈ 0.5.
                let n = |r: &mut stereotype_testkit::ChaCha8Rng| {
                    (0..3).map(|_| r.random_range(-0.5..0.5)).sum::<f64>()
                };
                Point2::new(q.x + n(&mut rng), q.y + n(&mut rng))
            } else {
                Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0))
            };
            src.push(p);
            dst.push(q);
            is_in.push(i % 2 == 0);
        }
        for prosac in [false, true] {
            let r = find_homography_robust(
                &src,
                &dst,
                &RobustHomographyParams {
                    prosac,
                    ..Default::default()
                },
                stereotype_testkit::rng(9),
            )?;
            for c in [(0.0, 0.0), (640.0, 0.0), (640.0, 480.0), (0.0, 480.0)] {
                let p = Point2::new(c.0, c.1);
                let a = transfer(&r.h, &p).ok_or(GeomError::NonFinite { what: "a" })?;
                let b = transfer(&h, &p).ok_or(GeomError::NonFinite { what: "b" })?;
                assert!((a - b).norm() < 1.0, "corner {c:?}: {}", (a - b).norm());
            }
            let found = r.inliers.iter().filter(|&&i| is_in[i]).count();
            assert!(found >= 970, "{found}");
        }
        Ok(())
    }

    #[test]
    fn collinear_and_short_input_fail_with_reason() {
        let src: Vec<_> = (0..20)
            .map(|i| Point2::new(f64::from(i), 2.0 * f64::from(i)))
            .collect();
        let r = find_homography_robust(&src, &src, &Default::default(), stereotype_testkit::rng(1));
        assert!(matches!(r, Err(GeomError::Degenerate { .. })), "{r:?}");
        let r = find_homography_robust(
            &src[..3],
            &src[..3],
            &Default::default(),
            stereotype_testkit::rng(1),
        );
        assert!(matches!(r, Err(GeomError::TooFewPoints { .. })));
        let mut bad = src.clone();
        bad[3].x = f64::NAN;
        let r = find_homography_robust(&bad, &src, &Default::default(), stereotype_testkit::rng(1));
        assert!(matches!(r, Err(GeomError::NonFinite { .. })));
    }
}
