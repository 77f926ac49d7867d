//! Patch datasets from recording folders: cutting patches around fingertip centres, the height
//! channel from stereo, labels from `truth.json`, balanced sampling, the split by recording,
//! and the dataset folder (`manifest.json` + `patches.bin`).
//!
//! The patch centres come from a list of [`PatchCentre`]s. For now [`Recording::truth_centres`]
//! makes that list from `truth.json`'s `left_px` (the simulator's exact fingertip projections,
//! mapped into the rectified left image); the typing recogniser's tracked tips can be passed in
//! the same form instead.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use nalgebra::Point2;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use stereotype_calib::{
    FixedMap, Rectification, RectifyParams, Rig, read_rig, rectify::rectify_point, rectify_map,
    remap_fixed_gray, stereo_rectify,
};
use stereotype_core::{Image, ImageView, Rect};
use stereotype_stereo::{SgmMatcher, SgmParams};

use crate::LearnError;
use crate::error::io_err;
use crate::patch::{HEIGHT_ZERO, Hand, PATCH_SIZE, Patch, PressLabel, Sample};

/// Grey levels of the height channel per pixel of disparity above the patch median: a
/// fingertip 10 mm above the keys at 450 mm is ≈ 1.5 px of disparity (f = 512 px, B = 60 mm),
/// so 16 levels/px spreads ±8 px of relief over the byte.
pub const HEIGHT_GAIN_PER_PX: f32 = 16.0;

/// Disparities searched by the height channel's SGM: the simulator's desk at 450 mm is ≈ 68 px,
/// a hand 150 mm above it ≈ 100 px.
pub const HEIGHT_NUM_DISPARITIES: u32 = 128;

/// Format name of `manifest.json`.
pub const DATASET_FORMAT: &str = "stereotype-press-dataset";
/// Version of the dataset folder.
pub const DATASET_VERSION: u32 = 1;

/// A patch centre in the rectified left image of one frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PatchCentre {
    /// Frame index.
    pub frame: usize,
    /// Finger name (`L1`…`R5`).
    pub finger: String,
    /// Column in the rectified left image, px.
    pub x: f64,
    /// Row in the rectified left image, px.
    pub y: f64,
}

/// A patch centre with its truth label.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledCentre {
    /// Where.
    pub centre: PatchCentre,
    /// What the finger does there.
    pub label: PressLabel,
}

/// Settings of [`PatchCutter`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CutParams {
    /// Patch side, px.
    pub patch_size: usize,
    /// The matcher of the height channel.
    pub sgm: SgmParams,
    /// Height channel gain, levels per px of disparity.
    pub height_gain_per_px: f32,
}

impl Default for CutParams {
    /// 64 px patches; SGM with 128 disparities (the simulator's desk at 450 mm is ≈ 68 px, a
    /// hand 150 mm above it ≈ 100 px) and otherwise [`SgmParams::default`].
    fn default() -> Self {
        Self {
            patch_size: PATCH_SIZE,
            sgm: SgmParams {
                num_disparities: HEIGHT_NUM_DISPARITIES,
                ..SgmParams::default()
            },
            height_gain_per_px: HEIGHT_GAIN_PER_PX,
        }
    }
}

impl CutParams {
    /// Checks the settings.
    ///
    /// # Errors
    /// A patch size not in 8..=512, a non-positive gain, invalid SGM params.
    pub fn validate(&self) -> Result<(), LearnError> {
        if !(8..=512).contains(&self.patch_size) {
            return Err(LearnError::InvalidParam {
                name: "patch_size",
                got: self.patch_size.to_string(),
                expected: "8..=512 px",
            });
        }
        if !(self.height_gain_per_px.is_finite() && self.height_gain_per_px > 0.0) {
            return Err(LearnError::InvalidParam {
                name: "height_gain_per_px",
                got: self.height_gain_per_px.to_string(),
                expected: "a positive number",
            });
        }
        Ok(())
    }
}

/// Cuts two-channel patches from a rectified pair; owns the stereo matcher and its buffers.
#[derive(Debug)]
pub struct PatchCutter {
    params: CutParams,
    sgm: SgmMatcher,
}

/// The pixel of `img` at `(x, y)` with coordinates clamped into the image (replicated border).
fn clamped<P: stereotype_core::Pixel>(img: &ImageView<'_, P>, x: i64, y: i64) -> P {
    let cx = x.clamp(0, img.width() as i64 - 1) as usize;
    let cy = y.clamp(0, img.height() as i64 - 1) as usize;
    img.row(cy)[cx]
}

impl PatchCutter {
    /// A cutter with validated params.
    ///
    /// # Errors
    /// As [`CutParams::validate`] and [`SgmMatcher::new`].
    pub fn new(params: CutParams) -> Result<Self, LearnError> {
        params.validate()?;
        let sgm = SgmMatcher::new(params.sgm)?;
        Ok(Self { params, sgm })
    }

    /// The params.
    #[must_use]
    pub fn params(&self) -> &CutParams {
        &self.params
    }

    /// Cuts one patch per centre `(x, y)` (rectified left px) from a rectified grey pair.
    /// Disparity is computed by SGM only on the window the patches cover (their rows and
    /// columns plus an 8 px margin, and the disparity range to the left); pixels outside the
    /// image repeat the nearest edge pixel.
    ///
    /// # Errors
    /// The images differ in size or are too narrow for the disparity range; a non-finite
    /// centre.
    pub fn cut(
        &mut self,
        left: &ImageView<'_, u8>,
        right: &ImageView<'_, u8>,
        centres: &[(f64, f64)],
    ) -> Result<Vec<Patch>, LearnError> {
        if centres.is_empty() {
            return Ok(Vec::new());
        }
        if left.size() != right.size() || left.width() == 0 || left.height() == 0 {
            return Err(LearnError::InvalidParam {
                name: "rectified pair",
                got: format!("{:?} vs {:?}", left.size(), right.size()),
                expected: "two non-empty images of one size",
            });
        }
        let s = self.params.patch_size as i64;
        let half = s / 2;
        let (w, h) = (left.width() as i64, left.height() as i64);
        if centres
            .iter()
            .any(|c| !(c.0.is_finite() && c.1.is_finite()))
        {
            return Err(LearnError::InvalidParam {
                name: "patch centre",
                got: format!("{centres:?}"),
                expected: "finite pixel coordinates",
            });
        }
        // The window SGM runs on: the rows the patches cover plus a margin for the matcher's
        // window, and the columns they cover plus, on the left, the disparity range (a left
        // pixel at x matches right pixels down to x − max disparity).
        let margin = 8;
        let sgm = &self.params.sgm;
        let need = i64::from(sgm.num_disparities) + i64::from(sgm.min_disparity.max(0)) + 1;
        let (mut x0, mut x1, mut y0, mut y1) = (w, 0, h, 0);
        for &(cx, cy) in centres {
            let (cx, cy) = (cx.round() as i64, cy.round() as i64);
            x0 = x0.min(cx - half - need - margin);
            x1 = x1.max(cx - half + s + margin);
            y0 = y0.min(cy - half - margin);
            y1 = y1.max(cy - half + s + margin);
        }
        let x0 = x0.clamp(0, w - 1);
        let x1 = x1.clamp(0, w).max((x0 + need + margin).min(w));
        let (x0, x1) = (x0 as usize, (x1 as usize).max(x0 as usize + 1));
        let y0 = y0.clamp(0, h - 1) as usize;
        let y1 = (y1.clamp(0, h) as usize).max(y0 + 1);
        let window = Rect::new(x0, y0, x1 - x0, y1 - y0);
        let (lb, rb) = (left.sub(window)?, right.sub(window)?);
        let disp = self.sgm.compute_alloc(&lb, &rb)?;
        let dv = disp.view();
        let gain = self.params.height_gain_per_px;
        let mut out = Vec::with_capacity(centres.len());
        let mut valid = Vec::with_capacity((s * s) as usize);
        for &(cx, cy) in centres {
            let ox = cx.round() as i64 - half;
            let oy = cy.round() as i64 - half;
            let grey = Image::from_fn(s as usize, s as usize, |x, y| {
                clamped(left, ox + x as i64, oy + y as i64)
            });
            let d = Image::from_fn(s as usize, s as usize, |x, y| {
                // Pixels outside the window repeat its edge (the window covers every patch
                // pixel that lies inside the image, so this is the image's edge).
                clamped(&dv, ox + x as i64 - x0 as i64, oy + y as i64 - y0 as i64)
            });
            valid.clear();
            valid.extend(d.rows().flatten().copied().filter(|v| v.is_finite()));
            let median = if valid.is_empty() {
                0.0
            } else {
                let mid = valid.len() / 2;
                *valid.select_nth_unstable_by(mid, f32::total_cmp).1
            };
            let height = d.map(|v| {
                if v.is_finite() {
                    (f32::from(HEIGHT_ZERO) + gain * (v - median))
                        .round()
                        .clamp(0.0, 255.0) as u8
                } else {
                    HEIGHT_ZERO
                }
            });
            out.push(Patch { grey, height });
        }
        Ok(out)
    }
}

#[derive(Debug, Deserialize)]
struct TruthFile {
    #[serde(default)]
    scenario: Option<serde_json::Value>,
    frames: Vec<TruthFrame>,
}

#[derive(Debug, Deserialize)]
struct TruthFrame {
    index: usize,
    fingertips: Vec<TruthTip>,
}

#[derive(Debug, Deserialize)]
struct TruthTip {
    finger: String,
    left_px: [f64; 2],
    contact: String,
    #[serde(default = "yes")]
    visible_left: bool,
}

fn yes() -> bool {
    true
}

/// A recording folder (DESIGN.md §3) opened for cutting: its rig and rectification maps and,
/// when present, its truth.
#[derive(Debug)]
pub struct Recording {
    /// The folder.
    pub dir: PathBuf,
    /// Folder name (the split unit).
    pub name: String,
    /// Scenario name from truth.json (`unknown` without one).
    pub scenario: String,
    rig: Rig,
    rect: Rectification,
    map_left: FixedMap,
    map_right: FixedMap,
    truth: Option<TruthFile>,
}

impl Recording {
    /// Opens `dir`: reads `rig.yaml` (rectifying with default params when it has no R1/P1 …),
    /// builds the rectification maps, and reads `truth.json` when present.
    ///
    /// # Errors
    /// A missing or invalid `rig.yaml` or `truth.json`.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self, LearnError> {
        let dir = dir.as_ref().to_path_buf();
        let name = dir
            .file_name()
            .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into());
        let rig = read_rig(dir.join("rig.yaml"))?;
        let rect = match rig.rectification {
            Some(r) => r,
            None => stereo_rectify(
                &rig.left,
                &rig.right,
                &rig.right_from_left,
                rig.image_size,
                &RectifyParams::default(),
            )?,
        };
        let k1 = rect.p1.fixed_view::<3, 3>(0, 0).into_owned();
        let k2 = rect.p2.fixed_view::<3, 3>(0, 0).into_owned();
        let map_left = FixedMap::from_map(&rectify_map(&rig.left, &rect.r1, &k1, rect.size)?);
        let map_right = FixedMap::from_map(&rectify_map(&rig.right, &rect.r2, &k2, rect.size)?);
        let tpath = dir.join("truth.json");
        let truth = if tpath.exists() {
            let text = std::fs::read_to_string(&tpath).map_err(io_err(&tpath))?;
            let t: TruthFile = serde_json::from_str(&text).map_err(|e| LearnError::BadFile {
                path: tpath.clone(),
                field: "truth".into(),
                expected: e.to_string(),
            })?;
            Some(t)
        } else {
            None
        };
        let scenario = truth
            .as_ref()
            .and_then(|t| t.scenario.as_ref())
            .and_then(|s| s.get("name"))
            .and_then(|n| n.as_str())
            .unwrap_or("unknown")
            .to_string();
        Ok(Self {
            dir,
            name,
            scenario,
            rig,
            rect,
            map_left,
            map_right,
            truth,
        })
    }

    /// Whether `truth.json` was found.
    #[must_use]
    pub fn has_truth(&self) -> bool {
        self.truth.is_some()
    }

    /// A raw left-image pixel mapped into the rectified left image.
    #[must_use]
    pub fn rectify_left_point(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        rectify_point(
            &self.rig.left,
            &self.rect.r1,
            &self.rect.p1,
            &Point2::new(x, y),
        )
        .map(|p| (p.x, p.y))
    }

    /// Every fingertip of every frame visible in the left image, with its truth label, centred
    /// on `truth.json`'s `left_px` mapped into the rectified left image. Empty without truth.
    #[must_use]
    pub fn truth_centres(&self) -> Vec<LabelledCentre> {
        let Some(t) = &self.truth else {
            return Vec::new();
        };
        let size = self.rect.size;
        let mut out = Vec::new();
        for f in &t.frames {
            for tip in &f.fingertips {
                let Some(label) = PressLabel::from_contact(&tip.contact) else {
                    continue;
                };
                if !tip.visible_left {
                    continue;
                }
                let Some((x, y)) = self.rectify_left_point(tip.left_px[0], tip.left_px[1]) else {
                    continue;
                };
                if x < 0.0 || y < 0.0 || x > size.width as f64 - 1.0 || y > size.height as f64 - 1.0
                {
                    continue;
                }
                out.push(LabelledCentre {
                    centre: PatchCentre {
                        frame: f.index,
                        finger: tip.finger.clone(),
                        x,
                        y,
                    },
                    label,
                });
            }
        }
        out
    }

    /// The rectified grey pair of frame `index` (`left/NNNNNN.png`, `right/NNNNNN.png`).
    ///
    /// # Errors
    /// Missing or unreadable images, or images of another size than the rig's.
    pub fn rectified_pair(&self, index: usize) -> Result<(Image<u8>, Image<u8>), LearnError> {
        let name = format!("{index:06}.png");
        let l = stereotype_core::io::read_gray8(self.dir.join("left").join(&name))?;
        let r = stereotype_core::io::read_gray8(self.dir.join("right").join(&name))?;
        let size = self.rect.size;
        let mut lo = Image::<u8>::new(size.width, size.height);
        let mut ro = Image::<u8>::new(size.width, size.height);
        remap_fixed_gray(&l.view(), &self.map_left, &mut lo.view_mut(), 0)?;
        remap_fixed_gray(&r.view(), &self.map_right, &mut ro.view_mut(), 0)?;
        Ok((lo, ro))
    }

    /// Cuts the patches of `centres` (any frames, any order) with `cutter`; returns them in the
    /// order of `centres`. Each frame is read, rectified and matched once.
    ///
    /// # Errors
    /// As [`Self::rectified_pair`] and [`PatchCutter::cut`].
    pub fn cut(
        &self,
        cutter: &mut PatchCutter,
        centres: &[PatchCentre],
        mut on_frame: impl FnMut(usize, usize),
    ) -> Result<Vec<Patch>, LearnError> {
        let mut by_frame: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (i, c) in centres.iter().enumerate() {
            by_frame.entry(c.frame).or_default().push(i);
        }
        let mut out: Vec<Option<Patch>> = vec![None; centres.len()];
        let total = by_frame.len();
        for (done, (frame, idx)) in by_frame.into_iter().enumerate() {
            let (l, r) = self.rectified_pair(frame)?;
            let pts: Vec<(f64, f64)> = idx.iter().map(|&i| (centres[i].x, centres[i].y)).collect();
            for (i, p) in idx.into_iter().zip(cutter.cut(&l.view(), &r.view(), &pts)?) {
                out[i] = Some(p);
            }
            on_frame(done + 1, total);
        }
        Ok(out.into_iter().flatten().collect())
    }
}

/// Settings of [`build_dataset`].
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetParams {
    /// Patch cutting.
    pub cut: CutParams,
    /// Samples kept per label and recording; `None` = the press count (the rest count in a
    /// recording without presses), so hover and rest are cut down to the number of presses.
    pub per_label: Option<usize>,
    /// Fraction of the recordings (not frames) held out for validation, when there are ≥ 2.
    pub val_fraction: f64,
    /// Recording names forced into validation (overrides `val_fraction` when non-empty).
    pub val_recordings: Vec<String>,
    /// Seed of the sampling and the split.
    pub seed: u64,
}

impl Default for DatasetParams {
    fn default() -> Self {
        Self {
            cut: CutParams::default(),
            per_label: None,
            val_fraction: 0.25,
            val_recordings: Vec::new(),
            seed: 0,
        }
    }
}

/// Which recordings go to validation: the `val` names when given, otherwise a seeded
/// `ceil(fraction·n)` of them (none when there is only one). Returns the validation names.
#[must_use]
pub fn split_recordings(
    names: &[String],
    fraction: f64,
    forced: &[String],
    seed: u64,
) -> BTreeSet<String> {
    if !forced.is_empty() {
        return forced
            .iter()
            .filter(|n| names.contains(n))
            .cloned()
            .collect();
    }
    if names.len() < 2 || fraction <= 0.0 {
        return BTreeSet::new();
    }
    let mut sorted: Vec<String> = names.to_vec();
    sorted.sort();
    sorted.dedup();
    let k = ((fraction * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len() - 1);
    sorted.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    sorted.into_iter().take(k).collect()
}

/// Balanced selection from one recording's labelled centres (see [`DatasetParams::per_label`]).
#[must_use]
pub fn balanced_selection(
    centres: &[LabelledCentre],
    per_label: Option<usize>,
    seed: u64,
) -> Vec<LabelledCentre> {
    let mut by: BTreeMap<PressLabel, Vec<&LabelledCentre>> = BTreeMap::new();
    for c in centres {
        by.entry(c.label).or_default().push(c);
    }
    let count = |l: PressLabel| by.get(&l).map_or(0, Vec::len);
    let cap = per_label.unwrap_or_else(|| {
        let press = count(PressLabel::Press);
        if press > 0 {
            press
        } else {
            count(PressLabel::Rest).max(1)
        }
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for (_, mut v) in by {
        v.shuffle(&mut rng);
        out.extend(v.into_iter().take(cap).cloned());
    }
    out.sort_by(|a, b| (a.centre.frame, &a.centre.finger).cmp(&(b.centre.frame, &b.centre.finger)));
    out
}

/// Where one sample came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SampleInfo {
    /// Recording name.
    pub recording: String,
    /// Frame index.
    pub frame: usize,
    /// Finger name.
    pub finger: String,
    /// Hand.
    pub hand: Hand,
    /// Label.
    pub label: PressLabel,
    /// `train` or `val`.
    pub split: String,
    /// Centre in the rectified left image, px.
    pub x: f64,
    /// Centre row, px.
    pub y: f64,
}

/// Samples per label.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabelCounts {
    /// Hover samples.
    pub hover: usize,
    /// Rest (touch) samples.
    pub rest: usize,
    /// Press samples.
    pub press: usize,
}

impl LabelCounts {
    fn add(&mut self, l: PressLabel) {
        match l {
            PressLabel::Hover => self.hover += 1,
            PressLabel::Rest => self.rest += 1,
            PressLabel::Press => self.press += 1,
        }
    }

    /// Total.
    #[must_use]
    pub fn total(&self) -> usize {
        self.hover + self.rest + self.press
    }
}

/// One recording of a dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RecordingInfo {
    /// Folder name.
    pub name: String,
    /// Folder path as given.
    pub path: String,
    /// Scenario name.
    pub scenario: String,
    /// `train` or `val`.
    pub split: String,
    /// Samples per label taken from it.
    pub counts: LabelCounts,
}

fn default_num_disparities() -> u32 {
    HEIGHT_NUM_DISPARITIES
}

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`DATASET_FORMAT`].
    pub format: String,
    /// [`DATASET_VERSION`].
    pub version: u32,
    /// Patch side, px.
    pub patch_size: usize,
    /// Channel names (`grey`, `height`).
    pub channels: Vec<String>,
    /// Height channel gain, levels per px.
    pub height_gain_per_px: f32,
    /// Disparities searched by the height channel's SGM (absent in files of the first sessions:
    /// [`HEIGHT_NUM_DISPARITIES`]).
    #[serde(default = "default_num_disparities")]
    pub height_num_disparities: u32,
    /// Where the centres came from.
    pub centre_source: String,
    /// Seed of the sampling and split.
    pub seed: u64,
    /// Recordings with their split.
    pub recordings: Vec<RecordingInfo>,
    /// Counts per split (`train`, `val`).
    pub counts: BTreeMap<String, LabelCounts>,
    /// Counts per scenario.
    pub by_scenario: BTreeMap<String, LabelCounts>,
    /// One entry per patch, in `patches.bin` order.
    pub samples: Vec<SampleInfo>,
}

/// A dataset in memory.
#[derive(Clone, Debug, PartialEq)]
pub struct PatchDataset {
    /// The manifest.
    pub manifest: Manifest,
    /// The samples, in manifest order.
    pub samples: Vec<Sample>,
}

/// Builds the manifest's counts from its samples and recordings.
fn recount(m: &mut Manifest) {
    m.counts.clear();
    m.by_scenario.clear();
    let scen: BTreeMap<&str, &str> = m
        .recordings
        .iter()
        .map(|r| (r.name.as_str(), r.scenario.as_str()))
        .collect();
    let mut per_rec: BTreeMap<String, LabelCounts> = BTreeMap::new();
    for s in &m.samples {
        m.counts.entry(s.split.clone()).or_default().add(s.label);
        let sc = scen.get(s.recording.as_str()).copied().unwrap_or("unknown");
        m.by_scenario
            .entry(sc.to_string())
            .or_default()
            .add(s.label);
        per_rec.entry(s.recording.clone()).or_default().add(s.label);
    }
    for split in ["train", "val"] {
        m.counts.entry(split.into()).or_default();
    }
    for r in &mut m.recordings {
        r.counts = per_rec.get(&r.name).copied().unwrap_or_default();
    }
}

/// Progress of [`build_dataset`].
#[derive(Clone, Copy, Debug)]
pub struct BuildProgress<'a> {
    /// Recording being cut.
    pub recording: &'a str,
    /// Index of the recording (0-based) and number of recordings.
    pub recording_index: (usize, usize),
    /// Frames done and frames to do in this recording.
    pub frames: (usize, usize),
}

/// Cuts a labelled, balanced dataset from recordings with `truth.json`, split by recording.
///
/// # Errors
/// No recordings, duplicate recording names, a recording without truth, I/O and stereo errors.
pub fn build_dataset(
    dirs: &[PathBuf],
    params: &DatasetParams,
    mut progress: impl FnMut(BuildProgress<'_>),
) -> Result<PatchDataset, LearnError> {
    params.cut.validate()?;
    if dirs.is_empty() {
        return Err(LearnError::UnusableDataset {
            what: "recordings",
            detail: "no recording folders given".into(),
        });
    }
    let mut recs = Vec::with_capacity(dirs.len());
    for d in dirs {
        let r = Recording::open(d)?;
        if !r.has_truth() {
            return Err(LearnError::BadFile {
                path: d.join("truth.json"),
                field: "file".into(),
                expected: "a truth.json (labels come from the simulator's ground truth)".into(),
            });
        }
        recs.push(r);
    }
    let names: Vec<String> = recs.iter().map(|r| r.name.clone()).collect();
    let unique: BTreeSet<&String> = names.iter().collect();
    if unique.len() != names.len() {
        return Err(LearnError::InvalidParam {
            name: "recordings",
            got: format!("{names:?}"),
            expected: "folders with distinct names (the name is the split unit)",
        });
    }
    let val = split_recordings(
        &names,
        params.val_fraction,
        &params.val_recordings,
        params.seed,
    );
    let mut cutter = PatchCutter::new(params.cut)?;
    let mut manifest = Manifest {
        format: DATASET_FORMAT.into(),
        version: DATASET_VERSION,
        patch_size: params.cut.patch_size,
        channels: vec!["grey".into(), "height".into()],
        height_gain_per_px: params.cut.height_gain_per_px,
        height_num_disparities: params.cut.sgm.num_disparities,
        centre_source: "truth.json left_px mapped into the rectified left image".into(),
        seed: params.seed,
        recordings: Vec::new(),
        counts: BTreeMap::new(),
        by_scenario: BTreeMap::new(),
        samples: Vec::new(),
    };
    let mut samples = Vec::new();
    let n = recs.len();
    for (ri, rec) in recs.iter().enumerate() {
        let split = if val.contains(&rec.name) {
            "val"
        } else {
            "train"
        };
        let chosen = balanced_selection(
            &rec.truth_centres(),
            params.per_label,
            params.seed.wrapping_add(ri as u64),
        );
        let centres: Vec<PatchCentre> = chosen.iter().map(|c| c.centre.clone()).collect();
        let patches = rec.cut(&mut cutter, &centres, |done, total| {
            progress(BuildProgress {
                recording: &rec.name,
                recording_index: (ri, n),
                frames: (done, total),
            });
        })?;
        for (c, patch) in chosen.into_iter().zip(patches) {
            let hand = Hand::of_finger(&c.centre.finger).unwrap_or(Hand::Left);
            manifest.samples.push(SampleInfo {
                recording: rec.name.clone(),
                frame: c.centre.frame,
                finger: c.centre.finger.clone(),
                hand,
                label: c.label,
                split: split.into(),
                x: c.centre.x,
                y: c.centre.y,
            });
            samples.push(Sample {
                patch,
                label: c.label,
                hand,
                finger: c.centre.finger,
            });
        }
        manifest.recordings.push(RecordingInfo {
            name: rec.name.clone(),
            path: rec.dir.display().to_string(),
            scenario: rec.scenario.clone(),
            split: split.into(),
            counts: LabelCounts::default(),
        });
    }
    recount(&mut manifest);
    Ok(PatchDataset { manifest, samples })
}

impl PatchDataset {
    /// A dataset from samples (used by tests and tools): one `recording` name per sample.
    #[must_use]
    pub fn from_samples(
        samples: Vec<Sample>,
        recordings: &[(&str, &str)],
        split_of: &[&str],
    ) -> Self {
        let size = samples.first().map_or(PATCH_SIZE, |s| s.patch.size());
        let infos = samples
            .iter()
            .zip(split_of)
            .map(|(s, rec)| SampleInfo {
                recording: (*rec).into(),
                frame: 0,
                finger: s.finger.clone(),
                hand: s.hand,
                label: s.label,
                split: recordings
                    .iter()
                    .find(|(n, _)| n == rec)
                    .map_or("train", |(_, sp)| *sp)
                    .into(),
                x: 0.0,
                y: 0.0,
            })
            .collect();
        let mut manifest = Manifest {
            format: DATASET_FORMAT.into(),
            version: DATASET_VERSION,
            patch_size: size,
            channels: vec!["grey".into(), "height".into()],
            height_gain_per_px: HEIGHT_GAIN_PER_PX,
            height_num_disparities: HEIGHT_NUM_DISPARITIES,
            centre_source: "synthetic".into(),
            seed: 0,
            recordings: recordings
                .iter()
                .map(|(n, sp)| RecordingInfo {
                    name: (*n).into(),
                    path: String::new(),
                    scenario: "synthetic".into(),
                    split: (*sp).into(),
                    counts: LabelCounts::default(),
                })
                .collect(),
            counts: BTreeMap::new(),
            by_scenario: BTreeMap::new(),
            samples: infos,
        };
        recount(&mut manifest);
        Self { manifest, samples }
    }

    /// A dataset from patches cut elsewhere (for example where the typing recogniser proposed
    /// presses), with where each came from: `infos[i]` describes `samples[i]`, and every
    /// sample's recording is one of `recordings`. The counts are derived from the samples.
    ///
    /// # Errors
    /// [`LearnError::InvalidParam`] when the lengths differ, the patches differ in size, or an
    /// entry names a recording that is not listed, another split than its recording's, or
    /// another label than its sample's.
    pub fn from_cut(
        samples: Vec<Sample>,
        infos: Vec<SampleInfo>,
        recordings: Vec<RecordingInfo>,
        centre_source: &str,
        seed: u64,
    ) -> Result<Self, LearnError> {
        let bad = |name, got: String, expected| LearnError::InvalidParam {
            name,
            got,
            expected,
        };
        if samples.len() != infos.len() {
            return Err(bad(
                "infos",
                format!("{} entries for {} samples", infos.len(), samples.len()),
                "one entry per sample",
            ));
        }
        let size = samples.first().map_or(PATCH_SIZE, |s| s.patch.size());
        if let Some(s) = samples.iter().find(|s| s.patch.size() != size) {
            return Err(bad(
                "samples",
                format!("a {0}x{0} patch among {size}x{size} ones", s.patch.size()),
                "patches of one size",
            ));
        }
        for (k, (i, s)) in infos.iter().zip(&samples).enumerate() {
            let Some(r) = recordings.iter().find(|r| r.name == i.recording) else {
                return Err(bad(
                    "infos",
                    format!("recording {:?} at entry {k}", i.recording),
                    "a recording listed in recordings",
                ));
            };
            if i.split != r.split {
                return Err(bad(
                    "infos",
                    format!(
                        "split {:?} at entry {k}, of a {:?} recording",
                        i.split, r.split
                    ),
                    "the split of the sample's recording",
                ));
            }
            if i.label != s.label {
                return Err(bad(
                    "infos",
                    format!(
                        "label {} at entry {k} for a {} sample",
                        i.label.name(),
                        s.label.name()
                    ),
                    "the sample's own label",
                ));
            }
        }
        let mut manifest = Manifest {
            format: DATASET_FORMAT.into(),
            version: DATASET_VERSION,
            patch_size: size,
            channels: vec!["grey".into(), "height".into()],
            height_gain_per_px: HEIGHT_GAIN_PER_PX,
            height_num_disparities: HEIGHT_NUM_DISPARITIES,
            centre_source: centre_source.into(),
            seed,
            recordings,
            counts: BTreeMap::new(),
            by_scenario: BTreeMap::new(),
            samples: infos,
        };
        recount(&mut manifest);
        Ok(Self { manifest, samples })
    }

    /// The training and validation samples.
    #[must_use]
    pub fn split(&self) -> (Vec<Sample>, Vec<Sample>) {
        let (mut tr, mut va) = (Vec::new(), Vec::new());
        for (s, i) in self.samples.iter().zip(&self.manifest.samples) {
            if i.split == "val" {
                va.push(s.clone());
            } else {
                tr.push(s.clone());
            }
        }
        (tr, va)
    }

    /// Writes `manifest.json` and `patches.bin` (per sample: grey rows then height rows, u8).
    ///
    /// # Errors
    /// The folder or files cannot be written.
    pub fn save(&self, dir: impl AsRef<Path>) -> Result<(), LearnError> {
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let s = self.manifest.patch_size;
        let mut bin = Vec::with_capacity(self.samples.len() * 2 * s * s);
        for (i, smp) in self.samples.iter().enumerate() {
            if !smp.patch.is_square(s) {
                return Err(LearnError::PatchSize {
                    index: i,
                    got: format!("{}x{}", smp.patch.grey.width(), smp.patch.grey.height()),
                    expected: format!("{s}x{s}"),
                });
            }
            bin.extend(smp.patch.grey.rows().flatten());
            bin.extend(smp.patch.height.rows().flatten());
        }
        let bpath = dir.join("patches.bin");
        std::fs::write(&bpath, bin).map_err(io_err(&bpath))?;
        let mpath = dir.join("manifest.json");
        let json =
            serde_json::to_string_pretty(&self.manifest).map_err(|e| LearnError::BadFile {
                path: mpath.clone(),
                field: "manifest".into(),
                expected: e.to_string(),
            })?;
        std::fs::write(&mpath, json + "\n").map_err(io_err(&mpath))?;
        Ok(())
    }

    /// Reads a dataset folder written by [`Self::save`].
    ///
    /// # Errors
    /// Missing files, another format or version, a `patches.bin` of the wrong length.
    pub fn load(dir: impl AsRef<Path>) -> Result<Self, LearnError> {
        let dir = dir.as_ref();
        let mpath = dir.join("manifest.json");
        let text = std::fs::read_to_string(&mpath).map_err(io_err(&mpath))?;
        let manifest: Manifest = serde_json::from_str(&text).map_err(|e| LearnError::BadFile {
            path: mpath.clone(),
            field: "manifest".into(),
            expected: e.to_string(),
        })?;
        if manifest.format != DATASET_FORMAT || manifest.version != DATASET_VERSION {
            return Err(LearnError::BadFile {
                path: mpath,
                field: "format/version".into(),
                expected: format!(
                    "{DATASET_FORMAT} version {DATASET_VERSION}, got {} version {}",
                    manifest.format, manifest.version
                ),
            });
        }
        let bpath = dir.join("patches.bin");
        let bin = std::fs::read(&bpath).map_err(io_err(&bpath))?;
        let s = manifest.patch_size;
        let rec = 2 * s * s;
        if s == 0 || bin.len() != rec * manifest.samples.len() {
            return Err(LearnError::BadFile {
                path: bpath,
                field: "length".into(),
                expected: format!(
                    "{} bytes ({} samples of 2×{s}×{s}), got {}",
                    rec * manifest.samples.len(),
                    manifest.samples.len(),
                    bin.len()
                ),
            });
        }
        let mut samples = Vec::with_capacity(manifest.samples.len());
        for (info, chunk) in manifest.samples.iter().zip(bin.chunks_exact(rec)) {
            let grey = Image::from_vec(s, s, chunk[..s * s].to_vec())?;
            let height = Image::from_vec(s, s, chunk[s * s..].to_vec())?;
            samples.push(Sample {
                patch: Patch { grey, height },
                label: info.label,
                hand: info.hand,
                finger: info.finger.clone(),
            });
        }
        Ok(Self { manifest, samples })
    }
}
