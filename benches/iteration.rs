//! One iteration of the AEC agent at the paper's sizes (Figure 1): render both eyes' 160 x 160
//! views, whiten, cut the coarse and fine patches, encode both scales (K = 600), one step of the
//! learner (3 actors x 13 actions x 1200 features) and, in training, one dictionary step per
//! scale. Procedural textures; a new interval every 40 iterations as in training. On a worker
//! of a rayon pool, as the aec binary runs it: the eyes and the scales in parallel on
//! `RAYON_NUM_THREADS` threads (default the cores; `RAYON_NUM_THREADS=1` for one core).
//!
//! `train_md` and `train_orthogonal` are training iterations under the altered rearing of
//! Klimmasch et al. (2021), `[world.optics]`: monocular deprivation (right eye isotropic 33 px)
//! and orthogonal (left 33 px along y, right along x), the blur's margins rendered and blurred.
//!
//! `cargo bench --bench iteration` (add `-- --measurement-time 5` for a quick run).

use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

use aec::experiment::seed::{names, stream};
use aec::experiment::textures::TextureSet;
use aec::experiment::{Agent, ExperimentConfig, IcubEnvironment, Mode, ProtocolEnvironment};
use aec::icub::{EyeOptics, World};
use criterion::{Criterion, criterion_group, criterion_main};

fn iteration(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .build()
        .expect("thread pool");
    let mut plain = ExperimentConfig::default();
    plain.textures.train = 4;
    plain.textures.test = 1;
    let textures = TextureSet::load(&plain.check().expect("valid")).expect("procedural textures");
    let draw = plain.draw.check().expect("paper draw");
    let world = |config: &ExperimentConfig| {
        World::new(
            config.world.check().expect("paper world"),
            Arc::clone(&textures.train[0]),
            Arc::clone(&textures.background),
            stream(1, names::WORLD_RESETS),
        )
        .expect("world")
    };
    let blur = |sigma_x: f64, sigma_y: f64| EyeOptics {
        blur_sigma_x_px: sigma_x,
        blur_sigma_y_px: sigma_y,
        ..EyeOptics::default()
    };
    let mut md = plain.clone();
    md.world.optics.right = blur(33.0, 33.0);
    let mut orthogonal = plain.clone();
    orthogonal.world.optics.left = blur(0.1, 33.0);
    orthogonal.world.optics.right = blur(33.0, 0.1);

    let mut group = c.benchmark_group("agent iteration (paper sizes)");
    for (name, mode, config) in [
        ("train", Mode::Train, &plain),
        ("test", Mode::Test, &plain),
        ("train_md", Mode::Train, &md),
        ("train_orthogonal", Mode::Train, &orthogonal),
    ] {
        let mut agent = Agent::new(&config.check().expect("valid"), 1).expect("agent");
        let mut env = IcubEnvironment::new(world(config), agent.view());
        let mut intervals = stream(1, names::TRAINING_INTERVALS);
        let mut actions = stream(1, names::TRAINING_ACTIONS);
        let mut done = 0u64;
        group.bench_function(name, |b| {
            // Each batch of iterations runs on a pool worker (criterion's state stays here).
            b.iter_custom(|iters| {
                pool.install(|| {
                    let start = Instant::now();
                    for _ in 0..iters {
                        if done.is_multiple_of(plain.training.interval) {
                            let setup = draw
                                .draw(textures.train.len(), &mut intervals)
                                .expect("draw");
                            env.begin_interval(&setup, Arc::clone(&textures.train[setup.texture]))
                                .expect("interval");
                            agent.begin_episode();
                        }
                        done += 1;
                        black_box(
                            agent
                                .iterate(&mut env, mode, &mut actions)
                                .expect("iterate"),
                        );
                    }
                    start.elapsed()
                })
            })
        });
    }
    group.finish();
}

criterion_group!(benches, iteration);
criterion_main!(benches);
