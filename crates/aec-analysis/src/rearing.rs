//! The receptive-field measures of the altered-rearing study of Klimmasch et al. (2021, eLife
//! 10:e56212), read from the same independent fits as section 3.1 ([`crate::tuning`]): the
//! binocularity index of an atom (their eq. 11) and its fit-free form, and the orientation
//! histogram of the left eye's fits.
//!
//! # Binocularity (eq. 11)
//! For one frame of an atom (its left and right sub-fields `s_L`, `s_R` at t, or at t-1) with
//! independent Gabor fits `g_L`, `g_R`: the **dominant eye** is the one whose fit responds more
//! through its own sub-field (`|<g_L, s_L>|` against `|<g_R, s_R>|`); its fit `g_D` is shown to
//! both sub-fields, `L = |<g_D, s_L>|`, `R = |<g_D, s_R>|`, and
//!
//! ```text
//! b = (R - L) / (R + L)        -1: left-monocular, 0: binocular, +1: right-monocular
//! ```
//!
//! The responses are taken as **absolute values** (as the lab's figure script does): the
//! dominant fit's response through its own sub-field is positive (`||g_D||^2` at a least-squares
//! optimum), but through the other eye's it is negative when that eye's receptive field is the
//! same Gabor in antiphase; signed responses would put such an atom outside `[-1, 1]`, rectified
//! ones would call it monocular, although it is driven by both eyes alike. With absolute values
//! `b` is in `[-1, 1]`, and swapping the eyes negates it exactly. On an exact tie of the own
//! responses the index is the mean of both eyes' readings, so that the swap still negates it.
//!
//! The fit-free form compares the sub-fields' norms: `b_n = (|s_R| - |s_L|) / (|s_R| + |s_L|)`.
//!
//! # Which atoms count
//! An atom counts in an eq. 11 histogram only if **both** eyes' fits of the frame leave at most
//! `max_unexplained` (0.2) of the frame's energy `||s_L||^2 + ||s_R||^2` unexplained (the lab's
//! script drops an atom when either eye's fit residual exceeds 0.2, an absolute residual on a
//! unit-norm binocular atom; a frame of our four-sub-field atoms holds about half of its unit
//! energy, so the threshold is a share of the frame's energy, as for
//! [`crate::MAX_UNEXPLAINED`]). A monocular atom's weak eye holds little energy, so its fit
//! leaves little unexplained and the atom counts. The fit-free form counts every atom.
//!
//! # Orientation of the left eye
//! [`left_orientation_histogram`]: the left eye's fit at t, [`LEFT_ORIENTATION_BINS`] bins of
//! 15 deg centred on 0 (vertical stripes: our `theta = 0`, see [`crate::gabor`]), 15, ..., 165
//! deg, the fits that leave at most `max_unexplained` of the frame's energy unexplained.

use serde::{Deserialize, Serialize};

use crate::AnalysisError;
use crate::gabor::{GaborFit, GaborParams};
use crate::stats::{self, EdgeHistogram, Histogram, StatsError};
use crate::tuning::{AtomTuning, orientation_counts};

/// The responses (dot products) of one frame's two fitted Gabors through its two sub-fields:
/// the inputs of eq. 11.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrameResponses {
    /// `<g_L, s_L>` and `<g_L, s_R>`: the left eye's fit through the left and the right
    /// sub-field.
    pub left_fit: [f64; 2],
    /// `<g_R, s_L>` and `<g_R, s_R>`: the right eye's fit through both sub-fields.
    pub right_fit: [f64; 2],
}

impl FrameResponses {
    /// The responses of the fits `left_fit`, `right_fit` (rendered on the `side x side` grid)
    /// through the row-major sub-fields `left`, `right` (`side * side` values each).
    pub fn new(
        left: &[f64],
        right: &[f64],
        side: usize,
        left_fit: &GaborParams,
        right_fit: &GaborParams,
    ) -> Self {
        let dot = |g: &[f64], s: &[f64]| g.iter().zip(s).map(|(a, b)| a * b).sum::<f64>();
        let (gl, gr) = (left_fit.render(side), right_fit.render(side));
        Self {
            left_fit: [dot(&gl, left), dot(&gl, right)],
            right_fit: [dot(&gr, left), dot(&gr, right)],
        }
    }

    /// The same responses with the eyes swapped (the left eye's sub-field and fit are the right
    /// eye's and the other way round).
    pub fn swapped(&self) -> Self {
        Self {
            left_fit: [self.right_fit[1], self.right_fit[0]],
            right_fit: [self.left_fit[1], self.left_fit[0]],
        }
    }
}

/// `(|r| - |l|) / (|r| + |l|)`: in `[-1, 1]` and negated exactly when `l` and `r` swap; `None`
/// when both are zero or a value is not finite.
pub fn eye_contrast(l: f64, r: f64) -> Option<f64> {
    let (l, r) = (l.abs(), r.abs());
    let sum = l + r;
    (sum > 0.0 && sum.is_finite()).then(|| (r - l) / sum)
}

/// The binocularity index of eq. 11 from one frame's responses (see the module docs): the
/// dominant eye's fit through both sub-fields, absolute values. `None` when the dominant fit
/// responds to neither sub-field (an empty frame).
pub fn binocularity_index(responses: &FrameResponses) -> Option<f64> {
    let through_left = eye_contrast(responses.left_fit[0], responses.left_fit[1]);
    let through_right = eye_contrast(responses.right_fit[0], responses.right_fit[1]);
    let own_left = responses.left_fit[0].abs();
    let own_right = responses.right_fit[1].abs();
    if own_left > own_right {
        through_left
    } else if own_right > own_left {
        through_right
    } else {
        // A tie (or NaN): both readings, so that swapping the eyes negates the result.
        match (through_left, through_right) {
            (Some(a), Some(b)) => Some(0.5 * (a + b)),
            (a, b) => a.or(b),
        }
    }
}

/// Binocularity of one frame of an atom.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Binocularity {
    /// Eq. 11, in `[-1, 1]` (-1 left-monocular); `None` for an empty frame.
    pub index: Option<f64>,
    /// The fit-free form from the sub-fields' norms, in `[-1, 1]`; `None` for an empty frame.
    pub norm_index: Option<f64>,
    /// The left and the right fit's squared residual as a share of the frame's energy
    /// `||s_L||^2 + ||s_R||^2` (1 for an empty frame).
    pub unexplained: [f64; 2],
}

impl Binocularity {
    /// Eq. 11 and the fit-free form from one frame's fits and their responses.
    pub fn new(left: &GaborFit, right: &GaborFit, responses: &FrameResponses) -> Self {
        let energy = left.energy + right.energy;
        let share = |r: f64| if energy > 0.0 { r / energy } else { 1.0 };
        Self {
            index: binocularity_index(responses),
            norm_index: eye_contrast(left.energy.sqrt(), right.energy.sqrt()),
            unexplained: [share(left.residual), share(right.residual)],
        }
    }

    /// Whether eq. 11 counts this frame: both fits leave at most `max_unexplained` of its energy
    /// unexplained.
    pub fn fitted(&self, max_unexplained: f64) -> bool {
        self.unexplained.iter().all(|&u| u <= max_unexplained)
    }
}

/// The number of bins of [`left_orientation_histogram`]: 15 deg each.
pub const LEFT_ORIENTATION_BINS: usize = 12;

/// The default bin edges of the binocularity histograms: 7 bins, a binocular one of
/// `[-0.15, 0.15)`, two monocular ones at `[-1, -0.85)` and `[0.85, 1]` and two on each side in
/// between (the edges the lab's figure script names).
pub const BINOCULARITY_EDGES: [f64; 8] = [-1.0, -0.85, -0.5, -0.15, 0.15, 0.5, 0.85, 1.0];

/// Unchecked options of the rearing measures; [`RearingParams::check`] turns them into
/// [`RearingValidParams`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RearingParams {
    /// Edges of the binocularity histograms: strictly increasing, from at most -1 to at least 1
    /// (so that every index has a bin). Default [`BINOCULARITY_EDGES`].
    pub binocularity_edges: Vec<f64>,
    /// The largest share of a frame's energy a fit may leave unexplained for eq. 11 and the
    /// orientation histogram to count the atom (positive). Default 0.2.
    pub max_unexplained: f64,
}

impl Default for RearingParams {
    fn default() -> Self {
        Self {
            binocularity_edges: BINOCULARITY_EDGES.to_vec(),
            max_unexplained: 0.2,
        }
    }
}

/// Checked options of the rearing measures (see [`RearingParams`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RearingValidParams(RearingParams);

impl RearingValidParams {
    /// The checked options.
    pub fn get(&self) -> &RearingParams {
        &self.0
    }
}

impl RearingParams {
    /// Checks the options.
    ///
    /// # Errors
    /// [`AnalysisError::InvalidBinocularityEdges`] for fewer than 2 edges, edges that are not
    /// finite and strictly increasing, or that do not span `[-1, 1]`;
    /// [`AnalysisError::InvalidShare`] for a `max_unexplained` that is not finite and positive.
    pub fn check(&self) -> Result<RearingValidParams, AnalysisError> {
        let e = &self.binocularity_edges;
        let increasing =
            e.len() >= 2 && e.iter().all(|x| x.is_finite()) && e.windows(2).all(|w| w[0] < w[1]);
        if !increasing || e[0] > -1.0 || e[e.len() - 1] < 1.0 {
            return Err(AnalysisError::InvalidBinocularityEdges(e.clone()));
        }
        if !(self.max_unexplained.is_finite() && self.max_unexplained > 0.0) {
            return Err(AnalysisError::InvalidShare {
                name: "max_unexplained",
                value: self.max_unexplained,
            });
        }
        Ok(RearingValidParams(self.clone()))
    }
}

/// A binocularity histogram of one dictionary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BinocularityHistogram {
    /// Bin edges (bins `[e_i, e_i+1)`, the last one closed).
    pub edges: Vec<f64>,
    /// Atoms per bin.
    pub counts: Vec<usize>,
    /// Share of the counted atoms per bin (all 0 when none counts): what the paper plots.
    pub shares: Vec<f64>,
    /// Atoms left out because a fit leaves more than `max_unexplained` of the frame's energy
    /// unexplained (eq. 11 only; 0 for the fit-free form).
    pub excluded: usize,
    /// Atoms whose index is undefined (an empty frame).
    pub undefined: usize,
}

impl BinocularityHistogram {
    /// Atoms counted in the bins.
    pub fn counted(&self) -> usize {
        self.counts.iter().sum()
    }

    fn new(values: &[Option<f64>], excluded: usize, edges: &[f64]) -> Result<Self, AnalysisError> {
        let defined: Vec<f64> = values.iter().flatten().copied().collect();
        let EdgeHistogram { counts, .. } = stats::histogram_edges(&defined, edges)?;
        let n = counts.iter().sum::<usize>();
        Ok(Self {
            edges: edges.to_vec(),
            shares: counts
                .iter()
                .map(|&c| if n > 0 { c as f64 / n as f64 } else { 0.0 })
                .collect(),
            counts,
            excluded,
            undefined: values.len() - defined.len(),
        })
    }
}

/// The rearing measures of one dictionary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RearingSummary {
    /// Number of atoms.
    pub atoms: usize,
    /// The largest share of a frame's energy a counted fit leaves unexplained.
    pub max_unexplained: f64,
    /// Eq. 11 of the sub-fields at t: the paper's measure (its atoms have one frame).
    pub binocularity_t: BinocularityHistogram,
    /// Eq. 11 of the sub-fields at t-1.
    pub binocularity_prev: BinocularityHistogram,
    /// The fit-free form at t.
    pub norm_binocularity_t: BinocularityHistogram,
    /// The fit-free form at t-1.
    pub norm_binocularity_prev: BinocularityHistogram,
    /// The left eye's orientations at t ([`left_orientation_histogram`]).
    pub orientation_left: Histogram,
}

/// The histogram of the left eye's fitted orientations at t: [`LEFT_ORIENTATION_BINS`] bins of
/// 15 deg centred on 0 (vertical stripes), 15, ..., 165 deg (the first also collects 172.5 to
/// 180 deg), the atoms whose left fit leaves at most `max_unexplained` of the frame's energy
/// unexplained (the others are counted in `outside`).
///
/// # Errors
/// None in practice: the bins are fixed ([`StatsError`] is the histogram's own).
pub fn left_orientation_histogram(
    tunings: &[AtomTuning],
    max_unexplained: f64,
) -> Result<Histogram, StatsError> {
    let kept: Vec<f64> = tunings
        .iter()
        .map(|t| {
            if t.binocularity_t.unexplained[0] <= max_unexplained {
                t.orientation_left_deg
            } else {
                f64::NAN
            }
        })
        .collect();
    orientation_counts(&kept, LEFT_ORIENTATION_BINS)
}

/// The rearing measures of a dictionary's tunings.
///
/// # Errors
/// [`AnalysisError::Stats`] with [`StatsError::TooFewValues`] for an empty slice.
pub fn rearing_summary(
    tunings: &[AtomTuning],
    params: &RearingValidParams,
) -> Result<RearingSummary, AnalysisError> {
    if tunings.is_empty() {
        return Err(StatsError::TooFewValues {
            what: "rearing summary",
            needed: 1,
            got: 0,
        }
        .into());
    }
    let p = params.get();
    let edges = &p.binocularity_edges;
    let fits = |pick: fn(&AtomTuning) -> &Binocularity| -> Result<_, AnalysisError> {
        let kept: Vec<Option<f64>> = tunings
            .iter()
            .map(pick)
            .filter(|b| b.fitted(p.max_unexplained))
            .map(|b| b.index)
            .collect();
        BinocularityHistogram::new(&kept, tunings.len() - kept.len(), edges)
    };
    let norms = |pick: fn(&AtomTuning) -> &Binocularity| {
        let all: Vec<Option<f64>> = tunings.iter().map(|t| pick(t).norm_index).collect();
        BinocularityHistogram::new(&all, 0, edges)
    };
    Ok(RearingSummary {
        atoms: tunings.len(),
        max_unexplained: p.max_unexplained,
        binocularity_t: fits(|t| &t.binocularity_t)?,
        binocularity_prev: fits(|t| &t.binocularity_prev)?,
        norm_binocularity_t: norms(|t| &t.binocularity_t)?,
        norm_binocularity_prev: norms(|t| &t.binocularity_prev)?,
        orientation_left: left_orientation_histogram(tunings, p.max_unexplained)?,
    })
}
