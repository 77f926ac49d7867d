//! Robust estimation timings (single thread: the estimators never spawn threads).
//!
//! Scenes (seeded, same distributions as `scripts/opencv/geom_ransac_bench.py`):
//! - homography: 2000 matches in 640 × 480, 50 % outliers, σ = 0.5 px, 3 px threshold;
//! - essential: 1000 matches, 30 % outliers, σ = 0.5 px, f = 800 px, 1 px threshold;
//! - PnP: 500 points, 30 % outliers, σ = 1 px, 8 px threshold.
//!
//! Run: `cargo bench -p stereotype-geom --bench ransac -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Point2, Point3, Vector3};
use rand::RngExt;
use stereotype_geom::Pose;
use stereotype_geom::essential::{EssentialParams, find_essential};
use stereotype_geom::homography::transfer;
use stereotype_geom::pnp::{PnpParams, solve_pnp_ransac};
use stereotype_geom::robust_homography::{RobustHomographyParams, find_homography_robust};
use stereotype_testkit::ChaCha8Rng;

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(1e-12..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn k() -> Matrix3<f64> {
    Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0)
}

fn homography_scene() -> (Vec<Point2<f64>>, Vec<Point2<f64>>) {
    let mut rng = stereotype_testkit::rng(1);
    let h = Matrix3::new(0.9, -0.2, 30.0, 0.15, 1.1, -12.0, 2e-4, -1e-4, 1.0);
    let (mut src, mut dst) = (vec![], vec![]);
    for i in 0..2000 {
        let p = Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0));
        let q = if i % 2 == 0 {
            let q = transfer(&h, &p).unwrap_or(p);
            Point2::new(q.x + 0.5 * gauss(&mut rng), q.y + 0.5 * gauss(&mut rng))
        } else {
            Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0))
        };
        src.push(p);
        dst.push(q);
    }
    (src, dst)
}

fn essential_scene() -> (Vec<Point2<f64>>, Vec<Point2<f64>>) {
    let mut rng = stereotype_testkit::rng(2);
    let pose = Pose::from_rvec_t(
        &Vector3::new(0.1, -0.15, 0.05),
        Vector3::new(1.0, 0.1, 0.2).normalize(),
    );
    let kk = k();
    let proj = |p: &Vector3<f64>| {
        let q = kk * p;
        Point2::new(q.x / q.z, q.y / q.z)
    };
    let (mut src, mut dst) = (vec![], vec![]);
    while src.len() < 1000 {
        let z = rng.random_range(2.0..8.0);
        let p = Vector3::new(
            rng.random_range(-0.5..0.5) * z,
            rng.random_range(-0.4..0.4) * z,
            z,
        );
        let q = pose.transform(&p);
        if q.z < 0.5 {
            continue;
        }
        let a = proj(&p);
        let b = if src.len() < 300 {
            Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0))
        } else {
            proj(&q)
        };
        src.push(Point2::new(
            a.x + 0.5 * gauss(&mut rng),
            a.y + 0.5 * gauss(&mut rng),
        ));
        dst.push(Point2::new(
            b.x + 0.5 * gauss(&mut rng),
            b.y + 0.5 * gauss(&mut rng),
        ));
    }
    (src, dst)
}

fn pnp_scene() -> (Vec<Point3<f64>>, Vec<Point2<f64>>) {
    let mut rng = stereotype_testkit::rng(3);
    let rot = stereotype_geom::rotation::exp(&Vector3::new(0.2, -0.3, 0.4));
    let t = Vector3::new(0.0, 0.0, 1000.0) - rot * Vector3::new(200.0, 200.0, 0.0);
    let pose = Pose::new(rot, t);
    let kk = k();
    let (mut world, mut image) = (vec![], vec![]);
    for i in 0..500 {
        let p = Point3::new(
            rng.random_range(0.0..400.0),
            rng.random_range(0.0..400.0),
            rng.random_range(-200.0..200.0),
        );
        let q = kk * pose.transform(&p.coords);
        let m = if i < 150 {
            Point2::new(rng.random_range(0.0..640.0), rng.random_range(0.0..480.0))
        } else {
            Point2::new(q.x / q.z + gauss(&mut rng), q.y / q.z + gauss(&mut rng))
        };
        world.push(p);
        image.push(m);
    }
    (world, image)
}

fn bench(c: &mut Criterion) {
    let (hs, hd) = homography_scene();
    let hp = RobustHomographyParams::default();
    if let Ok(r) = find_homography_robust(&hs, &hd, &hp, stereotype_testkit::rng(1)) {
        let truth = Matrix3::new(0.9, -0.2, 30.0, 0.15, 1.1, -12.0, 2e-4, -1e-4, 1.0);
        let err = [(0.0, 0.0), (640.0, 0.0), (640.0, 480.0), (0.0, 480.0)]
            .iter()
            .filter_map(|&(x, y)| {
                let p = Point2::new(x, y);
                Some((transfer(&r.h, &p)? - transfer(&truth, &p)?).norm())
            })
            .fold(0.0f64, f64::max);
        eprintln!(
            "homography: max corner error {err:.3} px, {} inliers, {} iterations",
            r.inliers.len(),
            r.iterations
        );
    }
    c.bench_function("homography_ransac_2000_50pct", |b| {
        let mut seed = 0;
        b.iter(|| {
            seed += 1;
            black_box(find_homography_robust(&hs, &hd, &hp, stereotype_testkit::rng(seed)).ok())
        });
    });
    let (es, ed) = essential_scene();
    let ep = EssentialParams::default();
    let kk = k();
    c.bench_function("essential_ransac_1000_30pct", |b| {
        let mut seed = 0;
        b.iter(|| {
            seed += 1;
            black_box(find_essential(&es, &ed, &kk, &ep, stereotype_testkit::rng(seed)).ok())
        });
    });
    let (pw, pi) = pnp_scene();
    let pp = PnpParams::default();
    c.bench_function("pnp_ransac_500_30pct", |b| {
        let mut seed = 0;
        b.iter(|| {
            seed += 1;
            black_box(solve_pnp_ransac(&pw, &pi, &kk, &pp, stereotype_testkit::rng(seed)).ok())
        });
    });
    let src5: Vec<Point2<f64>> = es[300..305]
        .iter()
        .map(|p| Point2::new((p.x - 320.0) / 800.0, (p.y - 240.0) / 800.0))
        .collect();
    let dst5: Vec<Point2<f64>> = ed[300..305]
        .iter()
        .map(|p| Point2::new((p.x - 320.0) / 800.0, (p.y - 240.0) / 800.0))
        .collect();
    c.bench_function("five_point_minimal", |b| {
        b.iter(|| black_box(stereotype_geom::essential::five_point(&src5, &dst5).ok()));
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
