//! Tests that show the learner learns: a contextual bandit (d = 0, 1, 2) and a delayed control
//! task shaped like the vergence problem (d = 2). Each is bounded in steps and fails if the
//! learning rule is broken (wrong sign of delta, wrong delay, no natural-gradient term).

use crate::common;

use aec_nac::{ActionMode, NacParams, NaturalActorCritic};
use common::{Bandit, DelayedError, MAX_ERROR, STEPS, one_hot};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The paper's parameters with ten times smaller actor and natural-gradient rates. The paper's
/// rates are tuned for AEC's state vector (1200 small values); with unit one-hot features the
/// advantage parameters settle within a few visits of a state and the actor, which moves the logits
/// by about `eta` times the advantage at every step (eq. 14), commits to an action within tens of
/// steps, before the critic and `w` have seen the alternatives.
fn test_params(delay: usize) -> NacParams {
    NacParams::default()
        .update_delay(delay)
        .actor_rate(0.04)
        .natural_rate(0.016)
}

/// Trains on a 20-state, 6-action bandit whose rewards arrive `delivery` calls after the decision,
/// with update delay `delay`; returns the fraction of states where the greedy action is the best.
fn bandit_accuracy(delay: usize, delivery: usize, steps: usize, seed: u64) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut env = Bandit::new(20, 6, delivery, &mut rng);
    let params = test_params(delay).check().unwrap();
    let mut nac =
        NaturalActorCritic::new(params, env.n_states, &[env.n_actions], &mut rng).unwrap();
    let mut reward = 0.0;
    for _ in 0..steps {
        let action = nac
            .step(&env.features(), reward, ActionMode::Sample, &mut rng)
            .unwrap()[0];
        reward = env.play(action, &mut rng);
    }
    let correct = (0..env.n_states)
        .filter(|&s| {
            let features = one_hot(env.n_states, s);
            nac.act(&features, ActionMode::Greedy, &mut rng).unwrap()[0] == env.best[s]
        })
        .count();
    correct as f64 / env.n_states as f64
}

/// d = 0: the reward of a decision comes with the next call (the immediate-reward reading of
/// d = 0, see the crate docs).
#[test]
fn contextual_bandit_is_learned_with_delay_zero() {
    for seed in 0..3 {
        let accuracy = bandit_accuracy(0, 1, 3000, seed);
        assert!(accuracy >= 0.95, "seed {seed}: greedy right in {accuracy}");
    }
}

#[test]
fn contextual_bandit_is_learned_with_delay_one() {
    for seed in 0..3 {
        let accuracy = bandit_accuracy(1, 1, 3000, seed);
        assert!(accuracy >= 0.95, "seed {seed}: greedy right in {accuracy}");
    }
}

/// d = 2: the reward of a decision arrives two calls later, as in AEC.
#[test]
fn contextual_bandit_is_learned_with_delay_two() {
    for seed in 0..3 {
        let accuracy = bandit_accuracy(2, 2, 3000, seed);
        assert!(accuracy >= 0.95, "seed {seed}: greedy right in {accuracy}");
    }
}

/// A mismatched delay credits the wrong decision and must not learn: guards against a learner that
/// would succeed whatever it credits.
#[test]
fn contextual_bandit_fails_when_the_delay_is_wrong() {
    let accuracy = bandit_accuracy(1, 2, 3000, 0);
    assert!(
        accuracy < 0.6,
        "crediting the wrong decision still gave {accuracy}"
    );
}

const INTERVAL: usize = 40;

/// Trains the delayed control task with d = 2 in intervals of 40 iterations (a reset at every
/// interval start), then returns the learner.
fn train_delayed_error(intervals: usize, seed: u64) -> NaturalActorCritic {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let params = test_params(2).check().unwrap();
    let n = (2 * MAX_ERROR + 1) as usize;
    let mut nac = NaturalActorCritic::new(params, n, &[STEPS.len()], &mut rng).unwrap();
    for _ in 0..intervals {
        nac.begin_episode();
        let mut env = DelayedError::new(rng.random_range(-MAX_ERROR..=MAX_ERROR));
        for _ in 0..INTERVAL {
            let action = nac
                .step(&env.features(), env.reward(), ActionMode::Sample, &mut rng)
                .unwrap()[0];
            env.apply(action);
        }
    }
    nac
}

/// From every start, the greedy policy brings the error to within the smallest step (1) and keeps
/// it there; returns the starts where it does not.
fn failing_starts(nac: &mut NaturalActorCritic) -> Vec<i32> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    (-MAX_ERROR..=MAX_ERROR)
        .filter(|&start| {
            let mut env = DelayedError::new(start);
            let mut worst_late = 0;
            for t in 0..INTERVAL {
                let action = nac
                    .act(&env.features(), ActionMode::Greedy, &mut rng)
                    .unwrap()[0];
                env.apply(action);
                if t >= INTERVAL - 10 {
                    worst_late = worst_late.max(env.error().abs());
                }
            }
            worst_late > 1
        })
        .collect()
}

#[test]
fn delayed_control_task_is_solved_from_every_start() {
    for seed in 0..3 {
        let mut nac = train_delayed_error(500, seed);
        let failing = failing_starts(&mut nac);
        assert!(
            failing.is_empty(),
            "seed {seed}: greedy policy fails from {failing:?}"
        );
    }
}

/// Logits of a one-feature, three-action bandit whose first action pays `0.01` more than the
/// others (AEC's reward differences between neighbouring actions are of this size), after
/// `steps` steps with the paper's rates and weight decay `decay`.
fn bandit_logits(decay: f64, steps: usize) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let params = NacParams::default().actor_decay(decay).check().unwrap();
    let mut nac = NaturalActorCritic::new(params, 1, &[3], &mut rng).unwrap();
    let mut reward = 0.0;
    for _ in 0..steps {
        let action = nac
            .step(&[1.0], reward, ActionMode::Sample, &mut rng)
            .unwrap()[0];
        reward = if action == 0 { 0.01 } else { 0.0 } + 0.01 * (rng.random::<f64>() - 0.5);
    }
    nac.actor_weights(0).unwrap().to_vec()
}

fn spread(logits: &[f32]) -> f32 {
    let (lo, hi) = logits
        .iter()
        .fold((f32::MAX, f32::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    hi - lo
}

/// Why `actor_decay` is not 0 by default: once the softmax is nearly deterministic, the
/// compatible features of eq. 12 vanish, the advantage parameters `w` of eq. 13 stop changing
/// and eq. 14 keeps adding `eta w` to the weights at every step, so the logits grow without
/// bound and the policy never explores again. With the decay they stay at about `w / lambda`:
/// the best action leads, the others are still tried.
#[test]
fn without_weight_decay_the_logits_grow_without_bound() {
    let (short, long) = (bandit_logits(0.0, 20_000), bandit_logits(0.0, 40_000));
    assert!(
        spread(&long) > 1.5 * spread(&short) && spread(&long) > 20.0,
        "no decay: spread {} -> {}",
        spread(&short),
        spread(&long)
    );
    for logits in [bandit_logits(1e-3, 20_000), bandit_logits(1e-3, 40_000)] {
        let best = (0..3)
            .max_by(|&a, &b| logits[a].total_cmp(&logits[b]))
            .unwrap();
        assert_eq!(best, 0, "decay: logits {logits:?}");
        assert!(spread(&logits) < 5.0, "decay: logits {logits:?}");
    }
}
