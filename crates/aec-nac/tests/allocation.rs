//! `NaturalActorCritic::step` (and `step_ending_episode`, `act`, a restricted decision)
//! allocate nothing after a warm-up (a counting global allocator).

use aec_testkit::{CountingAllocator, allocations};

use aec_nac::{ActionMode, NacParams, NaturalActorCritic};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// An AEC-sized learner (1200 features: two scales of 600 atoms; three actors of 11 actions,
/// credited 1, 2 and 2 calls back) through every kind of call of a training loop: sampled,
/// greedy and uniform actions, restricted decisions, episode ends and policy probes.
#[test]
fn stepping_allocates_nothing_after_warm_up() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 1200;
    let params = NacParams::new().update_delay(2).check().unwrap();
    let mut nac =
        NaturalActorCritic::with_actor_delays(params, n, &[11, 11, 11], &[1, 2, 2], &mut rng)
            .unwrap();
    let steps: Vec<(Vec<f32>, f64)> = (0..40)
        .map(|_| {
            let features = (0..n).map(|_| rng.random_range(0.0f32..0.01)).collect();
            (features, rng.random_range(-1.0..0.0))
        })
        .collect();
    let mut allowed = vec![true; 33];
    allowed[0] = false;
    allowed[21] = false;

    // Warm-up: a restricted step (the restriction's buffer is allocated once) and a plain one.
    nac.restrict_next_decision(&allowed).unwrap();
    nac.step(&steps[0].0, steps[0].1, ActionMode::Sample, &mut rng)
        .unwrap();
    nac.step(&steps[1].0, steps[1].1, ActionMode::Sample, &mut rng)
        .unwrap();
    let before = allocations();
    let updates = nac.updates();
    for (i, (features, reward)) in steps.iter().enumerate() {
        if i % 7 == 3 {
            nac.restrict_next_decision(&allowed).unwrap();
        }
        let mode = [ActionMode::Sample, ActionMode::Greedy, ActionMode::Uniform][i % 3];
        let actions = if i % 10 == 9 {
            nac.step_ending_episode(features, *reward, mode, &mut rng)
        } else {
            nac.step(features, *reward, mode, &mut rng)
        }
        .unwrap();
        assert_eq!(actions.len(), 3);
        if i % 5 == 0 {
            nac.act(features, ActionMode::Greedy, &mut rng).unwrap();
        }
    }
    assert_eq!(allocations(), before);
    assert!(nac.updates() > updates, "the loop learns");
}
