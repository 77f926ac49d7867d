//! The MediaPipe model files: where they live, and the input conversions the reference
//! preprocessing uses.
//!
//! `scripts/fetch-models.sh` installs them from the `mediapipe==0.10.21` wheel (Apache-2.0,
//! the licence is installed beside them) into [`default_dir`].

use std::path::{Path, PathBuf};

use stereotype_core::{ImageView, Rgb8};

/// 21-landmark model, full variant (input 224×224).
pub const LANDMARK_FULL: &str = "hand_landmark_full.tflite";
/// 21-landmark model, lite variant (input 224×224).
pub const LANDMARK_LITE: &str = "hand_landmark_lite.tflite";
/// Palm detector, full variant (input 192×192).
pub const PALM_FULL: &str = "palm_detection_full.tflite";
/// Palm detector, lite variant (input 192×192).
pub const PALM_LITE: &str = "palm_detection_lite.tflite";
/// Every model file.
pub const ALL: [&str; 4] = [LANDMARK_FULL, LANDMARK_LITE, PALM_FULL, PALM_LITE];

/// How to get the files (for messages).
pub const FETCH_HINT: &str = "run scripts/fetch-models.sh from the repository (downloads the \
     mediapipe==0.10.21 wheel with pip, checks the sha256s and installs the four .tflite files with \
     their licence into $STEREOTYPE_MODELS, default ~/.cache/stereotype/models), or set \
     STEREOTYPE_MODELS to a folder that holds them";

/// `$STEREOTYPE_MODELS`, else `$XDG_CACHE_HOME/stereotype/models`, else
/// `$HOME/.cache/stereotype/models` (the script's rule), else `./models`.
#[must_use]
pub fn default_dir() -> PathBuf {
    let env = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(d) = env("STEREOTYPE_MODELS") {
        return d;
    }
    if let Some(d) = env("XDG_CACHE_HOME") {
        return d.join("stereotype/models");
    }
    env("HOME").map_or_else(
        || PathBuf::from("models"),
        |h| h.join(".cache/stereotype/models"),
    )
}

/// The model files of [`ALL`] that are not in `dir`.
#[must_use]
pub fn missing(dir: &Path) -> Vec<PathBuf> {
    ALL.iter()
        .map(|f| dir.join(f))
        .filter(|p| !p.is_file())
        .collect()
}

/// An RGB image as the models' input tensor: NHWC f32, `value / 255` (MediaPipe's
/// `[0, 1]` range).
#[must_use]
pub fn rgb_to_tensor(img: &ImageView<'_, Rgb8>) -> Vec<f32> {
    let mut out = Vec::with_capacity(img.width() * img.height() * 3);
    for row in img.rows() {
        for p in row {
            out.extend(p.iter().map(|&v| f32::from(v) / 255.0));
        }
    }
    out
}

/// Pillow's `Image.resize(size, Image.BILINEAR)` on an 8-bit RGB image, bit for bit: a
/// triangle filter widened by the scale factor when shrinking (antialiasing), coefficients in
/// 22-bit fixed point, the horizontal pass first, rounded to 8 bits between the passes
/// (Pillow `libImaging/Resample.c`: `precompute_coeffs`, `normalize_coeffs_8bpc`). This is the
/// preprocessing recorded with the reference palm outputs; the live pipeline samples its crops
/// with [`crate::hands`]'s affine warp instead.
#[must_use]
pub fn resize_bilinear_pil(
    img: &ImageView<'_, Rgb8>,
    width: usize,
    height: usize,
) -> stereotype_core::RgbImage {
    let (iw, ih) = (img.width(), img.height());
    let mut out = stereotype_core::RgbImage::new(width, height);
    if iw == 0 || ih == 0 || width == 0 || height == 0 {
        return out;
    }
    let (hb, hk, hksize) = pil_coeffs(iw, width);
    let (vb, vk, vksize) = pil_coeffs(ih, height);
    // Horizontal pass over every input row.
    let mut tmp = vec![[0u8; 3]; width * ih];
    for y in 0..ih {
        let row = img.row(y);
        for x in 0..width {
            let (x0, n) = hb[x];
            let k = &hk[x * hksize..][..n];
            let mut ss = [1i64 << (PIL_BITS - 1); 3];
            for (i, &kv) in k.iter().enumerate() {
                let p = row[x0 + i];
                for c in 0..3 {
                    ss[c] += i64::from(p[c]) * i64::from(kv);
                }
            }
            tmp[y * width + x] = ss.map(pil_clip8);
        }
    }
    for y in 0..height {
        let (y0, n) = vb[y];
        let k = &vk[y * vksize..][..n];
        let dst = out.row_mut(y);
        for (x, d) in dst.iter_mut().enumerate() {
            let mut ss = [1i64 << (PIL_BITS - 1); 3];
            for (i, &kv) in k.iter().enumerate() {
                let p = tmp[(y0 + i) * width + x];
                for c in 0..3 {
                    ss[c] += i64::from(p[c]) * i64::from(kv);
                }
            }
            *d = ss.map(pil_clip8);
        }
    }
    out
}

/// Pillow's `PRECISION_BITS` for 8-bit images (32 − 8 − 2).
const PIL_BITS: u32 = 22;

fn pil_clip8(v: i64) -> u8 {
    if v <= 0 {
        0
    } else if v >= (255i64 << PIL_BITS) + (1 << PIL_BITS) - 1 {
        255
    } else {
        (v >> PIL_BITS).min(255) as u8
    }
}

/// Per output pixel: (first input index, tap count), and the fixed-point taps (`ksize` per pixel).
fn pil_coeffs(in_size: usize, out_size: usize) -> (Vec<(usize, usize)>, Vec<i32>, usize) {
    let scale = in_size as f64 / out_size as f64;
    let filterscale = scale.max(1.0);
    let support = filterscale; // the bilinear filter's support is 1
    let ksize = support.ceil() as usize * 2 + 1;
    let mut bounds = Vec::with_capacity(out_size);
    let mut kk = vec![0i32; out_size * ksize];
    for xx in 0..out_size {
        let center = (xx as f64 + 0.5) * scale;
        let ss = 1.0 / filterscale;
        let xmin = ((center - support + 0.5) as i64).max(0) as usize;
        let xmax =
            (((center + support + 0.5) as i64).min(in_size as i64) as usize).saturating_sub(xmin);
        let mut w = vec![0.0f64; xmax];
        let mut ww = 0.0;
        for (x, wv) in w.iter_mut().enumerate() {
            let t = ((x + xmin) as f64 - center + 0.5) * ss;
            *wv = (1.0 - t.abs()).max(0.0);
            ww += *wv;
        }
        for (x, wv) in w.iter().enumerate() {
            let v = if ww != 0.0 { wv / ww } else { *wv };
            let f = v * f64::from(1u32 << PIL_BITS);
            kk[xx * ksize + x] = if f < 0.0 {
                (f - 0.5) as i32
            } else {
                (f + 0.5) as i32
            };
        }
        bounds.push((xmin, xmax.min(ksize)));
    }
    (bounds, kk, ksize)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Same size: Pillow returns the image unchanged (each tap set is a single 1.0).
    #[test]
    fn pil_resize_identity_and_constant() {
        let img =
            stereotype_core::RgbImage::from_fn(7, 5, |x, y| [(x * 30) as u8, (y * 50) as u8, 77]);
        let out = resize_bilinear_pil(&img.view(), 7, 5);
        assert_eq!(out.as_slice(), img.as_slice());
        let flat = stereotype_core::RgbImage::filled(13, 11, [200, 3, 99]);
        let small = resize_bilinear_pil(&flat.view(), 5, 4);
        assert!(small.as_slice().unwrap().iter().all(|p| *p == [200, 3, 99]));
    }

    #[test]
    fn tensor_scaling() {
        let img = stereotype_core::RgbImage::filled(2, 1, [255, 0, 51]);
        assert_eq!(
            rgb_to_tensor(&img.view()),
            vec![1.0, 0.0, 0.2, 1.0, 0.0, 0.2]
        );
    }
}
