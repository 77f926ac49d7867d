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
    }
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
        let text = serde_json::to_string_pretty(&j)?;
        if p.as_os_str() == "-" {
            writeln!(out, "{text}")?;
        } else {
            std::fs::write(p, text + "\n").with_context(|| format!("writing {}", p.display()))?;
        }
    }
    Ok(())
}
