//! Descriptor matching: brute-force Hamming (hardware popcount when the CPU has it) and L2,
//! k-nearest neighbours, a distance threshold, Lowe's ratio test, cross-checking and windowed
//! matching (candidates only near a predicted position).
//!
//! Queries are split into fixed chunks of [`CHUNK`] run with rayon; each query's result depends
//! only on the query, so the output is identical for any thread count. Ties are broken by the
//! lower train index (the first one met, as OpenCV's `BFMatcher`).

use std::sync::OnceLock;

use rayon::prelude::*;

use crate::{Descriptor, FeaturesError};

/// Queries per rayon task: 64 queries × 2000 train descriptors is ~0.1 ms of work.
pub const CHUNK: usize = 64;

/// One correspondence: `query[query] ↔ train[train]` at `distance` (bits for Hamming,
/// Euclidean for L2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// Index into the query set.
    pub query: usize,
    /// Index into the train set.
    pub train: usize,
    /// Descriptor distance.
    pub distance: f32,
}

/// Hamming distance of two 256-bit descriptors (portable `count_ones`).
#[inline]
#[must_use]
pub fn hamming(a: &Descriptor, b: &Descriptor) -> u32 {
    (a[0] ^ b[0]).count_ones()
        + (a[1] ^ b[1]).count_ones()
        + (a[2] ^ b[2]).count_ones()
        + (a[3] ^ b[3]).count_ones()
}

fn have_popcnt() -> bool {
    static F: OnceLock<bool> = OnceLock::new();
    *F.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            std::is_x86_feature_detected!("popcnt")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}

/// Best `k` (distance, index) pairs of `q` against all of `train`, ascending, ties to the lower
/// index. `k` is small (≤ 8 in practice): insertion into a sorted array.
#[inline(always)]
fn knn_body(q: &Descriptor, train: &[Descriptor], k: usize, out: &mut Vec<(u32, usize)>) {
    out.clear();
    if k == 2 {
        let (mut d0, mut i0, mut d1, mut i1) = (u32::MAX, usize::MAX, u32::MAX, usize::MAX);
        for (j, t) in train.iter().enumerate() {
            let d = hamming(q, t);
            if d < d1 {
                if d < d0 {
                    (d1, i1) = (d0, i0);
                    (d0, i0) = (d, j);
                } else {
                    (d1, i1) = (d, j);
                }
            }
        }
        if i0 != usize::MAX {
            out.push((d0, i0));
        }
        if i1 != usize::MAX {
            out.push((d1, i1));
        }
        return;
    }
    for (j, t) in train.iter().enumerate() {
        let d = hamming(q, t);
        if out.len() == k && d >= out[k - 1].0 {
            continue;
        }
        let pos = out.partition_point(|&(dd, _)| dd <= d);
        if out.len() == k {
            out.pop();
        }
        out.insert(pos, (d, j));
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "popcnt")]
fn knn_popcnt(q: &Descriptor, train: &[Descriptor], k: usize, out: &mut Vec<(u32, usize)>) {
    knn_body(q, train, k, out);
}

fn knn_scalar(q: &Descriptor, train: &[Descriptor], k: usize, out: &mut Vec<(u32, usize)>) {
    knn_body(q, train, k, out);
}

/// Which Hamming kernel to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HammingKernel {
    /// Portable bit counting.
    Scalar,
    /// `popcnt` when the CPU has it.
    Auto,
}

fn knn_one(
    kernel: HammingKernel,
    q: &Descriptor,
    train: &[Descriptor],
    k: usize,
    out: &mut Vec<(u32, usize)>,
) {
    #[cfg(target_arch = "x86_64")]
    if kernel == HammingKernel::Auto && have_popcnt() {
        // SAFETY: popcnt support was probed at runtime.
        unsafe { knn_popcnt(q, train, k, out) };
        return;
    }
    let _ = kernel;
    knn_scalar(q, train, k, out);
}

/// For each query, its `k` nearest train descriptors by Hamming distance (ascending).
#[must_use]
pub fn knn_hamming(query: &[Descriptor], train: &[Descriptor], k: usize) -> Vec<Vec<Match>> {
    knn_hamming_with(HammingKernel::Auto, query, train, k)
}

/// [`knn_hamming`] with an explicit kernel (tests and benches compare them).
#[must_use]
pub fn knn_hamming_with(
    kernel: HammingKernel,
    query: &[Descriptor],
    train: &[Descriptor],
    k: usize,
) -> Vec<Vec<Match>> {
    if k == 0 {
        return vec![Vec::new(); query.len()];
    }
    query
        .par_chunks(CHUNK)
        .enumerate()
        .flat_map_iter(|(c, qs)| {
            let mut buf = Vec::with_capacity(k + 1);
            qs.iter()
                .enumerate()
                .map(|(i, q)| {
                    knn_one(kernel, q, train, k, &mut buf);
                    buf.iter()
                        .map(|&(d, j)| Match {
                            query: c * CHUNK + i,
                            train: j,
                            distance: d as f32,
                        })
                        .collect::<Vec<_>>()
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// For each query its nearest train descriptor (empty train → no matches).
#[must_use]
pub fn match_hamming(query: &[Descriptor], train: &[Descriptor]) -> Vec<Match> {
    knn_hamming(query, train, 1).into_iter().flatten().collect()
}

/// Lowe's ratio test on 2-NN lists: keeps the best match when `d0 < ratio · d1` (a query with a
/// single candidate is kept).
#[must_use]
pub fn ratio_test(knn: &[Vec<Match>], ratio: f32) -> Vec<Match> {
    knn.iter()
        .filter_map(|m| match m.as_slice() {
            [a] => Some(*a),
            [a, b, ..] if a.distance < ratio * b.distance => Some(*a),
            _ => None,
        })
        .collect()
}

/// Keeps matches whose distance is at most `max_distance`.
#[must_use]
pub fn filter_distance(matches: &[Match], max_distance: f32) -> Vec<Match> {
    matches
        .iter()
        .copied()
        .filter(|m| m.distance <= max_distance)
        .collect()
}

/// Mutual nearest neighbours: `q → t` is kept when `t`'s nearest query is `q`.
#[must_use]
pub fn cross_check_hamming(query: &[Descriptor], train: &[Descriptor]) -> Vec<Match> {
    let fwd = match_hamming(query, train);
    let bwd = match_hamming(train, query);
    fwd.into_iter()
        .filter(|m| bwd.get(m.train).is_some_and(|b| b.train == m.query))
        .collect()
}

/// Keeps only the matches of `matches` that are mutual with `backward` (train → query best
/// matches, indexed by train): the cross-check for any matcher.
#[must_use]
pub fn mutual(matches: &[Match], backward: &[Match]) -> Vec<Match> {
    let mut best_back = vec![usize::MAX; backward.iter().map(|m| m.query + 1).max().unwrap_or(0)];
    for b in backward {
        best_back[b.query] = b.train;
    }
    matches
        .iter()
        .copied()
        .filter(|m| best_back.get(m.train) == Some(&m.query))
        .collect()
}

/// k-NN by Euclidean distance for `f32` descriptors stored row-major, `dim` values each.
///
/// # Errors
/// [`FeaturesError::DescriptorLength`] when a buffer is not a multiple of `dim` or `dim` is 0.
pub fn knn_l2(
    query: &[f32],
    train: &[f32],
    dim: usize,
    k: usize,
) -> Result<Vec<Vec<Match>>, FeaturesError> {
    if dim == 0 || !query.len().is_multiple_of(dim) || !train.len().is_multiple_of(dim) {
        return Err(FeaturesError::DescriptorLength {
            a: query.len(),
            b: train.len(),
        });
    }
    let out = query
        .par_chunks(dim * CHUNK)
        .enumerate()
        .flat_map_iter(|(c, qs)| {
            qs.chunks_exact(dim)
                .enumerate()
                .map(|(i, q)| {
                    let mut best: Vec<(f32, usize)> = Vec::with_capacity(k + 1);
                    for (j, t) in train.chunks_exact(dim).enumerate() {
                        let d: f32 = q.iter().zip(t).map(|(a, b)| (a - b) * (a - b)).sum();
                        if best.len() == k && d >= best[k - 1].0 {
                            continue;
                        }
                        let pos = best.partition_point(|&(dd, _)| dd <= d);
                        best.insert(pos, (d, j));
                        best.truncate(k);
                    }
                    best.into_iter()
                        .map(|(d, j)| Match {
                            query: c * CHUNK + i,
                            train: j,
                            distance: d.sqrt(),
                        })
                        .collect::<Vec<_>>()
                })
                .collect::<Vec<_>>()
        })
        .collect();
    Ok(out)
}

/// Windowed k-NN: for query `i`, only train descriptors whose point lies within `radius_px` of
/// `predicted[i]` are candidates (a uniform grid of cell `radius_px` over the train points
/// finds them). Used for tracking and stereo, where the motion is roughly known.
///
/// # Errors
/// [`FeaturesError::DescriptorLength`] when `query`/`predicted` or `train`/`train_pts` differ in
/// length; [`FeaturesError::InvalidParam`] for a radius that is not finite and positive.
pub fn knn_hamming_windowed(
    query: &[Descriptor],
    predicted: &[(f32, f32)],
    train: &[Descriptor],
    train_pts: &[(f32, f32)],
    radius_px: f32,
    k: usize,
) -> Result<Vec<Vec<Match>>, FeaturesError> {
    if query.len() != predicted.len() {
        return Err(FeaturesError::DescriptorLength {
            a: query.len(),
            b: predicted.len(),
        });
    }
    if train.len() != train_pts.len() {
        return Err(FeaturesError::DescriptorLength {
            a: train.len(),
            b: train_pts.len(),
        });
    }
    if !(radius_px.is_finite() && radius_px > 0.0) {
        return Err(FeaturesError::InvalidParam {
            name: "radius_px",
            got: radius_px.to_string(),
            expected: "finite and > 0",
        });
    }
    let cell = |v: f32| (v / radius_px).floor() as i64;
    let mut grid: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
    for (j, &(x, y)) in train_pts.iter().enumerate() {
        grid.entry((cell(x), cell(y))).or_default().push(j);
    }
    let r2 = radius_px * radius_px;
    let out = query
        .par_iter()
        .zip(predicted.par_iter())
        .enumerate()
        .map(|(i, (q, &(px, py)))| {
            let mut best: Vec<(u32, usize)> = Vec::with_capacity(k + 1);
            let (cx, cy) = (cell(px), cell(py));
            let mut cands: Vec<usize> = Vec::new();
            for gy in cy - 1..=cy + 1 {
                for gx in cx - 1..=cx + 1 {
                    if let Some(v) = grid.get(&(gx, gy)) {
                        cands.extend(v.iter().copied().filter(|&j| {
                            let (x, y) = train_pts[j];
                            (x - px) * (x - px) + (y - py) * (y - py) <= r2
                        }));
                    }
                }
            }
            cands.sort_unstable();
            for j in cands {
                let d = hamming(q, &train[j]);
                if best.len() == k && d >= best[k - 1].0 {
                    continue;
                }
                let pos = best.partition_point(|&(dd, _)| dd <= d);
                best.insert(pos, (d, j));
                best.truncate(k);
            }
            best.into_iter()
                .map(|(d, j)| Match {
                    query: i,
                    train: j,
                    distance: d as f32,
                })
                .collect()
        })
        .collect();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn descs(n: usize, seed: u64) -> Vec<Descriptor> {
        let mut s = seed;
        let mut next = || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        (0..n).map(|_| [next(), next(), next(), next()]).collect()
    }

    /// Brute-force k-NN equals a sort of all distances, for both kernels and k = 1, 2, 5.
    #[test]
    fn knn_equals_full_sort() {
        let q = descs(70, 1);
        let t = descs(90, 2);
        for k in [1, 2, 5] {
            for kernel in [HammingKernel::Scalar, HammingKernel::Auto] {
                let got = knn_hamming_with(kernel, &q, &t, k);
                for (i, m) in got.iter().enumerate() {
                    let mut all: Vec<(u32, usize)> = t
                        .iter()
                        .enumerate()
                        .map(|(j, d)| (hamming(&q[i], d), j))
                        .collect();
                    all.sort();
                    let want: Vec<_> = all[..k].iter().map(|&(d, j)| (d as f32, j)).collect();
                    let have: Vec<_> = m.iter().map(|m| (m.distance, m.train)).collect();
                    assert_eq!(have, want, "k {k} q {i}");
                }
            }
        }
    }

    /// A train set holding noisy copies of the queries: the ratio test and cross-check keep
    /// exactly the true pairs (random 256-bit strings are ~128 bits apart; copies ≤ 20).
    #[test]
    fn ratio_and_cross_check_find_planted_pairs() {
        let q = descs(50, 3);
        let mut t = descs(100, 4);
        for i in 0..50 {
            let mut d = q[i];
            d[0] ^= (1u64 << (i % 60)) | 0b1011;
            t[2 * i] = d;
        }
        let r = ratio_test(&knn_hamming(&q, &t, 2), 0.8);
        assert_eq!(r.len(), 50);
        assert!(r.iter().all(|m| m.train == 2 * m.query));
        let c = cross_check_hamming(&q, &t);
        assert_eq!(c.len(), 50);
        assert!(filter_distance(&c, 4.0).iter().all(|m| m.distance <= 4.0));
        let m2 = mutual(&match_hamming(&q, &t), &match_hamming(&t, &q));
        assert_eq!(m2, c);
    }

    #[test]
    fn windowed_only_considers_nearby_points() -> Result<(), FeaturesError> {
        let q = descs(1, 5);
        let t = vec![q[0], descs(1, 6)[0]];
        // The exact copy is far away: the window must return the other one.
        let m = knn_hamming_windowed(
            &q,
            &[(10.0, 10.0)],
            &t,
            &[(100.0, 100.0), (12.0, 9.0)],
            5.0,
            2,
        )?;
        assert_eq!(m[0].len(), 1);
        assert_eq!(m[0][0].train, 1);
        assert!(knn_hamming_windowed(&q, &[(0.0, 0.0)], &t, &[(0.0, 0.0)], 5.0, 2).is_err());
        Ok(())
    }

    #[test]
    fn l2_knn_finds_nearest() -> Result<(), FeaturesError> {
        let train = [0.0f32, 0.0, 3.0, 4.0, 1.0, 1.0];
        let m = knn_l2(&[0.9, 1.2], &train, 2, 2)?;
        assert_eq!(m[0][0].train, 2);
        assert!((m[0][0].distance - (0.01f32 + 0.04).sqrt()).abs() < 1e-6);
        assert_eq!(m[0][1].train, 0);
        assert!(knn_l2(&[1.0], &train, 2, 1).is_err());
        Ok(())
    }
}
