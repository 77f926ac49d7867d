//! Portable Float Map (Middlebury's disparity format): header `Pf`, `width height`, a scale whose
//! sign gives the byte order (negative: little-endian), then rows **bottom to top**.

use std::path::Path;

use super::pnm::Header;
use super::{check_size, io_err, write_atomic};
use crate::{CoreError, Image, ImageView};

/// Reads a one-channel PFM file (`Pf`) into an image with row 0 at the top.
///
/// Values are returned as stored (Middlebury marks unknown pixels with `+inf`; see
/// [`super::load_disparity`] for the NaN convention).
///
/// # Errors
/// I/O failure; bad magic (3-channel `PF` is refused as unsupported); missing, non-numeric or
/// zero header fields; a zero or non-finite scale; truncated pixel data.
pub fn read_pfm(path: impl AsRef<Path>) -> Result<Image<f32>, CoreError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    let mut h = Header {
        bytes: &bytes,
        pos: 0,
        path,
        format: "PFM",
    };
    match h.token("magic")? {
        "Pf" => {}
        "PF" => {
            return Err(CoreError::UnsupportedPixel {
                path: path.to_path_buf(),
                found: "3-channel float (PF)".into(),
                expected: "1-channel float (Pf)".into(),
            });
        }
        other => return Err(h.malformed("magic", format!("\"Pf\", found {other:?}"))),
    }
    let width = h.uint("width")?;
    let height = h.uint("height")?;
    check_size(path, width, height)?;
    let scale_text = h.token("scale")?;
    let scale: f64 = scale_text
        .parse()
        .map_err(|_| h.malformed("scale", format!("a number, found {scale_text:?}")))?;
    if scale == 0.0 || !scale.is_finite() {
        return Err(h.malformed(
            "scale",
            format!("a finite non-zero number (its sign gives the byte order), found {scale_text}"),
        ));
    }
    h.end_of_header("scale")?;
    let little = scale < 0.0;
    let data = &bytes[h.pos..];
    let need = width * height * 4;
    if data.len() < need {
        return Err(CoreError::Truncated {
            path: path.to_path_buf(),
            format: "PFM",
            expected: need,
            got: data.len(),
        });
    }
    let mut img = Image::<f32>::new(width, height);
    for (file_row, chunk) in data[..need].chunks_exact(width * 4).enumerate() {
        let dst = img.row_mut(height - 1 - file_row);
        for (d, c) in dst.iter_mut().zip(chunk.chunks_exact(4)) {
            let b = [c[0], c[1], c[2], c[3]];
            *d = if little {
                f32::from_le_bytes(b)
            } else {
                f32::from_be_bytes(b)
            };
        }
    }
    Ok(img)
}

/// Writes a one-channel PFM (little-endian, scale −1, rows bottom to top).
///
/// # Errors
/// An empty image, or an I/O failure.
pub fn write_pfm(path: impl AsRef<Path>, img: &ImageView<'_, f32>) -> Result<(), CoreError> {
    let path = path.as_ref();
    check_size(path, img.width(), img.height())?;
    let mut bytes = format!("Pf\n{} {}\n-1\n", img.width(), img.height()).into_bytes();
    bytes.reserve(img.width() * img.height() * 4);
    for row in img.rows().rev() {
        for v in row {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    write_atomic(path, &bytes)
}
