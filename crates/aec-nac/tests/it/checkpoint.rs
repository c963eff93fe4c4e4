//! Determinism and checkpoints: seeded runs are bit-reproducible, and a learner serialised in the
//! middle of a run (history half full, mid-interval) and restored continues exactly as if it had
//! never stopped. Corrupt checkpoints are typed errors, not panics.

use crate::common;

use aec_nac::{ActionMode, NacError, NacParams, NaturalActorCritic};
use common::{DelayedError, MAX_ERROR, STEPS};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const INTERVAL: usize = 40;

fn bytes(nac: &NaturalActorCritic) -> Vec<u8> {
    bincode::serde::encode_to_vec(nac, bincode::config::standard()).unwrap()
}

fn restore(data: &[u8]) -> NaturalActorCritic {
    let (nac, used) = bincode::serde::decode_from_slice::<NaturalActorCritic, _>(
        data,
        bincode::config::standard(),
    )
    .unwrap();
    assert_eq!(used, data.len());
    nac
}

/// Everything a run carries between iterations: learner, caller-owned generator, environment,
/// position in the interval.
#[derive(Clone)]
struct Run {
    nac: NaturalActorCritic,
    rng: ChaCha8Rng,
    env: DelayedError,
    t: usize,
}

impl Run {
    fn new(seed: u64, delay: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let params = NacParams::default()
            .update_delay(delay)
            .actor_rate(0.04)
            .natural_rate(0.016)
            .check()
            .unwrap();
        let nac = NaturalActorCritic::new(
            params,
            (2 * MAX_ERROR + 1) as usize,
            &[STEPS.len(), 3],
            &mut rng,
        )
        .unwrap();
        Self {
            nac,
            rng,
            env: DelayedError::new(0),
            t: 0,
        }
    }

    /// Runs `iterations` iterations and returns the chosen actions.
    fn advance(&mut self, iterations: usize) -> Vec<[usize; 2]> {
        let mut actions = Vec::with_capacity(iterations);
        for _ in 0..iterations {
            if self.t.is_multiple_of(INTERVAL) {
                self.nac.begin_episode();
                self.env = DelayedError::new(self.rng.random_range(-MAX_ERROR..=MAX_ERROR));
            }
            let a = self
                .nac
                .step(
                    &self.env.features(),
                    self.env.reward(),
                    ActionMode::Sample,
                    &mut self.rng,
                )
                .unwrap();
            actions.push([a[0], a[1]]);
            self.env.apply(a[0]);
            self.t += 1;
        }
        actions
    }
}

#[test]
fn seeded_runs_are_bit_identical_and_seeds_matter() {
    let mut a = Run::new(11, 2);
    let mut b = Run::new(11, 2);
    let mut c = Run::new(12, 2);
    let (xa, xb, xc) = (a.advance(2000), b.advance(2000), c.advance(2000));
    assert_eq!(xa, xb);
    assert!(bytes(&a.nac) == bytes(&b.nac));
    assert_ne!(xa, xc);
    assert!(bytes(&a.nac) != bytes(&c.nac));
}

#[test]
fn resumed_run_is_identical_to_an_uninterrupted_one() {
    for delay in [0, 1, 2] {
        let mut uninterrupted = Run::new(3, delay);
        let expected = uninterrupted.advance(1000);

        // Stop mid-interval (437 = 10 intervals + 37 steps), with the history partly refilled
        // after the interval's reset.
        let mut first = Run::new(3, delay);
        let mut got = first.advance(437);
        let checkpoint = bytes(&first.nac);
        let rng_checkpoint =
            bincode::serde::encode_to_vec(&first.rng, bincode::config::standard()).unwrap();
        let (env, t) = (first.env.clone(), first.t);
        drop(first);

        let (rng, _) = bincode::serde::decode_from_slice::<ChaCha8Rng, _>(
            &rng_checkpoint,
            bincode::config::standard(),
        )
        .unwrap();
        let mut resumed = Run {
            nac: restore(&checkpoint),
            rng,
            env,
            t,
        };
        got.extend(resumed.advance(1000 - 437));
        assert_eq!(got, expected, "delay {delay}");
        assert!(
            bytes(&resumed.nac) == bytes(&uninterrupted.nac),
            "delay {delay}"
        );
        assert!(resumed.nac == uninterrupted.nac);
    }
}

/// Text checkpoints are exact too, given a correctly rounding float parser (serde_json needs its
/// `float_roundtrip` feature for that; without it the f64 average reward can come back one ulp
/// off).
#[test]
fn json_round_trip_is_exact() {
    let mut run = Run::new(5, 2);
    run.advance(123);
    let json = serde_json::to_string(&run.nac).unwrap();
    let back: NaturalActorCritic = serde_json::from_str(&json).unwrap();
    assert!(
        bytes(&back) == bytes(&run.nac),
        "JSON round trip changed the state"
    );
}

/// Edits one field of a JSON checkpoint and returns the deserialisation error message.
fn corrupt(edit: impl FnOnce(&mut serde_json::Value)) -> String {
    let mut run = Run::new(5, 2);
    run.advance(50);
    let mut value = serde_json::to_value(&run.nac).unwrap();
    edit(&mut value);
    serde_json::from_value::<NaturalActorCritic>(value)
        .unwrap_err()
        .to_string()
}

#[test]
fn corrupt_checkpoints_are_errors_not_panics() {
    let message = corrupt(|v| {
        v["critic"].as_array_mut().unwrap().pop();
    });
    assert!(message.contains("critic length"), "{message}");

    let message = corrupt(|v| v["history"]["newest"] = 7.into());
    assert!(message.contains("history position"), "{message}");

    let message = corrupt(|v| v["history"]["actions"][0] = 99.into());
    assert!(message.contains("action index"), "{message}");

    let message = corrupt(|v| v["params"]["update_delay"] = 3.into());
    assert!(message.contains("history sizes"), "{message}");

    // The params are checked again on load: the same typed error as in code.
    let message = corrupt(|v| v["params"]["temperature"] = (-1.0).into());
    let expected = NacError::from(aec_nac::NacParamsError::NonPositiveTemperature { value: -1.0 });
    assert!(message.contains(&expected.to_string()), "{message}");

    let message = corrupt(|v| v["actions_per_actor"][1] = 0.into());
    assert!(message.contains("actor 1 has no actions"), "{message}");
}
