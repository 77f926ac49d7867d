//! Criterion benches: FAST (scalar vs AVX2 + bands), ORB detect+compute (500 / 2000), Hamming
//! 2-NN 2000 × 2000. Input: graf1.png from `$STEREOTYPE_DATA` (resized views of it for FAST
//! sizes) when set, else a seeded texture. Compare with `tools/opencv_features_bench.py`.

use criterion::{Criterion, criterion_group, criterion_main};
use stereotype_core::Image;
use stereotype_features::{FastDetector, FastKernel, FastParams, Orb, OrbParams, knn_hamming};

fn photo() -> Option<Image<u8>> {
    let d = std::env::var("STEREOTYPE_DATA").ok()?;
    stereotype_core::io::read_gray8(format!("{d}/images/opencv_samples/graf1.png")).ok()
}

/// A `w × h` image: the photo tiled (so the texture is real), else seeded texture.
fn input(w: usize, h: usize) -> Image<u8> {
    match photo() {
        Some(p) => Image::from_fn(w, h, |x, y| {
            *p.get(x % p.width(), y % p.height()).unwrap_or(&0)
        }),
        None => stereotype_testkit::textured_gray(w, h, 11),
    }
}

fn bench_fast(c: &mut Criterion) {
    let mut g = c.benchmark_group("fast_t20");
    for (w, h) in [(640, 480), (1920, 1080)] {
        let img = input(w, h);
        for kernel in [FastKernel::Scalar, FastKernel::Auto] {
            let mut det = FastDetector::new(FastParams {
                threshold: 20,
                nonmax: true,
            })
            .expect("params");
            det.set_kernel(kernel);
            g.bench_function(format!("{w}x{h}/{kernel:?}"), |b| {
                b.iter(|| det.detect(&img.view()).len())
            });
        }
    }
    g.finish();
}

fn bench_orb(c: &mut Criterion) {
    let img = input(640, 480);
    let mut g = c.benchmark_group("orb_640x480");
    for n in [500, 2000] {
        let mut orb = Orb::new(OrbParams {
            n_features: n,
            ..Default::default()
        })
        .expect("params");
        g.bench_function(format!("{n}"), |b| {
            b.iter(|| orb.detect_and_compute(&img.view()).0.len())
        });
    }
    g.finish();
}

fn bench_knn(c: &mut Criterion) {
    let img = input(1280, 960);
    let mut orb = Orb::new(OrbParams {
        n_features: 2000,
        ..Default::default()
    })
    .expect("params");
    let (_, d) = orb.detect_and_compute(&img.view());
    let q: Vec<_> = d.iter().copied().cycle().take(2000).collect();
    let t: Vec<_> = d.iter().rev().copied().cycle().take(2000).collect();
    c.bench_function("hamming_knn2_2000x2000", |b| {
        b.iter(|| knn_hamming(&q, &t, 2).len())
    });
}

criterion_group!(benches, bench_fast, bench_orb, bench_knn);
criterion_main!(benches);
