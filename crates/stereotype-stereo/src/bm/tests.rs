//! Block matching against exact ground truth (`testkit::slanted_pair`: a textured plane with
//! disparity `a + b·x`, known to float precision) and against validation rules.
//!
//! Tolerances: on a textured fronto-parallel-ish plane SAD matching is unbiased up to the
//! window's slant; with parabola sub-pixel the median error is far below 0.25 px and nearly all
//! valid pixels are within 1 px (a wrong match would be off by several px).
use super::*;
use stereotype_testkit::slanted_pair;

fn run(p: BlockMatchParams, l: &Image<u8>, r: &Image<u8>) -> Image<f32> {
    BlockMatcher::new(p)
        .unwrap()
        .compute_alloc(&l.view(), &r.view())
        .unwrap()
}

pub(crate) fn errors(d: &Image<f32>, gt: &Image<f32>) -> (usize, usize, f32) {
    let mut errs = Vec::new();
    let mut within1 = 0;
    for y in 0..d.height() {
        for x in 0..d.width() {
            let v = *d.get(x, y).unwrap();
            if v.is_finite() {
                let e = (v - gt.get(x, y).unwrap()).abs();
                within1 += usize::from(e <= 1.0);
                errs.push(e);
            }
        }
    }
    errs.sort_by(f32::total_cmp);
    let med = errs.get(errs.len() / 2).copied().unwrap_or(f32::INFINITY);
    (errs.len(), within1, med)
}

#[test]
fn slanted_plane_is_recovered() {
    let (l, r, gt) = slanted_pair(160, 96, 12.0, 0.05, 11);
    let d = run(
        BlockMatchParams {
            num_disparities: 32,
            block_size: 9,
            ..Default::default()
        },
        &l,
        &r,
    );
    let (n, ok, med) = errors(&d, &gt);
    // Valid region: x in [31 + 4, 160 − 4), y in [4, 92): 121 × 88 pixels.
    assert!(n > 121 * 88 * 9 / 10, "density {n}");
    assert!(ok as f64 >= 0.99 * n as f64, "{ok} of {n} within 1 px");
    assert!(med < 0.25, "median error {med}");
    // Outside the valid region nothing is output.
    assert!(d.get(10, 50).unwrap().is_nan());
    assert!(d.get(100, 1).unwrap().is_nan());
}

#[test]
fn isa_levels_and_thread_counts_agree() {
    let (l, r, _) = slanted_pair(200, 150, 20.0, 0.03, 5);
    for pf in [Prefilter::XSobel, Prefilter::NormalizedResponse { size: 9 }] {
        let p = BlockMatchParams {
            num_disparities: 48,
            block_size: 11,
            prefilter: pf,
            lr_max_diff: Some(1),
            speckle_window_size: 20,
            speckle_range_px: 1.0,
            ..Default::default()
        };
        let what = format!("{pf:?}");
        assert_isas_agree(p, &l, &r, &what);
        assert_threads_agree(p, &l, &r, &what);
    }
}

/// The default matcher in a 1- and a 2-thread pool, bit for bit.
fn assert_threads_agree(p: BlockMatchParams, l: &Image<u8>, r: &Image<u8>, what: &str) {
    let [one, two] = [1, 2].map(|threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run(p, l, r))
    });
    assert_eq!(bits(&one), bits(&two), "{what}: threads");
}

#[test]
fn large_window_uses_32_bit_lanes_and_still_matches() {
    let (l, r, gt) = slanted_pair(200, 120, 10.0, 0.0, 2);
    // 31² · 62 > 65535: the u32 path.
    let d = run(
        BlockMatchParams {
            num_disparities: 16,
            block_size: 31,
            texture_threshold: 0,
            ..Default::default()
        },
        &l,
        &r,
    );
    let (n, ok, _) = errors(&d, &gt);
    assert!(n > 1000 && ok as f64 >= 0.99 * n as f64, "{ok}/{n}");
}

pub(crate) fn bits(d: &Image<f32>) -> Vec<u32> {
    d.rows().flatten().map(|v| v.to_bits()).collect()
}

#[test]
fn bad_parameters_are_named() {
    let e = |p: BlockMatchParams| p.validate().unwrap_err().to_string();
    assert!(
        e(BlockMatchParams {
            block_size: 8,
            ..Default::default()
        })
        .contains("block_size = 8")
    );
    assert!(
        e(BlockMatchParams {
            block_size: 3,
            ..Default::default()
        })
        .contains("5..=255")
    );
    assert!(
        e(BlockMatchParams {
            num_disparities: 20,
            ..Default::default()
        })
        .contains("num_disparities")
    );
    assert!(
        e(BlockMatchParams {
            prefilter_cap: 0,
            ..Default::default()
        })
        .contains("prefilter_cap")
    );
    let (l, r, _) = slanted_pair(60, 40, 5.0, 0.0, 1);
    let mut bm = BlockMatcher::new(BlockMatchParams {
        num_disparities: 64,
        ..Default::default()
    })
    .unwrap();
    let err = bm.compute_alloc(&l.view(), &r.view()).unwrap_err();
    assert!(
        matches!(err, StereoError::RangeWiderThanImage { .. }),
        "{err}"
    );
    let small = Image::<u8>::new(50, 40);
    let err = bm.compute_alloc(&l.view(), &small.view()).unwrap_err();
    assert!(
        err.to_string()
            .contains("a rectified pair must have one size"),
        "{err}"
    );
}

/// `with_isa(isa)` against `with_isa(Scalar)`, bit for bit (the AVX2 band is hand-written; the
/// reference is the shared scalar source).
fn assert_isas_agree(p: BlockMatchParams, l: &Image<u8>, r: &Image<u8>, what: &str) {
    let want = BlockMatcher::new(p)
        .unwrap()
        .with_isa(Isa::Scalar)
        .unwrap()
        .compute_alloc(&l.view(), &r.view())
        .unwrap();
    assert!(
        want.rows().flatten().any(|v| v.is_finite()),
        "{what}: no output"
    );
    for isa in Isa::available() {
        let got = BlockMatcher::new(p)
            .unwrap()
            .with_isa(isa)
            .unwrap()
            .compute_alloc(&l.view(), &r.view())
            .unwrap();
        assert_eq!(bits(&got), bits(&want), "{what} {isa:?}");
    }
}

#[test]
fn simd_band_is_bit_exact_on_random_images_and_parameters() {
    use rand::RngExt;
    let mut g = stereotype_testkit::rng(2026);
    // Disparity counts 16..=128 take the register kernel, 144 and 256 the memory one.
    for (case, nd) in [16u32, 48, 96, 128, 144, 256].into_iter().enumerate() {
        let (w, h) = (
            nd as usize + 90 + g.random_range(0..40),
            40 + g.random_range(0..30),
        );
        // Pure noise (many ties and rejections) for odd cases, a slanted plane for even ones.
        let (l, r) = if case % 2 == 1 {
            let mut n = || Image::<u8>::from_fn(w, h, |_, _| g.random());
            (n(), n())
        } else {
            let (l, r, _) = slanted_pair(w, h, nd as f64 / 3.0, 0.05, case as u64);
            (l, r)
        };
        let p = BlockMatchParams {
            num_disparities: nd,
            min_disparity: [0, -5, 3][case % 3],
            block_size: [5, 7, 9, 11, 15, 21][case],
            uniqueness_ratio: [15, 0, 5][case % 3],
            texture_threshold: [10, 0][case % 2],
            lr_max_diff: [Some(1), None, Some(0)][case % 3],
            lr_right: [RightDisparities::LeftWinners, RightDisparities::AllCosts][case / 3],
            subpixel: case % 4 != 3,
            match_left_border: case % 2 == 0,
            speckle_window_size: 10,
            speckle_range_px: 1.0,
            prefilter: if case == 4 {
                Prefilter::NormalizedResponse { size: 9 }
            } else {
                Prefilter::XSobel
            },
            ..Default::default()
        };
        assert_isas_agree(p, &l, &r, &format!("case {case} nd {nd}"));
    }
}

/// `RightDisparities::LeftWinners` against its definition written out: integer winners and
/// their SAD (summed here by loops over the window of the prefiltered images), each right pixel
/// held by the cheapest left winner landing on it (the leftmost on a tie), then
/// `post::lr_check_row` — with and without sub-pixel, on noise (many rejections) and a plane.
#[test]
fn left_winners_check_is_its_definition() {
    use rand::RngExt;
    let mut g = stereotype_testkit::rng(77);
    for case in 0..4 {
        let (w, h) = (90, 30);
        let (l, r) = if case % 2 == 0 {
            let mut n = || Image::<u8>::from_fn(w, h, |_, _| g.random());
            (n(), n())
        } else {
            let (l, r, _) = slanted_pair(w, h, 9.0, 0.06, case);
            (l, r)
        };
        let base = BlockMatchParams {
            num_disparities: 16,
            block_size: 5,
            uniqueness_ratio: 5,
            texture_threshold: 0,
            lr_max_diff: None,
            subpixel: case >= 2,
            match_left_border: true,
            ..Default::default()
        };
        let mut bm = BlockMatcher::new(BlockMatchParams {
            subpixel: false,
            ..base
        })
        .unwrap();
        let ints = bm.compute_alloc(&l.view(), &r.view()).unwrap();
        let (pl, pr) = (&bm.pf_l, &bm.pf_r);
        let mut want = run(base, &l, &r);
        for y in 2..h - 2 {
            let sad = |x: usize, k: i32| -> u32 {
                let mut s = 0;
                for yy in y - 2..=y + 2 {
                    for xx in x - 2..=x + 2 {
                        let xr = xx as i32 - k;
                        s += u32::from(
                            pl.get(xx, yy)
                                .unwrap()
                                .abs_diff(*pr.get(xr as usize, yy).unwrap()),
                        );
                    }
                }
                s
            };
            let (mut right, mut held) = (vec![i32::MIN; w], vec![u32::MAX; w]);
            for x in 0..w {
                let v = *ints.get(x, y).unwrap();
                if v.is_nan() {
                    continue;
                }
                let k = v as i32;
                let (c, xr) = (sad(x, k), (x as i32 - k) as usize);
                if c < held[xr] {
                    held[xr] = c;
                    right[xr] = k;
                }
            }
            let row: Vec<f32> = (0..w).map(|x| *want.get(x, y).unwrap()).collect();
            let mut row = row;
            post::lr_check_row(&mut row, &right, 1);
            for (x, v) in row.into_iter().enumerate() {
                *want.get_mut(x, y).unwrap() = v;
            }
        }
        let got = run(
            BlockMatchParams {
                lr_max_diff: Some(1),
                lr_right: RightDisparities::LeftWinners,
                ..base
            },
            &l,
            &r,
        );
        let removed = bits(&run(base, &l, &r))
            .iter()
            .zip(bits(&got))
            .filter(|&(a, b)| *a != b)
            .count();
        assert_eq!(bits(&got), bits(&want), "case {case}");
        assert!(removed > 0, "case {case}: the check removed nothing");
    }
}

#[test]
fn simd_band_is_bit_exact_on_middlebury() -> Result<(), Box<dyn std::error::Error>> {
    let Some(dir) = stereotype_testkit::data_dir("stereo/middlebury2003/teddy")? else {
        return Ok(());
    };
    let l = stereotype_core::io::read_gray8(dir.join("left.png"))?;
    let r = stereotype_core::io::read_gray8(dir.join("right.png"))?;
    for (nd, block, lr, rule) in [
        (64, 15, Some(1), RightDisparities::LeftWinners),
        (64, 15, Some(1), RightDisparities::AllCosts),
        (128, 9, None, RightDisparities::LeftWinners),
    ] {
        let p = BlockMatchParams {
            num_disparities: nd,
            block_size: block,
            lr_max_diff: lr,
            lr_right: rule,
            speckle_window_size: 100,
            speckle_range_px: 0.125,
            ..Default::default()
        };
        assert_isas_agree(p, &l, &r, &format!("teddy nd {nd}"));
    }
    Ok(())
}

/// The AVX2 band (register variant for disparity counts 16..=128, memory variant for 144 and
/// more) and the AVX-512 band (multiples of 32 up to 256: every register count 1..=8) on odd
/// widths, negative and positive `min_disparity`, small and large box sums, with and without
/// the left border, uniqueness, LR check and sub-pixel: equal to the scalar reference bit for
/// bit, and the same for 1 and 2 threads (images tall enough for several bands, split
/// differently for each thread count).
#[test]
fn simd_band_variants_and_threads_match_reference() {
    use rand::RngExt;
    let mut g = stereotype_testkit::rng(4242);
    let cases: [(u32, u32, u32); 14] = [
        (16, 5, 31),
        (32, 23, 31),
        (48, 9, 63),
        (64, 25, 31),
        (80, 13, 20),
        (96, 9, 31),
        (112, 31, 31),
        (128, 15, 31),
        (144, 11, 31),
        (160, 15, 31),
        (192, 7, 63),
        (224, 11, 31),
        (256, 7, 15),
        (96, 15, 31),
    ];
    for (case, &(nd, block, cap)) in cases.iter().enumerate() {
        let w = nd as usize + 2 * block as usize + 21 + 2 * g.random_range(0..20);
        let h = 150 + g.random_range(0..60);
        let (l, r, _) = slanted_pair(w, h, f64::from(nd) / 2.5, 0.04, 100 + case as u64);
        let p = BlockMatchParams {
            num_disparities: nd,
            min_disparity: [0, -3, 2][case % 3],
            block_size: block,
            prefilter_cap: cap,
            uniqueness_ratio: [15, 0, 10][case % 3],
            texture_threshold: [10, 0][case % 2],
            lr_max_diff: [Some(1), Some(0), None][case % 3],
            lr_right: [RightDisparities::LeftWinners, RightDisparities::AllCosts][case % 2],
            subpixel: case % 4 != 2,
            match_left_border: case % 2 == 1,
            speckle_window_size: 30,
            speckle_range_px: 0.5,
            ..Default::default()
        };
        let what = format!("case {case}: nd {nd} block {block} cap {cap} {w}x{h}");
        assert_isas_agree(p, &l, &r, &what);
        assert_threads_agree(p, &l, &r, &what);
    }
}

/// The normalized-response prefilter against OpenCV's `prefilterNorm` written out per pixel
/// (4 × centre + the 4 neighbours, the window summed by loops, `g·s` and `s` as OpenCV's
/// integer scales, every coordinate clamped: OpenCV replicates the borders) on every pixel,
/// borders included, and on images smaller than the window: equal exactly. And matching on it
/// finds the slanted plane (≥ 60 % of pixels, where the margins leave ≈ 67 % matchable; 99 %
/// within 1 px): a prefilter that saturates (as one with the wrong scale did, every pixel at
/// 0) leaves no texture and no output.
#[test]
fn normalized_response_is_opencvs_and_matches() {
    use rand::RngExt;
    let mut g = stereotype_testkit::rng(31);
    for (w, h, size, cap) in [
        (40usize, 30usize, 9usize, 31i32),
        (40, 30, 5, 63),
        (17, 12, 21, 15),
        (1, 1, 9, 31),
    ] {
        let src = Image::<u8>::from_fn(w, h, |_, _| g.random());
        let mut got = Image::<u8>::new(w, h);
        normalized_response(&src.view(), &mut got, size, cap, &mut Vec::new());
        let gs = (size * size / 8) as i64;
        let s = (1024 + gs) / (2 * gs);
        let at = |x: i64, y: i64| {
            let (x, y) = (x.clamp(0, w as i64 - 1), y.clamp(0, h as i64 - 1));
            i64::from(*src.get(x as usize, y as usize).unwrap())
        };
        let r = (size / 2) as i64;
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                let sum: i64 = (y - r..=y + r)
                    .flat_map(|v| (x - r..=x + r).map(move |u| (u, v)))
                    .map(|(u, v)| at(u, v))
                    .sum();
                let c = 4 * at(x, y) + at(x - 1, y) + at(x + 1, y) + at(x, y - 1) + at(x, y + 1);
                let v = ((c * gs * s - sum * s) >> 10) as i32;
                let want = (v.clamp(-cap, cap) + cap) as u8;
                let at = (x as usize, y as usize);
                assert_eq!(
                    got.get(at.0, at.1),
                    Some(&want),
                    "{w}x{h} size {size} {at:?}"
                );
            }
        }
    }
    let (l, r, gt) = slanted_pair(200, 150, 20.0, 0.03, 5);
    let p = BlockMatchParams {
        num_disparities: 48,
        block_size: 11,
        prefilter: Prefilter::NormalizedResponse { size: 9 },
        ..Default::default()
    };
    let (n, ok, _) = errors(&run(p, &l, &r), &gt);
    assert!(n > 200 * 150 * 6 / 10, "density {n}");
    assert!(ok as f64 >= 0.99 * n as f64, "{ok} of {n} within 1 px");
}
