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
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use aec_icub::WorldState;
use aec_nac::NacValidParams;
use serde::{Deserialize, Serialize};

use crate::agent::{Agent, AgentPolicy, Mode, Model};
use crate::checkpoint;
use crate::config::{ExperimentConfig, ValidConfig};
use crate::continuation;
use crate::environment::{EnvironmentFactory, IcubFactory, ProtocolEnvironment};
use crate::error::{ExperimentError, Result};
use crate::npy::{NpyData, npy_bytes};
use crate::run_dir::{CsvLog, FileDigest, RunDir, RunDirError, RunLock};
use crate::seed::{RunRng, names, stream};
use crate::testing::{self, TestSummary, TestTrial};
use crate::textures::TextureSet;

/// Everything a checkpoint holds; `S` is the world's snapshot ([`ProtocolEnvironment::Snapshot`],
/// the iCub world's by default).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound(
    serialize = "S: Serialize",
    deserialize = "S: serde::de::DeserializeOwned"
))]
pub struct TrainingState<S = WorldState> {
    /// The run seed.
    pub seed: u64,
    /// Iterations done.
    pub iteration: u64,
    /// The learned state.
    pub model: Model,
    /// The world's state (at an interval boundary only its random stream matters); `None`
    /// before the first checkpoint.
    pub world: Option<S>,
    /// Stream of the interval draws.
    pub interval_rng: RunRng,
    /// Stream of the sampled actions.
    pub action_rng: RunRng,
    /// The metrics window in progress.
    pub window: MetricsWindow,
    /// The summaries of the test points done.
    pub tests: Vec<TestSummary>,
    /// What the run is: its resolved configuration and texture set, checked on resume. `None`
    /// in a checkpoint of format version 4, which did not record it.
    pub identity: Option<RunIdentity>,
    /// The digests of `metrics.csv` and `tests.csv` as they were when the checkpoint was
    /// written, checked by resume and by every reader. `None` in a checkpoint of format version
    /// 4 or 5, which did not record them.
    pub rows: Option<RowDigests>,
}

/// What a checkpoint records of the two CSV files of its run: the digest of each file's bytes
/// up to the checkpoint (header included). Since a run is a pure function of its configuration
/// and seed, these are the same for two runs of the same configuration and seed, and differ
/// for a run of another seed or configuration, or a file with one value edited.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RowDigests {
    /// `metrics.csv`.
    pub metrics: FileDigest,
    /// `tests.csv`.
    pub tests: FileDigest,
}

/// A checkpoint of format version 5: the state without the row digests.
#[derive(Deserialize)]
#[serde(bound(deserialize = "S: serde::de::DeserializeOwned"))]
struct TrainingStateV5<S> {
    seed: u64,
    iteration: u64,
    model: Model,
    world: Option<S>,
    interval_rng: RunRng,
    action_rng: RunRng,
    window: MetricsWindow,
    tests: Vec<TestSummary>,
    identity: Option<RunIdentity>,
}

/// A checkpoint of format version 4: the same state with the wall time where the identity is
/// now (read so that older runs resume; the identity is then taken from their `config.toml`).
#[derive(Deserialize)]
#[serde(bound(deserialize = "S: serde::de::DeserializeOwned"))]
struct TrainingStateV4<S> {
    seed: u64,
    iteration: u64,
    model: Model,
    world: Option<S>,
    interval_rng: RunRng,
    action_rng: RunRng,
    window: MetricsWindow,
    tests: Vec<TestSummary>,
    #[allow(
        dead_code,
        reason = "read to skip it: timing is kept out of checkpoints now"
    )]
    wall_seconds: f64,
}

impl TrainingState {
    /// Reads the checkpoint of an iCub run at `path` (see [`TrainingState::read`]).
    ///
    /// # Errors
    /// As [`checkpoint::load`].
    pub fn load(path: &std::path::Path) -> Result<Self, checkpoint::CheckpointError> {
        Self::read(path)
    }
}

impl<S: serde::de::DeserializeOwned> TrainingState<S> {
    /// Reads the checkpoint at `path`, of this format version or of version 4 or 5 (without
    /// identity or row digests: a resumed run records them from its files), for a world whose
    /// snapshot is `S`.
    ///
    /// # Errors
    /// As [`checkpoint::load`].
    pub fn read(path: &std::path::Path) -> Result<Self, checkpoint::CheckpointError> {
        checkpoint::load_with(
            path,
            &[checkpoint::FORMAT_VERSION, 5, 4],
            |version, payload| {
                Ok(match version {
                    4 => Self::from_v4(checkpoint::decode(path, payload)?),
                    5 => {
                        let old: TrainingStateV5<S> = checkpoint::decode(path, payload)?;
                        Self {
                            seed: old.seed,
                            iteration: old.iteration,
                            model: old.model,
                            world: old.world,
                            interval_rng: old.interval_rng,
                            action_rng: old.action_rng,
                            window: old.window,
                            tests: old.tests,
                            identity: old.identity,
                            rows: None,
                        }
                    }
                    _ => checkpoint::decode(path, payload)?,
                })
            },
        )
    }

    fn from_v4(old: TrainingStateV4<S>) -> Self {
        Self {
            seed: old.seed,
            iteration: old.iteration,
            model: old.model,
            world: old.world,
            interval_rng: old.interval_rng,
            action_rng: old.action_rng,
            window: old.window,
            tests: old.tests,
            identity: None,
            rows: None,
        }
    }
}

impl<S> TrainingState<S> {
    /// The state of a new run: a new model, fresh streams, nothing done.
    ///
    /// # Errors
    /// Invalid dictionary, coder or learner parameters.
    pub fn fresh(config: &ValidConfig, seed: u64, identity: RunIdentity) -> Result<Self> {
        Ok(Self::starting(Model::new(config, seed)?, seed, identity))
    }

    /// The state of a new run around `model` (a new one, or a continued run's source model):
    /// fresh streams from `seed`, nothing done.
    pub fn starting(model: Model, seed: u64, identity: RunIdentity) -> Self {
        Self {
            seed,
            iteration: 0,
            model,
            world: None,
            interval_rng: stream(seed, names::TRAINING_INTERVALS),
            action_rng: stream(seed, names::TRAINING_ACTIONS),
            window: MetricsWindow::default(),
            tests: Vec::new(),
            identity: Some(identity),
            rows: Some(RowDigests::default()),
        }
    }
}

/// What a run is, beyond its seed: the resolved configuration it was started with and the
/// texture set it trains and tests on. A resumed run must still be the same run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunIdentity {
    /// The resolved configuration as TOML (the run's `config.toml` when it started).
    pub config: String,
    /// CRC-32 of every texture's pixels (training, test, background, in order).
    pub textures: u32,
}

impl RunIdentity {
    /// The identity of a run of `config` on `textures`.
    ///
    /// # Errors
    /// [`crate::ConfigError::Serialize`] (not expected for a valid configuration).
    pub fn of(config: &ValidConfig, textures: &TextureSet) -> Result<Self> {
        let mut hasher = crc32fast::Hasher::new();
        for texture in textures
            .train
            .iter()
            .chain(&textures.test)
            .chain(std::iter::once(&textures.background))
        {
            hasher.update(&(texture.width() as u64).to_le_bytes());
            hasher.update(&(texture.height() as u64).to_le_bytes());
            let bytes: Vec<u8> = texture
                .pixels()
                .iter()
                .flat_map(|p| p.to_le_bytes())
                .collect();
            hasher.update(&bytes);
        }
        Ok(Self {
            config: config.config().to_toml()?,
            textures: hasher.finalize(),
        })
    }

    /// A short fingerprint: the CRC-32 of the configuration and that of the textures, in hex.
    pub fn fingerprint(&self) -> String {
        format!(
            "{:08x}-{:08x}",
            crc32fast::hash(self.config.as_bytes()),
            self.textures
        )
    }

    /// The keys (dotted TOML paths) whose values differ between this identity's configuration
    /// and `config`; empty when they are the same.
    pub fn changed_keys(&self, config: &ExperimentConfig) -> Result<Vec<String>> {
        let ours: toml::Table =
            toml::from_str(&self.config).map_err(|e| crate::ConfigError::Parse {
                origin: "the checkpoint's configuration".into(),
                source: Box::new(e),
            })?;
        let theirs: toml::Table =
            toml::from_str(&config.to_toml()?).map_err(|e| crate::ConfigError::Parse {
                origin: "config.toml".into(),
                source: Box::new(e),
            })?;
        Ok(crate::config::table_diff(&ours, &theirs))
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
    /// The column names of `metrics.csv` for `config`.
    pub fn columns(config: &ValidConfig) -> Vec<String> {
        let config = config.config();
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

/// The means of one finished metrics window, as progress reports show them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindowMeans {
    /// Iteration at the window's end.
    pub iteration: u64,
    /// Reconstruction error summed over the scales.
    pub reconstruction: f64,
    /// |vergence error| (deg).
    pub vergence: f64,
    /// |pan velocity error| (deg/iteration).
    pub pan: f64,
    /// |tilt velocity error| (deg/iteration).
    pub tilt: f64,
}

impl MetricsWindow {
    fn means(&self, iteration: u64) -> WindowMeans {
        let n = self.iterations.max(1) as f64;
        WindowMeans {
            iteration,
            reconstruction: self.reconstruction.iter().sum::<f64>() / n,
            vergence: self.vergence / n,
            pan: self.pan / n,
            tilt: self.tilt / n,
        }
    }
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
    /// A checkpoint was written at `iteration`.
    Checkpoint {
        /// Iterations done.
        iteration: u64,
        /// Iterations in the whole run.
        total: u64,
        /// The last finished metrics window, if any.
        window: Option<WindowMeans>,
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

/// How [`Trainer::run`] ended; a checkpoint is written in every case.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// Training is complete.
    Finished,
    /// Stopped at the requested iteration (an interval boundary).
    Stopped {
        /// Iterations done.
        iteration: u64,
    },
    /// Stopped early because the interrupt flag was set (at the next interval boundary, or
    /// during a test point, which a resumed run repeats).
    Interrupted {
        /// Iterations done.
        iteration: u64,
    },
}

/// A training run in a run directory, in the worlds `F` builds (the simulated iCub by default).
pub struct Trainer<F: EnvironmentFactory = IcubFactory> {
    config: ValidConfig,
    run: RunDir,
    _lock: RunLock,
    textures: TextureSet,
    trials: Vec<TestTrial>,
    agent: Agent,
    /// The learner's parameters, checked once (annealing scales their rates per iteration).
    learner: NacValidParams,
    factory: F,
    env: F::Env,
    draw: aec_icub::TrainingDrawValidParams,
    state: TrainingState<EnvSnapshot<F>>,
    metrics: CsvLog,
    tests: CsvLog,
    pending_metrics: Vec<String>,
    pending_tests: Vec<String>,
    /// The interval boundary whose checkpoint is written (a resumed run's checkpoint).
    boundary_done: Option<u64>,
    /// Wall time of the run before this process (from `summary.json`).
    wall_before: f64,
    last_window: Option<WindowMeans>,
    interrupt: Arc<AtomicBool>,
}

/// The world snapshot a trainer's checkpoints hold.
type EnvSnapshot<F> = <<F as EnvironmentFactory>::Env as ProtocolEnvironment>::Snapshot;

impl<F: EnvironmentFactory> std::fmt::Debug for Trainer<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Trainer")
            .field("run", &self.run)
            .field("iteration", &self.state.iteration)
            .finish()
    }
}

/// The parts of a trainer that do not touch the run directory.
struct Parts<F: EnvironmentFactory> {
    textures: TextureSet,
    trials: Vec<TestTrial>,
    agent: Agent,
    learner: NacValidParams,
    factory: F,
    env: F::Env,
    draw: aec_icub::TrainingDrawValidParams,
}

impl<F: EnvironmentFactory> Parts<F> {
    fn build(
        config: &ValidConfig,
        state: &TrainingState<EnvSnapshot<F>>,
        textures: TextureSet,
        factory: F,
    ) -> Result<Self> {
        let agent = Agent::with_model(config, state.model.clone())?;
        let first = Arc::clone(&textures.train[0]);
        let mut env = factory.training(state.seed, Arc::clone(&first), &textures.background)?;
        if let Some(snapshot) = &state.world {
            env.restore(snapshot, first)?;
        }
        let draw = config.draw().clone();
        let trials = testing::test_trials(config, textures.test.len());
        Ok(Self {
            textures,
            trials,
            agent,
            learner: config.learner(),
            factory,
            env,
            draw,
        })
    }
}

impl Trainer<IcubFactory> {
    /// Starts a new run of the simulated iCub world in `root`; see [`Trainer::start_with`].
    ///
    /// # Errors
    /// As [`Trainer::start_with`].
    pub fn start(root: &std::path::Path, config: ValidConfig, seed: u64) -> Result<Self> {
        let factory = IcubFactory::new(&config);
        Self::start_with(root, config, seed, factory)
    }

    /// Continues the run of the simulated iCub world in `root`; see [`Trainer::resume_with`].
    ///
    /// # Errors
    /// As [`Trainer::resume_with`].
    pub fn resume(root: &std::path::Path) -> Result<Self> {
        Self::resume_with(root, |config| Ok(IcubFactory::new(config)))
    }

    /// Starts a continued run of the simulated iCub world in `root`; see
    /// [`Trainer::continue_with`].
    ///
    /// # Errors
    /// As [`Trainer::continue_with`].
    pub fn continue_from(
        source: &std::path::Path,
        root: &std::path::Path,
        config: ValidConfig,
        seed: u64,
    ) -> Result<Self> {
        let factory = IcubFactory::new(&config);
        Self::continue_with(source, root, config, seed, factory)
    }
}

impl<F: EnvironmentFactory> Trainer<F> {
    /// Starts a new run in `root` (which must not hold one yet) in the worlds `factory` builds:
    /// checks the memory the configuration needs, builds the textures and a fresh agent from `seed`, and only then
    /// creates the run directory and writes the resolved config. A start that fails leaves no
    /// run behind.
    ///
    /// # Errors
    /// An invalid configuration, an existing or locked run, unreadable textures, I/O errors.
    pub fn start_with(
        root: &std::path::Path,
        config: ValidConfig,
        seed: u64,
        factory: F,
    ) -> Result<Self> {
        RunDir::check_free(root)?;
        config.check_memory()?;
        let textures = TextureSet::load(&config)?;
        let state = TrainingState::fresh(&config, seed, RunIdentity::of(&config, &textures)?)?;
        let parts = Parts::build(&config, &state, textures, factory)?;
        let new = RunDir::start(root, seed, &config.config().to_toml()?)?;
        Ok(Self::assemble(new.dir, new.lock, config, state, parts, 0.0))
    }

    /// Starts a continued run in `root` (see [`crate::continuation`]): a new run of `config`
    /// (from [`continuation::continuation_config`]) and `seed` whose model is that of the
    /// latest checkpoint of the run in `source`, recorded in `continued_from.json`. Like
    /// [`Trainer::start_with`], a start that fails leaves no run behind.
    ///
    /// # Errors
    /// As [`Trainer::start_with`]; a source without a checkpoint or whose model does not fit
    /// `config`.
    pub fn continue_with(
        source: &std::path::Path,
        root: &std::path::Path,
        config: ValidConfig,
        seed: u64,
        factory: F,
    ) -> Result<Self> {
        RunDir::check_free(root)?;
        config.check_memory()?;
        let (model, record) = continuation::source_model(source, root, &config, seed)?;
        let textures = TextureSet::load(&config)?;
        let state = TrainingState::starting(model, seed, RunIdentity::of(&config, &textures)?);
        let parts = Parts::build(&config, &state, textures, factory)?;
        let new = continuation::start_dir(root, seed, &config.config().to_toml()?, &record)?;
        Ok(Self::assemble(new.dir, new.lock, config, state, parts, 0.0))
    }

    /// Opens the run in `root` and continues, in the worlds of the factory that `factory` builds
    /// from the run's stored configuration, from its checkpoint (or from the start if it was
    /// killed before the first checkpoint). Takes the run's lock, removes temporary files a
    /// kill left, drops the rows written after the checkpoint, and refuses a run whose
    /// `config.toml` or textures are no longer those it was started with, or whose
    /// `metrics.csv` / `tests.csv` lost rows.
    ///
    /// # Errors
    /// Not a run, a run in use, a changed configuration or texture set, missing rows, a
    /// damaged checkpoint or config, I/O errors.
    pub fn resume_with(
        root: &std::path::Path,
        factory: impl FnOnce(&ValidConfig) -> Result<F>,
    ) -> Result<Self> {
        let run = RunDir::open(root)?;
        let lock = run.lock()?;
        run.remove_stale_temporaries(&lock)?;
        let config = ExperimentConfig::load(&run.config())?;
        let factory = factory(&config)?;
        config.check_memory()?;
        let seed = run.read_seed()?;
        let textures = TextureSet::load(&config)?;
        let identity = RunIdentity::of(&config, &textures)?;
        if !run.checkpoint().exists() {
            // Killed before the first checkpoint: start over (a continued run from its
            // source's model).
            for path in [run.metrics(), run.tests()] {
                if path.exists() {
                    std::fs::remove_file(&path)
                        .map_err(|source| RunDirError::Io { path, source })?;
                }
            }
            let model = match continuation::read_record(run.root())? {
                Some(record) => continuation::restart_model(run.root(), &record, &config, seed)?,
                None => Model::new(&config, seed)?,
            };
            let state = TrainingState::starting(model, seed, identity);
            let parts = Parts::build(&config, &state, textures, factory)?;
            return Ok(Self::assemble(run, lock, config, state, parts, 0.0));
        }
        let mut state = TrainingState::<EnvSnapshot<F>>::read(&run.checkpoint())?;
        if state.seed != seed {
            return Err(ExperimentError::Mismatch(format!(
                "checkpoint seed {} but run seed {seed}",
                state.seed
            )));
        }
        match &state.identity {
            Some(stored) => {
                let keys = stored.changed_keys(config.config())?;
                if !keys.is_empty() {
                    return Err(ExperimentError::ConfigChanged {
                        path: run.config(),
                        keys,
                    });
                }
                if stored.textures != identity.textures {
                    return Err(ExperimentError::TexturesChanged {
                        path: run.root().to_path_buf(),
                        stored: stored.fingerprint(),
                        found: identity.fingerprint(),
                    });
                }
            }
            // A version-4 checkpoint: nothing to compare with; from now on it is recorded.
            None => state.identity = Some(identity),
        }
        let parts = Parts::build(&config, &state, textures, factory)?;
        let wall_before = read_wall_seconds(&run);
        let mut trainer = Self::assemble(run, lock, config, state, parts, wall_before);
        trainer.check_rows()?;
        // A kill between the checkpoint's rename and the summary's leaves an older summary.
        trainer.write_summary(wall_before)?;
        trainer.boundary_done = Some(trainer.state.iteration);
        Ok(trainer)
    }

    fn assemble(
        run: RunDir,
        lock: RunLock,
        config: ValidConfig,
        state: TrainingState<EnvSnapshot<F>>,
        parts: Parts<F>,
        wall_before: f64,
    ) -> Self {
        let columns = MetricsWindow::columns(&config);
        let metrics = CsvLog::new(
            run.metrics(),
            &columns.iter().map(String::as_str).collect::<Vec<_>>(),
        );
        let tests = CsvLog::new(run.tests(), &testing::CSV_COLUMNS);
        Self {
            config,
            run,
            _lock: lock,
            textures: parts.textures,
            trials: parts.trials,
            agent: parts.agent,
            learner: parts.learner,
            factory: parts.factory,
            env: parts.env,
            draw: parts.draw,
            state,
            metrics,
            tests,
            pending_metrics: Vec::new(),
            pending_tests: Vec::new(),
            boundary_done: None,
            wall_before,
            last_window: None,
            interrupt: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Drops the rows written after the checkpoint and checks that the rows up to it are all
    /// there: `iteration / metrics_window` rows of metrics, every trial of every test point.
    fn check_rows(&mut self) -> Result<()> {
        let it = self.state.iteration;
        let metrics = self.metrics.truncate_after(it)?;
        // A test point at the checkpoint's own iteration may be missing from it (interrupted,
        // then repeated by a run killed before its next checkpoint): keep only the tests the
        // checkpoint holds.
        let tested = |row: u64| self.state.tests.iter().any(|s| s.iteration == row);
        let tests = self
            .tests
            .retain(|row| row < it || (row == it && tested(row)))?;
        let expected = [
            (
                &self.metrics,
                metrics,
                it / self.config.config().training.metrics_window,
            ),
            (
                &self.tests,
                tests,
                (self.state.tests.len() * self.trials.len()) as u64,
            ),
        ];
        for (log, found, expected) in expected {
            if found != expected {
                return Err(RunDirError::RowsMissing {
                    path: log.path().to_path_buf(),
                    iteration: it,
                    found,
                    expected,
                }
                .into());
            }
        }
        // The rows are all there; are they those the run wrote?
        let read = |log: &CsvLog| -> Result<String> {
            match std::fs::read_to_string(log.path()) {
                Ok(text) => Ok(text),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(String::new()),
                Err(source) => Err(RunDirError::Io {
                    path: log.path().to_path_buf(),
                    source,
                }
                .into()),
            }
        };
        let metrics = read(&self.metrics)?;
        let tests = read(&self.tests)?;
        match self.state.rows {
            Some(rows) => {
                for (log, text, digest) in [
                    (&self.metrics, &metrics, rows.metrics),
                    (&self.tests, &tests, rows.tests),
                ] {
                    let covered = digest.covered(text, log.path(), it)?;
                    if covered.len() != text.len() {
                        return Err(RunDirError::RowsChanged {
                            path: log.path().to_path_buf(),
                            iteration: it,
                            reason: format!(
                                "{} bytes past the {} the checkpoint covers",
                                text.len() - covered.len(),
                                covered.len()
                            ),
                        }
                        .into());
                    }
                }
            }
            // A checkpoint of format 4 or 5: the files as they are now are recorded.
            None => {
                self.state.rows = Some(RowDigests {
                    metrics: FileDigest::of(metrics.as_bytes()),
                    tests: FileDigest::of(tests.as_bytes()),
                });
            }
        }
        Ok(())
    }

    /// The flag that stops [`Trainer::run`] early: when it is set (by a signal handler, say)
    /// the run finishes the current interval (or abandons the current test point), writes a
    /// checkpoint and returns [`RunEnd::Interrupted`].
    pub fn interrupt_flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.interrupt)
    }

    /// Uses `flag` as the interrupt flag (see [`Trainer::interrupt_flag`]).
    pub fn set_interrupt_flag(&mut self, flag: Arc<AtomicBool>) {
        self.interrupt = flag;
    }

    /// The run directory.
    pub fn run_dir(&self) -> &RunDir {
        &self.run
    }

    /// The configuration.
    pub fn config(&self) -> &ExperimentConfig {
        self.config.config()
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

    /// The trials of every test point.
    pub fn test_trials(&self) -> &[TestTrial] {
        &self.trials
    }

    /// The summaries of the test points done so far.
    pub fn test_summaries(&self) -> &[TestSummary] {
        &self.state.tests
    }

    /// The run's identity fingerprint (configuration and textures; also in `summary.json`).
    pub fn fingerprint(&self) -> String {
        self.state
            .identity
            .as_ref()
            .map_or_else(String::new, RunIdentity::fingerprint)
    }

    /// The iterations at which the testing protocol runs: before training and at
    /// `test_points` evenly spaced interval boundaries up to the end.
    pub fn test_iterations(&self) -> Vec<u64> {
        test_iterations(&self.config.config().training)
    }

    /// The interval boundary at which `run(Some(stop))` stops: `stop` rounded up to a whole
    /// interval, at most the end of training.
    pub fn stop_boundary(&self, stop: u64) -> u64 {
        let t = &self.config.config().training;
        stop.div_ceil(t.interval)
            .saturating_mul(t.interval)
            .min(t.iterations)
    }

    /// Runs until `stop` iterations are done (the end of training if `None`; rounded up to an
    /// interval boundary, see [`Trainer::stop_boundary`]), testing and checkpointing on the way,
    /// and writes a checkpoint where it ends. Ends early when the interrupt flag is set.
    /// Training uses a second core only when called on a rayon pool worker (e.g. inside
    /// `rayon::ThreadPoolBuilder::new().build()?.install(..)`, as the aec binary does); the
    /// test points use the pool either way. The results are the same on any number of threads.
    ///
    /// # Errors
    /// From the agent, the world, the test protocol or the run files.
    pub fn run(&mut self, stop: Option<u64>, observer: &mut dyn FnMut(Progress)) -> Result<RunEnd> {
        let started = Instant::now();
        let end = self.run_from(started, stop, observer);
        self.wall_before += started.elapsed().as_secs_f64();
        end
    }

    fn run_from(
        &mut self,
        started: Instant,
        stop: Option<u64>,
        observer: &mut dyn FnMut(Progress),
    ) -> Result<RunEnd> {
        let t = self.config.config().training.clone();
        let end = t.iterations;
        let stop = stop.map_or(end, |s| self.stop_boundary(s));
        let tests = self.test_iterations();
        loop {
            let it = self.state.iteration;
            if it.is_multiple_of(t.interval) {
                let resumed_here = self.boundary_done == Some(it);
                let mut tested = false;
                if tests.contains(&it) && !self.state.tests.iter().any(|s| s.iteration == it) {
                    if !self.test_point(observer)? {
                        self.checkpoint(started, observer)?;
                        return Ok(RunEnd::Interrupted { iteration: it });
                    }
                    tested = true;
                }
                let due = it.is_multiple_of(t.checkpoint_every) || it == stop;
                let mut written = resumed_here;
                if tested || (due && !resumed_here) {
                    self.checkpoint(started, observer)?;
                    written = true;
                }
                self.boundary_done = Some(it);
                if it >= stop {
                    return Ok(if it >= end {
                        RunEnd::Finished
                    } else {
                        RunEnd::Stopped { iteration: it }
                    });
                }
                if self.interrupt.load(Ordering::Relaxed) {
                    if !written {
                        self.checkpoint(started, observer)?;
                    }
                    return Ok(RunEnd::Interrupted { iteration: it });
                }
                let mut setup = self
                    .draw
                    .draw(self.textures.train.len(), &mut self.state.interval_rng)?;
                setup.interval = it / t.interval;
                let texture = Arc::clone(&self.textures.train[setup.texture]);
                self.env.begin_interval(&setup, texture)?;
                self.agent.begin_episode();
            }
            self.train_iteration()?;
            self.state.iteration += 1;
            if self.state.iteration.is_multiple_of(t.metrics_window) {
                let iteration = self.state.iteration;
                self.pending_metrics.push(
                    self.state
                        .window
                        .row(iteration, self.config.config().agent.joints.len()),
                );
                self.last_window = Some(self.state.window.means(iteration));
                self.state.window = MetricsWindow::default();
            }
            if self.state.iteration.is_multiple_of(100) {
                observer(Progress::Training {
                    iteration: self.state.iteration,
                    total: end,
                });
            }
        }
    }

    fn train_iteration(&mut self) -> Result<()> {
        if let Some(annealing) = self.config.config().training.learner_annealing
            && let AgentPolicy::Nac(nac) = &mut self.agent.model_mut().policy
        {
            let scale = annealing.scale_at(
                self.state.iteration,
                self.config.config().training.iterations,
            );
            nac.set_params(self.learner.with_rates_scaled(scale)?)?;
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

    /// Runs the test point at the current iteration; `false` if it was interrupted (nothing of
    /// it is kept, a resumed run repeats it).
    fn test_point(&mut self, observer: &mut dyn FnMut(Progress)) -> Result<bool> {
        let it = self.state.iteration;
        self.write_dictionary_snapshots()?;
        observer(Progress::TestStarted {
            iteration: it,
            trials: self.trials.len(),
        });
        let Some(results) = testing::run_trials(
            &self.factory,
            &self.config,
            &self.agent,
            &self.trials,
            &self.textures.test,
            &self.textures.background,
            &self.interrupt,
        )?
        else {
            return Ok(false);
        };
        self.pending_tests
            .extend(results.iter().map(|r| testing::csv_row(it, r)));
        let summary = testing::summarize(it, &results)?;
        self.state.tests.push(summary);
        observer(Progress::TestDone(summary));
        Ok(true)
    }

    /// Writes every scale's dictionary as it is now into `dictionaries/` (a test point's
    /// snapshot, for the analysis of the dictionaries over training; a repeated test point
    /// writes the same bytes again).
    fn write_dictionary_snapshots(&self) -> Result<()> {
        let it = self.state.iteration;
        let folder = self.run.dictionaries();
        std::fs::create_dir_all(&folder).map_err(|source| RunDirError::Io {
            path: folder.clone(),
            source,
        })?;
        for (scale, coder) in self
            .config
            .config()
            .scales
            .iter()
            .zip(&self.agent.model().coders)
        {
            let d = coder.dictionary();
            let path = self.run.dictionary_snapshot(&scale.name, it);
            let bytes = npy_bytes(&path, &[d.n_atoms(), d.dim()], NpyData::F32(d.as_slice()))?;
            RunDir::write_atomic(&path, &bytes)?;
        }
        Ok(())
    }

    /// Flushes the rows, then writes the checkpoint and the summary.
    fn checkpoint(&mut self, started: Instant, observer: &mut dyn FnMut(Progress)) -> Result<()> {
        let rows = self.state.rows.get_or_insert_default();
        self.metrics
            .append_digested(&self.pending_metrics, &mut rows.metrics)?;
        self.tests
            .append_digested(&self.pending_tests, &mut rows.tests)?;
        self.pending_metrics.clear();
        self.pending_tests.clear();
        self.state.model = self.agent.model().clone();
        self.state.world = Some(self.env.snapshot());
        checkpoint::save(&self.run.checkpoint(), &self.state)?;
        self.write_summary(self.wall_before + started.elapsed().as_secs_f64())?;
        observer(Progress::Checkpoint {
            iteration: self.state.iteration,
            total: self.config.config().training.iterations,
            window: self.last_window,
        });
        Ok(())
    }
}

impl<F: EnvironmentFactory> Trainer<F> {
    /// Writes `summary.json` for the state of the last checkpoint.
    fn write_summary(&self, wall_seconds: f64) -> Result<()> {
        let summary = serde_json::json!({
            "seed": self.state.seed,
            "fingerprint": self.fingerprint(),
            "iterations_done": self.state.iteration,
            "iterations_total": self.config.config().training.iterations,
            "wall_seconds": wall_seconds,
            "tests": self.state.tests,
        });
        let text =
            serde_json::to_string_pretty(&summary).map_err(|source| ExperimentError::Json {
                path: self.run.summary(),
                source,
            })?;
        Ok(RunDir::write_atomic(&self.run.summary(), text.as_bytes())?)
    }
}

/// The iterations at which the testing protocol runs: before training and at `test_points`
/// evenly spaced interval boundaries up to the end.
pub fn test_iterations(t: &crate::config::TrainingConfig) -> Vec<u64> {
    let mut points = vec![0];
    if t.test_points > 0 && t.iterations > 0 {
        for i in 1..=t.test_points {
            let at = (t.iterations * i / t.test_points).div_ceil(t.interval) * t.interval;
            points.push(at.min(t.iterations));
        }
    }
    points.dedup();
    points
}

/// The wall time a run's `summary.json` records (0 when it cannot be read: it is informative
/// only, never part of the run's results).
fn read_wall_seconds(run: &RunDir) -> f64 {
    std::fs::read_to_string(run.summary())
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .and_then(|v| v.get("wall_seconds").and_then(serde_json::Value::as_f64))
        .unwrap_or(0.0)
}
