//! The simulator's serialisable camera (pinhole + Brown–Conrady `k1 k2 p1 p2 k3`, the fields
//! written to `truth.json` and `rig.yaml`), the stereo rig and its rectification.
//!
//! The lens model itself is `stereotype-calib`'s: [`Camera::project`] and
//! [`Camera::unproject`] delegate to [`stereotype_calib::Camera`] built from the fields
//! ([`Camera::to_calib`]), so the truth is rendered through exactly the model that calibration
//! estimates, in OpenCV's conventions. [`Rig::rectify`] is Bouguet's construction, whose
//! rotations equal calib's `stereo_rectify` (tested).

use nalgebra::{Point2, Vector3};
use serde::Serialize;
use stereotype_calib::camera::{Camera as CalibCamera, DistortionModel};

use crate::math::{M3, Pose, V3, v3};

/// A pinhole camera with Brown–Conrady distortion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Camera {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Focal length in x (pixels).
    pub fx: f64,
    /// Focal length in y (pixels).
    pub fy: f64,
    /// Principal point x (pixels, pixel centres at integers).
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
    /// `[k1, k2, p1, p2, k3]` as OpenCV orders them.
    pub dist: [f64; 5],
}

impl Camera {
    /// The same camera as a [`stereotype_calib::Camera`] (Brown–Conrady, the five coefficients
    /// of `dist`): the model every projection and undistortion here delegates to.
    #[must_use]
    pub fn to_calib(&self) -> CalibCamera {
        let mut dist = [0.0; 8];
        dist[..5].copy_from_slice(&self.dist);
        CalibCamera {
            model: DistortionModel::BrownConrady,
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            dist,
        }
    }

    /// Distorts normalised coordinates `(x, y)` (OpenCV's `projectPoints` model), through
    /// [`CalibCamera::project_normalized`] (exact up to the rounding of the pixel affine map).
    #[must_use]
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let q = self.to_calib().project_normalized(x, y);
        ((q.x - self.cx) / self.fx, (q.y - self.cy) / self.fy)
    }

    /// Projects a point in this camera's frame to distorted pixel coordinates with
    /// [`CalibCamera::project`]; `None` behind the camera (z ≤ 1 mm: the simulator never
    /// looks at anything closer) or where calib's model is undefined.
    #[must_use]
    pub fn project(&self, p: V3) -> Option<(f64, f64)> {
        if p.z <= 1.0 {
            return None;
        }
        self.to_calib()
            .project(&Vector3::new(p.x, p.y, p.z))
            .map(|q| (q.x, q.y))
    }

    /// The normalised undistorted coordinates `(x, y)` (ray `(x, y, 1)`) of distorted pixel
    /// `(u, v)`, by [`CalibCamera::undistort_point`] (Newton to 1e-9 px); `None` where that
    /// reports [`stereotype_calib::NotConverged`] (beyond the fold of the distortion map).
    #[must_use]
    pub fn unproject(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        self.to_calib()
            .undistort_point(&Point2::new(u, v))
            .ok()
            .map(|n| (n.x, n.y))
    }

    /// The camera matrix `K` row-major.
    #[must_use]
    pub fn k(&self) -> [[f64; 3]; 3] {
        [
            [self.fx, 0.0, self.cx],
            [0.0, self.fy, self.cy],
            [0.0, 0.0, 1.0],
        ]
    }
}

/// Two cameras and the pose of the right one relative to the left (the reference).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rig {
    /// The left (reference) camera.
    pub left: Camera,
    /// The right camera.
    pub right: Camera,
    /// `p_right = R · p_left + T` (OpenCV's `R`, `T` from `stereoCalibrate`), mm.
    pub right_from_left: Pose,
}

/// The rectified pair: rotations of the rectified frames and the common pinhole camera.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Rectification {
    /// `R1`: rectified-left from left camera.
    pub r1: M3,
    /// `R2`: rectified-right from right camera.
    pub r2: M3,
    /// Common focal length of the rectified views (pixels).
    pub f: f64,
    /// Common principal point x.
    pub cx: f64,
    /// Common principal point y.
    pub cy: f64,
    /// Baseline (mm): the rectified right camera sits at `(baseline, 0, 0)` in rectified-left.
    pub baseline: f64,
}

impl Rectification {
    /// `P1` (3×4).
    #[must_use]
    pub fn p1(&self) -> [[f64; 4]; 3] {
        [
            [self.f, 0.0, self.cx, 0.0],
            [0.0, self.f, self.cy, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ]
    }
    /// `P2` (3×4): `P2[0][3] = −f·B` as OpenCV writes it.
    #[must_use]
    pub fn p2(&self) -> [[f64; 4]; 3] {
        let mut p = self.p1();
        p[0][3] = -self.f * self.baseline;
        p
    }
    /// `Q` (4×4), OpenCV's disparity-to-depth matrix for equal principal points.
    #[must_use]
    pub fn q(&self) -> [[f64; 4]; 4] {
        [
            [1.0, 0.0, 0.0, -self.cx],
            [0.0, 1.0, 0.0, -self.cy],
            [0.0, 0.0, 0.0, self.f],
            [0.0, 0.0, 1.0 / self.baseline, 0.0],
        ]
    }
}

impl Rig {
    /// Bouguet's rectification (as OpenCV `stereoRectify` with `alpha = -1` scaling left out):
    /// split the relative rotation in half, then turn both so the baseline lies along +x. The
    /// common focal length is the smaller of the two `fy`, the principal point the mean.
    ///
    /// The rotations are those of [`stereotype_calib::stereo_rectify`] (tested to 1e-12); the
    /// rectified camera is the simulator's own (calib's, like OpenCV ≥ 4, takes the mean `fy`
    /// and centres the undistorted image corners; see docs/algorithms/sim.md).
    #[must_use]
    pub fn rectify(&self) -> Rectification {
        let om = self.right_from_left.r.to_rotation_vector();
        let r_r = M3::from_rotation_vector(om * -0.5);
        let t = r_r * self.right_from_left.t;
        // Rotate t onto the x axis (t points to −x for a right camera to the right).
        let ux = if t.x > 0.0 {
            v3(1.0, 0.0, 0.0)
        } else {
            v3(-1.0, 0.0, 0.0)
        };
        let ww = t.cross(ux);
        let nt = t.norm();
        let angle = (t.x.abs() / nt).clamp(-1.0, 1.0).acos();
        let w_r = if ww.norm() > 1e-15 {
            M3::rotation(ww, angle)
        } else {
            M3::IDENTITY
        };
        let r1 = w_r * r_r.transpose();
        let r2 = w_r * r_r;
        let f = self.left.fy.min(self.right.fy);
        let cx = 0.5 * (self.left.cx + self.right.cx);
        let cy = 0.5 * (self.left.cy + self.right.cy);
        Rectification {
            r1,
            r2,
            f,
            cx,
            cy,
            baseline: nt,
        }
    }

    /// The essential matrix `E = [T]× R`.
    #[must_use]
    pub fn essential(&self) -> M3 {
        let t = self.right_from_left.t;
        let tx = M3([[0.0, -t.z, t.y], [t.z, 0.0, -t.x], [-t.y, t.x, 0.0]]);
        tx * self.right_from_left.r
    }

    /// The fundamental matrix `F = K2⁻ᵀ E K1⁻¹` (for undistorted pixels), scaled so `F[2][2]`
    /// is 1 where it is not near zero, as OpenCV does.
    #[must_use]
    pub fn fundamental(&self) -> M3 {
        let kinv = |c: &Camera| {
            M3([
                [1.0 / c.fx, 0.0, -c.cx / c.fx],
                [0.0, 1.0 / c.fy, -c.cy / c.fy],
                [0.0, 0.0, 1.0],
            ])
        };
        let f = kinv(&self.right).transpose() * self.essential() * kinv(&self.left);
        let s = f.0[2][2];
        if s.abs() > 1e-12 {
            M3(f.0.map(|r| r.map(|v| v / s)))
        } else {
            f
        }
    }
}

#[cfg(test)]
mod tests {
    //! The lens model is calib's, so the checks are (a) that the delegation is exact: the sim's
    //! projection equals `stereotype_calib::Camera::project` and OpenCV's written-out formula to
    //! 1e-9 px (both are the same double-precision arithmetic up to a few ulps of ~500 px, i.e.
    //! ~1e-13 px; 1e-9 px leaves margin and still catches any wrong coefficient, whose effect is
    //! ≥ 1e-6 px), (b) that unprojection round-trips to 1e-9 px (calib's Newton stops at
    //! 1e-9 px of reprojection error), and (c) that the simulator's Bouguet rotations equal
    //! calib's `stereo_rectify` to 1e-12 and align rows to 1e-12 (rotations of unit vectors:
    //! rounding is ~1e-16 per operation).
    use super::*;
    use nalgebra::Matrix3;

    fn cam() -> Camera {
        Camera {
            width: 640,
            height: 480,
            fx: 520.0,
            fy: 521.0,
            cx: 319.5,
            cy: 239.5,
            dist: [-0.12, 0.05, 0.001, -0.0005, -0.01],
        }
    }

    /// OpenCV `projectPoints` written out (the simulator's model before it used calib's).
    fn opencv_project(c: &Camera, p: V3) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = c.dist;
        let (x, y) = (p.x / p.z, p.y / p.z);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        (c.fx * xd + c.cx, c.fy * yd + c.cy)
    }

    #[test]
    fn projection_is_calibs_and_opencvs() {
        let c = cam();
        let cc = c.to_calib();
        for i in 0..21 {
            for j in 0..17 {
                let p = v3(
                    -0.6 + 0.06 * f64::from(i),
                    -0.45 + 0.05625 * f64::from(j),
                    1.0,
                ) * (300.0 + 20.0 * f64::from(i + j));
                let (u, v) = c.project(p).unwrap();
                let q = cc.project(&Vector3::new(p.x, p.y, p.z)).unwrap();
                assert!((u - q.x).abs() < 1e-9 && (v - q.y).abs() < 1e-9);
                let (ou, ov) = opencv_project(&c, p);
                assert!((u - ou).abs() < 1e-9 && (v - ov).abs() < 1e-9, "{p:?}");
                let (xd, yd) = c.distort(p.x / p.z, p.y / p.z);
                assert!((c.fx * xd + c.cx - u).abs() < 1e-9);
                assert!((c.fy * yd + c.cy - v).abs() < 1e-9);
            }
        }
        assert!(c.project(v3(1.0, 1.0, 0.5)).is_none());
        assert!(c.project(v3(1.0, 1.0, -100.0)).is_none());
    }

    /// Unprojection inverts projection to 1e-9 px over the whole image, corners included.
    #[test]
    fn unproject_inverts_project() {
        let c = cam();
        for yi in 0..=12 {
            for xi in 0..=16 {
                let (u, v) = (f64::from(xi) * 639.0 / 16.0, f64::from(yi) * 479.0 / 12.0);
                let (x, y) = c.unproject(u, v).unwrap();
                let (pu, pv) = c.project(v3(x, y, 1.0) * 500.0).unwrap();
                assert!(
                    (pu - u).abs() < 1e-9 && (pv - v).abs() < 1e-9,
                    "{u},{v} → {pu},{pv}"
                );
            }
        }
    }

    /// Beyond the fold of the distortion map there is no ray: `None`, not a wrong point.
    #[test]
    fn unproject_reports_no_ray_beyond_the_fold() {
        let c = Camera {
            dist: [-0.5, 0.0, 0.0, 0.0, 0.0],
            ..cam()
        };
        // x·(1 − 0.5 x²) peaks at x_d ≈ 0.544: u = cx + 0.7·fx has no preimage.
        assert!(c.unproject(c.cx + 0.7 * c.fx, c.cy).is_none());
        assert!(c.unproject(c.cx + 0.4 * c.fx, c.cy).is_some());
    }

    fn rig() -> Rig {
        let right = Camera {
            fx: 524.0,
            fy: 523.0,
            cx: 322.0,
            cy: 241.0,
            ..cam()
        };
        Rig {
            left: cam(),
            right,
            right_from_left: Pose {
                r: M3::from_rotation_vector(v3(0.01, -0.02, 0.005)),
                t: v3(-60.0, 0.8, -0.5),
            },
        }
    }

    /// After rectification, a point projects to the same row in both views and its
    /// disparity is f·B/Z (exact up to rounding); f is the smaller of the two fy.
    #[test]
    fn rectification_aligns_rows() {
        let rig = rig();
        let rect = rig.rectify();
        assert!((rect.baseline - (60.0f64 * 60.0 + 0.64 + 0.25).sqrt()).abs() < 1e-12);
        assert!((rect.f - 521.0).abs() < 1e-12);
        for p in [v3(10.0, -20.0, 400.0), v3(-100.0, 50.0, 650.0)] {
            let pl = rect.r1 * p;
            let pr = rect.r2 * rig.right_from_left.apply(p);
            let (yl, yr) = (pl.y / pl.z, pr.y / pr.z);
            assert!((yl - yr).abs() < 1e-12);
            assert!((pl.z - pr.z).abs() < 1e-9);
            let d = rect.f * (pl.x / pl.z - pr.x / pr.z);
            assert!((d - rect.f * rect.baseline / pl.z).abs() < 1e-9);
        }
        // The rectified right camera sits at (B, 0, 0) in rectified-left (render_rectified).
        let centre = rect.r1 * rig.right_from_left.inverse().t;
        assert!(
            (centre - v3(rect.baseline, 0.0, 0.0)).norm() < 1e-9,
            "{centre:?}"
        );
    }

    /// The simulator's rotations are calib's `stereo_rectify` (OpenCV's `stereoRectify`)
    /// rotations: the same Bouguet construction.
    #[test]
    fn rectification_rotations_are_calibs() {
        let rig = rig();
        let rect = rig.rectify();
        let m = |m: &M3| Matrix3::from_fn(|i, j| m.0[i][j]);
        let t = rig.right_from_left.t;
        let pose =
            stereotype_geom::Pose::new(m(&rig.right_from_left.r), Vector3::new(t.x, t.y, t.z));
        let c = stereotype_calib::rectify::stereo_rectify(
            &rig.left.to_calib(),
            &rig.right.to_calib(),
            &pose,
            stereotype_core::Size::new(rig.left.width, rig.left.height),
            &stereotype_calib::rectify::RectifyParams::default(),
        )
        .unwrap();
        assert!(
            (m(&rect.r1) - c.r1).abs().max() < 1e-12,
            "{:?} vs {}",
            rect.r1,
            c.r1
        );
        assert!(
            (m(&rect.r2) - c.r2).abs().max() < 1e-12,
            "{:?} vs {}",
            rect.r2,
            c.r2
        );
    }
}
