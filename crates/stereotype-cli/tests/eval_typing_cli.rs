//! `stereotype eval typing` end to end on a hand-written recording (truth.json in the
//! simulator's format, layout.json from the built-in layout): every number below is worked out
//! by hand from the events written here.

use std::process::{Command, Output};

/// Runs `stereotype ARGS` in `dir` with `envs` set.
fn stereotype(dir: &std::path::Path, args: &[&str], envs: &[(&str, &std::path::Path)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_stereotype"));
    c.args(args).current_dir(dir);
    for (k, v) in envs {
        c.env(k, v);
    }
    c.output().unwrap()
}

/// Renders `seconds` of quickstart into `dir/rec` (with the true rig, no calibration).
fn render_quickstart(dir: &std::path::Path, seconds: &str, envs: &[(&str, &std::path::Path)]) {
    let o = stereotype(
        dir,
        &[
            "simulate",
            "--scenario",
            "quickstart",
            "--seconds",
            seconds,
            "--out",
            "rec",
            "--true-rig",
        ],
        envs,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

fn event(kind: &str, t_ms: f64, frame: usize, code: &str) -> String {
    format!(
        r#"{{"t_ms":{t_ms},"frame":{frame},"type":"{kind}","code":"{code}","label":"","finger":"L2","pos_mm":[0,0],"height_mm":-2,"confidence":1}}"#
    )
}

#[test]
fn scores_events_against_truth() {
    let d = tempfile::tempdir().unwrap();
    let layout = stereotype_layout::Layout::builtin("ansi-104").unwrap();
    std::fs::write(d.path().join("layout.json"), layout.to_json()).unwrap();
    // Truth: Shift+t then h ("Th"), at 60 fps.
    let truth = r#"{"fps":60.0,"text":"Th","presses":[
        {"code":"ShiftRight","finger":"R5","contact_ms":330.0,"release_ms":520.0,"contact_frame":20},
        {"code":"KeyT","finger":"L2","contact_ms":400.0,"release_ms":480.0,"contact_frame":24},
        {"code":"KeyH","finger":"R2","contact_ms":687.0,"release_ms":760.0,"contact_frame":42}]}"#;
    std::fs::write(d.path().join("truth.json"), truth).unwrap();
    // Predicted: Shift (+1 frame), T (+1 frame), then a G instead of the H (+2 frames) and a
    // false J far from any true press.
    let lines = [
        event("press", 346.0, 21, "ShiftRight"),
        event("press", 416.0, 25, "KeyT"),
        event("release", 480.0, 29, "KeyT"),
        event("release", 520.0, 32, "ShiftRight"),
        event("press", 720.0, 44, "KeyG"),
        event("press", 1500.0, 90, "KeyJ"),
    ];
    std::fs::write(d.path().join("ev.jsonl"), lines.join("\n") + "\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .args([
            "eval", "typing", ".", "--events", "ev.jsonl", "--json", "s.json",
        ])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("s.json")).unwrap()).unwrap();
    let o = &s["overall"];
    // 3 of 4 predicted presses match (precision 0.75), all 3 true presses are found (recall 1),
    // 2 of the 3 matches have the right key; the typed text is "Tgj" (Shift held for the T),
    // two edits from "Th" → CER 2/2.
    assert_eq!(o["matched"], 3);
    assert!((o["precision"].as_f64().unwrap() - 0.75).abs() < 1e-12);
    assert!((o["recall"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!((o["key_accuracy"].as_f64().unwrap() - 2.0 / 3.0).abs() < 1e-12);
    assert!((o["cer"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    assert!((o["false_per_100"].as_f64().unwrap() - 100.0 / 3.0).abs() < 1e-9);
    assert_eq!(o["latency_median_frames"], 1.0);
    assert_eq!(o["latency_p95_frames"], 2.0);
    assert!(String::from_utf8_lossy(&out.stdout).contains("typed \"Tgj\""));
}

#[test]
fn a_bad_event_line_is_named() {
    let d = tempfile::tempdir().unwrap();
    let layout = stereotype_layout::Layout::builtin("ansi-104").unwrap();
    std::fs::write(d.path().join("layout.json"), layout.to_json()).unwrap();
    std::fs::write(
        d.path().join("truth.json"),
        r#"{"fps":60,"text":"","presses":[]}"#,
    )
    .unwrap();
    std::fs::write(
        d.path().join("ev.jsonl"),
        format!("{}\n{{\"t_ms\":1}}\n", event("press", 1.0, 0, "KeyA")),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .args(["eval", "typing", ".", "--events", "ev.jsonl"])
        .current_dir(d.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("ev.jsonl: line 2"), "{err}");
}

/// `--hands landmarks|fused` without the model files: the run still scores (on depth tips),
/// and stderr says that it fell back and how to get the files; `--hands depth` says nothing.
#[test]
fn learned_hands_without_models_fall_back_to_depth_with_a_warning() {
    let d = tempfile::tempdir().unwrap();
    let models = d.path().join("no-models");
    let envs = [("STEREOTYPE_MODELS", models.as_path())];
    let run = |args: &[&str]| stereotype(d.path(), args, &envs);
    render_quickstart(d.path(), "0.05", &envs);
    for mode in ["landmarks", "fused"] {
        let o = run(&["eval", "typing", "rec", "--hands", mode]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(err.contains("warning: --hands"), "{err}");
        assert!(err.contains("fetch-models.sh"), "{err}");
        assert!(err.contains("depth-only fingertips"), "{err}");
    }
    let o = run(&["eval", "typing", "rec", "--hands", "depth"]);
    assert!(o.status.success());
    assert!(!String::from_utf8_lossy(&o.stderr).contains("warning"));
    let o = run(&["eval", "typing", "rec", "--hands", "both"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "a bad --hands value is a usage error"
    );
}

/// `--trace DIR`: one row per frame and finger, the truth's columns copied exactly from
/// truth.json, the recogniser's height wherever it saw the finger and the measured height
/// beside it; a second run does not overwrite the trace.
#[test]
fn trace_writes_ours_beside_the_truth_and_keeps_an_existing_file() {
    let d = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| stereotype(d.path(), args, &[]);
    render_quickstart(d.path(), "0.1", &[]);
    let o = run(&["eval", "typing", "rec", "--trace", "tr"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let path = d.path().join("tr/rec.trace.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.path().join("rec/truth.json")).unwrap())
            .unwrap();
    let frames = truth["frames"].as_array().unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("frame,t_ms,finger,height_mm,"));
    assert!(lines[0].ends_with(",events,measured_height_mm"));
    assert_eq!(lines.len(), 1 + 10 * frames.len());
    let mut seen = 0;
    for (row, line) in lines[1..].iter().enumerate() {
        let c: Vec<&str> = line.split(',').collect();
        assert_eq!(c.len(), 13, "{line}");
        let tip = &frames[row / 10]["fingertips"][row % 10];
        assert_eq!(c[0], (row / 10).to_string());
        assert_eq!(c[2], tip["finger"].as_str().unwrap());
        let h: f64 = c[6].parse().unwrap();
        assert!(
            (h - tip["height_mm"].as_f64().unwrap()).abs() <= 0.005,
            "{line}"
        );
        assert_eq!(c[7], tip["visible_left"].to_string());
        assert_eq!(c[10], tip["key"].as_str().unwrap_or(""));
        // The first 0.1 s holds no press, so no finger has learned its floor and the height
        // reference reads every measured height `AdaptParams::default_offset_mm` lower, a
        // thumb's `thumb_offset_mm` (thumbs learn none); both columns are rounded to 0.01.
        let adapt = stereotype_typing::adapt::AdaptParams::default();
        let offset = if c[2].ends_with('1') {
            adapt.thumb_offset_mm
        } else {
            adapt.default_offset_mm
        };
        match (c[3].parse::<f64>(), c[12].parse::<f64>()) {
            (Ok(h), Ok(m)) => {
                assert!((m - h - offset).abs() <= 0.011, "{line}");
                seen += 1;
            }
            (Err(_), Err(_)) => assert!(c[3].is_empty() && c[12].is_empty(), "{line}"),
            _ => panic!("height and measured height seen apart: {line}"),
        }
    }
    assert!(seen > 0, "the recogniser saw no finger in any frame");
    let o = run(&["eval", "typing", "rec", "--trace", "tr"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not overwritten"));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
}
