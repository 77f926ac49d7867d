//! Stereo frames per second of the renderer: `cargo bench -p stereotype-sim --bench render`.
//! The target (issue 6) is ≥ 10 stereo frames/s at 640×480 with 4 samples per pixel on 2 cores.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use stereotype_sim::{Scenario, Simulator};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("render");
    g.sample_size(10);
    for (name, w, h) in [
        ("quickstart_640x480_4spp", 640, 480),
        ("quickstart_320x240_4spp", 320, 240),
    ] {
        let mut sc = Scenario::builtin("quickstart").unwrap_or_default();
        sc.rig.width = w;
        sc.rig.height = h;
        let Ok(sim) = Simulator::new(&sc, Some(1)) else {
            return;
        };
        g.throughput(Throughput::Elements(1));
        let mut i = 0;
        g.bench_function(name, |b| {
            b.iter(|| {
                i = (i + 7) % sim.frames;
                sim.render(i)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
