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

/// Whether every sample of a dataset manifest is in `split`.
fn all_in_split(manifest: &serde_json::Value, split: &str) -> bool {
    manifest["samples"]
        .as_array()
        .is_some_and(|v| v.iter().all(|x| x["split"] == split))
}

/// A 1.6-s quickstart clip with the true rig at `dir/rec`.
fn render_clip(dir: &Path) {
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
        dir,
    );
    assert!(o.status.success(), "{}", text(&o));
}

#[test]
fn guided_session_writes_a_profile_that_later_runs_load() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    render_clip(p);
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

/// `dataset candidates` on a short rendered clip: with `--every 0` the dataset holds exactly the
/// presses the recogniser types, labelled `press` exactly when the scorer matches them (the
/// same run as `eval typing --no-press-model`, which is deterministic: one press patch per
/// matched press, and at most one rest/hover patch per unmatched one); with sampling on, at most `--sampled-per-label`
/// more of each label; bad options and an existing dataset are refused before any work.
#[test]
fn candidate_dataset_labels_the_recognisers_presses_from_truth() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    render_clip(p);
    // The candidates are the geometry's: score the same run (the built-in verifier off).
    let o = stereotype(
        &[
            "eval",
            "typing",
            "rec",
            "--no-press-model",
            "--json",
            "s.json",
        ],
        p,
    );
    assert!(o.status.success(), "{}", text(&o));
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(p.join(f)).unwrap()).unwrap()
    };
    let s = read("s.json");
    // A verifier at threshold 0 vetoes nothing (probabilities are ≥ 0): the same run.
    let o = stereotype(
        &[
            "eval",
            "typing",
            "rec",
            "--press-threshold",
            "0",
            "--json",
            "s0.json",
        ],
        p,
    );
    assert!(o.status.success(), "{}", text(&o));
    for k in ["predicted", "matched", "f1", "cer"] {
        assert_eq!(read("s0.json")["overall"][k], s["overall"][k], "{k}");
    }
    let (matched, predicted) = (
        s["overall"]["matched"].as_u64().unwrap(),
        s["overall"]["predicted"].as_u64().unwrap(),
    );
    assert!(matched >= 3, "{s}");

    let counts = |m: &serde_json::Value, label: &str| {
        m["samples"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|x| x["label"] == label)
            .count() as u64
    };
    let candidates = |extra: &[&str]| {
        let mut a = vec!["dataset", "candidates", "--recordings", "rec"];
        a.extend_from_slice(extra);
        stereotype(&a, p)
    };
    let o = candidates(&["--every", "0", "--out", "c0"]);
    assert!(o.status.success(), "{}", text(&o));
    let m = read("c0/manifest.json");
    assert_eq!(m["centre_source"], "typing-candidates");
    assert_eq!(counts(&m, "press"), matched, "{}", text(&o));
    let others = counts(&m, "rest") + counts(&m, "hover");
    assert!(
        others <= predicted - matched,
        "{others} of {predicted} − {matched}"
    );
    assert!(all_in_split(&m, "train"));

    let o = candidates(&[
        "--every",
        "4",
        "--sampled-per-label",
        "2",
        "--val",
        "rec",
        "--out",
        "c4",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let m4 = read("c4/manifest.json");
    for label in ["press", "rest", "hover"] {
        let (a, b) = (counts(&m, label), counts(&m4, label));
        assert!(
            (a..=a + 2).contains(&b),
            "{label}: {a} candidates, {b} in all"
        );
    }
    assert!(
        counts(&m4, "rest") + counts(&m4, "hover") > others,
        "sampling adds non-presses"
    );
    assert!(all_in_split(&m4, "val"));

    // Nothing is overwritten without asking; unknown --val names, bad windows and two
    // recordings of one name are refused.
    for (args, what) in [
        (vec!["--out", "c0"], "--force"),
        (vec!["--out", "c5", "--val", "nope"], "--val nope"),
        (vec!["--out", "c6", "--window-ms", "0"], "--window-ms"),
        (vec!["./rec", "--out", "c7"], "both named \"rec\""),
    ] {
        let o = candidates(&args);
        assert!(!o.status.success());
        assert!(text(&o).contains(what), "{}", text(&o));
    }
    assert!(["c5", "c6", "c7"].iter().all(|c| !p.join(c).exists()));
}
