//! The reward landscape of the vergence probes: flat with the initial random Gabors, peaked at
//! zero vergence error once the dictionaries have learned from fixated stimuli (the efficient
//! coding half of AEC: what the eyes see most is encoded best), and unprobed where the vergence
//! would leave its range.

use aec_experiment::textures::TextureSet;
use aec_experiment::{Agent, ExperimentConfig, Model};
use aec_figures::probe::{
    ProbeWorld, fixate_centred_stimulus, perceive_two_frames, reward_landscape,
};

/// Errors probed (deg): +20 leaves the vergence range at every distance of the training draws.
const ERRORS: [f64; 6] = [-3.0, -1.5, 0.0, 0.75, 1.5, 20.0];

fn spread(landscape: &aec_figures::probe::RewardLandscape) -> f64 {
    let probed: Vec<f64> = landscape
        .reward
        .iter()
        .copied()
        .filter(|r| r.is_finite())
        .collect();
    let max = probed.iter().copied().fold(f64::MIN, f64::max);
    let min = probed.iter().copied().fold(f64::MAX, f64::min);
    max - min
}

#[test]
fn dictionaries_that_learned_fixated_stimuli_make_the_reward_peak_at_zero_vergence_error() {
    let mut config = ExperimentConfig::tiny();
    config.textures.test = 2;
    let valid = config.check().expect("config");
    let textures = TextureSet::load(&valid).expect("textures");
    let world = ProbeWorld {
        config: &valid,
        textures: &textures.test,
        background: &textures.background,
    };
    let initial = Model::new(&valid, 7).expect("model");

    // Eq. 7 on perfectly fixated static stimuli only: zero disparity, no motion.
    let mut agent = Agent::with_model(&valid, initial.clone()).expect("agent");
    let view = agent.view();
    let range = config.draw.distance_range;
    let mut env = world
        .environment(&textures.train[0], view, "learn")
        .expect("env");
    for i in 0..300 {
        let t = i % textures.train.len();
        let distance = range.min + (range.max - range.min) * ((i * 7) % 10) as f64 / 9.0;
        fixate_centred_stimulus(&mut env, t, &textures.train[t], distance).expect("fixate");
        perceive_two_frames(&mut agent, &mut env, view).expect("perceive");
        agent.learn_dictionaries().expect("learn");
    }
    let trained = agent.into_model();

    let before = reward_landscape(world, &initial, &ERRORS, None).expect("initial landscape");
    let after = reward_landscape(world, &trained, &ERRORS, None).expect("trained landscape");
    for landscape in [&before, &after] {
        assert_eq!(landscape.probes[..5], [2; 5], "{:?}", landscape.probes);
        assert_eq!(landscape.probes[5], 0, "+20 deg leaves the vergence range");
        assert!(landscape.reward[5].is_nan() && landscape.scale_error(0, 5).is_nan());
        assert_eq!(landscape.scales, ["coarse", "fine"]);
    }
    let zero = 2;
    for e in [0, 1, 3, 4] {
        assert!(
            after.reward[zero] > after.reward[e],
            "trained: reward at 0 deg {} not above {} at {} deg",
            after.reward[zero],
            after.reward[e],
            ERRORS[e]
        );
        assert!(
            after.scale_error(1, zero) < after.scale_error(1, e),
            "the fine scale encodes zero disparity best"
        );
    }
    assert!(
        spread(&after) > 5.0 * spread(&before),
        "learning shapes the landscape: spread {} trained against {} initial",
        spread(&after),
        spread(&before)
    );
}
