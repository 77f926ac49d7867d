//! V4L2 cameras (cargo feature `v4l2`, through the `v4l` crate): one side-by-side UVC stereo
//! device, or two devices (left, right).
//!
//! Frames are captured by memory-mapped streaming in YUYV (converted with
//! [`super::rgb_from_yuyv`]) or RGB3. Compressed formats (MJPG) are refused with a message: ask
//! the camera for YUYV at a size it offers uncompressed. Timestamps are the driver's capture
//! times relative to the first frame (the monotonic clock when the driver gives none). Two
//! devices are not hardware-synchronised: the right frame is the one dequeued right after the
//! left.
//!
//! Building this feature compiles `v4l2-sys-mit`, whose build script runs `bindgen` and needs
//! libclang (Debian/Ubuntu: `apt-get install libclang-dev`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use stereotype_core::{Image, Rgb8, Size};
use v4l::buffer::Type;
use v4l::io::mmap::Stream as MmapStream;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;
use v4l::{Device, Format, FourCC};

use super::{FrameSource, StereoFrame, rgb_from_yuyv, split_side_by_side};
use crate::TypingError;

/// Settings of a [`V4l2Source`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct V4l2Params {
    /// Frame size to ask each device for (the whole side-by-side frame for one device); `None`
    /// keeps the device's current size.
    pub size: Option<(u32, u32)>,
    /// Memory-mapped buffers per device (the driver may give more).
    pub buffers: u32,
}

impl Default for V4l2Params {
    /// The device's current size, 4 buffers (OpenCV's V4L2 backend default).
    fn default() -> Self {
        V4l2Params {
            size: None,
            buffers: 4,
        }
    }
}

struct Camera {
    path: PathBuf,
    // The stream holds its own handle to the device; the device is kept for its lifetime.
    _dev: Device,
    stream: MmapStream<'static>,
    width: usize,
    height: usize,
    stride: usize,
    yuyv: bool,
}

impl std::fmt::Debug for Camera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Camera({}, {}x{})",
            self.path.display(),
            self.width,
            self.height
        )
    }
}

fn cap_err(path: &Path, what: &str, e: impl std::fmt::Display) -> TypingError {
    TypingError::Capture {
        input: path.to_path_buf(),
        message: format!("{what}: {e}"),
    }
}

impl Camera {
    fn open(path: &Path, params: &V4l2Params) -> Result<Camera, TypingError> {
        let dev =
            Device::with_path(path).map_err(|e| cap_err(path, "cannot open the device", e))?;
        let cur = dev
            .format()
            .map_err(|e| cap_err(path, "cannot read the format", e))?;
        let (w, h) = params.size.unwrap_or((cur.width, cur.height));
        let fmt = dev
            .set_format(&Format::new(w, h, FourCC::new(b"YUYV")))
            .map_err(|e| cap_err(path, "cannot set the format", e))?;
        let yuyv = fmt.fourcc == FourCC::new(b"YUYV");
        if !yuyv && fmt.fourcc != FourCC::new(b"RGB3") {
            return Err(cap_err(
                path,
                "unsupported pixel format",
                format!(
                    "{} (YUYV or RGB3 needed; ask for a size the camera offers uncompressed)",
                    fmt.fourcc
                ),
            ));
        }
        let stream = MmapStream::with_buffers(&dev, Type::VideoCapture, params.buffers.max(1))
            .map_err(|e| cap_err(path, "cannot start streaming", e))?;
        Ok(Camera {
            path: path.to_path_buf(),
            _dev: dev,
            stream,
            width: fmt.width as usize,
            height: fmt.height as usize,
            stride: fmt.stride as usize,
            yuyv,
        })
    }

    /// Dequeues one frame into packed RGB (`rgb`, resized as needed); returns its timestamp
    /// in ns from the driver (0 when the driver gives none).
    fn grab(&mut self, rgb: &mut Vec<u8>) -> Result<i64, TypingError> {
        let (buf, meta) = self
            .stream
            .next()
            .map_err(|e| cap_err(&self.path, "capture failed", e))?;
        let (w, h) = (self.width, self.height);
        let bpp = if self.yuyv { 2 } else { 3 };
        let stride = self.stride.max(w * bpp);
        let used = (meta.bytesused as usize).min(buf.len());
        if used < stride * (h - 1) + w * bpp {
            return Err(cap_err(
                &self.path,
                "short frame",
                format!("{used} bytes for {w}x{h}"),
            ));
        }
        rgb.resize(w * h * 3, 0);
        for (y, out) in rgb.chunks_exact_mut(w * 3).enumerate() {
            let src = &buf[y * stride..y * stride + w * bpp];
            if self.yuyv {
                rgb_from_yuyv(src, out);
            } else {
                out.copy_from_slice(src);
            }
        }
        // `time_t` and `suseconds_t` are i64 on 64-bit Linux and i32 on 32-bit targets.
        #[allow(clippy::useless_conversion)]
        let (sec, usec) = (
            i64::from(meta.timestamp.sec),
            i64::from(meta.timestamp.usec),
        );
        Ok(sec * 1_000_000_000 + usec * 1000)
    }
}

/// A V4L2 stereo camera: one side-by-side device or a pair.
#[derive(Debug)]
pub struct V4l2Source {
    cams: Vec<Camera>,
    size: Size,
    fps: Option<f64>,
    rgb: Vec<u8>,
    rgb2: Vec<u8>,
    index: usize,
    t0: Option<i64>,
    start: Instant,
}

impl V4l2Source {
    /// One side-by-side device (left half | right half).
    ///
    /// # Errors
    /// The device cannot be opened or streamed, gives a format other than YUYV/RGB3, or has an
    /// odd width.
    pub fn open_side_by_side(
        device: impl AsRef<Path>,
        params: &V4l2Params,
    ) -> Result<V4l2Source, TypingError> {
        let path = device.as_ref();
        let cam = Camera::open(path, params)?;
        if cam.width % 2 != 0 {
            return Err(cap_err(
                path,
                "not a side-by-side frame",
                format!("odd width {}", cam.width),
            ));
        }
        let size = Size::new(cam.width / 2, cam.height);
        let fps = device_fps(&cam._dev);
        Ok(V4l2Source::new(vec![cam], size, fps))
    }

    /// Two devices, `left` then `right`, of the same size.
    ///
    /// # Errors
    /// Either device cannot be opened or streamed, or their sizes differ.
    pub fn open_pair(
        left: impl AsRef<Path>,
        right: impl AsRef<Path>,
        params: &V4l2Params,
    ) -> Result<V4l2Source, TypingError> {
        let l = Camera::open(left.as_ref(), params)?;
        let r = Camera::open(right.as_ref(), params)?;
        let size = Size::new(l.width, l.height);
        if Size::new(r.width, r.height) != size {
            return Err(TypingError::FrameSize {
                path: r.path.clone(),
                expected: size,
                got: Size::new(r.width, r.height),
            });
        }
        let fps = device_fps(&l._dev);
        Ok(V4l2Source::new(vec![l, r], size, fps))
    }

    fn new(cams: Vec<Camera>, size: Size, fps: Option<f64>) -> V4l2Source {
        V4l2Source {
            cams,
            size,
            fps,
            rgb: Vec::new(),
            rgb2: Vec::new(),
            index: 0,
            t0: None,
            start: Instant::now(),
        }
    }
}

fn device_fps(dev: &Device) -> Option<f64> {
    let p = dev.params().ok()?;
    let (n, d) = (p.interval.numerator, p.interval.denominator);
    (n > 0 && d > 0).then(|| f64::from(d) / f64::from(n))
}

impl FrameSource for V4l2Source {
    fn size(&self) -> Size {
        self.size
    }

    fn fps(&self) -> Option<f64> {
        self.fps
    }

    fn next_frame(&mut self, out: &mut StereoFrame) -> Result<bool, TypingError> {
        let t = match self.cams.as_mut_slice() {
            [one] => {
                let t = one.grab(&mut self.rgb)?;
                split_side_by_side(
                    &self.rgb,
                    one.width,
                    one.height,
                    &mut out.left,
                    &mut out.right,
                )?;
                t
            }
            [l, r] => {
                let t = l.grab(&mut self.rgb)?;
                r.grab(&mut self.rgb2)?;
                for (img, bytes) in [(&mut out.left, &self.rgb), (&mut out.right, &self.rgb2)] {
                    if img.size() != self.size {
                        *img = Image::<Rgb8>::new(self.size.width, self.size.height);
                    }
                    for (row, src) in img.rows_mut().zip(bytes.chunks_exact(self.size.width * 3)) {
                        for (d, s) in row.iter_mut().zip(src.chunks_exact(3)) {
                            *d = [s[0], s[1], s[2]];
                        }
                    }
                }
                t
            }
            _ => return Ok(false),
        };
        let t = if t > 0 {
            t
        } else {
            self.start.elapsed().as_nanos() as i64
        };
        let t0 = *self.t0.get_or_insert(t);
        out.index = self.index;
        out.t_ns = t - t0;
        self.index += 1;
        Ok(true)
    }
}
