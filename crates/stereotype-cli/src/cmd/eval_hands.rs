//! `stereotype eval hands`: the MediaPipe hand tracker on rendered simulator clips, scored
//! against the simulator's fingertip truth (how realistic the rendered hands are to a learned
//! model).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use stereotype_detect::hands::{Hand, HandParams, HandTracker, Handedness, Variant};
use stereotype_layout::Hand as TruthHand;
use stereotype_sim::{BUILTIN_SCENARIOS, Scenario, Simulator, TipTruth};

/// Landmark index of each fingertip, thumb (digit 1) to little finger (digit 5).
const TIP_LANDMARKS: [usize; 5] = [4, 8, 12, 16, 20];
/// A truth hand counts as present in a view when at least this many of its five fingertips
/// are visible there (in the image and not hidden).
const MIN_VISIBLE_TIPS: usize = 3;
/// A detected hand is matched to a truth hand when the mean distance of their visible
/// fingertips is below this fraction of the image diagonal (64 px at 640×480: about three
/// fingertip spacings at the default camera distance).
const MATCH_GATE_FRACTION: f64 = 0.08;

/// Run the hand models on simulated clips and score them against the simulator's truth.
///
/// Renders a short clip of each scenario in memory (both views, distorted as the cameras
/// see them), runs the hand tracker (palm detector, then landmark tracking) on the left and
/// the right view, and reports per scenario: presence (the fraction of truth hands, i.e. with
/// at least 3 of 5 fingertips visible in that view, that a detected hand is matched to), the
/// pixel error of the five fingertip landmarks (4, 8, 12, 16, 20) against the truth's
/// fingertip positions (median, p90, over visible tips of matched hands), handedness
/// agreement, detections matched to no truth hand, and the tracker's time per view.
/// The handedness label is read for a camera facing the typist when the rig does (its
/// viewing direction points towards the typist), as the typing system reads it.
///
/// Needs the model files (scripts/fetch-models.sh, into $STEREOTYPE_MODELS, default
/// ~/.cache/stereotype/models).
///
/// Examples:
///   stereotype eval hands --seconds 1
///   stereotype eval hands --scenario quickstart --scenario far-camera --json hands.json
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// A built-in scenario or a TOML file (repeatable; default: every built-in scenario).
    #[arg(long = "scenario", value_name = "NAME")]
    scenarios: Vec<String>,
    /// Clip length per scenario in seconds.
    #[arg(long, default_value_t = 1.0)]
    seconds: f64,
    /// Random seed (default: the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Only the left view (default: left and right).
    #[arg(long)]
    left_only: bool,
    /// Use the lite palm and landmark models.
    #[arg(long)]
    lite: bool,
    /// Folder with the .tflite files (default: $STEREOTYPE_MODELS or ~/.cache/stereotype/models).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Also write the scores as JSON to this file (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Counts and errors of one scenario (or of all of them).
#[derive(Debug, Default, Clone)]
struct Tally {
    frames: usize,
    views: usize,
    truth_hands: [usize; 2],
    found: [usize; 2],
    handedness_agree: usize,
    extra: usize,
    tip_errors: Vec<f64>,
    tracker_s: f64,
}

impl Tally {
    fn add(&mut self, o: &Tally) {
        self.frames += o.frames;
        self.views += o.views;
        for h in 0..2 {
            self.truth_hands[h] += o.truth_hands[h];
            self.found[h] += o.found[h];
        }
        self.handedness_agree += o.handedness_agree;
        self.extra += o.extra;
        self.tip_errors.extend_from_slice(&o.tip_errors);
        self.tracker_s += o.tracker_s;
    }

    fn json(&self, name: &str) -> serde_json::Value {
        let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
        let found: usize = self.found.iter().sum();
        let truth: usize = self.truth_hands.iter().sum();
        let mut e = self.tip_errors.clone();
        e.sort_by(f64::total_cmp);
        let q = |p: f64| (!e.is_empty()).then(|| e[((e.len() - 1) as f64 * p).round() as usize]);
        serde_json::json!({
            "name": name,
            "frames": self.frames,
            "views": self.views,
            "truth_hands": truth,
            "found": found,
            "presence": ratio(found, truth),
            "presence_left_hand": ratio(self.found[0], self.truth_hands[0]),
            "presence_right_hand": ratio(self.found[1], self.truth_hands[1]),
            "tips_scored": e.len(),
            "tip_error_median_px": q(0.5),
            "tip_error_p90_px": q(0.9),
            "handedness_agreement": ratio(self.handedness_agree, found),
            "extra_detections": self.extra,
            "ms_per_view": (self.views > 0).then(|| 1e3 * self.tracker_s / self.views as f64),
        })
    }
}

/// Visible fingertips of a hand in one view: `(digit index 0..5, pixel)`.
type Tips = Vec<(usize, [f64; 2])>;

/// The visible fingertips of one truth hand in one view: `(digit index 0..5, pixel)`.
fn visible_tips(tips: &[TipTruth], hand: TruthHand, left_view: bool) -> Tips {
    tips.iter()
        .filter(|t| t.finger.hand == hand)
        .filter_map(|t| {
            let (vis, px) = if left_view {
                (t.visible_left, t.left_px)
            } else {
                (t.visible_right, t.right_px)
            };
            let d = usize::from(t.finger.digit).checked_sub(1)?;
            (vis && d < 5).then_some((d, px?))
        })
        .collect()
}

/// Mean distance of a detected hand's fingertips to the visible truth tips.
fn mean_tip_error(h: &Hand, tips: &[(usize, [f64; 2])]) -> f64 {
    let sum: f64 = tips
        .iter()
        .map(|&(d, p)| {
            let l = h.landmarks[TIP_LANDMARKS[d]];
            (f64::from(l[0]) - p[0]).hypot(f64::from(l[1]) - p[1])
        })
        .sum();
    sum / tips.len().max(1) as f64
}

/// Scores one view of one frame into `t`: the assignment of detected hands to the (at most
/// two) present truth hands that minimises the summed mean tip error, pairs above `gate`
/// dropped.
fn score_view(t: &mut Tally, hands: &[Hand], truth: &[(TruthHand, Tips)], gate: f64) {
    let mut best: (f64, Vec<(usize, usize)>) = (f64::INFINITY, Vec::new());
    // Every injective assignment of truth hands (≤ 2) to detections (≤ max_hands): small.
    let n = hands.len();
    let mut assign = |pairs: Vec<(usize, usize)>| {
        let kept: Vec<(usize, usize)> = pairs
            .into_iter()
            .filter(|&(ti, hi)| mean_tip_error(&hands[hi], &truth[ti].1) <= gate)
            .collect();
        // Prefer more matches, then lower total error.
        let cost = kept
            .iter()
            .map(|&(ti, hi)| mean_tip_error(&hands[hi], &truth[ti].1))
            .sum::<f64>()
            - 1e6 * kept.len() as f64;
        if cost < best.0 {
            best = (cost, kept);
        }
    };
    assign(Vec::new());
    match truth.len() {
        1 => (0..n).for_each(|h| assign(vec![(0, h)])),
        2 => {
            for h0 in 0..n {
                assign(vec![(0, h0)]);
                assign(vec![(1, h0)]);
                for h1 in (0..n).filter(|&h1| h1 != h0) {
                    assign(vec![(0, h0), (1, h1)]);
                }
            }
        }
        _ => {}
    }
    for (hand, _) in truth {
        t.truth_hands[*hand as usize] += 1;
    }
    for &(ti, hi) in &best.1 {
        let (hand, tips) = &truth[ti];
        t.found[*hand as usize] += 1;
        let detected = match hands[hi].handedness {
            Handedness::Left => TruthHand::Left,
            Handedness::Right => TruthHand::Right,
        };
        if detected == *hand {
            t.handedness_agree += 1;
        }
        for &(d, p) in tips {
            let l = hands[hi].landmarks[TIP_LANDMARKS[d]];
            t.tip_errors
                .push((f64::from(l[0]) - p[0]).hypot(f64::from(l[1]) - p[1]));
        }
    }
    t.extra += n - best.1.len();
}

fn eval_scenario(name: &str, a: &Args, dir: &Path, params: &HandParams) -> anyhow::Result<Tally> {
    let mut sc = Scenario::resolve(name).with_context(|| format!("scenario {name}"))?;
    sc.seconds = a.seconds;
    let sim = Simulator::new(&sc, a.seed).with_context(|| format!("scenario {name}"))?;
    let views = if a.left_only { 1 } else { 2 };
    // The simulator's rig looks at the typist from across the keyboard: the handedness label
    // flips. Decided from the rig's pose as the typing system decides it from the registered
    // keyboard (`stereotype_typing::landmarks::camera_faces_user`): the camera's viewing
    // direction (row 2 of R) points along the layout's +v, towards the typist.
    let params = HandParams {
        camera_faces_user: sim.cam_from_kb.r.0[2][1] > 1e-6,
        ..*params
    };
    let mut trackers = Vec::new();
    for _ in 0..views {
        trackers.push(HandTracker::new(dir, params)?);
    }
    let (w, h) = (sc.rig.width as f64, sc.rig.height as f64);
    let gate = MATCH_GATE_FRACTION * w.hypot(h);
    let mut t = Tally::default();
    let bar = crate::util::progress(sim.frames as u64, name);
    for i in 0..sim.frames {
        let f = sim.render(i);
        t.frames += 1;
        for (v, tracker) in trackers.iter_mut().enumerate() {
            let img = if v == 0 { &f.left } else { &f.right };
            let t0 = Instant::now();
            let hands = tracker.process(&img.view())?;
            t.tracker_s += t0.elapsed().as_secs_f64();
            t.views += 1;
            let truth: Vec<(TruthHand, Tips)> = [TruthHand::Left, TruthHand::Right]
                .into_iter()
                .map(|hd| (hd, visible_tips(&f.truth.fingertips, hd, v == 0)))
                .filter(|(_, tips)| tips.len() >= MIN_VISIBLE_TIPS)
                .collect();
            score_view(&mut t, &hands, &truth, gate);
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(t)
}

fn fmt_opt(v: &serde_json::Value, digits: usize) -> String {
    v.as_f64()
        .map_or_else(|| "-".to_string(), |x| format!("{x:.digits$}"))
}

/// Runs `stereotype eval hands`.
pub fn run(a: Args) -> anyhow::Result<()> {
    if !(a.seconds > 0.0 && a.seconds.is_finite()) {
        bail!("--seconds must be positive, got {}", a.seconds);
    }
    let dir = crate::cmd::hands::models_dir(a.models.as_deref())?;
    let variant = if a.lite { Variant::Lite } else { Variant::Full };
    let params = HandParams {
        palm: variant,
        landmark: variant,
        max_hands: 2,
        ..Default::default()
    };
    let names: Vec<String> = if a.scenarios.is_empty() {
        BUILTIN_SCENARIOS.iter().map(|s| (*s).to_string()).collect()
    } else {
        a.scenarios.clone()
    };
    let mut rows = Vec::new();
    let mut all = Tally::default();
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{:<18} {:>6} {:>6} {:>8} {:>6} {:>6} {:>8} {:>8} {:>7} {:>6} {:>8}",
        "scenario",
        "frames",
        "truth",
        "presence",
        "left",
        "right",
        "tip p50",
        "tip p90",
        "handed",
        "extra",
        "ms/view"
    )?;
    for name in &names {
        let t = eval_scenario(name, &a, &dir, &params)?;
        all.add(&t);
        let j = t.json(name);
        write_row(&mut out, &j)?;
        rows.push(j);
    }
    let overall = all.json("overall");
    if names.len() > 1 {
        write_row(&mut out, &overall)?;
    }
    if let Some(path) = &a.json {
        let doc = serde_json::json!({
            "models": if a.lite { "lite" } else { "full" },
            "seconds": a.seconds,
            "views": if a.left_only { "left" } else { "left+right" },
            "min_visible_tips": MIN_VISIBLE_TIPS,
            "match_gate_fraction_of_diagonal": MATCH_GATE_FRACTION,
            "scenarios": rows,
            "overall": overall,
        });
        crate::util::write_json(path, &doc)?;
    }
    Ok(())
}

fn write_row(out: &mut impl Write, j: &serde_json::Value) -> std::io::Result<()> {
    writeln!(
        out,
        "{:<18} {:>6} {:>6} {:>8} {:>6} {:>6} {:>8} {:>8} {:>7} {:>6} {:>8}",
        j["name"].as_str().unwrap_or_default(),
        j["frames"].as_u64().unwrap_or_default(),
        j["truth_hands"].as_u64().unwrap_or_default(),
        fmt_opt(&j["presence"], 3),
        fmt_opt(&j["presence_left_hand"], 2),
        fmt_opt(&j["presence_right_hand"], 2),
        fmt_opt(&j["tip_error_median_px"], 1),
        fmt_opt(&j["tip_error_p90_px"], 1),
        fmt_opt(&j["handedness_agreement"], 2),
        j["extra_detections"].as_u64().unwrap_or_default(),
        fmt_opt(&j["ms_per_view"], 1),
    )
}
