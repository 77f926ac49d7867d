//! A recording folder (DESIGN.md §3): `frames.csv` (`index,timestamp_ns`), `left/NNNNNN.png`,
//! `right/NNNNNN.png`, `rig.yaml`, optional `layout.json`.
//!
//! `frames.csv` is checked whole when the folder is opened (header, numbers, increasing indices
//! and timestamps, every listed image present), so a bad recording fails before the first
//! event. Missing indices are allowed and reported by [`FrameSource::gaps`]. `truth.json` is
//! never opened here: the recogniser must not see the ground truth.

use std::path::{Path, PathBuf};

use stereotype_core::{Image, Rgb8, Size, io};

use super::{FrameSource, StereoFrame};
use crate::TypingError;

/// The largest run of missing indices accepted between two rows of `frames.csv`: more is a
/// corrupt file rather than dropped frames (a million frames is over 4 hours at 60 fps).
const MAX_GAP: usize = 1_000_000;

/// A recorded clip read frame by frame from its folder.
#[derive(Debug)]
pub struct RecordingSource {
    dir: PathBuf,
    /// `(index, timestamp_ns)` of each row of `frames.csv`, in file order.
    rows: Vec<(usize, i64)>,
    gaps: Vec<usize>,
    size: Size,
    fps: Option<f64>,
    next: usize,
    /// The first frame, decoded by `open` to learn the size, handed out by the first read.
    first: Option<(Image<Rgb8>, Image<Rgb8>)>,
}

impl RecordingSource {
    /// Opens a recording folder: reads and checks `frames.csv`, checks that every listed image
    /// exists, and decodes the first frame to learn the size.
    ///
    /// # Errors
    /// A missing `frames.csv` or image ([`TypingError::Io`] naming it); a wrong header, a
    /// non-numeric field, an index or timestamp that does not increase, or no frames at all
    /// ([`TypingError::BadFile`] naming the line); a first frame that cannot be decoded or whose
    /// two views differ in size.
    pub fn open(dir: impl AsRef<Path>) -> Result<RecordingSource, TypingError> {
        let dir = dir.as_ref().to_path_buf();
        let csv_path = dir.join("frames.csv");
        let text = std::fs::read_to_string(&csv_path).map_err(|source| TypingError::Io {
            path: csv_path.clone(),
            source,
        })?;
        let (rows, gaps) = parse_frames_csv(&text, &csv_path)?;
        for (line, &(index, _)) in rows.iter().enumerate() {
            for path in [
                view_path(&dir, "left", index),
                view_path(&dir, "right", index),
            ] {
                if !path.is_file() {
                    return Err(TypingError::Io {
                        path,
                        source: std::io::Error::new(
                            std::io::ErrorKind::NotFound,
                            format!(
                                "frame image missing (listed on line {} of frames.csv)",
                                line + 2
                            ),
                        ),
                    });
                }
            }
        }
        let first_index = rows[0].0;
        let left = decode(&view_path(&dir, "left", first_index))?;
        let size = left.size();
        let right = decode_sized(&view_path(&dir, "right", first_index), size)?;
        let fps = nominal_fps(&rows);
        Ok(RecordingSource {
            dir,
            rows,
            gaps,
            size,
            fps,
            next: 0,
            first: Some((left, right)),
        })
    }

    /// The number of frames listed in `frames.csv`.
    #[must_use]
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether the recording has no frames (never true for an opened recording).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The recording folder.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// `(index, timestamp_ns)` of every frame, in order.
    #[must_use]
    pub fn timestamps(&self) -> &[(usize, i64)] {
        &self.rows
    }

    /// Moves reading to the `pos`-th frame of the file (0 = the first row of `frames.csv`,
    /// whatever its index); past the end, the next read returns `Ok(false)`.
    pub fn seek(&mut self, pos: usize) {
        if pos != 0 {
            self.first = None;
        }
        self.next = pos.min(self.rows.len());
    }
}

impl FrameSource for RecordingSource {
    fn size(&self) -> Size {
        self.size
    }

    fn fps(&self) -> Option<f64> {
        self.fps
    }

    /// Decodes the next listed frame. The decoder returns fresh buffers, which are moved (not
    /// copied) into `out`. A frame that fails to decode is skipped by the next call, so a
    /// caller may report the error and go on.
    fn next_frame(&mut self, out: &mut StereoFrame) -> Result<bool, TypingError> {
        let Some(&(index, t_ns)) = self.rows.get(self.next) else {
            return Ok(false);
        };
        self.next += 1;
        let (left, right) = match self.first.take() {
            Some(pair) if self.next == 1 => pair,
            _ => (
                decode_sized(&view_path(&self.dir, "left", index), self.size)?,
                decode_sized(&view_path(&self.dir, "right", index), self.size)?,
            ),
        };
        out.left = left;
        out.right = right;
        out.index = index;
        out.t_ns = t_ns;
        Ok(true)
    }

    fn frame_count(&self) -> Option<usize> {
        Some(self.rows.len())
    }

    /// `rig.yaml` in the folder, when it exists.
    fn rig_path(&self) -> Option<PathBuf> {
        Some(self.dir.join("rig.yaml")).filter(|p| p.is_file())
    }

    /// `layout.json` in the folder, when it exists.
    fn layout_path(&self) -> Option<PathBuf> {
        Some(self.dir.join("layout.json")).filter(|p| p.is_file())
    }

    fn gaps(&self) -> &[usize] {
        &self.gaps
    }
}

fn view_path(dir: &Path, view: &str, index: usize) -> PathBuf {
    dir.join(view).join(format!("{index:06}.png"))
}

fn decode(path: &Path) -> Result<Image<Rgb8>, TypingError> {
    io::read_rgb8(path).map_err(|source| TypingError::FrameImage {
        path: path.to_path_buf(),
        source,
    })
}

fn decode_sized(path: &Path, expected: Size) -> Result<Image<Rgb8>, TypingError> {
    let img = decode(path)?;
    if img.size() != expected {
        return Err(TypingError::FrameSize {
            path: path.to_path_buf(),
            expected,
            got: img.size(),
        });
    }
    Ok(img)
}

/// The frame rate from the median interval between timestamps (robust to a few dropped frames,
/// which lengthen single intervals); `None` for a single frame.
fn nominal_fps(rows: &[(usize, i64)]) -> Option<f64> {
    let mut dt: Vec<f64> = rows
        .windows(2)
        .map(|w| (w[1].1 - w[0].1) as f64 / (w[1].0 - w[0].0) as f64)
        .collect();
    if dt.is_empty() {
        return None;
    }
    dt.sort_by(f64::total_cmp);
    let m = dt[dt.len() / 2];
    (m > 0.0).then(|| 1e9 / m)
}

fn bad(path: &Path, field: String, expected: String) -> TypingError {
    TypingError::BadFile {
        path: path.to_path_buf(),
        field,
        expected,
    }
}

/// `(index, timestamp_ns)` rows of `frames.csv`.
pub(super) type Rows = Vec<(usize, i64)>;

/// Parses `frames.csv`: returns the rows and the missing indices between them.
pub(super) fn parse_frames_csv(text: &str, path: &Path) -> Result<(Rows, Vec<usize>), TypingError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text.lines().enumerate();
    let header = lines.next().map_or("", |(_, l)| l);
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols != ["index", "timestamp_ns"] {
        return Err(bad(
            path,
            "line 1 (header)".into(),
            format!("`index,timestamp_ns`, got `{}`", header.trim()),
        ));
    }
    let mut rows: Vec<(usize, i64)> = Vec::new();
    let mut gaps = Vec::new();
    for (i, line) in lines {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != 2 {
            return Err(bad(
                path,
                format!("line {n}"),
                format!(
                    "2 fields (index,timestamp_ns), got {}: `{line}`",
                    fields.len()
                ),
            ));
        }
        let index: usize = fields[0].parse().map_err(|_| {
            bad(
                path,
                format!("line {n}, index"),
                format!("a whole number ≥ 0, got `{}`", fields[0]),
            )
        })?;
        let t: i64 = fields[1].parse().map_err(|_| {
            bad(
                path,
                format!("line {n}, timestamp_ns"),
                format!("a whole number of nanoseconds, got `{}`", fields[1]),
            )
        })?;
        if let Some(&(pi, pt)) = rows.last() {
            if index <= pi {
                return Err(bad(
                    path,
                    format!("line {n}, index"),
                    format!("an index greater than the previous row's {pi}, got {index}"),
                ));
            }
            if t <= pt {
                return Err(bad(
                    path,
                    format!("line {n}, timestamp_ns"),
                    format!("a timestamp greater than the previous row's {pt} ns, got {t} ns"),
                ));
            }
            let missing = index - pi - 1;
            if missing > MAX_GAP {
                return Err(bad(
                    path,
                    format!("line {n}, index"),
                    format!(
                        "at most {MAX_GAP} missing frames between two rows, got {missing} \
                         ({pi} then {index})"
                    ),
                ));
            }
            gaps.extend(pi + 1..index);
        }
        rows.push((index, t));
    }
    if rows.is_empty() {
        return Err(bad(
            path,
            "rows".into(),
            "at least one frame after the header".into(),
        ));
    }
    Ok((rows, gaps))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<(Rows, Vec<usize>), String> {
        parse_frames_csv(s, Path::new("rec/frames.csv")).map_err(|e| e.to_string())
    }

    #[test]
    fn good_csv_with_gaps() {
        let (rows, gaps) = parse("index,timestamp_ns\n0,0\n1,16666667\n4,66666667\n\n").unwrap();
        assert_eq!(rows, vec![(0, 0), (1, 16_666_667), (4, 66_666_667)]);
        assert_eq!(gaps, vec![2, 3]);
        // Three frames at 60 fps with a 3-frame interval: the per-frame median is 1/60 s.
        assert!((nominal_fps(&rows).unwrap() - 60.0).abs() < 1e-3);
        // A byte-order mark and CRLF line ends are accepted.
        let (rows, _) = parse("\u{feff}index,timestamp_ns\r\n0,5\r\n").unwrap();
        assert_eq!(rows, vec![(0, 5)]);
    }

    #[test]
    fn bad_csv_names_the_line() {
        let e = parse("frame,t\n0,0\n").unwrap_err();
        assert!(
            e.contains("line 1") && e.contains("index,timestamp_ns"),
            "{e}"
        );
        let e = parse("index,timestamp_ns\n0,0\n1,abc\n").unwrap_err();
        assert!(
            e.contains("line 3, timestamp_ns") && e.contains("`abc`"),
            "{e}"
        );
        let e = parse("index,timestamp_ns\n0,0\nx,5\n").unwrap_err();
        assert!(e.contains("line 3, index"), "{e}");
        let e = parse("index,timestamp_ns\n0,10\n1,10\n").unwrap_err();
        assert!(
            e.contains("line 3, timestamp_ns") && e.contains("greater"),
            "{e}"
        );
        let e = parse("index,timestamp_ns\n3,10\n2,20\n").unwrap_err();
        assert!(e.contains("line 3, index"), "{e}");
        let e = parse("index,timestamp_ns\n0,10,7\n").unwrap_err();
        assert!(e.contains("line 2") && e.contains("2 fields"), "{e}");
        let e = parse("index,timestamp_ns\n").unwrap_err();
        assert!(e.contains("at least one frame"), "{e}");
        let e = parse("index,timestamp_ns\n0,0\n99999999,5\n").unwrap_err();
        assert!(e.contains("missing frames"), "{e}");
        assert!(e.contains("rec/frames.csv"), "{e}");
    }
}
