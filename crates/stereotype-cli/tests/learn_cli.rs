//! `stereotype type --learn` (the guided session) and `--profile` end to end on a short rendered
//! clip: the profile is written, refused to be overwritten, loaded by `type` and `eval typing`,
//! and a broken profile or an untypable prompt is named in the error.
//!
//! What is asserted, and why: the refit can only keep or lower the session's key errors (the
//! thresholds it ran with are among the sets tried, and ties keep them), so
//! `errors_after ≤ errors_before`; the prompt's stroke count is exact (the prompt is
//! the clip's own text: one stroke per character plus one Shift); the verifier is fine-tuned
//! because a clip of several presses has press and non-press patches in its first 70 %.

use std::path::Path;
use std::process::{Command, Output};

fn stereotype(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_stereotype"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("binary runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

#[test]
fn guided_session_writes_a_profile_that_later_runs_load() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let o = stereotype(
        &[
            "simulate",
            "--scenario",
            "quickstart",
            "--seconds",
            "1.6",
            "--out",
            "rec",
            "--true-rig",
        ],
        p,
    );
    assert!(o.status.success(), "{}", text(&o));
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("rec/truth.json")).unwrap()).unwrap();
    let prompt = truth["text"].as_str().unwrap().to_string();
    assert!(prompt.len() >= 3, "the clip types {prompt:?}");

    // A prompt the layout cannot type is refused before any frame is read.
    let o = stereotype(
        &[
            "type",
            "--input",
            "rec",
            "--quiet",
            "--learn",
            "bad",
            "--prompt",
            "caf\u{e9} \u{20ac}",
        ],
        p,
    );
    assert!(!o.status.success());
    assert!(text(&o).contains("'\u{e9}'"), "{}", text(&o));
    assert!(!p.join("bad/profile.json").exists());

    let learn = [
        "type",
        "--input",
        "rec",
        "--quiet",
        "--learn",
        "prof",
        "--prompt",
        prompt.as_str(),
        "--learn-epochs",
        "2",
    ];
    let o = stereotype(&learn, p);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("profile saved"), "{}", text(&o));
    let prof: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("prof/profile.json")).unwrap())
            .unwrap();
    let s = &prof["session"];
    let shifts = prompt.chars().filter(|c| c.is_uppercase()).count();
    assert_eq!(
        s["prompt_strokes"].as_u64().unwrap() as usize,
        prompt.chars().count() + shifts
    );
    assert!(
        s["errors_after"].as_u64() <= s["errors_before"].as_u64(),
        "{s}"
    );
    assert_eq!(prof["layout"], truth["scenario"]["keyboard"]["layout"]);
    assert!(prof["verifier"].is_object(), "{prof}");
    assert!(p.join("prof/press-model/spec.json").exists());

    // Nothing the user made is overwritten without asking.
    let o = stereotype(&learn, p);
    assert!(!o.status.success());
    assert!(text(&o).contains("--force"), "{}", text(&o));

    // Later runs load it.
    let o = stereotype(
        &["type", "--input", "rec", "--quiet", "--profile", "prof"],
        p,
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = stereotype(
        &[
            "eval",
            "typing",
            "rec",
            "--profile",
            "prof",
            "--json",
            "s.json",
        ],
        p,
    );
    assert!(o.status.success(), "{}", text(&o));
    let scores: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("s.json")).unwrap()).unwrap();
    assert!(scores["overall"]["f1"].as_f64().is_some(), "{scores}");

    // A profile of another version is refused, naming the field.
    let path = p.join("prof/profile.json");
    let t = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, t.replace("\"version\": 1", "\"version\": 2")).unwrap();
    let o = stereotype(
        &["type", "--input", "rec", "--quiet", "--profile", "prof"],
        p,
    );
    assert!(!o.status.success());
    assert!(text(&o).contains("version"), "{}", text(&o));
}
