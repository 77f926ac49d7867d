//! SGM against exact ground truth (`testkit::slanted_pair`) in every path mode, and the
//! determinism rules (ISA levels, thread counts). Tolerances as in the BM tests: a wrong match is
//! off by several px, so ≥ 99 % within 1 px and a median error < 0.25 px show correct matching
//! with working sub-pixel refinement.
use super::*;
use crate::bm::tests::{bits, errors};
use stereotype_testkit::slanted_pair;

#[test]
fn slanted_plane_every_mode() {
    let (l, r, gt) = slanted_pair(200, 140, 15.0, 0.04, 21);
    for paths in [
        SgmPaths::Three,
        SgmPaths::Four,
        SgmPaths::Five,
        SgmPaths::Eight,
    ] {
        for cost in [CostKind::Census, CostKind::Bt] {
            let p = SgmParams {
                num_disparities: 32,
                paths,
                cost,
                ..Default::default()
            };
            let d = SgmMatcher::new(p)
                .unwrap()
                .compute_alloc(&l.view(), &r.view())
                .unwrap();
            let (n, ok, med) = errors(&d, &gt);
            assert!(n > 200 * 140 * 8 / 10, "{paths:?} {cost:?}: density {n}");
            assert!(
                ok as f64 >= 0.99 * n as f64,
                "{paths:?} {cost:?}: {ok}/{n} within 1 px"
            );
            assert!(med < 0.25, "{paths:?} {cost:?}: median {med}");
        }
    }
}

/// `with_isa(isa)` against `with_isa(Scalar)` for every ISA of this CPU, bit for bit; returns
/// the scalar reference's output (which must have valid pixels, or the comparison proves
/// nothing).
fn assert_isas_agree(p: SgmParams, l: &Image<u8>, r: &Image<u8>, what: &str) -> Image<f32> {
    let run = |isa| {
        SgmMatcher::new(p)
            .unwrap()
            .with_isa(isa)
            .unwrap()
            .compute_alloc(&l.view(), &r.view())
            .unwrap()
    };
    let want = run(Isa::Scalar);
    assert!(
        want.rows().flatten().any(|v| v.is_finite()),
        "{what}: no output"
    );
    for isa in Isa::available() {
        assert_eq!(bits(&run(isa)), bits(&want), "{what} {isa:?}");
    }
    want
}

#[test]
fn isa_levels_and_thread_counts_agree() {
    // Taller than one band so band boundaries and warm-up are exercised.
    let (l, r, _) = slanted_pair(180, 300, 20.0, 0.03, 8);
    for paths in [SgmPaths::Five, SgmPaths::Eight] {
        let p = SgmParams {
            num_disparities: 48,
            paths,
            adaptive_p2: true,
            ..Default::default()
        };
        let want = assert_isas_agree(p, &l, &r, &format!("{paths:?}"));
        let mut outs = Vec::new();
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            outs.push(pool.install(|| {
                SgmMatcher::new(p)
                    .unwrap()
                    .compute_alloc(&l.view(), &r.view())
                    .unwrap()
            }));
        }
        assert_eq!(bits(&outs[0]), bits(&want), "{paths:?}: 1 thread");
        assert_eq!(bits(&outs[1]), bits(&want), "{paths:?}: 2 threads");
    }
}

#[test]
fn hole_filling_gives_a_dense_map() {
    let (l, r, _) = slanted_pair(120, 60, 10.0, 0.0, 4);
    let p = SgmParams {
        num_disparities: 16,
        fill_holes: true,
        ..Default::default()
    };
    let d = SgmMatcher::new(p)
        .unwrap()
        .compute_alloc(&l.view(), &r.view())
        .unwrap();
    assert!(d.rows().flatten().all(|v| v.is_finite()));
}

#[test]
fn bad_parameters_are_named() {
    let e = |p: SgmParams| p.validate().unwrap_err().to_string();
    assert!(
        e(SgmParams {
            p2: 5,
            ..Default::default()
        })
        .contains("p2 = 5")
    );
    assert!(
        e(SgmParams {
            num_disparities: 0,
            ..Default::default()
        })
        .contains("num_disparities")
    );
    let (l, r, _) = slanted_pair(60, 20, 5.0, 0.0, 1);
    let mut m = SgmMatcher::new(SgmParams {
        num_disparities: 64,
        ..Default::default()
    })
    .unwrap();
    assert!(matches!(
        m.compute_alloc(&l.view(), &r.view()),
        Err(StereoError::RangeWiderThanImage { .. })
    ));
}

/// The fused AVX2 path passes (down/up directions with the horizontal ones, sums written then
/// added; 8-bit path costs where P2 allows, 16-bit otherwise) against the scalar reference in
/// every path mode, for disparity counts 16..=128 (and 144, which takes the reference kernels
/// at every ISA), odd widths, adaptive P2 on and off, BT and census costs, and for 1 and 2
/// threads (taller than one band: warm-up rows and band seams).
#[test]
fn fused_passes_match_reference_in_every_mode() {
    // (nd, paths, min_disparity, adaptive_p2, cost, p2): at AVX2 the byte kernels take nd a
    // multiple of 32 with p2 ≤ 192 (192: path costs reach 255), the 16-bit ones the rest.
    let cases = [
        (
            16u32,
            SgmPaths::Three,
            0i32,
            false,
            CostKind::Census,
            120u32,
        ),
        (32, SgmPaths::Five, -4, true, CostKind::Census, 120),
        (48, SgmPaths::Four, 0, false, CostKind::Bt, 120),
        (64, SgmPaths::Eight, 3, true, CostKind::Census, 120),
        (80, SgmPaths::Three, 0, true, CostKind::Census, 120),
        (128, SgmPaths::Five, 0, false, CostKind::Census, 120),
        (144, SgmPaths::Five, 0, false, CostKind::Census, 120),
        (96, SgmPaths::Four, 0, false, CostKind::Bt, 192),
        (64, SgmPaths::Five, 0, false, CostKind::Census, 193),
    ];
    for (case, &(nd, paths, min_disparity, adaptive_p2, cost, p2)) in cases.iter().enumerate() {
        let w = nd as usize + 61 + 2 * case;
        let h = if case % 2 == 0 { 170 } else { 45 };
        let (l, r, _) = slanted_pair(w, h, f64::from(nd) / 3.0, 0.05, 40 + case as u64);
        let p = SgmParams {
            num_disparities: nd,
            min_disparity,
            paths,
            adaptive_p2,
            cost,
            p2,
            uniqueness_ratio: [10, 0][case % 2],
            lr_max_diff: [Some(1), None][case % 2],
            ..Default::default()
        };
        let what = format!("case {case}: nd {nd} {paths:?} {cost:?} {w}x{h}");
        let want = assert_isas_agree(p, &l, &r, &what);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let two = pool.install(|| {
            SgmMatcher::new(p)
                .unwrap()
                .compute_alloc(&l.view(), &r.view())
                .unwrap()
        });
        assert_eq!(bits(&two), bits(&want), "{what}: 2 threads");
    }
}
