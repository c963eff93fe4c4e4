//! Testing a trained agent under other conditions (`aec evaluate`, a study's test-only member):
//! the testing protocol of section 3 with a trained run's model, fixed, in a world changed by
//! overrides (the sphere of section 3.1, other stimulus widths, photographs), written into a
//! directory of its own.
//!
//! An evaluation directory is a run directory (`config.toml`, `seed`, `tests.csv`, a
//! header-only `metrics.csv`) without a checkpoint, plus `evaluation.json` naming the trained
//! run, its iteration and fingerprint, and the digest of `tests.csv`; every reader of runs
//! ([`crate::run_data`]) reads it as a run whose model is the source run's. `evaluation.pending`
//! (the source's path) is written at the start and `evaluation.json` last: a directory with the
//! first and without the second is an evaluation that did not finish, and running it again
//! redoes the trials.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::agent::Agent;
use crate::config::{ExperimentConfig, ValidConfig, first_outside, overlay};
use crate::environment::IcubFactory;
use crate::error::{ConfigError, ExperimentError, InvalidValue, Result};
use crate::run_dir::{FileDigest, RunDir, RunLock};
use crate::testing::{self, TestSummary};
use crate::textures::TextureSet;
use crate::training::{MetricsWindow, RunIdentity, TrainingState};

/// The record of a finished evaluation (`evaluation.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvaluationRecord {
    /// The trained run whose model was tested.
    pub source: PathBuf,
    /// The training iteration of the model (the `iteration` column of `tests.csv`).
    pub source_iteration: u64,
    /// The trained run's identity fingerprint.
    pub source_fingerprint: String,
    /// The evaluation's own fingerprint (its configuration and textures).
    pub fingerprint: String,
    /// Trials run.
    pub trials: usize,
    /// Medians and quartiles of the errors.
    pub summary: TestSummary,
    /// Wall time of the trials (s).
    pub wall_seconds: f64,
    /// The digest of `tests.csv` as written (`None` in a record of a version before it).
    #[serde(default)]
    pub tests_digest: Option<FileDigest>,
}

/// How [`evaluate`] ended.
#[derive(Debug, Clone, PartialEq)]
pub enum EvaluationEnd {
    /// The trials are done and written.
    Finished(Box<EvaluationRecord>),
    /// The interrupt flag was set: nothing was kept, running it again redoes the trials.
    Interrupted,
}

/// The top-level keys an evaluation may change: what the world shows, the eyes' optics (e.g. a
/// normally reared agent tested with induced aniseikonia, Klimmasch et al. 2021, Figure 8C)
/// and how it is tested. The rig, the scales, the coders, the learner and the actions are the
/// trained model's.
pub const EVALUATION_KEYS: [&str; 6] = [
    "world.stimulus",
    "world.background",
    "world.optics",
    "textures",
    "testing",
    "draw",
];

/// The file that marks a finished evaluation.
pub fn record_path(dir: &Path) -> PathBuf {
    dir.join("evaluation.json")
}

/// The file that marks a started evaluation: it holds the source run's path.
pub fn pending_path(dir: &Path) -> PathBuf {
    dir.join("evaluation.pending")
}

/// Whether `dir` holds an evaluation that was started and has not finished.
pub fn is_unfinished(dir: &Path) -> bool {
    pending_path(dir).is_file() && !record_path(dir).exists()
}

/// The source run named by an unfinished evaluation's `evaluation.pending`.
pub fn pending_source(dir: &Path) -> Option<PathBuf> {
    let text = std::fs::read_to_string(pending_path(dir)).ok()?;
    Some(PathBuf::from(text.trim_end_matches('\n')))
}

/// Reads `evaluation.json` of a finished evaluation; `None` if there is none.
///
/// # Errors
/// [`ExperimentError::Json`] for a file that is not an evaluation record.
pub fn read_record(dir: &Path) -> Result<Option<EvaluationRecord>> {
    let path = record_path(dir);
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|source| ExperimentError::Json { path, source }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(crate::run_dir::RunDirError::Io { path, source }.into()),
    }
}

/// The configuration of an evaluation: the trained run's configuration with `overrides` laid
/// on it.
///
/// # Errors
/// [`ConfigError::Invalid`] naming the first changed key outside [`EVALUATION_KEYS`], naming
/// `world.optics` when its changes do not reach the test trials (they see the optics only with
/// `world.optics.in_testing = true`), or an invalid result.
pub fn evaluation_config(
    trained: &ValidConfig,
    overrides: &toml::Table,
    origin: &str,
) -> Result<ValidConfig> {
    let (config, changed) = overlay(trained, overrides, origin)?;
    if let Some(key) = first_outside(&changed, &EVALUATION_KEYS) {
        return Err(ConfigError::Invalid {
            key: key.clone(),
            reason: InvalidValue::Rule(format!(
                "an evaluation tests the trained model as it is: {origin} may change {} only",
                EVALUATION_KEYS.join(", ")
            )),
        }
        .into());
    }
    let tested = |c: &ValidConfig| {
        let optics = &c.config().world.optics;
        optics.in_testing.then(|| optics.clone())
    };
    if changed.iter().any(|key| key.starts_with("world.optics"))
        && tested(trained) == tested(&config)
    {
        return Err(ConfigError::Invalid {
            key: "world.optics".into(),
            reason: InvalidValue::Rule(format!(
                "{origin} changes the optics, but the test trials see them only with \
                 world.optics.in_testing = true"
            )),
        }
        .into());
    }
    Ok(config)
}

/// Tests the model of the trained run in `source` (its latest checkpoint) with `config` (from
/// [`evaluation_config`]) and writes the results into `out`. A directory that holds an
/// unfinished evaluation of the same configuration is taken over; one with another
/// configuration is refused.
///
/// # Errors
/// The source is not a run or its checkpoint does not fit `config`, `out` holds another run or
/// is in use, textures that cannot be loaded, I/O errors.
pub fn evaluate(
    source: &Path,
    config: ValidConfig,
    out: &Path,
    interrupt: &AtomicBool,
) -> Result<EvaluationEnd> {
    let trained = RunDir::open(source)?;
    let seed = trained.read_seed()?;
    let state = TrainingState::load(&trained.checkpoint())?;
    state.model.check_fits(&config)?;
    config.check_memory()?;
    let textures = TextureSet::load(&config)?;
    let identity = RunIdentity::of(&config, &textures)?;
    let factory = IcubFactory::new(&config);
    let agent = Agent::with_model(&config, state.model.clone())?;
    let source_path = std::path::absolute(source).unwrap_or_else(|_| source.to_path_buf());
    let (dir, _lock) = claim(out, &config, seed)?;
    if let Some(record) = read_record(dir.root())? {
        return Ok(EvaluationEnd::Finished(Box::new(record)));
    }
    let mut pending = source_path.to_string_lossy().into_owned();
    pending.push('\n');
    RunDir::write_atomic(&pending_path(dir.root()), pending.as_bytes())?;
    let trials = testing::test_trials(&config, textures.test.len());
    let started = Instant::now();
    let Some(results) = testing::run_trials(
        &factory,
        &config,
        &agent,
        &trials,
        &textures.test,
        &textures.background,
        interrupt,
    )?
    else {
        return Ok(EvaluationEnd::Interrupted);
    };
    let it = state.iteration;
    let mut tests = testing::CSV_COLUMNS.join(",");
    tests.push('\n');
    for r in &results {
        tests.push_str(&testing::csv_row(it, r));
        tests.push('\n');
    }
    RunDir::write_atomic(&dir.tests(), tests.as_bytes())?;
    let metrics = format!("{}\n", MetricsWindow::columns(&config).join(","));
    RunDir::write_atomic(&dir.metrics(), metrics.as_bytes())?;
    let record = EvaluationRecord {
        source: source_path,
        source_iteration: it,
        source_fingerprint: state
            .identity
            .as_ref()
            .map_or_else(String::new, RunIdentity::fingerprint),
        fingerprint: identity.fingerprint(),
        trials: results.len(),
        summary: testing::summarize(it, &results)?,
        wall_seconds: started.elapsed().as_secs_f64(),
        tests_digest: Some(FileDigest::of(tests.as_bytes())),
    };
    let json = serde_json::to_string_pretty(&record).map_err(|source| ExperimentError::Json {
        path: record_path(dir.root()),
        source,
    })?;
    RunDir::write_atomic(&record_path(dir.root()), json.as_bytes())?;
    Ok(EvaluationEnd::Finished(Box::new(record)))
}

/// Creates the evaluation directory `out`, or takes over an evaluation of the same
/// configuration there; a trained run there, or an evaluation of another configuration, is
/// refused.
fn claim(out: &Path, config: &ValidConfig, seed: u64) -> Result<(RunDir, RunLock)> {
    if out.join("config.toml").exists() {
        let dir = RunDir::open(out)?;
        let is_evaluation = record_path(out).exists() || pending_path(out).exists();
        if !is_evaluation {
            return Err(ExperimentError::EvaluationOut {
                path: out.to_path_buf(),
                reason: "it holds a run (it has no evaluation.json); an evaluation never writes \
                         into a run"
                    .into(),
            });
        }
        let lock = dir.lock()?;
        dir.remove_stale_temporaries(&lock)?;
        let stored = ExperimentConfig::load(&dir.config())?;
        let keys = stored.config().changed_keys(config.config())?;
        if !keys.is_empty() {
            return Err(ExperimentError::EvaluationOut {
                path: out.to_path_buf(),
                reason: format!(
                    "it holds an evaluation of another configuration ({} differ)",
                    keys.join(", ")
                ),
            });
        }
        return Ok((dir, lock));
    }
    let new = RunDir::start(out, seed, &config.config().to_toml()?)?;
    Ok((new.dir, new.lock))
}
