//! What the agent's learner and coders do around a gaze reset under each `agent.gaze_reset`
//! rule and `agent.learn_reset_frames`, and that the per-joint actor delays reach the learner.

use aec_experiment::config::{GazeResetCredit, Joint};
use aec_experiment::seed::stream;
use aec_experiment::{Agent, AgentPolicy, Environment, ExperimentConfig, Mode, Result};
use aec_icub::EyeCommand;
use rand::RngExt;

/// A world that shows fresh noise every iteration and reports a gaze reset after the action of
/// iteration `reset_at`.
struct NoiseWorld {
    rng: aec_experiment::seed::RunRng,
    iteration: usize,
    reset_at: usize,
}

impl Environment for NoiseWorld {
    fn observe(&mut self, left: &mut [f32], right: &mut [f32]) -> Result<()> {
        for v in left.iter_mut().chain(right.iter_mut()) {
            *v = self.rng.random::<f32>();
        }
        Ok(())
    }

    fn act(&mut self, _command: EyeCommand) -> Result<bool> {
        self.iteration += 1;
        Ok(self.iteration - 1 == self.reset_at)
    }
}

/// An agent for `config`, a world that resets after iteration 4, and the action stream.
fn around_reset(config: &ExperimentConfig) -> (Agent, NoiseWorld, aec_experiment::seed::RunRng) {
    let mut agent = Agent::new(&config.check().unwrap(), 1).unwrap();
    agent.begin_episode();
    let world = NoiseWorld {
        rng: stream(1, "noise"),
        iteration: 0,
        reset_at: 4,
    };
    (agent, world, stream(1, "actions"))
}

/// Trains 8 iterations with a reset after iteration 4; returns, after each iteration, the
/// learner's pending decisions and whether its critic made an update.
fn run(rule: GazeResetCredit) -> Vec<(usize, bool)> {
    let mut config = ExperimentConfig::tiny();
    config.agent.gaze_reset = rule;
    let (mut agent, mut world, mut rng) = around_reset(&config);
    (0..8)
        .map(|_| {
            agent.iterate(&mut world, Mode::Train, &mut rng).unwrap();
            match &agent.model().policy {
                AgentPolicy::Nac(nac) => (nac.pending_decisions(), nac.td_error().is_some()),
                AgentPolicy::Random(_) => unreachable!("the tiny config uses the NAC"),
            }
        })
        .collect()
}

#[test]
fn each_rule_credits_the_reset_as_documented() {
    // Critic delay 2 (the paper's): two decisions pending in steady state, the critic updates
    // from the third iteration on. The reset happens after the action of iteration 4; iteration
    // 5 is the first frame after it.
    let steady = |i: usize| (i.min(1) + 1, i >= 2);
    let end = run(GazeResetCredit::EndEpisode);
    let cont = run(GazeResetCredit::Continue);
    let new = run(GazeResetCredit::NewEpisode);
    for i in 0..5 {
        assert_eq!(end[i], steady(i), "end_episode, iteration {i}");
        assert_eq!(cont[i], steady(i), "continue, iteration {i}");
    }
    // new_episode forgets at the reset itself: nothing pending after iteration 4.
    assert_eq!(
        &new[..5],
        &[steady(0), steady(1), steady(2), steady(3), (0, false)]
    );
    // end_episode: the first frame after the reset credits both pending decisions, then the
    // history restarts from that frame's decision; the critic waits two decisions again.
    assert_eq!(&end[5..], &[(1, true), (2, false), (2, true)]);
    // continue: nothing special happens.
    assert_eq!(&cont[5..], &[(2, true), (2, true), (2, true)]);
    // new_episode: no credit across the reset, the history refills from the frame after it.
    assert_eq!(&new[5..], &[(1, false), (2, false), (2, true)]);
}

#[test]
fn actor_delays_reach_the_learner() {
    let mut config = ExperimentConfig::tiny();
    let delays = |config: &ExperimentConfig| {
        let agent = Agent::new(&config.check().unwrap(), 1).unwrap();
        match &agent.model().policy {
            AgentPolicy::Nac(nac) => nac.actor_delays().to_vec(),
            AgentPolicy::Random(_) => unreachable!("the tiny config uses the NAC"),
        }
    };
    assert_eq!(config.agent.joints, Joint::ALL.to_vec());
    // Default: pan and tilt 1, vergence the learner's update_delay.
    assert_eq!(delays(&config), [1, 1, 2]);
    config.agent.actor_delays.tilt = Some(3);
    config.agent.actor_delays.vergence = Some(0);
    assert_eq!(delays(&config), [1, 3, 0]);
    config.agent.joints = vec![Joint::Vergence];
    assert_eq!(delays(&config), [0]);
}

/// Trains 8 iterations with a reset after iteration 4; returns, for each iteration, whether some
/// dictionary changed.
fn dictionary_steps(learn_reset_frames: bool, rule: GazeResetCredit) -> Vec<bool> {
    let mut config = ExperimentConfig::tiny();
    config.agent.learn_reset_frames = learn_reset_frames;
    config.agent.gaze_reset = rule;
    let (mut agent, mut world, mut rng) = around_reset(&config);
    let snapshot = |agent: &Agent| -> Vec<Vec<f32>> {
        let coders = &agent.model().coders;
        coders
            .iter()
            .map(|c| c.dictionary().as_slice().to_vec())
            .collect()
    };
    (0..8)
        .map(|_| {
            let before = snapshot(&agent);
            agent.iterate(&mut world, Mode::Train, &mut rng).unwrap();
            snapshot(&agent) != before
        })
        .collect()
}

#[test]
fn coders_skip_the_frame_after_a_reset_unless_told_to_learn_it() {
    // Iteration 5 is the first frame after the reset: its `t-1` half is the view before it.
    let mut skipped = [true; 8];
    skipped[5] = false;
    for rule in [GazeResetCredit::EndEpisode, GazeResetCredit::Continue] {
        assert_eq!(dictionary_steps(false, rule), skipped, "{rule:?}");
        assert_eq!(dictionary_steps(true, rule), [true; 8], "{rule:?}");
    }
    // new_episode restarts the frame pair at the reset: the next frame is its own `t-1`, a
    // real frame, and is learned.
    assert_eq!(
        dictionary_steps(false, GazeResetCredit::NewEpisode),
        [true; 8]
    );
}
