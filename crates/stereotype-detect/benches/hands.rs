//! MediaPipe hand models on our TFLite interpreter, one call each, one thread (the interpreter
//! never spawns threads). Needs the model files (`scripts/fetch-models.sh`); without them the
//! bench prints one line and measures nothing. The input is a seeded textured image (the
//! networks' cost does not depend on the content). Recorded runs: `docs/bench/2026-12-13-hands.md`.
//!
//! With `HANDS_PROFILE=SECONDS` set, the criterion benches are replaced by a profile: per
//! model, the minimum and median wall time of `Model::run` over SECONDS of calls (and on Linux
//! the thread's mean CPU time per call, what to compare on a loaded machine), then the per-operator
//! minima of `Model::run_profiled` summed by operator kind and the slowest operators
//! (`HANDS_PROFILE_TOP=N` of them; `HANDS_PROFILE_MODEL=palm_detection_lite` picks models by
//! name; `HANDS_PROFILE_LIST=1` also lists the plan in execution order).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use stereotype_detect::hands::models;
use stereotype_detect::tflite::Model;

const MODELS: [(&str, usize); 4] = [
    (models::LANDMARK_LITE, 224),
    (models::LANDMARK_FULL, 224),
    (models::PALM_LITE, 192),
    (models::PALM_FULL, 192),
];

fn profile(dir: &std::path::Path, seconds: f64) {
    let only = std::env::var("HANDS_PROFILE_MODEL").ok();
    let top: usize = std::env::var("HANDS_PROFILE_TOP")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(12);
    for (name, side) in MODELS {
        if only.as_deref().is_some_and(|o| !name.contains(o)) {
            continue;
        }
        let Ok(mut m) = Model::load(dir.join(name)) else {
            println!("skipped: {name} does not load");
            continue;
        };
        let img = stereotype_testkit::textured_rgb(side, side, 7);
        let input = models::rgb_to_tensor(&img.view());
        for _ in 0..3 {
            let _ = m.run(&[&input]);
        }
        let mut times = Vec::new();
        let end = Instant::now() + Duration::from_secs_f64(seconds);
        let cpu0 = thread_cpu_ms();
        while Instant::now() < end {
            let t0 = Instant::now();
            let _ = m.run(&[&input]);
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let cpu_text = match (cpu0, thread_cpu_ms()) {
            (Some(c0), Some(c1)) => format!("  cpu mean {:7.2} ms", (c1 - c0) / times.len() as f64),
            _ => String::new(),
        };
        times.sort_by(f64::total_cmp);
        println!(
            "{name:28} min {:7.2} ms  median {:7.2} ms{cpu_text}  ({} calls)",
            times[0],
            times[times.len() / 2],
            times.len()
        );
        let summaries = m.operator_summaries();
        if std::env::var_os("HANDS_PROFILE_LIST").is_some() {
            for (i, s) in summaries.iter().enumerate() {
                println!("    {i:3} {s}");
            }
        }
        let mut best = vec![Duration::MAX; summaries.len()];
        for _ in 0..(times.len() / 2).clamp(5, 40) {
            if let Ok(t) = m.run_profiled(&[&input]) {
                for (b, (_, d)) in best.iter_mut().zip(t) {
                    *b = (*b).min(d);
                }
            }
        }
        let mut by_kind: BTreeMap<String, (f64, usize)> = BTreeMap::new();
        for (s, b) in summaries.iter().zip(&best) {
            let kind = s.split(' ').next().unwrap_or("").to_string();
            let e = by_kind.entry(kind).or_default();
            e.0 += b.as_secs_f64() * 1e3;
            e.1 += 1;
        }
        let total: f64 = by_kind.values().map(|v| v.0).sum();
        println!("  sum of per-op minima {total:.2} ms");
        for (k, (ms, n)) in &by_kind {
            println!("    {k:16} {ms:7.2} ms  ({n} ops)");
        }
        let mut order: Vec<usize> = (0..best.len()).collect();
        order.sort_by(|&a, &b| best[b].cmp(&best[a]));
        for &i in order.iter().take(top) {
            println!(
                "    #{i:3} {:7.3} ms  {}",
                best[i].as_secs_f64() * 1e3,
                summaries[i]
            );
        }
    }
}

/// Time this thread has spent on a CPU (ms), from Linux's `/proc/thread-self/schedstat`;
/// unlike wall time it does not grow while other processes hold the cores, so on a loaded
/// machine its mean over many calls is the steadier figure (it may be charged in scheduler
/// ticks, hence a mean, not per-call minima; cache sharing still shows). `None` elsewhere.
fn thread_cpu_ms() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-6)
}

fn bench(c: &mut Criterion) {
    let dir = models::default_dir();
    if !models::missing(&dir).is_empty() {
        println!(
            "skipped: hand models not in {} ({})",
            dir.display(),
            models::FETCH_HINT
        );
        return;
    }
    if let Some(secs) = std::env::var("HANDS_PROFILE")
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
    {
        profile(&dir, secs);
        return;
    }
    let mut g = c.benchmark_group("hands");
    for (name, side) in MODELS {
        let Ok(mut m) = Model::load(dir.join(name)) else {
            println!("skipped: {name} does not load");
            continue;
        };
        let img = stereotype_testkit::textured_rgb(side, side, 7);
        let input = models::rgb_to_tensor(&img.view());
        g.bench_function(name.trim_end_matches(".tflite"), |b| {
            b.iter(|| m.run(&[&input]).map(|()| m.output(0).map(|o| o[0])))
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
