//! Side-by-side stereo video (left half | right half of each frame), decoded by an `ffmpeg`
//! binary into packed RGB: `ffmpeg -i FILE -map 0:v:0 -f rawvideo -pix_fmt rgb24 -`.
//!
//! The frame size and rate come from `ffprobe` when it is installed, else from the stream line
//! that `ffmpeg -i FILE` prints (`Stream #0:0: Video: h264 …, 1280x480 …, 30 fps, …`).
//! Timestamps are `index / fps` (ffmpeg's default constant-rate output makes the index the
//! clock). Without `ffmpeg` the error says so and how to install it.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};

use stereotype_core::Size;

use super::{FrameSource, StereoFrame, split_side_by_side};
use crate::TypingError;

/// How to install the decoder, for [`TypingError::MissingTool`].
const FFMPEG_HINT: &str = "install ffmpeg (Debian/Ubuntu: `apt-get install ffmpeg`, Fedora: \
                           `dnf install ffmpeg`, macOS: `brew install ffmpeg`), or give a \
                           recording folder instead of a video";

/// Settings of a [`VideoSource`].
#[derive(Clone, Debug, PartialEq)]
pub struct VideoParams {
    /// The `ffmpeg` program (a name looked up on `PATH`, or a path).
    pub ffmpeg: PathBuf,
    /// The `ffprobe` program; when it is missing the stream line of `ffmpeg -i` is parsed.
    pub ffprobe: PathBuf,
    /// Frame rate to use for the timestamps instead of the one the file declares (frames/s).
    pub fps: Option<f64>,
}

impl Default for VideoParams {
    /// The programs found on `PATH`, and the file's own frame rate.
    fn default() -> Self {
        VideoParams {
            ffmpeg: PathBuf::from("ffmpeg"),
            ffprobe: PathBuf::from("ffprobe"),
            fps: None,
        }
    }
}

impl VideoParams {
    /// Checks the fields.
    ///
    /// # Errors
    /// [`TypingError::InvalidParam`] when `fps` is given and is not a finite positive number.
    pub fn validate(&self) -> Result<(), TypingError> {
        if let Some(f) = self.fps
            && !(f.is_finite() && f > 0.0)
        {
            return Err(TypingError::InvalidParam {
                name: "fps",
                got: f.to_string(),
                expected: "a finite frame rate > 0 frames/s",
            });
        }
        Ok(())
    }
}

/// What a probe found about the video stream.
#[derive(Clone, Copy, Debug, PartialEq)]
struct StreamInfo {
    width: usize,
    height: usize,
    fps: Option<f64>,
}

/// A side-by-side stereo video read through an `ffmpeg` child process.
///
/// Each decoded frame of `2w × h` pixels becomes a [`StereoFrame`] of two `w × h` views. The
/// decoder's output buffer and the frame's images are reused from frame to frame.
#[derive(Debug)]
pub struct VideoSource {
    path: PathBuf,
    child: Child,
    stdout: ChildStdout,
    stderr: Option<std::thread::JoinHandle<String>>,
    full: Size,
    fps: f64,
    buf: Vec<u8>,
    next_index: usize,
    done: bool,
}

impl VideoSource {
    /// Opens `path` with the programs on `PATH`.
    ///
    /// # Errors
    /// As [`VideoSource::open_with`].
    pub fn open(path: impl AsRef<Path>) -> Result<VideoSource, TypingError> {
        VideoSource::open_with(path, &VideoParams::default())
    }

    /// Opens `path`: probes its size and rate and starts the decoder.
    ///
    /// # Errors
    /// The file does not exist; `ffmpeg` is not installed ([`TypingError::MissingTool`], with
    /// how to install it); the file has no video stream, an odd width (it cannot be split in
    /// two halves) or no frame rate (give [`VideoParams::fps`]).
    pub fn open_with(
        path: impl AsRef<Path>,
        params: &VideoParams,
    ) -> Result<VideoSource, TypingError> {
        params.validate()?;
        let path = path.as_ref().to_path_buf();
        if let Err(source) = std::fs::metadata(&path) {
            return Err(TypingError::Io { path, source });
        }
        let info = probe(&path, params)?;
        if info.width % 2 != 0 {
            return Err(TypingError::BadFile {
                path,
                field: "frame width".into(),
                expected: format!(
                    "an even width for a side-by-side stereo video (left half | right half), \
                     got {}x{}",
                    info.width, info.height
                ),
            });
        }
        let fps = params
            .fps
            .or(info.fps)
            .ok_or_else(|| TypingError::BadFile {
                path: path.clone(),
                field: "frame rate".into(),
                expected: "a declared frame rate (none found: give the rate explicitly)".into(),
            })?;
        let mut child = spawn(
            &params.ffmpeg,
            &path,
            &[
                "-nostdin",
                "-hide_banner",
                "-loglevel",
                "error",
                "-i",
                &path.to_string_lossy(),
                "-map",
                "0:v:0",
                "-f",
                "rawvideo",
                "-pix_fmt",
                "rgb24",
                "-",
            ],
        )?;
        let (Some(stdout), Some(mut err)) = (child.stdout.take(), child.stderr.take()) else {
            let _ = child.kill();
            let _ = child.wait();
            return Err(capture(
                &path,
                "could not connect to ffmpeg's output".into(),
            ));
        };
        // One thread drains the decoder's messages so a chatty stream can never fill the pipe
        // and stall the decoder; we read them when the stream ends.
        let stderr = std::thread::Builder::new()
            .name("ffmpeg-stderr".into())
            .spawn(move || {
                let mut s = Vec::new();
                let _ = err.read_to_end(&mut s);
                let s = String::from_utf8_lossy(&s);
                let tail: Vec<&str> = s.lines().rev().take(8).collect();
                tail.into_iter().rev().collect::<Vec<_>>().join("\n")
            })
            .ok();
        Ok(VideoSource {
            path,
            child,
            stdout,
            stderr,
            full: Size::new(info.width, info.height),
            fps,
            buf: vec![0; info.width * info.height * 3],
            next_index: 0,
            done: false,
        })
    }

    /// The size of a whole decoded frame (both views side by side).
    #[must_use]
    pub fn full_size(&self) -> Size {
        self.full
    }

    /// The decoder's last messages (after the end of the stream).
    fn finish(&mut self) -> Result<(), TypingError> {
        self.done = true;
        let status = self
            .child
            .wait()
            .map_err(|e| capture(&self.path, format!("waiting for ffmpeg failed: {e}")))?;
        let messages = self
            .stderr
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if status.success() {
            Ok(())
        } else {
            Err(capture(
                &self.path,
                format!(
                    "ffmpeg failed ({status}) after {} frames: {}",
                    self.next_index,
                    if messages.is_empty() {
                        "no message"
                    } else {
                        &messages
                    }
                ),
            ))
        }
    }
}

impl FrameSource for VideoSource {
    fn size(&self) -> Size {
        Size::new(self.full.width / 2, self.full.height)
    }

    fn fps(&self) -> Option<f64> {
        Some(self.fps)
    }

    fn next_frame(&mut self, out: &mut StereoFrame) -> Result<bool, TypingError> {
        if self.done {
            return Ok(false);
        }
        let got = fill(&mut self.stdout, &mut self.buf)
            .map_err(|e| capture(&self.path, format!("reading ffmpeg's output failed: {e}")))?;
        if got == 0 {
            self.finish()?;
            return Ok(false);
        }
        if got < self.buf.len() {
            self.finish()?;
            return Err(capture(
                &self.path,
                format!(
                    "frame {} is truncated: {got} of {} bytes",
                    self.next_index,
                    self.buf.len()
                ),
            ));
        }
        split_side_by_side(
            &self.buf,
            self.full.width,
            self.full.height,
            &mut out.left,
            &mut out.right,
        )?;
        out.index = self.next_index;
        out.t_ns = (self.next_index as f64 * 1e9 / self.fps).round() as i64;
        self.next_index += 1;
        Ok(true)
    }
}

impl Drop for VideoSource {
    fn drop(&mut self) {
        if !self.done {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Reads until `buf` is full or the stream ends; returns the number of bytes read.
fn fill(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

fn capture(path: &Path, message: String) -> TypingError {
    TypingError::Capture {
        input: path.to_path_buf(),
        message,
    }
}

/// Starts `tool args…` with stdout and stderr piped; a missing program is
/// [`TypingError::MissingTool`].
fn spawn(tool: &Path, input: &Path, args: &[&str]) -> Result<Child, TypingError> {
    Command::new(tool)
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| missing_or(tool, input, e))
}

fn missing_or(tool: &Path, input: &Path, e: std::io::Error) -> TypingError {
    if e.kind() == std::io::ErrorKind::NotFound {
        TypingError::MissingTool {
            tool: tool.display().to_string(),
            input: input.to_path_buf(),
            hint: FFMPEG_HINT,
        }
    } else {
        capture(input, format!("could not start {}: {e}", tool.display()))
    }
}

/// Size and rate of the first video stream: `ffprobe` when it is installed, else `ffmpeg -i`.
fn probe(path: &Path, params: &VideoParams) -> Result<StreamInfo, TypingError> {
    let p = path.to_string_lossy();
    let probe = Command::new(&params.ffprobe)
        .args([
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=width,height,r_frame_rate,avg_frame_rate",
            "-of",
            "default=noprint_wrappers=1",
            &p,
        ])
        .stdin(Stdio::null())
        .output();
    match probe {
        Ok(out) if out.status.success() => parse_ffprobe(&String::from_utf8_lossy(&out.stdout))
            .ok_or_else(|| TypingError::BadFile {
                path: path.to_path_buf(),
                field: "video stream".into(),
                expected: format!(
                    "a video stream with a width and height (ffprobe said: {})",
                    String::from_utf8_lossy(&out.stdout).trim()
                ),
            }),
        Ok(out) => Err(TypingError::BadFile {
            path: path.to_path_buf(),
            field: "video".into(),
            expected: format!(
                "a video ffprobe can read ({})",
                String::from_utf8_lossy(&out.stderr).trim()
            ),
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            // No ffprobe: ffmpeg prints the stream line when given only an input (and then
            // exits with an error because there is no output, which is expected).
            let out = Command::new(&params.ffmpeg)
                .args(["-nostdin", "-hide_banner", "-i", &p])
                .stdin(Stdio::null())
                .output()
                .map_err(|e| missing_or(&params.ffmpeg, path, e))?;
            let text = String::from_utf8_lossy(&out.stderr);
            parse_ffmpeg_banner(&text).ok_or_else(|| TypingError::BadFile {
                path: path.to_path_buf(),
                field: "video stream".into(),
                expected: format!(
                    "a video stream ffmpeg can read ({})",
                    text.lines().last().unwrap_or("").trim()
                ),
            })
        }
        Err(e) => Err(capture(
            path,
            format!("could not start {}: {e}", params.ffprobe.display()),
        )),
    }
}

/// A rate written `num/den` or as a decimal; `None` for `0/0` and other non-positive rates.
fn parse_rate(s: &str) -> Option<f64> {
    let r = match s.split_once('/') {
        Some((n, d)) => n.trim().parse::<f64>().ok()? / d.trim().parse::<f64>().ok()?,
        None => s.trim().parse::<f64>().ok()?,
    };
    (r.is_finite() && r > 0.0).then_some(r)
}

/// `key=value` lines of `ffprobe -show_entries stream=width,height,r_frame_rate,avg_frame_rate`.
fn parse_ffprobe(text: &str) -> Option<StreamInfo> {
    let (mut w, mut h, mut r, mut avg) = (None, None, None, None);
    for line in text.lines() {
        let Some((k, v)) = line.split_once('=') else {
            continue;
        };
        match k.trim() {
            "width" => w = v.trim().parse().ok(),
            "height" => h = v.trim().parse().ok(),
            "r_frame_rate" => r = parse_rate(v),
            "avg_frame_rate" => avg = parse_rate(v),
            _ => {}
        }
    }
    let (width, height): (usize, usize) = (w?, h?);
    (width > 0 && height > 0).then_some(StreamInfo {
        width,
        height,
        fps: avg.or(r),
    })
}

/// The first `Stream … Video: …, WxH …, R fps, …` line of `ffmpeg -i`.
fn parse_ffmpeg_banner(text: &str) -> Option<StreamInfo> {
    let line = text
        .lines()
        .find(|l| l.contains("Stream #") && l.contains("Video:"))?;
    let video = &line[line.find("Video:")? + "Video:".len()..];
    let mut size = None;
    for tok in video.split([',', ' ', '[', ']']) {
        if let Some((a, b)) = tok.split_once('x')
            && let (Ok(w), Ok(h)) = (a.parse::<usize>(), b.parse::<usize>())
            && w > 0
            && h > 0
        {
            size = Some((w, h));
            break;
        }
    }
    let (width, height) = size?;
    let fps = video
        .split(',')
        .map(str::trim)
        .find_map(|part| part.strip_suffix(" fps"))
        .and_then(parse_rate);
    Some(StreamInfo { width, height, fps })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ffprobe_output_is_parsed() {
        let s = "width=1280\nheight=480\nr_frame_rate=30000/1001\navg_frame_rate=30/1\n";
        let i = parse_ffprobe(s).unwrap();
        assert_eq!((i.width, i.height), (1280, 480));
        assert_eq!(i.fps, Some(30.0));
        let s = "width=640\nheight=240\nr_frame_rate=25/1\navg_frame_rate=0/0\n";
        assert_eq!(parse_ffprobe(s).unwrap().fps, Some(25.0));
        assert!(parse_ffprobe("height=240\n").is_none());
    }

    #[test]
    fn ffmpeg_banner_is_parsed() {
        let s = "Input #0, mov,mp4,m4a,3gp,3g2,mj2, from 'a.mp4':\n  Duration: 00:00:01.00\n    \
                 Stream #0:0[0x1](und): Video: h264 (High) (avc1 / 0x31637661), \
                 yuv420p(progressive), 1280x480 [SAR 1:1 DAR 8:3], 120 kb/s, 29.97 fps, \
                 29.97 tbr, 30k tbn (default)\nAt least one output file must be specified\n";
        let i = parse_ffmpeg_banner(s).unwrap();
        assert_eq!((i.width, i.height), (1280, 480));
        assert!((i.fps.unwrap() - 29.97).abs() < 1e-9);
        // The codec tag `0x31637661` is not a size; no stream line is no info.
        assert!(parse_ffmpeg_banner("Input #0\nno streams\n").is_none());
    }

    #[test]
    fn params_are_validated() {
        assert!(VideoParams::default().validate().is_ok());
        let bad = VideoParams {
            fps: Some(0.0),
            ..VideoParams::default()
        };
        assert!(bad.validate().is_err());
    }
}
