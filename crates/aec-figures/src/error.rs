//! Why figures could not be drawn: one error type for the figures of a run, the comparison of
//! runs, the dictionaries over training and the study report.

use std::path::PathBuf;

use aec_analysis::AnalysisError;
use aec_analysis::stats::StatsError;
use aec_experiment::error::ExperimentError;
use aec_experiment::run_data::RunDataError;
use aec_experiment::summary::QuartilesError;

use crate::plot::PlotError;

/// Why figures could not be drawn.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FigureError {
    /// A run could not be read (the error names the file).
    #[error(transparent)]
    TrainedRun(#[from] RunDataError),
    /// A figure could not be drawn or written.
    #[error("{path}: {source}")]
    Plot {
        /// The PNG file.
        path: PathBuf,
        /// What went wrong.
        source: PlotError,
    },
    /// A file of numbers could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// The Gabor fits or the tuning summary failed.
    #[error("receptive-field analysis: {0}")]
    Analysis(#[from] AnalysisError),
    /// A statistic failed.
    #[error("statistics: {0}")]
    Stats(#[from] StatsError),
    /// The median and quartiles of a sample failed (an empty or non-finite sample).
    #[error("statistics: {0}")]
    Quartiles(#[from] QuartilesError),
    /// Rebuilding the agent, its world or its textures failed.
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// The run has no data for a figure.
    #[error("run {run}: {what}")]
    NoData {
        /// The run.
        run: String,
        /// What is missing.
        what: String,
    },
}

/// Result of the figures.
pub type Result<T, E = FigureError> = std::result::Result<T, E>;
