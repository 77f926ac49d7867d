//! `stereotype eval typing`: runs the recogniser on recordings (or reads its key events) and
//! scores them against their ground truth.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Context, bail};
use stereotype_layout::Layout;
use stereotype_typing::KeyEvent;
use stereotype_typing::recognizer::RecognizerParams;
use stereotype_typing::score::{Truth, TypingScore, score};
use stereotype_typing::source::RecordingSource;
use stereotype_typing::text::TextBuilder;

use crate::cmd::type_cmd::{RunOptions, resolve_rig_layout, run_recognizer};

/// Score the typing system on simulated recordings (DESIGN.md §4 metrics).
///
/// Without --events, runs the recogniser on each recording (it reads images, frames.csv,
/// rig.yaml and layout.json, never truth.json) and scores its key events; with --events,
/// scores that file against the single recording given. Presses match true presses within
/// --window-ms (80 ms by default). Prints a table per recording and overall.
///
/// Examples:
///   stereotype eval typing rec1/ rec2/ --json scores.json
///   stereotype eval typing rec/ --events rec-events.jsonl
///   stereotype eval typing rec/ --hands fused
///   stereotype eval typing rec/ --trace traces/   # per frame and finger, ours vs the truth
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Recording folders with truth.json and layout.json.
    #[arg(required = true)]
    recordings: Vec<PathBuf>,
    /// Score these key events (JSON Lines) instead of running the recogniser (one recording).
    #[arg(long)]
    events: Option<PathBuf>,
    /// Matching window between a predicted and a true press (ms).
    #[arg(long, default_value_t = 80.0)]
    window_ms: f64,
    /// Also write the scores as JSON to this file (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
    #[command(flatten)]
    model: crate::cmd::type_cmd::PressModelArgs,
    #[command(flatten)]
    hands: crate::cmd::type_cmd::HandArgs,
    /// Run with the user profile in DIR (`stereotype type --learn DIR`): its thresholds and,
    /// when enabled, its press verifier.
    #[arg(long, value_name = "DIR", conflicts_with = "events")]
    profile: Option<PathBuf>,
    /// Write DIR/NAME.trace.csv (NAME: the recording folder's name): per frame and finger the
    /// height and position the press detector saw next to the truth's (height, visibility in
    /// each view, contact, key), the events of that finger, and the height the pair measured
    /// before the finger's height reference (`measured_height_mm`: where the top of the
    /// silhouette really is), to see why a press was missed or typed. Existing trace files are
    /// not overwritten.
    #[arg(long, value_name = "DIR", conflicts_with = "events")]
    trace: Option<PathBuf>,
}

/// The per-frame trace of one recording (`--trace`): the recogniser's samples beside the
/// truth's fingertips. The truth is read here, by the scorer, never by the recogniser.
struct Trace {
    out: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
    truth_frames: Vec<serde_json::Value>,
}

impl Trace {
    fn create(
        dir: &std::path::Path,
        name: &str,
        truth_path: &std::path::Path,
    ) -> anyhow::Result<Self> {
        // The truth first: a file that cannot be read leaves no empty trace behind.
        let text = std::fs::read_to_string(truth_path)
            .with_context(|| format!("reading {}", truth_path.display()))?;
        let doc: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("parsing {}", truth_path.display()))?;
        let truth_frames = doc["frames"].as_array().cloned().unwrap_or_default();
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join(format!("{name}.trace.csv"));
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
            .with_context(|| {
                format!(
                    "creating {} (an existing trace is not overwritten: remove it or pick \
                     another --trace folder)",
                    path.display()
                )
            })?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(
            out,
            "frame,t_ms,finger,height_mm,u_mm,v_mm,true_height_mm,true_visible_left,\
             true_visible_right,true_contact,true_key,events,measured_height_mm"
        )?;
        Ok(Self {
            out,
            path,
            truth_frames,
        })
    }

    fn frame(
        &mut self,
        rec: &stereotype_typing::recognizer::Recognizer,
        frame: &stereotype_typing::source::StereoFrame,
        events: &[KeyEvent],
    ) -> anyhow::Result<()> {
        let is_this = |f: &&serde_json::Value| {
            f["index"].as_u64().and_then(|i| usize::try_from(i).ok()) == Some(frame.index)
        };
        // Frames are stored in order, one per index; search only when that does not hold.
        let truth = self
            .truth_frames
            .get(frame.index)
            .filter(is_this)
            .or_else(|| self.truth_frames.iter().find(is_this));
        let report = rec.report();
        for (s, &measured) in report.samples.iter().zip(&report.measured_mm) {
            let name = s.finger.to_string();
            let t = truth
                .and_then(|f| f["fingertips"].as_array())
                .and_then(|tips| tips.iter().find(|t| t["finger"] == name.as_str()));
            let num = |v: f64| {
                if v.is_finite() {
                    format!("{v:.2}")
                } else {
                    String::new()
                }
            };
            let field = |k: &str| match t.map(|t| &t[k]) {
                Some(serde_json::Value::String(v)) => v.clone(),
                Some(serde_json::Value::Number(v)) => v.as_f64().map(num).unwrap_or_default(),
                Some(serde_json::Value::Bool(v)) => v.to_string(),
                _ => String::new(),
            };
            let ev: Vec<String> = events
                .iter()
                .filter(|e| e.finger == name)
                .map(|e| format!("{:?} {}", e.kind, e.code).to_lowercase())
                .collect();
            let (h, u, v) = if s.valid {
                (num(s.height_mm), num(s.pos_mm[0]), num(s.pos_mm[1]))
            } else {
                Default::default()
            };
            writeln!(
                self.out,
                "{},{:.1},{name},{h},{u},{v},{},{},{},{},{},{},{}",
                frame.index,
                frame.t_ms(),
                field("height_mm"),
                field("visible_left"),
                field("visible_right"),
                field("contact"),
                field("key"),
                ev.join(";"),
                num(measured),
            )?;
        }
        Ok(())
    }

    fn finish(mut self) -> anyhow::Result<PathBuf> {
        self.out
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))?;
        Ok(self.path)
    }
}

fn read_events(path: &std::path::Path) -> anyhow::Result<Vec<KeyEvent>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut out = Vec::new();
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let e: KeyEvent = serde_json::from_str(line)
            .with_context(|| format!("{}: line {}: not a key event", path.display(), i + 1))?;
        out.push(e);
    }
    Ok(out)
}

/// Prints the metric table: one row per `(name, score, fps)` and, for several, the mean.
pub fn print_table(rows: &[(String, TypingScore, f64)]) {
    println!(
        "{:<20} {:>6} {:>6} {:>6} {:>7} {:>6} {:>8} {:>6} {:>6} {:>7}",
        "recording", "prec", "recall", "F1", "key acc", "CER", "false/100", "lat50", "lat95", "fps"
    );
    let line = |name: &str, s: &TypingScore, fps: f64| {
        println!(
            "{:<20} {:>6.3} {:>6.3} {:>6.3} {:>7.3} {:>6.3} {:>8.2} {:>6.1} {:>6.1} {:>7.1}",
            name,
            s.precision,
            s.recall,
            s.f1,
            s.key_accuracy,
            s.cer,
            s.false_per_100,
            s.latency_median_frames,
            s.latency_p95_frames,
            fps
        );
    };
    for (n, s, fps) in rows {
        line(n, s, *fps);
    }
    if rows.len() > 1 {
        let (m, fps) = mean(rows);
        line("overall (mean)", &m, fps);
    }
}

fn mean(rows: &[(String, TypingScore, f64)]) -> (TypingScore, f64) {
    let k = rows.len().max(1) as f64;
    let avg = |f: fn(&TypingScore) -> f64| rows.iter().map(|r| f(&r.1)).sum::<f64>() / k;
    let s = TypingScore {
        precision: avg(|s| s.precision),
        recall: avg(|s| s.recall),
        f1: avg(|s| s.f1),
        key_accuracy: avg(|s| s.key_accuracy),
        cer: avg(|s| s.cer),
        false_per_100: avg(|s| s.false_per_100),
        latency_median_frames: avg(|s| s.latency_median_frames),
        latency_p95_frames: avg(|s| s.latency_p95_frames),
        predicted: rows.iter().map(|r| r.1.predicted).sum(),
        truth: rows.iter().map(|r| r.1.truth).sum(),
        matched: rows.iter().map(|r| r.1.matched).sum(),
    };
    (s, rows.iter().map(|r| r.2).sum::<f64>() / k)
}

/// Runs `stereotype eval typing`.
pub fn run(a: Args) -> anyhow::Result<()> {
    if !(a.window_ms > 0.0 && a.window_ms.is_finite()) {
        bail!(
            "--window-ms = {}: expected a positive number of milliseconds",
            a.window_ms
        );
    }
    if a.events.is_some() && a.recordings.len() != 1 {
        bail!(
            "--events scores one recording; {} were given",
            a.recordings.len()
        );
    }
    let landmarks = a.hands.landmarks()?;
    let mut rows = Vec::new();
    let mut failed = Vec::new();
    for dir in &a.recordings {
        let truth = Truth::read(dir.join("truth.json"))?;
        let name = crate::util::folder_name(dir);
        let (events, text, fps) = match &a.events {
            Some(path) => {
                let layout = Layout::load(dir.join("layout.json"))
                    .with_context(|| format!("reading the layout of {}", dir.display()))?;
                let events = read_events(path)?;
                let mut text = TextBuilder::default();
                for e in &events {
                    text.apply(e, &layout);
                }
                (events, text.text().to_string(), f64::NAN)
            }
            None => {
                let d = dir.to_string_lossy().into_owned();
                let (rig, layout) = resolve_rig_layout(&d, None, None)?;
                let mut source = RecordingSource::open(dir)?;
                let loaded =
                    crate::cmd::type_cmd::load_profile(a.profile.as_deref(), &a.model, &layout)?;
                let (profile, verifier) = (loaded.profile, loaded.verifier);
                let mut trace = match &a.trace {
                    Some(t) => Some(Trace::create(t, &name, &dir.join("truth.json"))?),
                    None => None,
                };
                let mut hook = |rec: &stereotype_typing::recognizer::Recognizer,
                                f: &stereotype_typing::source::StereoFrame,
                                new: &[KeyEvent]|
                 -> anyhow::Result<()> {
                    match trace.as_mut() {
                        Some(t) => t.frame(rec, f, new),
                        None => Ok(()),
                    }
                };
                let run = run_recognizer(
                    &mut source,
                    RunOptions {
                        rig: &rig,
                        layout,
                        params: RecognizerParams {
                            verifier_threshold: loaded.threshold,
                            thresholds: profile.map(|p| p.press),
                            hands: a.hands.source(),
                            landmarks,
                            ..RecognizerParams::default()
                        },
                        overlay: None,
                        events_out: None,
                        triggers: None,
                        live: false,
                        verifier,
                        max_frames: None,
                        on_frame: Some(&mut hook),
                        hand_models: a.hands.models_dir(),
                    },
                );
                if let Some(t) = trace {
                    let path = t.finish()?;
                    eprintln!("{name}: trace in {}", path.display());
                }
                match run {
                    Ok(o) => {
                        let fps = o.frames as f64 / o.recognizer_s.max(1e-9);
                        (o.events, o.text, fps)
                    }
                    // A recording the recogniser cannot run on scores as typing nothing; the
                    // others are still scored, and the command fails at the end.
                    Err(e) => {
                        eprintln!("{name}: {e:#}");
                        failed.push(name.clone());
                        (Vec::new(), String::new(), f64::NAN)
                    }
                }
            }
        };
        let s = score(&events, &text, &truth, a.window_ms);
        println!("{name}: typed {text:?}");
        println!("{name}: truth {:?}", truth.text);
        rows.push((name, s, fps));
    }
    print_table(&rows);
    if let Some(path) = &a.json {
        let row = |(n, s, fps): &(String, TypingScore, f64)| -> anyhow::Result<serde_json::Value> {
            let mut v = serde_json::to_value(s)?;
            v["name"] = serde_json::json!(n);
            v["fps"] = if fps.is_finite() {
                serde_json::json!(fps)
            } else {
                serde_json::Value::Null
            };
            Ok(v)
        };
        let recs = rows.iter().map(row).collect::<anyhow::Result<Vec<_>>>()?;
        let (m, fps) = mean(&rows);
        let overall = row(&("overall".to_string(), m, fps))?;
        let doc = serde_json::json!({ "recordings": recs, "overall": overall });
        crate::util::write_json(path, &doc)?;
    }
    if !failed.is_empty() {
        bail!(
            "the recogniser failed on {} recording(s): {} (scored as typing nothing)",
            failed.len(),
            failed.join(", ")
        );
    }
    Ok(())
}
