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
//!
//! # A first run
//!
//! Train a tiny agent (two scales of 40 atoms, 128-px procedural textures) for a few hundred
//! iterations into a run directory, then read its test errors as `aec test` prints them. The
//! paper's agent is `ExperimentConfig::default()` (every value of `configs/paper.toml`); it
//! learns to verge within about 10^5 iterations (`cargo run --release --example vergence_only`
//! shows the vergence actor alone doing so in minutes).
//!
//! ```
//! use aec::experiment::ExperimentConfig;
//! use aec::experiment::run_data::RunResults;
//! use aec::experiment::training::Trainer;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = std::env::temp_dir().join(format!("aec-doc-first-run-{}", std::process::id()));
//! # let _ = std::fs::remove_dir_all(&dir);
//! let mut config = ExperimentConfig::tiny(); // 160 iterations, a test point before and after
//! config.training.iterations = 400;
//! // checked once, here: everything that runs takes the checked configuration
//! let mut trainer = Trainer::start(&dir, config.check()?, 1)?; // seed 1: a function of both
//! trainer.run(None, &mut |_progress| {})?; // writes config.toml, CSVs and checkpoints to dir
//!
//! let run = RunResults::open(&dir)?; // what `aec test`, `figures` and `export` read
//! for iteration in run.tests.iterations() {
//!     let s = run.tests.summary(iteration)?;
//!     println!(
//!         "{iteration:>5}: |vergence| {:.2} deg, |pan| {:.2}, |tilt| {:.2} deg/iteration",
//!         s.vergence.median, s.pan.median, s.tilt.median
//!     );
//! }
//! assert_eq!(run.tests.iterations(), vec![0, 400]);
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok(())
//! # }
//! ```
#![warn(missing_docs)]

pub use aec_analysis as analysis;
pub use aec_experiment as experiment;
pub use aec_figures as figures;
pub use aec_icub as icub;
pub use aec_nac as nac;
pub use aec_render as render;
pub use aec_sparse as sparse;
pub use aec_whiten as whiten;
