//! Every bad value is a typed error naming it, and a failed call changes nothing.

use aec_nac::{
    ActionMode, Learner, MAX_UPDATE_DELAY, NacError, NacParams, NacParamsError, NaturalActorCritic,
    Policy, UniformRandomPolicy, WeightInit,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn paper_defaults_are_valid() {
    let p = NacParams::default().check().unwrap();
    assert_eq!(
        (p.discount(), p.avg_reward_rate(), p.critic_rate()),
        (0.3, 0.01, 0.4)
    );
    assert_eq!(
        (
            p.natural_rate(),
            p.actor_rate(),
            p.temperature(),
            p.update_delay()
        ),
        (0.16, 0.4, 1.0, 2)
    );
    assert_eq!(p.critic_init(), WeightInit::Uniform { half_width: 0.01 });
    assert_eq!(p.initial_avg_reward(), 0.0);
    assert_eq!(p.actor_decay(), 0.001, "ours: eq. 14 has no weight decay");
}

#[test]
fn bad_actor_decay_is_named() {
    for value in [-0.01, 2.5, 10.0] {
        assert_eq!(
            NacParams::default().actor_decay(value).check(),
            Err(NacParamsError::ActorDecayOutOfRange {
                value,
                actor_rate: 0.4
            })
        );
    }
    assert!(matches!(
        NacParams::default().actor_decay(f64::NAN).check(),
        Err(NacParamsError::NonFinite {
            name: "actor_decay",
            ..
        })
    ));
    assert!(NacParams::default().actor_decay(0.01).check().is_ok());
}

#[test]
fn bad_rates_are_named() {
    type Setter = fn(NacParams, f64) -> NacParams;
    let setters: [(&str, Setter); 4] = [
        ("avg_reward_rate", NacParams::avg_reward_rate),
        ("critic_rate", NacParams::critic_rate),
        ("natural_rate", NacParams::natural_rate),
        ("actor_rate", NacParams::actor_rate),
    ];
    for (name, set) in setters {
        for value in [0.0, -0.1] {
            assert_eq!(
                set(NacParams::default(), value).check(),
                Err(NacParamsError::NonPositiveRate { name, value })
            );
        }
        let err = set(NacParams::default(), f64::NAN).check().unwrap_err();
        assert!(matches!(err, NacParamsError::NonFinite { name: n, .. } if n == name));
        let err = set(NacParams::default(), f64::INFINITY)
            .check()
            .unwrap_err();
        assert!(matches!(err, NacParamsError::NonFinite { name: n, .. } if n == name));
    }
    assert_eq!(
        NacParams::default().avg_reward_rate(1.5).check(),
        Err(NacParamsError::AvgRewardRateAboveOne { value: 1.5 })
    );
    assert!(NacParams::default().avg_reward_rate(1.0).check().is_ok());
}

#[test]
fn bad_temperature_discount_delay_and_init_are_errors() {
    for value in [0.0, -1.0] {
        assert_eq!(
            NacParams::default().temperature(value).check(),
            Err(NacParamsError::NonPositiveTemperature { value })
        );
    }
    assert!(matches!(
        NacParams::default().temperature(f64::NAN).check(),
        Err(NacParamsError::NonFinite {
            name: "temperature",
            ..
        })
    ));
    for value in [-0.1, 1.1] {
        assert_eq!(
            NacParams::default().discount(value).check(),
            Err(NacParamsError::DiscountOutOfRange { value })
        );
    }
    assert!(NacParams::default().discount(0.0).check().is_ok());
    assert_eq!(
        NacParams::default()
            .update_delay(MAX_UPDATE_DELAY + 1)
            .check(),
        Err(NacParamsError::UpdateDelayTooLarge {
            value: MAX_UPDATE_DELAY + 1,
            max: MAX_UPDATE_DELAY
        })
    );
    assert_eq!(
        NacParams::default()
            .actor_init(WeightInit::Uniform { half_width: -1.0 })
            .check(),
        Err(NacParamsError::InvalidWeightInit {
            which: "actor",
            half_width: -1.0
        })
    );
    assert!(matches!(
        NacParams::default()
            .critic_init(WeightInit::Uniform {
                half_width: f32::NAN
            })
            .check(),
        Err(NacParamsError::InvalidWeightInit {
            which: "critic",
            ..
        })
    ));
    assert!(matches!(
        NacParams::default()
            .initial_avg_reward(f64::INFINITY)
            .check(),
        Err(NacParamsError::NonFinite {
            name: "initial_avg_reward",
            ..
        })
    ));
}

#[test]
fn config_files_map_onto_the_builder_and_get_the_same_errors() {
    let p: NacParams =
        serde_json::from_str(r#"{"update_delay": 1, "critic_init": "zero"}"#).unwrap();
    assert_eq!(
        p,
        NacParams::default()
            .update_delay(1)
            .critic_init(WeightInit::Zero)
    );
    let p: NacParams = serde_json::from_str(r#"{"temperature": 0.0}"#).unwrap();
    assert_eq!(
        p.check(),
        Err(NacParamsError::NonPositiveTemperature { value: 0.0 })
    );
    assert!(serde_json::from_str::<NacParams>(r#"{"temprature": 1.0}"#).is_err());
    // The checked type re-checks on load.
    let err = serde_json::from_str::<aec_nac::NacValidParams>(r#"{"critic_rate": -1.0}"#)
        .unwrap_err()
        .to_string();
    assert!(err.contains("critic_rate must be > 0"), "{err}");
}

#[test]
fn bad_shapes_are_errors() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let p = NacParams::default().check().unwrap();
    assert_eq!(
        NaturalActorCritic::new(p, 0, &[3], &mut rng).unwrap_err(),
        NacError::NoFeatures
    );
    assert_eq!(
        NaturalActorCritic::new(p, 4, &[], &mut rng).unwrap_err(),
        NacError::NoActors
    );
    assert_eq!(
        NaturalActorCritic::new(p, 4, &[3, 0], &mut rng).unwrap_err(),
        NacError::NoActions { actor: 1 }
    );
    assert_eq!(
        UniformRandomPolicy::new(4, &[0]).unwrap_err(),
        NacError::NoActions { actor: 0 }
    );
    let nac = NaturalActorCritic::new(p, 4, &[3, 2], &mut rng).unwrap();
    assert_eq!(
        nac.actor_weights(2).unwrap_err(),
        NacError::NoSuchActor {
            actor: 2,
            n_actors: 2
        }
    );
    let mut out = [0.0; 4];
    assert_eq!(
        nac.probabilities(&[0.0; 4], &mut out).unwrap_err(),
        NacError::OutputLength {
            expected: 5,
            actual: 4
        }
    );
}

#[test]
fn bad_inputs_are_errors_and_change_nothing() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let p = NacParams::default().update_delay(1).check().unwrap();
    let mut nac = NaturalActorCritic::new(p, 3, &[4], &mut rng).unwrap();
    nac.step(&[0.1, 0.2, 0.3], -1.0, ActionMode::Sample, &mut rng)
        .unwrap();
    let before = nac.clone();
    assert_eq!(
        nac.step(&[0.1, 0.2], -1.0, ActionMode::Sample, &mut rng)
            .unwrap_err(),
        NacError::FeatureLength {
            expected: 3,
            actual: 2
        }
    );
    let err = nac
        .step(&[0.1, f32::NAN, 0.3], -1.0, ActionMode::Sample, &mut rng)
        .unwrap_err();
    assert!(matches!(err, NacError::NonFiniteFeature { index: 1, .. }));
    assert_eq!(
        nac.step(
            &[0.1, 0.2, f32::INFINITY],
            -1.0,
            ActionMode::Sample,
            &mut rng
        )
        .unwrap_err(),
        NacError::NonFiniteFeature {
            index: 2,
            value: f32::INFINITY
        }
    );
    let err = nac
        .step(&[0.1, 0.2, 0.3], f64::NAN, ActionMode::Sample, &mut rng)
        .unwrap_err();
    assert!(matches!(err, NacError::NonFiniteReward { .. }));
    assert!(nac == before, "a failed step changed the learner");
    assert!(matches!(
        nac.act(&[0.0; 5], ActionMode::Greedy, &mut rng),
        Err(NacError::FeatureLength { .. })
    ));
    assert!(matches!(
        nac.value(&[f32::NAN, 0.0, 0.0]),
        Err(NacError::NonFiniteFeature { .. })
    ));

    let mut random = UniformRandomPolicy::new(3, &[4]).unwrap();
    assert!(matches!(
        Learner::step(
            &mut random,
            &[0.0; 3],
            f64::INFINITY,
            ActionMode::Sample,
            &mut rng
        ),
        Err(NacError::NonFiniteReward { .. })
    ));
    assert!(matches!(
        Policy::act(&mut random, &[0.0; 2], ActionMode::Sample, &mut rng),
        Err(NacError::FeatureLength { .. })
    ));
}
