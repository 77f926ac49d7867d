//! Frame sources on small synthetic inputs whose every pixel is known: recordings (good, with
//! gaps, and each kind of damage), `open_input` dispatch, and side-by-side video through
//! `ffmpeg` (only where it is installed; the missing-binary error is checked everywhere).
//!
//! Images are written losslessly (PNG, and the PNG codec inside Matroska for the video), so
//! every decoded pixel must equal the one written: the tolerance is zero.

use std::path::Path;
use std::process::Command;

use stereotype_core::{Image, Rgb8, Size, io};
use stereotype_typing::TypingError;
use stereotype_typing::source::{
    FrameSource, RecordingSource, StereoFrame, VideoParams, VideoSource, open_input,
};

/// The left view's pixel of frame `i`: a function of position and frame number.
fn left_px(i: usize, x: usize, y: usize) -> Rgb8 {
    [(10 * i + x) as u8, (20 + y) as u8, 200]
}
fn right_px(i: usize, x: usize, y: usize) -> Rgb8 {
    [(100 + i) as u8, x as u8, (y * 3) as u8]
}

/// Writes a recording of `frames` `(index, t_ns)` of `w × h` views; the right view of frame
/// index 1 is grey when `grey_right1`.
fn write_recording(dir: &Path, frames: &[(usize, i64)], w: usize, h: usize, grey_right1: bool) {
    std::fs::create_dir_all(dir.join("left")).unwrap();
    std::fs::create_dir_all(dir.join("right")).unwrap();
    let mut csv = String::from("index,timestamp_ns\n");
    for &(i, t) in frames {
        csv.push_str(&format!("{i},{t}\n"));
        let l = Image::from_fn(w, h, |x, y| left_px(i, x, y));
        io::save(dir.join(format!("left/{i:06}.png")), &l.view()).unwrap();
        let rp = dir.join(format!("right/{i:06}.png"));
        if grey_right1 && i == 1 {
            let g = Image::<u8>::from_fn(w, h, |x, y| (x + 10 * y) as u8);
            io::save(rp, &g.view()).unwrap();
        } else {
            let r = Image::from_fn(w, h, |x, y| right_px(i, x, y));
            io::save(rp, &r.view()).unwrap();
        }
    }
    std::fs::write(dir.join("frames.csv"), csv).unwrap();
}

fn read_all(src: &mut dyn FrameSource) -> Result<Vec<StereoFrame>, TypingError> {
    let mut out = Vec::new();
    let mut f = StereoFrame::default();
    while src.next_frame(&mut f)? {
        out.push(f.clone());
    }
    Ok(out)
}

#[test]
fn recording_reads_every_frame_in_order() {
    let d = tempfile::tempdir().unwrap();
    // 30 fps with index 3 dropped.
    let frames = [(0, 0), (1, 33_333_333), (2, 66_666_667), (4, 133_333_333)];
    write_recording(d.path(), &frames, 6, 4, true);
    std::fs::write(d.path().join("rig.yaml"), "%YAML:1.0\n").unwrap();
    // Ground truth that cannot be parsed: a source that read it would fail.
    std::fs::write(d.path().join("truth.json"), "not json {").unwrap();
    let mut src = RecordingSource::open(d.path()).unwrap();
    assert_eq!(src.len(), 4);
    assert_eq!(src.frame_count(), Some(4));
    assert_eq!(src.size(), Size::new(6, 4));
    assert_eq!(src.gaps(), &[3]);
    // The median per-frame interval is 1/30 s.
    assert!((src.fps().unwrap() - 30.0).abs() < 1e-3, "{:?}", src.fps());
    assert_eq!(src.rig_path(), Some(d.path().join("rig.yaml")));
    assert_eq!(src.layout_path(), None);
    let got = read_all(&mut src).unwrap();
    assert_eq!(got.len(), 4);
    for (f, &(i, t)) in got.iter().zip(&frames) {
        assert_eq!((f.index, f.t_ns), (i, t));
        for y in 0..4 {
            for x in 0..6 {
                assert_eq!(
                    f.left.get(x, y),
                    Some(&left_px(i, x, y)),
                    "left {i} ({x},{y})"
                );
                let want = if i == 1 {
                    // A grey PNG becomes RGB with the grey level in each channel.
                    let g = (x + 10 * y) as u8;
                    [g, g, g]
                } else {
                    right_px(i, x, y)
                };
                assert_eq!(f.right.get(x, y), Some(&want), "right {i} ({x},{y})");
            }
        }
    }
    assert!((got[1].t_ms() - 33.333_333).abs() < 1e-6);
    // After the end the source stays at the end; seeking back replays it.
    let mut f = StereoFrame::default();
    assert!(!src.next_frame(&mut f).unwrap());
    src.seek(2);
    assert!(src.next_frame(&mut f).unwrap());
    assert_eq!(f.index, 2);
}

#[test]
fn recording_errors_name_the_file() {
    let d = tempfile::tempdir().unwrap();
    let e = RecordingSource::open(d.path()).unwrap_err().to_string();
    assert!(e.contains("frames.csv"), "{e}");

    write_recording(d.path(), &[(0, 0), (1, 10)], 4, 3, false);
    std::fs::write(d.path().join("frames.csv"), "index,t\n0,0\n").unwrap();
    let e = RecordingSource::open(d.path()).unwrap_err().to_string();
    assert!(
        e.contains("line 1") && e.contains("index,timestamp_ns"),
        "{e}"
    );
    std::fs::write(
        d.path().join("frames.csv"),
        "index,timestamp_ns\n0,0\n1,1e3\n",
    )
    .unwrap();
    let e = RecordingSource::open(d.path()).unwrap_err().to_string();
    assert!(
        e.contains("line 3, timestamp_ns") && e.contains("`1e3`"),
        "{e}"
    );
    std::fs::write(
        d.path().join("frames.csv"),
        "index,timestamp_ns\n0,50\n1,40\n",
    )
    .unwrap();
    let e = RecordingSource::open(d.path()).unwrap_err().to_string();
    assert!(e.contains("line 3") && e.contains("greater"), "{e}");

    // A listed frame whose image is missing.
    std::fs::write(
        d.path().join("frames.csv"),
        "index,timestamp_ns\n0,0\n1,10\n2,20\n",
    )
    .unwrap();
    let e = RecordingSource::open(d.path()).unwrap_err().to_string();
    assert!(e.contains("000002.png") && e.contains("line 4"), "{e}");
}

#[test]
fn a_frame_of_another_size_is_an_error_after_the_good_ones() {
    let d = tempfile::tempdir().unwrap();
    write_recording(d.path(), &[(0, 0), (1, 10), (2, 20)], 4, 3, false);
    let small = Image::from_fn(3, 3, |x, y| left_px(2, x, y));
    io::save(d.path().join("left/000002.png"), &small.view()).unwrap();
    let mut src = RecordingSource::open(d.path()).unwrap();
    let mut f = StereoFrame::default();
    assert!(src.next_frame(&mut f).unwrap());
    assert!(src.next_frame(&mut f).unwrap());
    assert_eq!(f.index, 1);
    let e = src.next_frame(&mut f).unwrap_err();
    assert!(matches!(e, TypingError::FrameSize { .. }), "{e:?}");
    let e = e.to_string();
    assert!(
        e.contains("left/000002.png") && e.contains("3x3") && e.contains("4x3"),
        "{e}"
    );
    // The bad frame is skipped: the source is then at its end.
    assert!(!src.next_frame(&mut f).unwrap());

    // The two views of the first frame differ: opening fails, naming the right view.
    let d = tempfile::tempdir().unwrap();
    write_recording(d.path(), &[(0, 0)], 4, 3, false);
    let r = Image::from_fn(4, 2, |x, y| right_px(0, x, y));
    io::save(d.path().join("right/000000.png"), &r.view()).unwrap();
    let e = RecordingSource::open(d.path()).unwrap_err().to_string();
    assert!(
        e.contains("right/000000.png") && e.contains("4x2") && e.contains("4x3"),
        "{e}"
    );
}

#[test]
fn open_input_dispatches_by_spec() {
    let d = tempfile::tempdir().unwrap();
    write_recording(d.path(), &[(0, 0), (1, 10)], 4, 2, false);
    std::fs::write(d.path().join("layout.json"), "{}").unwrap();
    let mut src = open_input(d.path().to_str().unwrap()).unwrap();
    assert_eq!(src.frame_count(), Some(2));
    assert_eq!(src.layout_path(), Some(d.path().join("layout.json")));
    assert_eq!(read_all(src.as_mut()).unwrap().len(), 2);
    let e = open_input("/no/such/thing.mkv").err().unwrap().to_string();
    assert!(e.contains("/no/such/thing.mkv"), "{e}");
    let e = open_input("v4l2:").err().unwrap().to_string();
    assert!(e.contains("v4l2:/dev/videoN"), "{e}");
}

#[test]
fn video_without_ffmpeg_says_how_to_install_it() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("v.mkv");
    std::fs::write(&file, b"not really a video").unwrap();
    let params = VideoParams {
        ffmpeg: "/nonexistent/ffmpeg".into(),
        ffprobe: "/nonexistent/ffprobe".into(),
        fps: None,
    };
    let e = VideoSource::open_with(&file, &params).unwrap_err();
    assert!(matches!(e, TypingError::MissingTool { .. }), "{e:?}");
    let e = e.to_string();
    assert!(
        e.contains("ffmpeg") && e.contains("apt-get install ffmpeg"),
        "{e}"
    );
    assert!(e.contains("v.mkv"), "{e}");
}

fn have(tool: &str) -> bool {
    Command::new(tool)
        .arg("-version")
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn side_by_side_video_splits_into_views() {
    if !have("ffmpeg") {
        eprintln!("ffmpeg is not installed: skipping the video decoding test");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    // Three 8×4 side-by-side frames at 10 fps: left half left_px, right half right_px.
    let (w, h, n) = (8, 4, 3);
    let mut raw = Vec::new();
    for i in 0..n {
        for y in 0..h {
            for x in 0..w {
                let p = if x < w / 2 {
                    left_px(i, x, y)
                } else {
                    right_px(i, x - w / 2, y)
                };
                raw.extend_from_slice(&p);
            }
        }
    }
    std::fs::write(d.path().join("in.rgb"), &raw).unwrap();
    let file = d.path().join("sbs.mkv");
    let st = Command::new("ffmpeg")
        .args([
            "-v", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", "8x4", "-r", "10",
        ])
        .arg("-i")
        .arg(d.path().join("in.rgb"))
        .args(["-c:v", "png"])
        .arg(&file)
        .status()
        .unwrap();
    assert!(st.success());
    for ffprobe in ["ffprobe", "/nonexistent/ffprobe"] {
        // With ffprobe, and with the fallback that parses ffmpeg's stream line.
        let params = VideoParams {
            ffprobe: ffprobe.into(),
            ..VideoParams::default()
        };
        let mut src = VideoSource::open_with(&file, &params).unwrap();
        assert_eq!(src.size(), Size::new(4, 4), "{ffprobe}");
        assert_eq!(src.fps(), Some(10.0), "{ffprobe}");
        let got = read_all(&mut src).unwrap();
        assert_eq!(got.len(), n, "{ffprobe}");
        for (i, f) in got.iter().enumerate() {
            assert_eq!(f.index, i);
            assert_eq!(f.t_ns, i as i64 * 100_000_000);
            for y in 0..h {
                for x in 0..w / 2 {
                    assert_eq!(f.left.get(x, y), Some(&left_px(i, x, y)));
                    assert_eq!(f.right.get(x, y), Some(&right_px(i, x, y)));
                }
            }
        }
    }
    // Through open_input, and a file that is not a video.
    assert_eq!(
        open_input(file.to_str().unwrap()).unwrap().size(),
        Size::new(4, 4)
    );
    let bad = d.path().join("bad.mkv");
    std::fs::write(&bad, b"garbage").unwrap();
    let e = VideoSource::open(&bad).unwrap_err().to_string();
    assert!(e.contains("bad.mkv"), "{e}");
}
