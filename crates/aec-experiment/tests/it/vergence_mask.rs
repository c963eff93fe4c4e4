//! `agent.vergence_mask`: the agent never commands a vergence change that leaves the range the
//! world reports, in training and in testing; without the mask it does.

use aec_experiment::seed::stream;
use aec_experiment::{Agent, Environment, ExperimentConfig, Mode, Result};
use aec_icub::{Bounds, EyeCommand};
use rand::RngExt;

/// A world with a vergence joint in [0.2, 16.3] deg that shows fresh noise every iteration and
/// resets the vergence to 2 deg when a command leaves the range.
struct VergenceWorld {
    rng: aec_experiment::seed::RunRng,
    vergence: f64,
    resets: usize,
}

const RANGE: Bounds = Bounds::new(0.2, 16.3);

impl Environment for VergenceWorld {
    fn observe(&mut self, left: &mut [f32], right: &mut [f32]) -> Result<()> {
        for v in left.iter_mut().chain(right.iter_mut()) {
            *v = self.rng.random::<f32>();
        }
        Ok(())
    }

    fn act(&mut self, command: EyeCommand) -> Result<bool> {
        self.vergence += command.vergence;
        let reset = !RANGE.contains(self.vergence);
        if reset {
            self.vergence = 2.0;
            self.resets += 1;
        }
        Ok(reset)
    }

    fn vergence_headroom(&self) -> Option<Bounds> {
        Some(Bounds::new(
            RANGE.min - self.vergence,
            RANGE.max - self.vergence,
        ))
    }
}

/// Gaze resets in 200 iterations of `mode`, with or without the mask.
fn resets(mask: bool, mode: Mode) -> usize {
    let mut config = ExperimentConfig::tiny();
    config.agent.vergence_mask = mask;
    let mut agent = Agent::new(&config.check().unwrap(), 1).unwrap();
    let mut world = VergenceWorld {
        rng: stream(1, "noise"),
        vergence: 2.0,
        resets: 0,
    };
    let mut rng = stream(1, "actions");
    agent.begin_episode();
    for _ in 0..200 {
        agent.iterate(&mut world, mode, &mut rng).unwrap();
    }
    world.resets
}

#[test]
fn masked_vergence_never_leaves_its_range() {
    assert_eq!(resets(true, Mode::Train), 0);
    assert_eq!(resets(true, Mode::Test), 0);
    // Without the mask the untrained actor leaves the range often: from 2 deg, 4 of 13
    // actions do.
    assert!(resets(false, Mode::Train) > 20);
}

#[test]
fn the_actions_of_a_decision_index_its_command() {
    use aec_experiment::config::Joint;
    let config = ExperimentConfig::tiny();
    let mut agent = Agent::new(&config.check().unwrap(), 1).unwrap();
    let mut world = VergenceWorld {
        rng: stream(1, "noise"),
        vergence: 2.0,
        resets: 0,
    };
    let mut rng = stream(1, "actions");
    agent.begin_episode();
    let mut chosen = std::collections::BTreeSet::new();
    for mode in [Mode::Train, Mode::Test] {
        for _ in 0..20 {
            let command = agent.iterate(&mut world, mode, &mut rng).unwrap().command;
            for (&joint, &action) in agent.joints().iter().zip(agent.actions()) {
                let sent = match joint {
                    Joint::Pan => command.pan,
                    Joint::Tilt => command.tilt,
                    Joint::Vergence => command.vergence,
                };
                assert_eq!(config.actions.of(joint)[action], sent, "{joint:?}");
                chosen.insert((joint.name(), action));
            }
        }
    }
    // Sampled training actions vary: the indices are the decisions', not a constant.
    assert!(chosen.len() > config.agent.joints.len(), "{chosen:?}");
}
