//! The paper's figures and the numbers of section 3.1, drawn from run directories, for Active
//! Efficient Coding (Lelais et al. 2019).
//!
//! The big picture: `aec-experiment` trains and tests an agent and writes a run directory;
//! `aec-analysis` fits and summarises dictionaries. This crate sits above both and is the only
//! one that draws (plotters, with the DejaVu fonts embedded), so a user of the agent or of the
//! analysis never compiles a plotting library:
//!
//! - [`plot`]: plot primitives (line plots with bands, histograms, scatter plots, heat maps, atom
//!   and image grids, category boxes) written as PNG files;
//! - [`probe`]: the measurements that run a trained agent in its world: policy probes
//!   (Figure 6), the reward over the vergence error, trajectories (Figure 7) and reconstructions
//!   of a fixated stimulus (Figure 4);
//! - [`paper`]: every figure of the paper from a run ([`draw_run_figures`], `aec figures RUN`)
//!   and the comparison of groups of runs ([`draw_comparison`], `aec figures --compare`);
//! - [`development`]: the section 3.1 numbers over training, from the dictionary snapshots a
//!   run keeps at its test points;
//! - [`replay`]: animated replays of test trials (the paper's Videos 1 and 2, `aec replay`);
//! - [`report`]: the report of a study (`aec study report`), built from the figures above;
//! - [`error`] and [`progress`]: the error and the progress messages all of them share.
//!
//! Reading a run back (`aec_experiment::run_data`) and the `.npy` export
//! (`aec_experiment::export`) need no plotting and are part of the core.
#![warn(missing_docs)]

pub mod development;
pub mod error;
pub mod paper;
pub mod plot;
pub mod probe;
pub mod progress;
pub mod replay;
pub mod report;

pub use error::{FigureError, Result};
pub use paper::{
    FigureOptions, RunGroup, ScaleTuning, draw_comparison, draw_run_figures, each_run,
    pool_by_config,
};
pub use progress::FigureProgress;
