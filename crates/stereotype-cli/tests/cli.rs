//! The `stereotype` binary driven end to end in a temporary folder: exit codes, messages, files.

use std::path::Path;
use std::process::{Command, Output};

use stereotype_core::{Image, io};

fn stereotype(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("binary runs")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn info_describes_an_image_and_a_disparity_map() {
    let d = tempfile::tempdir().unwrap();
    let img = Image::<u8>::from_fn(8, 4, |x, _| (x * 10) as u8);
    io::save(d.path().join("g.png"), &img.view()).unwrap();
    let disp = Image::<f32>::from_vec(2, 2, vec![1.0, f32::NAN, 3.0, f32::INFINITY]).unwrap();
    io::save(d.path().join("d.pfm"), &disp.view()).unwrap();
    let o = stereotype(&["info", "g.png", "d.pfm"], d.path());
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("g.png: 8x4 8-bit grey, min 0.000 max 70.000 mean 35.000"),
        "{out}"
    );
    assert!(
        out.contains(
            "d.pfm: 2x2 disparity (f32), min 1.000 max 3.000 mean 2.000, valid 50.00% (2 of 4)"
        ),
        "{out}"
    );
}

#[test]
fn info_example_runs_without_files() {
    let d = tempfile::tempdir().unwrap();
    let o = stereotype(&["info", "--example"], d.path());
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(
        out.contains("example disparity: 640x480 32-bit float"),
        "{out}"
    );
    // 80 × 80 of the 640 × 480 pixels are invalid: 97.92 % valid.
    assert!(out.contains("valid 97.92%"), "{out}");
}

#[test]
fn convert_round_trips_disparity_and_refuses_to_overwrite() {
    let d = tempfile::tempdir().unwrap();
    let disp = Image::<f32>::from_fn(5, 3, |x, y| {
        if x == y {
            f32::NAN
        } else {
            (x * 7 + y) as f32 * 0.25
        }
    });
    io::save(d.path().join("d.pfm"), &disp.view()).unwrap();
    let o = stereotype(&["convert", "d.pfm", "d16.png", "--scale", "256"], d.path());
    assert!(o.status.success(), "{}", text(&o).1);
    let o = stereotype(&["convert", "d16.png", "back.pfm", "--disparity"], d.path());
    assert!(o.status.success(), "{}", text(&o).1);
    let back = io::read_pfm(d.path().join("back.pfm")).unwrap();
    for (a, b) in disp.rows().flatten().zip(back.rows().flatten()) {
        assert!(a.is_nan() && b.is_nan() || a == b, "{a} vs {b}"); // quarter pixels are exact at scale 256
    }
    let o = stereotype(&["convert", "d.pfm", "c.png", "--color"], d.path());
    assert!(o.status.success());
    assert_eq!(
        io::read(d.path().join("c.png")).unwrap().kind(),
        stereotype_core::PixelKind::Rgb8
    );
    // Existing output: refused with exit code 1 and a message, file untouched.
    let before = std::fs::read(d.path().join("c.png")).unwrap();
    let o = stereotype(&["convert", "d.pfm", "c.png"], d.path());
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o).1.contains("already exists; pass --force"),
        "{}",
        text(&o).1
    );
    assert_eq!(std::fs::read(d.path().join("c.png")).unwrap(), before);
}

#[test]
fn exit_codes_and_one_line_errors() {
    let d = tempfile::tempdir().unwrap();
    let o = stereotype(&["info", "--no-such-flag"], d.path());
    assert_eq!(o.status.code(), Some(2), "usage error exits 2");
    let o = stereotype(&["info", "missing.png"], d.path());
    assert_eq!(o.status.code(), Some(1), "runtime error exits 1");
    let err = text(&o).1;
    assert!(
        err.starts_with("error: reading missing.png: missing.png:"),
        "{err}"
    );
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(!err.contains("panicked"));
    std::fs::write(d.path().join("bad.pfm"), b"Pf\n2 2\n-1\n\0").unwrap();
    let o = stereotype(&["info", "bad.pfm"], d.path());
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).1.contains("truncated PFM"), "{}", text(&o).1);
    let o = stereotype(&["info", "--help"], d.path());
    assert!(o.status.success());
    assert!(text(&o).0.contains("Examples:"));
}

#[cfg(unix)]
#[test]
fn broken_pipe_exits_quietly() {
    use std::process::Stdio;
    let d = tempfile::tempdir().unwrap();
    let img = Image::<u8>::new(2, 2);
    io::save(d.path().join("g.png"), &img.view()).unwrap();
    let files: Vec<String> = std::iter::repeat_n("g.png".to_string(), 20000).collect();
    let mut child = Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .arg("info")
        .args(&files)
        .current_dir(d.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // close the reading end at once
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `disparity` measures the row alignment first: a rectified textured pair (constant 8 px
/// disparity) is matched, the same pair with the right view 4 px lower is refused with the
/// measured offset and the way out, and `--no-row-check` matches it anyway. (The checker finds
/// translations to 0.3 px, `stereotype-stereo` alignment tests; 4 px is four times its 1 px
/// tolerance.)
#[test]
fn disparity_refuses_a_pair_whose_rows_do_not_match() {
    let d = tempfile::tempdir().unwrap();
    let (l, r, _) = stereotype_testkit::slanted_pair(320, 240, 8.0, 0.0, 5);
    let shifted = Image::from_fn(320, 240, |x, y| *r.get(x, y.saturating_sub(4)).unwrap());
    io::save(d.path().join("l.png"), &l.view()).unwrap();
    io::save(d.path().join("r.png"), &r.view()).unwrap();
    io::save(d.path().join("r4.png"), &shifted.view()).unwrap();
    let ok = stereotype(
        &[
            "disparity",
            "l.png",
            "r.png",
            "--algo",
            "bm",
            "--out",
            "d.pfm",
        ],
        d.path(),
    );
    assert!(ok.status.success(), "{:?}", text(&ok));
    let bad = stereotype(
        &[
            "disparity",
            "l.png",
            "r4.png",
            "--algo",
            "bm",
            "--out",
            "d4.pfm",
        ],
        d.path(),
    );
    let (_, err) = text(&bad);
    assert!(!bad.status.success());
    assert!(
        err.contains("not a rectified pair")
            && err.contains("--rig")
            && err.contains("--no-row-check"),
        "{err}"
    );
    assert!(!d.path().join("d4.pfm").exists());
    let forced = stereotype(
        &[
            "disparity",
            "l.png",
            "r4.png",
            "--algo",
            "bm",
            "--out",
            "d4.pfm",
            "--no-row-check",
        ],
        d.path(),
    );
    assert!(forced.status.success(), "{:?}", text(&forced));
}

/// `simulate` writes a rig calibrated from 20 chessboard pairs rendered through the true rig
/// (the true one stays in truth.json; `--true-rig` writes it instead). Tolerances: the
/// calibration's own standard deviations on this capture are ≈ 0.014 mm for the baseline and
/// well under 0.1 % for the focal length (`calibrate stereo` report), so 0.1 mm and 0.3 % leave
/// a wide margin while still catching a rig calibrated from the wrong views or a unit slip.
#[test]
fn simulate_writes_a_calibrated_rig() {
    let d = tempfile::tempdir().unwrap();
    let o = stereotype(
        &[
            "simulate",
            "--scenario",
            "quickstart",
            "--seconds",
            "0.05",
            "--out",
            "rec",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    assert!(
        text(&o)
            .0
            .contains("calibrated from 20 rendered chessboard pairs")
    );
    let rig = stereotype_calib::read_rig(d.path().join("rec/rig.yaml")).unwrap();
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("rec/truth.json")).unwrap())
            .unwrap();
    let fx = t["rig"]["left"]["fx"].as_f64().unwrap();
    let baseline = t["rig"]["baseline_mm"].as_f64().unwrap();
    assert!(
        (rig.right_from_left.translation.norm() - baseline).abs() < 0.1,
        "{:?} vs {baseline}",
        rig.right_from_left.translation
    );
    assert!(
        (rig.left.fx / fx - 1.0).abs() < 3e-3,
        "{} vs {fx}",
        rig.left.fx
    );
    assert_ne!(
        rig.left.fx, fx,
        "rig.yaml holds the true focal length: not calibrated"
    );

    let o = stereotype(
        &[
            "simulate",
            "--scenario",
            "quickstart",
            "--seconds",
            "0.05",
            "--out",
            "true",
            "--true-rig",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let rig = stereotype_calib::read_rig(d.path().join("true/rig.yaml")).unwrap();
    assert!((rig.left.fx - fx).abs() < 1e-9, "{} vs {fx}", rig.left.fx);
}

/// `bench typing` times the recogniser on a recording decoded into memory: on a 0.1 s
/// quickstart clip (6 frames) it reports the per-frame figures as text and JSON (five timed
/// frames per pass, registration apart), and a recording of one frame is refused (nothing to
/// time after registration).
#[test]
fn bench_typing_reports_per_frame_times() {
    let d = tempfile::tempdir().unwrap();
    let o = stereotype(
        &[
            "simulate",
            "--scenario",
            "quickstart",
            "--seconds",
            "0.1",
            "--out",
            "rec",
            "--true-rig",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{:?}", text(&o));
    let o = stereotype(
        &[
            "bench",
            "typing",
            "rec",
            "--repeat",
            "1",
            "--threads",
            "1",
            "--json",
            "b.json",
        ],
        d.path(),
    );
    let (out, err) = text(&o);
    assert!(o.status.success(), "{out}{err}");
    assert!(
        out.contains("per frame median") && out.contains("fps"),
        "{out}"
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("b.json")).unwrap()).unwrap();
    assert_eq!(j["frames"], 6);
    assert!(j["frame_median_ms"].as_f64().unwrap() > 0.0, "{j}");
    assert!(j["registration_ms"].as_f64().unwrap() > 0.0, "{j}");
    // Keep only the first frame.
    let csv = d.path().join("rec/frames.csv");
    let first: Vec<String> = std::fs::read_to_string(&csv)
        .unwrap()
        .lines()
        .take(2)
        .map(str::to_string)
        .collect();
    std::fs::write(&csv, first.join("\n") + "\n").unwrap();
    let o = stereotype(&["bench", "typing", "rec", "--repeat", "1"], d.path());
    assert!(!o.status.success());
    assert!(text(&o).1.contains("at least 2"), "{:?}", text(&o));
}
