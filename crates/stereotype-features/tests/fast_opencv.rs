//! FAST-9 against `cv2.FastFeatureDetector` (threshold 20, NMS, TYPE_9_16) on the shared photos.
//!
//! The fixtures (`fixtures/fast_t20/*.txt`, made by `fixtures/make_fast_fixtures.py` with
//! opencv-python 5.1.0) hold OpenCV's keypoints and scores. The bar: at least 99 % of
//! OpenCV's keypoints are ours and at least 99 % of ours are OpenCV's, per image. PNGs decode to
//! the same grey values in both libraries, so the natively grey ones must match exactly; colour
//! images go through `gray_from_rgb` (OpenCV's `cvtColor` weights) and JPEG decoders may differ
//! by an LSB here and there, which is what the 1 % allows. On the PNGs at least 99 % of the common
//! keypoints must have OpenCV's score exactly (JPEG decode differences move scores by a few).

use std::collections::HashMap;

use stereotype_features::{FastDetector, FastKernel, FastParams};

fn load_fixture(name: &str) -> HashMap<(u32, u32), u32> {
    let path = format!(
        "{}/tests/fixtures/fast_t20/{name}.txt",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut m = HashMap::new();
    for line in text.lines().filter(|l| !l.starts_with('#')) {
        let mut it = line.split_whitespace();
        let y: u32 = it.next().and_then(|s| s.parse().ok()).expect("row");
        for tok in it {
            let (x, s) = tok.split_once(':').expect("x:score");
            m.insert((x.parse().expect("x"), y), s.parse().expect("score"));
        }
    }
    m
}

#[test]
fn fast_matches_opencv_on_shared_photos() -> Result<(), Box<dyn std::error::Error>> {
    let Some(dir) = stereotype_testkit::data_dir("images/opencv_samples")? else {
        return Ok(());
    };
    let names = [
        "basketball1.png",
        "basketball2.png",
        "box.png",
        "box_in_scene.png",
        "graf1.png",
        "graf3.png",
        "left.jpg",
        "leuvenA.jpg",
        "leuvenB.jpg",
        "messi5.jpg",
        "right.jpg",
    ];
    for name in names {
        let img = stereotype_core::io::read_gray8(dir.join(name))?;
        let cv = load_fixture(name);
        let mut by_kernel = Vec::new();
        for kernel in [FastKernel::Scalar, FastKernel::Auto] {
            let mut fast = FastDetector::new(FastParams {
                threshold: 20,
                nonmax: true,
            })?;
            fast.set_kernel(kernel);
            let ours = fast.detect(&img.view());
            by_kernel.push(ours.clone());
            let mut common = 0usize;
            let mut same_score = 0usize;
            for k in &ours {
                if let Some(&s) = cv.get(&(k.x as u32, k.y as u32)) {
                    common += 1;
                    same_score += usize::from(s as f32 == k.response);
                }
            }
            let recall = common as f64 / cv.len() as f64;
            let precision = common as f64 / ours.len() as f64;
            eprintln!(
                "{name} {kernel:?}: opencv {} ours {} common {common} recall {recall:.4} precision {precision:.4}",
                cv.len(),
                ours.len()
            );
            assert!(
                recall >= 0.99 && precision >= 0.99,
                "{name}: {recall} {precision}"
            );
            assert!(
                name.ends_with(".jpg") || same_score as f64 >= 0.99 * common as f64,
                "{name}: {same_score}/{common} scores equal"
            );
            // Natively grey PNGs decode identically in both libraries: exact match.
            if [
                "basketball1.png",
                "basketball2.png",
                "box.png",
                "box_in_scene.png",
            ]
            .contains(&name)
            {
                assert_eq!(
                    (common, ours.len()),
                    (cv.len(), cv.len()),
                    "{name}: PNG must match exactly"
                );
            }
        }
        // The AVX2 path (where the CPU has it) is bit-identical to the scalar reference.
        assert_eq!(
            by_kernel[0], by_kernel[1],
            "{name}: Auto differs from Scalar"
        );
    }
    Ok(())
}

/// The detector gives the same keypoints on 1 and 2 threads (fixed row bands).
#[test]
fn fast_is_thread_count_independent() -> Result<(), Box<dyn std::error::Error>> {
    let img = stereotype_testkit::textured_gray(333, 211, 7);
    let run = |threads| -> Result<_, Box<dyn std::error::Error>> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let mut fast = FastDetector::new(FastParams {
            threshold: 8,
            nonmax: true,
        })?;
        Ok(pool.install(|| fast.detect(&img.view())))
    };
    let a = run(1)?;
    assert!(!a.is_empty());
    assert_eq!(a, run(2)?);
    Ok(())
}
