//! `stereotype type --learn DIR`: the guided session. The user types prompted phrases; what the
//! recogniser typed is aligned with the prompt (no ground truth is used, so it works the same on
//! a real desk), the press thresholds are refitted on a replay of the session, the CNN press
//! verifier is fine-tuned on this user's fingertip patches labelled by that alignment, and the
//! result is saved as a user profile (`profile.json`, `press-model/`) that later runs load with
//! `--profile DIR`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use stereotype_layout::Layout;
use stereotype_learn::{
    AugmentParams, Hand, Patch, PressLabel, PressNet, PressVerifier, Sample, TrainEvent,
    TrainParams, check_trainable, train,
};
use stereotype_typing::profile::{ProfileVerifier, RigFingerprint, SessionSummary, UserProfile};
use stereotype_typing::recognizer::Recognizer;
use stereotype_typing::session::{
    Aligned, SessionTrace, align, press_codes, prompt_keys, refit_press_params,
};
use stereotype_typing::source::StereoFrame;
use stereotype_typing::{EventKind, KeyEvent};

use crate::util;

/// Phrases of the guided session when none are given: pangrams, so every letter is pressed.
pub const DEFAULT_PROMPTS: &[&str] = &[
    "the quick brown fox jumps over the lazy dog",
    "pack my box with five dozen liquor jugs",
    "how vexingly quick daft zebras jump",
];

/// The flags of the guided session and of profiles.
#[derive(Debug, Clone, clap::Args)]
pub struct LearnArgs {
    /// Run a guided learning session: type the prompted phrases; the press thresholds are
    /// refitted and the press verifier fine-tuned for you, and the profile is saved into DIR
    /// (profile.json, press-model/). Load it later with --profile DIR.
    #[arg(long, value_name = "DIR", conflicts_with = "profile")]
    pub learn: Option<PathBuf>,
    /// A phrase to type in the guided session (repeat for several; typed one after another,
    /// separated by a space). Default: three pangrams. For a recording, the phrases its typist
    /// was asked to type.
    #[arg(long = "prompt", value_name = "TEXT", requires = "learn")]
    pub prompts: Vec<String>,
    /// A file with one phrase per line (instead of --prompt).
    #[arg(
        long,
        value_name = "FILE",
        requires = "learn",
        conflicts_with = "prompts"
    )]
    pub prompt_file: Option<PathBuf>,
    /// Fine-tuning epochs of the press verifier (0: thresholds only).
    #[arg(long, default_value_t = 6, requires = "learn")]
    pub learn_epochs: usize,
    /// Use the user profile in DIR (written by --learn): its press thresholds and, when the
    /// session found that it helps, its fine-tuned press verifier.
    #[arg(long, value_name = "DIR")]
    pub profile: Option<PathBuf>,
}

impl LearnArgs {
    /// The session's prompt: the phrases joined by single spaces.
    ///
    /// # Errors
    /// An unreadable or empty prompt file, or an empty prompt.
    pub fn prompt(&self) -> anyhow::Result<String> {
        let phrases: Vec<String> = if let Some(f) = &self.prompt_file {
            let text = std::fs::read_to_string(f)
                .with_context(|| format!("reading the prompt file {}", f.display()))?;
            text.lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .map(String::from)
                .collect()
        } else if self.prompts.is_empty() {
            DEFAULT_PROMPTS.iter().map(|s| s.to_string()).collect()
        } else {
            self.prompts.clone()
        };
        let prompt = phrases.join(" ");
        if prompt.trim().is_empty() {
            bail!(
                "the guided session's prompt is empty: give --prompt TEXT or a --prompt-file with phrases"
            );
        }
        Ok(prompt)
    }
}

/// A patch cut during the session, labelled afterwards.
pub(crate) struct Cut {
    pub(crate) t_ms: f64,
    /// The frame it was cut from.
    pub(crate) frame: usize,
    pub(crate) finger: String,
    pub(crate) height_mm: f64,
    /// Its centre in the rectified left image (full-image px).
    pub(crate) centre_px: [f64; 2],
    pub(crate) patch: Patch,
    /// The index of the press event it was cut for, if any.
    pub(crate) event: Option<usize>,
}

/// Collects what the session needs while the recogniser runs: the press detector's input
/// (for the threshold refit) and fingertip patches (for the verifier).
pub struct Collector {
    trace: SessionTrace,
    cutter: Option<PressVerifier>,
    cuts: Vec<Cut>,
    presses: usize,
    every: usize,
    rig: Option<RigFingerprint>,
    left: stereotype_core::Image<u8>,
    right: stereotype_core::Image<u8>,
    /// Patches that could not be cut (a tip at the image border).
    pub failed_cuts: usize,
}

impl Collector {
    /// A collector that cuts patches with the input spec of `cutter` (`None`: thresholds only),
    /// sampling every visible fingertip every `every` frames (0: never) besides every press.
    #[must_use]
    pub fn new(cutter: Option<PressVerifier>, every: usize) -> Self {
        Self {
            trace: SessionTrace::default(),
            cutter,
            cuts: Vec::new(),
            presses: 0,
            every,
            rig: None,
            left: stereotype_core::Image::new(0, 0),
            right: stereotype_core::Image::new(0, 0),
            failed_cuts: 0,
        }
    }

    /// The patches cut so far, in the order they were cut.
    pub(crate) fn cuts(&self) -> &[Cut] {
        &self.cuts
    }

    /// Records one processed frame (the recogniser's state after `frame`, and its new events).
    ///
    /// # Errors
    /// None today; the signature leaves room for I/O.
    pub fn on_frame(
        &mut self,
        rec: &Recognizer,
        frame: &StereoFrame,
        new: &[KeyEvent],
    ) -> anyhow::Result<()> {
        let g = rec.rectifier().geometry();
        self.rig.get_or_insert(RigFingerprint {
            fx_px: g.f,
            baseline_mm: g.baseline_mm,
        });
        // Press events are numbered whether or not a patch can be cut for them.
        let first = self.presses;
        self.presses += new.iter().filter(|e| e.kind == EventKind::Press).count();
        let report = rec.report();
        if report.frame != frame.index || report.samples.is_empty() {
            return Ok(());
        }
        self.trace.push(report, frame.t_ms());
        let Some(cutter) = self.cutter.as_mut() else {
            return Ok(());
        };
        let mut want: Vec<(String, f64, Option<usize>, [f64; 2])> = Vec::new();
        for (k, e) in new
            .iter()
            .filter(|e| e.kind == EventKind::Press)
            .enumerate()
        {
            let idx = first + k;
            if let Some(s) = report
                .samples
                .iter()
                .find(|s| s.valid && s.finger.to_string() == e.finger)
            {
                want.push((e.finger.clone(), s.height_mm, Some(idx), s.left_px));
            }
        }
        if self.every > 0 && frame.index.is_multiple_of(self.every) {
            for s in report.samples.iter().filter(|s| s.valid) {
                let name = s.finger.to_string();
                if !want.iter().any(|w| w.0 == name) {
                    want.push((name, s.height_mm, None, s.left_px));
                }
            }
        }
        if want.is_empty() {
            return Ok(());
        }
        let roi = rec.rectifier().roi();
        self.left = stereotype_core::color::gray_from_rgb(&rec.rectified_left().view());
        self.right = stereotype_core::color::gray_from_rgb(&rec.rectified_right().view());
        let mut points = Vec::with_capacity(want.len());
        let mut kept = Vec::with_capacity(want.len());
        for (finger, height_mm, event, px) in want {
            let (x, y) = (px[0] - roi.x as f64, px[1] - roi.y as f64);
            if x.is_finite() && y.is_finite() {
                points.push((x, y));
                kept.push((finger, height_mm, event, px));
            } else {
                self.failed_cuts += 1;
            }
        }
        // One stereo window for all the frame's points: cheaper than one per point.
        match cutter.cut_many(self.left.view(), self.right.view(), &points) {
            Ok(patches) => {
                for ((finger, height_mm, event, centre_px), patch) in kept.into_iter().zip(patches)
                {
                    self.cuts.push(Cut {
                        t_ms: frame.t_ms(),
                        frame: frame.index,
                        finger,
                        height_mm,
                        centre_px,
                        patch,
                        event,
                    });
                }
            }
            Err(_) => self.failed_cuts += points.len(),
        }
        Ok(())
    }
}

/// Height above which a fingertip that is not pressing counts as hovering (mm): a resting
/// pad sits within about 2 mm of the key tops, measured with ±0.5 mm noise.
const HOVER_MM: f64 = 3.0;
/// Sampled patches of a finger within this time of one of its presses are not used as
/// negatives (ms): the descent and the release look like the press itself.
const NEAR_PRESS_MS: f64 = 300.0;
/// Sampled patches this far below the key tops are not used as negatives (mm): they may be
/// presses the session missed.
const MAYBE_PRESS_MM: f64 = -1.0;
/// The last part of the session (by time) held out to decide whether the verifier helps.
const HELDOUT_FRACTION: f64 = 0.3;

pub(crate) fn hand_of(finger: &str) -> Hand {
    if finger.starts_with('R') {
        Hand::Right
    } else {
        Hand::Left
    }
}

/// The base model the verifier is fine-tuned from: `--press-model`, else the built-in one.
fn base_model(explicit: Option<&Path>) -> anyhow::Result<PressNet> {
    match explicit {
        Some(dir) => PressNet::load(dir)
            .with_context(|| format!("loading the base press model {}", dir.display())),
        None => crate::cmd::type_cmd::builtin_press_net(),
    }
}

/// What [`finish`] needs besides the collector.
pub struct FinishInputs<'a> {
    /// The profile folder.
    pub dir: &'a Path,
    /// The prompt.
    pub prompt: &'a str,
    /// The layout typed on.
    pub layout: &'a Layout,
    /// Every event of the session.
    pub events: &'a [KeyEvent],
    /// Frames processed.
    pub frames: usize,
    /// The press parameters the session ran with.
    pub base: stereotype_typing::press::PressParams,
    /// The base verifier model (`--press-model`), if given.
    pub press_model: Option<&'a Path>,
    /// Fine-tuning epochs (0: none).
    pub epochs: usize,
}

/// The verifier that is about to be fine-tuned, loaded for cutting patches with its input
/// spec.
///
/// # Errors
/// A base model that cannot be loaded.
pub fn cutter_for(
    press_model: Option<&Path>,
    epochs: usize,
) -> anyhow::Result<Option<PressVerifier>> {
    if epochs == 0 {
        return Ok(None);
    }
    Ok(Some(PressVerifier::from_net(&base_model(press_model)?)?))
}

/// Labels the collected patches from the alignment of the session's presses with the prompt.
fn labelled(
    c: &Collector,
    align_of_press: &[Aligned],
    presses: &[(f64, String)],
) -> Vec<(f64, Sample)> {
    let mut by_finger: HashMap<&str, Vec<f64>> = HashMap::new();
    for (t, f) in presses {
        by_finger.entry(f.as_str()).or_default().push(*t);
    }
    let mut out = Vec::new();
    for cut in &c.cuts {
        let label = match cut.event {
            Some(i) => match align_of_press.get(i) {
                Some(Aligned::Match(_) | Aligned::WrongKey(_)) => Some(PressLabel::Press),
                Some(Aligned::Extra) if cut.height_mm > HOVER_MM => Some(PressLabel::Hover),
                Some(Aligned::Extra) => Some(PressLabel::Rest),
                None => None,
            },
            None => {
                let near = by_finger
                    .get(cut.finger.as_str())
                    .is_some_and(|ts| ts.iter().any(|t| (t - cut.t_ms).abs() < NEAR_PRESS_MS));
                if near || !cut.height_mm.is_finite() || cut.height_mm < MAYBE_PRESS_MM {
                    None
                } else if cut.height_mm > HOVER_MM {
                    Some(PressLabel::Hover)
                } else {
                    Some(PressLabel::Rest)
                }
            }
        };
        if let Some(label) = label {
            out.push((
                cut.t_ms,
                Sample {
                    patch: cut.patch.clone(),
                    label,
                    hand: hand_of(&cut.finger),
                    finger: cut.finger.clone(),
                },
            ));
        }
    }
    out
}

/// At most `per` samples of each non-press label, all presses (seeded choice).
fn balance(mut s: Vec<Sample>, per: usize, seed: u64) -> Vec<Sample> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    s.shuffle(&mut rng);
    let mut n = [0usize; 3];
    s.retain(|x| {
        let i = x.label.index();
        n[i] += 1;
        x.label == PressLabel::Press || n[i] <= per
    });
    s
}

fn counts(s: &[Sample]) -> [usize; 3] {
    let mut c = [0; 3];
    for x in s {
        match x.label {
            PressLabel::Press => c[0] += 1,
            PressLabel::Rest => c[1] += 1,
            PressLabel::Hover => c[2] += 1,
        }
    }
    c
}

/// Refits the thresholds, fine-tunes the verifier, decides whether it helps, and saves the
/// profile. Prints what it does on stderr.
///
/// # Errors
/// A prompt the layout cannot type, training failures, or writing the profile.
pub fn finish(c: Collector, i: FinishInputs<'_>) -> anyhow::Result<UserProfile> {
    let strokes = prompt_keys(i.prompt, i.layout)?;
    let refit = refit_press_params(&c.trace, i.layout, i.base, &strokes)?;
    let press_events: Vec<&KeyEvent> = i
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Press)
        .collect();
    eprintln!(
        "guided session: {} prompted key strokes, {} typed; key errors {} with the thresholds it ran with, {} refitted ({} threshold sets tried)",
        strokes.len(),
        press_events.len(),
        refit.errors_before,
        refit.errors_after,
        refit.tried
    );
    let rig = c.rig.unwrap_or(RigFingerprint {
        fx_px: f64::NAN,
        baseline_mm: f64::NAN,
    });
    let mut profile = UserProfile::new(&i.layout.name, &refit.params, rig);
    profile.session = SessionSummary {
        frames: i.frames,
        prompt_strokes: strokes.len(),
        presses: press_events.len(),
        errors_before: refit.errors_before,
        errors_after: refit.errors_after,
        prompt: i.prompt.to_string(),
    };
    if c.cutter.is_some() {
        match fine_tune(&c, &i, &strokes) {
            Ok(v) => profile.verifier = Some(v),
            Err(e) => eprintln!("guided session: the press verifier was not fine-tuned: {e:#}"),
        }
    }
    profile
        .save(i.dir)
        .with_context(|| format!("saving the profile into {}", i.dir.display()))?;
    Ok(profile)
}

fn fine_tune(
    c: &Collector,
    i: &FinishInputs<'_>,
    strokes: &[String],
) -> anyhow::Result<ProfileVerifier> {
    let events: Vec<&KeyEvent> = i
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Press)
        .collect();
    let codes = press_codes(i.events);
    let alignment = align(&codes, strokes);
    let presses: Vec<(f64, String)> = events.iter().map(|e| (e.t_ms, e.finger.clone())).collect();
    let all = labelled(c, &alignment.presses, &presses);
    let t_end = c.trace.frames.last().map_or(0.0, |f| f.t_ms);
    let t_cut = t_end * (1.0 - HELDOUT_FRACTION);
    let (tr, va): (Vec<_>, Vec<_>) = all.into_iter().partition(|(t, _)| *t < t_cut);
    let tr: Vec<Sample> = tr.into_iter().map(|x| x.1).collect();
    let va: Vec<Sample> = va.into_iter().map(|x| x.1).collect();
    let n_press = counts(&tr)[0].max(1);
    let tr = balance(tr, 3 * n_press, 7);
    check_trainable(&tr).context("the session's training patches")?;
    let mut net = base_model(i.press_model)?;
    let params = TrainParams {
        epochs: i.epochs,
        batch_size: 16,
        learning_rate: 3e-4,
        patience: 3,
        seed: 0,
        augment: Some(AugmentParams::mild()),
        ..TrainParams::default()
    };
    params.validate()?;
    let steps = tr.len().div_ceil(params.batch_size) as u64;
    let bar = util::progress(steps, "fine-tuning, epoch 1");
    let report = train(&mut net, &tr, &va, &params, |ev| match ev {
        TrainEvent::Step { epoch, step, .. } => {
            bar.set_message(format!("fine-tuning, epoch {epoch}"));
            bar.set_position(step as u64);
        }
        TrainEvent::Epoch(s) => bar.suspend(|| {
            eprintln!(
                "epoch {:>2}  train loss {:.4} acc {:.3}  held-out acc {}",
                s.epoch,
                s.train_loss,
                s.train_accuracy,
                s.val_accuracy.map_or("-".into(), |a| format!("{a:.3}"))
            );
        }),
    })?;
    bar.finish_and_clear();
    let model_dir = i.dir.join("press-model");
    net.save(&model_dir)
        .with_context(|| format!("saving {}", model_dir.display()))?;
    // Does it help? Veto the held-out part's presses it scores below a threshold and count
    // the session's key errors again (the training part is left as typed).
    let mut verifier = PressVerifier::from_net(&net)?;
    let mut prob = vec![1.0f32; events.len()];
    for cut in &c.cuts {
        if let Some(k) = cut.event
            && cut.t_ms >= t_cut
        {
            prob[k] = verifier.score_patch(&cut.patch)?.press;
        }
    }
    let errors_with = |thr: f64| {
        let kept: Vec<&str> = codes
            .iter()
            .zip(&prob)
            .filter(|(_, p)| f64::from(**p) >= thr)
            .map(|(c, _)| *c)
            .collect();
        align(&kept, strokes).errors()
    };
    let without = errors_with(0.0);
    let (mut best_thr, mut best) = (0.5, errors_with(0.5));
    for thr in [0.1, 0.2, 0.3, 0.4] {
        let e = errors_with(thr);
        if e < best {
            (best_thr, best) = (thr, e);
        }
    }
    let enabled = best < without;
    eprintln!(
        "guided session: verifier fine-tuned on {:?} (press, rest, hover) patches, best epoch {}; session key errors {} without it, {} with it at {:.1} → {}",
        counts(&tr),
        report.best_epoch,
        without,
        best,
        best_thr,
        if enabled {
            "used"
        } else {
            "not used (it does not help)"
        }
    );
    Ok(ProfileVerifier {
        model: "press-model".into(),
        threshold: best_thr,
        enabled,
        heldout_errors_without: without,
        heldout_errors_with: best,
        train_counts: counts(&tr),
    })
}
