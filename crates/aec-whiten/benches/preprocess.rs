//! One training iteration's preprocessing for both eyes: whiten two 160 x 160 ROIs, cut the
//! coarse (49) and fine (225) patches of each eye, and assemble the two binocular batches
//! (the t-1 halves are the previous iteration's cached patches).
//!
//! `cargo bench -p aec-whiten --bench preprocess`

use std::hint::black_box;

use aec_whiten::{MonocularPatches, RECOMMENDED_MARGIN, ScaleParams, WhiteningParams};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const ROI: usize = 128 + 2 * RECOMMENDED_MARGIN;

fn roi(seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..ROI * ROI).map(|_| rng.random::<f32>()).collect()
}

fn bench(c: &mut Criterion) {
    let left = roi(1);
    let right = roi(2);
    let mut filter = WhiteningParams::paper().plan(ROI, ROI).unwrap();
    let mut white = [vec![0.0; ROI * ROI], vec![0.0; ROI * ROI]];
    let mut scales =
        [ScaleParams::coarse(), ScaleParams::fine()].map(|p| p.check(ROI, ROI).unwrap());
    // [scale][eye] current and previous patch sets, and one batch per scale.
    let mut current: Vec<[MonocularPatches; 2]> = scales
        .iter()
        .map(|s| [s.new_patches(), s.new_patches()])
        .collect();
    let previous = current.clone();
    let mut batches: Vec<Vec<f32>> = scales
        .iter()
        .map(|s| vec![0.0; s.layout().dim() * s.patch_count()])
        .collect();

    let mut group = c.benchmark_group("preprocess");
    group.bench_function("whiten_one_roi_160", |b| {
        b.iter(|| filter.apply(black_box(&left), &mut white[0]).unwrap())
    });
    group.bench_function("iteration_both_eyes_160", |b| {
        b.iter(|| {
            filter.apply(black_box(&left), &mut white[0]).unwrap();
            filter.apply(black_box(&right), &mut white[1]).unwrap();
            for (s, scale) in scales.iter_mut().enumerate() {
                for eye in 0..2 {
                    scale.extract(&white[eye], &mut current[s][eye]).unwrap();
                }
                let [l, r] = &current[s];
                let [lp, rp] = &previous[s];
                scale
                    .layout()
                    .assemble(l, r, lp, rp, &mut batches[s])
                    .unwrap();
            }
            black_box(&batches);
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
