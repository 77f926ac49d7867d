//! Rotated square crops: the affine map between a model's input pixels and the image, and a
//! bilinear sampler that fills a model input tensor through it.

use stereotype_core::{ImageView, Rgb8};

/// A rotated square region of an image: centre and side in pixels, rotation in radians
/// (positive turns the region's "up" clockwise on screen, MediaPipe's convention, y down).
///
/// Coordinates here use pixel *centres* at integers (the project convention, DESIGN.md §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Roi {
    /// Centre x (px).
    pub cx: f32,
    /// Centre y (px).
    pub cy: f32,
    /// Side (px).
    pub size: f32,
    /// Rotation (rad).
    pub rotation: f32,
}

impl Roi {
    /// The image point of normalised region coordinates `(u, v)` ∈ [0, 1]² (0 = the region's
    /// left/top edge; MediaPipe's normalised coordinates inside a crop).
    #[must_use]
    pub fn to_image(&self, u: f32, v: f32) -> (f32, f32) {
        let (s, c) = self.rotation.sin_cos();
        let (dx, dy) = ((u - 0.5) * self.size, (v - 0.5) * self.size);
        (self.cx + dx * c - dy * s, self.cy + dx * s + dy * c)
    }

    /// The axis-aligned square holding the whole image, for the letterboxed palm input.
    #[must_use]
    pub fn whole_image(width: usize, height: usize) -> Self {
        Self {
            cx: width as f32 / 2.0 - 0.5,
            cy: height as f32 / 2.0 - 0.5,
            size: width.max(height) as f32,
            rotation: 0.0,
        }
    }

    /// The four corners (top-left, top-right, bottom-right, bottom-left of the region).
    #[must_use]
    pub fn corners(&self) -> [(f32, f32); 4] {
        [
            self.to_image(0.0, 0.0),
            self.to_image(1.0, 0.0),
            self.to_image(1.0, 1.0),
            self.to_image(0.0, 1.0),
        ]
    }
}

/// What the sampler reads outside the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Border {
    /// Black (the letterbox padding of the palm input).
    Zero,
    /// The nearest edge pixel (MediaPipe's default for the landmark crop).
    Replicate,
}

/// Fills `out` (`n × n × 3`, values / 255) with the bilinear samples of `img` at the centres of
/// an `n × n` grid laid over `roi`.
pub fn sample_roi(
    img: &ImageView<'_, Rgb8>,
    roi: &Roi,
    n: usize,
    border: Border,
    out: &mut Vec<f32>,
) {
    out.clear();
    out.resize(n * n * 3, 0.0);
    let (w, h) = (img.width() as isize, img.height() as isize);
    if w == 0 || h == 0 || n == 0 {
        return;
    }
    let (s, c) = roi.rotation.sin_cos();
    let step = roi.size / n as f32;
    // Image position of grid pixel (i, j): origin + i·ex + j·ey.
    let (ex, ey) = ((c * step, s * step), (-s * step, c * step));
    let (ox, oy) = roi.to_image(0.5 / n as f32, 0.5 / n as f32);
    let fetch = |x: isize, y: isize| -> Option<Rgb8> {
        if x >= 0 && y >= 0 && x < w && y < h {
            Some(img.row(y as usize)[x as usize])
        } else if border == Border::Replicate {
            Some(img.row(y.clamp(0, h - 1) as usize)[x.clamp(0, w - 1) as usize])
        } else {
            None
        }
    };
    for j in 0..n {
        for i in 0..n {
            let x = ox + i as f32 * ex.0 + j as f32 * ey.0;
            let y = oy + i as f32 * ex.1 + j as f32 * ey.1;
            let (x0, y0) = (x.floor(), y.floor());
            let (fx, fy) = (x - x0, y - y0);
            let (xi, yi) = (x0 as isize, y0 as isize);
            let mut acc = [0.0f32; 3];
            for (dy, wy) in [(0, 1.0 - fy), (1, fy)] {
                for (dx, wx) in [(0, 1.0 - fx), (1, fx)] {
                    if let Some(p) = fetch(xi + dx, yi + dy) {
                        for k in 0..3 {
                            acc[k] += wx * wy * f32::from(p[k]);
                        }
                    }
                }
            }
            let o = &mut out[(j * n + i) * 3..][..3];
            for k in 0..3 {
                o[k] = acc[k] / 255.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An axis-aligned ROI covering the image exactly at the model size reproduces the pixels.
    #[test]
    fn identity_crop_reproduces_pixels() {
        let img =
            stereotype_core::RgbImage::from_fn(8, 8, |x, y| [(x * 20) as u8, (y * 30) as u8, 5]);
        let mut out = Vec::new();
        sample_roi(
            &img.view(),
            &Roi::whole_image(8, 8),
            8,
            Border::Zero,
            &mut out,
        );
        for y in 0..8 {
            for x in 0..8 {
                let p = img.row(y)[x];
                for k in 0..3 {
                    assert!((out[(y * 8 + x) * 3 + k] * 255.0 - f32::from(p[k])).abs() < 1e-3);
                }
            }
        }
    }

    /// A 90° rotation maps the region's right edge onto the image's bottom (y down).
    #[test]
    fn rotation_convention() {
        let r = Roi {
            cx: 10.0,
            cy: 10.0,
            size: 4.0,
            rotation: std::f32::consts::FRAC_PI_2,
        };
        let (x, y) = r.to_image(1.0, 0.5);
        assert!(
            (x - 10.0).abs() < 1e-5 && (y - 12.0).abs() < 1e-5,
            "{x} {y}"
        );
    }
}
