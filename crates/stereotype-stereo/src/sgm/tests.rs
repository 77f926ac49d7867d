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
        let want = SgmMatcher::new(p)
            .unwrap()
            .with_isa(Isa::Scalar)
            .unwrap()
            .compute_alloc(&l.view(), &r.view())
            .unwrap();
        for isa in Isa::available() {
            let got = SgmMatcher::new(p)
                .unwrap()
                .with_isa(isa)
                .unwrap()
                .compute_alloc(&l.view(), &r.view())
                .unwrap();
            assert_eq!(bits(&got), bits(&want), "{isa:?}");
        }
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
        assert_eq!(bits(&outs[0]), bits(&outs[1]));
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
