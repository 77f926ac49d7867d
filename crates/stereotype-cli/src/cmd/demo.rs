//! `stereotype demo`: the whole typing system on a synthetic clip, scored against its truth.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use stereotype_sim::recording::{self, WriteOptions};
use stereotype_sim::{Scenario, Simulator};
use stereotype_typing::recognizer::RecognizerParams;
use stereotype_typing::score::{Truth, score};
use stereotype_typing::source::RecordingSource;

use crate::cmd::eval_typing::print_table;
use crate::cmd::type_cmd::{
    DEFAULT_PRESS_THRESHOLD, RunOptions, builtin_verifier, resolve_rig_layout, run_recognizer,
};

/// Render a synthetic stereo clip of hands typing, run the typing system on it, and score it.
///
/// Renders the scenario (default quickstart: 640x480 at 60 fps, a pangram) into a recording
/// folder, runs the recogniser on it exactly as `stereotype type` would (it never reads
/// truth.json), prints the recovered text above the true text with the DESIGN.md §4 metrics,
/// and writes an overlay preview (keyboard outline, fingertips with height bars, pressed keys).
///
/// Examples:
///   stereotype demo
///   stereotype demo --scenario printed-keyboard --out demo-printed/
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct Args {
    /// A built-in scenario name or a TOML file.
    #[arg(long, default_value = "quickstart")]
    scenario: String,
    /// Folder for the recording, events and overlay (default: a new folder under the system's
    /// temporary directory). An existing non-empty folder needs --force.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Clip length in seconds (default: the scenario's).
    #[arg(long)]
    seconds: Option<f64>,
    /// Write into an existing non-empty --out folder.
    #[arg(long)]
    force: bool,
}

/// Runs `stereotype demo`.
pub fn run(a: Args) -> anyhow::Result<()> {
    let t0 = Instant::now();
    let mut sc = Scenario::resolve(&a.scenario)?;
    if let Some(s) = a.seconds {
        sc.seconds = s;
    }
    sc.validate().context("--seconds")?;
    let out = match &a.out {
        Some(d) => {
            if d.exists() && std::fs::read_dir(d)?.next().is_some() && !a.force {
                bail!(
                    "{} is not empty; pass --force to write into it",
                    d.display()
                );
            }
            d.clone()
        }
        None => std::env::temp_dir().join(format!("stereotype-demo-{}", std::process::id())),
    };
    let rec_dir = out.join("recording");
    std::fs::create_dir_all(&rec_dir).with_context(|| format!("creating {}", rec_dir.display()))?;
    let sim = Simulator::new(&sc, None)?;
    let n = sim.frames;
    let bar = crate::util::progress(n as u64, "rendering");
    recording::write(&sim, &rec_dir, &WriteOptions::default(), &mut |done, _| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    // The recogniser gets a rig calibrated from rendered chessboard pairs, as a user's would be.
    let rig_rms = crate::cmd::simulate::write_calibrated_rig(&sim, &rec_dir)?;
    let t_render = t0.elapsed().as_secs_f64();
    let dir_str = rec_dir.to_string_lossy().into_owned();
    let (rig, layout) = resolve_rig_layout(&dir_str, None, None)?;
    let mut source = RecordingSource::open(&rec_dir)?;
    let overlay_dir = out.join("overlay");
    std::fs::create_dir_all(&overlay_dir)?;
    let events_path = out.join("events.jsonl");
    let mut events_file = std::io::BufWriter::new(
        std::fs::File::create(&events_path)
            .with_context(|| format!("creating {}", events_path.display()))?,
    );
    let every = (n / 8).max(1);
    let o = run_recognizer(
        &mut source,
        RunOptions {
            rig: &rig,
            layout,
            params: RecognizerParams {
                verifier_threshold: DEFAULT_PRESS_THRESHOLD,
                ..RecognizerParams::default()
            },
            overlay: Some((&overlay_dir, every)),
            events_out: Some(&mut events_file),
            triggers: None,
            live: false,
            verifier: Some(builtin_verifier(DEFAULT_PRESS_THRESHOLD)?),
            max_frames: None,
            on_frame: None,
            hand_models: None,
        },
    )?;
    drop(events_file);
    let truth = Truth::read(rec_dir.join("truth.json"))?;
    let s = score(&o.events, &o.text, &truth, 80.0);
    println!("recovered: {:?}", o.text);
    println!("truth:     {:?}", truth.text);
    let fps = o.frames as f64 / o.recognizer_s.max(1e-9);
    print_table(&[(sc.name.clone(), s, fps)]);
    println!(
        "rendered {n} frames and calibrated the rig (stereo RMS {rig_rms:.3} px) in {t_render:.1} s; recogniser {:.1} fps; {:.1} s in total",
        fps,
        t0.elapsed().as_secs_f64()
    );
    println!("recording, events and overlays: {}", out.display());
    if let Some(p) = &o.last_overlay {
        println!("overlay preview: {}", p.display());
    }
    Ok(())
}
