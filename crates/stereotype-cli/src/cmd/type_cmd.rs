//! `stereotype type`: runs the typing recogniser on a recording, a video or a camera.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use stereotype_calib::read_rig;
use stereotype_layout::Layout;
use stereotype_typing::landmarks::{HandSource, LandmarkParams};
use stereotype_typing::overlay::draw_overlay;
use stereotype_typing::recognizer::{Recognizer, RecognizerParams};
use stereotype_typing::register::RegistrationParams;
use stereotype_typing::source::{FrameSource, StereoFrame, open_input};
use stereotype_typing::text::TextBuilder;
use stereotype_typing::trigger::{Action, Triggers};
use stereotype_typing::{EventKind, KeyEvent};

use crate::cmd::learn_session::{self, Collector, FinishInputs, LearnArgs};
use crate::util::check_output;

/// Turn what your fingers do on a keyboard (real or printed) into key events and text.
///
/// The input is a recording folder (rig.yaml, frames.csv, left/, right/, optional
/// layout.json), a side-by-side stereo video (needs ffmpeg) or a camera
/// (v4l2:/dev/videoN, or v4l2:/dev/videoL,/dev/videoR). The first frame registers the
/// keyboard (its plane from depth, its position from the layout's look, or --corners).
/// The typed text is shown live on stderr and printed at the end; key events go to
/// --events as JSON Lines (DESIGN.md §3).
///
/// Stereotype reads the hands of the person who set it up; use it on your own typing.
///
/// Examples:
///   stereotype type --input rec/ --events keys.jsonl
///   stereotype type --input rec/ --rig rig.yaml --layout ansi-104 --overlay frames/
///   stereotype type --input pair.mp4 --rig rig.yaml --layout printable --triggers rules.toml
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Recording folder, side-by-side video file, or v4l2:/dev/videoN[,/dev/videoM].
    #[arg(long)]
    pub input: String,
    /// The rig (OpenCV FileStorage YAML); default: rig.yaml in the recording folder.
    #[arg(long)]
    pub rig: Option<PathBuf>,
    /// Layout: a built-in name or a layout file; default: the recording's layout.json.
    #[arg(long)]
    pub layout: Option<String>,
    /// Write key events (JSON Lines) to this file (`-` for stdout).
    #[arg(long)]
    pub events: Option<PathBuf>,
    /// Write annotated frames (PNG) into this folder.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// Only every N-th frame into --overlay.
    #[arg(long, default_value_t = 1)]
    pub overlay_every: usize,
    /// Trigger rules (TOML: key, chord or text pattern → print, append, run).
    #[arg(long)]
    pub triggers: Option<PathBuf>,
    /// The layout outline's corners in the left rectified image: x,y,x,y,x,y,x,y
    /// (top-left, top-right, bottom-right, bottom-left).
    #[arg(long, value_delimiter = ',', num_args = 8)]
    pub corners: Option<Vec<f64>>,
    /// Keep the keyboard where the first frame found it (by default a keyboard that slides on
    /// the desk is followed).
    #[arg(long)]
    pub fixed_keyboard: bool,
    /// Stop after this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Replace existing output files.
    #[arg(long)]
    pub force: bool,
    /// No live text on stderr.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    pub model: PressModelArgs,
    #[command(flatten)]
    pub hands: HandArgs,
    #[command(flatten)]
    pub learn: LearnArgs,
}

/// `--hands`: where fingertips come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum HandsMode {
    /// Depth only: silhouettes and stereo (no model files needed).
    Depth,
    /// The learned hand landmarks (MediaPipe models) only.
    Landmarks,
    /// Depth tips for heights; landmark fingertips for identities and missing fingers.
    Fused,
}

/// The learned hand landmarks as a fingertip source.
#[derive(Debug, Clone, clap::Args)]
pub struct HandArgs {
    /// Fingertips from depth, from the learned hand landmarks, or fused (depth heights,
    /// landmark identities and fill-ins). Without the model files, landmarks and fused fall
    /// back to depth with a warning that says how to get them.
    #[arg(long, value_enum, default_value_t = HandsMode::Depth)]
    pub hands: HandsMode,
    /// Folder with the hand models (.tflite) for --hands landmarks|fused (default:
    /// $STEREOTYPE_MODELS or ~/.cache/stereotype/models; scripts/fetch-models.sh installs them).
    #[arg(long, value_name = "DIR")]
    pub models: Option<PathBuf>,
    /// With --hands fused: the landmarks name the depth tips' fingers but add no tips of their
    /// own (a finger without a depth tip stays missing instead of taking its landmark tip).
    #[arg(long)]
    pub no_fill_in: bool,
}

impl HandArgs {
    /// The learned landmarks' parameters these flags ask for.
    ///
    /// # Errors
    /// `--no-fill-in` without `--hands fused` (it would change nothing).
    pub fn landmarks(&self) -> anyhow::Result<LandmarkParams> {
        if self.no_fill_in && self.hands != HandsMode::Fused {
            bail!(
                "--no-fill-in applies to --hands fused only (got --hands {})",
                self.source().name()
            );
        }
        Ok(LandmarkParams {
            fill_in: !self.no_fill_in,
            ..LandmarkParams::default()
        })
    }

    /// The recogniser's fingertip source.
    #[must_use]
    pub fn source(&self) -> HandSource {
        match self.hands {
            HandsMode::Depth => HandSource::Depth,
            HandsMode::Landmarks => HandSource::Landmarks,
            HandsMode::Fused => HandSource::Fused,
        }
    }

    /// The models folder to load from (only when the source needs the models).
    #[must_use]
    pub fn models_dir(&self) -> Option<PathBuf> {
        self.source().needs_models().then(|| {
            self.models
                .clone()
                .unwrap_or_else(stereotype_detect::hands::models::default_dir)
        })
    }
}

/// The learned press verifier (`stereotype-learn`, `models/press/`).
#[derive(Debug, Clone, clap::Args)]
pub struct PressModelArgs {
    /// Ask this CNN press verifier (a model folder: spec.json + model.safetensors) about every
    /// candidate press instead of the built-in one (models/press); candidates it scores below
    /// --press-threshold are not typed.
    #[arg(long, conflicts_with = "no_press_model")]
    pub press_model: Option<PathBuf>,
    /// Geometry only: no verifier (neither the built-in one nor a profile's).
    #[arg(long)]
    pub no_press_model: bool,
    /// Press probability below which the verifier vetoes a candidate (0.25: measured on
    /// held-out clips, docs/bench/2026-12-13-typing.md).
    #[arg(long, default_value_t = DEFAULT_PRESS_THRESHOLD)]
    pub press_threshold: f64,
}

/// The built-in press verifier (`models/press`, built into the binary): trained on the
/// presses the geometry proposes on 32 rendered clips (`models/press/README.md`).
const BUILTIN_SPEC: &str = include_str!("../../../../models/press/spec.json");
const BUILTIN_WEIGHTS: &[u8] = include_bytes!("../../../../models/press/model.safetensors");

/// The verifier's default press threshold (`--press-threshold`): on three held-out sets 0.25
/// kept every true press that the geometry found, 0.5 lost some on the pangrams.
pub const DEFAULT_PRESS_THRESHOLD: f64 = 0.25;

/// The built-in verifier at a threshold, as `stereotype type` uses it by default.
///
/// # Errors
/// As [`builtin_press_net`].
pub fn builtin_verifier(threshold: f64) -> anyhow::Result<CnnVerifier> {
    let inner = stereotype_learn::PressVerifier::from_net(&builtin_press_net()?)?;
    Ok(CnnVerifier::new(inner, threshold))
}

/// The built-in press verifier's network (for fine-tuning, and for cutting with its spec).
///
/// # Errors
/// None with the committed files (the loading test keeps it so); the checks are those of a
/// model folder.
pub fn builtin_press_net() -> anyhow::Result<stereotype_learn::PressNet> {
    stereotype_learn::PressNet::from_bytes(
        BUILTIN_SPEC,
        BUILTIN_WEIGHTS,
        Path::new("<built-in models/press>"),
        &stereotype_learn::InputSpec::default(),
    )
    .context("loading the built-in press model")
}

impl PressModelArgs {
    /// The verifier these flags ask for, loaded: `--press-model`'s, none with
    /// `--no-press-model`, else the built-in one.
    ///
    /// # Errors
    /// A model folder that cannot be loaded (with the file and field at fault), a threshold
    /// outside 0..=1.
    pub fn load(&self) -> anyhow::Result<Option<CnnVerifier>> {
        if self.no_press_model {
            return Ok(None);
        }
        if !(self.press_threshold >= 0.0 && self.press_threshold <= 1.0) {
            bail!(
                "--press-threshold {}: expected a probability 0..=1",
                self.press_threshold
            );
        }
        let inner = match &self.press_model {
            Some(dir) => stereotype_learn::PressVerifier::load(dir)
                .with_context(|| format!("loading the press model {}", dir.display()))?,
            None => return Ok(Some(builtin_verifier(self.press_threshold)?)),
        };
        Ok(Some(CnnVerifier::new(inner, self.press_threshold)))
    }
}

/// The learned verifier behind the typing crate's [`PressVerifier`] hook: cuts the patch at the
/// candidate's rectified-left pixel and returns the network's press probability. A candidate it
/// cannot look at (no images, a point at the border) is left to the geometry (probability 1).
///
/// [`PressVerifier`]: stereotype_typing::press::PressVerifier
pub struct CnnVerifier {
    inner: stereotype_learn::PressVerifier,
    left: stereotype_core::Image<u8>,
    right: stereotype_core::Image<u8>,
    threshold: f64,
    /// Candidates scored, vetoed (below the threshold) and not scorable.
    pub counts: [usize; 3],
}

impl CnnVerifier {
    fn new(inner: stereotype_learn::PressVerifier, threshold: f64) -> Self {
        Self {
            inner,
            threshold,
            left: stereotype_core::Image::new(0, 0),
            right: stereotype_core::Image::new(0, 0),
            counts: [0; 3],
        }
    }
}

impl stereotype_typing::press::PressVerifier for CnnVerifier {
    fn probability(
        &mut self,
        c: &stereotype_typing::press::Candidate,
        view: Option<&stereotype_typing::press::VerifierView<'_>>,
    ) -> f64 {
        let Some(v) = view else {
            self.counts[2] += 1;
            return 1.0;
        };
        // Candidates are rare (a few per second): converting the region per candidate is
        // cheaper than doing it every frame.
        self.left = stereotype_core::color::gray_from_rgb(&v.left);
        self.right = stereotype_core::color::gray_from_rgb(&v.right);
        let (x, y) = (
            c.left_px[0] - v.origin[0] as f64,
            c.left_px[1] - v.origin[1] as f64,
        );
        match self.inner.score(self.left.view(), self.right.view(), x, y) {
            Ok(s) => {
                self.counts[0] += 1;
                let p = f64::from(s.press);
                if p < self.threshold {
                    self.counts[1] += 1;
                }
                p
            }
            Err(_) => {
                self.counts[2] += 1;
                1.0
            }
        }
    }
}

/// What a run produced.
pub struct Outcome {
    /// Every key event, in order.
    pub events: Vec<KeyEvent>,
    /// The typed text.
    pub text: String,
    /// Frames processed.
    pub frames: usize,
    /// Seconds spent in the recogniser (decoding excluded).
    pub recognizer_s: f64,
    /// Seconds in total.
    pub total_s: f64,
    /// The last overlay written, if any.
    pub last_overlay: Option<PathBuf>,
    /// The press detector's parameters (once the keyboard was registered).
    pub press: Option<stereotype_typing::press::PressParams>,
    /// Times the keyboard was found moved on the desk and followed.
    pub keyboard_moves: usize,
    /// Times the keyboard was lost (the camera moved, or the keyboard jumped) and registered
    /// again.
    pub keyboard_reregistrations: usize,
}

/// Called after every frame with the recogniser, the frame and its new events.
pub type FrameHook<'a> =
    &'a mut dyn FnMut(&Recognizer, &StereoFrame, &[KeyEvent]) -> anyhow::Result<()>;

/// Options of [`run_recognizer`] beyond the input.
pub struct RunOptions<'a> {
    /// The rig file.
    pub rig: &'a Path,
    /// The layout.
    pub layout: Layout,
    /// Recogniser parameters.
    pub params: RecognizerParams,
    /// Annotated frames go here (every `overlay_every`).
    pub overlay: Option<(&'a Path, usize)>,
    /// Events are written here as they happen.
    pub events_out: Option<&'a mut dyn std::io::Write>,
    /// Trigger rules.
    pub triggers: Option<Triggers>,
    /// Live text on stderr.
    pub live: bool,
    /// The learned press verifier, if any (see [`PressModelArgs`]).
    pub verifier: Option<CnnVerifier>,
    /// Frame limit.
    pub max_frames: Option<usize>,
    /// Called after every frame (the guided session's collector).
    pub on_frame: Option<FrameHook<'a>>,
    /// The hand models' folder, for `params.hands` other than depth (see [`HandArgs`]).
    pub hand_models: Option<PathBuf>,
}

fn fire(triggers: &Triggers, idx: usize, e: &KeyEvent) -> anyhow::Result<()> {
    let rule = &triggers.rules()[idx];
    let line = e.to_json_line();
    match &rule.action {
        Action::Print(msg) => eprintln!("{msg}"),
        Action::Append(path) => {
            let mut f = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(path)
                .with_context(|| format!("trigger: appending to {}", path.display()))?;
            writeln!(f, "{line}").with_context(|| format!("writing {}", path.display()))?;
        }
        Action::Run(argv) => {
            let Some((prog, args)) = argv.split_first() else {
                return Ok(());
            };
            let mut child = std::process::Command::new(prog)
                .args(args)
                .stdin(std::process::Stdio::piped())
                .spawn()
                .with_context(|| format!("trigger: running {prog}"))?;
            if let Some(mut stdin) = child.stdin.take() {
                let _ = writeln!(stdin, "{line}");
            }
            let _ = child.wait();
        }
    }
    Ok(())
}

/// Runs the recogniser over `source`; events already written stay written when a later
/// frame fails (the error is returned after them).
pub fn run_recognizer(
    source: &mut dyn FrameSource,
    mut o: RunOptions<'_>,
) -> anyhow::Result<Outcome> {
    let rig = read_rig(o.rig).with_context(|| format!("reading the rig {}", o.rig.display()))?;
    let layout = o.layout.clone();
    let mut rec = Recognizer::new(&rig, source.size(), o.layout, o.params)
        .with_context(|| format!("setting up for the rig {}", o.rig.display()))?;
    if let Some(v) = o.verifier.take() {
        rec = rec.with_verifier(Box::new(v));
    }
    if let Some(dir) = &o.hand_models {
        rec = rec.with_hand_models(dir);
    }
    if let Some(w) = rec.hand_warning() {
        eprintln!("warning: {w}");
    }
    let mut frame = StereoFrame::default();
    let mut text = TextBuilder::default();
    let mut events = Vec::new();
    let mut held: Vec<String> = Vec::new();
    let mut overlay_img = stereotype_core::Image::new(0, 0);
    let (mut rec_s, t_all) = (0.0, Instant::now());
    let mut frames = 0;
    let mut last_overlay = None;
    loop {
        if o.max_frames.is_some_and(|m| frames >= m) {
            break;
        }
        if !source.next_frame(&mut frame)? {
            break;
        }
        let t0 = Instant::now();
        let new = rec
            .process(&frame)
            .with_context(|| format!("frame {}", frame.index))?
            .to_vec();
        rec_s += t0.elapsed().as_secs_f64();
        frames += 1;
        if let Some(hook) = o.on_frame.as_mut() {
            hook(&rec, &frame, &new)?;
        }
        for e in &new {
            let changed = text.apply(e, &layout);
            match e.kind {
                EventKind::Press => held.push(e.code.clone()),
                EventKind::Release => held.retain(|c| *c != e.code),
            }
            if let Some(out) = o.events_out.as_mut() {
                writeln!(out, "{}", e.to_json_line()).context("writing key events")?;
            }
            if let Some(t) = o.triggers.as_mut() {
                for idx in t.on_event(e, text.text(), changed) {
                    fire(t, idx, e)?;
                }
            }
            if o.live && changed {
                eprint!("\r\x1b[2K{}", text.text());
            }
        }
        events.extend(new);
        if let Some((dir, every)) = o.overlay
            && frame.index % every.max(1) == 0
            && let Some(reg) = rec.registration()
        {
            overlay_img.clone_from(rec.rectified_left());
            let rep = rec.report();
            draw_overlay(
                &mut overlay_img,
                rec.rectifier().roi(),
                rec.rectifier().geometry(),
                &reg.pose,
                &layout,
                &held,
                &rep.tips,
                &rep.samples,
            );
            let path = dir.join(format!("{:06}.png", frame.index));
            stereotype_core::io::save(&path, &overlay_img.view())
                .with_context(|| format!("writing {}", path.display()))?;
            last_overlay = Some(path);
        }
    }
    if o.live {
        eprintln!();
    }
    Ok(Outcome {
        events,
        text: text.text().to_string(),
        frames,
        recognizer_s: rec_s,
        total_s: t_all.elapsed().as_secs_f64(),
        last_overlay,
        press: rec.press_params().copied(),
        keyboard_moves: rec.keyboard_moves(),
        keyboard_reregistrations: rec.keyboard_registrations().saturating_sub(1),
    })
}

/// A loaded profile (if any) and the verifier a run uses, with its threshold.
pub struct LoadedProfile {
    /// The user's profile.
    pub profile: Option<stereotype_typing::profile::UserProfile>,
    /// The verifier, if the run uses one.
    pub verifier: Option<CnnVerifier>,
    /// Its press threshold.
    pub threshold: f64,
}

/// The profile `--profile` names (checked against the layout) and the verifier of the run:
/// `--press-model` / `--no-press-model` when given; else the profile's fine-tuned verifier when
/// its guided session found that it helps, none when the session found that it does not; else
/// (no profile, or a profile learned without a verifier) the built-in one.
///
/// # Errors
/// A profile or a model that cannot be read.
pub fn load_profile(
    profile: Option<&Path>,
    model: &PressModelArgs,
    layout: &Layout,
) -> anyhow::Result<LoadedProfile> {
    let flags = || -> anyhow::Result<LoadedProfile> {
        Ok(LoadedProfile {
            profile: None,
            verifier: model.load()?,
            threshold: model.press_threshold,
        })
    };
    let Some(dir) = profile else {
        return flags();
    };
    let p = stereotype_typing::profile::UserProfile::load(dir)
        .with_context(|| format!("loading the profile {}", dir.display()))?;
    if p.layout != layout.name {
        eprintln!(
            "warning: the profile {} was learned on layout {}, this run types on {}",
            dir.display(),
            p.layout,
            layout.name
        );
    }
    let explicit = model.press_model.is_some() || model.no_press_model;
    let mut loaded = match (&p.verifier, explicit) {
        (Some(v), false) if v.enabled => LoadedProfile {
            profile: None,
            verifier: Some(load_verifier(&dir.join(&v.model), v.threshold)?),
            threshold: v.threshold,
        },
        (Some(_), false) => LoadedProfile {
            profile: None,
            verifier: None,
            threshold: model.press_threshold,
        },
        _ => flags()?,
    };
    loaded.profile = Some(p);
    Ok(loaded)
}

/// A CNN verifier from a model folder with a threshold on its press probability (a profile's
/// verifier: the guided session chose the threshold on P(press)).
///
/// # Errors
/// The model cannot be loaded.
pub fn load_verifier(dir: &Path, threshold: f64) -> anyhow::Result<CnnVerifier> {
    let inner = stereotype_learn::PressVerifier::load(dir)
        .with_context(|| format!("loading the press model {}", dir.display()))?;
    Ok(CnnVerifier::new(inner, threshold))
}

/// The rig and layout for an input: explicit flags, else the recording folder's files.
pub fn resolve_rig_layout(
    input: &str,
    rig: Option<&Path>,
    layout: Option<&str>,
) -> anyhow::Result<(PathBuf, Layout)> {
    let dir = Path::new(input);
    let rig = match rig {
        Some(r) => r.to_path_buf(),
        None if dir.is_dir() => dir.join("rig.yaml"),
        None => {
            bail!("--rig is needed for {input} (only a recording folder carries its own rig.yaml)")
        }
    };
    if !rig.exists() {
        bail!(
            "{}: no such rig file (calibrate with `stereotype calibrate stereo`)",
            rig.display()
        );
    }
    let layout = match layout {
        Some(l) => Layout::resolve(l).with_context(|| format!("--layout {l}"))?,
        None if dir.join("layout.json").exists() => Layout::load(dir.join("layout.json"))
            .with_context(|| format!("reading {}", dir.join("layout.json").display()))?,
        None => Layout::builtin("ansi-104")?,
    };
    Ok((rig, layout))
}

/// Runs `stereotype type`.
pub fn run(a: Args) -> anyhow::Result<()> {
    let (rig, layout) = resolve_rig_layout(&a.input, a.rig.as_deref(), a.layout.as_deref())?;
    let mut params = RecognizerParams {
        verifier_threshold: a.model.press_threshold,
        hands: a.hands.source(),
        landmarks: a.hands.landmarks()?,
        ..RecognizerParams::default()
    };
    if a.fixed_keyboard {
        params.drift = None;
    }
    let loaded = load_profile(a.learn.profile.as_deref(), &a.model, &layout)?;
    let profile = loaded.profile;
    if let Some(p) = &profile {
        params.thresholds = Some(p.press);
    }
    params.verifier_threshold = loaded.threshold;
    if let Some(c) = &a.corners {
        params.registration = RegistrationParams {
            corners: Some([(c[0], c[1]), (c[2], c[3]), (c[4], c[5]), (c[6], c[7])]),
            ..RegistrationParams::default()
        };
    }
    if a.overlay_every == 0 {
        bail!("--overlay-every = 0: expected 1 or more");
    }
    let triggers = a
        .triggers
        .as_ref()
        .map(Triggers::load)
        .transpose()
        .context("reading the trigger rules")?;
    let mut file;
    let mut stdout;
    let events_out: Option<&mut dyn std::io::Write> = match &a.events {
        Some(p) if p.as_os_str() == "-" => {
            stdout = std::io::stdout().lock();
            Some(&mut stdout)
        }
        Some(p) => {
            check_output(p, a.force)?;
            file = std::io::BufWriter::new(
                std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?,
            );
            Some(&mut file)
        }
        None => None,
    };
    if let Some(dir) = &a.overlay {
        if dir.exists() && std::fs::read_dir(dir)?.next().is_some() && !a.force {
            bail!(
                "{} is not empty; pass --force to write into it",
                dir.display()
            );
        }
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    // The guided session: check the profile folder and the prompt before any frame is read.
    let session = match &a.learn.learn {
        Some(dir) => {
            if dir.exists() && std::fs::read_dir(dir)?.next().is_some() && !a.force {
                bail!(
                    "{} is not empty; pass --force to replace the profile in it",
                    dir.display()
                );
            }
            let prompt = a.learn.prompt()?;
            stereotype_typing::session::prompt_keys(&prompt, &layout)?;
            eprintln!("guided session: please type\n\n    {prompt}\n");
            let cutter =
                learn_session::cutter_for(a.model.press_model.as_deref(), a.learn.learn_epochs)?;
            Some((dir.clone(), prompt, Collector::new(cutter, 6)))
        }
        None => None,
    };
    let verifier = loaded.verifier;
    let layout_kept = layout.clone();
    let mut session = session;
    let mut hook = |rec: &Recognizer, f: &StereoFrame, new: &[KeyEvent]| match session.as_mut() {
        Some((_, _, c)) => c.on_frame(rec, f, new),
        None => Ok(()),
    };
    let mut source = open_input(&a.input)?;
    let out = run_recognizer(
        source.as_mut(),
        RunOptions {
            rig: &rig,
            layout,
            params,
            overlay: a.overlay.as_deref().map(|d| (d, a.overlay_every)),
            events_out,
            triggers,
            live: !a.quiet,
            verifier,
            max_frames: a.max_frames,
            on_frame: Some(&mut hook),
            hand_models: a.hands.models_dir(),
        },
    )?;
    if let (Some(p), Some(used)) = (&profile, out.press)
        && p.press.printed()
            != matches!(
                used.keyboard,
                stereotype_typing::press::KeyboardKind::Printed { .. }
            )
    {
        eprintln!(
            "warning: the profile's thresholds are for a {} keyboard, this one registered as {}; they were not used",
            if p.press.printed() {
                "printed"
            } else {
                "mechanical"
            },
            if p.press.printed() {
                "mechanical"
            } else {
                "printed"
            },
        );
    }
    if let Some((dir, prompt, collector)) = session {
        let base = out
            .press
            .context("the guided session ended before the keyboard was registered")?;
        let p = learn_session::finish(
            collector,
            FinishInputs {
                dir: &dir,
                prompt: &prompt,
                layout: &layout_kept,
                events: &out.events,
                frames: out.frames,
                base,
                press_model: a.model.press_model.as_deref(),
                epochs: a.learn.learn_epochs,
            },
        )?;
        eprintln!(
            "profile saved: {} (key errors {} → {} with the refitted thresholds{})",
            dir.join(stereotype_typing::profile::PROFILE_FILE).display(),
            p.session.errors_before,
            p.session.errors_after,
            match &p.verifier {
                Some(v) if v.enabled => format!("; verifier used at {:.1}", v.threshold),
                Some(_) => "; verifier not used".to_string(),
                None => String::new(),
            }
        );
    }
    let presses = out
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Press)
        .count();
    eprintln!(
        "{} frames, {} key presses, recogniser {:.1} fps ({:.1} s in total){}{}",
        out.frames,
        presses,
        out.frames as f64 / out.recognizer_s.max(1e-9),
        out.total_s,
        match out.keyboard_moves {
            0 => String::new(),
            n => format!("; the keyboard moved on the desk and was followed {n} times"),
        },
        match out.keyboard_reregistrations {
            0 => String::new(),
            n => format!(
                "; the keyboard was lost from view (the camera or the keyboard moved) and \
                 registered again {n} times"
            ),
        }
    );
    if a.events.as_ref().is_none_or(|p| p.as_os_str() != "-") {
        println!("{}", out.text);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Flags {
        #[command(flatten)]
        hands: HandArgs,
        #[command(flatten)]
        model: PressModelArgs,
    }

    fn flags(args: &[&str]) -> Flags {
        Flags::try_parse_from(std::iter::once("t").chain(args.iter().copied()))
            .expect("flags parse")
    }

    fn parse(args: &[&str]) -> HandArgs {
        flags(args).hands
    }

    fn model(args: &[&str]) -> PressModelArgs {
        flags(args).model
    }

    /// The model built into the binary is the committed folder's: the same spec and the same
    /// scores (bit for bit: the same weights through the same forward pass).
    #[test]
    fn the_built_in_verifier_is_the_committed_model() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/press");
        let mut from_dir = stereotype_learn::PressVerifier::load(&dir).expect("models/press");
        let mut built_in =
            stereotype_learn::PressVerifier::from_net(&builtin_press_net().expect("built in"))
                .expect("verifier");
        assert_eq!(from_dir.spec(), built_in.spec());
        let mut patch = stereotype_learn::Patch::blank(64);
        patch.grey =
            stereotype_core::Image::from_fn(64, 64, |x, y| ((x * 37 + y * 11) % 251) as u8);
        let (a, b) = (
            from_dir.score_patch(&patch).expect("scores"),
            built_in.score_patch(&patch).expect("scores"),
        );
        assert_eq!(a, b);
    }

    /// By default the built-in verifier runs at 0.25; `--no-press-model` turns it off; a
    /// threshold outside 0..=1 is refused, naming the flag.
    #[test]
    fn the_verifier_is_on_by_default_and_off_on_request() {
        let d = model(&[]);
        assert_eq!(d.press_threshold, DEFAULT_PRESS_THRESHOLD);
        let v = d.load().expect("built in").expect("on by default");
        assert_eq!(v.threshold, 0.25);
        assert!(model(&["--no-press-model"]).load().expect("off").is_none());
        let e = model(&["--press-threshold", "1.5"])
            .load()
            .err()
            .expect("refused");
        assert!(e.to_string().contains("--press-threshold 1.5"), "{e}");
        let e = model(&["--press-model", "/nonexistent/model"])
            .load()
            .err()
            .expect("refused");
        assert!(format!("{e:#}").contains("/nonexistent/model"), "{e:#}");
    }

    /// `--no-fill-in` turns the fused mode's fill-ins off (they are on by default), and is
    /// refused, naming the mode, with the other modes.
    #[test]
    fn no_fill_in_applies_to_fused_only() {
        let fused = parse(&["--hands", "fused"]).landmarks().expect("fused");
        assert!(fused.fill_in);
        let bare = parse(&["--hands", "fused", "--no-fill-in"])
            .landmarks()
            .expect("fused");
        assert!(!bare.fill_in);
        for mode in ["depth", "landmarks"] {
            let e = parse(&["--hands", mode, "--no-fill-in"])
                .landmarks()
                .expect_err("not fused");
            assert!(
                e.to_string().contains(&format!("got --hands {mode}")),
                "{e}"
            );
        }
    }
}
