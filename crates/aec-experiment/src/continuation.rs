//! Continued training (`aec continue`, a study's `continue = "X"` condition): a new run that
//! starts from the model of another run's latest checkpoint, with a configuration changed by
//! overrides; the recovery experiment of Klimmasch et al. (2021, appendix 2) trains under
//! monocular deprivation, then continues with normal input, the dictionaries plastic or
//! frozen (`dictionary.frozen`).
//!
//! What carries over is the model: the sparse coders (dictionaries, Gram matrices, refresh
//! counters), the learner (weights, advantage parameters, average reward; with
//! `training.fresh_learner` a new one instead, drawn as a new run draws it) and the running
//! mean of the features. The continued run's `[sparse]` and `[learner]` values replace those the
//! model was trained with. Everything else starts as in a new run: the iteration counter at 0,
//! the test points (the first, before any continued training, tests the source's model in the
//! new configuration), the metrics, the world, and every random stream, drawn from the
//! continued run's seed (by default the source's, so that the members of a study keep their
//! seed). A continued run is then a pure function of the source's checkpoint, its
//! configuration and its seed, as a trained run is of its configuration and seed; with the
//! source's seed its interval draws (textures, distances, velocities) repeat the source's from
//! its start, in another world and with another model.
//!
//! The directory is a run directory like any other (`aec resume`, `aec test`, `figures` and
//! `export` read it as a run), plus `continued_from.json` ([`ContinuedFrom`]: the source's
//! path, iteration and fingerprint), written before `config.toml`. A continued run killed
//! before its first checkpoint starts again from the source's checkpoint, which must then still
//! be the one recorded. Only keys that keep the model's shape may change
//! ([`CONTINUATION_KEYS`]).

use std::path::{Path, PathBuf};

use aec_sparse::Encoder;
use serde::{Deserialize, Serialize};

use crate::agent::{AgentPolicy, Model};
use crate::config::{ValidConfig, first_outside, overlay};
use crate::error::{ConfigError, ExperimentError, InvalidValue, Result};
use crate::run_dir::{NewRun, RunDir, RunDirError};
use crate::training::{RunIdentity, TrainingState};

/// The keys (dotted prefixes) a continued run may change: what the world shows and how, how
/// long and how it is trained and tested, and the rates of learning. The scales, the atoms,
/// the joints and actions, the policy kind, the update delays and the initialisations make or
/// shape the model, which comes from the source.
pub const CONTINUATION_KEYS: [&str; 21] = [
    "training",
    "testing",
    "textures",
    "world",
    "draw",
    "whitening",
    "sparse",
    "dictionary.frozen",
    "learner.discount",
    "learner.avg_reward_rate",
    "learner.critic_rate",
    "learner.natural_rate",
    "learner.actor_rate",
    "learner.temperature",
    "learner.actor_decay",
    "agent.view",
    "agent.gaze_reset",
    "agent.reward",
    "agent.feature_centering",
    "agent.learn_reset_frames",
    "agent.vergence_mask",
];

/// Where a continued run came from (`continued_from.json`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ContinuedFrom {
    /// The source run (absolute).
    pub source: PathBuf,
    /// The training iteration of the source's checkpoint the model was taken from.
    pub source_iteration: u64,
    /// The source run's identity fingerprint.
    pub source_fingerprint: String,
}

/// The file that marks a continued run.
pub fn record_path(dir: &Path) -> PathBuf {
    dir.join("continued_from.json")
}

/// Reads `continued_from.json` of the run in `dir`; `None` for a run that is not continued.
///
/// # Errors
/// [`ExperimentError::Json`] for a file that is not such a record, I/O errors.
pub fn read_record(dir: &Path) -> Result<Option<ContinuedFrom>> {
    let path = record_path(dir);
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text)
            .map(Some)
            .map_err(|source| ExperimentError::Json { path, source }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(source) => Err(RunDirError::Io { path, source }.into()),
    }
}

/// The configuration of a continued run: the source run's configuration with `overrides` laid
/// on it (`origin` names them in errors).
///
/// # Errors
/// [`ConfigError::Invalid`] naming the first changed key outside [`CONTINUATION_KEYS`], or
/// `agent.feature_centering` turned on or off (the model's feature mean exists only with it
/// on); an invalid result.
pub fn continuation_config(
    source: &ValidConfig,
    overrides: &toml::Table,
    origin: &str,
) -> Result<ValidConfig> {
    let (config, changed) = overlay(source, overrides, origin)?;
    let refused = |key: &str, why: String| -> ExperimentError {
        ConfigError::Invalid {
            key: key.to_owned(),
            reason: InvalidValue::Rule(why),
        }
        .into()
    };
    if let Some(key) = first_outside(&changed, &CONTINUATION_KEYS) {
        return Err(refused(
            key,
            format!(
                "a continued run keeps the source run's model, which this key shapes or \
                 initialises: {origin} may change {} only",
                CONTINUATION_KEYS.join(", ")
            ),
        ));
    }
    let (before, after) = (
        source.config().agent.feature_centering,
        config.config().agent.feature_centering,
    );
    if (before > 0.0) != (after > 0.0) {
        return Err(refused(
            "agent.feature_centering",
            format!(
                "the source run's model has {} feature mean ({before}); {after} would turn it \
                 {}",
                if before > 0.0 { "a" } else { "no" },
                if before > 0.0 { "off" } else { "on" }
            ),
        ));
    }
    Ok(config)
}

/// The model of the latest checkpoint of the run in `source`, fitted to `config` (its
/// `[sparse]` and `[learner]` values replace the model's; with `training.fresh_learner` the
/// learner is a new one of `seed`), and the record of where it came from.
///
/// # Errors
/// [`ExperimentError::ContinuationSource`] for a source without a checkpoint; a model that does
/// not fit `config`; the errors of reading the checkpoint.
pub(crate) fn source_model(
    source: &Path,
    out: &Path,
    config: &ValidConfig,
    seed: u64,
) -> Result<(Model, ContinuedFrom)> {
    let run = RunDir::open(source)?;
    if !run.checkpoint().exists() {
        return Err(ExperimentError::ContinuationSource {
            path: out.to_path_buf(),
            source_run: source.to_path_buf(),
            reason: "it has no checkpoint (an evaluation, or a run that has not reached its \
                     first test point)"
                .into(),
        });
    }
    let state = TrainingState::load(&run.checkpoint())?;
    let record = ContinuedFrom {
        source: std::path::absolute(source).unwrap_or_else(|_| source.to_path_buf()),
        source_iteration: state.iteration,
        source_fingerprint: state
            .identity
            .as_ref()
            .map_or_else(String::new, RunIdentity::fingerprint),
    };
    let mut model = state.model;
    model.check_fits(config)?;
    for coder in &mut model.coders {
        coder.set_params(config.sparse())?;
    }
    if config.config().training.fresh_learner {
        let n_features = model.coders.iter().map(|c| c.n_features()).sum();
        model.policy = AgentPolicy::new(config, n_features, seed)?;
    } else if let AgentPolicy::Nac(nac) = &mut model.policy {
        nac.set_params(config.learner())?;
    }
    Ok((model, record))
}

/// The model a continued run in `dir` killed before its first checkpoint starts from again:
/// that of its source, which must still be at the iteration and fingerprint `record` names.
///
/// # Errors
/// [`ExperimentError::ContinuationSource`] when the source moved on or changed; as
/// [`source_model`].
pub(crate) fn restart_model(
    dir: &Path,
    record: &ContinuedFrom,
    config: &ValidConfig,
    seed: u64,
) -> Result<Model> {
    let (model, now) = source_model(&record.source, dir, config, seed)?;
    if now != *record {
        return Err(ExperimentError::ContinuationSource {
            path: dir.to_path_buf(),
            source_run: record.source.clone(),
            reason: format!(
                "its checkpoint is now iteration {} (fingerprint {}), continued_from.json \
                 records iteration {} (fingerprint {}); continue again into a new directory",
                now.source_iteration,
                now.source_fingerprint,
                record.source_iteration,
                record.source_fingerprint
            ),
        });
    }
    Ok(model)
}

/// Creates the continued run's directory `root` as [`RunDir::start`] does, with
/// `continued_from.json` written after `seed` and before `config.toml` (which marks a run), so
/// that no run exists that is continued and does not say so. A start killed before its
/// `config.toml` leaves `continued_from.json` beside the claim, which a later start names.
///
/// # Errors
/// Those of [`RunDir::create`] and of the writes.
pub(crate) fn start_dir(
    root: &Path,
    seed: u64,
    config_toml: &str,
    record: &ContinuedFrom,
) -> Result<NewRun> {
    let json = serde_json::to_string_pretty(record).map_err(|source| ExperimentError::Json {
        path: record_path(root),
        source,
    })?;
    let new = RunDir::create(root)?;
    let written = RunDir::write_atomic(&new.dir.seed(), format!("{seed}\n").as_bytes())
        .and_then(|()| RunDir::write_atomic(&record_path(root), json.as_bytes()))
        .and_then(|()| RunDir::write_atomic(&new.dir.config(), config_toml.as_bytes()));
    match written {
        Ok(()) => Ok(new),
        Err(e) => {
            let _ = std::fs::remove_file(record_path(root));
            new.abandon();
            Err(e.into())
        }
    }
}
