//! Errors of the experiment crate.

use std::path::PathBuf;

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The file is larger than any configuration ([`crate::config::MAX_CONFIG_BYTES`]).
    #[error(
        "config {path} has {bytes} bytes or more, more than the {limit} a configuration may have"
    )]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size (what is not a regular file: the bytes read before giving up).
        bytes: u64,
        /// The bound.
        limit: u64,
    },
    /// The text is not a valid configuration (syntax, unknown key, wrong type).
    #[error("config {origin}: {source}")]
    Parse {
        /// File name or other origin of the text.
        origin: String,
        /// What the TOML parser said (names the key and the line; boxed: it is large).
        source: Box<toml::de::Error>,
    },
    /// A value is out of range or inconsistent with another.
    #[error("config key `{key}`: {reason}")]
    Invalid {
        /// The key, e.g. `learner` or `training.metrics_window`.
        key: String,
        /// What is wrong: a rule of the configuration, or the error of the crate whose
        /// parameters the section holds.
        #[source]
        reason: InvalidValue,
    },
    /// No built-in configuration has this name ([`crate::ExperimentConfig::preset`]).
    #[error("no preset named `{name}` (the presets: {})", crate::ExperimentConfig::PRESETS.join(", "))]
    UnknownPreset {
        /// The name asked for.
        name: String,
    },
    /// A `key=value` change ([`crate::config::assignment_layer`]) that is not one.
    #[error("`{assignment}`: {problem}")]
    Assignment {
        /// The text given.
        assignment: String,
        /// What is wrong with it.
        problem: &'static str,
    },
    /// The configuration could not be written as TOML.
    #[error("cannot write config as TOML: {source}")]
    Serialize {
        /// What the serialiser said.
        source: toml::ser::Error,
    },
}

/// Why a configuration value is invalid ([`ConfigError::Invalid`]).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InvalidValue {
    /// A rule of the configuration itself (ranges, multiples, the sections fitting together).
    #[error("{0}")]
    Rule(String),
    /// `[world]` or `[draw]`: the iCub crate's parameter error.
    #[error(transparent)]
    World(#[from] aec_icub::IcubParamsError),
    /// `[whitening]`.
    #[error(transparent)]
    Whitening(#[from] aec_whiten::WhiteningParamsError),
    /// A `[[scales]]` entry.
    #[error(transparent)]
    Scale(#[from] aec_whiten::ScaleParamsError),
    /// `[sparse]`.
    #[error(transparent)]
    Sparse(#[from] aec_sparse::SparseCoderParamsError),
    /// `[learner]`.
    #[error(transparent)]
    Learner(#[from] aec_nac::NacParamsError),
}

/// Any error of building or running the agent and the protocols.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExperimentError {
    /// A bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// From the preprocessing.
    #[error("preprocessing: {0}")]
    Whiten(#[from] aec_whiten::Error),
    /// From a scale's parameters.
    #[error("scale: {0}")]
    Scale(#[from] aec_whiten::ScaleParamsError),
    /// From a sparse coder.
    #[error("sparse coding: {0}")]
    Sparse(#[from] aec_sparse::SparseError),
    /// From a dictionary.
    #[error("dictionary: {0}")]
    Dictionary(#[from] aec_sparse::DictionaryError),
    /// From the learner.
    #[error("learner: {0}")]
    Nac(#[from] aec_nac::NacError),
    /// From the learner's parameters.
    #[error("learner: {0}")]
    NacParams(#[from] aec_nac::NacParamsError),
    /// From the world.
    #[error("world: {0}")]
    Icub(#[from] aec_icub::IcubError),
    /// From the world's parameters.
    #[error("world: {0}")]
    IcubParams(#[from] aec_icub::IcubParamsError),
    /// Procedural textures that cannot be generated.
    #[error("textures: {0}")]
    TextureParams(#[from] aec_render::DeadLeavesParamsError),
    /// Image files that cannot be loaded as textures (the error names the file).
    #[error("textures: {0}")]
    Images(#[from] aec_render::ImageFileError),
    /// A JSON record of a run (an evaluation's or a continuation's record, a study's state)
    /// that cannot be read or written.
    #[error("{}: {source}", path.display())]
    Json {
        /// The file.
        path: std::path::PathBuf,
        /// What serde_json said.
        source: serde_json::Error,
    },
    /// From a checkpoint.
    #[error(transparent)]
    Checkpoint(#[from] crate::checkpoint::CheckpointError),
    /// From the run directory.
    #[error(transparent)]
    RunDir(#[from] crate::run_dir::RunDirError),
    /// A dictionary snapshot could not be encoded.
    #[error(transparent)]
    Npy(#[from] crate::npy::NpyError),
    /// The run's `config.toml` was edited after the run started.
    #[error(
        "{path} is not the configuration this run was started with: {} changed (a run must \
         resume as it started; undo the edit, or start a new run with the new configuration)",
        keys.join(", ")
    )]
    ConfigChanged {
        /// The run's configuration file.
        path: std::path::PathBuf,
        /// The dotted keys whose values differ.
        keys: Vec<String>,
    },
    /// The textures a run loads are no longer those it was started with.
    #[error(
        "the textures of {path} changed since the run started (fingerprint {stored}, now \
         {found}): restore the texture folder, or start a new run"
    )]
    TexturesChanged {
        /// The run directory.
        path: std::path::PathBuf,
        /// The fingerprint in the checkpoint.
        stored: String,
        /// The fingerprint of the textures now.
        found: String,
    },
    /// `aec evaluate --out` names a directory that an evaluation cannot be written into.
    #[error("cannot evaluate into {path}: {reason}; choose another --out")]
    EvaluationOut {
        /// The directory.
        path: std::path::PathBuf,
        /// Why not.
        reason: String,
    },
    /// A continued run ([`crate::continuation`]) whose source cannot give the model it starts
    /// from.
    #[error("the continued run {path} starts from {source_run}: {reason}")]
    ContinuationSource {
        /// The continued run's directory.
        path: std::path::PathBuf,
        /// The source run.
        source_run: std::path::PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A checkpoint or model that does not match the configuration.
    #[error("model does not match the configuration: {0}")]
    Mismatch(String),
}

/// Result of the experiment crate.
pub type Result<T, E = ExperimentError> = std::result::Result<T, E>;
