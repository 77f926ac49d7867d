//! ORB matching quality on graf1 → graf3 (Mikolajczyk's Graffiti, viewpoint change ≈ 30°)
//! against the ground-truth homography `H1to3p.xml`.
//!
//! Protocol (the issue's): 2000 features per image, brute-force Hamming 2-NN, ratio test 0.8;
//! a match is correct when the ground truth maps the graf1 point within 3 px of the graf3 point.
//! The bar is OpenCV ORB on the same grey images (cvtColor weights) and the same protocol,
//! measured with opencv-python 5.1.0 by `fixtures/orb_graf_opencv.py` and recorded in
//! `golden/orb_graf.json`: 286 ratio matches, 181 correct, share 0.6329. Our share must be at
//! least OpenCV's, and we need at least as many correct matches for the homography to be well
//! conditioned (≥ 100).

use stereotype_features::{Orb, OrbParams, knn_hamming, ratio_test};

fn gt() -> [[f64; 3]; 3] {
    // H1to3p.xml, as published with the dataset.
    [
        [7.6285898e-01, -2.9922929e-01, 2.2567123e+02],
        [3.3443473e-01, 1.0143901e+00, -7.6999973e+01],
        [3.4663091e-04, -1.4364524e-05, 1.0],
    ]
}

#[test]
fn orb_graf1_graf3_ratio_matches_beat_opencv() -> Result<(), Box<dyn std::error::Error>> {
    let Some(dir) = stereotype_testkit::data_dir("images/opencv_samples")? else {
        return Ok(());
    };
    let golden: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(format!(
        "{}/tests/golden/orb_graf.json",
        env!("CARGO_MANIFEST_DIR")
    ))?)?;
    let cv_share = golden["opencv"]["share_correct"]
        .as_f64()
        .ok_or("golden share")?;
    let a = stereotype_core::io::read_gray8(dir.join("graf1.png"))?;
    let b = stereotype_core::io::read_gray8(dir.join("graf3.png"))?;
    let mut orb = Orb::new(OrbParams {
        n_features: 2000,
        ..Default::default()
    })?;
    let (ka, da) = orb.detect_and_compute(&a.view());
    let (kb, db) = orb.detect_and_compute(&b.view());
    let good = ratio_test(&knn_hamming(&da, &db, 2), 0.8);
    let h = gt();
    let correct = good
        .iter()
        .filter(|m| {
            let (x, y) = (f64::from(ka[m.query].x), f64::from(ka[m.query].y));
            let w = h[2][0] * x + h[2][1] * y + h[2][2];
            let u = (h[0][0] * x + h[0][1] * y + h[0][2]) / w;
            let v = (h[1][0] * x + h[1][1] * y + h[1][2]) / w;
            (u - f64::from(kb[m.train].x)).hypot(v - f64::from(kb[m.train].y)) <= 3.0
        })
        .count();
    let share = correct as f64 / good.len() as f64;
    eprintln!(
        "ours: {} / {} keypoints, {} ratio matches, {correct} correct, share {share:.4} (OpenCV {cv_share})",
        ka.len(),
        kb.len(),
        good.len()
    );
    assert!(ka.len() >= 1900 && kb.len() >= 1900);
    assert!(share >= cv_share, "share {share} < OpenCV {cv_share}");
    assert!(correct >= 100, "{correct} correct matches");
    Ok(())
}
