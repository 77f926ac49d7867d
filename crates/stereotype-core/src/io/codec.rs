//! PNG and JPEG through the `image` crate.

use std::path::Path;

use image::{DynamicImage, ImageBuffer, Luma, Rgb};

use super::{DynImage, DynView, check_size, unsupported, write_atomic};
use crate::{CoreError, Image, ImageView, Pixel};

fn codec_err(path: &Path, source: image::ImageError) -> CoreError {
    match source {
        image::ImageError::IoError(e) => CoreError::Io {
            path: path.to_path_buf(),
            source: e,
        },
        other => CoreError::Codec {
            path: path.to_path_buf(),
            source: other,
        },
    }
}

pub(super) fn read(path: &Path) -> Result<DynImage, CoreError> {
    let reader = image::ImageReader::open(path)
        .map_err(|e| CoreError::Io {
            path: path.to_path_buf(),
            source: e,
        })?
        .with_guessed_format()
        .map_err(|e| CoreError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
    let img = reader.decode().map_err(|e| codec_err(path, e))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    check_size(path, w, h)?;
    let out = match img {
        DynamicImage::ImageLuma8(b) => DynImage::Gray8(Image::from_vec(w, h, b.into_raw())?),
        DynamicImage::ImageLumaA8(b) => {
            DynImage::Gray8(Image::from_vec(w, h, b.pixels().map(|p| p.0[0]).collect())?)
        }
        DynamicImage::ImageRgb8(b) => {
            DynImage::Rgb8(Image::from_vec(w, h, b.pixels().map(|p| p.0).collect())?)
        }
        DynamicImage::ImageRgba8(b) => DynImage::Rgb8(Image::from_vec(
            w,
            h,
            b.pixels().map(|p| [p.0[0], p.0[1], p.0[2]]).collect(),
        )?),
        DynamicImage::ImageLuma16(b) => DynImage::Gray16(Image::from_vec(w, h, b.into_raw())?),
        DynamicImage::ImageLumaA16(b) => {
            DynImage::Gray16(Image::from_vec(w, h, b.pixels().map(|p| p.0[0]).collect())?)
        }
        DynamicImage::ImageRgb16(b) => {
            DynImage::Rgb16(Image::from_vec(w, h, b.pixels().map(|p| p.0).collect())?)
        }
        DynamicImage::ImageRgba16(b) => DynImage::Rgb16(Image::from_vec(
            w,
            h,
            b.pixels().map(|p| [p.0[0], p.0[1], p.0[2]]).collect(),
        )?),
        other => {
            return Err(CoreError::UnsupportedPixel {
                path: path.to_path_buf(),
                found: format!("{:?}", other.color()),
                expected: "8/16-bit grey or RGB".into(),
            });
        }
    };
    Ok(out)
}

fn packed<P: Pixel>(v: &ImageView<'_, P>) -> Vec<P> {
    v.rows().flat_map(|r| r.iter().copied()).collect()
}

fn encode(
    path: &Path,
    img: DynamicImage,
    format: image::ImageFormat,
) -> Result<Vec<u8>, CoreError> {
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), format)
        .map_err(|e| codec_err(path, e))?;
    Ok(bytes)
}

fn to_dynamic(path: &Path, view: DynView<'_>, allow16: bool) -> Result<DynamicImage, CoreError> {
    let (w, h) = match view {
        DynView::Gray8(v) => (v.width(), v.height()),
        DynView::Gray16(v) => (v.width(), v.height()),
        DynView::I16(v) => (v.width(), v.height()),
        DynView::Rgb8(v) => (v.width(), v.height()),
        DynView::Rgb16(v) => (v.width(), v.height()),
        DynView::F32(v) => (v.width(), v.height()),
    };
    check_size(path, w, h)?;
    let (w32, h32) = (w as u32, h as u32);
    let bad = || CoreError::BufferSize {
        got: 0,
        expected: w * h,
        size: crate::Size::new(w, h),
        stride: w,
    };
    Ok(match view {
        DynView::Gray8(v) => DynamicImage::ImageLuma8(
            ImageBuffer::<Luma<u8>, _>::from_raw(w32, h32, packed(&v)).ok_or_else(bad)?,
        ),
        DynView::Rgb8(v) => DynamicImage::ImageRgb8(
            ImageBuffer::<Rgb<u8>, _>::from_raw(w32, h32, packed(&v).concat()).ok_or_else(bad)?,
        ),
        DynView::Gray16(v) if allow16 => DynamicImage::ImageLuma16(
            ImageBuffer::<Luma<u16>, _>::from_raw(w32, h32, packed(&v)).ok_or_else(bad)?,
        ),
        DynView::Rgb16(v) if allow16 => DynamicImage::ImageRgb16(
            ImageBuffer::<Rgb<u16>, _>::from_raw(w32, h32, packed(&v).concat()).ok_or_else(bad)?,
        ),
        DynView::Gray16(_) => {
            return Err(unsupported(
                path,
                crate::PixelKind::Gray16,
                "8-bit grey or RGB for JPEG",
            ));
        }
        DynView::Rgb16(_) => {
            return Err(unsupported(
                path,
                crate::PixelKind::Rgb16,
                "8-bit grey or RGB for JPEG",
            ));
        }
        DynView::I16(_) => {
            return Err(unsupported(
                path,
                crate::PixelKind::I16,
                "8/16-bit grey or RGB",
            ));
        }
        DynView::F32(_) => {
            return Err(unsupported(
                path,
                crate::PixelKind::F32,
                "8/16-bit grey or RGB (use .pfm for floats)",
            ));
        }
    })
}

pub(super) fn write_png(path: &Path, view: DynView<'_>) -> Result<(), CoreError> {
    let img = to_dynamic(path, view, true)?;
    let bytes = encode(path, img, image::ImageFormat::Png)?;
    write_atomic(path, &bytes)
}

pub(super) fn write_jpeg(path: &Path, view: DynView<'_>, quality: u8) -> Result<(), CoreError> {
    let img = to_dynamic(path, view, false)?;
    let mut bytes = Vec::new();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality);
    img.write_with_encoder(enc)
        .map_err(|e| codec_err(path, e))?;
    write_atomic(path, &bytes)
}
