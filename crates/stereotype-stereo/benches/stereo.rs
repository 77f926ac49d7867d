//! Criterion benches: BM and SGM on a seeded textured slanted pair (testkit), baseline
//! ("scalar") against the best instruction set of this CPU, on the current rayon pool
//! (`RAYON_NUM_THREADS=1|2`); and BM, SGM and the row-alignment check at 1920×1080×128.
//! Throughput is pixels × disparities. Ratios against OpenCV come from
//! `tools/opencv_stereo_bench.py` and `stereotype bench stereo`, not from here.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use stereotype_core::Image;
use stereotype_stereo::cpu::{Isa, isa};
use stereotype_stereo::{
    BlockMatchParams, BlockMatcher, RowAlignmentChecker, RowAlignmentParams, SgmMatcher, SgmParams,
    SgmPaths,
};

fn pair(w: usize, h: usize) -> (Image<u8>, Image<u8>) {
    let (l, r, _) = stereotype_testkit::slanted_pair(w, h, 20.0, 0.02, 42);
    (l, r)
}

fn bench(c: &mut Criterion) {
    let (w, h, nd) = (640, 480, 64u32);
    let (l, r) = pair(w, h);
    let mut out = Image::filled(w, h, f32::NAN);
    let mut g = c.benchmark_group("stereo_640x480_64");
    g.throughput(Throughput::Elements((w * h) as u64 * u64::from(nd)));
    g.sample_size(10);
    // The reference, AVX2 (where the best level is above it: AVX-512) and the best level.
    let mut levels = vec![Isa::Scalar, isa()];
    if isa() > Isa::Avx2 {
        levels.insert(1, Isa::Avx2);
    }
    for level in levels {
        let bm_p = BlockMatchParams {
            num_disparities: nd,
            block_size: 15,
            speckle_window_size: 100,
            speckle_range_px: 0.125,
            lr_max_diff: Some(1),
            ..Default::default()
        };
        let Ok(mut bm) = BlockMatcher::new(bm_p).and_then(|m| m.with_isa(level)) else {
            continue;
        };
        g.bench_function(format!("bm/{level:?}"), |b| {
            b.iter(|| bm.compute(&l.view(), &r.view(), &mut out.view_mut()))
        });
        for paths in [SgmPaths::Three, SgmPaths::Five, SgmPaths::Eight] {
            let p = SgmParams {
                num_disparities: nd,
                paths,
                ..Default::default()
            };
            let Ok(mut m) = SgmMatcher::new(p).and_then(|m| m.with_isa(level)) else {
                continue;
            };
            g.bench_function(format!("sgm{}/{level:?}", paths.count()), |b| {
                b.iter(|| m.compute(&l.view(), &r.view(), &mut out.view_mut()))
            });
        }
    }
    g.finish();
    big(c);
}

/// 1920×1080 with 128 disparities (the 30 fps target size), best ISA only, plus the
/// row-alignment diagnostic on the same pair.
fn big(c: &mut Criterion) {
    let (w, h, nd) = (1920, 1080, 128u32);
    let (l, r) = pair(w, h);
    let mut out = Image::filled(w, h, f32::NAN);
    let mut g = c.benchmark_group("stereo_1920x1080_128");
    g.throughput(Throughput::Elements((w * h) as u64 * u64::from(nd)));
    g.sample_size(10);
    let bm_p = BlockMatchParams {
        num_disparities: nd,
        block_size: 15,
        speckle_window_size: 100,
        speckle_range_px: 0.125,
        lr_max_diff: Some(1),
        ..Default::default()
    };
    if let Ok(mut bm) = BlockMatcher::new(bm_p) {
        g.bench_function("bm", |b| {
            b.iter(|| bm.compute(&l.view(), &r.view(), &mut out.view_mut()))
        });
    }
    let p = SgmParams {
        num_disparities: nd,
        paths: SgmPaths::Five,
        ..Default::default()
    };
    if let Ok(mut m) = SgmMatcher::new(p) {
        g.bench_function("sgm5", |b| {
            b.iter(|| m.compute(&l.view(), &r.view(), &mut out.view_mut()))
        });
    }
    if let Ok(mut chk) = RowAlignmentChecker::new(RowAlignmentParams::default()) {
        g.bench_function("row_alignment", |b| {
            b.iter(|| chk.measure(&l.view(), &r.view()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
