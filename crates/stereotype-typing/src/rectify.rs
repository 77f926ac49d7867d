//! Stage 1: rectification maps from the rig, computed once, applied to the used rows only.
//!
//! [`StereoRectifier`] keeps the full-size OpenCV-style maps (`initUndistortRectifyMap`) and a
//! fixed-point copy of the part in use (the region of interest, ROI), so per frame it remaps only
//! the rows the keyboard and the hands above it can occupy.

// `!(x > t)` is deliberate throughout: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use nalgebra::{Point3, Vector3};
use stereotype_calib::{
    FixedMap, Rectification, RectifyParams, RemapMap, Rig, rectify_map, remap_fixed_rgb,
    stereo_rectify,
};
use stereotype_core::{Image, ImageView, Rect, Rgb8, Size};

use crate::TypingError;

/// The rectified pair as one ideal horizontal stereo camera (left = reference, mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StereoGeometry {
    /// Focal length of both rectified views (px).
    pub f: f64,
    /// Principal point x of the rectified left view (px).
    pub cx: f64,
    /// Principal point y of both rectified views (px).
    pub cy: f64,
    /// `cx_left − cx_right` (px): the disparity of a point at infinity.
    pub doffs: f64,
    /// Distance between the optical centres (mm, > 0).
    pub baseline_mm: f64,
    /// Size of the rectified images.
    pub size: Size,
}

impl StereoGeometry {
    /// The 3D point (rectified left camera frame, mm) seen at `(x, y)` with disparity `d`;
    /// `None` at or beyond infinity.
    #[must_use]
    pub fn point(&self, x: f64, y: f64, d: f64) -> Option<Point3<f64>> {
        let dd = d - self.doffs;
        if !(dd > 1e-6) {
            return None;
        }
        let z = self.f * self.baseline_mm / dd;
        Some(Point3::new(
            (x - self.cx) * z / self.f,
            (y - self.cy) * z / self.f,
            z,
        ))
    }

    /// Projection of a rectified-left-frame point into the left view, with its disparity.
    #[must_use]
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        if !(p.z > 1e-6) {
            return None;
        }
        let x = self.cx + self.f * p.x / p.z;
        let y = self.cy + self.f * p.y / p.z;
        Some((x, y, self.f * self.baseline_mm / p.z + self.doffs))
    }

    /// Unit direction of the viewing ray through left pixel `(x, y)`.
    #[must_use]
    pub fn ray(&self, x: f64, y: f64) -> Vector3<f64> {
        Vector3::new((x - self.cx) / self.f, (y - self.cy) / self.f, 1.0).normalize()
    }
}

/// Rectifies stereo frames of one rig: maps once, remap per frame over the rows in use.
#[derive(Clone, Debug)]
pub struct StereoRectifier {
    geometry: StereoGeometry,
    full: [RemapMap; 2],
    roi: Rect,
    fixed: [FixedMap; 2],
}

fn crop_map(map: &RemapMap, roi: Rect) -> RemapMap {
    let crop = |img: &Image<f32>| {
        Image::from_fn(roi.width, roi.height, |x, y| img.row(y + roi.y)[x + roi.x])
    };
    RemapMap {
        map_x: crop(&map.map_x),
        map_y: crop(&map.map_y),
    }
}

impl StereoRectifier {
    /// Builds the maps for frames of `size` from `rig` (its R1 R2 P1 P2 when present, else
    /// OpenCV `stereoRectify` with alpha 0).
    ///
    /// # Errors
    /// [`TypingError::RigMismatch`] when the rig was calibrated for another image size or is a
    /// vertical rig; calibration errors as [`TypingError::Calib`].
    pub fn new(rig: &Rig, size: Size) -> Result<Self, TypingError> {
        if rig.image_size != size {
            return Err(TypingError::RigMismatch {
                reason: format!(
                    "the rig is calibrated for {}x{} images but the frames are {}x{}",
                    rig.image_size.width, rig.image_size.height, size.width, size.height
                ),
            });
        }
        let rect: Rectification = match rig.rectification {
            Some(r) => r,
            None => stereo_rectify(
                &rig.left,
                &rig.right,
                &rig.right_from_left,
                size,
                &RectifyParams::default(),
            )?,
        };
        if rect.vertical {
            return Err(TypingError::RigMismatch {
                reason: "a vertical rig (baseline along y) is not supported by the typing system"
                    .into(),
            });
        }
        let f = rect.p1[(0, 0)];
        let tx = -rect.p2[(0, 3)] / rect.p2[(0, 0)];
        if !(f > 0.0 && tx.abs() > 1e-6) {
            return Err(TypingError::RigMismatch {
                reason: format!("P1/P2 give focal {f} px and baseline {tx} mm"),
            });
        }
        // A right camera on the right gives T_x < 0 in OpenCV's convention, i.e. P2[0,3] < 0.
        let geometry = StereoGeometry {
            f,
            cx: rect.p1[(0, 2)],
            cy: rect.p1[(1, 2)],
            doffs: rect.p1[(0, 2)] - rect.p2[(0, 2)],
            baseline_mm: tx.abs(),
            size: rect.size,
        };
        let k1 = rect.p1.fixed_view::<3, 3>(0, 0).into_owned();
        let k2 = rect.p2.fixed_view::<3, 3>(0, 0).into_owned();
        let full = [
            rectify_map(&rig.left, &rect.r1, &k1, rect.size)?,
            rectify_map(&rig.right, &rect.r2, &k2, rect.size)?,
        ];
        let roi = Rect::new(0, 0, rect.size.width, rect.size.height);
        let fixed = [FixedMap::from_map(&full[0]), FixedMap::from_map(&full[1])];
        Ok(Self {
            geometry,
            full,
            roi,
            fixed,
        })
    }

    /// The rectified camera.
    #[must_use]
    pub fn geometry(&self) -> &StereoGeometry {
        &self.geometry
    }

    /// The region of the rectified images that [`Self::rectify`] produces.
    #[must_use]
    pub fn roi(&self) -> Rect {
        self.roi
    }

    /// Restricts rectification to `roi` (clipped to the image); both views use the same rows
    /// and columns, so a pixel's disparity is the same in ROI and full coordinates.
    pub fn set_roi(&mut self, roi: Rect) {
        let s = self.geometry.size;
        let x0 = roi.x.min(s.width - 1);
        let y0 = roi.y.min(s.height - 1);
        let roi = Rect::new(
            x0,
            y0,
            roi.width.clamp(1, s.width - x0),
            roi.height.clamp(1, s.height - y0),
        );
        if roi == self.roi {
            return;
        }
        self.roi = roi;
        self.fixed = [
            FixedMap::from_map(&crop_map(&self.full[0], roi)),
            FixedMap::from_map(&crop_map(&self.full[1], roi)),
        ];
    }

    /// Rectifies the ROI of both views into `left` and `right` (resized to the ROI when needed).
    ///
    /// # Errors
    /// [`TypingError::RigMismatch`] when a view is not the rig's size.
    pub fn rectify(
        &self,
        src_left: &ImageView<'_, Rgb8>,
        src_right: &ImageView<'_, Rgb8>,
        left: &mut Image<Rgb8>,
        right: &mut Image<Rgb8>,
    ) -> Result<(), TypingError> {
        let s = self.geometry.size;
        for v in [src_left, src_right] {
            if v.size() != s {
                return Err(TypingError::RigMismatch {
                    reason: format!(
                        "a frame is {}x{}, the rig's images are {}x{}",
                        v.width(),
                        v.height(),
                        s.width,
                        s.height
                    ),
                });
            }
        }
        for (src, dst, map) in [
            (src_left, &mut *left, &self.fixed[0]),
            (src_right, &mut *right, &self.fixed[1]),
        ] {
            if dst.width() != self.roi.width || dst.height() != self.roi.height {
                *dst = Image::new(self.roi.width, self.roi.height);
            }
            remap_fixed_rgb(src, map, &mut dst.view_mut(), [0, 0, 0])?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    //! The geometry's point/project pair must be exact inverses (analytic), and the ROI crop
    //! must reproduce the full rectification pixel for pixel (same maps, same fixed-point path).
    use super::*;
    use stereotype_calib::Camera;
    use stereotype_geom::pose::Pose;

    fn rig() -> Rig {
        let cam = Camera::pinhole(500.0, 500.0, 159.5, 119.5);
        let right_from_left =
            Pose::new(nalgebra::Matrix3::identity(), Vector3::new(-60.0, 0.0, 0.0));
        Rig {
            left: cam,
            right: cam,
            right_from_left,
            essential: nalgebra::Matrix3::zeros(),
            fundamental: nalgebra::Matrix3::zeros(),
            rectification: None,
            image_size: Size::new(320, 240),
        }
    }

    #[test]
    fn rig_for_another_size_is_refused() {
        let e = StereoRectifier::new(&rig(), Size::new(640, 480)).unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("320x240") && msg.contains("640x480"), "{msg}");
    }

    #[test]
    fn point_and_project_are_inverse() {
        let r = StereoRectifier::new(&rig(), Size::new(320, 240)).unwrap();
        let g = r.geometry();
        assert!((g.baseline_mm - 60.0).abs() < 1e-9);
        let p = g.point(100.25, 80.5, 42.0).unwrap();
        let (x, y, d) = g.project(&p).unwrap();
        assert!((x - 100.25).abs() < 1e-9 && (y - 80.5).abs() < 1e-9 && (d - 42.0).abs() < 1e-9);
        assert!(g.point(10.0, 10.0, g.doffs).is_none());
    }

    #[test]
    fn roi_matches_full_rectification() {
        let mut r = StereoRectifier::new(&rig(), Size::new(320, 240)).unwrap();
        let src = Image::<Rgb8>::from_fn(320, 240, |x, y| {
            [
                (x * 7 % 251) as u8,
                (y * 5 % 253) as u8,
                ((x + y) % 256) as u8,
            ]
        });
        let (mut fl, mut fr) = (Image::new(1, 1), Image::new(1, 1));
        r.rectify(&src.view(), &src.view(), &mut fl, &mut fr)
            .unwrap();
        r.set_roi(Rect::new(30, 50, 200, 100));
        let (mut l, mut rr) = (Image::new(1, 1), Image::new(1, 1));
        r.rectify(&src.view(), &src.view(), &mut l, &mut rr)
            .unwrap();
        assert_eq!((l.width(), l.height()), (200, 100));
        for y in 0..100 {
            assert_eq!(l.row(y), &fl.row(y + 50)[30..230]);
        }
        let wrong = Image::<Rgb8>::new(100, 100);
        assert!(
            r.rectify(&wrong.view(), &src.view(), &mut l, &mut rr)
                .is_err()
        );
    }
}
