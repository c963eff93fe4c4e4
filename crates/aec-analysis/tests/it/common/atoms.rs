//! Atoms built from chosen Gabors, shared by the fit tests and the `fit_timing` example.

use std::f64::consts::PI;

use aec_analysis::GaborParams;
use rand::{RngExt, SeedableRng as _};
use rand_chacha::ChaCha8Rng;

/// A Gabor drawn like the paper's initialisation (section 2.4; DESIGN.md, aec-sparse).
pub fn init_gabor(rng: &mut ChaCha8Rng) -> GaborParams {
    let lambda = rng.random_range(8.0 / 3.0..16.0);
    GaborParams {
        amplitude: 1.0,
        lambda,
        theta: rng.random_range(0.0..PI),
        psi: rng.random_range(0.0..2.0 * PI),
        sigma: 2.5,
        beta: lambda / (0.8 * 8.0),
        x_c: rng.random_range(8.0 / 3.0..8.0),
        y_c: rng.random_range(8.0 / 3.0..8.0),
    }
}

/// Four sub-fields rendered from `g`, the atom normalised to unit norm (as a dictionary holds it).
pub fn atom_from(g: [GaborParams; 4]) -> Vec<f32> {
    let mut v: Vec<f64> = g.iter().flat_map(|g| g.render(8)).collect();
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.iter_mut().for_each(|x| *x /= norm);
    v.into_iter().map(|x| x as f32).collect()
}

/// `n` unit-norm white-noise atoms of 256 values.
#[allow(dead_code)] // used by the example only
pub fn white_noise_atoms(n: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(256 * n);
    for _ in 0..n {
        let mut a: Vec<f64> = (0..256).map(|_| rng.random_range(-1.0..1.0)).collect();
        let norm = a.iter().map(|x| x * x).sum::<f64>().sqrt();
        a.iter_mut().for_each(|x| *x /= norm);
        out.extend(a.into_iter().map(|x| x as f32));
    }
    out
}
