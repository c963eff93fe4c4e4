//! The update rule itself: delay bookkeeping with hand-made numbers, the fast path against a
//! naive f64 reference for every delay, and `zeta = grad log pi` against finite differences.

use crate::common;

use aec_nac::{ActionMode, NacParams, NaturalActorCritic, WeightInit};
use common::{Decision, Reference, softmax_policy};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
}

/// d = 2: the update at step t uses exactly s_{t-2}, a_{t-2}, pi_{t-2} and the value computed when
/// s_{t-2} was seen (not recomputed with the newer critic). Every number is worked out by hand
/// from eqs. 8-14 with the paper's rates (gamma 0.3, xi 0.01, alpha 0.4, beta 0.16, eta 0.4, T 1).
#[test]
fn delay_two_credits_the_decision_two_steps_back_with_its_stored_value() {
    // Eq. 14 as printed (no weight decay), so that the numbers below can be worked by hand.
    let params = NacParams::default()
        .actor_decay(0.0)
        .critic_init(WeightInit::Zero)
        .actor_init(WeightInit::Zero)
        .check()
        .unwrap();
    // Find a seed whose first two sampled actions differ, so that crediting a_{t-1} instead of
    // a_{t-2} would show.
    let (mut nac, mut rng, a) = (0..100)
        .find_map(|seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut nac = NaturalActorCritic::new(params, 2, &[2], &mut rng).unwrap();
            nac.critic_weights_mut().copy_from_slice(&[0.5, -0.25]);
            let (mut probe, mut probe_rng) = (nac.clone(), rng.clone());
            let a0 = probe
                .step(&[1.0, 0.0], -1.0, ActionMode::Sample, &mut probe_rng)
                .unwrap()[0];
            let a1 = probe
                .step(&[0.5, 1.0], -2.0, ActionMode::Sample, &mut probe_rng)
                .unwrap()[0];
            (a0 != a1).then_some((nac, rng, [a0, a1]))
        })
        .expect("some seed gives two different actions");

    let s = [[1.0f32, 0.0], [0.5, 1.0], [1.0, 1.0], [2.0, -1.0]];
    let r = [-1.0, -2.0, -0.5, -1.5];

    // t = 0 and t = 1: no update (history not full), J still follows eq. 9.
    assert_eq!(
        nac.step(&s[0], r[0], ActionMode::Sample, &mut rng).unwrap()[0],
        a[0]
    );
    assert_eq!(nac.td_error(), None);
    assert!(close(nac.avg_reward(), -0.01, 1e-12));
    assert_eq!(
        nac.step(&s[1], r[1], ActionMode::Sample, &mut rng).unwrap()[0],
        a[1]
    );
    assert_eq!(nac.td_error(), None);
    assert!(close(nac.avg_reward(), -0.0299, 1e-12));
    assert_eq!(nac.critic_weights(), &[0.5, -0.25]);
    // V(s0) = 0.5 and V(s1) = 0.25 - 0.25 = 0 were computed with the initial critic.

    // t = 2: J2 = 0.99 * -0.0299 + 0.01 * -0.5 = -0.034601; V(s2) = 0.25;
    // delta2 = r2 - J2 + 0.3 V(s2) - V(s0) = -0.5 + 0.034601 + 0.075 - 0.5 = -0.890399.
    nac.step(&s[2], r[2], ActionMode::Sample, &mut rng).unwrap();
    assert!(close(nac.avg_reward(), -0.034601, 1e-12));
    let delta2 = -0.890399f64;
    assert!(close(f64::from(nac.td_error().unwrap()), delta2, 1e-6));
    // theta_V = [0.5, -0.25] + 0.4 delta2 s0.
    let critic2 = [0.5 + 0.4 * delta2, -0.25];
    assert!(close(f64::from(nac.critic_weights()[0]), critic2[0], 1e-6));
    assert!(close(f64::from(nac.critic_weights()[1]), critic2[1], 1e-6));
    // zeta2 = (onehot(a0) - [0.5, 0.5]) (x) s0; w2 = 0.16 delta2 zeta2 (w1 = 0); theta = 0.4 w2.
    let sign = |a_row: usize, chosen: usize| if a_row == chosen { 0.5 } else { -0.5 };
    let mut w2 = [0.0f64; 4];
    for row in 0..2 {
        for i in 0..2 {
            w2[row * 2 + i] = 0.16 * delta2 * sign(row, a[0]) * f64::from(s[0][i]);
        }
    }
    for (got, want) in nac.advantage_params(0).unwrap().iter().zip(&w2) {
        assert!(close(f64::from(*got), *want, 1e-6), "w2 {got} vs {want}");
    }
    for (got, want) in nac.actor_weights(0).unwrap().iter().zip(&w2) {
        assert!(close(f64::from(*got), 0.4 * want, 1e-6));
    }

    // t = 3: credits (s1, a1) with the value stored at t = 1 (0), not the value of s1 under the
    // current critic (0.5 * critic2[0] - 0.25 = -0.178...), and pi1 = [0.5, 0.5] as stored at
    // t = 1 (theta was still zero then).
    nac.step(&s[3], r[3], ActionMode::Sample, &mut rng).unwrap();
    let j3 = 0.99 * -0.034601 + 0.01 * -1.5;
    let v_s3 = 2.0 * critic2[0] - critic2[1];
    let delta3 = r[3] - j3 + 0.3 * v_s3 - 0.0;
    assert!(close(f64::from(nac.td_error().unwrap()), delta3, 1e-6));
    let critic3 = [
        critic2[0] + 0.4 * delta3 * 0.5,
        critic2[1] + 0.4 * delta3 * 1.0,
    ];
    for (got, want) in nac.critic_weights().iter().zip(&critic3) {
        assert!(close(f64::from(*got), *want, 1e-6));
    }
    // zeta3 = (onehot(a1) - [0.5, 0.5]) (x) s1, and zeta3^T w2 != 0 (s0 and s1 overlap), so the
    // natural-gradient term of eq. 13 matters here.
    let mut zeta3 = [0.0f64; 4];
    for row in 0..2 {
        for i in 0..2 {
            zeta3[row * 2 + i] = sign(row, a[1]) * f64::from(s[1][i]);
        }
    }
    let zeta_w: f64 = zeta3.iter().zip(&w2).map(|(z, w)| z * w).sum();
    assert!(zeta_w.abs() > 1e-3);
    let w3: Vec<f64> = (0..4)
        .map(|i| w2[i] + 0.16 * (delta3 * zeta3[i] - zeta3[i] * zeta_w))
        .collect();
    for (got, want) in nac.advantage_params(0).unwrap().iter().zip(&w3) {
        assert!(close(f64::from(*got), *want, 1e-6), "w3 {got} vs {want}");
    }
    for (i, got) in nac.actor_weights(0).unwrap().iter().enumerate() {
        assert!(close(f64::from(*got), 0.4 * w2[i] + 0.4 * w3[i], 1e-6));
    }
}

fn reference_for(nac: &NaturalActorCritic) -> Reference {
    let p = nac.params();
    let n = nac.n_features();
    Reference {
        gamma: p.discount(),
        xi: p.avg_reward_rate(),
        alpha: p.critic_rate(),
        beta: p.natural_rate(),
        eta: p.actor_rate(),
        decay: p.actor_decay(),
        temperature: p.temperature(),
        delay: p.update_delay(),
        actor_delays: nac.actor_delays().to_vec(),
        n,
        actions_per_actor: nac.actions_per_actor().to_vec(),
        critic: nac.critic_weights().iter().map(|&v| f64::from(v)).collect(),
        theta: (0..nac.n_actors())
            .map(|k| {
                nac.actor_weights(k)
                    .unwrap()
                    .iter()
                    .map(|&v| f64::from(v))
                    .collect()
            })
            .collect(),
        w: (0..nac.n_actors())
            .map(|k| vec![0.0; nac.actions_per_actor()[k] * n])
            .collect(),
        j: p.initial_avg_reward(),
        history: Default::default(),
        last_delta: None,
        updates: 0,
    }
}

fn assert_matches_reference(nac: &NaturalActorCritic, reference: &Reference, step: usize) {
    let tol = 2e-4;
    match (nac.td_error(), reference.last_delta) {
        (None, None) => {}
        (Some(a), Some(b)) => assert!(close(f64::from(a), b, tol), "step {step}: delta {a} vs {b}"),
        other => panic!("step {step}: update mismatch {other:?}"),
    }
    assert!(close(nac.avg_reward(), reference.j, 1e-12));
    for (a, b) in nac.critic_weights().iter().zip(&reference.critic) {
        assert!(
            close(f64::from(*a), *b, tol),
            "step {step}: critic {a} vs {b}"
        );
    }
    for k in 0..nac.n_actors() {
        for (a, b) in nac.advantage_params(k).unwrap().iter().zip(&reference.w[k]) {
            assert!(close(f64::from(*a), *b, tol), "step {step}: w {a} vs {b}");
        }
        for (a, b) in nac
            .actor_weights(k)
            .unwrap()
            .iter()
            .zip(&reference.theta[k])
        {
            assert!(
                close(f64::from(*a), *b, tol),
                "step {step}: theta {a} vs {b}"
            );
        }
    }
}

/// Drives `nac` and the naive reference with the same random inputs for 40 steps: a reset at
/// t = 17 and episode-ending steps at t = 9 and t = 18 (right after the reset, with a history not
/// yet full). Returns the number of updates.
fn compare_with_reference(mut nac: NaturalActorCritic, rng: &mut ChaCha8Rng) -> usize {
    let n = nac.n_features();
    let total: usize = nac.actions_per_actor().iter().sum();
    let mut reference = reference_for(&nac);
    for t in 0..40 {
        if t == 17 {
            nac.begin_episode();
            reference.history.clear();
        }
        let s: Vec<f32> = (0..n).map(|_| rng.random_range(-0.3..0.5)).collect();
        let r = rng.random_range(-2.0..0.0);
        if t == 9 || t == 18 {
            let actions = nac
                .step_ending_episode(&s, r, ActionMode::Sample, rng)
                .unwrap()
                .to_vec();
            reference.step_ending_episode(&s, r, &actions);
        } else {
            let actions = nac.step(&s, r, ActionMode::Sample, rng).unwrap().to_vec();
            reference.step(&s, r, &actions);
        }
        assert_matches_reference(&nac, &reference, t);
        assert_eq!(nac.pending_decisions(), reference.history.len(), "step {t}");
        // The stored probabilities are eq. 11 with the updated weights.
        let mut pi = vec![0.0; total];
        nac.probabilities(&s, &mut pi).unwrap();
        let want: Vec<f64> = reference
            .history
            .back()
            .map(|d: &Decision| d.pi.concat())
            .unwrap();
        for (a, b) in pi.iter().zip(&want) {
            assert!(close(f64::from(*a), *b, 1e-4));
        }
    }
    assert_eq!(nac.updates() as usize, reference.updates);
    reference.updates
}

fn reference_params(delay: usize) -> aec_nac::NacValidParams {
    NacParams::default()
        .update_delay(delay)
        .actor_decay(0.05)
        .temperature(0.7)
        .critic_init(WeightInit::Uniform { half_width: 0.3 })
        .actor_init(WeightInit::Uniform { half_width: 0.3 })
        .check()
        .unwrap()
}

/// The fused, factorised f32 update equals eqs. 8-14 written out naively in f64, for d = 0..3,
/// several actors of different sizes, a temperature != 1, a reset in the middle and two steps
/// that end an episode.
#[test]
fn fast_path_matches_naive_reference_for_every_delay() {
    for delay in 0..4 {
        let mut rng = ChaCha8Rng::seed_from_u64(100 + delay as u64);
        let n = 37; // not a multiple of the kernels' lane count
        let nac =
            NaturalActorCritic::new(reference_params(delay), n, &[3, 1, 5], &mut rng).unwrap();
        let updates = compare_with_reference(nac, &mut rng);
        // By hand, with D = max(d, 1): 9 - D updates in t = 0..8; D at t = 9 (the whole full
        // history); 8 - D in t = 10..16 (the history refills from one decision); none at t = 17
        // (reset); 1 at t = 18 (the decision of t = 17); 22 - D in t = 19..39. Total 40 - 2D.
        assert_eq!(updates, 40 - 2 * delay.max(1), "delay {delay}");
    }
}

/// Per-actor delays: each actor credits the decision of its own delay with its own TD error,
/// the critic keeps the params' delay; the same naive reference, for mixed delays around the
/// critic's (shorter, equal, longer, zero).
#[test]
fn per_actor_delays_match_naive_reference() {
    for (critic, actors) in [(2, [1, 1, 2]), (1, [2, 0, 3]), (2, [0, 2, 1])] {
        let mut rng = ChaCha8Rng::seed_from_u64(7 + critic as u64);
        let nac = NaturalActorCritic::with_actor_delays(
            reference_params(critic),
            23,
            &[3, 1, 5],
            &actors,
            &mut rng,
        )
        .unwrap();
        assert_eq!(nac.actor_delays(), &actors);
        compare_with_reference(nac, &mut rng);
    }
}

/// Reads `zeta = grad log pi(a_0 | s_0)` off the learner: with `w = 0` before the first update,
/// eq. 13 gives `w = beta delta zeta`. Compares with central finite differences of the f64
/// log-softmax of eq. 11 at the weights the action was drawn with.
fn check_gradient(n: usize, actions: &[usize], temperature: f64, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let params = NacParams::default()
        .update_delay(1)
        .temperature(temperature)
        .actor_init(WeightInit::Uniform { half_width: 1.0 })
        .check()
        .unwrap();
    let mut nac = NaturalActorCritic::new(params, n, actions, &mut rng).unwrap();
    let s0: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let s1: Vec<f32> = (0..n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let a0 = nac
        .step(&s0, 0.0, ActionMode::Sample, &mut rng)
        .unwrap()
        .to_vec();
    let theta0: Vec<Vec<f64>> = (0..actions.len())
        .map(|k| {
            nac.actor_weights(k)
                .unwrap()
                .iter()
                .map(|&v| f64::from(v))
                .collect()
        })
        .collect();
    nac.step(&s1, 5.0, ActionMode::Sample, &mut rng).unwrap();
    let delta = f64::from(nac.td_error().unwrap());
    assert!(delta.abs() > 0.5);
    let beta = nac.params().natural_rate();
    let s0: Vec<f64> = s0.iter().map(|&v| f64::from(v)).collect();
    let h = 1e-5;
    for (k, theta) in theta0.iter().enumerate() {
        let w = nac.advantage_params(k).unwrap();
        for j in 0..theta.len() {
            let log_pi = |offset: f64| {
                let mut t = theta.clone();
                t[j] += offset;
                softmax_policy(&t, &s0, temperature)[a0[k]].ln()
            };
            let fd = (log_pi(h) - log_pi(-h)) / (2.0 * h);
            let zeta = f64::from(w[j]) / (beta * delta);
            assert!(
                (zeta - fd).abs() <= 1e-4 * (1.0 + fd.abs()),
                "actor {k} weight {j}: zeta {zeta} vs finite difference {fd}"
            );
        }
    }
}

#[test]
fn zeta_is_the_gradient_of_log_pi() {
    check_gradient(6, &[4, 2, 13], 1.0, 5);
    check_gradient(3, &[3], 0.25, 6);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn zeta_is_the_gradient_of_log_pi_for_any_shape(
        n in 1usize..7,
        actions in proptest::collection::vec(1usize..6, 1..4),
        temperature in 0.3f64..3.0,
        seed in any::<u64>(),
    ) {
        check_gradient(n, &actions, temperature, seed);
    }
}

/// An annealing schedule through `set_params`: rates lowered at every step (critic, natural and
/// actor rates scaled, the average-reward rate kept) give eqs. 8-14 with those rates, step by
/// step, as the f64 reference computes them.
#[test]
fn rates_changed_between_steps_match_naive_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let base = reference_params(2);
    let mut nac = NaturalActorCritic::new(base, 19, &[4, 2], &mut rng).unwrap();
    let mut reference = reference_for(&nac);
    for t in 0..30 {
        let scale = 1.0 - f64::from(t) / 40.0;
        nac.set_params(base.with_rates_scaled(scale).unwrap())
            .unwrap();
        reference.alpha = base.critic_rate() * scale;
        reference.beta = base.natural_rate() * scale;
        reference.eta = base.actor_rate() * scale;
        let s: Vec<f32> = (0..19).map(|_| rng.random_range(-0.3..0.5)).collect();
        let r = rng.random_range(-2.0..0.0);
        let actions = nac
            .step(&s, r, ActionMode::Sample, &mut rng)
            .unwrap()
            .to_vec();
        reference.step(&s, r, &actions);
        assert_matches_reference(&nac, &reference, t as usize);
    }
    assert_eq!(nac.params().avg_reward_rate(), base.avg_reward_rate());
    assert!((nac.params().actor_rate() - base.actor_rate() * 0.275).abs() < 1e-12);
}

/// The update delay sizes the decision history: new parameters with another delay are refused
/// and change nothing; a scale that is not a positive rate is refused by the parameters.
#[test]
fn set_params_refuses_another_delay() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut nac = NaturalActorCritic::new(reference_params(2), 5, &[3], &mut rng).unwrap();
    nac.step(
        &[0.1, 0.2, 0.3, 0.4, 0.5],
        -1.0,
        ActionMode::Sample,
        &mut rng,
    )
    .unwrap();
    let before = nac.clone();
    assert_eq!(
        nac.set_params(reference_params(1)),
        Err(aec_nac::NacError::UpdateDelayChanged {
            current: 2,
            requested: 1
        })
    );
    assert_eq!(nac, before);
    for scale in [0.0, -1.0, f64::NAN] {
        assert!(
            reference_params(2).with_rates_scaled(scale).is_err(),
            "{scale}"
        );
    }
}
