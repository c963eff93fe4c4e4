//! `Agent::iterate` allocates nothing: an iteration of training (render both eyes, whiten, cut
//! the patches of both scales, encode and learn them (eq. 7), reward (eq. 2), the learner's step
//! and the action) and of testing reuses the agent's and the world's buffers, and so do the
//! interval starts of the training protocol (a counting global allocator). It found the 4
//! allocations every episode start made (`MonocularPatches`' derived `clone_from`).

use std::sync::Arc;

use aec_experiment::environment::{EnvironmentFactory, IcubFactory, ProtocolEnvironment};
use aec_experiment::seed::{names, stream};
use aec_experiment::textures::TextureSet;
use aec_experiment::{Agent, ExperimentConfig, Mode};
use aec_testkit::{CountingAllocator, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn training_and_testing_iterations_allocate_nothing() {
    let config = ExperimentConfig::tiny().check().expect("valid");
    let textures = TextureSet::load(&config).expect("textures");
    let factory = IcubFactory::new(&config);
    let mut env = factory
        .training(1, Arc::clone(&textures.train[0]), &textures.background)
        .expect("world");
    let mut agent = Agent::new(&config, 1).expect("agent");
    let mut intervals = stream(1, names::TRAINING_INTERVALS);
    let mut actions = stream(1, names::TRAINING_ACTIONS);
    let interval = config.config().training.interval;
    // The allocations inside `iterate`, and those of the protocol's interval starts (the draw,
    // the world's new stimulus, the agent's new episode) apart.
    let mut run = |iterations: u64, mode: Mode| {
        let (mut iterating, mut starting) = (0, 0);
        for i in 0..iterations {
            if i.is_multiple_of(interval) {
                let before = allocations();
                let setup = config
                    .draw()
                    .draw(textures.train.len(), &mut intervals)
                    .expect("draw");
                env.begin_interval(&setup, Arc::clone(&textures.train[setup.texture]))
                    .expect("interval");
                agent.begin_episode();
                starting += allocations() - before;
            }
            let before = allocations();
            agent
                .iterate(&mut env, mode, &mut actions)
                .expect("iterate");
            iterating += allocations() - before;
        }
        (iterating, starting)
    };
    // Warm-up: the first intervals size every buffer (and the learner's delay line).
    run(3 * interval, Mode::Train);
    for mode in [Mode::Train, Mode::Test] {
        let (iterating, starting) = run(2 * interval, mode);
        assert_eq!(iterating, 0, "{mode:?}: allocations inside iterate");
        assert_eq!(starting, 0, "{mode:?}: allocations in the interval starts");
    }
}
