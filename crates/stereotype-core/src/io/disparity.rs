//! Disparity maps on disk: PFM (float, NaN or ±inf invalid) and 16-bit PNG with a scale
//! (KITTI's `value / 256`, 0 = invalid). The scale we write is stored in a PNG `tEXt` chunk under
//! [`DISPARITY_SCALE_KEY`], so our own files read back without being told it.

use std::io::BufReader;
use std::path::Path;

use super::{check_size, io_err, read_pfm, write_atomic, write_pfm};
use crate::{CoreError, Image, ImageView};

/// The `tEXt` keyword holding the disparity scale of a 16-bit disparity PNG.
pub const DISPARITY_SCALE_KEY: &str = "disparity_scale";

/// KITTI's scale, used for a 16-bit PNG that carries no scale of its own.
pub const KITTI_SCALE: f32 = 256.0;

fn png_err(path: &Path, e: png::DecodingError) -> CoreError {
    match e {
        png::DecodingError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => {
            CoreError::Truncated {
                path: path.to_path_buf(),
                format: "PNG",
                expected: 0,
                got: 0,
            }
        }
        png::DecodingError::IoError(io) => io_err(path, io),
        other => CoreError::Malformed {
            path: path.to_path_buf(),
            format: "PNG",
            field: "stream".into(),
            expected: other.to_string(),
        },
    }
}

fn check_scale(path: &Path, scale: f32) -> Result<(), CoreError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(CoreError::InvalidParam {
            name: "disparity scale",
            got: format!("{scale} (for {})", path.display()),
            expected: "a finite number > 0",
        });
    }
    Ok(())
}

/// Reads a disparity PNG: 16-bit (or 8-bit) grey, `disparity = value / scale`, 0 = invalid (NaN).
///
/// The scale is `scale` when given, else the file's [`DISPARITY_SCALE_KEY`] text chunk, else 256
/// (KITTI) for 16-bit files; 8-bit files (Middlebury 2001–2006 ground truth) need `scale`.
///
/// # Errors
/// I/O failure, a malformed or truncated PNG, a colour or bit depth other than 8/16-bit grey, an
/// 8-bit file without `scale`, or an invalid scale (in the file or given).
pub fn read_disparity_png(
    path: impl AsRef<Path>,
    scale: Option<f32>,
) -> Result<Image<f32>, CoreError> {
    let path = path.as_ref();
    let file = std::fs::File::open(path).map_err(|e| io_err(path, e))?;
    let mut decoder = png::Decoder::new(BufReader::new(file));
    decoder.set_transformations(png::Transformations::IDENTITY);
    let mut reader = decoder.read_info().map_err(|e| png_err(path, e))?;
    let info = reader.info();
    let (w, h) = (info.width as usize, info.height as usize);
    check_size(path, w, h)?;
    let file_scale = info
        .uncompressed_latin1_text
        .iter()
        .find(|t| t.keyword == DISPARITY_SCALE_KEY)
        .map(|t| {
            t.text
                .trim()
                .parse::<f32>()
                .map_err(|_| CoreError::Malformed {
                    path: path.to_path_buf(),
                    format: "disparity PNG",
                    field: format!("tEXt {DISPARITY_SCALE_KEY}"),
                    expected: format!("a number, found {:?}", t.text),
                })
        })
        .transpose()?;
    let (color, depth) = (info.color_type, info.bit_depth);
    if color != png::ColorType::Grayscale
        || !matches!(depth, png::BitDepth::Eight | png::BitDepth::Sixteen)
    {
        return Err(CoreError::UnsupportedPixel {
            path: path.to_path_buf(),
            found: format!("{color:?} {depth:?}-bit"),
            expected: "8 or 16-bit grey disparity".into(),
        });
    }
    let sixteen = depth == png::BitDepth::Sixteen;
    let scale = match (scale, file_scale, sixteen) {
        (Some(s), _, _) | (None, Some(s), _) => s,
        (None, None, true) => KITTI_SCALE,
        (None, None, false) => {
            return Err(CoreError::InvalidParam {
                name: "disparity scale",
                got: format!("none (8-bit file {})", path.display()),
                expected: "the scale of this 8-bit disparity file (e.g. 16 for tsukuba, 8 for venus, 4 for cones)",
            });
        }
    };
    check_scale(path, scale)?;
    let mut buf = vec![0u8; w * h * if sixteen { 2 } else { 1 }];
    reader.next_frame(&mut buf).map_err(|e| png_err(path, e))?;
    let inv = 1.0 / scale;
    let to_disp = |v: u16| if v == 0 { f32::NAN } else { f32::from(v) * inv };
    let data: Vec<f32> = if sixteen {
        buf.chunks_exact(2)
            .map(|c| to_disp(u16::from_be_bytes([c[0], c[1]])))
            .collect()
    } else {
        buf.iter().map(|&b| to_disp(u16::from(b))).collect()
    };
    Image::from_vec(w, h, data)
}

/// Writes a 16-bit disparity PNG: `round(d · scale)`, NaN and ±inf as 0, with the scale in a
/// [`DISPARITY_SCALE_KEY`] text chunk. A valid disparity that would round to 0 is stored as 1
/// (the smallest valid code) so that it stays valid.
///
/// # Errors
/// An invalid scale, a negative disparity or one above `65535 / scale`, or an I/O failure.
pub fn write_disparity_png(
    path: impl AsRef<Path>,
    disp: &ImageView<'_, f32>,
    scale: f32,
) -> Result<(), CoreError> {
    let path = path.as_ref();
    check_scale(path, scale)?;
    check_size(path, disp.width(), disp.height())?;
    let mut data = Vec::with_capacity(disp.width() * disp.height() * 2);
    for (y, row) in disp.rows().enumerate() {
        for (x, &d) in row.iter().enumerate() {
            let code = if !d.is_finite() {
                0u16
            } else {
                let v = (f64::from(d) * f64::from(scale)).round();
                if !(0.0..=65535.0).contains(&v) {
                    return Err(CoreError::ValueOutOfRange {
                        path: path.to_path_buf(),
                        x,
                        y,
                        value: f64::from(d),
                        expected: format!("0..={} px at scale {scale}", 65535.0 / scale),
                    });
                }
                (v as u16).max(1)
            };
            data.extend_from_slice(&code.to_be_bytes());
        }
    }
    let mut bytes = Vec::new();
    let enc_err = |e: png::EncodingError| io_err(path, std::io::Error::other(e.to_string()));
    {
        let mut enc = png::Encoder::new(&mut bytes, disp.width() as u32, disp.height() as u32);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Sixteen);
        enc.add_text_chunk(DISPARITY_SCALE_KEY.to_string(), format!("{scale}"))
            .map_err(enc_err)?;
        let mut writer = enc.write_header().map_err(enc_err)?;
        writer.write_image_data(&data).map_err(enc_err)?;
        writer.finish().map_err(enc_err)?;
    }
    write_atomic(path, &bytes)
}

/// Reads a disparity map from a `.pfm` (non-finite values become NaN) or a disparity `.png`
/// (see [`read_disparity_png`] for `png_scale`).
///
/// # Errors
/// An unknown extension, or any error of the format's reader.
pub fn load_disparity(
    path: impl AsRef<Path>,
    png_scale: Option<f32>,
) -> Result<Image<f32>, CoreError> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "pfm" => {
            let mut img = read_pfm(path)?;
            img.rows_mut().flatten().for_each(|v| {
                if !v.is_finite() {
                    *v = f32::NAN;
                }
            });
            Ok(img)
        }
        "png" => read_disparity_png(path, png_scale),
        _ => Err(CoreError::UnknownFormat {
            path: path.to_path_buf(),
            ext,
            expected: ".pfm, .png",
        }),
    }
}

/// Writes a disparity map as `.pfm` (NaN kept) or as a 16-bit disparity `.png` at `png_scale`.
///
/// # Errors
/// An unknown extension, or any error of the format's writer.
pub fn save_disparity(
    path: impl AsRef<Path>,
    disp: &ImageView<'_, f32>,
    png_scale: f32,
) -> Result<(), CoreError> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "pfm" => write_pfm(path, disp),
        "png" => write_disparity_png(path, disp, png_scale),
        _ => Err(CoreError::UnknownFormat {
            path: path.to_path_buf(),
            ext,
            expected: ".pfm, .png",
        }),
    }
}
