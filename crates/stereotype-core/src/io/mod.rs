//! Reading and writing images and disparity maps.
//!
//! | format | read | write | pixels |
//! |---|---|---|---|
//! | PNG (`.png`) | ✓ | ✓ | grey / RGB, 8 and 16-bit (alpha is dropped on read) |
//! | JPEG (`.jpg`, `.jpeg`) | ✓ | ✓ | grey / RGB, 8-bit |
//! | PGM / PPM (`.pgm`, `.ppm`, `.pnm`) | ✓ (P2 P3 P5 P6) | ✓ (P5 P6) | grey / RGB, 8 and 16-bit |
//! | PFM (`.pfm`) | ✓ (`Pf`) | ✓ (`Pf`, little-endian) | f32 grey, rows stored bottom to top |
//! | disparity PNG | ✓ | ✓ | 16-bit, `value / scale` pixels, 0 = invalid (KITTI, scale 256) |
//!
//! Every error names the file. See [`read`], [`save`], [`load_disparity`], [`save_disparity`].

mod codec;
mod disparity;
mod pfm;
mod pnm;

use std::path::{Path, PathBuf};

pub use disparity::{
    DISPARITY_SCALE_KEY, load_disparity, read_disparity_png, save_disparity, write_disparity_png,
};
pub use pfm::{read_pfm, write_pfm};
pub use pnm::{read_pnm, write_pnm};

use crate::{CoreError, Image, ImageView, Pixel, PixelKind, Rgb8, Rgb16, Size, color};

/// Largest number of pixels a decoder accepts (2²⁸, about 268 Mpix): a guard against headers
/// that would make us allocate without bound.
pub const MAX_PIXELS: usize = 1 << 28;

/// An image read from a file, of whichever pixel type the file holds.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub enum DynImage {
    /// 8-bit grey.
    Gray8(Image<u8>),
    /// 16-bit grey.
    Gray16(Image<u16>),
    /// 8-bit RGB.
    Rgb8(Image<Rgb8>),
    /// 16-bit RGB.
    Rgb16(Image<Rgb16>),
    /// 32-bit float grey (PFM).
    F32(Image<f32>),
}

impl DynImage {
    /// The pixel type held.
    #[must_use]
    pub fn kind(&self) -> PixelKind {
        match self {
            DynImage::Gray8(_) => PixelKind::Gray8,
            DynImage::Gray16(_) => PixelKind::Gray16,
            DynImage::Rgb8(_) => PixelKind::Rgb8,
            DynImage::Rgb16(_) => PixelKind::Rgb16,
            DynImage::F32(_) => PixelKind::F32,
        }
    }

    /// The image size.
    #[must_use]
    pub fn size(&self) -> Size {
        match self {
            DynImage::Gray8(i) => i.size(),
            DynImage::Gray16(i) => i.size(),
            DynImage::Rgb8(i) => i.size(),
            DynImage::Rgb16(i) => i.size(),
            DynImage::F32(i) => i.size(),
        }
    }

    /// 8-bit grey: RGB is converted with OpenCV's `COLOR_RGB2GRAY` weights, 16-bit is scaled by
    /// 1/257. Floats are refused (`None`): they have no natural grey scale.
    #[must_use]
    pub fn to_gray8(&self) -> Option<Image<u8>> {
        use color::ToGray8;
        match self {
            DynImage::Gray8(i) => Some(i.clone()),
            DynImage::Gray16(i) => Some(i.map(ToGray8::to_gray8)),
            DynImage::Rgb8(i) => Some(color::gray_from_rgb(&i.view())),
            DynImage::Rgb16(i) => Some(i.map(ToGray8::to_gray8)),
            DynImage::F32(_) => None,
        }
    }

    /// 8-bit RGB: grey is copied to the three channels, 16-bit is scaled by 1/257. Floats are
    /// refused (`None`).
    #[must_use]
    pub fn to_rgb8(&self) -> Option<Image<Rgb8>> {
        use color::ToGray8;
        match self {
            DynImage::Gray8(i) => Some(color::rgb_from_gray(&i.view())),
            DynImage::Gray16(i) => Some(i.map(|v| [v.to_gray8(); 3])),
            DynImage::Rgb8(i) => Some(i.clone()),
            DynImage::Rgb16(i) => Some(i.map(|p| p.map(|c| c.to_gray8()))),
            DynImage::F32(_) => None,
        }
    }
}

/// A borrowed image of any supported pixel type (what [`save`] writes).
#[derive(Clone, Copy, Debug)]
#[non_exhaustive]
pub enum DynView<'a> {
    /// 8-bit grey.
    Gray8(ImageView<'a, u8>),
    /// 16-bit grey.
    Gray16(ImageView<'a, u16>),
    /// Signed 16-bit.
    I16(ImageView<'a, i16>),
    /// 8-bit RGB.
    Rgb8(ImageView<'a, Rgb8>),
    /// 16-bit RGB.
    Rgb16(ImageView<'a, Rgb16>),
    /// 32-bit float.
    F32(ImageView<'a, f32>),
}

/// Pixel types that [`save`] can write; implemented for every [`Pixel`].
pub trait Savable: Pixel {
    /// The view as a [`DynView`].
    fn dyn_view<'a>(view: &ImageView<'a, Self>) -> DynView<'a>;
}
macro_rules! savable {
    ($t:ty, $v:ident) => {
        impl Savable for $t {
            fn dyn_view<'a>(view: &ImageView<'a, Self>) -> DynView<'a> {
                DynView::$v(*view)
            }
        }
    };
}
savable!(u8, Gray8);
savable!(u16, Gray16);
savable!(i16, I16);
savable!(Rgb8, Rgb8);
savable!(Rgb16, Rgb16);
savable!(f32, F32);

/// The file formats we know, from a path's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Png,
    Jpeg,
    Pnm,
    Pfm,
}

const EXTENSIONS: &str = ".png, .jpg, .jpeg, .pgm, .ppm, .pnm, .pfm";

fn format_of(path: &Path) -> Result<Format, CoreError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "png" => Ok(Format::Png),
        "jpg" | "jpeg" => Ok(Format::Jpeg),
        "pgm" | "ppm" | "pnm" => Ok(Format::Pnm),
        "pfm" => Ok(Format::Pfm),
        _ => Err(CoreError::UnknownFormat {
            path: path.to_path_buf(),
            ext,
            expected: EXTENSIONS,
        }),
    }
}

pub(crate) fn io_err(path: &Path, source: std::io::Error) -> CoreError {
    CoreError::Io {
        path: path.to_path_buf(),
        source,
    }
}

pub(crate) fn check_size(path: &Path, width: usize, height: usize) -> Result<(), CoreError> {
    if width == 0 || height == 0 || width.checked_mul(height).is_none_or(|n| n > MAX_PIXELS) {
        return Err(CoreError::Malformed {
            path: path.to_path_buf(),
            format: "image",
            field: "size".into(),
            expected: format!(
                "width and height ≥ 1 and at most {MAX_PIXELS} pixels, got {width}x{height}"
            ),
        });
    }
    Ok(())
}

/// Reads an image file of any supported format (chosen by extension).
///
/// # Errors
/// Unknown extension, I/O failure, or a malformed or truncated file; the error names the path.
pub fn read(path: impl AsRef<Path>) -> Result<DynImage, CoreError> {
    let path = path.as_ref();
    match format_of(path)? {
        Format::Png | Format::Jpeg => codec::read(path),
        Format::Pnm => read_pnm(path),
        Format::Pfm => read_pfm(path).map(DynImage::F32),
    }
}

/// Reads an image as 8-bit grey (RGB through OpenCV's `COLOR_RGB2GRAY` weights).
///
/// # Errors
/// As [`read`], and [`CoreError::UnsupportedPixel`] for float files.
pub fn read_gray8(path: impl AsRef<Path>) -> Result<Image<u8>, CoreError> {
    let path = path.as_ref();
    let img = read(path)?;
    img.to_gray8()
        .ok_or_else(|| unsupported(path, img.kind(), "8/16-bit grey or RGB"))
}

/// Reads an image as 8-bit RGB (grey is copied to the three channels).
///
/// # Errors
/// As [`read`], and [`CoreError::UnsupportedPixel`] for float files.
pub fn read_rgb8(path: impl AsRef<Path>) -> Result<Image<Rgb8>, CoreError> {
    let path = path.as_ref();
    let img = read(path)?;
    img.to_rgb8()
        .ok_or_else(|| unsupported(path, img.kind(), "8/16-bit grey or RGB"))
}

pub(crate) fn unsupported(path: &Path, found: PixelKind, expected: &str) -> CoreError {
    CoreError::UnsupportedPixel {
        path: path.to_path_buf(),
        found: found.to_string(),
        expected: expected.to_string(),
    }
}

/// Writes an image; the format comes from the extension.
///
/// PNG takes 8/16-bit grey and RGB; JPEG 8-bit grey and RGB (quality 95); PGM/PPM 8/16-bit
/// grey and RGB; PFM f32. Anything else is [`CoreError::UnsupportedPixel`].
///
/// ```
/// use stereotype_core::{Image, io};
/// let dir = tempfile::tempdir().unwrap();
/// let img = Image::<u16>::from_fn(5, 4, |x, y| (1000 * x + y) as u16);
/// let path = dir.path().join("a.pgm");
/// io::save(&path, &img.view())?;
/// assert_eq!(io::read(&path)?, io::DynImage::Gray16(img));
/// # Ok::<(), stereotype_core::CoreError>(())
/// ```
///
/// # Errors
/// Unknown extension, a pixel type the format cannot hold, or an I/O failure.
pub fn save<P: Savable>(path: impl AsRef<Path>, img: &ImageView<'_, P>) -> Result<(), CoreError> {
    let path = path.as_ref();
    let view = P::dyn_view(img);
    match format_of(path)? {
        Format::Png => codec::write_png(path, view),
        Format::Jpeg => codec::write_jpeg(path, view, 95),
        Format::Pnm => write_pnm(path, view),
        Format::Pfm => match view {
            DynView::F32(v) => write_pfm(path, &v),
            _ => Err(unsupported(path, P::KIND, "32-bit float for PFM")),
        },
    }
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename, so that a
/// failed write never leaves a half-written file where a good one was.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), CoreError> {
    use std::io::Write;
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp: PathBuf = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all().ok();
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(path, e));
    }
    Ok(())
}
