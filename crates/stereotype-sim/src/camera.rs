//! The simulator's own pinhole camera with Brown–Conrady distortion (OpenCV's 5-coefficient
//! model `k1 k2 p1 p2 k3`), the stereo rig and its Bouguet rectification. This is a small
//! internal model until `stereotype-calib`'s is used; the conventions are OpenCV's, so the
//! numbers in `rig.yaml` mean what `cv2` expects.

use serde::Serialize;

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
    /// Distorts normalised coordinates `(x, y)` (OpenCV's `projectPoints` model).
    #[must_use]
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Projects a point in this camera's frame to distorted pixel coordinates; `None` behind the
    /// camera (z ≤ 1 mm).
    #[must_use]
    pub fn project(&self, p: V3) -> Option<(f64, f64)> {
        if p.z <= 1.0 {
            return None;
        }
        let (xd, yd) = self.distort(p.x / p.z, p.y / p.z);
        Some((self.fx * xd + self.cx, self.fy * yd + self.cy))
    }

    /// The normalised undistorted coordinates `(x, y)` (ray `(x, y, 1)`) of distorted pixel
    /// `(u, v)`, by Newton iterations on the distortion model; `None` if they do not converge
    /// to 1e-10 (far outside the model's domain).
    #[must_use]
    pub fn unproject(&self, u: f64, v: f64) -> Option<(f64, f64)> {
        let xd = (u - self.cx) / self.fx;
        let yd = (v - self.cy) / self.fy;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let (fx, fy) = self.distort(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if ex.abs() < 1e-12 && ey.abs() < 1e-12 {
                return Some((x, y));
            }
            // Numerical Jacobian of the distortion (2×2).
            let h = 1e-7;
            let (ax, ay) = self.distort(x + h, y);
            let (bx, by) = self.distort(x, y + h);
            let (j00, j10, j01, j11) = ((ax - fx) / h, (ay - fy) / h, (bx - fx) / h, (by - fy) / h);
            let det = j00 * j11 - j01 * j10;
            if det.abs() < 1e-12 {
                return None;
            }
            x -= (j11 * ex - j01 * ey) / det;
            y -= (-j10 * ex + j00 * ey) / det;
        }
        let (fx, fy) = self.distort(x, y);
        ((fx - xd).abs() < 1e-10 && (fy - yd).abs() < 1e-10).then_some((x, y))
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
    use super::*;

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

    /// Unprojection inverts projection to 1e-9 px over the image (Newton converges
    /// quadratically; the bound is far above the 1e-12 stopping rule).
    #[test]
    fn unproject_inverts_project() {
        let c = cam();
        for (u, v) in [(0.0, 0.0), (639.0, 479.0), (320.0, 240.0), (100.0, 400.0)] {
            let (x, y) = c.unproject(u, v).unwrap();
            let (pu, pv) = c.project(v3(x, y, 1.0) * 500.0).unwrap();
            assert!(
                (pu - u).abs() < 1e-9 && (pv - v).abs() < 1e-9,
                "{u},{v} → {pu},{pv}"
            );
        }
    }

    /// After rectification, a point projects to the same row in both views and its
    /// disparity is f·B/Z (exact up to rounding).
    #[test]
    fn rectification_aligns_rows() {
        let r = M3::from_rotation_vector(v3(0.01, -0.02, 0.005));
        let rig = Rig {
            left: cam(),
            right: cam(),
            right_from_left: Pose {
                r,
                t: v3(-60.0, 0.8, -0.5),
            },
        };
        let rect = rig.rectify();
        assert!((rect.baseline - (60.0f64 * 60.0 + 0.64 + 0.25).sqrt()).abs() < 1e-12);
        for p in [v3(10.0, -20.0, 400.0), v3(-100.0, 50.0, 650.0)] {
            let pl = rect.r1 * p;
            let pr = rect.r2 * rig.right_from_left.apply(p);
            let (yl, yr) = (pl.y / pl.z, pr.y / pr.z);
            assert!((yl - yr).abs() < 1e-12);
            assert!((pl.z - pr.z).abs() < 1e-9);
            let d = rect.f * (pl.x / pl.z - pr.x / pr.z);
            assert!((d - rect.f * rect.baseline / pl.z).abs() < 1e-9);
        }
    }
}
