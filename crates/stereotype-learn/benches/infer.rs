//! Inference of a batch of 10 patches with the default network (64×64 grey + height, conv
//! 32/32/64, dense 128), on one core: candle's CPU kernels read `RAYON_NUM_THREADS`, which this
//! bench sets to 1 before any work unless the caller set it.

use criterion::{Criterion, criterion_group};
use stereotype_learn::{ArchSpec, InputSpec, ModelSpec, Patch, PressNet};
use stereotype_testkit::textured_gray;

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
    for (name, input, arch) in [
        (
            "default_64px_batch10",
            InputSpec::default(),
            ArchSpec::default(),
        ),
        (
            "small_32px_16-16-32_batch10",
            InputSpec {
                patch_size: 32,
                ..InputSpec::default()
            },
            ArchSpec {
                conv: [16, 16, 32],
                dense: 64,
                ..ArchSpec::default()
            },
        ),
    ] {
        let size = input.patch_size;
        let Ok(net) = PressNet::new(ModelSpec::new(input, arch), 1) else {
            return;
        };
        let batch = patches(size);
        g.bench_function(name, |b| b.iter(|| net.score(std::hint::black_box(&batch))));
    }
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
