//! Parity with OpenCV's `CascadeClassifier::detectMultiScale` on the recorded outputs in
//! `cascades/reference_detections.json` (OpenCV 4.14, `scaleFactor = 1.1`, `minNeighbors = 3`,
//! grey from `cv2.imread(…, IMREAD_GRAYSCALE)`).
//!
//! Targets (issue 9): on every image/cascade pair at least 95 % of OpenCV's boxes are matched
//! by one of ours with IoU ≥ 0.9 and vice versa; on the LFW subset the face and non-face
//! counts are within 2 of OpenCV's. The pipeline reproduces OpenCV's arithmetic (resize,
//! integrals, normaliser, thresholds), so boxes usually agree exactly; the tolerance covers
//! grey-level differences of JPEG decoders (libjpeg's luma plane versus our decode).
//! `raw_hits_match_recorded_opencv` pins the ungrouped hits exactly on PNG images.

use std::path::Path;

use stereotype_core::Image;
use stereotype_core::{Rect, Size};
use stereotype_detect::cascade::CascadeClassifier;
use stereotype_detect::gray::read_gray_like_opencv;
use stereotype_detect::resize::resize_linear;
use stereotype_detect::window::{DetectParams, Detection, Grouping, iou};

type TestResult = Result<(), Box<dyn std::error::Error>>;

fn rect(v: &serde_json::Value) -> Rect {
    let a: Vec<usize> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap() as usize)
        .collect();
    Rect::new(a[0], a[1], a[2], a[3])
}

fn matched_fraction(a: &[Rect], b: &[Rect]) -> f64 {
    if a.is_empty() {
        return 1.0;
    }
    let m = a
        .iter()
        .filter(|r| b.iter().any(|s| iou(r, s) >= 0.9))
        .count();
    m as f64 / a.len() as f64
}

#[test]
fn reference_detections_match_opencv() -> TestResult {
    let Some(root) = stereotype_testkit::data_dir("")? else {
        return Ok(());
    };
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
        root.join("cascades/reference_detections.json"),
    )?)?;
    let mut failures = Vec::new();
    let mut report = String::new();
    for r in json["results"].as_array().unwrap() {
        let image = r["image"].as_str().unwrap();
        let cascade = r["cascade"].as_str().unwrap();
        let want: Vec<Rect> = r["detections_xywh"]
            .as_array()
            .unwrap()
            .iter()
            .map(rect)
            .collect();
        let gray = read_gray_like_opencv(root.join(image))?;
        let mut det = CascadeClassifier::load(root.join(cascade))?.into_detector();
        let got: Vec<Rect> = det.detect_multi_scale(&gray.view(), &DetectParams::default())?;
        let (fa, fb) = (matched_fraction(&want, &got), matched_fraction(&got, &want));
        report += &format!(
            "{} / {}: opencv {want:?} ours {got:?} ({fa:.2}, {fb:.2})\n",
            Path::new(image).file_name().unwrap().to_string_lossy(),
            Path::new(cascade).file_name().unwrap().to_string_lossy()
        );
        if fa < 0.95 || fb < 0.95 {
            failures.push(format!("{image} {cascade}"));
        }
    }
    eprintln!("{report}");
    assert!(
        failures.is_empty(),
        "parity failed on {failures:?}\n{report}"
    );
    Ok(())
}

/// Minimal `.npy` reader for a little-endian float64 C-order array.
fn read_npy_f64(path: &Path) -> Result<(Vec<usize>, Vec<f64>), Box<dyn std::error::Error>> {
    let bytes = std::fs::read(path)?;
    if bytes.len() < 10 || &bytes[..6] != b"\x93NUMPY" {
        return Err("not an .npy file".into());
    }
    let (hlen, hstart) = if bytes[6] == 1 {
        (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10)
    } else {
        (
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
            12,
        )
    };
    let header = std::str::from_utf8(&bytes[hstart..hstart + hlen])?;
    if !header.contains("'descr': '<f8'") || header.contains("'fortran_order': True") {
        return Err(format!("unsupported npy header {header}").into());
    }
    let shape_txt = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .ok_or("no shape")?;
    let shape: Vec<usize> = shape_txt
        .split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| s.trim().parse())
        .collect::<Result<_, _>>()?;
    let data: Vec<f64> = bytes[hstart + hlen..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    if data.len() != shape.iter().product::<usize>() {
        return Err("npy data length does not match its shape".into());
    }
    Ok((shape, data))
}

#[test]
fn lfw_subset_counts_match_opencv() -> TestResult {
    let Some(root) = stereotype_testkit::data_dir("")? else {
        return Ok(());
    };
    let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(
        root.join("cascades/reference_detections.json"),
    )?)?;
    let want_faces = json["lfw_subset"]["faces_detected"].as_u64().unwrap() as i64;
    let want_non = json["lfw_subset"]["nonfaces_detected"].as_u64().unwrap() as i64;
    let (shape, data) = read_npy_f64(&root.join("images/skimage/lfw_subset.npy"))?;
    assert_eq!(shape, vec![200, 25, 25]);
    let cascade = CascadeClassifier::load(
        root.join("cascades/haarcascades/haarcascade_frontalface_default.xml"),
    )?;
    let mut det = cascade.into_detector();
    let params = DetectParams {
        min_size: Some(Size::new(40, 40)),
        ..Default::default()
    };
    let mut found = [0i64; 2];
    for (i, crop) in data.chunks_exact(25 * 25).enumerate() {
        // x·255 rounded (numpy rounds half to even), then 100 × 100 INTER_LINEAR.
        let img = Image::<u8>::from_fn(25, 25, |x, y| {
            (crop[y * 25 + x] * 255.0)
                .round_ties_even()
                .clamp(0.0, 255.0) as u8
        });
        let big = resize_linear(&img.view(), 100, 100);
        let hits: Vec<Detection> = det.detect(&big.view(), &params)?;
        if !hits.is_empty() {
            found[i / 100] += 1;
        }
    }
    eprintln!(
        "LFW: faces {} (OpenCV {want_faces}), non-faces {} (OpenCV {want_non})",
        found[0], found[1]
    );
    assert!((found[0] - want_faces).abs() <= 2);
    assert!((found[1] - want_non).abs() <= 2);
    Ok(())
}

#[test]
fn raw_hits_are_identical_for_one_and_two_threads() -> TestResult {
    let Some(root) = stereotype_testkit::data_dir("")? else {
        return Ok(());
    };
    let gray = read_gray_like_opencv(root.join("images/skimage/astronaut.png"))?;
    let run = |threads: usize| -> Result<Vec<Detection>, String> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| e.to_string())?;
        let cascade = CascadeClassifier::load(
            root.join("cascades/haarcascades/haarcascade_frontalface_default.xml"),
        )
        .map_err(|e| e.to_string())?;
        let mut det = cascade.into_detector();
        let p = DetectParams {
            grouping: Grouping::None,
            ..Default::default()
        };
        pool.install(|| det.detect(&gray.view(), &p))
            .map_err(|e| e.to_string())
    };
    let one = run(1)?;
    let two = run(2)?;
    assert!(one.len() > 10, "expected many raw hits, got {}", one.len());
    assert_eq!(one, two);
    Ok(())
}

/// Raw window hits (`minNeighbors = 0`) of OpenCV 4.14, recorded with
/// `tools/opencv_detect_bench.py detect IMAGE CASCADE --neighbors 0` as the hit count and the
/// sums of x, y, w, h. These pairs cover what the reference file does not: tilted features with
/// trees, the old Haar format, LBP trees, and a cascade with 1 500 hits. Any differing hit
/// changes a sum, so the comparison is exact.
const RAW_HITS: &[(&str, &str, usize, [usize; 4])] = &[
    (
        "images/skimage/astronaut.png",
        "cascades/haarcascades/haarcascade_eye_tree_eyeglasses.xml",
        51,
        [10842, 4547, 1304, 1304],
    ),
    (
        "images/opencv_samples/basketball1.png",
        "cascades/haarcascades/haarcascade_license_plate_rus_16stages.xml",
        1,
        [483, 444, 125, 31],
    ),
    (
        "images/skimage/chelsea.png",
        "cascades/lbpcascades/lbpcascade_frontalcatface.xml",
        5,
        [836, 472, 199, 199],
    ),
    (
        "images/opencv_samples/basketball1.png",
        "cascades/haarcascades/haarcascade_fullbody.xml",
        3,
        [198, 481, 247, 495],
    ),
    (
        "images/skimage/astronaut.png",
        "cascades/haarcascades/haarcascade_lefteye_2splits.xml",
        63,
        [13381, 6431, 1887, 1887],
    ),
    (
        "images/skimage/astronaut.png",
        "cascades/haarcascades/haarcascade_smile.xml",
        1502,
        [246764, 360716, 136437, 68189],
    ),
];

#[test]
fn raw_hits_match_recorded_opencv() -> TestResult {
    let Some(root) = stereotype_testkit::data_dir("")? else {
        return Ok(());
    };
    let p = DetectParams {
        grouping: Grouping::OpenCv {
            min_neighbors: 0,
            eps: 0.2,
        },
        ..Default::default()
    };
    for &(image, cascade, n, sums) in RAW_HITS {
        let gray = read_gray_like_opencv(root.join(image))?;
        let mut det = CascadeClassifier::load(root.join(cascade))?.into_detector();
        let hits = det.detect_multi_scale(&gray.view(), &p)?;
        let mut s = [0usize; 4];
        for r in &hits {
            s[0] += r.x;
            s[1] += r.y;
            s[2] += r.width;
            s[3] += r.height;
        }
        assert_eq!((hits.len(), s), (n, sums), "{image} {cascade}");
    }
    Ok(())
}
