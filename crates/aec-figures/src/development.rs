//! The dictionaries over training: the section 3.1 numbers at every test point, from the
//! dictionary snapshots a run writes there (`dictionaries/<scale>_<iteration>.npy`).
//!
//! The paper reports its numbers after 5 x 10^5 iterations only. Following them over training
//! shows whether the paper's values are a point on our trajectory (issue #20), and when a
//! condition's dictionaries part from another's.

use std::fmt::Write as _;
use std::fs;

use serde::{Deserialize, Serialize};

use aec_analysis::{
    BinocularLayout, GaborFitValidParams, TuningSummary, atom_tuning, fit_dictionary, stats,
    summarize,
};
use aec_experiment::run_data::TrainedRun;

use crate::error::{FigureError, Result};
use crate::plot::{Figure, LinePlot, PALETTE, Panel, Rgb, Series};
use crate::progress::FigureProgress;

/// The section 3.1 numbers of one scale's dictionary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScaleSummary {
    /// Scale name.
    pub scale: String,
    /// Its summary.
    pub summary: TuningSummary,
}

/// The section 3.1 numbers of every scale at one test point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SnapshotTuning {
    /// The training iteration.
    pub iteration: u64,
    /// Per scale, in the configuration's order.
    pub scales: Vec<ScaleSummary>,
}

/// The section 3.1 numbers of the paper per scale (`coarse`, `fine`): residual, share within
/// 1 px at t and t-1, velocity correlation, vertical share, horizontal share.
pub(crate) fn paper_tuning(scale: &str) -> Option<[f64; 5]> {
    match scale {
        "coarse" => Some([0.038, 0.455, 0.215, 0.42, 0.22]),
        "fine" => Some([0.011, 0.40, 0.289, 0.42, 0.22]),
        _ => None,
    }
}

/// Fits the dictionary snapshots of `run` (every test point that has one) and summarises each;
/// the summaries are kept in `figures/tuning-training.json` and read from there while the
/// snapshots and the fit options are the same.
///
/// # Errors
/// [`FigureError::TrainedRun`] for an unreadable snapshot, [`FigureError::Analysis`].
pub fn tune_snapshots(
    run: &TrainedRun,
    fit: &GaborFitValidParams,
    progress: &mut dyn FnMut(FigureProgress),
) -> Result<Vec<SnapshotTuning>> {
    let snapshots = run.dictionary_snapshots()?;
    let iterations: Vec<u64> = snapshots.iter().map(|s| s.iteration).collect();
    let cache = run.dir.figures().join("tuning-training.json");
    let key = format!("{iterations:?}:{fit:?}");
    if let Ok(text) = fs::read_to_string(&cache)
        && let Ok((stored, tunings)) = serde_json::from_str::<(String, Vec<SnapshotTuning>)>(&text)
        && stored == key
    {
        return Ok(tunings);
    }
    let total: usize = snapshots
        .iter()
        .flat_map(|s| s.dictionaries.iter().zip(&run.config.config().scales))
        .map(|(d, scale)| d.len() / BinocularLayout::new(scale.patch).dim().max(1))
        .sum();
    let mut done = 0;
    let mut out = Vec::with_capacity(snapshots.len());
    for snapshot in &snapshots {
        let mut scales = Vec::new();
        for (atoms, scale) in snapshot
            .dictionaries
            .iter()
            .zip(&run.config.config().scales)
        {
            let layout = BinocularLayout::new(scale.patch);
            let dim = layout.dim();
            let mut tunings = Vec::with_capacity(atoms.len() / dim.max(1));
            for chunk in atoms.chunks(64 * dim) {
                tunings.extend(fit_dictionary(chunk, &layout, fit)?.iter().map(atom_tuning));
                done += chunk.len() / dim;
                progress(FigureProgress::Fitting { done, total });
            }
            scales.push(ScaleSummary {
                scale: scale.name.clone(),
                summary: summarize(&tunings)?,
            });
        }
        out.push(SnapshotTuning {
            iteration: snapshot.iteration,
            scales,
        });
    }
    let io = |source| FigureError::Io {
        path: cache.clone(),
        source,
    };
    fs::create_dir_all(run.dir.figures()).map_err(io)?;
    let text = serde_json::to_string(&(key, &out)).map_err(|e| io(std::io::Error::other(e)))?;
    fs::write(&cache, text).map_err(io)?;
    Ok(out)
}

/// The seeds of one condition, each its snapshots' summaries.
#[derive(Debug, Clone)]
pub struct DevelopmentGroup {
    /// Legend entry.
    pub label: String,
    /// Per seed, the summaries of its test points.
    pub seeds: Vec<Vec<SnapshotTuning>>,
}

type Measure = (
    &'static str,
    fn(&TuningSummary) -> Option<f64>,
    Option<usize>,
);

/// Which reading of the fits a figure draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reading {
    /// Independent fits of the sub-fields (section 3.1 as printed).
    Independent,
    /// Joint fits of the pairs, well-explained atoms only (the lab's analysis).
    Joint,
}

/// What the figure draws: title, value, index into [`paper_tuning`].
const MEASURES: [Measure; 4] = [
    ("Gabor fit residual", |s| Some(s.residual_mean), Some(0)),
    (
        "share |d| <= 1 px at t and t-1",
        |s| Some(s.share_disparity_both_within_1px),
        Some(1),
    ),
    (
        "left/right velocity correlation",
        |s| s.velocity_correlation,
        Some(2),
    ),
    (
        "share vertical (+-11.25 deg)",
        |s| Some(s.share_vertical),
        Some(3),
    ),
];

/// The same from the joint fits.
const JOINT_MEASURES: [Measure; 4] = [
    (
        "joint: binocular atoms (share)",
        |s| {
            s.joint
                .as_ref()
                .map(|j| j.atoms_binocular as f64 / s.atoms.max(1) as f64)
        },
        None,
    ),
    (
        "joint: |d| <= 1 px at t and t-1",
        |s| s.joint.as_ref().map(|j| j.share_disparity_both_within_1px),
        Some(1),
    ),
    (
        "joint: velocity correlation",
        |s| s.joint.as_ref().and_then(|j| j.velocity_correlation),
        Some(2),
    ),
    (
        "joint: vertical (+-7.5 deg)",
        |s| s.joint.as_ref().map(|j| j.share_vertical),
        Some(3),
    ),
];

/// Mean over seeds of `measure` of scale `k` at every iteration that each seed has.
fn seed_means(group: &DevelopmentGroup, k: usize, measure: &Measure) -> Vec<(f64, f64)> {
    let Some(first) = group.seeds.first() else {
        return Vec::new();
    };
    first
        .iter()
        .filter_map(|point| {
            let values: Vec<f64> = group
                .seeds
                .iter()
                .filter_map(|seed| {
                    let p = seed.iter().find(|p| p.iteration == point.iteration)?;
                    (measure.1)(&p.scales.get(k)?.summary)
                })
                .collect();
            (values.len() == group.seeds.len())
                .then(|| stats::mean(&values).ok())
                .flatten()
                .map(|m| (point.iteration as f64, m))
        })
        .collect()
}

/// The section 3.1 numbers over training: a row per scale, a column per number (residual,
/// share within 1 px, velocity correlation, vertical share), a line per group (the mean over
/// its seeds), the paper's value after 5 x 10^5 iterations dashed in black.
pub fn figure_development(groups: &[DevelopmentGroup], reading: Reading, title: String) -> Figure {
    let measures = match reading {
        Reading::Independent => &MEASURES,
        Reading::Joint => &JOINT_MEASURES,
    };
    let scales: Vec<String> = groups
        .iter()
        .flat_map(|g| g.seeds.first())
        .flat_map(|s| s.first())
        .map(|p| p.scales.iter().map(|s| s.scale.clone()).collect())
        .next()
        .unwrap_or_default();
    let mut panels = Vec::new();
    for (k, scale) in scales.iter().enumerate() {
        for measure in measures {
            // The legend once, in the first panel.
            let first = panels.is_empty();
            let mut series: Vec<Series> = groups
                .iter()
                .enumerate()
                .map(|(g, group)| Series {
                    color: Some(PALETTE[g % PALETTE.len()]),
                    dashed: g >= PALETTE.len(),
                    ..Series::new(
                        if first {
                            group.label.clone()
                        } else {
                            String::new()
                        },
                        seed_means(group, k, measure),
                    )
                })
                .collect();
            let end = series
                .iter()
                .flat_map(|s| s.points.last())
                .map(|p| p.0)
                .fold(0.0, f64::max);
            if let (Some(paper), Some(index)) = (paper_tuning(scale), measure.2) {
                series.push(Series {
                    color: Some(Rgb(0, 0, 0)),
                    dashed: true,
                    ..Series::new(
                        if first { "paper, after 5 x 10^5" } else { "" },
                        vec![(0.0, paper[index]), (end.max(1.0), paper[index])],
                    )
                });
            }
            panels.push(Panel::Line(LinePlot {
                title: format!("{scale}: {}", measure.0),
                x_label: "training iteration".into(),
                y_label: String::new(),
                series,
            }));
        }
    }
    Figure {
        width: 430 * measures.len() as u32,
        height: 380 * scales.len().max(1) as u32 + 40,
        rows: scales.len().max(1),
        columns: measures.len(),
        title,
        panels,
    }
}

/// The numbers behind [`figure_development`], one row per group, seed, test point and scale.
pub fn development_csv(groups: &[DevelopmentGroup]) -> String {
    let mut out = String::from(
        "group,seed_index,iteration,scale,residual_mean,residual_sd,velocity_correlation,share_disparity_t_within_1px,share_disparity_both_within_1px,share_vertical,share_horizontal,disparity_t_p05_px,disparity_t_p95_px,joint_binocular,joint_share_disparity_t_within_1px,joint_share_disparity_both_within_1px,joint_motion,joint_velocity_correlation\n",
    );
    for group in groups {
        for (i, seed) in group.seeds.iter().enumerate() {
            for point in seed {
                for s in &point.scales {
                    let v = &s.summary;
                    let opt = |x: Option<f64>| x.map_or_else(String::new, |x| x.to_string());
                    let range = v.disparity_t_range_px;
                    let joint = v.joint.as_ref();
                    let _ = writeln!(
                        out,
                        "{},{i},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                        group.label,
                        point.iteration,
                        s.scale,
                        v.residual_mean,
                        v.residual_sd,
                        opt(v.velocity_correlation),
                        v.share_disparity_t_within_1px,
                        v.share_disparity_both_within_1px,
                        v.share_vertical,
                        v.share_horizontal,
                        opt(range.map(|r| r[0])),
                        opt(range.map(|r| r[1])),
                        opt(joint.map(|j| j.atoms_binocular as f64)),
                        opt(joint.map(|j| j.share_disparity_t_within_1px)),
                        opt(joint.map(|j| j.share_disparity_both_within_1px)),
                        opt(joint.map(|j| j.atoms_motion as f64)),
                        opt(joint.and_then(|j| j.velocity_correlation)),
                    );
                }
            }
        }
    }
    out
}
