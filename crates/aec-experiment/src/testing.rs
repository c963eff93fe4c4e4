//! The testing protocol of section 3: learning off, greedy actors; every test texture with every
//! combination of `{+-f}` times the maximum velocity in each of the three directions, a fixed
//! number of iterations per trial, errors at the last iteration.
//!
//! The trials' initial distances come from the configuration's test seed, not from the run
//! seed, so every test point of every run sees the same trials. Trials run in parallel (rayon);
//! each trial is a pure function of the model and its set-up (its own world, its own random
//! streams), so the results do not depend on the number of threads.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use aec_icub::{Bounds, GroundTruth, IntervalSetup, StimulusState};
use aec_render::Texture;
use rand::RngExt;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::agent::{Agent, Mode};
use crate::config::{ExperimentConfig, ValidConfig};
use crate::environment::{EnvironmentFactory, ProtocolEnvironment};
use crate::error::{ExperimentError, Result};
use crate::seed::{RunRng, names, stream};
use crate::summary::{Quartiles, quartiles};

/// One test trial: which test texture and how the stimulus and the eyes start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TestTrial {
    /// Position in the trial list.
    pub index: usize,
    /// The set-up (its `texture` indexes the test textures).
    pub setup: IntervalSetup,
}

/// The errors at the last iteration of a trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrialResult {
    /// The trial.
    pub trial: TestTrial,
    /// Pan velocity error (deg/iteration).
    pub pan_error: f64,
    /// Tilt velocity error (deg/iteration).
    pub tilt_error: f64,
    /// Vergence error (deg).
    pub vergence_error: f64,
    /// Reconstruction error summed over the scales at the last iteration.
    pub reconstruction_error: f64,
}

/// Median and quartiles of the absolute errors of one test point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TestSummary {
    /// Training iteration the test was run at.
    pub iteration: u64,
    /// |pan velocity error| (deg/iteration).
    pub pan: Quartiles,
    /// |tilt velocity error| (deg/iteration).
    pub tilt: Quartiles,
    /// |vergence error| (deg).
    pub vergence: Quartiles,
    /// Reconstruction error.
    pub reconstruction: Quartiles,
}

fn max_abs(range: Bounds) -> f64 {
    range.min.abs().max(range.max.abs())
}

/// The trial list of the testing protocol: for every test texture, every combination of the
/// signed velocity fractions in the horizontal, vertical and depth direction (`6^3` with the
/// paper's fractions), with stimulus and fixation distances drawn from the test seed.
pub fn test_trials(config: &ValidConfig, n_textures: usize) -> Vec<TestTrial> {
    let config = config.config();
    let d = &config.draw;
    let signed: Vec<f64> = config
        .testing
        .velocity_fractions
        .iter()
        .flat_map(|&f| [-f, f])
        .collect();
    let speeds = |range| signed.iter().map(move |f| f * max_abs(range));
    let n_textures = tested_textures(config, n_textures);
    let mut rng = stream(config.testing.seed, names::TEST_TRIALS);
    let mut trials = Vec::new();
    for texture in 0..n_textures {
        for azimuth_velocity in speeds(d.azimuth_velocity_range) {
            for elevation_velocity in speeds(d.elevation_velocity_range) {
                for depth_velocity in speeds(d.depth_velocity_range) {
                    let distance = uniform(&mut rng, d.distance_range);
                    let fixation_distance = uniform(&mut rng, d.fixation_range);
                    let stimulus = StimulusState {
                        distance,
                        azimuth_velocity,
                        elevation_velocity,
                        depth_velocity,
                        ..StimulusState::at(0.0, 0.0, distance)
                    };
                    let setup = IntervalSetup {
                        texture,
                        stimulus,
                        fixation_distance,
                        interval: trials.len() as u64,
                    };
                    trials.push(TestTrial {
                        index: trials.len(),
                        setup,
                    });
                }
            }
        }
    }
    trials
}

/// The number of trials [`test_trials`] gives for `n_textures` test textures, without drawing
/// them.
pub fn trial_count(config: &ValidConfig, n_textures: usize) -> usize {
    let config = config.config();
    let per_direction = 2 * config.testing.velocity_fractions.len();
    tested_textures(config, n_textures) * per_direction.pow(3)
}

/// The test textures the trials use: `n_textures`, at most `testing.max_textures`.
fn tested_textures(config: &ExperimentConfig, n_textures: usize) -> usize {
    config
        .testing
        .max_textures
        .map_or(n_textures, |m| m.min(n_textures))
}

fn uniform(rng: &mut impl RngExt, range: Bounds) -> f64 {
    if range.max > range.min {
        rng.random_range(range.min..range.max)
    } else {
        range.min
    }
}

/// Runs `trials` in worlds built by `factory`, with a copy of `agent`'s model per worker thread
/// (the agent is not changed). Gives up (`Ok(None)`) as soon as `interrupt` is set: no new
/// trial starts, and the trials under way stop at their next iteration.
///
/// # Errors
/// The first error of any trial (a set-up outside the world's ranges, a rendering error).
pub fn run_trials<F: EnvironmentFactory>(
    factory: &F,
    config: &ValidConfig,
    agent: &Agent,
    trials: &[TestTrial],
    textures: &[Arc<Texture>],
    background: &Arc<Texture>,
    interrupt: &AtomicBool,
) -> Result<Option<Vec<TrialResult>>> {
    let results: Vec<Option<TrialResult>> = trials
        .par_iter()
        .map_init(
            || Agent::with_model(config, agent.model().clone()),
            |copy, trial| {
                if interrupt.load(Ordering::Relaxed) {
                    return Ok(None);
                }
                match copy {
                    Ok(copy) => run_trial(
                        factory, config, copy, trial, textures, background, interrupt,
                    ),
                    Err(e) => Err(ExperimentError::Mismatch(format!("copying the agent: {e}"))),
                }
            },
        )
        .collect::<Result<_>>()?;
    Ok(results.into_iter().collect())
}

/// Starts test trial `trial` as the testing protocol does: its own world (from `factory`,
/// showing its test texture), its set-up, a new episode of `agent`, and its own action stream.
/// [`run_trials`] and replays of trials share it, so a replay is the protocol's trial.
///
/// # Errors
/// A trial whose texture is not among `textures`; world errors.
pub fn begin_trial<F: EnvironmentFactory>(
    factory: &F,
    config: &ValidConfig,
    agent: &mut Agent,
    trial: &TestTrial,
    textures: &[Arc<Texture>],
    background: &Arc<Texture>,
) -> Result<(F::Env, RunRng)> {
    let texture = textures.get(trial.setup.texture).ok_or_else(|| {
        ExperimentError::Mismatch(format!(
            "trial {} uses test texture {} of {}",
            trial.index,
            trial.setup.texture,
            textures.len()
        ))
    })?;
    let mut env = factory.test_trial(trial.index, Arc::clone(texture), background)?;
    env.begin_interval(&trial.setup, Arc::clone(texture))?;
    agent.begin_episode();
    let rng = stream(
        config.config().testing.seed,
        &names::test_actions(trial.index),
    );
    Ok((env, rng))
}

/// The result of `trial` once its iterations are done: the world's errors and the agent's
/// reconstruction error, summed over the scales, at the last iteration.
pub fn trial_result(trial: &TestTrial, truth: &GroundTruth, agent: &Agent) -> TrialResult {
    TrialResult {
        trial: *trial,
        pan_error: truth.pan_velocity_error,
        tilt_error: truth.tilt_velocity_error,
        vergence_error: truth.vergence_error_deg,
        reconstruction_error: agent
            .perception()
            .errors
            .iter()
            .map(|&e| f64::from(e))
            .sum(),
    }
}

fn run_trial<F: EnvironmentFactory>(
    factory: &F,
    config: &ValidConfig,
    agent: &mut Agent,
    trial: &TestTrial,
    textures: &[Arc<Texture>],
    background: &Arc<Texture>,
    interrupt: &AtomicBool,
) -> Result<Option<TrialResult>> {
    let (mut env, mut rng) = begin_trial(factory, config, agent, trial, textures, background)?;
    for _ in 0..config.config().testing.iterations {
        if interrupt.load(Ordering::Relaxed) {
            return Ok(None);
        }
        agent.iterate(&mut env, Mode::Test, &mut rng)?;
    }
    Ok(Some(trial_result(trial, &env.ground_truth(), agent)))
}

/// Medians and quartiles of the absolute errors.
///
/// # Errors
/// [`ExperimentError::Mismatch`] for an empty result list.
pub fn summarize(iteration: u64, results: &[TrialResult]) -> Result<TestSummary> {
    let q = |f: fn(&TrialResult) -> f64| {
        let values: Vec<f64> = results.iter().map(|r| f(r).abs()).collect();
        quartiles(&values).map_err(|e| ExperimentError::Mismatch(format!("test summary: {e}")))
    };
    Ok(TestSummary {
        iteration,
        pan: q(|r| r.pan_error)?,
        tilt: q(|r| r.tilt_error)?,
        vergence: q(|r| r.vergence_error)?,
        reconstruction: q(|r| r.reconstruction_error)?,
    })
}

/// Column names of `tests.csv`.
pub const CSV_COLUMNS: [&str; 12] = [
    "iteration",
    "trial",
    "texture",
    "stimulus_distance",
    "fixation_distance",
    "azimuth_velocity",
    "elevation_velocity",
    "depth_velocity",
    "pan_error",
    "tilt_error",
    "vergence_error",
    "reconstruction_error",
];

/// One `tests.csv` row of a result.
pub fn csv_row(iteration: u64, r: &TrialResult) -> String {
    let s = &r.trial.setup;
    format!(
        "{iteration},{},{},{},{},{},{},{},{},{},{},{}",
        r.trial.index,
        s.texture,
        s.stimulus.distance,
        s.fixation_distance,
        s.stimulus.azimuth_velocity,
        s.stimulus.elevation_velocity,
        s.stimulus.depth_velocity,
        r.pan_error,
        r.tilt_error,
        r.vergence_error,
        r.reconstruction_error,
    )
}
