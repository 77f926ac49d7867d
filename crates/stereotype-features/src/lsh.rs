//! Multi-probe LSH index for binary descriptors (Lv et al., VLDB 2007; the bit-sampling family
//! of OpenCV's `flann::LshIndexParams`): `tables` hash tables, each keyed by `key_bits` bits
//! sampled from the descriptor; a query probes its own bucket and every bucket at Hamming
//! distance 1 from its key (`probe_level = 1`), then ranks the candidates by exact distance.
//!
//! The sampled bits come from a fixed SplitMix64 stream, so the index is deterministic.

use std::collections::HashMap;

use crate::matcher::{Match, hamming};
use crate::{Descriptor, FeaturesError};

/// Parameters of [`LshIndex`] (defaults: OpenCV's recommended `table_number = 6`,
/// `key_size = 12`, `multi_probe_level = 1`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LshParams {
    /// Number of hash tables, 1..=64.
    pub tables: usize,
    /// Bits per key, 1..=24.
    pub key_bits: usize,
    /// 0: own bucket only; 1: also all buckets one bit away.
    pub probe_level: u8,
    /// Seed of the bit selection.
    pub seed: u64,
}

impl Default for LshParams {
    fn default() -> Self {
        Self {
            tables: 6,
            key_bits: 12,
            probe_level: 1,
            seed: 0x4C53_4821,
        }
    }
}

impl LshParams {
    /// Checks every range.
    ///
    /// # Errors
    /// [`FeaturesError::InvalidParam`] naming the field.
    pub fn validate(&self) -> Result<(), FeaturesError> {
        if !(1..=64).contains(&self.tables) {
            return Err(FeaturesError::InvalidParam {
                name: "tables",
                got: self.tables.to_string(),
                expected: "in 1..=64",
            });
        }
        if !(1..=24).contains(&self.key_bits) {
            return Err(FeaturesError::InvalidParam {
                name: "key_bits",
                got: self.key_bits.to_string(),
                expected: "in 1..=24",
            });
        }
        if self.probe_level > 1 {
            return Err(FeaturesError::InvalidParam {
                name: "probe_level",
                got: self.probe_level.to_string(),
                expected: "0 or 1",
            });
        }
        Ok(())
    }
}

/// An LSH index over a set of binary descriptors.
#[derive(Debug)]
pub struct LshIndex {
    params: LshParams,
    bits: Vec<Vec<u8>>,
    tables: Vec<HashMap<u32, Vec<u32>>>,
    data: Vec<Descriptor>,
}

impl LshIndex {
    /// Builds the index over `data` (copied).
    ///
    /// # Errors
    /// From [`LshParams::validate`].
    pub fn new(params: LshParams, data: &[Descriptor]) -> Result<Self, FeaturesError> {
        params.validate()?;
        let mut s = params.seed;
        let mut next = || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        let bits: Vec<Vec<u8>> = (0..params.tables)
            .map(|_| {
                // key_bits distinct bit positions out of 256 (partial Fisher–Yates).
                let mut all: Vec<u8> = (0..=255).collect();
                for i in 0..params.key_bits {
                    let j = i + (next() % (256 - i as u64)) as usize;
                    all.swap(i, j);
                }
                all.truncate(params.key_bits);
                all
            })
            .collect();
        let mut tables = vec![HashMap::<u32, Vec<u32>>::new(); params.tables];
        for (i, d) in data.iter().enumerate() {
            for (t, b) in tables.iter_mut().zip(&bits) {
                t.entry(key(d, b)).or_default().push(i as u32);
            }
        }
        Ok(Self {
            params,
            bits,
            tables,
            data: data.to_vec(),
        })
    }

    /// Approximate k-NN of one descriptor (ascending distance; may return fewer than `k`).
    #[must_use]
    pub fn knn(&self, q: &Descriptor, k: usize) -> Vec<Match> {
        let mut seen = vec![false; self.data.len()];
        let mut best: Vec<(u32, usize)> = Vec::with_capacity(k + 1);
        let mut visit = |ids: &[u32], best: &mut Vec<(u32, usize)>| {
            for &id in ids {
                let j = id as usize;
                if std::mem::replace(&mut seen[j], true) {
                    continue;
                }
                let d = hamming(q, &self.data[j]);
                if best.len() == k && d >= best[k - 1].0 {
                    continue;
                }
                let pos = best.partition_point(|&(dd, jj)| (dd, jj) <= (d, j));
                best.insert(pos, (d, j));
                best.truncate(k);
            }
        };
        for (t, b) in self.tables.iter().zip(&self.bits) {
            let kq = key(q, b);
            if let Some(v) = t.get(&kq) {
                visit(v, &mut best);
            }
            if self.params.probe_level >= 1 {
                for bit in 0..self.params.key_bits {
                    if let Some(v) = t.get(&(kq ^ (1 << bit))) {
                        visit(v, &mut best);
                    }
                }
            }
        }
        best.into_iter()
            .map(|(d, j)| Match {
                query: 0,
                train: j,
                distance: d as f32,
            })
            .collect()
    }

    /// [`Self::knn`] for every query (with `query` indices filled in).
    #[must_use]
    pub fn knn_batch(&self, queries: &[Descriptor], k: usize) -> Vec<Vec<Match>> {
        use rayon::prelude::*;
        queries
            .par_iter()
            .enumerate()
            .map(|(i, q)| {
                let mut m = self.knn(q, k);
                for x in &mut m {
                    x.query = i;
                }
                m
            })
            .collect()
    }
}

fn key(d: &Descriptor, bits: &[u8]) -> u32 {
    let mut k = 0u32;
    for (i, &b) in bits.iter().enumerate() {
        let v = (d[usize::from(b >> 6)] >> (b & 63)) & 1;
        k |= (v as u32) << i;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::matcher::knn_hamming;

    /// Planted near-duplicates (≤ 8 bits flipped) are found by the index for at least 95 % of
    /// queries: with 6 tables of 12 bits and 1-bit probing, a pair differing in 8 of 256 bits
    /// collides in a table with p ≈ P(≤1 of 12 sampled bits flipped) ≈ 0.97, so missing all 6
    /// tables has probability ≈ 1e-9; the 95 % bar leaves room for the seed.
    #[test]
    fn lsh_finds_planted_neighbours() -> Result<(), FeaturesError> {
        let mut s = 9u64;
        let mut next = || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        };
        let data: Vec<Descriptor> = (0..2000)
            .map(|_| [next(), next(), next(), next()])
            .collect();
        let queries: Vec<Descriptor> = (0..200)
            .map(|i| {
                let mut d = data[i * 10];
                for b in 0..8 {
                    let bit = (next() % 256) as usize;
                    d[bit / 64] ^= 1 << (bit % 64);
                    let _ = b;
                }
                d
            })
            .collect();
        let idx = LshIndex::new(LshParams::default(), &data)?;
        let approx = idx.knn_batch(&queries, 2);
        let exact = knn_hamming(&queries, &data, 1);
        let hits = approx
            .iter()
            .zip(&exact)
            .filter(|(a, e)| a.first().map(|m| m.train) == Some(e[0].train))
            .count();
        assert!(hits >= 190, "{hits}/200");
        assert!(
            LshIndex::new(
                LshParams {
                    key_bits: 0,
                    ..Default::default()
                },
                &data
            )
            .is_err()
        );
        Ok(())
    }
}
