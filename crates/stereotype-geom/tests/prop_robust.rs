//! Property tests for the estimators of ransac.rs, fundamental.rs, plane.rs, rigid.rs,
//! triangulate.rs and robust_homography.rs on synthetic scenes with known truth.
//!
//! Tolerances: noise-free data must be recovered to ~1e-6 relative (f64 SVD on normalised data
//! of ~1e3 px); with σ = 0.5 px noise and 30–50 % outliers, epipolar (Sampson) errors of the
//! true inliers stay under 2 px (≈ 4σ), planes within 0.2 mm of the truth for σ = 0.1 mm noise
//! on ≥ 100 inliers; degenerate input must give an error, never NaN.

use nalgebra::{Matrix3, Matrix3x4, Point2, Point3, Rotation3, Vector3};
use proptest::prelude::*;
use rand::RngExt;
use stereotype_geom::GeomError;
use stereotype_geom::fundamental::{
    eight_point, find_fundamental_robust, sampson_distance, seven_point,
};
use stereotype_geom::plane::{fit_plane, fit_plane_robust, plane_from_3};
use stereotype_geom::ransac::RansacParams;
use stereotype_geom::rigid::align;
use stereotype_geom::triangulate::{
    RectifiedGeometry, point_from_disparity, triangulate_linear, triangulate_midpoint,
};

fn k() -> Matrix3<f64> {
    Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0)
}

struct Scene {
    p1: Matrix3x4<f64>,
    p2: Matrix3x4<f64>,
    pts: Vec<Point3<f64>>,
    f: Matrix3<f64>,
}

fn scene(seed: u64, n: usize, rx: f64, ry: f64, tx: f64) -> Scene {
    let mut rng = stereotype_testkit::rng(seed);
    let r = Rotation3::from_euler_angles(rx, ry, 0.05).into_inner();
    let t = Vector3::new(tx, 20.0, 15.0);
    let mut p1 = Matrix3x4::zeros();
    p1.fixed_view_mut::<3, 3>(0, 0).copy_from(&k());
    let mut rt = Matrix3x4::zeros();
    rt.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
    rt.set_column(3, &t);
    let p2 = k() * rt;
    let pts = (0..n)
        .map(|_| {
            Point3::new(
                rng.random_range(-400.0..400.0),
                rng.random_range(-300.0..300.0),
                rng.random_range(800.0..2000.0),
            )
        })
        .collect();
    let tx_ = Matrix3::new(0.0, -t.z, t.y, t.z, 0.0, -t.x, -t.y, t.x, 0.0);
    let ki = k().try_inverse().unwrap_or_else(Matrix3::identity);
    let f = ki.transpose() * tx_ * r * ki;
    Scene {
        p1,
        p2,
        pts,
        f: f / f.norm(),
    }
}

fn project(p: &Matrix3x4<f64>, x: &Point3<f64>) -> Point2<f64> {
    let v = p * x.to_homogeneous();
    Point2::new(v.x / v.z, v.y / v.z)
}

fn same_up_to_sign(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    (a - b).norm().min((a + b).norm())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Exact correspondences: 8-point recovers F; one of the 7-point roots is F.
    #[test]
    fn fundamental_exact(seed in 0u64..10_000, rx in -0.2f64..0.2, ry in -0.3f64..0.3, tx in 50.0f64..300.0) {
        let s = scene(seed, 30, rx, ry, tx);
        let a: Vec<_> = s.pts.iter().map(|p| project(&s.p1, p)).collect();
        let b: Vec<_> = s.pts.iter().map(|p| project(&s.p2, p)).collect();
        let f = eight_point(&a, &b).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(same_up_to_sign(&f, &s.f) < 1e-6, "{}", same_up_to_sign(&f, &s.f));
        prop_assert!(f.determinant().abs() < 1e-9);
        let fs = seven_point(&a[..7], &b[..7]).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!(!fs.is_empty() && fs.len() <= 3);
        let best = fs.iter().map(|g| same_up_to_sign(g, &s.f)).fold(f64::INFINITY, f64::min);
        prop_assert!(best < 1e-5, "{best}");
    }

    /// Rigid and similarity alignment recover the transform exactly.
    #[test]
    fn rigid_align_round_trip(seed in 0u64..10_000, ax in -3.0f64..3.0, ay in -1.5f64..1.5, scale in 0.2f64..5.0) {
        let mut rng = stereotype_testkit::rng(seed);
        let r = Rotation3::from_euler_angles(ax, ay, 0.3 * ax).into_inner();
        let t = Vector3::new(10.0, -5.0, 100.0);
        let src: Vec<Point3<f64>> = (0..12).map(|_| Point3::new(rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0), rng.random_range(-50.0..50.0))).collect();
        let dst: Vec<Point3<f64>> = src.iter().map(|p| Point3::from(scale * (r * p.coords) + t)).collect();
        let sim = align(&src, &dst, true).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!((sim.scale - scale).abs() < 1e-9 * scale);
        prop_assert!((sim.dst_from_src.rotation - r).norm() < 1e-9);
        prop_assert!((sim.dst_from_src.translation - t).norm() < 1e-7);
        let rig: Vec<Point3<f64>> = src.iter().map(|p| Point3::from(r * p.coords + t)).collect();
        let e = align(&src, &rig, false).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!((e.dst_from_src.rotation - r).norm() < 1e-9 && e.scale == 1.0);
    }

    /// triangulate(project(X)) = X for linear and midpoint; disparity round trip.
    #[test]
    fn triangulation_round_trip(seed in 0u64..10_000, tx in 50.0f64..300.0) {
        let s = scene(seed, 10, 0.05, -0.1, tx);
        for x in &s.pts {
            let (a, b) = (project(&s.p1, x), project(&s.p2, x));
            let y = triangulate_linear(&s.p1, &s.p2, &a, &b).ok_or_else(|| TestCaseError::fail("none"))?;
            prop_assert!((y - x).norm() < 1e-6 * x.coords.norm(), "{}", (y - x).norm());
        }
        // Midpoint: two rays from known centres through a point meet at it.
        let c1 = Point3::new(0.0, 0.0, 0.0);
        let c2 = Point3::new(tx, 0.0, 0.0);
        let x = s.pts[0];
        let m = triangulate_midpoint(&c1, &(x - c1), &c2, &(x - c2)).ok_or_else(|| TestCaseError::fail("none"))?;
        prop_assert!((m - x).norm() < 1e-9 * x.coords.norm());
        let g = RectifiedGeometry { f_px: 800.0, cx: 320.0, cy: 240.0, baseline_mm: tx, doffs_px: 0.0 };
        let d = 800.0 * tx / x.z;
        let (u, v) = (800.0 * x.x / x.z + 320.0, 800.0 * x.y / x.z + 240.0);
        let q = point_from_disparity(&g, u, v, d).ok_or_else(|| TestCaseError::fail("none"))?;
        prop_assert!((q - x).norm() < 1e-9 * x.coords.norm());
    }
}

/// Robust F with σ = 0.5 px noise and 40 % outliers: the true inliers have Sampson error under
/// 2 px under the estimate and at least 90 % of them are classified as inliers (threshold 1.5).
#[test]
fn fundamental_robust_with_outliers() -> Result<(), GeomError> {
    let s = scene(77, 500, 0.1, -0.2, 200.0);
    let mut rng = stereotype_testkit::rng(78);
    let (mut a, mut b, mut truth) = (vec![], vec![], vec![]);
    for (i, x) in s.pts.iter().enumerate() {
        let mut n = || (0..3).map(|_| rng.random_range(-0.5..0.5)).sum::<f64>();
        let pa = project(&s.p1, x);
        let pb = project(&s.p2, x);
        if i % 5 < 2 {
            a.push(pa);
            b.push(Point2::new(
                rng.random_range(0.0..640.0),
                rng.random_range(0.0..480.0),
            ));
            truth.push(false);
        } else {
            a.push(Point2::new(pa.x + n(), pa.y + n()));
            b.push(Point2::new(pb.x + n(), pb.y + n()));
            truth.push(true);
        }
    }
    let r = find_fundamental_robust(
        &a,
        &b,
        &RansacParams {
            threshold: 1.5,
            ..Default::default()
        },
        stereotype_testkit::rng(3),
    )?;
    let inl_true = (0..a.len()).filter(|&i| truth[i]).count();
    let found = r.inliers.iter().filter(|&&i| truth[i]).count();
    assert!(found as f64 >= 0.9 * inl_true as f64, "{found}/{inl_true}");
    for i in (0..a.len()).filter(|&i| truth[i]) {
        assert!(sampson_distance(&r.f, &a[i], &b[i]) < 2.0);
    }
    assert!(r.f.determinant().abs() < 1e-9);
    Ok(())
}

/// Plane: 200 points at σ = 0.1 mm on z = 0.2x − 0.1y + 50 plus 100 outliers.
#[test]
fn plane_robust_and_degenerate() -> Result<(), GeomError> {
    let mut rng = stereotype_testkit::rng(4);
    let mut pts = Vec::new();
    for i in 0..300 {
        let (x, y) = (
            rng.random_range(-100.0..100.0),
            rng.random_range(-100.0..100.0),
        );
        let z = if i < 200 {
            0.2 * x - 0.1 * y + 50.0 + rng.random_range(-0.17..0.17)
        } else {
            rng.random_range(-100.0..100.0)
        };
        pts.push(Point3::new(x, y, z));
    }
    let (pl, inl) = fit_plane_robust(
        &pts,
        &RansacParams {
            threshold: 0.5,
            ..Default::default()
        },
        stereotype_testkit::rng(5),
    )?;
    assert!(inl.len() >= 195, "{}", inl.len());
    let n_true = Vector3::new(0.2, -0.1, -1.0).normalize();
    assert!(pl.normal.dot(&n_true).abs() > 1.0 - 1e-5);
    for (x, y) in [(0.0, 0.0), (100.0, 100.0), (-100.0, 50.0)] {
        let p = Point3::new(x, y, 0.2 * x - 0.1 * y + 50.0);
        assert!(pl.signed_distance(&p).abs() < 0.2);
    }
    // Degenerate: collinear points.
    let line: Vec<_> = (0..10)
        .map(|i| Point3::new(f64::from(i), 2.0 * f64::from(i), 0.0))
        .collect();
    assert!(matches!(
        fit_plane(&line),
        Err(GeomError::Degenerate { .. })
    ));
    assert!(matches!(
        plane_from_3(&line[0], &line[1], &line[2]),
        Err(GeomError::Degenerate { .. })
    ));
    assert!(matches!(
        align(&line, &line, false),
        Err(GeomError::Degenerate { .. })
    ));
    // Too few / planar-degenerate for F.
    let p: Vec<_> = (0..8).map(|i| Point2::new(f64::from(i), 0.0)).collect();
    assert!(eight_point(&p, &p).is_err());
    assert!(eight_point(&p[..5], &p[..5]).is_err());
    Ok(())
}
