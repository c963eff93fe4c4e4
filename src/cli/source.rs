//! The run that `aec continue` and `aec evaluate` start from, and the overrides laid on its
//! configuration.

use std::path::{Path, PathBuf};

use aec::experiment::config::{merge_layer, read_layer};
use aec::experiment::run_dir::RunDir;
use aec::experiment::training::TrainingState;
use aec::experiment::{ExperimentConfig, ValidConfig};
use anyhow::Context;

/// A trained run opened as the source of a new run or an evaluation.
pub struct SourceRun {
    /// The run directory as given.
    pub path: PathBuf,
    /// Its files.
    pub dir: RunDir,
    /// Its configuration, checked.
    pub config: ValidConfig,
}

impl SourceRun {
    /// Opens the run at `path` and reads its configuration.
    pub fn open(path: &Path) -> anyhow::Result<Self> {
        let dir = RunDir::open(path)?;
        let config = ExperimentConfig::load(&dir.config())?;
        Ok(Self {
            path: path.to_path_buf(),
            dir,
            config,
        })
    }

    /// A note when the run has not finished training, naming what is done with its model
    /// (`"continued"`, `"tested"`).
    pub fn unfinished_note(&self, done_with_model: &str) -> Option<String> {
        let state = TrainingState::load(&self.dir.checkpoint()).ok()?;
        let total = self.config.config().training.iterations;
        (state.iteration < total).then(|| {
            format!(
                "note: {} has not finished training (iteration {} of {total}): the model \
                 {done_with_model} is that of iteration {}",
                self.path.display(),
                state.iteration,
                state.iteration
            )
        })
    }
}

/// The overrides of `--config FILE` (none without it).
pub fn overrides(path: Option<&Path>) -> anyhow::Result<toml::Table> {
    Ok(match path {
        Some(path) => read_layer(path)?,
        None => toml::Table::new(),
    })
}

/// Sets `section.key` in a layer of overrides, over what the layer holds.
pub fn set_key(layer: &mut toml::Table, section: &str, key: &str, value: toml::Value) {
    let mut table = toml::Table::new();
    table.insert(key.into(), value);
    let mut over = toml::Table::new();
    over.insert(section.into(), toml::Value::Table(table));
    merge_layer(layer, &over);
}

/// `--textures FOLDER` as an absolute path (the run may be resumed from elsewhere).
pub fn absolute_folder(folder: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(folder).with_context(|| format!("--textures {}", folder.display()))
}
