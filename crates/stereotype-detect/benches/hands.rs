//! MediaPipe hand models on our TFLite interpreter, one call each, one thread (the interpreter
//! never spawns threads). Needs the model files (`scripts/fetch-models.sh`); without them the
//! bench prints one line and measures nothing. The input is a seeded textured image (the
//! networks' cost does not depend on the content). Recorded runs: `docs/bench/2026-12-13-hands.md`.

use criterion::{Criterion, criterion_group, criterion_main};
use stereotype_detect::hands::models;
use stereotype_detect::tflite::Model;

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
    let mut g = c.benchmark_group("hands");
    for (name, side) in [
        (models::LANDMARK_LITE, 224),
        (models::LANDMARK_FULL, 224),
        (models::PALM_LITE, 192),
        (models::PALM_FULL, 192),
    ] {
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
