//! Cutting, the height channel, balanced sampling and the split by recording, on synthetic
//! recording folders written by the test.
//!
//! The pair is a two-layer scene with exact geometry: a background at disparity 8 px and a
//! foreground block at 14 px (right image built from the same textures shifted by each layer's
//! disparity, with the occlusion the block causes). A patch centred on the block's edge then
//! has median disparity 14 (the block covers most of it), so the height channel must read
//! `128 + 16·(8 − 14) = 32` on the background and 128 on the block; we allow ±16 levels
//! (±1 px of SGM error) on ≥ 90 % of those pixels away from the edges. The grey channel must be
//! the image itself (pixel-exact, replicated outside). Recordings are written with an identity
//! rig (no distortion, no rotation), whose rectification is the identity up to OpenCV's
//! `alpha` scaling; the split test only uses names and labels, which are exact.

use std::path::Path;

use stereotype_core::Image;
use stereotype_learn::dataset::{balanced_selection, split_recordings};
use stereotype_learn::{
    CutParams, DatasetParams, PatchCutter, PatchDataset, PressLabel, build_dataset,
};
use stereotype_stereo::SgmParams;
use stereotype_testkit::Texture;

const W: usize = 128;
const H: usize = 64;

fn pair() -> (Image<u8>, Image<u8>) {
    let (bg, fg) = (Texture::new(3), Texture::new(4));
    let (db, df) = (8.0, 14.0);
    let in_block = |x: f64| (40.0..70.0).contains(&x);
    let left = Image::from_fn(W, H, |x, y| {
        let xf = x as f64;
        if in_block(xf) {
            fg.gray(xf, y as f64)
        } else {
            bg.gray(xf, y as f64)
        }
    });
    let right = Image::from_fn(W, H, |x, y| {
        let xf = x as f64;
        if in_block(xf + df) {
            fg.gray(xf + df, y as f64)
        } else {
            bg.gray(xf + db, y as f64)
        }
    });
    (left, right)
}

fn cut_params(size: usize) -> CutParams {
    CutParams {
        patch_size: size,
        sgm: SgmParams {
            num_disparities: 32,
            ..SgmParams::default()
        },
        ..CutParams::default()
    }
}

#[test]
fn height_channel_reads_relief_and_grey_is_the_image() {
    let (l, r) = pair();
    let mut cutter = PatchCutter::new(cut_params(32)).unwrap();
    // Centre at x = 60: the patch spans x 44..76, the block covers 44..70 (26 of 32 columns).
    // The background right of the block is seen by both cameras (the block hides the
    // background on its left in the right image).
    let p = cutter
        .cut(&l.view(), &r.view(), &[(60.0, 32.0), (2.0, 1.0)])
        .unwrap();
    assert_eq!(p.len(), 2);
    let (mut bg_ok, mut bg_n, mut fg_ok, mut fg_n) = (0, 0, 0, 0);
    for y in 4..28 {
        for x in 0..32 {
            let h = i32::from(p[0].height.row(y)[x]);
            let img_x = 44 + x;
            if img_x >= 72 {
                bg_n += 1;
                bg_ok += usize::from((h - 32).abs() <= 16);
            } else if (46..68).contains(&img_x) {
                fg_n += 1;
                fg_ok += usize::from((h - 128).abs() <= 16);
            }
        }
    }
    assert!(bg_ok * 10 >= bg_n * 9, "background {bg_ok}/{bg_n}");
    assert!(fg_ok * 10 >= fg_n * 9, "block {fg_ok}/{fg_n}");
    // Grey: patch (16, 16) is image (60, 32); near the corner the border is replicated.
    assert_eq!(p[0].grey.row(16)[16], l.row(32)[60]);
    assert_eq!(p[1].grey.row(0)[0], l.row(0)[0]);
    assert_eq!(p[1].grey.row(15)[16], l.row(0)[2]);
}

fn write_recording(dir: &Path, frames: usize) {
    std::fs::create_dir_all(dir.join("left")).unwrap();
    std::fs::create_dir_all(dir.join("right")).unwrap();
    let rig = format!(
        "%YAML:1.0\n---\nimage_width: {W}\nimage_height: {H}\n\
K1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 100., 0., 63.5, 0., 100., 31.5, 0., 0., 1. ]\n\
D1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n\
K2: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 100., 0., 63.5, 0., 100., 31.5, 0., 0., 1. ]\n\
D2: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 0., 0., 0., 0., 0. ]\n\
R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]\n\
T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ -60., 0., 0. ]\n"
    );
    std::fs::write(dir.join("rig.yaml"), rig).unwrap();
    let (l, r) = pair();
    let mut fr = Vec::new();
    for f in 0..frames {
        stereotype_core::io::save(dir.join(format!("left/{f:06}.png")), &l.view()).unwrap();
        stereotype_core::io::save(dir.join(format!("right/{f:06}.png")), &r.view()).unwrap();
        // Per frame: L2 presses, R2 touches, L3 and R3 hover, R4 hovers but is hidden.
        let tip = |finger: &str, x: f64, contact: &str, vis: bool| {
            serde_json::json!({"finger": finger, "left_px": [x, 30.0], "contact": contact,
                               "visible_left": vis, "height_mm": 0.0})
        };
        fr.push(
            serde_json::json!({"index": f, "t_ns": f * 16_666_667, "fingertips": [
            tip("L2", 30.0, "press", true), tip("R2", 60.0, "touch", true),
            tip("L3", 40.0, "none", true), tip("R3", 80.0, "none", true),
            tip("R4", 90.0, "none", false)]}),
        );
    }
    let name = dir.file_name().unwrap().to_string_lossy().to_string();
    let truth = serde_json::json!({"version": 1, "scenario": {"name": format!("scen-{name}")},
                                   "frames": fr});
    std::fs::write(dir.join("truth.json"), truth.to_string()).unwrap();
}

#[test]
fn dataset_split_never_mixes_recordings_and_round_trips() {
    let root = tempfile::tempdir().unwrap();
    let dirs: Vec<_> = ["rec-a", "rec-b", "rec-c"]
        .iter()
        .map(|n| {
            let d = root.path().join(n);
            write_recording(&d, 3);
            d
        })
        .collect();
    let params = DatasetParams {
        cut: cut_params(32),
        val_fraction: 0.34,
        seed: 5,
        ..DatasetParams::default()
    };
    let ds = build_dataset(&dirs, &params, |_| {}).unwrap();
    let m = &ds.manifest;
    let val: Vec<_> = m.recordings.iter().filter(|r| r.split == "val").collect();
    assert_eq!(val.len(), 2.min((0.34f64 * 3.0).ceil() as usize));
    for s in &m.samples {
        let rec = m.recordings.iter().find(|r| r.name == s.recording).unwrap();
        assert_eq!(
            s.split, rec.split,
            "sample of {} in the wrong split",
            s.recording
        );
    }
    // Per recording and frame: 1 press, 1 touch, 2 visible hovers; balancing keeps 3 of each
    // non-hover label (the press count) and cuts hover 6 → 3.
    for r in &m.recordings {
        assert_eq!(
            (r.counts.press, r.counts.rest, r.counts.hover),
            (3, 3, 3),
            "{}",
            r.name
        );
        assert_eq!(m.by_scenario[&format!("scen-{}", r.name)].total(), 9);
    }
    assert_eq!(m.counts["train"].total() + m.counts["val"].total(), 27);
    assert!(
        m.samples.iter().all(|s| s.finger != "R4"),
        "hidden tips are skipped"
    );
    let out = root.path().join("ds");
    ds.save(&out).unwrap();
    assert_eq!(PatchDataset::load(&out).unwrap(), ds);
    let (tr, va) = ds.split();
    assert_eq!(
        (tr.len(), va.len()),
        (m.counts["train"].total(), m.counts["val"].total())
    );
}

#[test]
fn split_is_by_name_seeded_and_disjoint() {
    let names: Vec<String> = (0..7).map(|i| format!("r{i}")).collect();
    for seed in 0..20 {
        let val = split_recordings(&names, 0.25, &[], seed);
        assert_eq!(val.len(), 2);
        assert!(val.iter().all(|v| names.contains(v)));
        assert_eq!(val, split_recordings(&names, 0.25, &[], seed));
    }
    assert!(
        split_recordings(&names[..1], 0.5, &[], 0).is_empty(),
        "one recording trains"
    );
    let forced = split_recordings(&names, 0.25, &["r3".to_string()], 0);
    assert_eq!(
        forced.into_iter().collect::<Vec<_>>(),
        vec!["r3".to_string()]
    );
}

#[test]
fn balanced_selection_caps_every_label() {
    use stereotype_learn::dataset::LabelledCentre;
    let mk = |i: usize, label| LabelledCentre {
        centre: stereotype_learn::PatchCentre {
            frame: i,
            finger: "L2".into(),
            x: 0.0,
            y: 0.0,
        },
        label,
    };
    let mut c: Vec<_> = (0..50).map(|i| mk(i, PressLabel::Hover)).collect();
    c.extend((0..7).map(|i| mk(i, PressLabel::Press)));
    c.extend((0..2).map(|i| mk(i, PressLabel::Rest)));
    let n = |v: &[LabelledCentre], l| v.iter().filter(|x| x.label == l).count();
    let s = balanced_selection(&c, None, 1);
    assert_eq!(
        (
            n(&s, PressLabel::Hover),
            n(&s, PressLabel::Press),
            n(&s, PressLabel::Rest)
        ),
        (7, 7, 2)
    );
    let s = balanced_selection(&c, Some(3), 1);
    assert_eq!(
        (
            n(&s, PressLabel::Hover),
            n(&s, PressLabel::Press),
            n(&s, PressLabel::Rest)
        ),
        (3, 3, 2)
    );
    assert_eq!(s, balanced_selection(&c, Some(3), 1));
}

/// `from_cut`: counts derived from the samples per split, recording and scenario, a round trip
/// through save/load, and each inconsistency refused with the entry named.
#[test]
fn a_dataset_from_cut_patches_counts_them_and_refuses_inconsistent_entries() {
    use stereotype_learn::{Hand, LabelCounts, Patch, RecordingInfo, Sample, SampleInfo};
    let rec = |name: &str, split: &str| RecordingInfo {
        name: name.into(),
        path: format!("/recs/{name}"),
        scenario: format!("scen-{name}"),
        split: split.into(),
        counts: LabelCounts::default(),
    };
    let item = |recording: &str, split: &str, label: PressLabel, size: usize| {
        let mut patch = Patch::blank(size);
        patch.grey = Image::filled(size, size, 40 * label.index() as u8);
        (
            Sample {
                patch,
                label,
                hand: Hand::Left,
                finger: "L2".into(),
            },
            SampleInfo {
                recording: recording.into(),
                frame: 3,
                finger: "L2".into(),
                hand: Hand::Left,
                label,
                split: split.into(),
                x: 10.0,
                y: 20.0,
            },
        )
    };
    let items = vec![
        item("a", "train", PressLabel::Press, 16),
        item("a", "train", PressLabel::Press, 16),
        item("a", "train", PressLabel::Hover, 16),
        item("b", "val", PressLabel::Rest, 16),
    ];
    let recs = vec![rec("a", "train"), rec("b", "val")];
    let build = |items: Vec<(Sample, SampleInfo)>| {
        let (s, i): (Vec<_>, Vec<_>) = items.into_iter().unzip();
        PatchDataset::from_cut(s, i, recs.clone(), "typing-candidates", 9)
    };
    let ds = build(items.clone()).unwrap();
    let m = &ds.manifest;
    assert_eq!(
        (m.patch_size, m.centre_source.as_str(), m.seed),
        (16, "typing-candidates", 9)
    );
    let c = |hover, rest, press| LabelCounts { hover, rest, press };
    assert_eq!(
        (m.counts["train"], m.counts["val"]),
        (c(1, 0, 2), c(0, 1, 0))
    );
    assert_eq!(
        (m.recordings[0].counts, m.recordings[1].counts),
        (c(1, 0, 2), c(0, 1, 0))
    );
    assert_eq!(m.by_scenario["scen-b"], c(0, 1, 0));
    let root = tempfile::tempdir().unwrap();
    ds.save(root.path()).unwrap();
    assert_eq!(PatchDataset::load(root.path()).unwrap(), ds);
    let (tr, va) = ds.split();
    assert_eq!((tr.len(), va.len()), (3, 1));

    let refused = |items: Vec<(Sample, SampleInfo)>, what: &str| {
        let e = build(items).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    };
    let mut v = items.clone();
    v.push(item("a", "train", PressLabel::Rest, 32));
    refused(v, "32x32");
    let mut v = items.clone();
    v.push(item("c", "train", PressLabel::Rest, 16));
    refused(v, "\"c\" at entry 4");
    let mut v = items.clone();
    v[3].1.split = "train".into();
    refused(v, "split \"train\" at entry 3");
    let mut v = items.clone();
    v[0].1.label = PressLabel::Rest;
    refused(v, "label rest at entry 0");
    let (s, mut i): (Vec<_>, Vec<_>) = items.into_iter().unzip();
    i.pop();
    let e = PatchDataset::from_cut(s, i, recs.clone(), "x", 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("3 entries for 4 samples"), "{e}");
}
