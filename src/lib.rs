//! Active Efficient Coding (Lelais et al. 2019) in Rust: a robot's two eyes learn, without
//! supervision, to fixate and track a moving object, because eye movements that make the visual
//! input easier to encode are rewarded.
//!
//! This facade re-exports the workspace's crates under short names:
//!
//! | module | crate | what it holds |
//! |---|---|---|
//! | [`render`] | `aec-render` | textures, cameras, anti-aliased ray casting |
//! | [`whiten`] | `aec-whiten` | whitening filter, pyramid, windows, patches |
//! | [`sparse`] | `aec-sparse` | dictionaries, matching pursuit, dictionary learning |
//! | [`nac`] | `aec-nac` | natural actor-critic with advantage parameters |
//! | [`icub`] | `aec-icub` | eye rig, moving stimulus, ground truth |
//! | [`experiment`] | `aec-experiment` | agent, protocols, runs, checkpoints, `.npy` export |
//! | [`analysis`] | `aec-analysis` | Gabor fits, tuning statistics, statistical tests |
//! | [`figures`] | `aec-figures` | plots, policy probes, the paper's figures |
#![warn(missing_docs)]

pub use aec_analysis as analysis;
pub use aec_experiment as experiment;
pub use aec_figures as figures;
pub use aec_icub as icub;
pub use aec_nac as nac;
pub use aec_render as render;
pub use aec_sparse as sparse;
pub use aec_whiten as whiten;
