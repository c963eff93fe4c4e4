//! The Active Efficient Coding agent and the experiments of Lelais et al. (2019).
//!
//! This crate will hold the agent (scales, sparse coders and the natural actor-critic composed
//! as in Figure 1), the `Environment` trait and its iCub implementation, the training and testing
//! protocols, the ablations as configuration, runs with checkpoints, the analysis of section 3.1
//! and the figures.
#![warn(missing_docs)]

pub mod agent;
pub mod analysis;
pub mod checkpoint;
pub mod config;
pub mod environment;
pub mod error;
pub mod export;
pub mod figures;
pub mod memory;
pub mod plot;
pub mod run_data;
pub mod run_dir;
pub mod seed;
pub mod testing;
pub mod textures;
pub mod training;

pub use agent::{Agent, AgentPolicy, Mode, Model};
pub use config::ExperimentConfig;
pub use environment::{
    Environment, EnvironmentFactory, IcubEnvironment, IcubFactory, ProtocolEnvironment,
};
pub use error::{ConfigError, ExperimentError, Result};
