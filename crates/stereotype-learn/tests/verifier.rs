//! The typing system's entry point, [`PressVerifier`], and the committed default model.
//!
//! - The verifier must cut exactly the dataset cutter's patch (same [`PatchCutter`], params
//!   from the model's input spec: compared byte for byte) and score it as candle's forward
//!   pass does (within 1e-4, the fast path's tolerance, see `src/fast.rs`).
//! - A model of another version, input field or class list is refused, naming `spec.json`
//!   and the field.
//! - The committed `models/press/` loads with this build's default input spec and the fast
//!   architecture, its fast path agrees with candle on it, and the validation accuracy its
//!   `spec.json` records is at least 0.80 (it records 0.902, `models/press/README.md`; always
//!   answering the largest class of that validation set would score 105/244 = 0.43). A
//!   validation run on freshly rendered recordings would take minutes (rendering ≈ 9 s of CPU
//!   per second of clip), too slow for the suite.

use std::path::{Path, PathBuf};

use stereotype_learn::{
    ArchSpec, CutParams, FastPressNet, InputSpec, LearnError, ModelSpec, Patch, PatchCutter,
    PressNet, PressVerifier,
};
use stereotype_testkit::slanted_pair;

fn small_spec() -> ModelSpec {
    ModelSpec::new(
        InputSpec {
            patch_size: 32,
            height_num_disparities: 32,
            ..InputSpec::default()
        },
        ArchSpec::fast(),
    )
}

#[test]
fn verifier_cuts_like_the_dataset_cutter_and_scores_like_candle() {
    let net = PressNet::new(small_spec(), 5).unwrap();
    let mut v = PressVerifier::from_net(&net).unwrap();
    let (left, right, _) = slanted_pair(160, 96, 12.0, 0.02, 9);
    let mut cutter = PatchCutter::new(CutParams {
        patch_size: 32,
        sgm: stereotype_stereo::SgmParams {
            num_disparities: 32,
            ..CutParams::default().sgm
        },
        ..CutParams::default()
    })
    .unwrap();
    for &(x, y) in &[(80.0, 48.0), (120.4, 30.6), (3.0, 90.0)] {
        let want = cutter.cut(&left.view(), &right.view(), &[(x, y)]).unwrap();
        let got = v.cut(left.view(), right.view(), x, y).unwrap();
        assert_eq!(got, want[0], "patch at ({x}, {y})");
        let s = v.score(left.view(), right.view(), x, y).unwrap();
        let p = net.probabilities(&want).unwrap();
        assert!((s.hover + s.rest + s.press - 1.0).abs() < 1e-5, "{s:?}");
        for (a, b) in [s.hover, s.rest, s.press].iter().zip(&p[0]) {
            assert!((a - b).abs() < 1e-4, "{s:?} vs candle {p:?}");
        }
    }
    // Several points at once: one SGM window, one score per point.
    let many = v
        .score_many(left.view(), right.view(), &[(70.0, 48.0), (110.0, 40.0)])
        .unwrap();
    assert_eq!(many.len(), 2);
    for s in &many {
        assert!((s.hover + s.rest + s.press - 1.0).abs() < 1e-5, "{s:?}");
    }
    // Bad input is an error, not a panic.
    assert!(v.score(left.view(), right.view(), f64::NAN, 3.0).is_err());
    let (small, _, _) = slanted_pair(20, 20, 1.0, 0.0, 1);
    assert!(v.score(small.view(), small.view(), 5.0, 5.0).is_err());
    assert!(v.score(left.view(), small.view(), 5.0, 5.0).is_err());
}

#[test]
fn arch_costs_are_the_documented_ones() {
    // Hand count for 64×64×2 (docs/algorithms/learn.md §4): fast = 32²·8·2·9 + 16²·16·8·9 +
    // 8²·32·16·9 + 512·32 + 32·3; baseline = 64²·32·2·9 + 32²·32·32·9 + 16²·64·32·9 +
    // 4096·128 + 128·3.
    assert_eq!(ArchSpec::fast().multiply_adds(64, 2), 753_760);
    assert_eq!(ArchSpec::baseline().multiply_adds(64, 2), 17_039_744);
    assert_eq!(ArchSpec::default(), ArchSpec::fast());
}

#[test]
fn verifier_can_move_to_another_thread() {
    // The typing crate's `PressVerifier` trait object is `Send`.
    fn assert_send<T: Send>() {}
    assert_send::<PressVerifier>();
    assert_send::<FastPressNet>();
}

fn saved_default(dir: &Path) {
    PressNet::new(ModelSpec::new(InputSpec::default(), ArchSpec::fast()), 2)
        .unwrap()
        .save(dir)
        .unwrap();
}

fn edit(dir: &Path, from: &str, to: &str) {
    let sp = dir.join("spec.json");
    let text = std::fs::read_to_string(&sp).unwrap();
    assert!(text.contains(from), "{from} not in {text}");
    std::fs::write(&sp, text.replacen(from, to, 1)).unwrap();
}

#[test]
fn load_refuses_another_version_input_field_or_classes() {
    let dir = tempfile::tempdir().unwrap();
    saved_default(dir.path());
    PressVerifier::load(dir.path()).unwrap();

    edit(dir.path(), "\"version\": 2", "\"version\": 3");
    let err = PressVerifier::load(dir.path()).unwrap_err();
    assert!(
        matches!(
            err,
            LearnError::ModelMismatch {
                what: "version",
                ..
            }
        ),
        "{err}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("spec.json") && msg.contains("version is 3"),
        "{msg}"
    );
    edit(dir.path(), "\"version\": 3", "\"version\": 2");

    edit(
        dir.path(),
        "\"height_num_disparities\": 128",
        "\"height_num_disparities\": 64",
    );
    let msg = PressVerifier::load(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("spec.json") && msg.contains("input.height_num_disparities is 64"),
        "{msg}"
    );
    edit(
        dir.path(),
        "\"height_num_disparities\": 64",
        "\"height_num_disparities\": 128",
    );

    edit(dir.path(), "\"rest\"", "\"touch\"");
    let msg = PressVerifier::load(dir.path()).unwrap_err().to_string();
    assert!(msg.contains("arch.classes"), "{msg}");

    // A missing weights file names it.
    let dir2 = tempfile::tempdir().unwrap();
    saved_default(dir2.path());
    std::fs::remove_file(dir2.path().join("model.safetensors")).unwrap();
    let msg = PressVerifier::load(dir2.path()).unwrap_err().to_string();
    assert!(msg.contains("model.safetensors"), "{msg}");
}

fn committed_model() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/press")
}

#[test]
fn committed_default_model_loads_and_agrees_with_candle() {
    let dir = committed_model();
    let net = PressNet::load(&dir).unwrap();
    assert_eq!(net.spec().input, InputSpec::default());
    assert_eq!(net.spec().arch, ArchSpec::fast());
    let acc = net.spec().notes["val_accuracy"].as_f64().unwrap();
    assert!(acc >= 0.80, "recorded validation accuracy {acc}");
    let size = net.spec().input.patch_size;
    let batch: Vec<Patch> = (0..6)
        .map(|i| Patch {
            grey: stereotype_testkit::textured_gray(size, size, i),
            height: stereotype_testkit::textured_gray(size, size, 50 + i),
        })
        .collect();
    let want = net.probabilities(&batch).unwrap();
    let got = FastPressNet::from_net(&net)
        .unwrap()
        .probabilities(&batch)
        .unwrap();
    for (a, b) in got.iter().flatten().zip(want.iter().flatten()) {
        assert!((a - b).abs() < 1e-4, "{got:?} vs {want:?}");
    }
    PressVerifier::load(&dir).unwrap();
    let size_on_disk = std::fs::metadata(dir.join("model.safetensors"))
        .unwrap()
        .len();
    assert!(size_on_disk < 5 << 20, "{size_on_disk} bytes");
}
