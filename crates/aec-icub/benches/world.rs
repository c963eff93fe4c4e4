//! One iteration of the world as the agent uses it: step the rig and the stimulus, then render
//! the 160 x 160 region of interest (128 px coarse window + 16 px filter margin on every side)
//! of both 320 x 240 eyes, in the paper's standard scene (1.5 m stimulus plane with a
//! 600 x 600 dead-leaves texture, tiled dead-leaves background at 15 m).
#![allow(missing_docs)]

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use aec_icub::{EyeCommand, IntervalSetup, StimulusState, World, WorldValidParams};
use aec_render::{DeadLeavesParams, Texture};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The embedded default texture: 600 x 600 man-made dead leaves.
fn leaves(seed: u64) -> Arc<Texture> {
    Arc::new(DeadLeavesParams::man_made().seed(seed).generate().unwrap())
}

fn standard_world() -> World {
    let mut world = World::new(
        WorldValidParams::default(),
        leaves(1),
        leaves(2),
        ChaCha8Rng::seed_from_u64(3),
    )
    .unwrap();
    let setup = IntervalSetup {
        texture: 0,
        stimulus: StimulusState {
            azimuth_velocity: 5.0,
            elevation_velocity: -3.0,
            depth_velocity: 0.2,
            ..StimulusState::at(0.0, 0.0, 1.8)
        },
        fixation_distance: 1.2,
        interval: 0,
    };
    world.begin_interval(&setup, leaves(1)).unwrap();
    world
}

fn bench_world(c: &mut Criterion) {
    let mut world = standard_world();
    let roi = world.centred_roi(160, 160);
    let mut left = vec![0.0f32; roi.len()];
    let mut right = vec![0.0f32; roi.len()];
    c.bench_function("render_roi_both_eyes_160x160", |b| {
        b.iter(|| {
            world.render_roi(&mut left, &mut right, roi).unwrap();
            black_box((&left, &right));
        })
    });
    let mut world = standard_world();
    let mut i = 0u32;
    c.bench_function("step_and_render_roi_both_eyes_160x160", |b| {
        b.iter(|| {
            // Small alternating actions keep the eyes inside their ranges.
            let a = if i.is_multiple_of(2) { 0.5 } else { -0.5 };
            i += 1;
            let outcome = world.step(black_box(EyeCommand {
                pan: a,
                tilt: -a,
                vergence: a,
            }));
            world.render_roi(&mut left, &mut right, roi).unwrap();
            black_box((outcome, &left, &right));
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = bench_world
}
criterion_main!(benches);
