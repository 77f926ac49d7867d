//! `stereotype eval typing`: scores key events against a recording's ground truth.

use std::path::PathBuf;

use anyhow::{Context, bail};
use stereotype_layout::Layout;
use stereotype_typing::score::{Truth, TypingScore, score};
use stereotype_typing::text::TextBuilder;
use stereotype_typing::{EventKind, KeyEvent};

/// Score key events (JSON Lines, DESIGN.md §3) against a simulated recording's truth.json.
///
/// Presses match true presses within --window-ms (80 ms by default); the text is rebuilt from
/// the events with the recording's layout.json (Shift, Caps Lock, Backspace). Prints precision,
/// recall, F1, key accuracy, character error rate, false presses per 100 keys and latency.
///
/// Examples:
///   stereotype eval typing rec/ --events rec-events.jsonl
///   stereotype eval typing rec/ --events ev.jsonl --json score.json
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// Recording folder with truth.json and layout.json.
    recording: PathBuf,
    /// Key events to score (JSON Lines).
    #[arg(long)]
    events: PathBuf,
    /// Matching window between a predicted and a true press (ms).
    #[arg(long, default_value_t = 80.0)]
    window_ms: f64,
    /// Also write the scores as JSON to this file (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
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

/// Runs `stereotype eval typing`.
pub fn run(a: Args) -> anyhow::Result<()> {
    if !(a.window_ms > 0.0 && a.window_ms.is_finite()) {
        bail!(
            "--window-ms = {}: expected a positive number of milliseconds",
            a.window_ms
        );
    }
    let truth = Truth::read(a.recording.join("truth.json"))?;
    let layout = Layout::load(a.recording.join("layout.json"))
        .with_context(|| format!("reading the layout of {}", a.recording.display()))?;
    let events = read_events(&a.events)?;
    let mut text = TextBuilder::default();
    for e in &events {
        text.apply(e, &layout);
    }
    let s: TypingScore = score(&events, text.text(), &truth, a.window_ms);
    let presses = events.iter().filter(|e| e.kind == EventKind::Press).count();
    println!(
        "{}: {} presses scored against {} true presses",
        a.recording.display(),
        presses,
        s.truth
    );
    println!(
        "precision {:.4}  recall {:.4}  F1 {:.4}  key accuracy {:.4}  CER {:.4}  false/100 {:.2}  latency median {} p95 {} frames",
        s.precision,
        s.recall,
        s.f1,
        s.key_accuracy,
        s.cer,
        s.false_per_100,
        s.latency_median_frames,
        s.latency_p95_frames
    );
    println!("typed: {:?}", text.text());
    println!("truth: {:?}", truth.text);
    if let Some(path) = &a.json {
        let name = a
            .recording
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let mut row = serde_json::to_value(&s)?;
        row["name"] = serde_json::json!(name);
        let doc = serde_json::json!({ "recordings": [row.clone()], "overall": row });
        let text = serde_json::to_string_pretty(&doc)?;
        if path.as_os_str() == "-" {
            println!("{text}");
        } else {
            std::fs::write(path, text + "\n")
                .with_context(|| format!("writing {}", path.display()))?;
        }
    }
    Ok(())
}
