//! Camera models: pinhole with OpenCV's Brown–Conrady (and rational) distortion, and the
//! Kannala–Brandt fisheye model of OpenCV's `fisheye` module.
//!
//! Conventions (DESIGN.md §3): the camera frame has x right, y down, z forward; pixel centres
//! are on integers; there is no skew. A [`Camera`] maps a point `P = (X, Y, Z)` in its own
//! frame to a pixel `q = (u, v)`:
//!
//! - [`DistortionModel::BrownConrady`] / [`DistortionModel::Rational`] (OpenCV
//!   `projectPoints`): `x = X/Z`, `y = Y/Z`, `r² = x² + y²`,
//!   `radial = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)`,
//!   `x_d = x·radial + 2 p1 x y + p2 (r² + 2x²)`, `y_d = y·radial + p1 (r² + 2y²) + 2 p2 x y`,
//!   `u = fx x_d + cx`, `v = fy y_d + cy`. Defined for `Z > 0` only.
//! - [`DistortionModel::KannalaBrandt`] (OpenCV `fisheye::projectPoints`):
//!   `θ = atan2(√(X²+Y²), Z)`, `θ_d = θ (1 + k1 θ² + k2 θ⁴ + k3 θ⁶ + k4 θ⁸)`,
//!   `(x_d, y_d) = θ_d / √(X²+Y²) · (X, Y)`. Defined for `θ < π` (also behind the image plane).
//!
//! The intrinsic parameter vector is `[fx, fy, cx, cy, dist…]` with `dist` in OpenCV's order:
//! `k1 k2 p1 p2 k3` (Brown–Conrady), `k1 k2 p1 p2 k3 k4 k5 k6` (rational), `k1 k2 k3 k4`
//! (Kannala–Brandt). [`Camera::project_with_jacobian`] returns `∂q/∂P` (`dq_dp`, 2×3) and
//! `∂q/∂intrinsics` (`dq_dintrinsics`, 2×12, columns past [`Camera::num_params`] are zero).

use nalgebra::{Matrix2, Matrix2x3, Matrix3, Point2, SMatrix, Vector2, Vector3};

use crate::CalibError;

/// The maximum number of intrinsic parameters of any model (4 + 8 rational coefficients).
pub const MAX_PARAMS: usize = 12;

/// `∂q/∂intrinsics`: 2 rows, [`MAX_PARAMS`] columns.
pub type IntrinsicsJacobian = SMatrix<f64, 2, MAX_PARAMS>;

/// Which lens distortion a [`Camera`] applies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum DistortionModel {
    /// No distortion (ideal pinhole).
    None,
    /// OpenCV's default `k1 k2 p1 p2 k3`.
    #[default]
    BrownConrady,
    /// OpenCV's `CALIB_RATIONAL_MODEL`: `k1 k2 p1 p2 k3 k4 k5 k6`.
    Rational,
    /// OpenCV `fisheye`: `k1 k2 k3 k4` on the angle θ.
    KannalaBrandt,
}

impl DistortionModel {
    /// Number of distortion coefficients.
    pub fn num_coeffs(self) -> usize {
        match self {
            DistortionModel::None => 0,
            DistortionModel::BrownConrady => 5,
            DistortionModel::Rational => 8,
            DistortionModel::KannalaBrandt => 4,
        }
    }
}

/// A calibrated camera: pinhole intrinsics plus a distortion model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The distortion model.
    pub model: DistortionModel,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Distortion coefficients in OpenCV order; entries past `model.num_coeffs()` are ignored
    /// (keep them zero).
    pub dist: [f64; 8],
}

/// Why [`Camera::undistort_point`] / [`Camera::unproject`] gave no answer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NotConverged {
    /// Iterations run.
    pub iterations: usize,
    /// The remaining reprojection error of the last iterate, in pixels.
    pub residual_px: f64,
}

/// Iterations and tolerance of the iterative unprojection.
const UNDISTORT_MAX_ITERS: usize = 50;
/// Convergence threshold of the unprojection, in pixels of reprojection error.
const UNDISTORT_TOL_PX: f64 = 1e-9;
/// Largest angle from the optical axis the fisheye model accepts.
const KB_MAX_THETA: f64 = std::f64::consts::PI - 1e-6;

impl Camera {
    /// A pinhole camera without distortion.
    pub fn pinhole(fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        Self {
            model: DistortionModel::None,
            fx,
            fy,
            cx,
            cy,
            dist: [0.0; 8],
        }
    }

    /// A camera of `model` with coefficients `dist` (OpenCV order, `model.num_coeffs()` long).
    pub fn with_distortion(
        model: DistortionModel,
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        dist: &[f64],
    ) -> Result<Self, CalibError> {
        let mut params = vec![fx, fy, cx, cy];
        params.extend_from_slice(dist);
        Self::from_params(model, &params)
    }

    /// From the parameter vector `[fx, fy, cx, cy, dist…]` of length `4 + model.num_coeffs()`.
    pub fn from_params(model: DistortionModel, params: &[f64]) -> Result<Self, CalibError> {
        let n = 4 + model.num_coeffs();
        if params.len() != n {
            return Err(CalibError::Mismatch {
                what: "camera parameter count",
                a: params.len().to_string(),
                b: n.to_string(),
            });
        }
        if params.iter().any(|v| !v.is_finite()) {
            return Err(CalibError::InvalidParam {
                name: "camera parameters",
                got: format!("{params:?}"),
                expected: "finite values",
            });
        }
        let mut dist = [0.0; 8];
        dist[..n - 4].copy_from_slice(&params[4..]);
        Ok(Self {
            model,
            fx: params[0],
            fy: params[1],
            cx: params[2],
            cy: params[3],
            dist,
        })
    }

    /// Number of intrinsic parameters (`4 + model.num_coeffs()`).
    pub fn num_params(&self) -> usize {
        4 + self.model.num_coeffs()
    }

    /// The parameter vector `[fx, fy, cx, cy, dist…]`.
    pub fn params(&self) -> Vec<f64> {
        let mut v = vec![self.fx, self.fy, self.cx, self.cy];
        v.extend_from_slice(&self.dist[..self.model.num_coeffs()]);
        v
    }

    /// The distortion coefficients in use (`model.num_coeffs()` of them).
    pub fn distortion(&self) -> &[f64] {
        &self.dist[..self.model.num_coeffs()]
    }

    /// The camera matrix `K`.
    pub fn k(&self) -> Matrix3<f64> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// The same camera without distortion.
    pub fn undistorted(&self) -> Self {
        Self::pinhole(self.fx, self.fy, self.cx, self.cy)
    }

    /// Checks that focal lengths are positive and every value finite.
    pub fn validate(&self) -> Result<(), CalibError> {
        if !(self.fx > 0.0 && self.fy > 0.0 && self.fx.is_finite() && self.fy.is_finite()) {
            return Err(CalibError::InvalidParam {
                name: "fx/fy",
                got: format!("{}/{}", self.fx, self.fy),
                expected: "finite focal lengths > 0",
            });
        }
        if !(self.cx.is_finite() && self.cy.is_finite() && self.dist.iter().all(|d| d.is_finite()))
        {
            return Err(CalibError::InvalidParam {
                name: "cx/cy/dist",
                got: format!("{} {} {:?}", self.cx, self.cy, self.dist),
                expected: "finite values",
            });
        }
        Ok(())
    }

    /// Distorts normalised coordinates (Brown–Conrady / rational), with `∂(x_d,y_d)/∂(x,y)` and
    /// `∂(x_d,y_d)/∂dist` (2×8, OpenCV coefficient order).
    fn distort_brown(&self, x: f64, y: f64) -> (Vector2<f64>, Matrix2<f64>, SMatrix<f64, 2, 8>) {
        let d = &self.dist;
        let (k1, k2, p1, p2, k3) = (d[0], d[1], d[2], d[3], d[4]);
        let rational = self.model == DistortionModel::Rational;
        let (k4, k5, k6) = if rational {
            (d[5], d[6], d[7])
        } else {
            (0.0, 0.0, 0.0)
        };
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let num = 1.0 + k1 * r2 + k2 * r4 + k3 * r6;
        let den = 1.0 + k4 * r2 + k5 * r4 + k6 * r6;
        let iden = 1.0 / den;
        let radial = num * iden;
        let dnum = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4;
        let dden = k4 + 2.0 * k5 * r2 + 3.0 * k6 * r4;
        let dr = (dnum * den - num * dden) * iden * iden; // ∂radial/∂r²
        let xy = x * y;
        let xd = x * radial + 2.0 * p1 * xy + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * xy;
        let j = Matrix2::new(
            radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x,
            2.0 * xy * dr + 2.0 * p1 * x + 2.0 * p2 * y,
            2.0 * xy * dr + 2.0 * p1 * x + 2.0 * p2 * y,
            radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x,
        );
        let mut jd = SMatrix::<f64, 2, 8>::zeros();
        let drad = [r2 * iden, r4 * iden, r6 * iden];
        jd[(0, 0)] = x * drad[0];
        jd[(1, 0)] = y * drad[0];
        jd[(0, 1)] = x * drad[1];
        jd[(1, 1)] = y * drad[1];
        jd[(0, 4)] = x * drad[2];
        jd[(1, 4)] = y * drad[2];
        jd[(0, 2)] = 2.0 * xy;
        jd[(1, 2)] = r2 + 2.0 * y * y;
        jd[(0, 3)] = r2 + 2.0 * x * x;
        jd[(1, 3)] = 2.0 * xy;
        if rational {
            let q = -num * iden * iden;
            for (col, rp) in [(5, r2), (6, r4), (7, r6)] {
                jd[(0, col)] = x * q * rp;
                jd[(1, col)] = y * q * rp;
            }
        }
        (Vector2::new(xd, yd), j, jd)
    }

    /// `θ_d(θ)` of the fisheye model and its derivative.
    fn kb_theta_d(&self, theta: f64) -> (f64, f64) {
        let d = &self.dist;
        let t2 = theta * theta;
        let t4 = t2 * t2;
        let t6 = t4 * t2;
        let t8 = t4 * t4;
        let poly = 1.0 + d[0] * t2 + d[1] * t4 + d[2] * t6 + d[3] * t8;
        let dpoly = 1.0 + 3.0 * d[0] * t2 + 5.0 * d[1] * t4 + 7.0 * d[2] * t6 + 9.0 * d[3] * t8;
        (theta * poly, dpoly)
    }

    /// Maps normalised undistorted coordinates `(x, y)` (i.e. the ray `(x, y, 1)`) to pixels.
    ///
    /// For Kannala–Brandt this is the ray `(x, y, 1)`. Used for undistortion maps.
    pub fn project_normalized(&self, x: f64, y: f64) -> Point2<f64> {
        let (xd, yd) = match self.model {
            DistortionModel::None => (x, y),
            DistortionModel::BrownConrady | DistortionModel::Rational => {
                let (v, _, _) = self.distort_brown(x, y);
                (v.x, v.y)
            }
            DistortionModel::KannalaBrandt => {
                let r = (x * x + y * y).sqrt();
                if r < 1e-12 {
                    (x, y)
                } else {
                    let (td, _) = self.kb_theta_d(r.atan());
                    (x * td / r, y * td / r)
                }
            }
        };
        Point2::new(self.fx * xd + self.cx, self.fy * yd + self.cy)
    }

    /// Projects a point of the camera frame to pixels; `None` behind the camera or outside the
    /// model's domain.
    pub fn project(&self, p: &Vector3<f64>) -> Option<Point2<f64>> {
        self.project_with_jacobian(p).map(|(q, _, _)| q)
    }

    /// [`Camera::project`] plus `dq_dp` (2×3) and `dq_dintrinsics` (2×[`MAX_PARAMS`], in the
    /// order of [`Camera::params`]; unused columns zero).
    pub fn project_with_jacobian(
        &self,
        p: &Vector3<f64>,
    ) -> Option<(Point2<f64>, Matrix2x3<f64>, IntrinsicsJacobian)> {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
            return None;
        }
        let mut dq_di = IntrinsicsJacobian::zeros();
        // Normalised distorted coordinates, ∂/∂P (2×3) and ∂/∂dist (2×8).
        let (nd, dn_dp, dn_ddist) = match self.model {
            DistortionModel::KannalaBrandt => {
                let (xx, yy, zz) = (p.x, p.y, p.z);
                let rho2 = xx * xx + yy * yy;
                let rho = rho2.sqrt();
                if rho <= 1e-12 * zz.abs().max(1e-300) {
                    if zz <= 0.0 {
                        return None;
                    }
                    let iz = 1.0 / zz;
                    let j = Matrix2x3::new(iz, 0.0, -xx * iz * iz, 0.0, iz, -yy * iz * iz);
                    (
                        Vector2::new(xx * iz, yy * iz),
                        j,
                        SMatrix::<f64, 2, 8>::zeros(),
                    )
                } else {
                    let theta = rho.atan2(zz);
                    if theta >= KB_MAX_THETA {
                        return None;
                    }
                    let (td, dtd) = self.kb_theta_d(theta);
                    if dtd <= 0.0 {
                        // θ_d is no longer increasing: outside the invertible domain.
                        return None;
                    }
                    let s = td / rho;
                    let l2 = rho2 + zz * zz;
                    let dth = Vector3::new(xx * zz / (rho * l2), yy * zz / (rho * l2), -rho / l2);
                    let drho = Vector3::new(xx / rho, yy / rho, 0.0);
                    let ds = dth * (dtd / rho) - drho * (td / rho2);
                    let mut j = Matrix2x3::zeros();
                    j.set_row(0, &(ds * xx).transpose());
                    j.set_row(1, &(ds * yy).transpose());
                    j[(0, 0)] += s;
                    j[(1, 1)] += s;
                    let mut jd = SMatrix::<f64, 2, 8>::zeros();
                    let mut tp = theta * theta * theta;
                    for k in 0..4 {
                        jd[(0, k)] = xx * tp / rho;
                        jd[(1, k)] = yy * tp / rho;
                        tp *= theta * theta;
                    }
                    (Vector2::new(s * xx, s * yy), j, jd)
                }
            }
            _ => {
                if p.z <= 0.0 {
                    return None;
                }
                let iz = 1.0 / p.z;
                let (x, y) = (p.x * iz, p.y * iz);
                let dxy_dp = Matrix2x3::new(iz, 0.0, -x * iz, 0.0, iz, -y * iz);
                if self.model == DistortionModel::None {
                    (Vector2::new(x, y), dxy_dp, SMatrix::<f64, 2, 8>::zeros())
                } else {
                    let (v, j, jd) = self.distort_brown(x, y);
                    (v, j * dxy_dp, jd)
                }
            }
        };
        let q = Point2::new(self.fx * nd.x + self.cx, self.fy * nd.y + self.cy);
        if !(q.x.is_finite() && q.y.is_finite()) {
            return None;
        }
        let mut dq_dp = dn_dp;
        dq_dp.row_mut(0).scale_mut(self.fx);
        dq_dp.row_mut(1).scale_mut(self.fy);
        dq_di[(0, 0)] = nd.x;
        dq_di[(1, 1)] = nd.y;
        dq_di[(0, 2)] = 1.0;
        dq_di[(1, 3)] = 1.0;
        for k in 0..self.model.num_coeffs() {
            dq_di[(0, 4 + k)] = self.fx * dn_ddist[(0, k)];
            dq_di[(1, 4 + k)] = self.fy * dn_ddist[(1, k)];
        }
        Some((q, dq_dp, dq_di))
    }

    /// Removes distortion from a pixel: the normalised coordinates `(x, y)` of the ray
    /// `(x, y, 1)` that projects to `q` (OpenCV `undistortPoints` without `R`/`P`).
    ///
    /// Newton's method on the 2-D distortion map, started at the distorted coordinates. It
    /// reports [`NotConverged`] instead of returning a wrong point: when the iteration does not
    /// reach 1e-9 px, or lands where the distortion map folds (its Jacobian is not positive),
    /// or (fisheye) the pixel lies beyond the largest angle the model maps.
    pub fn undistort_point(&self, q: &Point2<f64>) -> Result<Point2<f64>, NotConverged> {
        let target = Vector2::new((q.x - self.cx) / self.fx, (q.y - self.cy) / self.fy);
        let fail = |iterations, residual_px| NotConverged {
            iterations,
            residual_px,
        };
        if !(target.x.is_finite() && target.y.is_finite()) {
            return Err(fail(0, f64::INFINITY));
        }
        match self.model {
            DistortionModel::None => Ok(Point2::new(target.x, target.y)),
            DistortionModel::BrownConrady | DistortionModel::Rational => {
                let scale = self.fx.abs().max(self.fy.abs());
                let mut xy = target;
                let mut res_px = f64::INFINITY;
                for it in 0..UNDISTORT_MAX_ITERS {
                    let (v, j, _) = self.distort_brown(xy.x, xy.y);
                    let e = v - target;
                    res_px = e.norm() * scale;
                    if !res_px.is_finite() {
                        return Err(fail(it, res_px));
                    }
                    if res_px < UNDISTORT_TOL_PX {
                        if j.determinant() <= 0.0 || j[(0, 0)] <= 0.0 || j[(1, 1)] <= 0.0 {
                            return Err(fail(it, res_px));
                        }
                        return Ok(Point2::new(xy.x, xy.y));
                    }
                    let Some(step) = j.try_inverse().map(|ji| ji * e) else {
                        return Err(fail(it, res_px));
                    };
                    // Damp steps that would jump far (the map folds at large radii).
                    let limit = 0.5 * (1.0 + xy.norm());
                    let step = if step.norm() > limit {
                        step * (limit / step.norm())
                    } else {
                        step
                    };
                    xy -= step;
                }
                Err(fail(UNDISTORT_MAX_ITERS, res_px))
            }
            DistortionModel::KannalaBrandt => {
                let rd = target.norm();
                if rd < 1e-15 {
                    return Ok(Point2::new(target.x, target.y));
                }
                let theta = self.kb_solve_theta(rd)?;
                if theta >= std::f64::consts::FRAC_PI_2 {
                    // The ray exists (see `unproject`) but has no (x, y, 1) form.
                    return Err(fail(0, 0.0));
                }
                let r = theta.tan();
                Ok(Point2::new(target.x * r / rd, target.y * r / rd))
            }
        }
    }

    /// Solves `θ_d(θ) = rd` for θ in `[0, π)` by Newton with bisection safeguard.
    fn kb_solve_theta(&self, rd: f64) -> Result<f64, NotConverged> {
        let scale = self.fx.abs().max(self.fy.abs());
        let mut theta = rd.min(1.5);
        let mut res = f64::INFINITY;
        for it in 0..UNDISTORT_MAX_ITERS {
            let (td, dtd) = self.kb_theta_d(theta);
            let e = td - rd;
            res = e.abs() * scale;
            if res < UNDISTORT_TOL_PX {
                if dtd <= 0.0 {
                    return Err(NotConverged {
                        iterations: it,
                        residual_px: res,
                    });
                }
                return Ok(theta);
            }
            if dtd <= 0.0 || !dtd.is_finite() {
                return Err(NotConverged {
                    iterations: it,
                    residual_px: res,
                });
            }
            theta = (theta - e / dtd).clamp(0.0, KB_MAX_THETA);
        }
        Err(NotConverged {
            iterations: UNDISTORT_MAX_ITERS,
            residual_px: res,
        })
    }

    /// The ray (unit vector in the camera frame) that projects to `q`; see
    /// [`Camera::undistort_point`] for the failure cases.
    pub fn unproject(&self, q: &Point2<f64>) -> Result<Vector3<f64>, NotConverged> {
        if self.model == DistortionModel::KannalaBrandt {
            let t = Vector2::new((q.x - self.cx) / self.fx, (q.y - self.cy) / self.fy);
            let rd = t.norm();
            if !rd.is_finite() {
                return Err(NotConverged {
                    iterations: 0,
                    residual_px: f64::INFINITY,
                });
            }
            if rd < 1e-15 {
                return Ok(Vector3::z());
            }
            let theta = self.kb_solve_theta(rd)?;
            let s = theta.sin() / rd;
            return Ok(Vector3::new(t.x * s, t.y * s, theta.cos()));
        }
        let n = self.undistort_point(q)?;
        Ok(Vector3::new(n.x, n.y, 1.0).normalize())
    }
}

#[cfg(test)]
mod tests {
    //! Jacobians are compared with central differences (step 1e-6 relative): truncation error
    //! O(h²) and rounding ε·|q|/h ≈ 1e-16·1e3/1e-6 = 1e-7 px per unit, so 1e-4 absolute on
    //! pixel-scale derivatives (and relative 1e-6 on large ones) separates a wrong formula
    //! (errors of order the derivative) from numerical noise. Round trips use the unprojection
    //! tolerance of 1e-9 px, checked with margin at 1e-6 px.
    use super::*;
    use proptest::prelude::*;

    fn cameras() -> Vec<Camera> {
        let bc = [-0.265, -0.0466, 0.0018, -0.0003, 0.252];
        let rat = [0.3, -0.1, 0.001, -0.002, 0.02, 0.6, -0.05, 0.03];
        let kb = [0.05, -0.01, 0.003, -0.0005];
        vec![
            Camera::pinhole(536.0, 535.0, 342.0, 235.0),
            Camera::with_distortion(
                DistortionModel::BrownConrady,
                536.0,
                535.0,
                342.0,
                235.0,
                &bc,
            )
            .unwrap(),
            Camera::with_distortion(DistortionModel::Rational, 600.0, 610.0, 320.0, 240.0, &rat)
                .unwrap(),
            Camera::with_distortion(
                DistortionModel::KannalaBrandt,
                300.0,
                301.0,
                640.0,
                400.0,
                &kb,
            )
            .unwrap(),
        ]
    }

    fn check_jacobians(cam: &Camera, p: &Vector3<f64>) -> Result<(), TestCaseError> {
        let Some((_, dq_dp, dq_di)) = cam.project_with_jacobian(p) else {
            return Ok(());
        };
        for k in 0..3 {
            let h = 1e-6 * p.norm().max(1e-3);
            let (mut a, mut b) = (*p, *p);
            a[k] += h;
            b[k] -= h;
            let (Some(qa), Some(qb)) = (cam.project(&a), cam.project(&b)) else {
                continue;
            };
            let fd = (qa - qb) / (2.0 * h);
            let an = dq_dp.column(k);
            let err = (fd - an).norm();
            prop_assert!(
                err < 1e-4 + 1e-6 * an.norm(),
                "dq_dp col {k}: fd {fd} an {an}"
            );
        }
        let params = cam.params();
        for k in 0..cam.num_params() {
            let h = 1e-6 * params[k].abs().max(1e-2);
            let (mut a, mut b) = (params.clone(), params.clone());
            a[k] += h;
            b[k] -= h;
            let ca = Camera::from_params(cam.model, &a).unwrap();
            let cb = Camera::from_params(cam.model, &b).unwrap();
            let (Some(qa), Some(qb)) = (ca.project(p), cb.project(p)) else {
                continue;
            };
            let fd = (qa - qb) / (2.0 * h);
            let an = dq_di.column(k);
            let err = (fd - an).norm();
            prop_assert!(
                err < 1e-4 + 1e-6 * an.norm(),
                "dq_di col {k}: fd {fd} an {an}"
            );
        }
        for k in cam.num_params()..MAX_PARAMS {
            prop_assert!(dq_di.column(k).norm() == 0.0);
        }
        Ok(())
    }

    proptest! {
        #[test]
        fn jacobians_match_finite_differences(
            x in -0.6..0.6f64, y in -0.45..0.45f64, z in 0.2..5.0f64, which in 0usize..4
        ) {
            let cam = cameras()[which];
            check_jacobians(&cam, &Vector3::new(x * z, y * z, z))?;
        }

        #[test]
        fn fisheye_jacobian_wide_angles(th in 0.0..2.0f64, phi in 0.0..std::f64::consts::TAU, d in 0.5..3.0f64) {
            let cam = cameras()[3];
            let p = Vector3::new(th.sin() * phi.cos(), th.sin() * phi.sin(), th.cos()) * d;
            check_jacobians(&cam, &p)?;
            let q = cam.project(&p).unwrap();
            let ray = cam.unproject(&q).unwrap();
            prop_assert!((ray - p.normalize()).norm() < 1e-6, "{ray} vs {p}");
        }

        #[test]
        fn undistort_round_trip(x in -0.5..0.5f64, y in -0.4..0.4f64, which in 0usize..4) {
            let cam = cameras()[which];
            let q = cam.project(&Vector3::new(x, y, 1.0)).unwrap();
            let n = cam.undistort_point(&q).unwrap();
            let back = cam.project(&Vector3::new(n.x, n.y, 1.0)).unwrap();
            prop_assert!((back - q).norm() < 1e-6, "{back} vs {q}");
            prop_assert!((n.x - x).abs() < 1e-8 && (n.y - y).abs() < 1e-8);
        }
    }

    #[test]
    fn behind_camera_is_none() {
        for cam in cameras().iter().take(3) {
            assert!(cam.project(&Vector3::new(0.1, 0.1, -1.0)).is_none());
            assert!(cam.project(&Vector3::new(0.1, 0.1, 0.0)).is_none());
        }
        assert!(
            cameras()[3]
                .project(&Vector3::new(0.0, 0.0, -1.0))
                .is_none()
        );
        assert!(
            cameras()[3]
                .project(&Vector3::new(1.0, 0.0, -0.3))
                .is_some()
        );
    }

    #[test]
    fn undistort_reports_non_convergence_beyond_the_fold() {
        // With k1 = -0.5 the radial map x·(1 − 0.5 r²) peaks at r = √(2/3) (x_d ≈ 0.544):
        // a distorted radius beyond that has no preimage.
        let cam = Camera::with_distortion(
            DistortionModel::BrownConrady,
            500.0,
            500.0,
            0.0,
            0.0,
            &[-0.5, 0.0, 0.0, 0.0, 0.0],
        )
        .unwrap();
        let far = Point2::new(500.0 * 0.7, 0.0);
        assert!(cam.undistort_point(&far).is_err());
        let near = Point2::new(500.0 * 0.4, 0.0);
        assert!(cam.undistort_point(&near).is_ok());
    }

    #[test]
    fn opencv_project_points_reference() {
        // cv2.projectPoints(np.array([[0.1, -0.2, 1.0]]), 0, 0, K, D) with K = [[536,0,342],
        // [0,535,235],[0,0,1]], D = [-0.265, -0.0466, 0.0018, -0.0003, 0.252], computed by hand
        // from OpenCV's formula: r² = 0.05, radial = 1 − 0.01325 − 0.0001165 + 0.0000315
        // = 0.986665; x_d = 0.0986665 + 2·0.0018·(−0.02) − 0.0003·(0.05 + 0.02) = 0.0985735,
        // y_d = −0.197333 + 0.0018·(0.05 + 0.08) − 0.0006·(−0.02) = −0.197087.
        let cam = cameras()[1];
        let q = cam.project(&Vector3::new(0.1, -0.2, 1.0)).unwrap();
        assert!((q.x - (536.0 * 0.0985735 + 342.0)).abs() < 1e-3, "{q}");
        assert!((q.y - (535.0 * -0.197087 + 235.0)).abs() < 1e-3, "{q}");
    }

    #[test]
    fn from_params_rejects_bad_lengths_and_values() {
        assert!(Camera::from_params(DistortionModel::BrownConrady, &[1.0; 4]).is_err());
        assert!(Camera::from_params(DistortionModel::None, &[1.0, 1.0, f64::NAN, 0.0]).is_err());
        assert!(Camera::pinhole(-1.0, 1.0, 0.0, 0.0).validate().is_err());
    }
}
