//! Planes in 3-D: through three points, total least squares through many (the normal is the
//! eigenvector of the scatter matrix with the smallest eigenvalue), and a robust fit with
//! [`crate::ransac::Consensus`] (residual: point-to-plane distance, mm).

use nalgebra::{Matrix3, Point3, Vector3};
use rand::Rng;

use crate::GeomError;
use crate::ransac::{Consensus, Estimator, Model, RansacParams};

/// The plane `normal · p + d = 0` with a unit `normal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Offset: `-normal · p` for any point `p` on the plane.
    pub d: f64,
}

impl Plane {
    /// Signed distance of `p` (positive on the side the normal points to).
    #[must_use]
    pub fn signed_distance(&self, p: &Point3<f64>) -> f64 {
        self.normal.dot(&p.coords) + self.d
    }
}

impl Model<Point3<f64>> for Plane {
    fn residual(&self, p: &Point3<f64>) -> f64 {
        let r = self.signed_distance(p).abs();
        if r.is_nan() { f64::INFINITY } else { r }
    }
}

/// The plane through three points.
///
/// # Errors
/// [`GeomError::Degenerate`] when the points are (nearly) collinear or coincide;
/// [`GeomError::NonFinite`] for NaN/∞ input.
pub fn plane_from_3(a: &Point3<f64>, b: &Point3<f64>, c: &Point3<f64>) -> Result<Plane, GeomError> {
    const WHAT: &str = "plane_from_3";
    if [a, b, c]
        .iter()
        .any(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        return Err(GeomError::NonFinite { what: WHAT });
    }
    let (u, v) = (b - a, c - a);
    let n = u.cross(&v);
    let scale = u.norm() * v.norm();
    if !(n.norm() > 1e-12 * scale && scale > 0.0) {
        return Err(GeomError::Degenerate {
            what: WHAT,
            reason: "points are collinear or coincide".into(),
        });
    }
    let normal = n.normalize();
    Ok(Plane {
        normal,
        d: -normal.dot(&a.coords),
    })
}

/// Total-least-squares plane through ≥ 3 points.
///
/// # Errors
/// [`GeomError::TooFewPoints`], [`GeomError::NonFinite`], or [`GeomError::Degenerate`] when
/// the points are collinear (two vanishing scatter eigenvalues).
pub fn fit_plane(points: &[Point3<f64>]) -> Result<Plane, GeomError> {
    const WHAT: &str = "fit_plane";
    if points.len() < 3 {
        return Err(GeomError::TooFewPoints {
            what: WHAT,
            needed: 3,
            got: points.len(),
        });
    }
    if points
        .iter()
        .any(|p| !p.coords.iter().all(|v| v.is_finite()))
    {
        return Err(GeomError::NonFinite { what: WHAT });
    }
    let n = points.len() as f64;
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let mut s = Matrix3::zeros();
    for p in points {
        let q = p.coords - c;
        s += q * q.transpose();
    }
    let eig = s.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
    let (l0, l1, l2) = (
        eig.eigenvalues[idx[0]],
        eig.eigenvalues[idx[1]],
        eig.eigenvalues[idx[2]],
    );
    if !(l1 > 1e-12 * l2 && l2 > 0.0) || l0.is_nan() {
        return Err(GeomError::Degenerate {
            what: WHAT,
            reason: "points are collinear or coincide".into(),
        });
    }
    let normal = eig.eigenvectors.column(idx[0]).normalize();
    Ok(Plane {
        normal,
        d: -normal.dot(&c),
    })
}

/// 3-point plane estimator with least-squares refit.
#[derive(Clone, Copy, Debug, Default)]
pub struct PlaneEstimator;

impl Estimator<Point3<f64>> for PlaneEstimator {
    type Model = Plane;
    fn min_samples(&self) -> usize {
        3
    }
    fn estimate(&self, s: &[Point3<f64>], out: &mut Vec<Plane>) {
        if let [a, b, c, ..] = s
            && let Ok(p) = plane_from_3(a, b, c)
        {
            out.push(p);
        }
    }
    fn refit(&self, inl: &[Point3<f64>], _: &Plane) -> Option<Plane> {
        fit_plane(inl).ok()
    }
}

/// Robust plane: 3-point MSAC + least-squares refit on the inliers (`threshold` in mm).
///
/// # Errors
/// As [`Consensus::run`].
pub fn fit_plane_robust<R: Rng>(
    points: &[Point3<f64>],
    params: &RansacParams,
    rng: R,
) -> Result<(Plane, Vec<usize>), GeomError> {
    let r = Consensus::new(*params, rng)?.run(&PlaneEstimator, points)?;
    Ok((r.model, r.inliers))
}
