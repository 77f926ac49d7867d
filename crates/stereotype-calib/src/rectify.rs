//! Bouguet's stereo rectification (OpenCV `stereoRectify`) and rectification maps
//! (`initUndistortRectifyMap`).
//!
//! The rectifying rotations split `right_from_left` in half (each camera turns by half the
//! relative rotation), then rotate both so the baseline lies along x (or y for a vertical rig,
//! chosen by the larger baseline component). The common focal length is the mean of the two
//! focal lengths across the baseline (OpenCV ≥ 4); the principal points centre the undistorted
//! image corners. `alpha` (0: only valid pixels, 1: all source pixels) scales the focal length
//! between the inscribed and circumscribed rectangles of the rectified image, as OpenCV.
//!
//! For parity with OpenCV, the image corners and border samples used for the principal point,
//! `alpha` scaling and ROIs are undistorted with OpenCV's 5-iteration fixed-point scheme
//! (`undistortPoints`' default); maps use the exact forward projection.

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Point2, Vector3};
use stereotype_core::{Image, Rect, Size};
use stereotype_geom::{Pose, rotation};

use crate::CalibError;
use crate::camera::{Camera, DistortionModel};

/// Options of [`stereo_rectify`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RectifyParams {
    /// Free scaling in `[0, 1]`; `None` is OpenCV's `alpha = −1` (no scaling).
    pub alpha: Option<f64>,
    /// Size of the rectified images (`None`: the input size).
    pub new_size: Option<Size>,
    /// OpenCV `CALIB_ZERO_DISPARITY` (its default): the same principal point in both views.
    pub zero_disparity: bool,
}

impl Default for RectifyParams {
    fn default() -> Self {
        // cv2.stereoRectify defaults: flags = CALIB_ZERO_DISPARITY, alpha = -1, newImageSize = (0, 0).
        Self {
            alpha: None,
            new_size: None,
            zero_disparity: true,
        }
    }
}

impl RectifyParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), CalibError> {
        if let Some(a) = self.alpha
            && !(0.0..=1.0).contains(&a)
        {
            return Err(CalibError::InvalidParam {
                name: "alpha",
                got: a.to_string(),
                expected: "0..=1",
            });
        }
        if let Some(s) = self.new_size
            && (s.width == 0 || s.height == 0)
        {
            return Err(CalibError::InvalidParam {
                name: "new_size",
                got: format!("{}x{}", s.width, s.height),
                expected: "a non-empty size",
            });
        }
        Ok(())
    }
}

/// The result of [`stereo_rectify`] (OpenCV's R1 R2 P1 P2 Q and ROIs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rectification {
    /// Rotation from the left camera frame to the rectified left frame.
    pub r1: Matrix3<f64>,
    /// Rotation from the right camera frame to the rectified right frame.
    pub r2: Matrix3<f64>,
    /// Projection of the rectified left camera (3×4).
    pub p1: Matrix3x4<f64>,
    /// Projection of the rectified right camera; `P2[(0,3)] = Tx·f` (horizontal rig).
    pub p2: Matrix3x4<f64>,
    /// Disparity-to-depth matrix: `[x y d 1]ᵀ ↦ [X Y Z W]ᵀ`.
    pub q: Matrix4<f64>,
    /// Valid (all-source-pixels) region of the rectified left image.
    pub roi1: Rect,
    /// Valid region of the rectified right image.
    pub roi2: Rect,
    /// True for a vertical rig (baseline mostly along y).
    pub vertical: bool,
    /// Size of the rectified images.
    pub size: Size,
}

/// OpenCV's default `undistortPoints` (5 fixed-point iterations), to normalised coordinates.
fn undistort_opencv5(cam: &Camera, q: Point2<f64>) -> Point2<f64> {
    let x0 = (q.x - cam.cx) / cam.fx;
    let y0 = (q.y - cam.cy) / cam.fy;
    match cam.model {
        DistortionModel::None => Point2::new(x0, y0),
        DistortionModel::KannalaBrandt => cam.undistort_point(&q).unwrap_or(Point2::new(x0, y0)),
        DistortionModel::BrownConrady | DistortionModel::Rational => {
            let k = &cam.dist;
            let (k4, k5, k6) = if cam.model == DistortionModel::Rational {
                (k[5], k[6], k[7])
            } else {
                (0.0, 0.0, 0.0)
            };
            let (mut x, mut y) = (x0, y0);
            for _ in 0..5 {
                let r2 = x * x + y * y;
                let icdist = (1.0 + ((k6 * r2 + k5) * r2 + k4) * r2)
                    / (1.0 + ((k[4] * r2 + k[1]) * r2 + k[0]) * r2);
                if icdist < 0.0 {
                    return Point2::new(x0, y0);
                }
                let dx = 2.0 * k[2] * x * y + k[3] * (r2 + 2.0 * x * x);
                let dy = k[2] * (r2 + 2.0 * y * y) + 2.0 * k[3] * x * y;
                x = (x0 - dx) * icdist;
                y = (y0 - dy) * icdist;
            }
            Point2::new(x, y)
        }
    }
}

/// Undistorts, rotates by `r` and projects with the 3×3 part of `p` (OpenCV `undistortPoints`
/// with R and P).
fn undistort_rectify_point(
    cam: &Camera,
    r: &Matrix3<f64>,
    p: &Matrix3<f64>,
    q: Point2<f64>,
) -> Point2<f64> {
    let n = undistort_opencv5(cam, q);
    let v = p * (r * Vector3::new(n.x, n.y, 1.0));
    Point2::new(v.x / v.z, v.y / v.z)
}

/// Inner (inscribed) and outer rectangles `(x, y, w, h)` of the rectified image area
/// (OpenCV `icvGetRectangles`, 9×9 samples).
fn rectangles(
    cam: &Camera,
    r: &Matrix3<f64>,
    p: &Matrix3<f64>,
    size: Size,
) -> ([f64; 4], [f64; 4]) {
    const N: usize = 9;
    let (mut ix0, mut ix1, mut iy0, mut iy1) = (f64::MIN, f64::MAX, f64::MIN, f64::MAX);
    let (mut ox0, mut ox1, mut oy0, mut oy1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for y in 0..N {
        for x in 0..N {
            let q = Point2::new(
                (x * (size.width - 1)) as f64 / (N - 1) as f64,
                (y * (size.height - 1)) as f64 / (N - 1) as f64,
            );
            let pt = undistort_rectify_point(cam, r, p, q);
            ox0 = ox0.min(pt.x);
            ox1 = ox1.max(pt.x);
            oy0 = oy0.min(pt.y);
            oy1 = oy1.max(pt.y);
            if x == 0 {
                ix0 = ix0.max(pt.x);
            }
            if x == N - 1 {
                ix1 = ix1.min(pt.x);
            }
            if y == 0 {
                iy0 = iy0.max(pt.y);
            }
            if y == N - 1 {
                iy1 = iy1.min(pt.y);
            }
        }
    }
    (
        [ix0, iy0, ix1 - ix0, iy1 - iy0],
        [ox0, oy0, ox1 - ox0, oy1 - oy0],
    )
}

fn projection(f: f64, cx: f64, cy: f64) -> Matrix3x4<f64> {
    Matrix3x4::new(f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0)
}

/// Bouguet rectification of a calibrated rig (OpenCV `stereoRectify`).
pub fn stereo_rectify(
    left: &Camera,
    right: &Camera,
    right_from_left: &Pose,
    size: Size,
    params: &RectifyParams,
) -> Result<Rectification, CalibError> {
    params.validate()?;
    left.validate()?;
    right.validate()?;
    if size.width == 0 || size.height == 0 {
        return Err(CalibError::InvalidParam {
            name: "image size",
            got: "0".into(),
            expected: "a non-empty size",
        });
    }
    let tvec = right_from_left.translation;
    if tvec.norm() <= 0.0 || !tvec.norm().is_finite() {
        return Err(CalibError::InvalidParam {
            name: "T",
            got: format!("{tvec:?}"),
            expected: "a non-zero finite baseline",
        });
    }
    let om = rotation::log(&right_from_left.rotation) * -0.5;
    let r_r = rotation::exp(&om);
    let t = r_r * tvec;
    let idx = if t.x.abs() > t.y.abs() { 0 } else { 1 };
    let c = t[idx];
    let nt = t.norm();
    let mut uu = Vector3::zeros();
    uu[idx] = if c > 0.0 { 1.0 } else { -1.0 };
    let mut ww = t.cross(&uu);
    let nw = ww.norm();
    if nw > 0.0 {
        ww *= (c.abs() / nt).clamp(-1.0, 1.0).acos() / nw;
    }
    let wr = rotation::exp(&ww);
    let r1 = wr * r_r.transpose();
    let r2 = wr * r_r;
    let t2 = r2 * tvec;
    let (nx, ny) = (size.width as f64, size.height as f64);
    let new_size = params.new_size.unwrap_or(size);
    // OpenCV ≥ 4: the mean of the two focal lengths across the baseline, scaled to the new size.
    let ratio = if idx == 1 {
        new_size.width as f64 / nx / 2.0
    } else {
        new_size.height as f64 / ny / 2.0
    };
    let fc_new = if idx == 0 {
        left.fy + right.fy
    } else {
        left.fx + right.fx
    } * ratio;
    let (hx, hy) = ((nx - 1.0) / 2.0, (ny - 1.0) / 2.0);
    let mut cc = [Point2::origin(); 2];
    for (k, (cam, r)) in [(left, &r1), (right, &r2)].into_iter().enumerate() {
        let mut avg = Vector3::zeros();
        for (x, y) in [
            (0.0, 0.0),
            (nx - 1.0, 0.0),
            (0.0, ny - 1.0),
            (nx - 1.0, ny - 1.0),
        ] {
            let n = undistort_opencv5(cam, Point2::new(x, y));
            let v = r * Vector3::new(n.x, n.y, 1.0);
            avg += Vector3::new(v.x / v.z * fc_new, v.y / v.z * fc_new, 0.0);
        }
        avg /= 4.0;
        cc[k] = Point2::new(hx - avg.x, hy - avg.y);
    }
    if params.zero_disparity {
        let m = Point2::from((cc[0].coords + cc[1].coords) * 0.5);
        cc = [m, m];
    } else if idx == 0 {
        let m = 0.5 * (cc[0].y + cc[1].y);
        cc[0].y = m;
        cc[1].y = m;
    } else {
        let m = 0.5 * (cc[0].x + cc[1].x);
        cc[0].x = m;
        cc[1].x = m;
    }
    let p1 = projection(fc_new, cc[0].x, cc[0].y);
    let p2 = projection(fc_new, cc[1].x, cc[1].y);
    let (inner1, outer1) = rectangles(left, &r1, &p1.fixed_view::<3, 3>(0, 0).into_owned(), size);
    let (inner2, outer2) = rectangles(right, &r2, &p2.fixed_view::<3, 3>(0, 0).into_owned(), size);
    let (nw_, nh_) = (new_size.width as f64, new_size.height as f64);
    let (cx1_0, cy1_0, cx2_0, cy2_0) = (cc[0].x, cc[0].y, cc[1].x, cc[1].y);
    let cx1 = nw_ * cx1_0 / nx;
    let cy1 = nh_ * cy1_0 / ny;
    let cx2 = nw_ * cx2_0 / nx;
    let cy2 = nh_ * cy2_0 / ny;
    let mut s = 1.0;
    if let Some(alpha) = params.alpha {
        let lim = |r: &[f64; 4], cx: f64, cy: f64, cx0: f64, cy0: f64| {
            [
                cx / (cx0 - r[0]),
                cy / (cy0 - r[1]),
                (nw_ - 1.0 - cx) / (r[0] + r[2] - cx0),
                (nh_ - 1.0 - cy) / (r[1] + r[3] - cy0),
            ]
        };
        let s0 = lim(&inner1, cx1, cy1, cx1_0, cy1_0)
            .into_iter()
            .chain(lim(&inner2, cx2, cy2, cx2_0, cy2_0))
            .fold(f64::MIN, f64::max);
        let s1 = lim(&outer1, cx1, cy1, cx1_0, cy1_0)
            .into_iter()
            .chain(lim(&outer2, cx2, cy2, cx2_0, cy2_0))
            .fold(f64::MAX, f64::min);
        s = s0 * (1.0 - alpha) + s1 * alpha;
    }
    let fc = fc_new * s;
    let p1 = projection(fc, cx1, cy1);
    let mut p2 = projection(fc, cx2, cy2);
    p2[(idx, 3)] = t2[idx] * fc;
    let full = Rect::new(0, 0, new_size.width, new_size.height);
    let roi = |r: &[f64; 4], cx: f64, cy: f64, cx0: f64, cy0: f64| {
        let x = ((r[0] - cx0) * s + cx).ceil();
        let y = ((r[1] - cy0) * s + cy).ceil();
        let w = (r[2] * s).floor();
        let h = (r[3] * s).floor();
        intersect(x, y, w, h, full)
    };
    let roi1 = roi(&inner1, cx1, cy1, cx1_0, cy1_0);
    let roi2 = roi(&inner2, cx2, cy2, cx2_0, cy2_0);
    let dc = if idx == 0 { cx1 - cx2 } else { cy1 - cy2 };
    let q = Matrix4::new(
        1.0,
        0.0,
        0.0,
        -cx1,
        0.0,
        1.0,
        0.0,
        -cy1,
        0.0,
        0.0,
        0.0,
        fc,
        0.0,
        0.0,
        -1.0 / t2[idx],
        dc / t2[idx],
    );
    Ok(Rectification {
        r1,
        r2,
        p1,
        p2,
        q,
        roi1,
        roi2,
        vertical: idx == 1,
        size: new_size,
    })
}

fn intersect(x: f64, y: f64, w: f64, h: f64, full: Rect) -> Rect {
    let x0 = x.max(0.0);
    let y0 = y.max(0.0);
    let x1 = (x + w).min(full.width as f64);
    let y1 = (y + h).min(full.height as f64);
    if !(x1 > x0 && y1 > y0) {
        return Rect::new(0, 0, 0, 0);
    }
    Rect::new(
        x0 as usize,
        y0 as usize,
        (x1 - x0) as usize,
        (y1 - y0) as usize,
    )
}

/// Per-pixel source coordinates for [`crate::remap::remap`]: `dst(x, y) = src(map_x, map_y)`;
/// pixels with no source (ray behind a fisheye) hold −1.
#[derive(Clone, Debug, PartialEq)]
pub struct RemapMap {
    /// Source x per destination pixel.
    pub map_x: Image<f32>,
    /// Source y per destination pixel.
    pub map_y: Image<f32>,
}

/// OpenCV `initUndistortRectifyMap`: the map from the rectified (or undistorted) image with
/// projection `new_k` and rotation `r` (rectified from camera) back to the distorted source.
pub fn rectify_map(
    cam: &Camera,
    r: &Matrix3<f64>,
    new_k: &Matrix3<f64>,
    size: Size,
) -> Result<RemapMap, CalibError> {
    cam.validate()?;
    let ir = (new_k * r).try_inverse().ok_or(CalibError::InvalidParam {
        name: "new camera matrix * R",
        got: format!("{new_k} {r}"),
        expected: "an invertible matrix",
    })?;
    let (w, h) = (size.width, size.height);
    let mut map_x = Image::<f32>::new(w, h);
    let mut map_y = Image::<f32>::new(w, h);
    for y in 0..h {
        let mx = map_x.row_mut(y);
        for (x, m) in mx.iter_mut().enumerate() {
            let v = ir * Vector3::new(x as f64, y as f64, 1.0);
            *m = if v.z > 0.0 {
                cam.project_normalized(v.x / v.z, v.y / v.z).x as f32
            } else {
                -1.0
            };
        }
        let my = map_y.row_mut(y);
        for (x, m) in my.iter_mut().enumerate() {
            let v = ir * Vector3::new(x as f64, y as f64, 1.0);
            *m = if v.z > 0.0 {
                cam.project_normalized(v.x / v.z, v.y / v.z).y as f32
            } else {
                -1.0
            };
        }
    }
    Ok(RemapMap { map_x, map_y })
}

/// Maps a distorted pixel of a rig camera to its rectified position (OpenCV `undistortPoints`
/// with R and P), exact undistortion. `None` if undistortion does not converge.
pub fn rectify_point(
    cam: &Camera,
    r: &Matrix3<f64>,
    p: &Matrix3x4<f64>,
    q: &Point2<f64>,
) -> Option<Point2<f64>> {
    let n = cam.undistort_point(q).ok()?;
    let v = p.fixed_view::<3, 3>(0, 0) * (r * Vector3::new(n.x, n.y, 1.0));
    (v.z > 0.0).then(|| Point2::new(v.x / v.z, v.y / v.z))
}
