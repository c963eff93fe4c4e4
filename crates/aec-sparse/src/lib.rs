//! Sparse coding for any patch data (Lelais et al. 2019, section 2.4).
//!
//! # The big picture
//!
//! A [`Dictionary`] holds `K` unit-norm atoms `phi_i` of dimension `n` (column-major `n x K`
//! `f32`). A [`SparseCoder`] approximates every patch `p_j` of a batch by `L` matching-pursuit
//! steps, `p^_j = sum_i kappa_i^j phi_i` (eq. 1), measures the reconstruction error
//! `E_S = sum_j ||p_j - p^_j||^2 / ||p_j||^2` (eq. 2), learns the dictionary by eq. 7
//! (`D += eta R Coef^T / P`, then every atom back to unit norm), and gives the state features
//! (per atom the mean squared coefficient) that the AEC reinforcement learner sees.
//!
//! In AEC, `K = 600`, `n = 256` (binocular spatio-temporal 8 x 8 patches
//! `[left_t, right_t, left_t-1, right_t-1]`), `P = 49` (coarse) or `225` (fine), `L = 10`,
//! `eta = 0.5`; but nothing here is tied to that layout: any `n x P` patch batch works, through
//! the small [`Encoder`] and [`DictionaryLearner`] traits.
//!
//! # Speed
//!
//! The pursuit is batched with the Gram trick: `C = D^T X` once (an AVX-512 or AVX2 kernel over
//! 32-atom panels of `D` packed one at a time; faer's GEMM on the portable path or with a
//! parallel [`Par`]), then per iteration `i* = argmax |C[:, j]|` and
//! `C[:, j] -= G[:, i*] C[i*, j]` with `G = D^T D`, in one fused explicit-SIMD pass (AVX-512 or
//! AVX2 + FMA by run-time detection, portable fallback). The residual and the dictionary update touch only the
//! `L` chosen atoms per patch. The dense buffers are 64-byte aligned and the columns of `C` and
//! `G` padded to whole cache lines. `G` is not recomputed
//! after each learning step (that would cost `2 K^2 n` flops): since `D^T R` is exactly the
//! pursuit's final `C`, the new Gram matrix is `S (G + H + H^T) S` with a sparse `H` (see
//! `docs/sparse-coding.md`), and `G` is recomputed exactly every
//! [`SparseCoderParams::gram_refresh_interval`] steps. After a warm-up encode nothing allocates.
//! `docs/PERFORMANCE.md` has the measured numbers.
//!
//! # Determinism and checkpoints
//!
//! Initialisation draws from the RNG you pass (use a seeded `rand_chacha` generator).
//! [`SparseCoder`] is serde-serialisable with its incrementally updated Gram matrix and refresh
//! counter, so a resumed run is bit-identical to an uninterrupted one (same machine, same
//! instruction set).
//!
//! # Example: learn a dictionary from 8 x 8 patches of a procedural image
//!
//! ```
//! use aec_sparse::{Dictionary, DictionaryLearner, Encoder, GaborInit, SparseCoder, SparseCoderParams};
//! use rand::{RngExt, SeedableRng};
//! use rand_chacha::ChaCha8Rng;
//!
//! let mut rng = ChaCha8Rng::seed_from_u64(1);
//! // A 64 x 64 image of random axis-aligned rectangles ("dead leaves"-like, strong edges).
//! let side = 64;
//! let mut image = vec![0.0f32; side * side];
//! for _ in 0..60 {
//!     let (x0, y0) = (rng.random_range(0..side), rng.random_range(0..side));
//!     let (w, h) = (rng.random_range(2..24), rng.random_range(2..24));
//!     let v = rng.random_range(-1.0f32..1.0);
//!     for y in y0..(y0 + h).min(side) {
//!         image[y * side..y * side + (x0 + w).min(side)][x0..].fill(v);
//!     }
//! }
//! // Random 8 x 8 patches, zero mean and unit norm, column-major 64 x P.
//! let sample = |rng: &mut ChaCha8Rng, p: usize| -> Vec<f32> {
//!     let mut out = Vec::with_capacity(64 * p);
//!     while out.len() < 64 * p {
//!         let (x0, y0) = (rng.random_range(0..side - 8), rng.random_range(0..side - 8));
//!         let patch: Vec<f32> = (0..64).map(|k| image[(y0 + k / 8) * side + x0 + k % 8]).collect();
//!         let mean = patch.iter().sum::<f32>() / 64.0;
//!         let norm = patch.iter().map(|v| (v - mean) * (v - mean)).sum::<f32>().sqrt();
//!         if norm > 1e-3 {
//!             out.extend(patch.iter().map(|v| (v - mean) / norm));
//!         }
//!     }
//!     out
//! };
//!
//! // 100 Gabor atoms of one 8 x 8 sub-field, 3 atoms per patch.
//! let gabor = GaborInit { subfields: 1, side: 8, ..GaborInit::default() };
//! let dictionary = Dictionary::gabor(100, &gabor, &mut rng)?;
//! let params = SparseCoderParams::new().atoms_per_patch(3).learning_rate(0.5);
//! let mut coder = SparseCoder::new(dictionary, &params.check()?)?;
//!
//! let test = sample(&mut rng, 200);
//! let before = coder.encode(&test, 200)?.reconstruction_error / 200.0;
//! for _ in 0..300 {
//!     let batch = sample(&mut rng, 50);
//!     coder.encode_and_learn(&batch, 50)?;
//! }
//! let after = coder.encode(&test, 200)?.reconstruction_error / 200.0;
//! println!("mean error per patch: {before:.3} -> {after:.3}");
//! assert!(after < 0.8 * before);
//!
//! // The state features: mean squared coefficient per atom.
//! let mut features = vec![0.0; coder.n_features()];
//! coder.features(&mut features)?;
//! # Ok::<(), aec_sparse::SparseError>(())
//! ```
#![warn(missing_docs)]

mod aligned;
mod coder;
mod dictionary;
mod error;
mod simd;

/// A 64-byte-aligned `f32` buffer: give [`Encoder::encode`] patches in one and its loads never
/// split a cache line.
pub use aligned::AlignedVec;
pub use coder::{
    DictionaryLearner, EncodeInfo, Encoder, LearnInfo, SparseCode, SparseCoder, SparseCoderParams,
    SparseCoderValidParams,
};
pub use dictionary::{Dictionary, DictionaryInit, DictionaryParams, GaborInit};
pub use error::{DictionaryError, Result, SparseCoderParamsError, SparseError};
/// faer's parallelism setting, taken by [`SparseCoder::set_par`].
pub use faer::Par;
