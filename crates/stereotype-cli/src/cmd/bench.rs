//! `stereotype bench …`: timings, one subcommand each.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use stereotype_core::{Image, io};

use crate::cmd::disparity::MatcherArgs;

/// Time an operation.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, clap::Subcommand)]
enum What {
    /// Time a stereo matcher on one pair.
    Stereo(StereoArgs),
    /// Time the typing recogniser on decoded frames.
    Typing(TypingArgs),
}

/// Time BM or SGM on one rectified pair: one warm-up, then `--repeat` timed runs with a
/// matcher object reused (as a video stream would), on a `--threads` rayon pool.
///
/// Examples:
///   stereotype bench stereo --left l.png --right r.png --algo bm --block 15 --ndisp 128 --threads 2
///   stereotype bench stereo --left l.png --right r.png --algo sgm --paths 8 --repeat 20 --json -
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct StereoArgs {
    /// Left image.
    #[arg(long)]
    left: PathBuf,
    /// Right image.
    #[arg(long)]
    right: PathBuf,
    #[command(flatten)]
    matcher: MatcherArgs,
    /// Timed runs.
    #[arg(long, default_value_t = 10)]
    repeat: usize,
    /// Threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Machine-readable result (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Runs `stereotype bench`.
pub fn run(a: Args) -> anyhow::Result<()> {
    match a.what {
        What::Stereo(s) => stereo(s),
        What::Typing(t) => typing(t),
    }
}

/// Time the typing recogniser on frames already decoded into memory, as a live camera would
/// hand them over: registration (the first frame) is timed on its own, then every later
/// frame; `--repeat` passes, each with a fresh recogniser, on a `--threads` rayon pool.
///
/// Without a recording folder, the `--scenario` (default quickstart) is rendered into a
/// temporary folder first (not timed) and removed afterwards.
///
/// Examples:
///   stereotype bench typing --threads 2
///   stereotype bench typing rec/ --repeat 5 --json -
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct TypingArgs {
    /// A recording folder (DESIGN.md §3) with rig.yaml and layout.json.
    recording: Option<PathBuf>,
    /// The scenario rendered when no recording is given.
    #[arg(long, default_value = "quickstart")]
    scenario: String,
    /// Clip length rendered when no recording is given (s).
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
    /// Timed passes over the frames.
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// Threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Machine-readable result (`-` for stdout).
    #[arg(long)]
    json: Option<PathBuf>,
    /// Time the geometry alone, without the built-in press verifier `stereotype type` uses.
    #[arg(long)]
    no_press_model: bool,
}

fn typing(a: TypingArgs) -> anyhow::Result<()> {
    use stereotype_typing::recognizer::{Recognizer, RecognizerParams};
    use stereotype_typing::source::{FrameSource, RecordingSource, StereoFrame};

    let _rendered; // keeps the temporary folder alive until the end
    let dir = match &a.recording {
        Some(d) => d.clone(),
        None => {
            let mut sc = stereotype_sim::Scenario::resolve(&a.scenario)?;
            sc.seconds = a.seconds;
            sc.validate().context("--seconds")?;
            let tmp = tempfile::tempdir().context("creating a temporary folder")?;
            let sim = stereotype_sim::Simulator::new(&sc, None)?;
            let bar = crate::util::progress(sim.frames as u64, "rendering");
            stereotype_sim::recording::write(
                &sim,
                tmp.path(),
                &stereotype_sim::recording::WriteOptions::default(),
                &mut |done, _| bar.set_position(done as u64),
            )?;
            bar.finish_and_clear();
            let d = tmp.path().to_path_buf();
            _rendered = tmp;
            d
        }
    };
    let (rig_path, layout) =
        crate::cmd::type_cmd::resolve_rig_layout(&dir.to_string_lossy(), None, None)?;
    let rig = stereotype_calib::read_rig(&rig_path)
        .with_context(|| format!("reading the rig {}", rig_path.display()))?;
    let mut source = RecordingSource::open(&dir)?;
    let size = source.size();
    let mut frames = Vec::new();
    loop {
        let mut f = StereoFrame::default();
        if !source.next_frame(&mut f)? {
            break;
        }
        frames.push(f);
    }
    if frames.len() < 2 {
        anyhow::bail!(
            "{}: {} frame(s); the benchmark needs at least 2",
            dir.display(),
            frames.len()
        );
    }
    let threads = a.threads.unwrap_or_else(rayon::current_num_threads).max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let runs = a.repeat.max(1);
    let (mut per_frame, mut registration, mut events) = (Vec::new(), Vec::new(), 0);
    pool.install(|| -> anyhow::Result<()> {
        for _ in 0..runs {
            let params = RecognizerParams {
                verifier_threshold: crate::cmd::type_cmd::DEFAULT_PRESS_THRESHOLD,
                ..RecognizerParams::default()
            };
            let mut rec = Recognizer::new(&rig, size, layout.clone(), params)?;
            if !a.no_press_model {
                rec = rec.with_verifier(Box::new(crate::cmd::type_cmd::builtin_verifier(
                    crate::cmd::type_cmd::DEFAULT_PRESS_THRESHOLD,
                )?));
            }
            let s = Instant::now();
            rec.process(&frames[0])?;
            registration.push(s.elapsed().as_secs_f64() * 1e3);
            events = 0;
            for f in &frames[1..] {
                let s = Instant::now();
                events += rec.process(f)?.len();
                per_frame.push(s.elapsed().as_secs_f64() * 1e3);
            }
        }
        Ok(())
    })?;
    per_frame.sort_by(f64::total_cmp);
    registration.sort_by(f64::total_cmp);
    let q = |v: &[f64], p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    let (p50, p90, mean) = (
        q(&per_frame, 0.5),
        q(&per_frame, 0.9),
        per_frame.iter().sum::<f64>() / per_frame.len() as f64,
    );
    let reg = q(&registration, 0.5);
    let fps = 1e3 / mean;
    let verifier = if a.no_press_model { "none" } else { "built-in" };
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "typing {}x{} {} frames x {runs} passes, threads {threads}: per frame median {p50:.2} ms, p90 {p90:.2} ms, mean {mean:.2} ms = {fps:.0} fps; registration {reg:.0} ms; {events} events per pass; verifier {verifier}",
        size.width,
        size.height,
        frames.len(),
    )?;
    if let Some(p) = &a.json {
        let j = serde_json::json!({
            "width": size.width, "height": size.height, "frames": frames.len(), "passes": runs,
            "threads": threads, "frame_median_ms": p50, "frame_p90_ms": p90,
            "frame_mean_ms": mean, "fps": fps, "registration_ms": reg, "events_per_pass": events,
            "verifier": verifier,
        });
        crate::util::write_json(p, &j)?;
    }
    Ok(())
}

fn stereo(a: StereoArgs) -> anyhow::Result<()> {
    let l = io::read_gray8(&a.left).with_context(|| format!("reading {}", a.left.display()))?;
    let r = io::read_gray8(&a.right).with_context(|| format!("reading {}", a.right.display()))?;
    let nd = a.matcher.ndisp_or(64);
    let mut m = a.matcher.build(nd)?;
    let threads = a.threads.unwrap_or_else(rayon::current_num_threads).max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let mut disp = Image::filled(l.width(), l.height(), f32::NAN);
    let runs = a.repeat.max(1);
    let mut times = pool.install(|| -> anyhow::Result<Vec<f64>> {
        m.compute(&l.view(), &r.view(), &mut disp.view_mut())?;
        let mut t = Vec::with_capacity(runs);
        for _ in 0..runs {
            let s = Instant::now();
            m.compute(&l.view(), &r.view(), &mut disp.view_mut())?;
            t.push(s.elapsed().as_secs_f64() * 1e3);
        }
        Ok(t)
    })?;
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let min = times[0];
    let mpix_disp = (l.width() * l.height()) as f64 * f64::from(nd) / 1e6;
    let rate = mpix_disp / (median / 1e3);
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "{} {}x{} ndisp {nd} threads {threads}: median {median:.2} ms, min {min:.2} ms over {runs} runs, {rate:.0} Mpix·disp/s",
        a.matcher.label(),
        l.width(),
        l.height()
    )?;
    if let Some(p) = &a.json {
        let j = serde_json::json!({
            "algo": a.matcher.label(), "width": l.width(), "height": l.height(), "ndisp": nd,
            "median_ms": median, "min_ms": min, "runs": runs, "threads": threads,
            "mpix_disp_per_s": rate,
        });
        crate::util::write_json(p, &j)?;
    }
    Ok(())
}
