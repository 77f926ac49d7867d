//! Frame sources: where stereo frames come from (DESIGN.md §3).
//!
//! A [`FrameSource`] yields [`StereoFrame`]s (left and right RGB images of one instant, with a
//! timestamp) into a buffer the caller owns, so steady-state reading reuses its allocations.
//!
//! | input | type | spec for [`open_input`] |
//! |---|---|---|
//! | recording folder (`frames.csv`, `left/`, `right/`, `rig.yaml`, `layout.json`) | [`RecordingSource`] | a directory |
//! | side-by-side stereo video (left half \| right half), decoded by an `ffmpeg` binary | [`VideoSource`] | a file |
//! | V4L2 camera: one side-by-side UVC device, or two devices (cargo feature `v4l2`) | `V4l2Source` | `v4l2:/dev/videoN[,/dev/videoM]` |
//!
//! The recogniser reads images, timestamps, `rig.yaml` and the layout through these types, and
//! never `truth.json`: no source opens it (only the scorer in [`crate::score`] reads it).

mod recording;
#[cfg(feature = "v4l2")]
mod v4l2;
mod video;

use std::path::{Path, PathBuf};

use stereotype_core::{Image, Rgb8, Size};

use crate::TypingError;

pub use recording::RecordingSource;
#[cfg(feature = "v4l2")]
pub use v4l2::V4l2Source;
pub use video::{VideoParams, VideoSource};

/// One stereo frame: both views at the same instant.
#[derive(Clone, Debug)]
pub struct StereoFrame {
    /// Frame number in the source (0-based).
    pub index: usize,
    /// Capture time in nanoseconds from the start of the source.
    pub t_ns: i64,
    /// Left (reference) view, unrectified.
    pub left: Image<Rgb8>,
    /// Right view, unrectified.
    pub right: Image<Rgb8>,
}

impl Default for StereoFrame {
    fn default() -> Self {
        Self {
            index: 0,
            t_ns: 0,
            left: Image::new(0, 0),
            right: Image::new(0, 0),
        }
    }
}

impl StereoFrame {
    /// Capture time in milliseconds.
    #[must_use]
    pub fn t_ms(&self) -> f64 {
        self.t_ns as f64 / 1e6
    }
}

/// Anything that yields stereo frames in time order.
pub trait FrameSource {
    /// Size of each view.
    fn size(&self) -> Size;
    /// Nominal frame rate, when the source knows it.
    fn fps(&self) -> Option<f64>;
    /// Reads the next frame into `out`; `Ok(false)` at the end of the source.
    ///
    /// # Errors
    /// A frame that cannot be read or decoded, has another size than the first, or a timestamp
    /// that does not increase.
    fn next_frame(&mut self, out: &mut StereoFrame) -> Result<bool, TypingError>;

    /// The number of frames, when the source knows it in advance (a recording); `None` for
    /// videos and cameras.
    fn frame_count(&self) -> Option<usize> {
        None
    }
    /// The rig file that comes with the source (a recording's `rig.yaml`, when it exists).
    fn rig_path(&self) -> Option<PathBuf> {
        None
    }
    /// The layout file that comes with the source (a recording's `layout.json`, when it exists).
    fn layout_path(&self) -> Option<PathBuf> {
        None
    }
    /// Frame indices missing from the source (a recording's `frames.csv` may skip some: the
    /// frames are still read in order, and these are reported so time gaps can be explained).
    fn gaps(&self) -> &[usize] {
        &[]
    }
}

/// The prefix of a camera spec for [`open_input`].
pub const V4L2_PREFIX: &str = "v4l2:";

/// Opens an input by its spec: a directory is a recording ([`RecordingSource`]),
/// `v4l2:/dev/videoN` a side-by-side camera and `v4l2:/dev/videoN,/dev/videoM` a pair of
/// cameras (left, right; needs the `v4l2` cargo feature), and any other path a side-by-side
/// stereo video ([`VideoSource`], decoded by `ffmpeg`).
///
/// ```
/// use stereotype_typing::source::open_input;
/// let err = open_input("/no/such/video.mp4").err().unwrap();
/// assert!(err.to_string().contains("/no/such/video.mp4"));
/// ```
///
/// # Errors
/// The input does not exist, cannot be opened as its kind, or needs a decoder or a cargo
/// feature that is not there (the error says which and how to get it).
pub fn open_input(spec: &str) -> Result<Box<dyn FrameSource>, TypingError> {
    if let Some(devices) = spec.strip_prefix(V4L2_PREFIX) {
        return open_v4l2(spec, devices);
    }
    let path = Path::new(spec);
    if path.is_dir() {
        return Ok(Box::new(RecordingSource::open(path)?));
    }
    if !path.exists() {
        return Err(TypingError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "no such recording folder or video file (a camera is `v4l2:/dev/videoN`)",
            ),
        });
    }
    Ok(Box::new(VideoSource::open(path)?))
}

/// The device paths of a `v4l2:` spec (after the prefix): one (side by side) or two (left,
/// right), comma-separated.
fn parse_v4l2_devices(
    spec: &str,
    devices: &str,
) -> Result<(PathBuf, Option<PathBuf>), TypingError> {
    let list: Vec<PathBuf> = devices
        .split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
        .collect();
    let mut it = list.into_iter();
    let (Some(first), second, None) = (it.next(), it.next(), it.next()) else {
        return Err(TypingError::InvalidParam {
            name: "input",
            got: spec.to_string(),
            expected: "v4l2:/dev/videoN (one side-by-side camera) or v4l2:/dev/videoN,/dev/videoM \
                       (left, right)",
        });
    };
    Ok((first, second))
}

#[cfg(feature = "v4l2")]
fn open_v4l2(spec: &str, devices: &str) -> Result<Box<dyn FrameSource>, TypingError> {
    let params = v4l2::V4l2Params::default();
    Ok(Box::new(match parse_v4l2_devices(spec, devices)? {
        (one, None) => V4l2Source::open_side_by_side(one, &params)?,
        (l, Some(r)) => V4l2Source::open_pair(l, r, &params)?,
    }))
}

#[cfg(not(feature = "v4l2"))]
fn open_v4l2(spec: &str, devices: &str) -> Result<Box<dyn FrameSource>, TypingError> {
    parse_v4l2_devices(spec, devices)?;
    Err(TypingError::FeatureDisabled {
        input: spec.to_string(),
        feature: "v4l2",
        hint: "rebuild with `cargo build --release --features v4l2` (needs libclang), or record \
               the camera to a video and pass the file",
    })
}

/// Copies the left and right halves of a packed side-by-side RGB frame (`width` pixels per row,
/// left view in columns `0..width/2`, right view in `width/2..width`) into `left` and `right`,
/// reusing their buffers when they already have the size of a half.
///
/// # Errors
/// [`TypingError::InvalidParam`] when `width` is odd or `bytes` is not `width · height · 3` long.
pub fn split_side_by_side(
    bytes: &[u8],
    width: usize,
    height: usize,
    left: &mut Image<Rgb8>,
    right: &mut Image<Rgb8>,
) -> Result<(), TypingError> {
    if !width.is_multiple_of(2) || width == 0 || height == 0 {
        return Err(TypingError::InvalidParam {
            name: "side-by-side frame width",
            got: format!("{width}x{height}"),
            expected: "an even, non-zero width (left half | right half) and a non-zero height",
        });
    }
    if bytes.len() != width * height * 3 {
        return Err(TypingError::InvalidParam {
            name: "side-by-side frame bytes",
            got: bytes.len().to_string(),
            expected: "width · height · 3 (packed rgb24)",
        });
    }
    let half = width / 2;
    for img in [&mut *left, &mut *right] {
        if img.size() != Size::new(half, height) {
            *img = Image::new(half, height);
        }
    }
    for (y, row) in bytes.chunks_exact(width * 3).enumerate() {
        let (l, r) = row.split_at(half * 3);
        for (dst, src) in left.row_mut(y).iter_mut().zip(l.chunks_exact(3)) {
            *dst = [src[0], src[1], src[2]];
        }
        for (dst, src) in right.row_mut(y).iter_mut().zip(r.chunks_exact(3)) {
            *dst = [src[0], src[1], src[2]];
        }
    }
    Ok(())
}

/// Converts one row of YUYV (4:2:2, `Y0 U Y1 V` per two pixels, the common UVC format) to
/// packed RGB with the BT.601 limited-range matrix in 8.8 fixed point, as OpenCV's
/// `COLOR_YUV2RGB_YUYV` does. `rgb` holds 3 bytes per pixel; an odd trailing pixel is left as is.
pub fn rgb_from_yuyv(yuyv: &[u8], rgb: &mut [u8]) {
    fn clamp(v: i32) -> u8 {
        ((v + 128) >> 8).clamp(0, 255) as u8
    }
    for (src, dst) in yuyv.chunks_exact(4).zip(rgb.chunks_exact_mut(6)) {
        let (u, v) = (i32::from(src[1]) - 128, i32::from(src[3]) - 128);
        // 1.164, 1.596, 0.391, 0.813, 2.018 scaled by 256.
        let (dr, dg, db) = (409 * v, -100 * u - 208 * v, 516 * u);
        for (k, y) in [src[0], src[2]].into_iter().enumerate() {
            let c = 298 * (i32::from(y) - 16);
            dst[3 * k] = clamp(c + dr);
            dst[3 * k + 1] = clamp(c + dg);
            dst[3 * k + 2] = clamp(c + db);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_puts_each_half_in_its_view() {
        // A 4×2 frame whose pixel (x, y) is [x, y, 7].
        let (w, h) = (4, 2);
        let bytes: Vec<u8> = (0..h)
            .flat_map(|y| (0..w).flat_map(move |x| [x as u8, y as u8, 7]))
            .collect();
        let mut l = Image::<Rgb8>::new(0, 0);
        let mut r = Image::<Rgb8>::new(0, 0);
        split_side_by_side(&bytes, w, h, &mut l, &mut r).unwrap();
        assert_eq!(l.size(), Size::new(2, 2));
        assert_eq!(r.size(), Size::new(2, 2));
        for y in 0..h {
            for x in 0..2 {
                assert_eq!(l.get(x, y), Some(&[x as u8, y as u8, 7]));
                assert_eq!(r.get(x, y), Some(&[(x + 2) as u8, y as u8, 7]));
            }
        }
        // The buffers are reused when the size already fits.
        let p = l.row(0).as_ptr();
        split_side_by_side(&bytes, w, h, &mut l, &mut r).unwrap();
        assert_eq!(l.row(0).as_ptr(), p);
    }

    #[test]
    fn split_refuses_odd_widths_and_short_buffers() {
        let mut l = Image::<Rgb8>::new(0, 0);
        let mut r = Image::<Rgb8>::new(0, 0);
        assert!(split_side_by_side(&[0; 9], 3, 1, &mut l, &mut r).is_err());
        assert!(split_side_by_side(&[0; 11], 4, 1, &mut l, &mut r).is_err());
    }

    #[test]
    fn yuyv_converts_like_bt601() {
        // Black (Y 16), white (Y 235) and grey are neutral; pure red is Y 81, U 90, V 240.
        let mut rgb = [0u8; 6];
        rgb_from_yuyv(&[16, 128, 235, 128], &mut rgb);
        assert_eq!(rgb, [0, 0, 0, 255, 255, 255]);
        // Both pixels of a pair share its chroma.
        rgb_from_yuyv(&[81, 90, 81, 240], &mut rgb);
        for red in rgb.chunks_exact(3) {
            assert!(red[0] >= 250 && red[1] <= 5 && red[2] <= 5, "{red:?}");
        }
        // Y 126 with neutral chroma: 1.164 · 110 = 128.
        rgb_from_yuyv(&[126, 128, 126, 128], &mut rgb);
        assert_eq!(rgb, [128; 6]);
    }

    #[test]
    fn v4l2_specs_are_checked() {
        let p = |s: &str| parse_v4l2_devices(s, &s[5..]).unwrap();
        assert_eq!(p("v4l2:/dev/video0"), ("/dev/video0".into(), None));
        assert_eq!(
            p("v4l2:/dev/video0, /dev/video2"),
            ("/dev/video0".into(), Some("/dev/video2".into()))
        );
        assert!(parse_v4l2_devices("v4l2:", "").is_err());
        assert!(parse_v4l2_devices("v4l2:a,b,c", "a,b,c").is_err());
    }

    #[cfg(not(feature = "v4l2"))]
    #[test]
    fn v4l2_without_the_feature_says_so() {
        let err = open_input("v4l2:/dev/video0").err().unwrap().to_string();
        assert!(err.contains("v4l2") && err.contains("feature"), "{err}");
        assert!(err.contains("/dev/video0"), "{err}");
    }
}
