//! Disparity outputs: OpenCV 16× fixed point, depth, 3D points through a 4×4 `Q`, binary PLY.

use std::io::Write;

use stereotype_core::{Image, ImageView, Rgb8};

use crate::error::{StereoError, invalid};

/// OpenCV's fixed point (`StereoMatcher::DISP_SHIFT = 4`): `round(16·d)`, with invalid pixels set
/// to OpenCV's `(min_disparity − 1)·16`.
#[must_use]
pub fn to_fixed_q4(disp: &ImageView<'_, f32>, min_disparity: i32) -> Image<i16> {
    let inv = ((min_disparity - 1) * 16).clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16;
    disp.map(|d| {
        if d.is_finite() {
            (d * 16.0)
                .round()
                .clamp(f32::from(i16::MIN), f32::from(i16::MAX)) as i16
        } else {
            inv
        }
    })
}

/// The inverse of [`to_fixed_q4`]: values ≤ `(min_disparity − 1)·16` become NaN.
#[must_use]
pub fn from_fixed_q4(disp: &ImageView<'_, i16>, min_disparity: i32) -> Image<f32> {
    let inv = (min_disparity - 1) * 16;
    disp.map(|v| {
        if i32::from(v) <= inv {
            f32::NAN
        } else {
            f32::from(v) / 16.0
        }
    })
}

/// Depth `Z = f·B / (d + doffs)` in the unit of `baseline` (mm in Stereotype); NaN where the
/// disparity is NaN or `d + doffs ≤ 0`.
#[must_use]
pub fn depth_from_disparity(
    disp: &ImageView<'_, f32>,
    focal_px: f64,
    baseline: f64,
    doffs_px: f64,
) -> Image<f32> {
    disp.map(|d| {
        let den = f64::from(d) + doffs_px;
        if d.is_finite() && den > 0.0 {
            (focal_px * baseline / den) as f32
        } else {
            f32::NAN
        }
    })
}

/// One reconstructed point: position in the left camera frame and its pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point3 {
    /// x, y, z in the unit of `Q`'s translation (mm for a Stereotype rig).
    pub xyz: [f32; 3],
    /// The left-image pixel.
    pub pixel: [u32; 2],
}

/// OpenCV `reprojectImageTo3D`: `[X Y Z W]ᵀ = Q·[x y d 1]ᵀ`, point `(X, Y, Z)/W`, for every pixel
/// with a finite disparity, `W ≠ 0` and `0 < Z ≤ max_depth`.
#[must_use]
pub fn points_from_disparity(
    disp: &ImageView<'_, f32>,
    q: &[[f64; 4]; 4],
    max_depth: f64,
) -> Vec<Point3> {
    let mut pts = Vec::new();
    for y in 0..disp.height() {
        for (x, &d) in disp.row(y).iter().enumerate() {
            if !d.is_finite() {
                continue;
            }
            let v = [x as f64, y as f64, f64::from(d), 1.0];
            let r: [f64; 4] = std::array::from_fn(|i| (0..4).map(|j| q[i][j] * v[j]).sum());
            if r[3].abs() < 1e-12 {
                continue;
            }
            let (px, py, pz) = (r[0] / r[3], r[1] / r[3], r[2] / r[3]);
            if pz > 0.0 && pz <= max_depth {
                pts.push(Point3 {
                    xyz: [px as f32, py as f32, pz as f32],
                    pixel: [x as u32, y as u32],
                });
            }
        }
    }
    pts
}

/// The `Q` of a rectified pair with focal `f` px, principal point `(cx, cy)`, baseline `b` and
/// `doffs = cx_right − cx_left` px (OpenCV `stereoRectify`'s layout), so `Z = f·b/(d + doffs)`.
#[must_use]
pub fn q_matrix(f: f64, cx: f64, cy: f64, baseline: f64, doffs: f64) -> [[f64; 4]; 4] {
    [
        [1.0, 0.0, 0.0, -cx],
        [0.0, 1.0, 0.0, -cy],
        [0.0, 0.0, 0.0, f],
        [0.0, 0.0, 1.0 / baseline, doffs / baseline],
    ]
}

/// Writes `points` as a binary little-endian PLY with `float x y z` and `uchar red green blue`
/// (the colour of each point's pixel in `colors`, which must cover every pixel).
///
/// # Errors
/// A pixel outside `colors`, or the writer's I/O error.
pub fn write_ply<W: Write>(
    mut w: W,
    points: &[Point3],
    colors: &ImageView<'_, Rgb8>,
) -> Result<(), StereoError> {
    let io = |e: std::io::Error| invalid("ply writer", e, "a writable stream");
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment stereotype disparity\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n",
        points.len()
    )
    .map_err(io)?;
    let mut buf = Vec::with_capacity(points.len() * 15);
    for p in points {
        let c = colors
            .get(p.pixel[0] as usize, p.pixel[1] as usize)
            .ok_or_else(|| {
                invalid(
                    "colors",
                    format!("{}", colors.size()),
                    format!("an image covering pixel {:?}", p.pixel),
                )
            })?;
        for v in p.xyz {
            buf.extend_from_slice(&v.to_le_bytes());
        }
        buf.extend_from_slice(c);
    }
    w.write_all(&buf).map_err(io)
}

#[cfg(test)]
mod tests {
    //! Analytic round trips: depth and `Q` agree with `Z = f·B/(d + doffs)`.
    use super::*;

    #[test]
    fn q_and_depth_agree() {
        let d = Image::from_vec(2, 1, vec![20.0f32, f32::NAN]).unwrap();
        let z = depth_from_disparity(&d.view(), 700.0, 120.0, 5.0);
        assert!((z.get(0, 0).unwrap() - 700.0 * 120.0 / 25.0).abs() < 1e-3);
        assert!(z.get(1, 0).unwrap().is_nan());
        let q = q_matrix(700.0, 1.0, 0.0, 120.0, 5.0);
        let p = points_from_disparity(&d.view(), &q, 1e9);
        assert_eq!(p.len(), 1);
        assert!((p[0].xyz[2] - 3360.0).abs() < 1e-2);
        // x = (u − cx)·Z/f.
        assert!((p[0].xyz[0] - (0.0 - 1.0) * 3360.0 / 700.0).abs() < 1e-3);
    }

    #[test]
    fn fixed_point_round_trip() {
        let d = Image::from_vec(3, 1, vec![1.5f32, f32::NAN, 63.9375]).unwrap();
        let q = to_fixed_q4(&d.view(), 0);
        assert_eq!(q.row(0), &[24, -16, 1023]);
        let back = from_fixed_q4(&q.view(), 0);
        assert_eq!(*back.get(2, 0).unwrap(), 63.9375);
        assert!(back.get(1, 0).unwrap().is_nan());
    }

    #[test]
    fn ply_has_header_and_payload() {
        let pts = [Point3 {
            xyz: [1.0, 2.0, 3.0],
            pixel: [0, 0],
        }];
        let c = Image::filled(1, 1, [9u8, 8, 7]);
        let mut v = Vec::new();
        write_ply(&mut v, &pts, &c.view()).unwrap();
        let head = b"end_header\n";
        let pos = v.windows(head.len()).position(|w| w == head).unwrap() + head.len();
        assert_eq!(v.len() - pos, 15);
        assert_eq!(&v[v.len() - 3..], &[9, 8, 7]);
    }
}
