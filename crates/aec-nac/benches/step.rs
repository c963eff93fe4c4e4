//! One training step (learn + sample) and one greedy `act` of the natural actor-critic, at the AEC
//! size (3 actors x 13 actions x 1200 features) and a few others. Budget: <= 50 us per step.

use std::hint::black_box;

use aec_nac::{ActionMode, NacParams, NaturalActorCritic};
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn features(rng: &mut ChaCha8Rng, n: usize, count: usize) -> Vec<Vec<f32>> {
    // Sparse-coder-like features: non-negative, summing to about 2.
    (0..count)
        .map(|_| {
            (0..n)
                .map(|_| rng.random::<f32>() * 4.0 / n as f32)
                .collect()
        })
        .collect()
}

fn bench_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("nac_step");
    for &(n_features, actors, actions) in
        &[(1200usize, 3usize, 13usize), (600, 3, 13), (1200, 1, 13)]
    {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let params = NacParams::default()
            .check()
            .expect("paper params are valid");
        let mut nac = NaturalActorCritic::new(params, n_features, &vec![actions; actors], &mut rng)
            .expect("valid shape");
        let inputs = features(&mut rng, n_features, 64);
        // Fill the history so that every measured step learns.
        for s in inputs.iter().take(4) {
            nac.step(s, -1.0, ActionMode::Sample, &mut rng)
                .expect("valid input");
        }
        let id = format!("{actors}x{actions}x{n_features}");
        let mut i = 0usize;
        group.bench_function(BenchmarkId::new("learn_and_sample", &id), |b| {
            b.iter(|| {
                i = (i + 1) % inputs.len();
                let reward = -1.0 - 0.01 * i as f64;
                let actions = nac
                    .step(black_box(&inputs[i]), reward, ActionMode::Sample, &mut rng)
                    .expect("valid input");
                black_box(actions[0]);
            })
        });
        group.bench_function(BenchmarkId::new("act_greedy", &id), |b| {
            b.iter(|| {
                i = (i + 1) % inputs.len();
                let actions = nac
                    .act(black_box(&inputs[i]), ActionMode::Greedy, &mut rng)
                    .expect("valid input");
                black_box(actions[0]);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
