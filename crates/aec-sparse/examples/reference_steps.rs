//! Writes a seeded coder's first sparse-coding steps as raw little-endian files, the reference
//! the Python binding is compared with bit for bit (`crates/aec-py/tests/test_sparse.py`).
//!
//! `cargo run --release -p aec-sparse --example reference_steps -- DIR SEED`
//!
//! The coder: 600 Gabor atoms (the paper's layout, `ChaCha8Rng::seed_from_u64(SEED)`), 10
//! atoms per patch, eta 0.5. Step `k` (0..3) encodes and learns from 225 patches of uniform
//! noise in [-1, 1) drawn from `ChaCha8Rng::seed_from_u64(SEED + 1)`. Files: `dictionary0.f32`
//! (before), per step `x{k}.f32` (256 x 225 column-major), `indices{k}.i64` and
//! `coefficients{k}.f32` (225 x 10, -1 / 0 past a patch's last atom), `residual{k}.f32`,
//! `error{k}.f32`, and `dictionary3.f32` (after the three steps).

use std::fs;
use std::path::{Path, PathBuf};

use aec_sparse::{
    Dictionary, DictionaryLearner, Encoder, GaborInit, SparseCoder, SparseCoderParams,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn write(dir: &Path, name: &str, bytes: Vec<u8>) -> std::io::Result<()> {
    fs::write(dir.join(name), bytes)
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (Some(dir), Some(seed)) = (args.next(), args.next()) else {
        return Err("usage: reference_steps DIR SEED".into());
    };
    let dir = PathBuf::from(dir);
    let seed: u64 = seed.parse()?;
    fs::create_dir_all(&dir)?;
    let dictionary = Dictionary::gabor(
        600,
        &GaborInit::default(),
        &mut ChaCha8Rng::seed_from_u64(seed),
    )?;
    let params = SparseCoderParams::new()
        .atoms_per_patch(10)
        .learning_rate(0.5)
        .check()?;
    let mut coder = SparseCoder::new(dictionary, &params)?;
    write(
        &dir,
        "dictionary0.f32",
        f32_bytes(coder.dictionary().as_slice()),
    )?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed + 1);
    let (n, p, l) = (256, 225, 10);
    for k in 0..3 {
        let x: Vec<f32> = (0..n * p).map(|_| rng.random_range(-1.0f32..1.0)).collect();
        let info = coder.encode(&x, p)?;
        let mut indices = vec![-1i64; p * l];
        let mut coefficients = vec![0.0f32; p * l];
        for j in 0..p {
            let (atoms, coefs) = coder.code().patch(j);
            for (i, (&a, &c)) in atoms.iter().zip(coefs).enumerate() {
                indices[j * l + i] = a as i64;
                coefficients[j * l + i] = c;
            }
        }
        write(&dir, &format!("x{k}.f32"), f32_bytes(&x))?;
        write(
            &dir,
            &format!("indices{k}.i64"),
            indices.iter().flat_map(|v| v.to_le_bytes()).collect(),
        )?;
        write(
            &dir,
            &format!("coefficients{k}.f32"),
            f32_bytes(&coefficients),
        )?;
        write(
            &dir,
            &format!("residual{k}.f32"),
            f32_bytes(coder.residual()),
        )?;
        write(
            &dir,
            &format!("error{k}.f32"),
            f32_bytes(&[info.reconstruction_error]),
        )?;
        coder.learn()?;
    }
    write(
        &dir,
        "dictionary3.f32",
        f32_bytes(coder.dictionary().as_slice()),
    )?;
    Ok(())
}
