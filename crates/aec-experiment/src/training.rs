//! The training protocol of section 2.6, as a resumable run.
//!
//! Training runs in intervals (40 iterations in the paper). At each interval start a training
//! texture, the stimulus distance and velocities and the eyes' fixation distance are drawn, the
//! agent begins a new episode, and the interval runs with sampled actions, learning policy and
//! dictionaries every iteration. Test points (the testing protocol, [`crate::testing`]) are run
//! at interval boundaries evenly spaced over training, plus one before training.
//!
//! Checkpoints are written at interval boundaries (every `checkpoint_every` iterations, at every
//! test point and at the end). A checkpoint holds everything that changes: the model, the world's
//! random stream, the interval and action streams, the partial metrics window and the test
//! summaries. A resumed run therefore continues bit-identically.

use std::sync::Arc;
use std::time::Instant;

use aec_icub::{World, WorldState};
use aec_nac::NacParams;
use serde::{Deserialize, Serialize};

use crate::agent::{Agent, AgentPolicy, Mode, Model};
use crate::checkpoint;
use crate::config::ExperimentConfig;
use crate::environment::IcubEnvironment;
use crate::error::{ExperimentError, Result};
use crate::run_dir::{CsvLog, RunDir, RunDirError};
use crate::seed::{RunRng, stream};
use crate::testing::{self, TestSummary, TestTrial};
use crate::textures::TextureSet;

/// Everything a checkpoint holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrainingState {
    /// The run seed.
    pub seed: u64,
    /// Iterations done.
    pub iteration: u64,
    /// The learned state.
    pub model: Model,
    /// The world's state (at an interval boundary only its random stream matters); `None`
    /// before the first checkpoint.
    pub world: Option<WorldState>,
    /// Stream of the interval draws.
    pub interval_rng: RunRng,
    /// Stream of the sampled actions.
    pub action_rng: RunRng,
    /// The metrics window in progress.
    pub window: MetricsWindow,
    /// The summaries of the test points done.
    pub tests: Vec<TestSummary>,
    /// Wall time spent training and testing so far (s).
    pub wall_seconds: f64,
}

impl TrainingState {
    /// The state of a new run: a new model, fresh streams, nothing done.
    ///
    /// # Errors
    /// Invalid dictionary, coder or learner parameters.
    pub fn fresh(config: &ExperimentConfig, seed: u64) -> Result<Self> {
        Ok(Self {
            seed,
            iteration: 0,
            model: Model::new(config, seed)?,
            world: None,
            interval_rng: stream(seed, "training/intervals"),
            action_rng: stream(seed, "training/actions"),
            window: MetricsWindow::default(),
            tests: Vec::new(),
            wall_seconds: 0.0,
        })
    }
}

/// Training metrics summed over a window of iterations.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsWindow {
    /// Iterations in the window so far.
    pub iterations: u64,
    /// Sum of each scale's reconstruction error.
    pub reconstruction: Vec<f64>,
    /// Sum of the reward.
    pub reward: f64,
    /// Sum of |TD error| over the iterations that had one.
    pub td_error: f64,
    /// Iterations with a TD error.
    pub td_updates: u64,
    /// Sum of |vergence error| (deg).
    pub vergence: f64,
    /// Sum of |pan velocity error| (deg/iteration).
    pub pan: f64,
    /// Sum of |tilt velocity error| (deg/iteration).
    pub tilt: f64,
    /// Gaze resets.
    pub resets: u64,
    /// Sum of each actor's policy entropy (nats) at its training decisions.
    pub entropy: Vec<f64>,
    /// Training decisions of the learner (none for the random policy).
    pub decisions: u64,
}

impl MetricsWindow {
    fn columns(config: &ExperimentConfig) -> Vec<String> {
        let mut columns = vec!["iteration".to_owned()];
        columns.extend(
            config
                .scales
                .iter()
                .map(|s| format!("reconstruction_{}", s.name)),
        );
        columns.extend(
            [
                "reward",
                "td_error",
                "vergence_error",
                "pan_error",
                "tilt_error",
                "gaze_resets",
            ]
            .map(str::to_owned),
        );
        columns.extend(
            config
                .agent
                .joints
                .iter()
                .map(|j| format!("entropy_{}", j.name())),
        );
        columns
    }

    fn row(&self, iteration: u64, n_joints: usize) -> String {
        let n = self.iterations.max(1) as f64;
        let mut row = iteration.to_string();
        for e in &self.reconstruction {
            row.push_str(&format!(",{}", e / n));
        }
        let td = if self.td_updates > 0 {
            self.td_error / self.td_updates as f64
        } else {
            f64::NAN
        };
        row.push_str(&format!(
            ",{},{td},{},{},{},{}",
            self.reward / n,
            self.vergence / n,
            self.pan / n,
            self.tilt / n,
            self.resets
        ));
        for h in &self.entropy {
            row.push_str(&format!(",{}", h / self.decisions as f64));
        }
        if self.entropy.is_empty() {
            for _ in 0..n_joints {
                row.push_str(",NaN");
            }
        }
        row
    }
}

/// Entropy `-sum p ln p` (nats) of one actor's action probabilities.
fn entropy(probabilities: &[f32]) -> f64 {
    probabilities
        .iter()
        .filter(|&&p| p > 0.0)
        .map(|&p| -f64::from(p) * f64::from(p).ln())
        .sum()
}

/// What a running training reports to its observer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Progress {
    /// Training reached `iteration` of `total`.
    Training {
        /// Iterations done.
        iteration: u64,
        /// Iterations in the whole run.
        total: u64,
    },
    /// A test point starts.
    TestStarted {
        /// Training iteration of the test point.
        iteration: u64,
        /// Trials in the test.
        trials: usize,
    },
    /// A test point is done.
    TestDone(TestSummary),
}

/// A training run in a run directory.
pub struct Trainer {
    config: ExperimentConfig,
    run: RunDir,
    textures: TextureSet,
    trials: Vec<TestTrial>,
    agent: Agent,
    env: IcubEnvironment,
    draw: aec_icub::TrainingDraw,
    state: TrainingState,
    metrics: CsvLog,
    tests: CsvLog,
    pending_metrics: Vec<String>,
    pending_tests: Vec<String>,
    /// The interval boundary whose tests and checkpoint are done (a resumed run's checkpoint).
    boundary_done: Option<u64>,
}

impl std::fmt::Debug for Trainer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer")
            .field("run", &self.run)
            .field("iteration", &self.state.iteration)
            .finish()
    }
}

impl Trainer {
    /// Starts a new run in `root` (which must not hold one yet): writes the resolved config and
    /// builds a fresh agent from `seed`.
    ///
    /// # Errors
    /// An invalid configuration, an existing run, unreadable textures, I/O errors.
    pub fn start(root: &std::path::Path, config: ExperimentConfig, seed: u64) -> Result<Self> {
        config.validate()?;
        let run = RunDir::create(root)?;
        let state = TrainingState::fresh(&config, seed)?;
        RunDir::write_atomic(&run.config(), config.to_toml()?.as_bytes())?;
        RunDir::write_atomic(&run.seed(), format!("{seed}\n").as_bytes())?;
        Self::assemble(run, config, state)
    }

    /// Opens the run in `root` and continues from its checkpoint (or from the start if it was
    /// killed before the first checkpoint). Rows written after the checkpoint are dropped.
    ///
    /// # Errors
    /// Not a run, a damaged checkpoint or config, I/O errors.
    pub fn resume(root: &std::path::Path) -> Result<Self> {
        let run = RunDir::open(root)?;
        let config = ExperimentConfig::load(&run.config())?;
        let seed = run.read_seed()?;
        if !run.checkpoint().exists() {
            // Killed before the first checkpoint: start over.
            for path in [run.metrics(), run.tests()] {
                if path.exists() {
                    std::fs::remove_file(&path)
                        .map_err(|source| RunDirError::Io { path, source })?;
                }
            }
            let state = TrainingState::fresh(&config, seed)?;
            return Self::assemble(run, config, state);
        }
        let state: TrainingState = checkpoint::load(&run.checkpoint())?;
        if state.seed != seed {
            return Err(ExperimentError::Mismatch(format!(
                "checkpoint seed {} but run seed {seed}",
                state.seed
            )));
        }
        let mut trainer = Self::assemble(run, config, state)?;
        trainer.metrics.truncate_after(trainer.state.iteration)?;
        trainer.tests.truncate_after(trainer.state.iteration)?;
        trainer.boundary_done = Some(trainer.state.iteration);
        Ok(trainer)
    }

    fn assemble(run: RunDir, config: ExperimentConfig, state: TrainingState) -> Result<Self> {
        let textures = TextureSet::load(&config)?;
        let agent = Agent::with_model(&config, state.model.clone())?;
        let world_params = config.world.clone().check()?;
        let first = Arc::clone(&textures.train[0]);
        let mut world = World::new(
            world_params,
            Arc::clone(&first),
            Arc::clone(&textures.background),
            stream(state.seed, "world/resets"),
        )?;
        if let Some(snapshot) = &state.world {
            world.restore(snapshot, first)?;
        }
        let env = IcubEnvironment::new(world, config.agent.view);
        let draw = config.draw.clone().check()?;
        let trials = testing::test_trials(&config, textures.test.len());
        let columns = MetricsWindow::columns(&config);
        let metrics = CsvLog::new(
            run.metrics(),
            &columns.iter().map(String::as_str).collect::<Vec<_>>(),
        );
        let tests = CsvLog::new(run.tests(), &testing::CSV_COLUMNS);
        Ok(Self {
            config,
            run,
            textures,
            trials,
            agent,
            env,
            draw,
            state,
            metrics,
            tests,
            pending_metrics: Vec::new(),
            pending_tests: Vec::new(),
            boundary_done: None,
        })
    }

    /// The run directory.
    pub fn run_dir(&self) -> &RunDir {
        &self.run
    }

    /// The configuration.
    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }

    /// Iterations done.
    pub fn iteration(&self) -> u64 {
        self.state.iteration
    }

    /// The agent.
    pub fn agent(&self) -> &Agent {
        &self.agent
    }

    /// The run's textures (training, test and background).
    pub fn textures(&self) -> &TextureSet {
        &self.textures
    }

    /// The summaries of the test points done so far.
    pub fn test_summaries(&self) -> &[TestSummary] {
        &self.state.tests
    }

    /// The iterations at which the testing protocol runs: before training and at
    /// `test_points` evenly spaced interval boundaries up to the end.
    pub fn test_iterations(&self) -> Vec<u64> {
        let t = &self.config.training;
        let mut points = vec![0];
        if t.test_points > 0 && t.iterations > 0 {
            for i in 1..=t.test_points {
                let at = (t.iterations * i / t.test_points).div_ceil(t.interval) * t.interval;
                points.push(at.min(t.iterations.div_ceil(t.interval) * t.interval));
            }
        }
        points.dedup();
        points
    }

    /// Runs until `stop` iterations are done (the end of training if `None`; rounded up to an
    /// interval boundary), testing and checkpointing on the way, and writes a checkpoint there.
    ///
    /// # Errors
    /// From the agent, the world, the test protocol or the run files.
    pub fn run(&mut self, stop: Option<u64>, observer: &mut dyn FnMut(Progress)) -> Result<()> {
        let t = self.config.training.clone();
        let end = t.iterations.div_ceil(t.interval) * t.interval;
        let stop = stop.map_or(end, |s| (s.div_ceil(t.interval) * t.interval).min(end));
        let tests = self.test_iterations();
        let started = Instant::now();
        let wall_before = self.state.wall_seconds;
        while self.state.iteration <= stop {
            let it = self.state.iteration;
            if it.is_multiple_of(t.interval) {
                if self.boundary_done != Some(it) {
                    if tests.contains(&it) {
                        self.test_point(observer)?;
                    }
                    if it.is_multiple_of(t.checkpoint_every) || tests.contains(&it) || it == stop {
                        self.state.wall_seconds = wall_before + started.elapsed().as_secs_f64();
                        self.checkpoint()?;
                    }
                    self.boundary_done = Some(it);
                }
                if it >= stop {
                    break;
                }
                let setup = self
                    .draw
                    .draw(self.textures.train.len(), &mut self.state.interval_rng)?;
                let texture = Arc::clone(&self.textures.train[setup.texture]);
                self.env.begin_interval(&setup, texture)?;
                self.agent.begin_episode();
            }
            self.train_iteration()?;
            self.state.iteration += 1;
            if self.state.iteration.is_multiple_of(t.metrics_window) {
                self.pending_metrics.push(
                    self.state
                        .window
                        .row(self.state.iteration, self.config.agent.joints.len()),
                );
                self.state.window = MetricsWindow::default();
            }
            if self.state.iteration.is_multiple_of(100) {
                observer(Progress::Training {
                    iteration: self.state.iteration,
                    total: end,
                });
            }
        }
        Ok(())
    }

    fn train_iteration(&mut self) -> Result<()> {
        if let Some(annealing) = self.config.training.learner_annealing
            && let AgentPolicy::Nac(nac) = &mut self.agent.model_mut().policy
        {
            let scale = annealing.scale_at(self.state.iteration, self.config.training.iterations);
            nac.set_params(NacParams::check(self.config.learner)?.with_rates_scaled(scale)?)?;
        }
        let report = self
            .agent
            .iterate(&mut self.env, Mode::Train, &mut self.state.action_rng)?;
        let w = &mut self.state.window;
        let perception = self.agent.perception();
        if w.reconstruction.len() != perception.errors.len() {
            w.reconstruction = vec![0.0; perception.errors.len()];
        }
        for (sum, &e) in w.reconstruction.iter_mut().zip(&perception.errors) {
            *sum += f64::from(e);
        }
        w.reward += perception.reward;
        if let AgentPolicy::Nac(nac) = &self.agent.model().policy {
            if let Some(td) = nac.td_error() {
                w.td_error += f64::from(td).abs();
                w.td_updates += 1;
            }
            if let Some(pi) = nac.last_decision_probabilities() {
                w.entropy.resize(nac.n_actors(), 0.0);
                for (k, sum) in w.entropy.iter_mut().enumerate() {
                    *sum += entropy(&pi[nac.actor_rows(k)?]);
                }
                w.decisions += 1;
            }
        }
        let truth = self.env.ground_truth();
        w.vergence += truth.vergence_error_deg.abs();
        w.pan += truth.pan_velocity_error.abs();
        w.tilt += truth.tilt_velocity_error.abs();
        w.resets += u64::from(report.gaze_reset);
        w.iterations += 1;
        Ok(())
    }

    fn test_point(&mut self, observer: &mut dyn FnMut(Progress)) -> Result<()> {
        let it = self.state.iteration;
        observer(Progress::TestStarted {
            iteration: it,
            trials: self.trials.len(),
        });
        let results = testing::run_trials(
            &self.config,
            &self.agent,
            &self.trials,
            &self.textures.test,
            &self.textures.background,
        )?;
        self.pending_tests
            .extend(results.iter().map(|r| testing::csv_row(it, r)));
        let summary = testing::summarize(it, &results)?;
        self.state.tests.push(summary);
        observer(Progress::TestDone(summary));
        Ok(())
    }

    /// Flushes the rows, then writes the checkpoint and the summary.
    fn checkpoint(&mut self) -> Result<()> {
        self.metrics.append(&self.pending_metrics)?;
        self.tests.append(&self.pending_tests)?;
        self.pending_metrics.clear();
        self.pending_tests.clear();
        self.state.model = self.agent.model().clone();
        self.state.world = Some(self.env.world().snapshot());
        checkpoint::save(&self.run.checkpoint(), &self.state)?;
        let summary = serde_json::json!({
            "seed": self.state.seed,
            "iterations_done": self.state.iteration,
            "iterations_total": self.config.training.iterations,
            "wall_seconds": self.state.wall_seconds,
            "tests": self.state.tests,
        });
        let text = serde_json::to_string_pretty(&summary)
            .map_err(|e| ExperimentError::Mismatch(e.to_string()))?;
        RunDir::write_atomic(&self.run.summary(), text.as_bytes())?;
        Ok(())
    }
}
