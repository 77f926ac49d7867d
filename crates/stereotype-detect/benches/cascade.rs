//! `detectMultiScale(gray, 1.1, 3)` on the two images and two cascades of the speed
//! target; compare with `tools/opencv_detect_bench.py bench` run back to back on the same
//! machine (docs/bench/2026-12-13-detect.md). Skips when STEREOTYPE_DATA is unset.

use criterion::{Criterion, criterion_group, criterion_main};
use stereotype_detect::cascade::CascadeClassifier;
use stereotype_detect::gray::read_gray_like_opencv;
use stereotype_detect::window::DetectParams;

fn bench(c: &mut Criterion) {
    let Ok(Some(root)) = stereotype_testkit::data_dir("") else {
        return;
    };
    let mut g = c.benchmark_group("detect_multi_scale");
    g.sample_size(10);
    for image in [
        "images/opencv_samples/messi5.jpg",
        "images/skimage/astronaut.png",
    ] {
        let gray = read_gray_like_opencv(root.join(image)).expect("image");
        for cascade in [
            "cascades/haarcascades/haarcascade_frontalface_default.xml",
            "cascades/lbpcascades/lbpcascade_frontalface_improved.xml",
        ] {
            let mut det = CascadeClassifier::load(root.join(cascade))
                .expect("cascade")
                .into_detector();
            let name = format!(
                "{}/{}",
                image.rsplit('/').next().unwrap_or(image),
                cascade.rsplit('/').next().unwrap_or(cascade)
            );
            let p = DetectParams::default();
            g.bench_function(name, |b| {
                b.iter(|| det.detect(&gray.view(), &p).expect("detect"))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
