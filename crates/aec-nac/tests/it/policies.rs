//! The policy traits: modes, swapping the learner for the random control behind `dyn`, resets.

use aec_nac::{
    ActionMode, Learner, NacParams, NaturalActorCritic, UniformRandomPolicy, WeightInit,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn learner_and_random_control_are_interchangeable() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let params = NacParams::default().check().unwrap();
    let mut policies: Vec<Box<dyn Learner>> = vec![
        Box::new(NaturalActorCritic::new(params, 2, &[13, 13, 13], &mut rng).unwrap()),
        Box::new(UniformRandomPolicy::new(2, &[13, 13, 13]).unwrap()),
    ];
    for policy in &mut policies {
        assert_eq!(policy.actions_per_actor(), &[13, 13, 13]);
        assert_eq!(policy.n_features(), 2);
        policy.begin_episode();
        for t in 0..50 {
            let actions = policy
                .step(&[0.5, t as f32 / 50.0], -1.0, ActionMode::Sample, &mut rng)
                .unwrap();
            assert_eq!(actions.len(), 3);
            assert!(actions.iter().all(|&a| a < 13));
            let actions = policy
                .act(&[0.5, 0.5], ActionMode::Greedy, &mut rng)
                .unwrap();
            assert!(actions.iter().all(|&a| a < 13));
        }
    }
}

#[test]
fn uniform_control_visits_every_action_evenly() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut random = UniformRandomPolicy::new(1, &[5]).unwrap();
    let mut counts = [0usize; 5];
    for _ in 0..5000 {
        counts[random
            .step(&[1.0], 0.0, ActionMode::Greedy, &mut rng)
            .unwrap()[0]] += 1;
    }
    assert!(
        counts.iter().all(|&c| (900..1100).contains(&c)),
        "{counts:?}"
    );
}

#[test]
fn modes_greedy_sample_uniform() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let params = NacParams::default()
        .actor_init(WeightInit::Zero)
        .temperature(0.5)
        .check()
        .unwrap();
    let mut nac = NaturalActorCritic::new(params, 1, &[3], &mut rng).unwrap();
    // Logits [0, ln 2, 0] / T = 0.5: pi = [1, 4, 1] / 6.
    nac.actor_weights_mut(0)
        .unwrap()
        .copy_from_slice(&[0.0, 2f32.ln(), 0.0]);
    let mut pi = [0.0; 3];
    nac.probabilities(&[1.0], &mut pi).unwrap();
    for (p, want) in pi.iter().zip([1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0]) {
        assert!((p - want).abs() < 1e-6, "{pi:?}");
    }
    let mut sampled = [0usize; 3];
    let mut uniform = [0usize; 3];
    for _ in 0..6000 {
        assert_eq!(nac.act(&[1.0], ActionMode::Greedy, &mut rng).unwrap()[0], 1);
        sampled[nac.act(&[1.0], ActionMode::Sample, &mut rng).unwrap()[0]] += 1;
        uniform[nac.act(&[1.0], ActionMode::Uniform, &mut rng).unwrap()[0]] += 1;
    }
    assert!(
        (3700..4300).contains(&sampled[1]) && (800..1200).contains(&sampled[0]),
        "{sampled:?}"
    );
    assert!(
        uniform.iter().all(|&c| (1800..2200).contains(&c)),
        "{uniform:?}"
    );
    // act() learns nothing and leaves the history alone.
    assert_eq!((nac.steps(), nac.pending_decisions()), (0, 0));
}

#[test]
fn after_a_reset_the_first_steps_do_not_learn() {
    for delay in 0..4 {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let params = NacParams::default().update_delay(delay).check().unwrap();
        let mut nac = NaturalActorCritic::new(params, 2, &[3], &mut rng).unwrap();
        let mut learned = Vec::new();
        for t in 0..12 {
            if t == 5 {
                nac.begin_episode();
            }
            nac.step(&[1.0, t as f32], -1.0, ActionMode::Sample, &mut rng)
                .unwrap();
            learned.push(nac.td_error().is_some());
        }
        let quiet = delay.max(1);
        let expected: Vec<bool> = (0..12)
            .map(|t: usize| if t < 5 { t >= quiet } else { t - 5 >= quiet })
            .collect();
        assert_eq!(learned, expected, "delay {delay}");
        assert_eq!(nac.steps(), 12);
    }
}

#[test]
fn last_decision_probabilities_are_those_the_decision_was_drawn_from() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let params = NacParams::default().check().unwrap();
    let mut nac = NaturalActorCritic::new(params, 2, &[3, 4], &mut rng).unwrap();
    assert!(nac.last_decision_probabilities().is_none());
    let mut expected = vec![0.0; 7];
    for t in 0..5 {
        let features = [0.3, t as f32 / 5.0];
        nac.step(&features, -0.5, ActionMode::Sample, &mut rng)
            .unwrap();
        nac.probabilities(&features, &mut expected).unwrap();
        assert_eq!(nac.last_decision_probabilities().unwrap(), &expected[..]);
    }
    // A restricted decision: the excluded actions had probability 0.
    let allowed = [true, false, true, true, true, true, false];
    nac.restrict_next_decision(&allowed).unwrap();
    nac.step(&[0.1, 0.2], -0.5, ActionMode::Sample, &mut rng)
        .unwrap();
    let pi = nac.last_decision_probabilities().unwrap();
    assert_eq!((pi[1], pi[6]), (0.0, 0.0));
    assert!((pi[..3].iter().sum::<f32>() - 1.0).abs() < 1e-6);
    assert!((pi[3..].iter().sum::<f32>() - 1.0).abs() < 1e-6);
    nac.begin_episode();
    assert!(nac.last_decision_probabilities().is_none());
}
