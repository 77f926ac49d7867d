//! Netpbm PGM / PPM: P5 and P6 (binary) and P2 and P3 (ASCII), 8-bit (maxval ≤ 255) and 16-bit
//! big-endian (maxval ≤ 65535). Written as P5 / P6 with maxval 255 or 65535.

use std::path::Path;

use super::{DynImage, DynView, check_size, io_err, unsupported, write_atomic};
use crate::{CoreError, Image, ImageView};

/// A cursor over a Netpbm-style header: whitespace-separated tokens, `#` comments to end of line.
pub(super) struct Header<'a> {
    pub bytes: &'a [u8],
    pub pos: usize,
    pub path: &'a Path,
    pub format: &'static str,
}

impl<'a> Header<'a> {
    pub fn malformed(&self, field: &str, expected: impl Into<String>) -> CoreError {
        CoreError::Malformed {
            path: self.path.to_path_buf(),
            format: self.format,
            field: field.to_string(),
            expected: expected.into(),
        }
    }

    fn skip_space_and_comments(&mut self) {
        while self.pos < self.bytes.len() {
            match self.bytes[self.pos] {
                b'#' => {
                    while self.pos < self.bytes.len() && self.bytes[self.pos] != b'\n' {
                        self.pos += 1;
                    }
                }
                b if b.is_ascii_whitespace() => self.pos += 1,
                _ => break,
            }
        }
    }

    /// The next token as text.
    pub fn token(&mut self, field: &str) -> Result<&'a str, CoreError> {
        self.skip_space_and_comments();
        let start = self.pos;
        while self.pos < self.bytes.len() && !self.bytes[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if start == self.pos {
            return Err(self.malformed(field, "a value, found the end of the file"));
        }
        std::str::from_utf8(&self.bytes[start..self.pos])
            .map_err(|_| self.malformed(field, "ASCII text"))
    }

    /// The next token as an unsigned integer.
    pub fn uint(&mut self, field: &str) -> Result<usize, CoreError> {
        let t = self.token(field)?;
        t.parse::<usize>()
            .map_err(|_| self.malformed(field, format!("an unsigned integer, found {t:?}")))
    }

    /// Consumes the single whitespace byte that ends a binary header.
    pub fn end_of_header(&mut self, field: &str) -> Result<(), CoreError> {
        match self.bytes.get(self.pos) {
            Some(b) if b.is_ascii_whitespace() => {
                self.pos += 1;
                Ok(())
            }
            _ => Err(self.malformed(field, "one whitespace byte before the pixel data")),
        }
    }
}

/// Reads a PGM or PPM file (P2, P3, P5, P6; 8 or 16-bit).
///
/// # Errors
/// I/O failure, bad magic, header fields that are missing or out of range, samples above maxval,
/// or truncated pixel data.
pub fn read_pnm(path: impl AsRef<Path>) -> Result<DynImage, CoreError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| io_err(path, e))?;
    let mut h = Header {
        bytes: &bytes,
        pos: 0,
        path,
        format: "PNM",
    };
    let magic = h.token("magic")?;
    let (channels, ascii) = match magic {
        "P2" => (1, true),
        "P3" => (3, true),
        "P5" => (1, false),
        "P6" => (3, false),
        other => return Err(h.malformed("magic", format!("P2, P3, P5 or P6, found {other:?}"))),
    };
    let width = h.uint("width")?;
    let height = h.uint("height")?;
    check_size(path, width, height)?;
    let maxval = h.uint("maxval")?;
    if maxval == 0 || maxval > 65535 {
        return Err(h.malformed("maxval", format!("1..=65535, found {maxval}")));
    }
    let wide = maxval > 255;
    let n = width * height * channels;
    let mut samples: Vec<u16> = Vec::with_capacity(n);
    if ascii {
        for i in 0..n {
            let v = h.uint("pixel data").map_err(|_| CoreError::Truncated {
                path: path.to_path_buf(),
                format: "PNM",
                expected: n,
                got: i,
            })?;
            samples.push(v.min(65536) as u16);
            if v > maxval {
                return Err(h.malformed(
                    "pixel data",
                    format!("samples ≤ maxval {maxval}, found {v}"),
                ));
            }
        }
    } else {
        h.end_of_header("maxval")?;
        let bps = if wide { 2 } else { 1 };
        let data = &bytes[h.pos..];
        if data.len() < n * bps {
            return Err(CoreError::Truncated {
                path: path.to_path_buf(),
                format: "PNM",
                expected: n * bps,
                got: data.len(),
            });
        }
        if wide {
            samples.extend(
                data[..2 * n]
                    .chunks_exact(2)
                    .map(|c| u16::from_be_bytes([c[0], c[1]])),
            );
        } else {
            samples.extend(data[..n].iter().map(|&b| u16::from(b)));
        }
        if let Some(&v) = samples.iter().find(|&&v| usize::from(v) > maxval) {
            return Err(h.malformed(
                "pixel data",
                format!("samples ≤ maxval {maxval}, found {v}"),
            ));
        }
    }
    Ok(match (channels, wide) {
        (1, false) => DynImage::Gray8(Image::from_vec(
            width,
            height,
            samples.iter().map(|&v| v as u8).collect(),
        )?),
        (1, true) => DynImage::Gray16(Image::from_vec(width, height, samples)?),
        (_, false) => DynImage::Rgb8(Image::from_vec(
            width,
            height,
            samples
                .chunks_exact(3)
                .map(|c| [c[0] as u8, c[1] as u8, c[2] as u8])
                .collect(),
        )?),
        (_, true) => DynImage::Rgb16(Image::from_vec(
            width,
            height,
            samples
                .chunks_exact(3)
                .map(|c| [c[0], c[1], c[2]])
                .collect(),
        )?),
    })
}

fn header(magic: &str, v: (usize, usize), maxval: u32) -> Vec<u8> {
    format!("{magic}\n{} {}\n{maxval}\n", v.0, v.1).into_bytes()
}

fn dims<P: crate::Pixel>(v: &ImageView<'_, P>) -> (usize, usize) {
    (v.width(), v.height())
}

/// Writes 8/16-bit grey as P5 and 8/16-bit RGB as P6.
///
/// # Errors
/// [`CoreError::UnsupportedPixel`] for other pixel types; I/O failure.
pub fn write_pnm(path: impl AsRef<Path>, view: DynView<'_>) -> Result<(), CoreError> {
    let path = path.as_ref();
    let bytes = match view {
        DynView::Gray8(v) => {
            check_size(path, v.width(), v.height())?;
            let mut b = header("P5", dims(&v), 255);
            v.rows().for_each(|r| b.extend_from_slice(r));
            b
        }
        DynView::Gray16(v) => {
            check_size(path, v.width(), v.height())?;
            let mut b = header("P5", dims(&v), 65535);
            v.rows()
                .flatten()
                .for_each(|p| b.extend_from_slice(&p.to_be_bytes()));
            b
        }
        DynView::Rgb8(v) => {
            check_size(path, v.width(), v.height())?;
            let mut b = header("P6", dims(&v), 255);
            v.rows().flatten().for_each(|p| b.extend_from_slice(p));
            b
        }
        DynView::Rgb16(v) => {
            check_size(path, v.width(), v.height())?;
            let mut b = header("P6", dims(&v), 65535);
            v.rows()
                .flatten()
                .flatten()
                .for_each(|c| b.extend_from_slice(&c.to_be_bytes()));
            b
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
                "8/16-bit grey or RGB",
            ));
        }
    };
    write_atomic(path, &bytes)
}
