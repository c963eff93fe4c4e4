//! The Active Efficient Coding agent and the experiments of Lelais et al. (2019).
//!
//! This crate holds the agent (scales, sparse coders and the natural actor-critic composed as in
//! Figure 1), the `Environment` trait and its iCub implementation, the training and testing
//! protocols, the ablations as configuration, and runs: the run directory with its checkpoints,
//! reading a run back ([`run_data`]) and its `.npy` export ([`export`]).
//!
//! The receptive-field analysis of section 3.1 is in `aec-analysis`, the plots and the paper's
//! figures in `aec-figures`; this crate depends on neither, so the agent compiles without a
//! plotting library.
#![warn(missing_docs)]

pub mod agent;
pub mod checkpoint;
pub mod config;
pub mod continuation;
pub mod environment;
pub mod error;
pub mod evaluation;
pub mod export;
pub mod input;
pub mod memory;
pub mod npy;
pub mod run_data;
pub mod run_dir;
pub mod seed;
pub mod slurm;
pub mod study;
pub mod summary;
pub mod testing;
pub mod textures;
pub mod training;

pub use agent::{Agent, AgentPolicy, Mode, Model};
pub use config::{ExperimentConfig, ValidConfig};
pub use environment::{
    Environment, EnvironmentFactory, IcubEnvironment, IcubFactory, ProtocolEnvironment,
};
pub use error::{ConfigError, ExperimentError, InvalidValue, Result};
