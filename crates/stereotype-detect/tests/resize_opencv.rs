//! Bit-exactness of the pyramid resize against OpenCV 4.14: FNV-1a 64 checksums of
//! `cv2.resize(img, (w, h), interpolation=…)` on a synthetic image, recorded with
//! `tools/opencv_detect_bench.py resize-reference`. Any differing pixel changes the checksum,
//! so the tolerance is zero.

use stereotype_core::Image;
use stereotype_detect::resize::{resize_linear, resize_linear_exact};

/// `v(x, y) = (7x² + 13y² + 3xy + 31x) mod 251`, the script's `synthetic()`.
fn synthetic() -> Image<u8> {
    Image::from_fn(160, 100, |x, y| {
        let (x, y) = (x as u64, y as u64);
        ((x * x * 7 + y * y * 13 + x * y * 3 + x * 31) % 251) as u8
    })
}

fn fnv1a64(img: &Image<u8>) -> u64 {
    let mut h = 0xCBF2_9CE4_8422_2325u64;
    for row in img.rows() {
        for &b in row {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01B3);
        }
    }
    h
}

const LINEAR: &[(usize, usize, u64)] = &[
    (97, 61, 2269663312223752843),
    (64, 40, 16953911981904811328),
    (45, 29, 1905140812213614785),
    (200, 150, 3643075112056980887),
    (131, 83, 4525256169375901172),
    (23, 17, 14020384317064646026),
    (160, 100, 17394133136207723961),
    (300, 7, 10258583415904520998),
];

const LINEAR_EXACT: &[(usize, usize, u64)] = &[
    (97, 61, 3066349128163502846),
    (64, 40, 12039264972109462960),
    (45, 29, 10325484003611522315),
    (200, 150, 15508891391835204395),
    (131, 83, 16653804096779530201),
    (23, 17, 16471305927834871490),
    (160, 100, 17394133136207723961),
    (300, 7, 9307185996491669293),
];

#[test]
fn inter_linear_matches_opencv_bit_for_bit() {
    let img = synthetic();
    for &(w, h, want) in LINEAR {
        assert_eq!(fnv1a64(&resize_linear(&img.view(), w, h)), want, "{w}x{h}");
    }
}

#[test]
fn inter_linear_exact_matches_opencv_bit_for_bit() {
    let img = synthetic();
    for &(w, h, want) in LINEAR_EXACT {
        assert_eq!(
            fnv1a64(&resize_linear_exact(&img.view(), w, h)),
            want,
            "{w}x{h}"
        );
    }
}
