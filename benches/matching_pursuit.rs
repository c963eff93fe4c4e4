//! Matching pursuit and the full sparse-coding step of AEC (section 2.4) at the paper's shapes:
//! K = 600 atoms of n = 256, P = 49 (coarse) and P = 225 (fine) patches, 10 atoms per patch,
//! learning rate 0.5, single thread (`Par::Seq`). The "full step" is encode + learn + the Gram
//! upkeep (incremental update, exact refresh every 1000 steps as in the defaults). Seeded data:
//! white-noise dictionaries and zero-mean unit-norm random patches, like
//! `../shared/bench/mp_numpy.py`, with 8 pre-generated batches rotated.
//!
//! `cargo bench --bench matching_pursuit` (add `-- --measurement-time 2` for a quick run).

use std::hint::black_box;

use aec::sparse::{Dictionary, DictionaryLearner, Encoder, SparseCoder, SparseCoderParams};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N: usize = 256;
const BATCHES: usize = 8;

fn patches(rng: &mut ChaCha8Rng, p: usize) -> Vec<f32> {
    let mut x = Vec::with_capacity(N * p);
    for _ in 0..p {
        let col: Vec<f32> = (0..N)
            .map(|_| (0..4).map(|_| rng.random_range(-1.0f32..1.0)).sum())
            .collect();
        let mean = col.iter().sum::<f32>() / N as f32;
        let norm = col
            .iter()
            .map(|v| (v - mean) * (v - mean))
            .sum::<f32>()
            .sqrt();
        x.extend(col.iter().map(|v| (v - mean) / norm));
    }
    x
}

fn coder(rng: &mut ChaCha8Rng, k: usize) -> SparseCoder {
    let dict = Dictionary::white_noise(k, N, rng).expect("valid shape");
    SparseCoder::new(
        dict,
        &SparseCoderParams::default().check().expect("valid params"),
    )
    .expect("valid params")
}

fn pool(rng: &mut ChaCha8Rng, p: usize) -> Vec<Vec<f32>> {
    (0..BATCHES).map(|_| patches(rng, p)).collect()
}

fn encode(c: &mut Criterion) {
    let mut g = c.benchmark_group("encode");
    for p in [49usize, 225] {
        let mut rng = ChaCha8Rng::seed_from_u64(p as u64);
        let mut sc = coder(&mut rng, 600);
        let xs = pool(&mut rng, p);
        let mut i = 0;
        g.bench_with_input(BenchmarkId::new("K600", p), &p, |b, &p| {
            b.iter(|| {
                i = (i + 1) % BATCHES;
                black_box(sc.encode(&xs[i], p).expect("valid batch"))
            })
        });
    }
    g.finish();
}

fn full_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("full_step");
    for p in [49usize, 225] {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + p as u64);
        let mut sc = coder(&mut rng, 600);
        let xs = pool(&mut rng, p);
        let mut i = 0;
        g.bench_with_input(BenchmarkId::new("K600", p), &p, |b, &p| {
            b.iter(|| {
                i = (i + 1) % BATCHES;
                black_box(sc.encode_and_learn(&xs[i], p).expect("valid batch"))
            })
        });
    }
    g.finish();
}

/// Both scales, one dictionary each (the AEC set-up and `mp_numpy.py --dict separate`), over K.
fn full_step_both_scales(c: &mut Criterion) {
    let mut g = c.benchmark_group("full_step_both_scales");
    for k in [100usize, 200, 400, 600, 800] {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + k as u64);
        let (mut coarse, mut fine) = (coder(&mut rng, k), coder(&mut rng, k));
        let (xc, xf) = (pool(&mut rng, 49), pool(&mut rng, 225));
        let mut i = 0;
        g.bench_with_input(BenchmarkId::new("K", k), &k, |b, _| {
            b.iter(|| {
                i = (i + 1) % BATCHES;
                let ec = coarse.encode_and_learn(&xc[i], 49).expect("valid batch");
                let ef = fine.encode_and_learn(&xf[i], 225).expect("valid batch");
                black_box(ec.reconstruction_error + ef.reconstruction_error)
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(60);
    targets = encode, full_step, full_step_both_scales
}
criterion_main!(benches);
