//! The recording folder has every file of DESIGN.md §3, with consistent contents: one
//! `frames.csv` row and one PNG pair per frame, a `rig.yaml` in OpenCV FileStorage form, and a
//! `truth.json` whose presses and text agree with the simulator's plan (exact equality).

use stereotype_sim::recording::{self, WriteOptions};
use stereotype_sim::{Scenario, Simulator};

#[test]
fn writes_a_complete_recording() {
    let mut sc = Scenario::builtin("fast-typist").unwrap();
    sc.rig.width = 64;
    sc.rig.height = 48;
    sc.seconds = 1.2;
    sc.rig.fps = 10.0;
    let sim = Simulator::new(&sc, Some(4)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let opts = WriteOptions {
        depth_frames: vec![3],
        rectified_frames: vec![5],
        rectified_spp: 4,
    };
    let mut calls = 0;
    recording::write(&sim, dir.path(), &opts, &mut |_, _| calls += 1).unwrap();
    assert_eq!(calls, 12);
    let csv = std::fs::read_to_string(dir.path().join("frames.csv")).unwrap();
    assert_eq!(csv.lines().count(), 13);
    assert_eq!(csv.lines().nth(2), Some("1,100000000"));
    for i in 0..12 {
        let (l, r) = recording::frame_paths(dir.path(), i);
        assert!(l.exists() && r.exists(), "frame {i}");
    }
    let rig = std::fs::read_to_string(dir.path().join("rig.yaml")).unwrap();
    assert!(rig.starts_with("%YAML:1.0\n---\n"));
    for key in [
        "K1", "D1", "K2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q",
    ] {
        assert!(rig.contains(&format!("\n{key}: !!opencv-matrix")), "{key}");
    }
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("truth.json")).unwrap())
            .unwrap();
    assert_eq!(truth["frames"].as_array().unwrap().len(), 12);
    assert_eq!(
        truth["frames"][0]["fingertips"].as_array().unwrap().len(),
        10
    );
    assert_eq!(truth["text"].as_str().unwrap(), sim.typed_text());
    assert_eq!(
        truth["presses"].as_array().unwrap().len(),
        sim.presses_in_clip().len()
    );
    // The typed text is a prefix of the intended one, except a typo not yet corrected at the end;
    // 1.1 s of fast typing (the last frame's instant) holds four keys gone down.
    let typed = sim.typed_text();
    let intended = &sim.scenario.typist.text;
    let common = typed
        .chars()
        .zip(intended.chars())
        .take_while(|(a, b)| a == b)
        .count();
    assert!(
        typed.chars().count() >= 4 && common + 1 >= typed.chars().count(),
        "{typed:?}"
    );
    assert!(dir.path().join("truth/depth_000003.pfm").exists());
    assert!(dir.path().join("truth/disp_000005.pfm").exists());
    assert!(dir.path().join("layout.json").exists());
}

/// Every built-in scenario builds (its text is typable on its layout) and renders a frame.
#[test]
fn every_builtin_scenario_renders() {
    for name in stereotype_sim::BUILTIN_SCENARIOS {
        let mut sc = Scenario::builtin(name).unwrap();
        sc.rig.width = 32;
        sc.rig.height = 24;
        sc.seconds = 0.2;
        let sim = Simulator::new(&sc, None).unwrap_or_else(|e| panic!("{name}: {e}"));
        let f = sim.render(sim.frames - 1);
        assert_eq!(f.truth.fingertips.len(), 10, "{name}");
    }
}

/// A clip that ends while a key is still on its way down to the actuation point does not hold
/// that press: it enters the clip's presses and text once a frame shows the key that far down.
/// The clip is cut on a frame between a press's contact and its actuation (found in the plan:
/// at 60 fps a frame falls inside the first 9 ms of the 18 ms descent of about half the
/// presses), then on the first frame after the actuation.
#[test]
fn a_press_counts_once_its_key_is_down_in_a_frame() {
    let sc = Scenario::builtin("quickstart").unwrap();
    let mut sim = Simulator::new(&sc, None).unwrap();
    let fps = sc.rig.fps;
    let (i, cut) = sim
        .plan
        .presses
        .iter()
        .enumerate()
        .skip(2)
        .filter(|(_, p)| !p.code.starts_with("Shift") && p.code != "Backspace")
        .find_map(|(i, p)| {
            let k = (p.t_contact * fps).ceil() as usize;
            (k as f64 / fps < p.t_actuation() - 1e-3).then_some((i, k))
        })
        .expect("a press with a frame before its actuation");
    let press = sim.plan.presses[i].clone();
    sim.frames = cut + 1;
    assert!(
        sim.presses_in_clip()
            .iter()
            .all(|p| p.t_contact != press.t_contact),
        "{press:?} is not down in the last frame {cut}"
    );
    let before = sim.typed_text();
    let actuated = (press.t_actuation() * fps).ceil() as usize;
    sim.frames = actuated + 1;
    assert!(
        sim.presses_in_clip()
            .iter()
            .any(|p| p.t_contact == press.t_contact),
        "{press:?} is down in frame {actuated}"
    );
    let after = sim.typed_text();
    assert_eq!(
        after.chars().count(),
        before.chars().count() + 1,
        "{before:?} → {after:?}"
    );
    assert!(after.starts_with(&before), "{before:?} → {after:?}");
}
