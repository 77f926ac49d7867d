//! Inference of a batch of 10 patches on one core: candle's forward pass and the hand-written
//! fast path ([`FastPressNet`], scalar and AVX2 + FMA kernels), for the fast verifier network
//! (64×64 grey + height, 2× downscale, conv 8/16/32, dense 32) and the original baseline (conv
//! 32/32/64, dense 128, full resolution); and one [`PressVerifier::score`] call on a 640×480
//! rectified pair (patch cut + SGM height window + network). Candle's CPU kernels and SGM's
//! row bands run in rayon's global pool, sized by `RAYON_NUM_THREADS`, which this bench sets to
//! 1 before any work unless the caller set it; the fast path is single-threaded by construction.

use criterion::{Criterion, criterion_group};
use stereotype_learn::{
    ArchSpec, FastIsa, FastPressNet, InputSpec, ModelSpec, Patch, PressNet, PressVerifier,
};
use stereotype_testkit::{slanted_pair, textured_gray};

fn patches(size: usize) -> Vec<Patch> {
    (0..10)
        .map(|i| Patch {
            grey: textured_gray(size, size, i),
            height: textured_gray(size, size, 100 + i),
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("press_net");
    for (name, arch) in [
        ("fast_64px_ds2_8-16-32_batch10", ArchSpec::fast()),
        ("baseline_64px_32-32-64_batch10", ArchSpec::baseline()),
    ] {
        let Ok(net) = PressNet::new(ModelSpec::new(InputSpec::default(), arch), 1) else {
            return;
        };
        let batch = patches(InputSpec::default().patch_size);
        g.bench_function(format!("candle/{name}"), |b| {
            b.iter(|| net.score(std::hint::black_box(&batch)))
        });
        for isa in [FastIsa::Scalar, FastIsa::detect()] {
            let Ok(mut fast) = FastPressNet::from_net_with_isa(&net, isa) else {
                continue;
            };
            let mut out = Vec::with_capacity(10);
            g.bench_function(format!("fast_{isa:?}/{name}"), |b| {
                b.iter(|| fast.score_into(std::hint::black_box(&batch), &mut out))
            });
        }
    }
    g.finish();

    let mut g = c.benchmark_group("press_verifier");
    let (left, right, _) = slanted_pair(640, 480, 40.0, 0.0, 5);
    let Ok(net) = PressNet::new(ModelSpec::new(InputSpec::default(), ArchSpec::fast()), 1) else {
        return;
    };
    let Ok(mut v) = PressVerifier::from_net(&net) else {
        return;
    };
    g.bench_function("score_one_point_640x480", |b| {
        b.iter(|| v.score(left.view(), right.view(), 320.0, 240.0))
    });
    let ten: Vec<(f64, f64)> = (0..10).map(|i| (200.0 + 25.0 * i as f64, 240.0)).collect();
    g.bench_function("score_many_10_points_one_row_640x480", |b| {
        b.iter(|| v.score_many(left.view(), right.view(), &ten))
    });
    g.finish();
}

fn one_core() {
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        // SAFETY: called first thing in `main`, before any other thread exists.
        unsafe { std::env::set_var("RAYON_NUM_THREADS", "1") };
    }
}

criterion_group!(benches, bench);

fn main() {
    one_core();
    benches();
    Criterion::default().configure_from_args().final_summary();
}
