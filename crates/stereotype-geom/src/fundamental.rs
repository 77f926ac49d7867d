//! The fundamental matrix `F` (`dstᵀ·F·src = 0` for homogeneous pixel points): Hartley's
//! normalised 8-point algorithm (Hartley 1997, "In defence of the eight-point algorithm") with
//! rank 2 enforced by zeroing the smallest singular value, the 7-point algorithm (up to three
//! solutions from `det(α·F1 + (1 − α)·F2) = 0`; Hartley & Zisserman §11.1.2) as the minimal
//! solver, and a robust estimator on the Sampson distance (OpenCV `findFundamentalMat`'s error).

use nalgebra::{DMatrix, Matrix3, Point2, Vector3};
use rand::Rng;

use crate::GeomError;
use crate::ransac::{Consensus, Estimator, Model, RansacParams};
use crate::robust_homography::Correspondence;

/// Singular-value ratio under which the linear system has more than the expected null space.
const RANK_TOLERANCE: f64 = 1e-10;

fn normalisation(pts: &[Point2<f64>]) -> Option<Matrix3<f64>> {
    let n = pts.len() as f64;
    let (cx, cy) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.x / n, a.1 + p.y / n));
    let d = pts.iter().map(|p| (p.x - cx).hypot(p.y - cy)).sum::<f64>() / n;
    if !(d.is_finite() && d > 1e-12) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / d;
    Some(Matrix3::new(
        s,
        0.0,
        -s * cx,
        0.0,
        s,
        -s * cy,
        0.0,
        0.0,
        1.0,
    ))
}

fn check(
    what: &'static str,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    needed: usize,
) -> Result<(), GeomError> {
    if src.len() != dst.len() {
        return Err(GeomError::LengthMismatch {
            what,
            a: src.len(),
            b: dst.len(),
        });
    }
    if src.len() < needed {
        return Err(GeomError::TooFewPoints {
            what,
            needed,
            got: src.len(),
        });
    }
    if src
        .iter()
        .chain(dst)
        .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(GeomError::NonFinite { what });
    }
    Ok(())
}

/// Normalised epipolar constraint rows; returns the right singular vectors sorted by ascending
/// singular value, with the values, and the two normalisations.
#[allow(clippy::type_complexity)]
fn null_space(
    what: &'static str,
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
) -> Result<(Vec<[f64; 9]>, Vec<f64>, Matrix3<f64>, Matrix3<f64>), GeomError> {
    let deg = |r: &str| GeomError::Degenerate {
        what,
        reason: r.into(),
    };
    let ts = normalisation(src).ok_or_else(|| deg("source points coincide"))?;
    let td = normalisation(dst).ok_or_else(|| deg("destination points coincide"))?;
    let rows = src.len().max(9);
    let mut a = DMatrix::<f64>::zeros(rows, 9);
    for (i, (s, d)) in src.iter().zip(dst).enumerate() {
        let s = ts * Vector3::new(s.x, s.y, 1.0);
        let d = td * Vector3::new(d.x, d.y, 1.0);
        let r = [
            d.x * s.x,
            d.x * s.y,
            d.x,
            d.y * s.x,
            d.y * s.y,
            d.y,
            s.x,
            s.y,
            1.0,
        ];
        for (k, v) in r.iter().enumerate() {
            a[(i, k)] = *v;
        }
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t.ok_or_else(|| deg("SVD failed"))?;
    let sv = svd.singular_values;
    let mut order: Vec<usize> = (0..sv.len()).collect();
    order.sort_by(|&i, &j| sv[i].total_cmp(&sv[j]));
    let vecs = order
        .iter()
        .map(|&i| std::array::from_fn(|k| vt[(i, k)]))
        .collect();
    let vals = order.iter().map(|&i| sv[i]).collect();
    Ok((vecs, vals, ts, td))
}

fn to_mat(v: &[f64; 9]) -> Matrix3<f64> {
    Matrix3::new(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8])
}

fn finish(f: Matrix3<f64>, ts: &Matrix3<f64>, td: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let f = td.transpose() * f * ts;
    let n = f.norm();
    if !(n.is_finite() && n > 0.0) {
        return None;
    }
    let f = f / n;
    Some(if f[(2, 2)] < 0.0 { -f } else { f })
}

/// Zeroes the smallest singular value (closest rank-2 matrix in Frobenius norm).
fn enforce_rank2(f: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let svd = f.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut s = svd.singular_values;
    let imin = s.imin();
    s[imin] = 0.0;
    Some(u * Matrix3::from_diagonal(&s) * vt)
}

/// Normalised 8-point fundamental matrix from ≥ 8 correspondences, rank 2, `‖F‖ = 1`.
///
/// # Errors
/// Too few points, unequal lengths, non-finite values, or [`GeomError::Degenerate`] when the
/// points do not determine `F` (coincident, collinear, or all on a plane seen by a pure
/// rotation, where the null space is larger than one).
pub fn eight_point(src: &[Point2<f64>], dst: &[Point2<f64>]) -> Result<Matrix3<f64>, GeomError> {
    const WHAT: &str = "fundamental eight_point";
    check(WHAT, src, dst, 8)?;
    let (vecs, vals, ts, td) = null_space(WHAT, src, dst)?;
    if vals[1] <= RANK_TOLERANCE * vals[8] {
        return Err(GeomError::Degenerate {
            what: WHAT,
            reason: "epipolar constraints have a null space of dimension > 1".into(),
        });
    }
    let f = enforce_rank2(&to_mat(&vecs[0])).ok_or(GeomError::Degenerate {
        what: WHAT,
        reason: "SVD failed".into(),
    })?;
    finish(f, &ts, &td).ok_or(GeomError::Degenerate {
        what: WHAT,
        reason: "zero matrix".into(),
    })
}

/// Real roots of `c3 x³ + c2 x² + c1 x + c0` (any degree ≤ 3 after leading zeros).
fn real_roots_cubic(c3: f64, c2: f64, c1: f64, c0: f64) -> Vec<f64> {
    let scale = c3.abs().max(c2.abs()).max(c1.abs()).max(c0.abs());
    if scale == 0.0 {
        return Vec::new();
    }
    if c3.abs() <= 1e-12 * scale {
        if c2.abs() <= 1e-12 * scale {
            return if c1 != 0.0 {
                vec![-c0 / c1]
            } else {
                Vec::new()
            };
        }
        let disc = c1 * c1 - 4.0 * c2 * c0;
        if disc < 0.0 {
            return Vec::new();
        }
        let q = -0.5 * (c1 + c1.signum() * disc.sqrt());
        let mut r = vec![q / c2];
        if q != 0.0 {
            r.push(c0 / q);
        }
        return r;
    }
    let (a, b, c) = (c2 / c3, c1 / c3, c0 / c3);
    let q = (a * a - 3.0 * b) / 9.0;
    let r = (2.0 * a * a * a - 9.0 * a * b + 27.0 * c) / 54.0;
    let mut roots = if r * r < q * q * q {
        let t = (r / q.powf(1.5)).clamp(-1.0, 1.0).acos();
        let m = -2.0 * q.sqrt();
        vec![
            m * (t / 3.0).cos() - a / 3.0,
            m * ((t + std::f64::consts::TAU) / 3.0).cos() - a / 3.0,
            m * ((t - std::f64::consts::TAU) / 3.0).cos() - a / 3.0,
        ]
    } else {
        let aa = -r.signum() * (r.abs() + (r * r - q * q * q).sqrt()).cbrt();
        let bb = if aa != 0.0 { q / aa } else { 0.0 };
        vec![aa + bb - a / 3.0]
    };
    // One Newton step each for accuracy.
    for x in &mut roots {
        let f = ((x.mul_add(c3, c2)) * *x + c1) * *x + c0;
        let df = (3.0 * c3 * *x + 2.0 * c2) * *x + c1;
        if df != 0.0 {
            *x -= f / df;
        }
    }
    roots
}

/// The 7-point algorithm: every rank-2 `F` (up to three) through exactly 7 correspondences.
///
/// # Errors
/// Not exactly 7 points, non-finite values, or a degenerate configuration.
pub fn seven_point(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
) -> Result<Vec<Matrix3<f64>>, GeomError> {
    const WHAT: &str = "fundamental seven_point";
    check(WHAT, src, dst, 7)?;
    if src.len() != 7 {
        return Err(GeomError::LengthMismatch {
            what: WHAT,
            a: src.len(),
            b: 7,
        });
    }
    let (vecs, vals, ts, td) = null_space(WHAT, src, dst)?;
    // 7 rows padded to 9: vals[0] = vals[1] = 0 (null space 2), vals[2] must be > 0.
    if vals[2] <= RANK_TOLERANCE * vals[8] {
        return Err(GeomError::Degenerate {
            what: WHAT,
            reason: "null space of dimension > 2".into(),
        });
    }
    let (f1, f2) = (to_mat(&vecs[0]), to_mat(&vecs[1]));
    // det(α F1 + (1-α) F2) is a cubic in α: fit it through α = 0, 1, -1, 2.
    let d = |a: f64| (f1 * a + f2 * (1.0 - a)).determinant();
    let (d0, d1, dm1, d2) = (d(0.0), d(1.0), d(-1.0), d(2.0));
    let c0 = d0;
    let c2 = 0.5 * (d1 + dm1) - d0;
    // d(1) = c3 + c2 + c1 + c0 and d(2) = 8c3 + 4c2 + 2c1 + c0.
    let s1 = d1 - c0 - c2; // c3 + c1
    let s2 = (d2 - c0 - 4.0 * c2) / 2.0; // 4 c3 + c1
    let c3 = (s2 - s1) / 3.0;
    let c1 = s1 - c3;
    let mut out = Vec::new();
    for a in real_roots_cubic(c3, c2, c1, c0) {
        if !a.is_finite() {
            continue;
        }
        if let Some(f) = finish(f1 * a + f2 * (1.0 - a), &ts, &td) {
            out.push(f);
        }
    }
    Ok(out)
}

/// Sampson distance (≈ pixels) of a correspondence under `f`; `INFINITY` when undefined.
#[must_use]
pub fn sampson_distance(f: &Matrix3<f64>, src: &Point2<f64>, dst: &Point2<f64>) -> f64 {
    sampson_distance_sq(f, src, dst).sqrt()
}

/// The square of [`sampson_distance`] (no square root: what consensus scoring needs).
#[must_use]
pub fn sampson_distance_sq(f: &Matrix3<f64>, src: &Point2<f64>, dst: &Point2<f64>) -> f64 {
    let x = Vector3::new(src.x, src.y, 1.0);
    let xp = Vector3::new(dst.x, dst.y, 1.0);
    let fx = f * x;
    let ftx = f.transpose() * xp;
    let e = xp.dot(&fx);
    let den = fx.x * fx.x + fx.y * fx.y + ftx.x * ftx.x + ftx.y * ftx.y;
    if den.is_nan() || den <= 0.0 {
        return f64::INFINITY;
    }
    let r2 = e * e / den;
    if r2.is_nan() { f64::INFINITY } else { r2 }
}

/// `F` as a consensus model (residual: Sampson distance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FundamentalModel(pub Matrix3<f64>);

impl Model<Correspondence> for FundamentalModel {
    fn residual(&self, d: &Correspondence) -> f64 {
        sampson_distance(&self.0, &d.0, &d.1)
    }
    fn residual_sq(&self, d: &Correspondence) -> f64 {
        sampson_distance_sq(&self.0, &d.0, &d.1)
    }
}

/// 7-point minimal solver, 8-point refit on inliers.
#[derive(Clone, Copy, Debug, Default)]
pub struct FundamentalEstimator;

impl Estimator<Correspondence> for FundamentalEstimator {
    type Model = FundamentalModel;
    fn min_samples(&self) -> usize {
        7
    }
    fn estimate(&self, s: &[Correspondence], out: &mut Vec<FundamentalModel>) {
        let src: Vec<_> = s.iter().map(|c| c.0).collect();
        let dst: Vec<_> = s.iter().map(|c| c.1).collect();
        if let Ok(fs) = seven_point(&src, &dst) {
            out.extend(fs.into_iter().map(FundamentalModel));
        }
    }
    fn refit(&self, inl: &[Correspondence], _: &FundamentalModel) -> Option<FundamentalModel> {
        let src: Vec<_> = inl.iter().map(|c| c.0).collect();
        let dst: Vec<_> = inl.iter().map(|c| c.1).collect();
        eight_point(&src, &dst).ok().map(FundamentalModel)
    }
}

/// The result of [`find_fundamental_robust`].
#[derive(Clone, Debug, PartialEq)]
pub struct RobustFundamental {
    /// `dstᵀ F src = 0`, rank 2, `‖F‖ = 1`.
    pub f: Matrix3<f64>,
    /// Inlier indices.
    pub inliers: Vec<usize>,
    /// Consensus iterations.
    pub iterations: usize,
}

/// Robust `F` (7-point MSAC + 8-point local optimisation). `params.threshold` is on the Sampson
/// distance in pixels (OpenCV `findFundamentalMat` default 3; 1 is usual for good features).
///
/// # Errors
/// As [`crate::robust_homography::find_homography_robust`], with 7 as the minimum.
pub fn find_fundamental_robust<R: Rng>(
    src: &[Point2<f64>],
    dst: &[Point2<f64>],
    params: &RansacParams,
    rng: R,
) -> Result<RobustFundamental, GeomError> {
    check("find_fundamental_robust", src, dst, 7)?;
    let data: Vec<Correspondence> = src.iter().copied().zip(dst.iter().copied()).collect();
    let mut c = Consensus::new(*params, rng)?;
    let r = c.run(&FundamentalEstimator, &data)?;
    let f = enforce_rank2(&r.model.0).unwrap_or(r.model.0);
    Ok(RobustFundamental {
        f,
        inliers: r.inliers,
        iterations: r.iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_roots() {
        // (x-1)(x-2)(x+3) = x³ - 7x + 6
        let mut r = real_roots_cubic(1.0, 0.0, -7.0, 6.0);
        r.sort_by(f64::total_cmp);
        for (a, b) in r.iter().zip([-3.0, 1.0, 2.0]) {
            assert!((a - b).abs() < 1e-9, "{r:?}");
        }
        assert_eq!(real_roots_cubic(1.0, 0.0, 1.0, 0.0).len(), 1);
    }
}
