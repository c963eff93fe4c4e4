//! Gabor fits of whole atoms and their tuning: orientation, disparity (eq. 16) and velocity
//! (eq. 17) preferences, and the summary numbers of section 3.1.

use std::f64::consts::PI;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use aec_whiten::{BinocularLayout, SubField};

use crate::AnalysisError;
use crate::gabor::{GaborFit, GaborFitValidParams, GaborParams, check_side, fit_gabor, wrap_angle};
use crate::pair::{PairFit, fit_pair};
use crate::rearing::{Binocularity, FrameResponses};
use crate::stats::{self, Histogram, StatsError};

/// Degrees of visual angle per pixel of the coarse scale's sub-fields (paper, section 3.1:
/// `1.125 deg = 1 px`).
pub const COARSE_DEG_PER_PX: f64 = 1.125;
/// Degrees per pixel of the fine scale (a quarter of the coarse scale's, which the paper rounds
/// to `0.281 deg = 1 px`).
pub const FINE_DEG_PER_PX: f64 = COARSE_DEG_PER_PX / 4.0;

/// Gabor fits of the four sub-fields of one atom.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AtomFit {
    /// Fits in layout order (index with [`SubField::index`], aec-whiten's layout type).
    pub sub_fields: [GaborFit; 4],
    /// Joint fits of the pairs [`PAIRS`] (`None` unless [`crate::GaborFitParams::joint`]).
    pub pairs: Option<[PairFit; 4]>,
    /// The responses of each frame's two fits through its two sub-fields, at t and at t-1
    /// (the inputs of the binocularity index, [`crate::rearing`]).
    pub responses: [FrameResponses; 2],
}

/// The responses of `atom`'s fits at t and at t-1 through their frame's sub-fields.
fn frame_responses(
    atom: &[f32],
    layout: &BinocularLayout,
    fits: &[GaborFit; 4],
) -> [FrameResponses; 2] {
    let sub = |which: SubField| -> Vec<f64> {
        atom[layout.range(which)]
            .iter()
            .map(|&x| f64::from(x))
            .collect()
    };
    [
        (SubField::LeftCurrent, SubField::RightCurrent),
        (SubField::LeftPrevious, SubField::RightPrevious),
    ]
    .map(|(l, r)| {
        FrameResponses::new(
            &sub(l),
            &sub(r),
            layout.patch(),
            &fits[l.index()].params,
            &fits[r.index()].params,
        )
    })
}

/// The pairs of sub-fields fitted jointly: (left, right) at t and at t-1 (disparities), (t,
/// t-1) of the left and of the right eye (velocities).
pub const PAIRS: [(SubField, SubField); 4] = [
    (SubField::LeftCurrent, SubField::RightCurrent),
    (SubField::LeftPrevious, SubField::RightPrevious),
    (SubField::LeftCurrent, SubField::LeftPrevious),
    (SubField::RightCurrent, SubField::RightPrevious),
];

/// The joint fits of `atom`'s [`PAIRS`] from its independent fits.
fn fit_pairs(
    atom: &[f32],
    layout: &BinocularLayout,
    fits: &[GaborFit; 4],
    opts: &GaborFitValidParams,
) -> [PairFit; 4] {
    let values: Vec<f64> = atom.iter().map(|&x| f64::from(x)).collect();
    PAIRS.map(|(a, b)| {
        fit_pair(
            &values[layout.range(a)],
            &values[layout.range(b)],
            layout.patch(),
            &fits[a.index()],
            &fits[b.index()],
            opts.get(),
        )
    })
}

impl AtomFit {
    /// Fit of one sub-field.
    pub fn get(&self, which: SubField) -> &GaborFit {
        &self.sub_fields[which.index()]
    }
}

/// Fits the four sub-fields of one atom laid out by `layout` (`layout.dim()` values
/// `[left_t, right_t, left_t-1, right_t-1]`; 256 values of 8 x 8 sub-fields in the paper).
///
/// # Errors
/// [`AnalysisError::InvalidCount`] for a layout of 0 x 0 sub-fields,
/// [`AnalysisError::WrongLength`] unless `atom` has `layout.dim()` values;
/// [`AnalysisError::NonFinite`].
pub fn fit_atom(
    atom: &[f32],
    layout: &BinocularLayout,
    opts: &GaborFitValidParams,
) -> Result<AtomFit, AnalysisError> {
    check_side(layout.patch())?;
    if atom.len() != layout.dim() {
        return Err(AnalysisError::WrongLength {
            expected: layout.dim(),
            got: atom.len(),
        });
    }
    let fit = |sub: SubField| fit_gabor(&atom[layout.range(sub)], layout.patch(), opts);
    let [a, b, c, d] = SubField::ALL;
    let sub_fields = [fit(a)?, fit(b)?, fit(c)?, fit(d)?];
    Ok(AtomFit {
        sub_fields,
        pairs: opts
            .get()
            .joint
            .then(|| fit_pairs(atom, layout, &sub_fields, opts)),
        responses: frame_responses(atom, layout, &sub_fields),
    })
}

/// Fits every sub-field of a dictionary of atoms laid out by `layout`, stored column-major
/// (atom `i` is `data[dim i .. dim (i + 1)]` with `dim = layout.dim()`, 256 in the paper: what
/// `aec_sparse::Dictionary::as_slice` returns), in parallel over sub-fields with rayon. Every
/// fit is sequential and independent, so the result does not depend on the number of threads.
///
/// # Errors
/// [`AnalysisError::InvalidCount`] for a layout of 0 x 0 sub-fields,
/// [`AnalysisError::WrongLength`] unless the length is a multiple of `layout.dim()` (the
/// error names the next multiple); [`AnalysisError::NonFinite`] with the index into `data`.
pub fn fit_dictionary(
    data: &[f32],
    layout: &BinocularLayout,
    opts: &GaborFitValidParams,
) -> Result<Vec<AtomFit>, AnalysisError> {
    check_side(layout.patch())?;
    let dim = layout.dim();
    if !data.len().is_multiple_of(dim) {
        return Err(AnalysisError::WrongLength {
            expected: data.len().div_ceil(dim) * dim,
            got: data.len(),
        });
    }
    if let Some(index) = data.iter().position(|x| !x.is_finite()) {
        return Err(AnalysisError::NonFinite { index });
    }
    // Sub-fields follow one another in layout order, so consecutive chunks of `sub_len` values
    // are the sub-fields of the atoms in order.
    let fits: Vec<GaborFit> = data
        .par_chunks(layout.sub_len())
        .map(|s| fit_gabor(s, layout.patch(), opts))
        .collect::<Result<_, _>>()?;
    Ok(fits
        .par_chunks_exact(4)
        .zip(data.par_chunks_exact(dim))
        .map(|(c, atom)| {
            let sub_fields = [c[0], c[1], c[2], c[3]];
            AtomFit {
                sub_fields,
                pairs: opts
                    .get()
                    .joint
                    .then(|| fit_pairs(atom, layout, &sub_fields, opts)),
                responses: frame_responses(atom, layout, &sub_fields),
            }
        })
        .collect())
}

/// `other` expressed with an orientation within 90 deg of `reference`'s: `theta` shifted by
/// `+-pi` with `psi` negated, which is the same function (see [`GaborParams::canonical`]).
fn align(reference: &GaborParams, other: &GaborParams) -> GaborParams {
    let mut o = *other;
    let diff = o.theta - reference.theta;
    if diff > PI / 2.0 {
        o.theta -= PI;
        o.psi = -o.psi;
    } else if diff < -PI / 2.0 {
        o.theta += PI;
        o.psi = -o.psi;
    }
    o
}

/// Carrier phase `2 pi x'(p) / lambda + psi` of `g` at point `p`.
fn carrier_phase(g: &GaborParams, p: (f64, f64)) -> f64 {
    let (s, c) = g.theta.sin_cos();
    2.0 * PI * ((p.0 - g.x_c) * c + (p.1 - g.y_c) * s) / g.lambda + g.psi
}

/// Phase difference `phi_a - phi_b` (wrapped to `(-pi, pi]`), mean wavelength and mean
/// orientation of two fits, after aligning `b`'s orientation to `a`'s. Both phases are those of
/// the carriers at the midpoint of the two centres, which is `psi_a - psi_b` when the centres
/// coincide (see docs/analysis.md).
fn phase_pair(a: &GaborParams, b: &GaborParams) -> (f64, f64, f64) {
    // Canonical first, so that a negative amplitude (psi + pi) cannot change the result.
    let a = &a.canonical();
    let b = align(a, &b.canonical());
    let p = (0.5 * (a.x_c + b.x_c), 0.5 * (a.y_c + b.y_c));
    let dphi = wrap_angle(carrier_phase(a, p) - carrier_phase(&b, p));
    (dphi, 0.5 * (a.lambda + b.lambda), 0.5 * (a.theta + b.theta))
}

/// Disparity preference of eq. 16, `d = lambda (psi_left - psi_right) / (2 pi cos theta)`, in
/// pixels of the sub-field, from the fits of the left and right sub-field of one time step.
///
/// Any representation of the parameters is accepted (they are made canonical first, see
/// [`GaborParams::canonical`]). The two fits are independent, so: the right fit's orientation
/// is aligned to within 90 deg of
/// the left's; `lambda` and `theta` are the means of the two fits'; the phases are those of the
/// two carriers at the midpoint of the two centres; their difference is wrapped to
/// `(-pi, pi]`. The value is `+-inf` for a horizontal carrier (`cos theta = 0`), as in eq. 16.
pub fn disparity_px(left: &GaborParams, right: &GaborParams) -> f64 {
    let (dphi, lambda, theta) = phase_pair(left, right);
    lambda * dphi / (2.0 * PI * theta.cos())
}

/// Velocity preference of eq. 17, `v = lambda |psi_t - psi_t-1| / (2 pi)`, in pixels per
/// iteration, from the fits of one eye's sub-fields at t and t-1 (combined as in
/// [`disparity_px`]).
pub fn velocity_px(now: &GaborParams, prev: &GaborParams) -> f64 {
    let (dphi, lambda, _) = phase_pair(now, prev);
    lambda * dphi.abs() / (2.0 * PI)
}

/// Tuning of one atom, from its four fits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AtomTuning {
    /// Orientation preference, deg in `[0, 180)`: the mean orientation of the left and right
    /// sub-fields at t (the `theta` of eq. 16). 0 deg is a carrier along `x` (vertical stripes).
    pub orientation_deg: f64,
    /// Disparity preference at t (eq. 16), px.
    pub disparity_t_px: f64,
    /// Disparity preference at t-1 (eq. 16 on the t-1 sub-fields), px.
    pub disparity_prev_px: f64,
    /// Velocity preference of the left eye (eq. 17), px per iteration.
    pub velocity_left_px: f64,
    /// Velocity preference of the right eye (eq. 17), px per iteration.
    pub velocity_right_px: f64,
    /// Squared residual norms of the four fits, layout order.
    pub residuals: [f64; 4],
    /// Orientation of the left eye's fit at t, deg in `[0, 180)` (0 = vertical stripes): the
    /// orientation the rearing study histograms ([`crate::left_orientation_histogram`]).
    pub orientation_left_deg: f64,
    /// Binocularity of the sub-fields at t (eq. 11 of Klimmasch et al. 2021 and its fit-free
    /// form, [`crate::rearing`]).
    pub binocularity_t: Binocularity,
    /// The same of the sub-fields at t-1.
    pub binocularity_prev: Binocularity,
    /// The same preferences read from the joint fits of the pairs (the lab's reading); `None`
    /// without joint fits.
    #[serde(default)]
    pub joint: Option<JointTuning>,
}

/// An atom's preferences from the joint fits of its [`PAIRS`] ([`crate::pair`]): the phase
/// differences alone, with the pair's shared wavelength and orientation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointTuning {
    /// Orientation of the (left, right) fit at t, deg in `[0, 180)`.
    pub orientation_deg: f64,
    /// Disparity at t, px.
    pub disparity_t_px: f64,
    /// Disparity at t-1, px.
    pub disparity_prev_px: f64,
    /// Left eye's speed, px per iteration.
    pub velocity_left_px: f64,
    /// Right eye's speed, px per iteration.
    pub velocity_right_px: f64,
    /// Share of each pair's energy its joint fit leaves unexplained, [`PAIRS`] order.
    pub unexplained: [f64; 4],
}

impl AtomTuning {
    /// Mean of the disparity preferences at t and t-1 (Figure 10C).
    pub fn mean_disparity_px(&self) -> f64 {
        0.5 * (self.disparity_t_px + self.disparity_prev_px)
    }

    /// Mean of the two eyes' velocity preferences (Figure 10C).
    pub fn mean_velocity_px(&self) -> f64 {
        0.5 * (self.velocity_left_px + self.velocity_right_px)
    }
}

/// Tuning of one atom from its fits.
pub fn atom_tuning(fit: &AtomFit) -> AtomTuning {
    let lt = &fit.get(SubField::LeftCurrent).params;
    let rt = &fit.get(SubField::RightCurrent).params;
    let lp = &fit.get(SubField::LeftPrevious).params;
    let rp = &fit.get(SubField::RightPrevious).params;
    let (_, _, theta) = phase_pair(lt, rt);
    AtomTuning {
        orientation_deg: theta.rem_euclid(PI).to_degrees() % 180.0,
        disparity_t_px: disparity_px(lt, rt),
        disparity_prev_px: disparity_px(lp, rp),
        velocity_left_px: velocity_px(lt, lp),
        velocity_right_px: velocity_px(rt, rp),
        residuals: fit.sub_fields.map(|f| f.residual),
        orientation_left_deg: lt.theta.rem_euclid(PI).to_degrees() % 180.0,
        binocularity_t: Binocularity::new(
            fit.get(SubField::LeftCurrent),
            fit.get(SubField::RightCurrent),
            &fit.responses[0],
        ),
        binocularity_prev: Binocularity::new(
            fit.get(SubField::LeftPrevious),
            fit.get(SubField::RightPrevious),
            &fit.responses[1],
        ),
        joint: fit.pairs.map(|[t, prev, left, right]| JointTuning {
            orientation_deg: t.params.theta.to_degrees().rem_euclid(180.0),
            disparity_t_px: t.disparity_px(),
            disparity_prev_px: prev.disparity_px(),
            velocity_left_px: left.velocity_px(),
            velocity_right_px: right.velocity_px(),
            unexplained: [t, prev, left, right].map(|p| p.unexplained()),
        }),
    }
}

/// The numbers section 3.1 reports for one dictionary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuningSummary {
    /// Number of atoms.
    pub atoms: usize,
    /// Mean squared residual norm over all sub-fields (paper: 0.003 init, 0.038 coarse, 0.011
    /// fine, 0.188 white noise).
    pub residual_mean: f64,
    /// Its standard deviation (`n - 1`).
    pub residual_sd: f64,
    /// Pearson correlation of the left and right velocity preferences (paper: 0.215 coarse,
    /// 0.289 fine); `None` if undefined (fewer than 2 atoms or a constant sample).
    pub velocity_correlation: Option<f64>,
    /// Share of atoms with `|d_t| <= 1 px`.
    pub share_disparity_t_within_1px: f64,
    /// Share of atoms with `|d_t| <= 1 px` and `|d_t-1| <= 1 px` (paper, from Figure 10A: 45.5 %
    /// coarse, 40 % fine; see docs/analysis.md for the reading).
    pub share_disparity_both_within_1px: f64,
    /// Share of atoms with orientation within 11.25 deg of vertical (0 deg; paper ~42 %).
    pub share_vertical: f64,
    /// Share of atoms with orientation within 11.25 deg of horizontal (90 deg; paper ~22 %).
    pub share_horizontal: f64,
    /// Share of atoms per orientation bin: [`ORIENTATION_BINS`] bins of 22.5 deg centred on 0,
    /// 22.5, ..., 157.5 deg (Figure 9A; the first is `share_vertical`, the fifth
    /// `share_horizontal`).
    #[serde(default)]
    pub orientation_shares: Vec<f64>,
    /// The 5 % and 95 % quantiles of the finite disparities at t (px): the range of the
    /// disparities the scale covers (paper, Figure 9B: about +-2 deg fine, +-8 deg coarse).
    /// `None` without finite disparities.
    #[serde(default)]
    pub disparity_t_range_px: Option<[f64; 2]>,
    /// The same numbers read as the lab's analysis read them (`None` without joint fits).
    #[serde(default)]
    pub joint: Option<JointSummary>,
}

/// The joint fits' share of a pair's energy above which an atom is left out of a
/// [`JointSummary`] (the lab's analysis: a joint residual of 0.2 on unit-energy binocular atoms).
pub const MAX_UNEXPLAINED: f64 = 0.2;

/// The section 3.1 numbers from the joint fits, over the atoms whose pairs the joint model
/// explains (unexplained share below [`MAX_UNEXPLAINED`]), with the lab's orientation bins of
/// 15 deg (vertical: within 7.5 deg of 0 deg).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointSummary {
    /// Atoms whose (left, right) pair at t is explained: the disparity-tuned ones.
    pub atoms_binocular: usize,
    /// Of those, the share with `|d_t| <= 1 px`.
    pub share_disparity_t_within_1px: f64,
    /// Of the atoms with both disparity pairs explained, the share with `|d_t|, |d_t-1| <= 1`
    /// px.
    pub share_disparity_both_within_1px: f64,
    /// Atoms whose two velocity pairs are both explained.
    pub atoms_motion: usize,
    /// Pearson correlation of the left and right speeds of those atoms.
    pub velocity_correlation: Option<f64>,
    /// Of the binocular atoms, the share within 7.5 deg of vertical.
    pub share_vertical: f64,
    /// Of the binocular atoms, the share within 7.5 deg of horizontal.
    pub share_horizontal: f64,
}

fn joint_summary(tunings: &[AtomTuning]) -> Option<JointSummary> {
    let joint: Vec<&JointTuning> = tunings.iter().filter_map(|t| t.joint.as_ref()).collect();
    if joint.is_empty() {
        return None;
    }
    let kept = |j: &JointTuning, pairs: &[usize]| {
        pairs.iter().all(|&p| j.unexplained[p] < MAX_UNEXPLAINED)
    };
    let select = |pairs: &[usize]| -> Vec<&JointTuning> {
        joint.iter().copied().filter(|j| kept(j, pairs)).collect()
    };
    let share = |set: &[&JointTuning], f: &dyn Fn(&JointTuning) -> bool| {
        if set.is_empty() {
            0.0
        } else {
            set.iter().filter(|j| f(j)).count() as f64 / set.len() as f64
        }
    };
    let binocular = select(&[0]);
    let both = select(&[0, 1]);
    let motion = select(&[2, 3]);
    let left: Vec<f64> = motion.iter().map(|j| j.velocity_left_px).collect();
    let right: Vec<f64> = motion.iter().map(|j| j.velocity_right_px).collect();
    let near = |deg: f64, centre: f64| {
        let d = (deg - centre).rem_euclid(180.0);
        d.min(180.0 - d) < 7.5
    };
    Some(JointSummary {
        atoms_binocular: binocular.len(),
        share_disparity_t_within_1px: share(&binocular, &|j| j.disparity_t_px.abs() <= 1.0),
        share_disparity_both_within_1px: share(&both, &|j| {
            j.disparity_t_px.abs() <= 1.0 && j.disparity_prev_px.abs() <= 1.0
        }),
        atoms_motion: motion.len(),
        velocity_correlation: stats::pearson(&left, &right).ok(),
        share_vertical: share(&binocular, &|j| near(j.orientation_deg, 0.0)),
        share_horizontal: share(&binocular, &|j| near(j.orientation_deg, 90.0)),
    })
}

/// The number of orientation bins of [`TuningSummary::orientation_shares`].
pub const ORIENTATION_BINS: usize = 8;

/// Summary of a dictionary's tunings.
///
/// # Errors
/// [`AnalysisError::Stats`] with [`StatsError::TooFewValues`] for an empty slice.
pub fn summarize(tunings: &[AtomTuning]) -> Result<TuningSummary, AnalysisError> {
    if tunings.is_empty() {
        return Err(StatsError::TooFewValues {
            what: "tuning summary",
            needed: 1,
            got: 0,
        }
        .into());
    }
    let residuals: Vec<f64> = tunings.iter().flat_map(|t| t.residuals).collect();
    let left: Vec<f64> = tunings.iter().map(|t| t.velocity_left_px).collect();
    let right: Vec<f64> = tunings.iter().map(|t| t.velocity_right_px).collect();
    let n = tunings.len() as f64;
    let share =
        |f: &dyn Fn(&AtomTuning) -> bool| tunings.iter().filter(|t| f(t)).count() as f64 / n;
    let near = |deg: f64, centre: f64| {
        let d = (deg - centre).rem_euclid(180.0);
        d.min(180.0 - d) <= 11.25
    };
    Ok(TuningSummary {
        atoms: tunings.len(),
        residual_mean: stats::mean(&residuals)?,
        residual_sd: stats::std_dev(&residuals)?,
        velocity_correlation: stats::pearson(&left, &right).ok(),
        share_disparity_t_within_1px: share(&|t| t.disparity_t_px.abs() <= 1.0),
        share_disparity_both_within_1px: share(&|t| {
            t.disparity_t_px.abs() <= 1.0 && t.disparity_prev_px.abs() <= 1.0
        }),
        share_vertical: share(&|t| near(t.orientation_deg, 0.0)),
        share_horizontal: share(&|t| near(t.orientation_deg, 90.0)),
        orientation_shares: orientation_histogram(tunings, ORIENTATION_BINS)?
            .counts
            .iter()
            .map(|&c| c as f64 / n)
            .collect(),
        disparity_t_range_px: {
            let finite: Vec<f64> = tunings
                .iter()
                .map(|t| t.disparity_t_px)
                .filter(|d| d.is_finite())
                .collect();
            match (
                stats::quantile(&finite, 0.05),
                stats::quantile(&finite, 0.95),
            ) {
                (Ok(low), Ok(high)) => Some([low, high]),
                _ => None,
            }
        },
        joint: joint_summary(tunings),
    })
}

/// Histogram of orientation preferences (Figure 9A) in `bins` bins over 180 deg, the first bin
/// centred on 0 deg (it collects orientations just below 180 deg too, since 180 deg is 0 deg).
///
/// # Errors
/// [`StatsError::InvalidBins`] for zero bins.
pub fn orientation_histogram(tunings: &[AtomTuning], bins: usize) -> Result<Histogram, StatsError> {
    if bins == 0 {
        return Err(StatsError::InvalidBins {
            bins,
            low: 0.0,
            high: 180.0,
        });
    }
    let values: Vec<f64> = tunings.iter().map(|t| t.orientation_deg).collect();
    orientation_counts(&values, bins)
}

/// Histogram of orientations in deg (`[0, 180)`) in `bins` bins over 180 deg, the first centred
/// on 0 deg (collecting the orientations just below 180 deg); NaN counts as outside.
pub(crate) fn orientation_counts(degrees: &[f64], bins: usize) -> Result<Histogram, StatsError> {
    let half = 90.0 / bins.max(1) as f64;
    let values: Vec<f64> = degrees
        .iter()
        .map(|&d| if d >= 180.0 - half { d - 180.0 } else { d })
        .collect();
    stats::histogram(&values, -half, 180.0 - half, bins)
}
