//! The fast pursuit against a naive matching pursuit, residual monotonicity, typed errors.

use crate::common::{naive_mp, random_dictionary, random_patches};
use aec_sparse::{
    Dictionary, DictionaryError, Encoder, SparseCoder, SparseCoderParams, SparseCoderParamsError,
    SparseError,
};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The Gram-trick pursuit picks the same atoms as the textbook MP (which recomputes `D^T r`
/// every iteration) and gives the same coefficients, on the paper's shapes and a small one.
#[test]
fn fast_pursuit_matches_naive_mp() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut compared = 0usize;
    for &(n, k, p, l) in &[
        (256usize, 600usize, 49usize, 10usize),
        (256, 600, 225, 10),
        (16, 40, 30, 5),
    ] {
        let dict = random_dictionary(&mut rng, n, k);
        let x = random_patches(&mut rng, n, p);
        let mut coder = SparseCoder::new(
            dict.clone(),
            &SparseCoderParams::new().atoms_per_patch(l).check().unwrap(),
        )
        .unwrap();
        let info = coder.encode(&x, p).unwrap();
        let mut naive_err = 0.0f64;
        for j in 0..p {
            let xj = &x[j * n..(j + 1) * n];
            let reference = naive_mp(&dict, xj, l);
            naive_err +=
                reference.residual_energy / xj.iter().map(|&v| f64::from(v).powi(2)).sum::<f64>();
            // A genuine near-tie in the f64 reference may legitimately be resolved differently in
            // f32; on random data that is rare, and the check below requires exact agreement
            // except there.
            if reference.min_relative_gap < 1e-4 {
                continue;
            }
            let (atoms, coefs) = coder.code().patch(j);
            let mut fast: Vec<(usize, f32)> =
                atoms.iter().copied().zip(coefs.iter().copied()).collect();
            let mut slow = reference.merged.clone();
            fast.sort_by_key(|e| e.0);
            slow.sort_by_key(|e| e.0);
            assert_eq!(fast.len(), slow.len(), "support size, patch {j}");
            for ((fa, fc), (sa, sc)) in fast.iter().zip(&slow) {
                assert_eq!(fa, sa, "atom choice, patch {j}");
                assert!(
                    (fc - sc).abs() < 1e-4,
                    "coefficient of atom {fa}, patch {j}: {fc} vs {sc}"
                );
            }
            // The first-pick order is kept too.
            assert_eq!(
                atoms,
                &reference.first_pick_order[..],
                "pick order, patch {j}"
            );
            compared += 1;
        }
        assert!(
            (f64::from(info.reconstruction_error) - naive_err).abs() < 1e-3 * naive_err.max(1.0)
        );
    }
    assert!(compared > 280, "too few patches compared: {compared}");
}

/// Eq. 2 from the explicit residual; `features` are the mean squared coefficients; the
/// reconstruction from the code equals `X - R`.
#[test]
fn info_features_and_reconstruction_are_consistent() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (n, k, p) = (64, 120, 37);
    let dict = random_dictionary(&mut rng, n, k);
    let mut x = random_patches(&mut rng, n, p);
    x[5 * n..6 * n].fill(0.0); // a zero patch contributes 0, not NaN
    let mut coder = SparseCoder::new(
        dict,
        &SparseCoderParams::new().atoms_per_patch(6).check().unwrap(),
    )
    .unwrap();
    let info = coder.encode(&x, p).unwrap();
    let mut recon = vec![0.0; n * p];
    coder
        .dictionary()
        .reconstruct(coder.code(), &mut recon)
        .unwrap();
    let mut err = 0.0f64;
    let mut energy = 0.0f64;
    for j in 0..p {
        let (xs, rs) = (&x[j * n..(j + 1) * n], &recon[j * n..(j + 1) * n]);
        let rr: f64 = xs
            .iter()
            .zip(rs)
            .map(|(&a, &b)| f64::from(a - b).powi(2))
            .sum();
        let xx: f64 = xs.iter().map(|&a| f64::from(a).powi(2)).sum();
        energy += rr;
        if xx > 0.0 {
            err += rr / xx;
        }
        for ((&a, &b), &r) in xs.iter().zip(rs).zip(&coder.residual()[j * n..(j + 1) * n]) {
            assert!((a - b - r).abs() < 1e-5);
        }
    }
    assert!(info.reconstruction_error.is_finite());
    assert!((f64::from(info.reconstruction_error) - err).abs() < 1e-4 * err);
    assert!((f64::from(info.residual_energy) - energy).abs() < 1e-4 * energy);

    let mut feats = vec![0.0; k];
    coder.features(&mut feats).unwrap();
    let mut expect = vec![0.0f64; k];
    for j in 0..p {
        let (a, c) = coder.code().patch(j);
        for (&a, &c) in a.iter().zip(c) {
            expect[a] += f64::from(c).powi(2) / p as f64;
        }
    }
    for (f, e) in feats.iter().zip(&expect) {
        assert!((f64::from(*f) - e).abs() < 1e-5);
    }
    assert!(matches!(
        coder.features(&mut [0.0; 3]),
        Err(SparseError::OutputLengthMismatch {
            expected: 120,
            actual: 3
        })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Residual energy never increases from one pursuit iteration to the next: encoding with
    /// `L = 1, 2, ...` atoms runs prefixes of the same pursuit, so the explicit residual energy
    /// must be non-increasing in `L` for every patch.
    #[test]
    fn residual_energy_never_increases(seed in any::<u64>(), n in 4usize..40, k in 8usize..80, p in 1usize..20) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let dict = random_dictionary(&mut rng, n, k);
        let x = random_patches(&mut rng, n, p);
        let max_l = k.min(12);
        let mut prev = vec![f32::INFINITY; p];
        for l in 1..=max_l {
            let mut coder = SparseCoder::new(dict.clone(), &SparseCoderParams::new().atoms_per_patch(l).check().unwrap()).unwrap();
            coder.encode(&x, p).unwrap();
            for (j, (r, last)) in coder.residual().chunks_exact(n).zip(prev.iter_mut()).enumerate() {
                let e: f32 = r.iter().map(|v| v * v).sum();
                prop_assert!(e <= *last * (1.0 + 1e-5) + 1e-7, "patch {} L {}: {} > {}", j, l, e, *last);
                *last = e;
            }
        }
    }
}

#[test]
fn typed_errors() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let dict = random_dictionary(&mut rng, 16, 8);
    assert_eq!(
        SparseCoderParams::new()
            .atoms_per_patch(0)
            .check()
            .unwrap_err(),
        SparseCoderParamsError::ZeroAtomsPerPatch
    );
    assert_eq!(
        SparseCoder::new(
            dict.clone(),
            &SparseCoderParams::new().atoms_per_patch(9).check().unwrap()
        )
        .unwrap_err(),
        SparseError::TooManyAtoms {
            atoms_per_patch: 9,
            n_atoms: 8
        }
    );
    assert!(matches!(
        SparseCoderParams::new().learning_rate(f32::NAN).check(),
        Err(SparseCoderParamsError::InvalidLearningRate(_))
    ));
    assert_eq!(
        SparseCoderParams::new()
            .learning_rate(-0.5)
            .check()
            .unwrap_err(),
        SparseCoderParamsError::InvalidLearningRate(-0.5)
    );
    assert_eq!(
        SparseCoderParams::new()
            .gram_refresh_interval(0)
            .check()
            .unwrap_err(),
        SparseCoderParamsError::ZeroGramRefreshInterval
    );

    let mut coder = SparseCoder::new(
        dict,
        &SparseCoderParams::new().atoms_per_patch(3).check().unwrap(),
    )
    .unwrap();
    assert_eq!(
        coder.encode(&[0.0; 16 * 3], 2).unwrap_err(),
        SparseError::PatchLengthMismatch {
            expected: 32,
            actual: 48
        }
    );
    assert_eq!(coder.encode(&[], 0).unwrap_err(), SparseError::ZeroPatches);
    let mut x = vec![0.1f32; 32];
    x[20] = f32::NAN;
    assert_eq!(
        coder.encode(&x, 2).unwrap_err(),
        SparseError::NonFiniteInput { index: 20 }
    );
    x[20] = f32::INFINITY;
    assert_eq!(
        coder.encode(&x, 2).unwrap_err(),
        SparseError::NonFiniteInput { index: 20 }
    );
    use aec_sparse::DictionaryLearner;
    assert_eq!(coder.learn().unwrap_err(), SparseError::NoEncodedBatch);
    x[20] = 0.3;
    coder.encode(&x, 2).unwrap();
    coder.learn().unwrap();
    // The batch was learned from: learning again would use correlations of the old dictionary.
    assert_eq!(coder.learn().unwrap_err(), SparseError::NoEncodedBatch);

    assert_eq!(
        Dictionary::from_column_major(4, 2, vec![1.0; 7]).unwrap_err(),
        DictionaryError::LengthMismatch {
            expected: 8,
            actual: 7
        }
    );
    assert_eq!(
        Dictionary::from_column_major(0, 2, vec![]).unwrap_err(),
        DictionaryError::ZeroDimension
    );
    assert_eq!(
        Dictionary::from_column_major(2, 0, vec![]).unwrap_err(),
        DictionaryError::ZeroAtoms
    );
    assert_eq!(
        Dictionary::from_column_major(2, 2, vec![1.0, 0.0, 0.0, 0.0]).unwrap_err(),
        DictionaryError::ZeroNormAtom { atom: 1 }
    );
    assert_eq!(
        Dictionary::from_column_major(2, 2, vec![1.0, f32::NAN, 0.0, 1.0]).unwrap_err(),
        DictionaryError::NonFinite { index: 1 }
    );
}
