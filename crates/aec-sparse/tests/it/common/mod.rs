//! Shared test helpers: random data and the naive matching-pursuit reference.
#![allow(dead_code)] // each test binary uses a subset

use aec_sparse::Dictionary;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A standard-normal-ish value (sum of uniforms; the shape does not matter for these tests).
fn noise(rng: &mut ChaCha8Rng) -> f32 {
    (0..4).map(|_| rng.random_range(-1.0f32..1.0)).sum()
}

/// A random unit-norm dictionary.
pub fn random_dictionary(rng: &mut ChaCha8Rng, n: usize, k: usize) -> Dictionary {
    let data: Vec<f32> = (0..n * k).map(|_| noise(rng)).collect();
    Dictionary::from_column_major(n, k, data).unwrap()
}

/// Random patches, each zero mean and unit norm (as AEC's patches), column-major n x P.
pub fn random_patches(rng: &mut ChaCha8Rng, n: usize, p: usize) -> Vec<f32> {
    let mut x = Vec::with_capacity(n * p);
    for _ in 0..p {
        let col: Vec<f32> = (0..n).map(|_| noise(rng)).collect();
        let mean = col.iter().sum::<f32>() / n as f32;
        let norm = col.iter().map(|v| (v - mean).powi(2)).sum::<f32>().sqrt();
        x.extend(col.iter().map(|v| (v - mean) / norm));
    }
    x
}

/// Result of the naive reference pursuit on one patch.
pub struct NaiveMp {
    /// Distinct atoms with their accumulated coefficients, in first-pick order.
    pub merged: Vec<(usize, f32)>,
    /// Distinct atoms in first-pick order.
    pub first_pick_order: Vec<usize>,
    /// Smallest relative gap between the best and second-best |correlation| over iterations.
    pub min_relative_gap: f64,
    /// Final ||r||^2.
    pub residual_energy: f64,
}

/// Textbook matching pursuit in f64: recompute `D^T r` every iteration, pick the largest
/// |correlation|, subtract that atom's projection.
pub fn naive_mp(dict: &Dictionary, x: &[f32], l: usize) -> NaiveMp {
    let n = dict.dim();
    let mut r: Vec<f64> = x.iter().map(|&v| f64::from(v)).collect();
    let mut merged: Vec<(usize, f64)> = Vec::new();
    let mut gap = f64::INFINITY;
    for _ in 0..l {
        let corr: Vec<f64> = (0..dict.n_atoms())
            .map(|i| {
                dict.atom(i)
                    .iter()
                    .zip(&r)
                    .map(|(&d, &v)| f64::from(d) * v)
                    .sum()
            })
            .collect();
        let mut best = 0;
        for i in 0..corr.len() {
            if corr[i].abs() > corr[best].abs() {
                best = i;
            }
        }
        let second = (0..corr.len())
            .filter(|&i| i != best)
            .map(|i| corr[i].abs())
            .fold(0.0, f64::max);
        gap = gap.min((corr[best].abs() - second) / corr[best].abs().max(1e-30));
        let c = corr[best];
        match merged.iter_mut().find(|e| e.0 == best) {
            Some(e) => e.1 += c,
            None => merged.push((best, c)),
        }
        for (v, &d) in r.iter_mut().zip(dict.atom(best)) {
            *v -= c * f64::from(d);
        }
        debug_assert_eq!(r.len(), n);
    }
    NaiveMp {
        first_pick_order: merged.iter().map(|e| e.0).collect(),
        merged: merged.iter().map(|&(a, c)| (a, c as f32)).collect(),
        min_relative_gap: gap,
        residual_energy: r.iter().map(|v| v * v).sum(),
    }
}

/// A seeded RNG.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}
