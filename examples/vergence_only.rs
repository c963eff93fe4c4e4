//! Vergence only: the vergence actor alone learns to fixate a static stimulus.
//!
//! Trains the agent of `configs/vergence_only.toml` (pan and tilt still, the stimulus static at a
//! random distance per interval) and prints, before and after training, the median and IQR of
//! the absolute vergence error on a fixed test set, and the learned policy as a table (vergence
//! error -> greedy action).
//!
//! ```sh
//! cargo run --release --example vergence_only            # default length
//! cargo run --release --example vergence_only -- 20000   # iterations
//! ```

use std::sync::Arc;

use aec::experiment::analysis::stats::quartiles;
use aec::experiment::seed::stream;
use aec::experiment::testing::{run_trials, test_trials};
use aec::experiment::textures::TextureSet;
use aec::experiment::{Agent, Environment, ExperimentConfig, IcubEnvironment, Mode};
use aec::icub::{EyeCommand, IntervalSetup, StimulusState, World};

fn main() -> anyhow::Result<()> {
    let iterations: u64 = match std::env::args().nth(1) {
        Some(arg) => arg
            .parse()
            .map_err(|_| anyhow::anyhow!("iterations must be a whole number, got {arg:?}"))?,
        None => 15_000,
    };
    let preset = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/vergence_only.toml");
    let mut config = ExperimentConfig::load(std::path::Path::new(preset))?;
    config.textures.train = 20;
    config.textures.test = 10;
    config.testing.velocity_fractions = vec![0.0];
    let textures = TextureSet::load(&config)?;
    let trials = test_trials(&config, textures.test.len());
    let seed = 1;
    let mut agent = Agent::new(&config, seed)?;

    let test = |agent: &Agent| -> anyhow::Result<(f64, f64, f64)> {
        let results = run_trials(
            &config,
            agent,
            &trials,
            &textures.test,
            &textures.background,
        )?;
        let errors: Vec<f64> = results.iter().map(|r| r.vergence_error.abs()).collect();
        let q = quartiles(&errors)?;
        Ok((q.median, q.q1, q.q3))
    };
    let before = test(&agent)?;
    println!(
        "{} test trials; before training: median |vergence error| {:.3} deg (IQR {:.3}-{:.3})",
        trials.len(),
        before.0,
        before.1,
        before.2
    );

    let world_params = config.world.clone().check()?;
    let world = World::new(
        world_params,
        Arc::clone(&textures.train[0]),
        Arc::clone(&textures.background),
        stream(seed, "world/resets"),
    )?;
    let mut env = IcubEnvironment::new(world, agent.view());
    let draw = config.draw.clone().check()?;
    let mut intervals = stream(seed, "training/intervals");
    let mut actions = stream(seed, "training/actions");
    let started = std::time::Instant::now();
    let (mut window_error, mut window_resets) = (0.0, 0u64);
    for it in 0..iterations {
        if it % config.training.interval == 0 {
            let setup = draw.draw(textures.train.len(), &mut intervals)?;
            env.begin_interval(&setup, Arc::clone(&textures.train[setup.texture]))?;
            agent.begin_episode();
        }
        let report = agent.iterate(&mut env, Mode::Train, &mut actions)?;
        window_error += env.ground_truth().vergence_error_deg.abs();
        window_resets += u64::from(report.gaze_reset);
        if (it + 1) % 2000 == 0 {
            println!(
                "iteration {:>7}: mean |vergence error| {:.3} deg, gaze resets {:>4} / 2000, {:.0} it/s",
                it + 1,
                window_error / 2000.0,
                window_resets,
                (it + 1) as f64 / started.elapsed().as_secs_f64()
            );
            (window_error, window_resets) = (0.0, 0);
        }
    }
    let after = test(&agent)?;
    println!(
        "after {iterations} iterations: median |vergence error| {:.3} deg (IQR {:.3}-{:.3})",
        after.0, after.1, after.2
    );

    println!("\nlearned policy (static stimulus at 1 m, greedy action of the vergence actor):");
    println!("{:>18}  {:>10}", "vergence error deg", "action deg");
    let (mut left, mut right) = (
        vec![0.0; agent.view() * agent.view()],
        vec![0.0; agent.view() * agent.view()],
    );
    let mut rng = stream(seed, "probe");
    for error in [-3.0, -2.0, -1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0, 2.0, 3.0] {
        let setup = IntervalSetup {
            texture: 0,
            stimulus: StimulusState::at(0.0, 0.0, 1.0),
            fixation_distance: 1.0,
        };
        env.begin_interval(&setup, Arc::clone(&textures.test[0]))?;
        let mut state = env.world().rig().state();
        state.vergence += error;
        env.world_mut().set_rig_state(state)?;
        agent.begin_episode();
        // Two static frames, so that the t-1 half is a real previous frame.
        let mut command = EyeCommand::default();
        for _ in 0..2 {
            env.observe(&mut left, &mut right)?;
            agent.perceive(&left, &right)?;
            command = agent.decide(Mode::Test, &mut rng)?;
            agent.end_iteration();
        }
        println!("{error:>18.2}  {:>10.2}", command.vergence);
    }
    Ok(())
}
