//! `restrict_next_decision`: restricted decisions never take an excluded action, learn the
//! gradient of the restricted policy (eq. 13 leaves the excluded actions' advantage parameters
//! alone), last one call, and an all-allowed restriction changes nothing, not even the random
//! stream.

use aec_nac::{
    ActionMode, Learner, NacError, NacParams, NaturalActorCritic, Policy, UniformRandomPolicy,
    WeightInit,
};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N: usize = 6;
/// Two actors, 5 and 3 actions.
const ACTIONS: [usize; 2] = [5, 3];

fn learner(seed: u64) -> (NaturalActorCritic, ChaCha8Rng) {
    let params = NacParams::default()
        .actor_init(WeightInit::Uniform { half_width: 0.5 })
        .check()
        .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let nac = NaturalActorCritic::new(params, N, &ACTIONS, &mut rng).unwrap();
    (nac, rng)
}

fn features(rng: &mut ChaCha8Rng) -> Vec<f32> {
    (0..N).map(|_| rng.random::<f32>() - 0.5).collect()
}

/// An allowed mask over both actors with at least one action each (bit `i` of `bits` excludes
/// action `i`).
fn mask(bits: u8) -> Vec<bool> {
    let mut allowed: Vec<bool> = (0..8).map(|i| bits & (1 << i) == 0).collect();
    for (start, n) in [(0, 5), (5, 3)] {
        if !allowed[start..start + n].contains(&true) {
            allowed[start + n - 1] = true;
        }
    }
    allowed
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Trains with a random restriction before every step: no excluded action is ever chosen,
    /// and no update changes the advantage parameters (eq. 13) of an action that was excluded
    /// at the credited decision (delay 2: the decision two steps back), whose compatible
    /// feature `(onehot - pi) s` is zero.
    #[test]
    fn restricted_training_never_takes_or_learns_excluded_actions(
        seed in 0u64..1000,
        bits in proptest::collection::vec(any::<u8>(), 12),
    ) {
        let (mut nac, mut rng) = learner(seed);
        let masks: Vec<Vec<bool>> = bits.iter().map(|&b| mask(b)).collect();
        for (t, allowed) in masks.iter().enumerate() {
            let s = features(&mut rng);
            let advantage_before: Vec<Vec<f32>> =
                (0..2).map(|k| nac.advantage_params(k).unwrap().to_vec()).collect();
            nac.restrict_next_decision(allowed).unwrap();
            let actions = nac.step(&s, -rng.random::<f64>(), ActionMode::Sample, &mut rng)
                .unwrap()
                .to_vec();
            for (k, &a) in actions.iter().enumerate() {
                let offset = if k == 0 { 0 } else { ACTIONS[0] };
                prop_assert!(allowed[offset + a], "step {t}: actor {k} took excluded action {a}");
            }
            if t >= 2 {
                let credited = &masks[t - 2];
                for k in 0..2 {
                    let offset = if k == 0 { 0 } else { ACTIONS[0] };
                    let after = nac.advantage_params(k).unwrap();
                    for a in 0..ACTIONS[k] {
                        if !credited[offset + a] {
                            prop_assert_eq!(
                                &after[a * N..(a + 1) * N],
                                &advantage_before[k][a * N..(a + 1) * N],
                                "step {}: excluded action {} of actor {} learned", t, a, k
                            );
                        }
                    }
                }
            }
        }
    }

    /// A restriction that allows everything is no restriction: the same actions, weights and
    /// random stream, in every mode.
    #[test]
    fn allowing_everything_changes_nothing(seed in 0u64..1000) {
        for mode in [ActionMode::Sample, ActionMode::Greedy, ActionMode::Uniform] {
            let (mut free, mut rng_free) = learner(seed);
            let (mut armed, mut rng_armed) = (free.clone(), rng_free.clone());
            for _ in 0..6 {
                let s = features(&mut rng_free);
                let _ = features(&mut rng_armed);
                armed.restrict_next_decision(&[true; 8]).unwrap();
                let a = free.step(&s, -0.5, mode, &mut rng_free).unwrap().to_vec();
                let b = armed.step(&s, -0.5, mode, &mut rng_armed).unwrap().to_vec();
                prop_assert_eq!(a, b);
            }
            prop_assert_eq!(&free, &armed);
            prop_assert_eq!(rng_free.random::<u64>(), rng_armed.random::<u64>());
        }
    }
}

#[test]
fn greedy_takes_the_best_allowed_action_and_the_restriction_lasts_one_call() {
    let (mut nac, mut rng) = learner(3);
    let s = features(&mut rng);
    let mut pi = vec![0.0; 8];
    nac.probabilities(&s, &mut pi).unwrap();
    let best = |range: std::ops::Range<usize>, excluded: Option<usize>| {
        range
            .filter(|&i| Some(i) != excluded)
            .max_by(|&a, &b| pi[a].total_cmp(&pi[b]))
            .unwrap()
    };
    let (best0, best1) = (best(0..5, None), best(5..8, None) - 5);
    assert_eq!(
        nac.act(&s, ActionMode::Greedy, &mut rng).unwrap(),
        &[best0, best1]
    );
    // Exclude both actors' best actions: the runners-up are chosen.
    let mut allowed = [true; 8];
    allowed[best0] = false;
    allowed[5 + best1] = false;
    nac.restrict_next_decision(&allowed).unwrap();
    let restricted = nac.act(&s, ActionMode::Greedy, &mut rng).unwrap().to_vec();
    assert_eq!(
        restricted,
        [best(0..5, Some(best0)), best(5..8, Some(5 + best1)) - 5]
    );
    // The next call is free again.
    assert_eq!(
        nac.act(&s, ActionMode::Greedy, &mut rng).unwrap(),
        &[best0, best1]
    );
}

#[test]
fn restricted_sampling_follows_the_renormalised_softmax() {
    let (mut nac, mut rng) = learner(5);
    let s = features(&mut rng);
    let mut pi = vec![0.0; 8];
    nac.probabilities(&s, &mut pi).unwrap();
    let allowed = [true, false, true, false, true, true, true, false];
    let draws = 20_000;
    let mut counts = [0usize; 8];
    for _ in 0..draws {
        nac.restrict_next_decision(&allowed).unwrap();
        let a = nac.act(&s, ActionMode::Sample, &mut rng).unwrap().to_vec();
        counts[a[0]] += 1;
        counts[5 + a[1]] += 1;
    }
    for range in [0..5, 5..8] {
        let total: f32 = range.clone().filter(|&i| allowed[i]).map(|i| pi[i]).sum();
        for i in range {
            let expected = if allowed[i] { pi[i] / total } else { 0.0 };
            let seen = counts[i] as f32 / draws as f32;
            assert!(
                (seen - expected).abs() < 0.015,
                "action {i}: frequency {seen}, renormalised probability {expected}"
            );
        }
    }
}

#[test]
fn bad_restrictions_are_typed_errors_and_change_nothing() {
    let (mut nac, mut rng) = learner(7);
    let before = nac.clone();
    assert!(matches!(
        nac.restrict_next_decision(&[true; 7]),
        Err(NacError::RestrictionLength {
            expected: 8,
            actual: 7
        })
    ));
    let mut none_for_second = [true; 8];
    none_for_second[5..].fill(false);
    assert!(matches!(
        nac.restrict_next_decision(&none_for_second),
        Err(NacError::NoAllowedAction { actor: 1 })
    ));
    assert_eq!(nac, before);
    // Nothing was armed: the greedy choice is the unrestricted one.
    let s = features(&mut rng);
    let free = before
        .clone()
        .act(&s, ActionMode::Greedy, &mut rng)
        .unwrap()
        .to_vec();
    assert_eq!(nac.act(&s, ActionMode::Greedy, &mut rng).unwrap(), free);
}

#[test]
fn the_random_policy_draws_uniformly_among_allowed_actions() {
    let mut policy = UniformRandomPolicy::new(N, &ACTIONS).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let allowed = [false, true, false, true, false, true, true, false];
    let mut counts = [0usize; 8];
    let draws = 12_000;
    for _ in 0..draws {
        policy.restrict_next_decision(&allowed).unwrap();
        let a = Learner::step(&mut policy, &[0.0; N], -1.0, ActionMode::Sample, &mut rng)
            .unwrap()
            .to_vec();
        counts[a[0]] += 1;
        counts[5 + a[1]] += 1;
    }
    for (i, &c) in counts.iter().enumerate() {
        let expected = if allowed[i] { 0.5 } else { 0.0 };
        let seen = c as f32 / draws as f32;
        assert!(
            (seen - expected).abs() < 0.02,
            "action {i}: {seen} vs {expected}"
        );
    }
}
