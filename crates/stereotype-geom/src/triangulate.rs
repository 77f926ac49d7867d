//! Triangulation: linear (DLT, Hartley & Zisserman §12.2) from two 3×4 projection matrices,
//! midpoint of two rays, and depth from a rectified disparity (`Z = f·B / (d + doffs)`,
//! DESIGN.md §3: `d = x_left − x_right`, millimetres).

use nalgebra::{Matrix3x4, Matrix4, Point2, Point3, Vector3};

/// Linear triangulation of one point seen at `x1` by `p1` and `x2` by `p2` (pixels).
/// `None` when the point is at infinity or the input is not finite.
#[must_use]
pub fn triangulate_linear(
    p1: &Matrix3x4<f64>,
    p2: &Matrix3x4<f64>,
    x1: &Point2<f64>,
    x2: &Point2<f64>,
) -> Option<Point3<f64>> {
    let mut a = Matrix4::zeros();
    for (r, (p, x)) in [(p1, x1), (p2, x2)].iter().enumerate() {
        a.set_row(2 * r, &(p.row(2) * x.x - p.row(0)));
        a.set_row(2 * r + 1, &(p.row(2) * x.y - p.row(1)));
    }
    // Row scaling for conditioning.
    for i in 0..4 {
        let n = a.row(i).norm();
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        a.set_row(i, &(a.row(i) / n));
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t?;
    let imin = svd.singular_values.imin();
    let h = vt.row(imin);
    if h[3].abs() < 1e-12 * h.norm() {
        return None;
    }
    let p = Point3::new(h[0] / h[3], h[1] / h[3], h[2] / h[3]);
    p.coords.iter().all(|v| v.is_finite()).then_some(p)
}

/// Midpoint of the shortest segment between rays `c1 + s·d1` and `c2 + t·d2`. `None` for
/// (nearly) parallel rays.
#[must_use]
pub fn triangulate_midpoint(
    c1: &Point3<f64>,
    d1: &Vector3<f64>,
    c2: &Point3<f64>,
    d2: &Vector3<f64>,
) -> Option<Point3<f64>> {
    let w = c1 - c2;
    let (a, b, c) = (d1.dot(d1), d1.dot(d2), d2.dot(d2));
    let (d, e) = (d1.dot(&w), d2.dot(&w));
    let den = a * c - b * b;
    if den.is_nan() || den <= 1e-12 * a * c {
        return None;
    }
    let s = (b * e - c * d) / den;
    let t = (a * e - b * d) / den;
    let p = Point3::from((c1.coords + d1 * s + c2.coords + d2 * t) * 0.5);
    p.coords.iter().all(|v| v.is_finite()).then_some(p)
}

/// A rectified pair's geometry for [`point_from_disparity`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RectifiedGeometry {
    /// Focal length, pixels (both cameras after rectification).
    pub f_px: f64,
    /// Principal point of the left camera, pixels.
    pub cx: f64,
    /// Principal point row, pixels.
    pub cy: f64,
    /// Baseline, mm (> 0).
    pub baseline_mm: f64,
    /// `cx_right − cx_left`, pixels (Middlebury `doffs`; 0 for OpenCV `CALIB_ZERO_DISPARITY`).
    pub doffs_px: f64,
}

/// The 3-D point (left camera frame, mm) of pixel `(x, y)` with disparity `d` (px).
/// `None` when `d + doffs ≤ 0` or any value is not finite.
#[must_use]
pub fn point_from_disparity(g: &RectifiedGeometry, x: f64, y: f64, d: f64) -> Option<Point3<f64>> {
    let den = d + g.doffs_px;
    let ok = den > 0.0 && g.f_px > 0.0 && g.baseline_mm > 0.0 && x.is_finite() && y.is_finite();
    if !ok {
        return None;
    }
    let z = g.f_px * g.baseline_mm / den;
    let p = Point3::new((x - g.cx) * z / g.f_px, (y - g.cy) * z / g.f_px, z);
    p.coords.iter().all(|v| v.is_finite()).then_some(p)
}
