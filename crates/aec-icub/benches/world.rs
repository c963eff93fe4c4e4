//! One iteration of the world as the agent uses it: step the rig and the stimulus, then render
//! the 160 x 160 region of interest (128 px coarse window + 16 px filter margin on every side)
//! of both 320 x 240 eyes, in the paper's standard scene (1.5 m stimulus plane with a
//! 600 x 600 dead-leaves texture, tiled dead-leaves background at 15 m). The `optics` group:
//! the per-eye blur of `[world.optics]` alone on the 160 x 160 view (its input the view plus
//! the 3-sigma margins), and the render of both eyes under the rearing conditions of Klimmasch
//! et al. (2021), margins and blur included, next to the plain render.
#![allow(missing_docs)]

use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

use aec_icub::{
    EyeCommand, EyeOptics, GaussianBlur, IntervalSetup, OpticsParams, StimulusState, World,
    WorldParams, WorldValidParams,
};
use aec_render::{DeadLeavesParams, Texture};
use criterion::{Criterion, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The embedded default texture: 600 x 600 man-made dead leaves.
fn leaves(seed: u64) -> Arc<Texture> {
    Arc::new(DeadLeavesParams::man_made().seed(seed).generate().unwrap())
}

fn standard_world() -> World {
    world_with(WorldValidParams::default())
}

fn world_with(params: WorldValidParams) -> World {
    let mut world = World::new(params, leaves(1), leaves(2), ChaCha8Rng::seed_from_u64(3)).unwrap();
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

/// A blur of `sigma_y` px along the image's vertical axis and `sigma_x` along its horizontal.
fn blur(sigma_x: f64, sigma_y: f64) -> EyeOptics {
    EyeOptics {
        blur_sigma_x_px: sigma_x,
        blur_sigma_y_px: sigma_y,
        ..EyeOptics::default()
    }
}

fn bench_optics(c: &mut Criterion) {
    let mut group = c.benchmark_group("optics");
    let view = 160;
    for (name, sx, sy) in [("sigma_y_33", 0.1, 33.0), ("isotropic_33", 33.0, 33.0)] {
        let mut filter = GaussianBlur::new(sx, sy);
        let (mx, my) = filter.margins();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let src: Vec<f32> = (0..(view + 2 * mx) * (view + 2 * my))
            .map(|_| rand::RngExt::random::<f32>(&mut rng))
            .collect();
        let mut out = vec![0.0f32; view * view];
        group.bench_function(format!("blur_only_one_eye_{name}_160x160"), |b| {
            b.iter(|| {
                filter.apply(black_box(&src), view, view, &mut out);
                black_box(&out);
            })
        });
    }
    let normal = OpticsParams::default();
    let conditions = [
        ("plain", normal.clone()),
        (
            "vertical_both_eyes_sigma_y_33",
            OpticsParams {
                left: blur(0.1, 33.0),
                right: blur(0.1, 33.0),
                ..normal.clone()
            },
        ),
        (
            "orthogonal",
            OpticsParams {
                left: blur(0.1, 33.0),
                right: blur(33.0, 0.1),
                ..normal.clone()
            },
        ),
        (
            "monocular_deprivation_right_isotropic_33",
            OpticsParams {
                right: blur(33.0, 33.0),
                ..normal.clone()
            },
        ),
    ];
    for (name, optics) in conditions {
        let params = WorldParams {
            optics,
            ..WorldParams::default()
        };
        let mut world = world_with(params.check().unwrap());
        let roi = world.centred_roi(view, view);
        let mut left = vec![0.0f32; roi.len()];
        let mut right = vec![0.0f32; roi.len()];
        group.bench_function(format!("render_roi_both_eyes_{name}"), |b| {
            b.iter(|| {
                world.render_roi(&mut left, &mut right, roi).unwrap();
                black_box((&left, &right));
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = bench_world, bench_optics
}
criterion_main!(benches);
