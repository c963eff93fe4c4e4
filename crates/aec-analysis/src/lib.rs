//! Receptive-field analysis of section 3.1 of Lelais et al. (2019) and the statistics of
//! section 3, for any dictionary of binocular spatio-temporal atoms; no plotting.
//!
//! The big picture: every atom (basis function) of a dictionary is laid out by `aec-whiten`'s
//! [`BinocularLayout`], the one definition of the layout: `[left_t, right_t, left_t-1,
//! right_t-1]`, each a `patch x patch` row-major sub-field (8 x 8 and 256 values per atom in the
//! paper; sub-field `k` is `atom[layout.range(SubField)]`). A dictionary is `K` atoms stored
//! column-major (atom `i` is `data[dim i .. dim (i + 1)]`), which is what
//! `aec_sparse::Dictionary::as_slice` returns. This crate works on that plain data only:
//!
//! - [`gabor`]: the 2-D Gabor model of eqs. 3-6 and its least-squares fit to one sub-field
//!   ([`fit_gabor`]), with the squared norm of the residual;
//! - [`tuning`]: the fits of the four sub-fields of every atom ([`fit_dictionary`]), the
//!   orientation, disparity (eq. 16) and velocity (eq. 17) preferences ([`AtomTuning`]) and the
//!   summary numbers the paper reports ([`TuningSummary`]);
//! - [`rearing`]: the measures of the altered-rearing study (Klimmasch et al. 2021) from the
//!   same fits: the binocularity index (their eq. 11) and its fit-free form
//!   ([`Binocularity`]), the orientation histogram of the left eye's fits, and their histograms
//!   per dictionary ([`rearing_summary`]);
//! - [`stats`]: Student's and Welch's t-tests, Cohen's d, the Brown-Forsythe test, quantiles
//!   (linear interpolation), Pearson's correlation and histograms.
//!
//! What runs the agent in the world (policy probes, trajectories, reconstructions) and the
//! figures are in `aec-figures`, above this crate and `aec-experiment`.
//!
//! Decisions the paper leaves open are listed in `docs/analysis.md`.
//!
//! ```
//! use aec_analysis::{BinocularLayout, GaborFitParams, GaborParams, fit_gabor};
//!
//! let truth = GaborParams {
//!     amplitude: 0.3, lambda: 5.0, theta: 0.6, psi: 1.0,
//!     sigma: 2.5, beta: 5.0 / 6.4, x_c: 4.5, y_c: 4.0,
//! };
//! let side = BinocularLayout::default().patch(); // 8, the paper's sub-fields
//! let sub_field: Vec<f32> = truth.render(side).iter().map(|&v| v as f32).collect();
//! let fit = fit_gabor(&sub_field, side, &GaborFitParams::default().check()?)?;
//! assert!(fit.residual < 1e-8);
//! assert!((fit.params.lambda - 5.0).abs() < 1e-3);
//! # Ok::<(), aec_analysis::AnalysisError>(())
//! ```
#![warn(missing_docs)]

pub mod gabor;
pub mod pair;
pub mod rearing;
pub mod stats;
pub mod tuning;

pub use aec_whiten::{BinocularLayout, SubField};
pub use gabor::{
    GaborFit, GaborFitParams, GaborFitValidParams, GaborParams, fit_gabor, wrap_angle,
};
pub use pair::PairFit;
pub use rearing::{
    BINOCULARITY_EDGES, Binocularity, BinocularityHistogram, FrameResponses, LEFT_ORIENTATION_BINS,
    RearingParams, RearingSummary, RearingValidParams, binocularity_index, eye_contrast,
    left_orientation_histogram, rearing_summary,
};
pub use stats::StatsError;
pub use tuning::{
    AtomFit, AtomTuning, COARSE_DEG_PER_PX, FINE_DEG_PER_PX, JointSummary, JointTuning,
    MAX_UNEXPLAINED, ORIENTATION_BINS, PAIRS, TuningSummary, atom_tuning, disparity_px, fit_atom,
    fit_dictionary, orientation_histogram, summarize, velocity_px,
};

/// Errors of the receptive-field analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AnalysisError {
    /// A slice does not have the length the layout needs.
    #[error("expected {expected} values, got {got}")]
    WrongLength {
        /// Length the layout needs (or a multiple of it for a dictionary).
        expected: usize,
        /// Length given.
        got: usize,
    },
    /// A value is NaN or infinite.
    #[error("value at index {index} is not finite")]
    NonFinite {
        /// Index of the first non-finite value.
        index: usize,
    },
    /// A count (an option, or the side of the sub-fields) is zero.
    #[error("{name} must be at least 1, got {value}")]
    InvalidCount {
        /// Option name.
        name: &'static str,
        /// Value given.
        value: usize,
    },
    /// The convergence tolerance is not finite and positive.
    #[error("tolerance must be finite and positive, got {0}")]
    InvalidTolerance(f64),
    /// A parameter range is empty, not finite, or (for `lambda`, `sigma`, `beta`) not positive.
    #[error("{name} must be a finite range low < high (positive for scales), got [{low}, {high}]")]
    InvalidRange {
        /// Option name.
        name: &'static str,
        /// Lower bound given.
        low: f64,
        /// Upper bound given.
        high: f64,
    },
    /// The bin edges of the binocularity histograms are not strictly increasing finite values
    /// spanning `[-1, 1]`.
    #[error(
        "binocularity bin edges must be 2 or more finite, strictly increasing values from at most -1 to at least 1, got {0:?}"
    )]
    InvalidBinocularityEdges(Vec<f64>),
    /// A share (of energy) is not finite and positive.
    #[error("{name} must be a finite positive share, got {value}")]
    InvalidShare {
        /// Option name.
        name: &'static str,
        /// Value given.
        value: f64,
    },
    /// A statistic of the summary could not be computed.
    #[error(transparent)]
    Stats(#[from] StatsError),
}
