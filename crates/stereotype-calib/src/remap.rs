//! Geometric remapping (`cv::remap`): `dst(x, y) = src(map_x(x, y), map_y(x, y))`.
//!
//! - [`remap`] takes the f32 [`RemapMap`] and works for `u8`, `u16`, `f32` grey and 8-bit RGB,
//!   bilinear or nearest, with a constant border: a bilinear tap outside the source takes the
//!   border value (OpenCV `BORDER_CONSTANT`).
//! - [`FixedMap`] is OpenCV's fixed-point map form (`convertMaps` to `CV_16SC2` + `CV_16UC1`):
//!   integer source coordinates plus a 5-bit × 5-bit sub-pixel index; [`remap_fixed_gray`] / [`remap_fixed_rgb`] use
//!   15-bit integer weights (OpenCV's `INTER_REMAP_COEF_BITS`) for `u8` grey and RGB, which is
//!   what OpenCV itself does for 8-bit images, so results agree with `cv2.remap` to ±1.
//!   They run SIMD kernels (grey: AVX2 or SSE4.1, RGB: SSE4.1, detected at run time) that are
//!   bit-exact with the scalar reference (see `remap_kernels.rs`).
//! - [`remap_fixed_gray_roi`] / [`remap_fixed_rgb_roi`] compute only a rectangle of the output
//!   (the keyboard band of a rectified frame), bit for bit the crop of the full remap.
//!
//! Rows are processed in fixed bands of [`BAND_ROWS`] in parallel (rayon): each output pixel
//! depends only on the map and the source, so results are identical for any thread count.

use rayon::prelude::*;
use stereotype_core::{Image, ImageView, ImageViewMut, Pixel, Rect, Rgb8, Size};

use crate::CalibError;
use crate::rectify::RemapMap;
use crate::remap_kernels::{self as kernels, INTER_TAB, Isa, Rows};

/// Rows per parallel task: 16 rows of 1280 RGB pixels is ~60 KiB of output, large enough to
/// amortise task overhead and small enough to balance 2–16 threads on 720p.
pub const BAND_ROWS: usize = 16;
/// Sub-pixel bits per axis of [`FixedMap`] (OpenCV `INTER_BITS`).
pub const INTER_BITS: u32 = kernels::INTER_BITS;

/// Interpolation of [`remap`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Interpolation {
    /// Nearest source pixel (OpenCV `INTER_NEAREST`; coordinates rounded).
    Nearest,
    /// Bilinear (OpenCV `INTER_LINEAR`).
    #[default]
    Bilinear,
}

/// Pixel types [`remap`] supports.
pub trait RemapPixel: Pixel {
    /// Bilinear blend of four pixels with weights `(1−a)(1−b), a(1−b), (1−a)b, ab`.
    fn blend(p: [Self; 4], a: f32, b: f32) -> Self;
}

fn w4(a: f32, b: f32) -> [f32; 4] {
    [(1.0 - a) * (1.0 - b), a * (1.0 - b), (1.0 - a) * b, a * b]
}

impl RemapPixel for u8 {
    fn blend(p: [u8; 4], a: f32, b: f32) -> u8 {
        let w = w4(a, b);
        let v = w[0] * f32::from(p[0])
            + w[1] * f32::from(p[1])
            + w[2] * f32::from(p[2])
            + w[3] * f32::from(p[3]);
        v.round().clamp(0.0, 255.0) as u8
    }
}
impl RemapPixel for u16 {
    fn blend(p: [u16; 4], a: f32, b: f32) -> u16 {
        let w = w4(a, b);
        let v = w[0] * f32::from(p[0])
            + w[1] * f32::from(p[1])
            + w[2] * f32::from(p[2])
            + w[3] * f32::from(p[3]);
        v.round().clamp(0.0, 65535.0) as u16
    }
}
impl RemapPixel for f32 {
    fn blend(p: [f32; 4], a: f32, b: f32) -> f32 {
        let w = w4(a, b);
        w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + w[3] * p[3]
    }
}
impl RemapPixel for Rgb8 {
    fn blend(p: [Rgb8; 4], a: f32, b: f32) -> Rgb8 {
        let mut o = [0u8; 3];
        for (c, out) in o.iter_mut().enumerate() {
            *out = u8::blend([p[0][c], p[1][c], p[2][c], p[3][c]], a, b);
        }
        o
    }
}

fn check_sizes<P: Pixel>(
    map_w: usize,
    map_h: usize,
    dst: &ImageViewMut<'_, P>,
) -> Result<(), CalibError> {
    if dst.width() != map_w || dst.height() != map_h {
        return Err(CalibError::Mismatch {
            what: "remap destination vs map size",
            a: format!("{}x{}", dst.width(), dst.height()),
            b: format!("{map_w}x{map_h}"),
        });
    }
    Ok(())
}

#[inline]
fn tap<P: Pixel>(src: &ImageView<'_, P>, x: isize, y: isize, border: P) -> P {
    if x >= 0 && y >= 0 && (x as usize) < src.width() && (y as usize) < src.height() {
        src.row(y as usize)[x as usize]
    } else {
        border
    }
}

/// Remaps `src` into `dst` (which must have the map's size) with the f32 map.
pub fn remap<P: RemapPixel>(
    src: &ImageView<'_, P>,
    map: &RemapMap,
    dst: &mut ImageViewMut<'_, P>,
    interp: Interpolation,
    border: P,
) -> Result<(), CalibError> {
    let (mw, mh) = (map.map_x.width(), map.map_x.height());
    if map.map_y.width() != mw || map.map_y.height() != mh {
        return Err(CalibError::Mismatch {
            what: "map_x vs map_y size",
            a: format!("{mw}x{mh}"),
            b: format!("{}x{}", map.map_y.width(), map.map_y.height()),
        });
    }
    check_sizes(mw, mh, dst)?;
    dst.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
        for r in 0..band.height() {
            let (mx, my) = (map.map_x.row(y0 + r), map.map_y.row(y0 + r));
            let out = band.row_mut(r);
            for ((o, &fx), &fy) in out.iter_mut().zip(mx).zip(my) {
                if !(fx.is_finite() && fy.is_finite()) {
                    *o = border;
                    continue;
                }
                *o = match interp {
                    Interpolation::Nearest => {
                        tap(src, fx.round() as isize, fy.round() as isize, border)
                    }
                    Interpolation::Bilinear => {
                        let (x0, y0) = (fx.floor(), fy.floor());
                        let (a, b) = (fx - x0, fy - y0);
                        let (x, y) = (x0 as isize, y0 as isize);
                        let p = [
                            tap(src, x, y, border),
                            tap(src, x + 1, y, border),
                            tap(src, x, y + 1, border),
                            tap(src, x + 1, y + 1, border),
                        ];
                        P::blend(p, a, b)
                    }
                };
            }
        }
    });
    Ok(())
}

/// OpenCV's fixed-point map: per pixel the integer source `(x, y)` (`i16`) and the sub-pixel
/// index `fy·32 + fx` with 5 bits per axis (`u16`).
#[derive(Clone, Debug, PartialEq)]
pub struct FixedMap {
    /// Width of the destination.
    pub width: usize,
    /// Height of the destination.
    pub height: usize,
    /// Integer source coordinates, row-major.
    pub xy: Vec<[i16; 2]>,
    /// Sub-pixel index, row-major.
    pub frac: Vec<u16>,
}

impl FixedMap {
    /// Converts an f32 map (OpenCV `convertMaps(..., CV_16SC2)`: `round(v·32)` split into
    /// integer and fractional parts; out-of-range coordinates saturate to the i16 range).
    pub fn from_map(map: &RemapMap) -> Self {
        let (w, h) = (map.map_x.width(), map.map_x.height());
        let mut xy = Vec::with_capacity(w * h);
        let mut frac = Vec::with_capacity(w * h);
        for y in 0..h {
            for (&fx, &fy) in map.map_x.row(y).iter().zip(map.map_y.row(y)) {
                let s = INTER_TAB as f32;
                let ix = if fx.is_finite() {
                    (fx * s).round().clamp(-1e9, 1e9) as i64
                } else {
                    -(1 << 20)
                };
                let iy = if fy.is_finite() {
                    (fy * s).round().clamp(-1e9, 1e9) as i64
                } else {
                    -(1 << 20)
                };
                let sx = (ix >> INTER_BITS).clamp(i64::from(i16::MIN), i64::from(i16::MAX)) as i16;
                let sy = (iy >> INTER_BITS).clamp(i64::from(i16::MIN), i64::from(i16::MAX)) as i16;
                xy.push([sx, sy]);
                frac.push(
                    (((iy & (INTER_TAB as i64 - 1)) << INTER_BITS) | (ix & (INTER_TAB as i64 - 1)))
                        as u16,
                );
            }
        }
        Self {
            width: w,
            height: h,
            xy,
            frac,
        }
    }
}

fn check_roi(
    roi: Rect,
    map_w: usize,
    map_h: usize,
    dst_w: usize,
    dst_h: usize,
) -> Result<(), CalibError> {
    if !roi.fits_in(Size::new(map_w, map_h)) {
        return Err(CalibError::Mismatch {
            what: "remap region vs map size",
            a: format!("{}x{} at ({}, {})", roi.width, roi.height, roi.x, roi.y),
            b: format!("{map_w}x{map_h}"),
        });
    }
    if dst_w != roi.width || dst_h != roi.height {
        return Err(CalibError::Mismatch {
            what: "remap destination vs region size",
            a: format!("{dst_w}x{dst_h}"),
            b: format!("{}x{}", roi.width, roi.height),
        });
    }
    Ok(())
}

type RowKernel<P> = fn(Isa, &Rows<'_, P>, &[[i16; 2]], &[u16], &mut [P], P);

/// The fixed-point remap of region `roi` of the map's output into `dst` (of the region's size).
fn remap_fixed_impl<P: Pixel>(
    src: &ImageView<'_, P>,
    map: &FixedMap,
    roi: Rect,
    dst: &mut ImageViewMut<'_, P>,
    border: P,
    isa: Isa,
    kernel: RowKernel<P>,
) -> Result<(), CalibError> {
    if map.xy.len() != map.width * map.height || map.frac.len() != map.xy.len() {
        return Err(CalibError::Mismatch {
            what: "fixed map buffers vs size",
            a: format!("{} / {}", map.xy.len(), map.frac.len()),
            b: format!("{}", map.width * map.height),
        });
    }
    check_roi(roi, map.width, map.height, dst.width(), dst.height())?;
    let w = map.width;
    // Row slices once per call: the kernel then indexes rows without recomputing offsets.
    let rows = Rows::new(src.rows().collect());
    dst.par_row_bands_mut(BAND_ROWS).for_each(|(y0, mut band)| {
        for r in 0..band.height() {
            let off = (roi.y + y0 + r) * w + roi.x;
            kernel(
                isa,
                &rows,
                &map.xy[off..off + roi.width],
                &map.frac[off..off + roi.width],
                band.row_mut(r),
                border,
            );
        }
    });
    Ok(())
}

fn full(map: &FixedMap) -> Rect {
    Rect::new(0, 0, map.width, map.height)
}

/// Bilinear remap of an 8-bit grey image with a [`FixedMap`].
pub fn remap_fixed_gray(
    src: &ImageView<'_, u8>,
    map: &FixedMap,
    dst: &mut ImageViewMut<'_, u8>,
    border: u8,
) -> Result<(), CalibError> {
    check_sizes(map.width, map.height, dst)?;
    remap_fixed_impl(
        src,
        map,
        full(map),
        dst,
        border,
        Isa::detect(),
        kernels::gray_row,
    )
}

/// Bilinear remap of an 8-bit RGB image with a [`FixedMap`].
pub fn remap_fixed_rgb(
    src: &ImageView<'_, Rgb8>,
    map: &FixedMap,
    dst: &mut ImageViewMut<'_, Rgb8>,
    border: Rgb8,
) -> Result<(), CalibError> {
    check_sizes(map.width, map.height, dst)?;
    remap_fixed_impl(
        src,
        map,
        full(map),
        dst,
        border,
        Isa::detect(),
        kernels::rgb_row,
    )
}

/// Bilinear remap of region `roi` of the map's output (an 8-bit grey image): `dst` has the
/// region's size and `dst(x, y)` is what [`remap_fixed_gray`] writes at
/// `(roi.x + x, roi.y + y)`, bit for bit. Only the region's map entries and the source pixels
/// they reach are read, so rectifying a keyboard band costs in proportion to the band.
///
/// # Errors
/// [`CalibError::Mismatch`] if `roi` does not fit in the map or `dst` is not `roi`'s size, or
/// the map's buffers disagree with its size.
pub fn remap_fixed_gray_roi(
    src: &ImageView<'_, u8>,
    map: &FixedMap,
    roi: Rect,
    dst: &mut ImageViewMut<'_, u8>,
    border: u8,
) -> Result<(), CalibError> {
    remap_fixed_impl(src, map, roi, dst, border, Isa::detect(), kernels::gray_row)
}

/// Bilinear remap of region `roi` of the map's output (8-bit RGB); see
/// [`remap_fixed_gray_roi`].
///
/// # Errors
/// As [`remap_fixed_gray_roi`].
pub fn remap_fixed_rgb_roi(
    src: &ImageView<'_, Rgb8>,
    map: &FixedMap,
    roi: Rect,
    dst: &mut ImageViewMut<'_, Rgb8>,
    border: Rgb8,
) -> Result<(), CalibError> {
    remap_fixed_impl(src, map, roi, dst, border, Isa::detect(), kernels::rgb_row)
}

/// Convenience: a new image remapped with the f32 map.
pub fn remapped<P: RemapPixel>(
    src: &ImageView<'_, P>,
    map: &RemapMap,
    interp: Interpolation,
    border: P,
) -> Image<P> {
    let mut out = Image::<P>::new(map.map_x.width(), map.map_x.height());
    // Sizes agree by construction.
    let _ = remap(src, map, &mut out.view_mut(), interp, border);
    out
}

#[cfg(test)]
mod tests {
    //! A translation map by (dx, dy) = (0.25, 0.5) has an exact bilinear answer; the fixed-point
    //! kernel quantises the weights to 1/32 px and 2⁻¹⁵, so it must agree with the f32 kernel to
    //! ±1 grey level. A shift of exactly one pixel must reproduce the source exactly, and the
    //! constant border must appear where the map leaves the image.
    use super::*;

    fn shift_map(w: usize, h: usize, dx: f32, dy: f32) -> RemapMap {
        RemapMap {
            map_x: Image::from_fn(w, h, |x, _| x as f32 + dx),
            map_y: Image::from_fn(w, h, |_, y| y as f32 + dy),
        }
    }

    fn src() -> Image<u8> {
        Image::from_fn(37, 29, |x, y| ((x * 7 + y * 13) % 251) as u8)
    }

    #[test]
    fn integer_shift_is_exact_and_border_constant() {
        let s = src();
        let m = shift_map(37, 29, 1.0, 2.0);
        for interp in [Interpolation::Nearest, Interpolation::Bilinear] {
            let out = remapped(&s.view(), &m, interp, 7);
            for y in 0..29 {
                for x in 0..37 {
                    let want = if x + 1 < 37 && y + 2 < 29 {
                        s.row(y + 2)[x + 1]
                    } else {
                        7
                    };
                    assert_eq!(out.row(y)[x], want, "({x},{y}) {interp:?}");
                }
            }
        }
    }

    #[test]
    fn fixed_point_matches_float_within_one_level() {
        let s = src();
        let m = shift_map(37, 29, 0.25, -0.5);
        let f = remapped(&s.view(), &m, Interpolation::Bilinear, 0);
        let fm = FixedMap::from_map(&m);
        let mut g = Image::<u8>::new(37, 29);
        remap_fixed_gray(&s.view(), &fm, &mut g.view_mut(), 0).unwrap();
        for y in 0..29 {
            for x in 0..37 {
                let d = (i32::from(f.row(y)[x]) - i32::from(g.row(y)[x])).abs();
                assert!(d <= 1, "({x},{y}): {} vs {}", f.row(y)[x], g.row(y)[x]);
            }
        }
        let rgb = Image::<Rgb8>::from_fn(37, 29, |x, y| [s.row(y)[x], 255 - s.row(y)[x], 9]);
        let mut o = Image::<Rgb8>::new(37, 29);
        remap_fixed_rgb(&rgb.view(), &fm, &mut o.view_mut(), [0, 0, 0]).unwrap();
        let fr = remapped(&rgb.view(), &m, Interpolation::Bilinear, [0, 0, 0]);
        for y in 0..29 {
            for x in 0..37 {
                for c in 0..3 {
                    assert!((i32::from(fr.row(y)[x][c]) - i32::from(o.row(y)[x][c])).abs() <= 1);
                }
            }
        }
    }

    #[test]
    fn same_result_for_any_thread_count() {
        let s = Image::<u8>::from_fn(300, 200, |x, y| ((x * x + 3 * y) % 256) as u8);
        let m = RemapMap {
            map_x: Image::from_fn(300, 200, |x, y| x as f32 * 0.97 + y as f32 * 0.03 + 1.3),
            map_y: Image::from_fn(300, 200, |x, y| y as f32 * 1.01 - x as f32 * 0.02 + 0.7),
        };
        let fm = FixedMap::from_map(&m);
        let run = |n| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap();
            pool.install(|| {
                let mut g = Image::<u8>::new(300, 200);
                remap_fixed_gray(&s.view(), &fm, &mut g.view_mut(), 0).unwrap();
                (g, remapped(&s.view(), &m, Interpolation::Bilinear, 0))
            })
        };
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn roi_is_the_crop_of_the_full_remap_and_simd_matches_scalar() {
        let (w, h) = (203, 117);
        let s = Image::<u8>::from_fn(w, h, |x, y| ((x * x + 7 * y * y + x * y) % 256) as u8);
        let c = Image::<Rgb8>::from_fn(w, h, |x, y| [s.row(y)[x], (x * 3) as u8, (y * 5) as u8]);
        // A rotation + zoom about the centre: leaves the image at the corners (border band).
        let m = RemapMap {
            map_x: Image::from_fn(w, h, |x, y| {
                101.0 + 1.07 * (x as f32 - 101.0) + 0.21 * (y as f32 - 58.0)
            }),
            map_y: Image::from_fn(w, h, |x, y| {
                58.0 - 0.21 * (x as f32 - 101.0) + 1.07 * (y as f32 - 58.0)
            }),
        };
        let fm = FixedMap::from_map(&m);
        let mut g = Image::<u8>::new(w, h);
        remap_fixed_gray(&s.view(), &fm, &mut g.view_mut(), 9).unwrap();
        let mut o = Image::<Rgb8>::new(w, h);
        remap_fixed_rgb(&c.view(), &fm, &mut o.view_mut(), [1, 2, 3]).unwrap();
        // The dispatched (SIMD) path against the scalar reference, whole image.
        let mut gs = Image::<u8>::new(w, h);
        remap_fixed_impl(
            &s.view(),
            &fm,
            full(&fm),
            &mut gs.view_mut(),
            9,
            Isa::Scalar,
            kernels::gray_row,
        )
        .unwrap();
        assert_eq!(g, gs);
        let mut os = Image::<Rgb8>::new(w, h);
        remap_fixed_impl(
            &c.view(),
            &fm,
            full(&fm),
            &mut os.view_mut(),
            [1, 2, 3],
            Isa::Scalar,
            kernels::rgb_row,
        )
        .unwrap();
        assert_eq!(o, os);
        for roi in [
            Rect::new(0, 0, w, h),
            Rect::new(13, 40, 101, 33),
            Rect::new(190, 100, 13, 17),
            Rect::new(5, 5, 0, 0),
        ] {
            let mut gr = Image::<u8>::new(roi.width, roi.height);
            remap_fixed_gray_roi(&s.view(), &fm, roi, &mut gr.view_mut(), 9).unwrap();
            let mut cr = Image::<Rgb8>::new(roi.width, roi.height);
            remap_fixed_rgb_roi(&c.view(), &fm, roi, &mut cr.view_mut(), [1, 2, 3]).unwrap();
            for y in 0..roi.height {
                assert_eq!(gr.row(y), &g.row(roi.y + y)[roi.x..roi.x + roi.width]);
                assert_eq!(cr.row(y), &o.row(roi.y + y)[roi.x..roi.x + roi.width]);
            }
        }
        let mut d = Image::<u8>::new(10, 10);
        assert!(
            remap_fixed_gray_roi(
                &s.view(),
                &fm,
                Rect::new(200, 0, 10, 10),
                &mut d.view_mut(),
                0
            )
            .is_err()
        );
        assert!(
            remap_fixed_gray_roi(
                &s.view(),
                &fm,
                Rect::new(0, 0, 10, 11),
                &mut d.view_mut(),
                0
            )
            .is_err()
        );
    }

    #[test]
    fn size_mismatch_is_an_error() {
        let s = src();
        let m = shift_map(10, 10, 0.0, 0.0);
        let mut d = Image::<u8>::new(11, 10);
        assert!(remap(&s.view(), &m, &mut d.view_mut(), Interpolation::Bilinear, 0).is_err());
        let f = Image::<f32>::new(10, 10);
        let mut df = Image::<f32>::new(10, 10);
        remap(
            &f.view(),
            &m,
            &mut df.view_mut(),
            Interpolation::Nearest,
            0.0,
        )
        .unwrap();
        let u = Image::<u16>::filled(10, 10, 1000);
        let mut du = Image::<u16>::new(10, 10);
        remap(
            &u.view(),
            &m,
            &mut du.view_mut(),
            Interpolation::Bilinear,
            0,
        )
        .unwrap();
        assert_eq!(du.row(3)[3], 1000);
    }
}
