//! The paper's figures and the numbers of section 3.1, drawn from run directories
//! (`aec figures RUN`, `aec figures --compare RUN...`).
//!
//! [`draw_run_figures`] reads one run ([`TrainedRun`]) and writes into the output folder:
//!
//! | file | content |
//! |---|---|
//! | `figure3a.png` | reconstruction error per scale over training (`metrics.csv`); the random-policy control dashed when given |
//! | `figure3b.png` | atoms at initialisation and at the checkpoint, four sub-fields each, per scale |
//! | `figure4.png` | a perfectly fixated stimulus: whitened window, preprocessed input, reconstructions at initialisation and after training, per scale |
//! | `figure5a.png` | test errors (median and IQR band) per joint over the test points (`tests.csv`) |
//! | `figure6.png` | policy probes: greedy-action distribution of each actor over errors in its own dimension, with the ideal policy |
//! | `reward_landscape.png` | the reward and each scale's error over the vergence error of static stimuli, trained and initial dictionaries (runs with a vergence actor) |
//! | `figure7.png` | trajectories: eye speed vs stimulus speed, vergence vs desired vergence |
//! | `figure9.png` | orientation, disparity and velocity preference histograms per scale |
//! | `figure10.png` | disparity t vs t-1, left vs right velocity, velocity vs disparity, per scale |
//! | `binocularity.png` | binocularity histograms per scale: eq. 11 of Klimmasch et al. (2021) and its fit-free form |
//! | `orientation-left.png` | the orientations of the left eye's fits, both scales pooled, 15-deg bins (Klimmasch et al. 2021) |
//! | `tuning.json`, `tuning.csv` | the section 3.1 numbers per scale, at initialisation and trained; `tuning.json` also the rearing measures |
//! | `atoms_<scale>_<stage>.csv` | every atom's tuning (orientation, disparities, velocities, residuals, binocularity) |
//! | `probes.json`, `reward_landscape.json`, `trajectories.json` | the data of Figure 6, the reward landscape and Figure 7 |
//! | `development.png`, `development-joint.png`, `tuning-training.csv` | the section 3.1 numbers at every test point, from the run's dictionary snapshots (when it has two or more) |
//!
//! Of an evaluation (`aec evaluate`) `figure3a.png`, `figure5a.png` and `entropy.png` are
//! replaced by `comparison.png` and `comparison.csv` of its test trials; the dictionary figures
//! are the source run's, the probes (Figures 4, 6, 7, the reward landscape) use the
//! evaluation's world.
//!
//! [`draw_comparison`] reads groups of runs ([`pool_by_config`]: the seeds of each
//! configuration; [`each_run`]: one run each) and writes `comparison.png` (Figures 5B and 8: the
//! final test errors of every group, median and IQR per joint) and `comparison.csv` (the same
//! numbers with Student's t-test and Cohen's d of every group against the first).

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use serde::Serialize;

use aec_analysis::stats;
use aec_analysis::{
    AtomTuning, BinocularLayout, GaborFitValidParams, LEFT_ORIENTATION_BINS, RearingSummary,
    RearingValidParams, TuningSummary, atom_tuning, fit_dictionary, rearing_summary, summarize,
};
use aec_experiment::ExperimentError;
use aec_experiment::agent::Model;
use aec_experiment::config::{Joint, ValidConfig};
use aec_experiment::continuation;
use aec_experiment::run_data::{RunResults, TestRow, TrainedRun};
use aec_experiment::summary::{self, Quartiles};
use aec_experiment::textures::TextureSet;

use crate::error::{FigureError, Result};
use crate::plot::{
    AtomGrid, CategoryBox, CategoryPlot, Figure, GrayImage, GrayScale, HeatMap, HistogramPlot,
    HistogramSeries, ImageGrid, LinePlot, PALETTE, Panel, PlotError, Rgb, ScatterPlot,
    ScatterSeries, Series, save_png,
};
use crate::probe::{
    PolicyProbe, ProbeParams, ProbeWorld, Reconstructions, RewardLandscape, Trajectory,
    TrajectoryParams, probe_policy, reconstructions, reward_landscape, trajectories,
};
use crate::progress::FigureProgress;

/// Options of [`draw_run_figures`].
#[derive(Debug, Clone, Default)]
pub struct FigureOptions {
    /// Options of the Gabor fits.
    pub fit: GaborFitValidParams,
    /// Grids of the policy probes.
    pub probe: ProbeParams,
    /// Trajectories.
    pub trajectory: TrajectoryParams,
    /// Test texture of Figure 4.
    pub reconstruction_texture: usize,
    /// Bins and fit threshold of the rearing measures (binocularity, left-eye orientation).
    pub rearing: RearingValidParams,
}

/// Tunings of one scale's atoms at initialisation and trained.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct ScaleTuning {
    /// Scale name.
    pub scale: String,
    /// Degrees of visual angle per pixel of the scale's sub-fields (see [`deg_per_px`]).
    pub deg_per_px: f64,
    /// Per atom, at initialisation.
    pub initial: Vec<AtomTuning>,
    /// Per atom, from the checkpoint.
    pub trained: Vec<AtomTuning>,
    /// Summary at initialisation.
    pub initial_summary: TuningSummary,
    /// Summary of the trained atoms.
    pub trained_summary: TuningSummary,
}

/// Degrees per pixel of a scale's sub-fields: the camera's `fov / width` (the paper's
/// 0.281 deg for 90 deg over 320 px) times `2^reductions` (1.125 deg for the coarse scale).
pub fn deg_per_px(config: &ValidConfig, reductions: u32) -> f64 {
    let rig = &config.config().world.rig;
    rig.horizontal_fov_deg / rig.width as f64 * f64::from(1u32 << reductions.min(16))
}

fn plot_err(path: &Path) -> impl FnOnce(PlotError) -> FigureError + '_ {
    move |source| FigureError::Plot {
        path: path.to_path_buf(),
        source,
    }
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    fs::write(path, text).map_err(|source| FigureError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| FigureError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(e),
    })?;
    write_file(path, &text)
}

fn joint_label(joint: Joint) -> &'static str {
    match joint {
        Joint::Pan => "Pan",
        Joint::Tilt => "Tilt",
        Joint::Vergence => "Vergence",
    }
}

/// Patches per scale, from the configuration (to turn `E_S` into a mean per patch).
pub(crate) fn patch_count(config: &ValidConfig, scale: usize) -> f64 {
    config.scales()[scale].patch_count() as f64
}

/// A figure of one row of panels, each `panel_width x height` px.
fn row_figure(panels: Vec<Panel>, panel_width: u32, height: u32, title: String) -> Figure {
    Figure {
        width: panel_width * panels.len().max(1) as u32,
        height,
        rows: 1,
        columns: panels.len().max(1),
        title,
        panels,
    }
}

/// Figure 3A: the reconstruction error `E_S / P` (eq. 2, mean over the scale's patches) of
/// every scale over training, from `metrics.csv`; the control run's dashed.
///
/// # Errors
/// [`FigureError::NoData`] when `metrics.csv` has no rows or no reconstruction column.
pub fn figure_3a(run: &TrainedRun, control: Option<&TrainedRun>) -> Result<Figure> {
    let mut series = Vec::new();
    for (k, scale) in run.config.config().scales.iter().enumerate() {
        for (r, dashed) in std::iter::once((run, false)).chain(control.map(|c| (c, true))) {
            let column = format!("reconstruction_{}", scale.name);
            let (Some(x), Some(y)) = (r.metrics.column("iteration"), r.metrics.column(&column))
            else {
                if dashed {
                    continue;
                }
                return Err(FigureError::NoData {
                    run: r.name.clone(),
                    what: format!("metrics.csv has no column {column}"),
                });
            };
            let p = patch_count(&r.config, k.min(r.config.config().scales.len() - 1));
            let points: Vec<(f64, f64)> = x
                .iter()
                .zip(&y)
                .filter(|(_, e)| e.is_finite())
                .map(|(&i, &e)| (i, e / p))
                .collect();
            if points.is_empty() {
                return Err(FigureError::NoData {
                    run: r.name.clone(),
                    what: "metrics.csv has no rows".into(),
                });
            }
            let label = if dashed {
                format!("{} ({}, random policy)", scale.name, r.name)
            } else {
                scale.name.clone()
            };
            series.push(Series {
                label,
                points,
                band: None,
                color: Some(PALETTE[k % PALETTE.len()]),
                dashed,
            });
        }
    }
    let plot = LinePlot {
        title: format!("Reconstruction error during training ({})", run.name),
        x_label: "training iteration".into(),
        y_label: "E_S / P (eq. 2, mean per patch)".into(),
        series,
    };
    Ok(Figure::single(Panel::Line(plot), 1000, 650))
}

/// Not in the paper: the mean entropy (nats) of every actor's softmax policy over training, from
/// `metrics.csv` (`entropy_<joint>`), with the entropy of a uniform choice dashed. An actor near
/// 0 chooses one action with probability ~1 and has stopped learning (docs/learner.md).
/// `None` for a run without a learner (the random control writes no entropies).
pub fn policy_entropy(run: &TrainedRun) -> Option<Figure> {
    let x = run.metrics.column("iteration")?;
    let mut series = Vec::new();
    let mut last = 0.0f64;
    for (k, &joint) in run.config.config().agent.joints.iter().enumerate() {
        let Some(y) = run.metrics.column(&format!("entropy_{}", joint.name())) else {
            continue;
        };
        let points: Vec<(f64, f64)> = x
            .iter()
            .zip(&y)
            .filter(|(_, h)| h.is_finite())
            .map(|(&i, &h)| (i, h))
            .collect();
        if let Some(&(i, _)) = points.last() {
            last = last.max(i);
            series.push(Series {
                label: joint_label(joint).to_owned(),
                points,
                band: None,
                color: Some(PALETTE[k % PALETTE.len()]),
                dashed: false,
            });
        }
    }
    if series.is_empty() {
        return None;
    }
    let most = run
        .config
        .config()
        .actions_per_actor()
        .into_iter()
        .max()
        .unwrap_or(1) as f64;
    series.push(Series {
        label: format!("uniform over {most} actions"),
        points: vec![(0.0, most.ln()), (last, most.ln())],
        band: None,
        color: Some(Rgb(128, 128, 128)),
        dashed: true,
    });
    let plot = LinePlot {
        title: format!("Policy entropy during training ({})", run.name),
        x_label: "training iteration".into(),
        y_label: "mean entropy of the softmax policy (nats)".into(),
        series,
    };
    Some(Figure::single(Panel::Line(plot), 1000, 650))
}

/// Indices of `n` atoms evenly spread over `k` (the "representative" atoms of Figure 3B).
fn spread(k: usize, n: usize) -> Vec<usize> {
    let n = n.min(k);
    (0..n).map(|i| i * k / n.max(1)).collect()
}

/// Figure 3B: six atoms of every scale at initialisation and in the checkpoint (the same atoms,
/// evenly spread over the dictionary), each as its four sub-fields.
pub fn figure_3b(run: &TrainedRun, initial: &Model) -> Figure {
    let mut panels = Vec::new();
    for (k, scale) in run.config.config().scales.iter().enumerate() {
        for (stage, model) in [
            ("initialisation".to_owned(), initial),
            (
                format!("iteration {}", run.state.iteration),
                &run.state.model,
            ),
        ] {
            let d = model.coders[k].dictionary();
            let atoms = spread(d.n_atoms(), 6)
                .into_iter()
                .map(|i| d.atom(i).to_vec())
                .collect();
            panels.push(Panel::Atoms(AtomGrid {
                title: format!("{} atoms at {stage}", scale.name),
                atoms,
                layout: BinocularLayout::new(scale.patch),
                columns: 2,
            }));
        }
    }
    let rows = run.config.config().scales.len();
    Figure {
        width: 1400,
        height: 420 * rows as u32,
        rows,
        columns: 2,
        title: String::new(),
        panels,
    }
}

/// The test errors of one joint at one test point, absolute, in the figure's unit (pan/tilt
/// deg/s, vergence deg).
fn joint_errors(rows: &[TestRow], joint: Joint, iteration_s: f64) -> Vec<f64> {
    rows.iter()
        .map(|r| match joint {
            Joint::Pan => (r.pan_error / iteration_s).abs(),
            Joint::Tilt => (r.tilt_error / iteration_s).abs(),
            Joint::Vergence => r.vergence_error.abs(),
        })
        .collect()
}

/// Figure 5A: per joint, the median absolute error at the last iteration of the test trials
/// (line) and its IQR (band) at every test point.
///
/// # Errors
/// [`FigureError::NoData`] for an empty `tests.csv`; [`FigureError::Stats`].
pub fn figure_5a(run: &TrainedRun) -> Result<Figure> {
    let group = RunGroup {
        label: "median, IQR shaded".into(),
        runs: vec![&run.results],
    };
    let trials = run
        .tests
        .iterations()
        .first()
        .map_or(0, |&it| run.tests.at(it).len());
    figure_5a_groups(
        &[group],
        format!(
            "Test errors at the last of {} iterations per trial ({}, {trials} trials per test point)",
            run.config.config().testing.iterations,
            run.name,
        ),
    )
}

/// Figure 5A of groups of runs: per joint and group, the median absolute error of the trials
/// of the group's runs pooled at every test point (line) and its IQR (band).
///
/// # Errors
/// [`FigureError::NoData`] for a group without test points; [`FigureError::Stats`].
pub fn figure_5a_groups(groups: &[RunGroup<'_>], title: String) -> Result<Figure> {
    let mut panels = Vec::new();
    let joints = moved_joints(groups);
    for (i, &joint) in joints.iter().enumerate() {
        let mut series = Vec::new();
        for (g, group) in groups.iter().enumerate() {
            let Some(first) = group.runs.first() else {
                continue;
            };
            let its = first.tests.iterations();
            if its.is_empty() {
                return Err(FigureError::NoData {
                    run: first.name.clone(),
                    what: "tests.csv has no test point".into(),
                });
            }
            let dt = first.config.config().world.rig.iteration_s;
            let mut points = Vec::new();
            let mut band = Vec::new();
            for &it in &its {
                let rows: Vec<TestRow> = group.runs.iter().flat_map(|r| r.tests.at(it)).collect();
                let q = summary::quartiles(&joint_errors(&rows, joint, dt))?;
                points.push((it as f64, q.median));
                band.push((it as f64, q.q1, q.q3));
            }
            let color = if groups.len() == 1 { i } else { g };
            series.push(Series {
                label: group.label.clone(),
                points,
                band: Some(band),
                color: Some(PALETTE[color % PALETTE.len()]),
                dashed: false,
            });
        }
        panels.push(Panel::Line(LinePlot {
            title: format!("{} error", joint_label(joint)),
            x_label: "training iteration".into(),
            y_label: format!("|{} error| ({})", joint.name(), error_unit(joint)),
            series,
        }));
    }
    Ok(row_figure(panels, 550, 520, title))
}

fn short(v: f64) -> String {
    let s = format!("{v:.2}");
    s.trim_end_matches('0').trim_end_matches('.').to_owned()
}

/// Figure 6: the policy probes as heat maps (x: error, y: action, colour: share of probes
/// choosing that action), with the ideal policy (the action nearest the error) in white.
///
/// # Errors
/// [`FigureError::NoData`] without probes.
pub fn figure_6(probes: &[PolicyProbe], run_name: &str) -> Result<Figure> {
    if probes.is_empty() {
        return Err(FigureError::NoData {
            run: run_name.to_owned(),
            what: "no actor to probe".into(),
        });
    }
    let panels = probes
        .iter()
        .map(|p| {
            let n = p.errors.len();
            let step = if n > 1 {
                (p.errors[n - 1] - p.errors[0]) / (n - 1) as f64
            } else {
                1.0
            };
            let x0 = p.errors[0] - 0.5 * step;
            let mut overlay = Vec::with_capacity(2 * n);
            for (c, &ideal) in p.ideal.iter().enumerate() {
                let row = p
                    .actions
                    .iter()
                    .position(|&a| a == ideal)
                    .unwrap_or_default() as f64
                    + 0.5;
                let left = x0 + c as f64 * step;
                overlay.push((left, row));
                overlay.push((left + step, row));
            }
            let x_label = match p.joint {
                Joint::Pan => "pan speed error, stimulus - eyes (deg/s)",
                Joint::Tilt => "tilt speed error, stimulus - eyes (deg/s)",
                Joint::Vergence => "vergence error ξ* - ξ (deg)",
            };
            let unit = if p.joint == Joint::Vergence {
                "vergence change, deg"
            } else {
                "speed change, deg/s"
            };
            Panel::HeatMap(HeatMap {
                title: format!(
                    "{} actor: ideal action {:.0} %",
                    joint_label(p.joint),
                    100.0 * p.ideal_share()
                ),
                x_label: x_label.into(),
                y_label: format!("greedy action ({unit})"),
                value_label: "share of probes".into(),
                rows: p.actions.len(),
                columns: n,
                values: p
                    .probabilities
                    .iter()
                    .enumerate()
                    .map(|(i, &v)| if p.probes[i % n] == 0 { f64::NAN } else { v })
                    .collect(),
                x_range: (x0, x0 + n as f64 * step),
                y_range: (0.0, p.actions.len() as f64),
                value_range: Some((0.0, 1.0)),
                diagonal: false,
                row_labels: p.actions.iter().map(|&a| short(a)).collect(),
                overlay,
            })
        })
        .collect::<Vec<_>>();
    let probes_per_column = probes.iter().flat_map(|p| &p.probes).max().copied();
    Ok(row_figure(
        panels,
        620,
        560,
        format!(
            "Greedy policy probes ({run_name}; up to {} textures per error; white: ideal policy; gray: not probed)",
            probes_per_column.unwrap_or(0)
        ),
    ))
}

/// Figure 7: per joint, the eyes (solid) against their target (dashed) over time.
///
/// # Errors
/// [`FigureError::NoData`] without trajectories.
pub fn figure_7(trajectories: &[Trajectory], segment: usize, run_name: &str) -> Result<Figure> {
    if trajectories.is_empty() {
        return Err(FigureError::NoData {
            run: run_name.to_owned(),
            what: "no actor for trajectories".into(),
        });
    }
    let panels = trajectories
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let pts = |v: &[f64]| -> Vec<(f64, f64)> {
                v.iter()
                    .enumerate()
                    .map(|(k, &y)| ((k + 1) as f64, y))
                    .collect()
            };
            let (target, eyes, y_label) = match t.joint {
                Joint::Pan => ("stimulus", "eyes (pan)", "horizontal speed (deg/s)"),
                Joint::Tilt => ("stimulus", "eyes (tilt)", "vertical speed (deg/s)"),
                Joint::Vergence => ("desired ξ*", "eyes ξ", "vergence (deg)"),
            };
            Panel::Line(LinePlot {
                title: format!(
                    "{} (new segment every {segment} it; {} gaze resets)",
                    joint_label(t.joint),
                    t.gaze_resets.iter().filter(|&&r| r).count()
                ),
                x_label: "iteration".into(),
                y_label: y_label.into(),
                series: vec![
                    Series {
                        label: target.into(),
                        points: pts(&t.target),
                        band: None,
                        color: Some(PALETTE[7]),
                        dashed: true,
                    },
                    Series {
                        label: eyes.into(),
                        points: pts(&t.eyes),
                        band: None,
                        color: Some(PALETTE[i % PALETTE.len()]),
                        dashed: false,
                    },
                ],
            })
        })
        .collect::<Vec<_>>();
    Ok(row_figure(
        panels,
        620,
        520,
        format!("Greedy trajectories ({run_name})"),
    ))
}

/// The reward landscape of the vergence probes ([`RewardLandscape`]): the mean reward, and
/// each scale's `E_S / P`, over the vergence error, with the trained dictionaries (solid) and
/// the initial ones (dashed). Not a figure of the paper: it shows how far from zero error the
/// reward still tells the vergence actor which way to turn (Figure 6's large errors).
pub fn figure_reward_landscape(
    trained: &RewardLandscape,
    initial: &RewardLandscape,
    run_name: &str,
) -> Figure {
    let points = |ys: &[f64], xs: &[f64]| -> Vec<(f64, f64)> {
        xs.iter()
            .zip(ys)
            .filter(|(_, y)| y.is_finite())
            .map(|(&x, &y)| (x, y))
            .collect()
    };
    let line = |label: String, ys: &[f64], xs: &[f64], color: Rgb, dashed: bool| Series {
        label,
        points: points(ys, xs),
        band: None,
        color: Some(color),
        dashed,
    };
    let reward = LinePlot {
        title: "reward r".into(),
        x_label: "vergence error ξ* - ξ (deg)".into(),
        y_label: "mean reward (higher: better encoded)".into(),
        series: vec![
            line(
                "trained".into(),
                &trained.reward,
                &trained.errors,
                PALETTE[0],
                false,
            ),
            line(
                "initial".into(),
                &initial.reward,
                &initial.errors,
                PALETTE[7],
                true,
            ),
        ],
    };
    let mut series = Vec::new();
    for (k, name) in trained.scales.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        for (stage, landscape, dashed) in [("trained", trained, false), ("initial", initial, true)]
        {
            let m = landscape.errors.len();
            let ys = &landscape.scale_errors[k * m..(k + 1) * m];
            series.push(line(
                format!("{name}, {stage}"),
                ys,
                &landscape.errors,
                color,
                dashed,
            ));
        }
    }
    let scales = LinePlot {
        title: "reconstruction error of each scale".into(),
        x_label: "vergence error ξ* - ξ (deg)".into(),
        y_label: "E_S / P (eq. 2 per patch)".into(),
        series,
    };
    let probes = trained.probes.iter().max().copied().unwrap_or(0);
    row_figure(
        vec![Panel::Line(reward), Panel::Line(scales)],
        700,
        520,
        format!(
            "Reward over the vergence error ({run_name}; static stimuli, eyes still, up to {probes} textures per error)"
        ),
    )
}

/// Figure 4: per scale, the whitened window, the preprocessed input (normalised patches put
/// back together) and its reconstructions at initialisation and after training.
pub fn figure_4(rec: &Reconstructions, config: &ValidConfig, iteration: u64) -> Figure {
    let view = rec.view;
    let panels = rec
        .scales
        .iter()
        .zip(&config.config().scales)
        .map(|(s, sc)| {
            let w = sc.window.min(view);
            let o = (view - w) / 2;
            let window: Vec<f32> = (0..w)
                .flat_map(|r| rec.whitened[0][(o + r) * view + o..(o + r) * view + o + w].to_vec())
                .collect();
            let image = |caption: String, data: Vec<f32>, side: usize| GrayImage {
                caption,
                width: side,
                height: side,
                data,
            };
            Panel::Images(ImageGrid {
                title: format!("{} scale (left eye, perfect fixation)", s.scale),
                images: vec![
                    image(format!("whitened {w} x {w} px window"), window, w),
                    image(
                        format!("preprocessed {0} x {0}", s.side),
                        s.input.clone(),
                        s.side,
                    ),
                    image(
                        format!("initial atoms, E_S/P = {:.3}", s.initial_error),
                        s.initial.clone(),
                        s.side,
                    ),
                    image(
                        format!("iteration {iteration}, E_S/P = {:.3}", s.trained_error),
                        s.trained.clone(),
                        s.side,
                    ),
                ],
                columns: 4,
                scale: GrayScale::Symmetric,
            })
        })
        .collect::<Vec<_>>();
    let rows = panels.len().max(1);
    Figure {
        width: 1500,
        height: 440 * rows as u32,
        rows,
        columns: 1,
        title: "Input and reconstructions (eq. 1, 10 atoms per patch)".into(),
        panels,
    }
}

/// The model `run` started training with, for its figures and fits "at initialisation": a new
/// model of its configuration and seed; of a continued run (or an evaluation of one) with the
/// dictionaries of its snapshot at test point 0, those of its source, which a new model's are
/// not (the policy stays the new one).
///
/// # Errors
/// [`FigureError::TrainedRun`] for an unreadable snapshot; [`FigureError::Experiment`].
pub fn initial_model(run: &TrainedRun) -> Result<Model> {
    let mut model = Model::new(&run.config, run.seed)?;
    if continuation::read_record(run.model_dir.root())?.is_none() {
        return Ok(model);
    }
    let Some(start) = run
        .dictionary_snapshots()?
        .into_iter()
        .find(|s| s.iteration == 0)
    else {
        return Ok(model);
    };
    for (coder, atoms) in model.coders.iter_mut().zip(start.dictionaries) {
        let (dim, n_atoms) = (coder.dictionary().dim(), coder.dictionary().n_atoms());
        let dictionary = aec_sparse::Dictionary::from_column_major(dim, n_atoms, atoms)
            .map_err(ExperimentError::from)?;
        *coder = aec_sparse::SparseCoder::new(dictionary, run.config.sparse())
            .map_err(ExperimentError::from)?;
    }
    Ok(model)
}

/// Fits every scale's dictionary at initialisation and in the checkpoint, reporting progress
/// every 16 atoms.
///
/// # Errors
/// [`FigureError::Analysis`].
pub fn tune_scales(
    run: &TrainedRun,
    initial: &Model,
    fit: &GaborFitValidParams,
    progress: &mut dyn FnMut(FigureProgress),
) -> Result<Vec<ScaleTuning>> {
    let total: usize = run
        .state
        .model
        .coders
        .iter()
        .chain(&initial.coders)
        .map(|c| c.dictionary().n_atoms())
        .sum();
    let mut done = 0;
    let mut tune = |model: &Model, k: usize| -> Result<Vec<AtomTuning>> {
        let layout = BinocularLayout::new(run.config.config().scales[k].patch);
        let d = model.coders[k].dictionary();
        let mut out = Vec::with_capacity(d.n_atoms());
        for chunk in d.as_slice().chunks(16 * d.dim()) {
            out.extend(fit_dictionary(chunk, &layout, fit)?.iter().map(atom_tuning));
            done += chunk.len() / d.dim();
            progress(FigureProgress::Fitting { done, total });
        }
        Ok(out)
    };
    let mut scales = Vec::new();
    for (k, scale) in run.config.config().scales.iter().enumerate() {
        let init = tune(initial, k)?;
        let trained = tune(&run.state.model, k)?;
        scales.push(ScaleTuning {
            scale: scale.name.clone(),
            deg_per_px: deg_per_px(&run.config, scale.reductions),
            initial_summary: summarize(&init)?,
            trained_summary: summarize(&trained)?,
            initial: init,
            trained,
        });
    }
    Ok(scales)
}

/// A symmetric or one-sided axis limit covering `share` of the finite `values`, rounded up to
/// a 1-2-5 step (at least `floor`).
fn nice_limit(values: &[f64], share: f64, floor: f64) -> f64 {
    let finite: Vec<f64> = values
        .iter()
        .filter(|v| v.is_finite())
        .map(|v| v.abs())
        .collect();
    let q = stats::quantile(&finite, share).unwrap_or(floor).max(floor);
    let p = 10f64.powf(q.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * p)
        .find(|&v| v >= q)
        .unwrap_or(10.0 * p)
}

/// Figure 9: histograms of the orientation (deg), disparity at t (deg) and velocity (deg/s)
/// preferences of the trained atoms, one colour per scale, in percent of each scale's atoms.
pub fn figure_9(scales: &[ScaleTuning], config: &ValidConfig) -> Figure {
    let per_s = 1.0 / config.config().world.rig.iteration_s;
    let series = |f: &dyn Fn(&AtomTuning, f64) -> f64| -> Vec<HistogramSeries> {
        scales
            .iter()
            .enumerate()
            .map(|(k, s)| HistogramSeries {
                label: s.scale.clone(),
                values: s.trained.iter().map(|t| f(t, s.deg_per_px)).collect(),
                color: Some(PALETTE[k % PALETTE.len()]),
            })
            .collect()
    };
    let orientation = series(&|t, _| {
        // Bin 0 is centred on 0 deg: orientations just below 180 deg belong to it.
        if t.orientation_deg >= 168.75 {
            t.orientation_deg - 180.0
        } else {
            t.orientation_deg
        }
    });
    let disparity = series(&|t, deg| t.disparity_t_px * deg);
    let velocity = series(&|t, deg| 0.5 * (t.velocity_left_px + t.velocity_right_px) * deg * per_s);
    let all = |s: &[HistogramSeries]| s.iter().flat_map(|s| s.values.clone()).collect::<Vec<_>>();
    let d = nice_limit(&all(&disparity), 0.9, 0.5);
    let v = nice_limit(&all(&velocity), 0.9, 0.5);
    let panels = vec![
        Panel::Histogram(HistogramPlot {
            title: "A  Orientation preference".into(),
            x_label: "θ (deg; 0 = vertical stripes)".into(),
            y_label: "atoms (%)".into(),
            low: -11.25,
            high: 168.75,
            bins: 8,
            percent: true,
            series: orientation,
        }),
        Panel::Histogram(HistogramPlot {
            title: "B  Disparity preference at t (eq. 16)".into(),
            x_label: format!("disparity (deg; 90 % or more of the atoms within +-{d})"),
            y_label: "atoms (%)".into(),
            low: -d,
            high: d,
            bins: 24,
            percent: true,
            series: disparity,
        }),
        Panel::Histogram(HistogramPlot {
            title: "C  Velocity preference (eq. 17, mean of both eyes)".into(),
            x_label: format!("speed (deg/s; 90 % or more of the atoms below {v})"),
            y_label: "atoms (%)".into(),
            low: 0.0,
            high: v,
            bins: 20,
            percent: true,
            series: velocity,
        }),
    ];
    row_figure(panels, 583, 540, "Tuning of the trained atoms".into())
}

/// Figure 10: per scale (rows), disparity at t vs t-1, left vs right eye velocity and mean
/// velocity vs mean disparity of the trained atoms, in the scale's pixels.
pub fn figure_10(scales: &[ScaleTuning]) -> Figure {
    let mut panels = Vec::new();
    for (k, s) in scales.iter().enumerate() {
        let color = Some(PALETTE[k % PALETTE.len()]);
        let t = &s.trained;
        let dis: Vec<f64> = t
            .iter()
            .flat_map(|a| [a.disparity_t_px, a.disparity_prev_px])
            .collect();
        let vel: Vec<f64> = t
            .iter()
            .flat_map(|a| [a.velocity_left_px, a.velocity_right_px])
            .collect();
        let d = nice_limit(&dis, 0.9, 0.5);
        let v = nice_limit(&vel, 0.9, 0.5);
        let outside = |values: &[f64], low: f64, high: f64| {
            let n = values.iter().filter(|x| !(low..=high).contains(*x)).count();
            100.0 * n as f64 / values.len().max(1) as f64
        };
        let unit = format!(
            "{} px, 1 px = {} deg; {:.0} % of values outside",
            s.scale,
            (s.deg_per_px * 1000.0).round() / 1000.0,
            outside(&dis, -d, d)
        );
        let sum = &s.trained_summary;
        let scatter = |title: String,
                       x_label: String,
                       y_label: String,
                       points: Vec<(f64, f64)>,
                       range,
                       diagonal| {
            Panel::Scatter(ScatterPlot {
                title,
                x_label,
                y_label,
                range: Some(range),
                diagonal,
                series: vec![ScatterSeries {
                    label: String::new(),
                    points,
                    color,
                }],
            })
        };
        panels.push(scatter(
            format!(
                "A  {}: |d| <= 1 px at t and t-1: {:.1} %",
                s.scale,
                100.0 * sum.share_disparity_both_within_1px
            ),
            format!("disparity at t ({unit})"),
            "disparity at t-1 (px)".into(),
            t.iter()
                .map(|a| (a.disparity_t_px, a.disparity_prev_px))
                .collect(),
            ((-d, d), (-d, d)),
            true,
        ));
        let rho = sum
            .velocity_correlation
            .map_or_else(|| "undefined".to_owned(), |r| format!("{r:.3}"));
        panels.push(scatter(
            format!("B  {}: left vs right velocity, ρ = {rho}", s.scale),
            format!(
                "left eye speed (px/iteration; {:.0} % outside)",
                outside(&vel, 0.0, v)
            ),
            "right eye speed (px/iteration)".into(),
            t.iter()
                .map(|a| (a.velocity_left_px, a.velocity_right_px))
                .collect(),
            ((0.0, v), (0.0, v)),
            true,
        ));
        panels.push(scatter(
            format!("C  {}: velocity vs disparity", s.scale),
            "mean disparity of t and t-1 (px)".into(),
            "mean speed of both eyes (px/iteration)".into(),
            t.iter()
                .map(|a| (a.mean_disparity_px(), a.mean_velocity_px()))
                .collect(),
            ((-d, d), (0.0, v)),
            false,
        ));
    }
    let rows = scales.len().max(1);
    Figure {
        width: 1750,
        height: 560 * rows as u32,
        rows,
        columns: 3,
        title: "Disparity and velocity preferences of the trained atoms".into(),
        panels,
    }
}

/// The rearing measures of every scale, at initialisation and trained.
///
/// # Errors
/// [`FigureError::Analysis`] for a scale without atoms.
pub fn rearing_summaries(
    scales: &[ScaleTuning],
    params: &RearingValidParams,
) -> Result<Vec<[RearingSummary; 2]>> {
    scales
        .iter()
        .map(|s| {
            Ok([
                rearing_summary(&s.initial, params)?,
                rearing_summary(&s.trained, params)?,
            ])
        })
        .collect()
}

/// The left eye's orientations (deg) that [`aec_analysis::left_orientation_histogram`] counts,
/// moved into its range (`[-7.5, 172.5)`: the first bin is centred on 0 deg).
fn left_orientations(tunings: &[AtomTuning], max_unexplained: f64) -> Vec<f64> {
    let half = 90.0 / LEFT_ORIENTATION_BINS as f64;
    tunings
        .iter()
        .filter(|t| t.binocularity_t.unexplained[0] <= max_unexplained)
        .map(|t| {
            let d = t.orientation_left_deg;
            if d >= 180.0 - half { d - 180.0 } else { d }
        })
        .collect()
}

/// The binocularity indices `values` placed at the centres of equally wide bins over `[-1, 1]`,
/// one per bin of `edges` (the paper draws its 7 unequal bins as equal bars).
fn equal_width_positions(values: impl Iterator<Item = f64>, edges: &[f64]) -> Vec<f64> {
    let bins = edges.len().saturating_sub(1).max(1);
    values
        .map(|v| {
            let i = edges[1..bins].partition_point(|&e| e <= v);
            -1.0 + (i as f64 + 0.5) * 2.0 / bins as f64
        })
        .collect()
}

/// The binocularity histograms of the trained atoms (Klimmasch et al. 2021): eq. 11 (fits of
/// the sub-fields at t, the atoms both fits of which explain their frame) and its fit-free form
/// (every atom), one colour per scale, in percent of the scale's counted atoms. The bins are
/// drawn equally wide, as in the paper; the x label gives their edges.
pub fn figure_binocularity(scales: &[ScaleTuning], params: &RearingValidParams) -> Figure {
    let p = params.get();
    let edges = &p.binocularity_edges;
    let edge_text = edges
        .iter()
        .map(|e| format!("{e}"))
        .collect::<Vec<_>>()
        .join(", ");
    let x_label = "binocularity (-1: left eye only, 0: both, +1: right eye only)".to_owned();
    let series = |fits: bool| -> (Vec<HistogramSeries>, Vec<String>) {
        let mut counted = Vec::new();
        let series = scales
            .iter()
            .enumerate()
            .map(|(k, s)| {
                let values: Vec<f64> = s
                    .trained
                    .iter()
                    .map(|t| &t.binocularity_t)
                    .filter(|b| !fits || b.fitted(p.max_unexplained))
                    .filter_map(|b| if fits { b.index } else { b.norm_index })
                    .collect();
                counted.push(format!(
                    "{} {} of {}",
                    s.scale,
                    values.len(),
                    s.trained.len()
                ));
                HistogramSeries {
                    label: s.scale.clone(),
                    values: equal_width_positions(values.into_iter(), edges),
                    color: Some(PALETTE[k % PALETTE.len()]),
                }
            })
            .collect();
        (series, counted)
    };
    let (fits, fits_counted) = series(true);
    let (norms, _) = series(false);
    let bins = edges.len() - 1;
    let panel = |title: String, series| {
        Panel::Histogram(HistogramPlot {
            title,
            x_label: x_label.clone(),
            y_label: "atoms counted (%)".into(),
            low: -1.0,
            high: 1.0,
            bins,
            percent: true,
            series,
        })
    };
    let panels = vec![
        panel(
            format!(
                "A  eq. 11, dominant eye's fit (counted: {})",
                fits_counted.join(", ")
            ),
            fits,
        ),
        panel(
            "B  fit-free (|s_R| - |s_L|) / (|s_R| + |s_L|), every atom".into(),
            norms,
        ),
    ];
    row_figure(
        panels,
        800,
        540,
        format!(
            "Binocularity of the trained atoms at t (Klimmasch et al. 2021; eq. 11 counts fits \
             leaving <= {} of the frame's energy; bins drawn equal, edges {edge_text})",
            p.max_unexplained
        ),
    )
}

/// The orientations of the left eye's fits at t, both scales pooled, in 15-deg bins centred on 0
/// (vertical stripes), 15, ..., 165 deg (Klimmasch et al. 2021), trained and at initialisation,
/// in percent of the counted fits (those leaving at most `max_unexplained` of the frame's
/// energy).
pub fn figure_orientation_left(scales: &[ScaleTuning], params: &RearingValidParams) -> Figure {
    let max = params.get().max_unexplained;
    let pooled = |pick: fn(&ScaleTuning) -> &Vec<AtomTuning>| -> Vec<f64> {
        scales
            .iter()
            .flat_map(|s| left_orientations(pick(s), max))
            .collect()
    };
    let (trained, initial) = (pooled(|s| &s.trained), pooled(|s| &s.initial));
    let atoms: usize = scales.iter().map(|s| s.trained.len()).sum();
    let half = 90.0 / LEFT_ORIENTATION_BINS as f64;
    let panel = Panel::Histogram(HistogramPlot {
        title: format!(
            "Left eye, both scales pooled (counted: trained {} of {atoms}, initial {} of {atoms})",
            trained.len(),
            initial.len()
        ),
        x_label: "orientation (deg; bins centred on 0 = vertical stripes, 15, ..., 165)".into(),
        y_label: "fits counted (%)".into(),
        low: -half,
        high: 180.0 - half,
        bins: LEFT_ORIENTATION_BINS,
        percent: true,
        series: vec![
            HistogramSeries {
                label: "trained".into(),
                values: trained,
                color: Some(PALETTE[0]),
            },
            HistogramSeries {
                label: "initial".into(),
                values: initial,
                color: Some(PALETTE[1]),
            },
        ],
    });
    row_figure(
        vec![panel],
        1000,
        540,
        "Orientation of the left eye's fits (Klimmasch et al. 2021)".into(),
    )
}

fn summary_row(out: &mut String, scale: &str, stage: &str, s: &TuningSummary) {
    let rho = s
        .velocity_correlation
        .map_or_else(String::new, |r| r.to_string());
    let _ = writeln!(
        out,
        "{scale},{stage},{},{},{},{rho},{},{},{},{}",
        s.atoms,
        s.residual_mean,
        s.residual_sd,
        s.share_disparity_t_within_1px,
        s.share_disparity_both_within_1px,
        s.share_vertical,
        s.share_horizontal
    );
}

fn atoms_csv(tunings: &[AtomTuning]) -> String {
    let mut out = String::from(
        "atom,orientation_deg,disparity_t_px,disparity_prev_px,velocity_left_px,velocity_right_px,residual_left_t,residual_right_t,residual_left_prev,residual_right_prev,orientation_left_deg,binocularity_t,norm_binocularity_t,unexplained_left_t,unexplained_right_t,binocularity_prev,norm_binocularity_prev,unexplained_left_prev,unexplained_right_prev\n",
    );
    let opt = |v: Option<f64>| v.map_or_else(String::new, |v| v.to_string());
    for (i, t) in tunings.iter().enumerate() {
        let (b, p) = (&t.binocularity_t, &t.binocularity_prev);
        let _ = writeln!(
            out,
            "{i},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            t.orientation_deg,
            t.disparity_t_px,
            t.disparity_prev_px,
            t.velocity_left_px,
            t.velocity_right_px,
            t.residuals[0],
            t.residuals[1],
            t.residuals[2],
            t.residuals[3],
            t.orientation_left_deg,
            opt(b.index),
            opt(b.norm_index),
            b.unexplained[0],
            b.unexplained[1],
            opt(p.index),
            opt(p.norm_index),
            p.unexplained[0],
            p.unexplained[1]
        );
    }
    out
}

/// Writes `tuning.json`, `tuning.csv` and `atoms_<scale>_<stage>.csv` into `out`; `tuning.json`
/// also holds the rearing measures of every scale (binned as `rearing` says) and the left eye's
/// orientations of both scales pooled.
///
/// # Errors
/// [`FigureError::Io`]; [`FigureError::Analysis`] for a scale without atoms.
pub fn write_tuning(
    scales: &[ScaleTuning],
    run: &TrainedRun,
    rearing: &RearingValidParams,
    out: &Path,
) -> Result<Vec<PathBuf>> {
    let measures = rearing_summaries(scales, rearing)?;
    let pooled = |stage: usize| -> Vec<usize> {
        let mut counts = vec![0; LEFT_ORIENTATION_BINS];
        for m in &measures {
            for (c, n) in counts.iter_mut().zip(&m[stage].orientation_left.counts) {
                *c += n;
            }
        }
        counts
    };
    let mut files = Vec::new();
    let mut csv = String::from(
        "scale,stage,atoms,residual_mean,residual_sd,velocity_correlation,share_disparity_t_within_1px,share_disparity_both_within_1px,share_vertical,share_horizontal\n",
    );
    for s in scales {
        summary_row(&mut csv, &s.scale, "initial", &s.initial_summary);
        summary_row(&mut csv, &s.scale, "trained", &s.trained_summary);
        for (stage, t) in [("initial", &s.initial), ("trained", &s.trained)] {
            let path = out.join(format!("atoms_{}_{stage}.csv", s.scale));
            write_file(&path, &atoms_csv(t))?;
            files.push(path);
        }
    }
    let path = out.join("tuning.csv");
    write_file(&path, &csv)?;
    files.push(path);
    let json = serde_json::json!({
        "run": run.name,
        "iteration": run.state.iteration,
        "scales": scales.iter().zip(&measures).map(|(s, [initial, trained])| serde_json::json!({
            "scale": s.scale,
            "deg_per_px": s.deg_per_px,
            "initial": s.initial_summary,
            "trained": s.trained_summary,
            "rearing": {"initial": initial, "trained": trained},
        })).collect::<Vec<_>>(),
        "orientation_left_pooled": {
            "bin_centres_deg": (0..LEFT_ORIENTATION_BINS).map(|i| 15.0 * i as f64).collect::<Vec<_>>(),
            "initial": pooled(0),
            "trained": pooled(1),
        },
        "rearing_params": rearing.get(),
        "paper": {
            "residual_mean": {"initial": 0.003, "coarse": 0.038, "fine": 0.011, "white_noise": 0.188},
            "velocity_correlation": {"coarse": 0.215, "fine": 0.289},
            "share_disparity_within_1px": {"coarse": 0.455, "fine": 0.40},
            "share_vertical": 0.42,
            "share_horizontal": 0.22,
        },
    });
    let path = out.join("tuning.json");
    write_json(&path, &json)?;
    files.push(path);
    Ok(files)
}

fn save(path: PathBuf, figure: &Figure, files: &mut Vec<PathBuf>) -> Result<()> {
    save_png(&path, figure).map_err(plot_err(&path))?;
    files.push(path);
    Ok(())
}

/// Draws every figure of one run (and its numbers) into `out` (created if needed); `control` is
/// the random-policy run of Figure 3A. Returns the files written.
///
/// Of an evaluation directory ([`RunResults::evaluation`]) the training curves (Figures 3A, 5A,
/// the entropy) are replaced by `comparison.png`/`comparison.csv` of its `tests.csv`; the
/// dictionary figures are those of the source run's checkpoint ([`TrainedRun::open`] checked
/// it is the model tested), the probes are drawn in the evaluation's world.
///
/// # Errors
/// [`FigureError`], naming the file or the run at fault.
pub fn draw_run_figures(
    run: &TrainedRun,
    control: Option<&TrainedRun>,
    out: &Path,
    opts: &FigureOptions,
    progress: &mut dyn FnMut(FigureProgress),
) -> Result<Vec<PathBuf>> {
    fs::create_dir_all(out).map_err(|source| FigureError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    let initial = initial_model(run)?;

    if run.evaluation.is_some() {
        // An evaluation has no training of its own: its test errors are one test point.
        progress(FigureProgress::Stage("test errors (comparison.png)"));
        files.extend(draw_comparison(
            &each_run(std::slice::from_ref(&run.results)),
            out,
        )?);
    } else {
        progress(FigureProgress::Stage("training curves (Figures 3A, 5A)"));
        save(
            out.join("figure3a.png"),
            &figure_3a(run, control)?,
            &mut files,
        )?;
        save(out.join("figure5a.png"), &figure_5a(run)?, &mut files)?;
        if let Some(figure) = policy_entropy(run) {
            save(out.join("entropy.png"), &figure, &mut files)?;
        }
    }
    save(
        out.join("figure3b.png"),
        &figure_3b(run, &initial),
        &mut files,
    )?;

    progress(FigureProgress::Stage("textures"));
    let textures = TextureSet::load(&run.config)?;
    let world = ProbeWorld {
        config: &run.config,
        textures: &textures.test,
        background: &textures.background,
    };

    progress(FigureProgress::Stage("reconstructions (Figure 4)"));
    let rec = reconstructions(
        world,
        &initial,
        &run.state.model,
        opts.reconstruction_texture,
        None,
    )?;
    save(
        out.join("figure4.png"),
        &figure_4(&rec, &run.config, run.state.iteration),
        &mut files,
    )?;

    progress(FigureProgress::Stage("policy probes (Figure 6)"));
    let probes = probe_policy(world, &run.state.model, &opts.probe)?;
    save(
        out.join("figure6.png"),
        &figure_6(&probes, &run.name)?,
        &mut files,
    )?;
    let path = out.join("probes.json");
    write_json(&path, &probes)?;
    files.push(path);
    if run.config.config().agent.joints.contains(&Joint::Vergence) {
        let errors = &opts.probe.vergence_errors;
        let trained = reward_landscape(world, &run.state.model, errors, opts.probe.textures)?;
        let at_start = reward_landscape(world, &initial, errors, opts.probe.textures)?;
        save(
            out.join("reward_landscape.png"),
            &figure_reward_landscape(&trained, &at_start, &run.name),
            &mut files,
        )?;
        let path = out.join("reward_landscape.json");
        let both: std::collections::BTreeMap<_, _> =
            [("trained", &trained), ("initial", &at_start)].into();
        write_json(&path, &both)?;
        files.push(path);
    }

    progress(FigureProgress::Stage("trajectories (Figure 7)"));
    let paths = trajectories(world, &run.state.model, &opts.trajectory)?;
    save(
        out.join("figure7.png"),
        &figure_7(&paths, opts.trajectory.segment, &run.name)?,
        &mut files,
    )?;
    let path = out.join("trajectories.json");
    write_json(&path, &paths)?;
    files.push(path);

    progress(FigureProgress::Stage("Gabor fits (Figures 9, 10)"));
    let scales = tune_scales(run, &initial, &opts.fit, progress)?;
    save(
        out.join("figure9.png"),
        &figure_9(&scales, &run.config),
        &mut files,
    )?;
    save(out.join("figure10.png"), &figure_10(&scales), &mut files)?;
    save(
        out.join("binocularity.png"),
        &figure_binocularity(&scales, &opts.rearing),
        &mut files,
    )?;
    save(
        out.join("orientation-left.png"),
        &figure_orientation_left(&scales, &opts.rearing),
        &mut files,
    )?;
    files.extend(write_tuning(&scales, run, &opts.rearing, out)?);

    let snapshots = crate::development::tune_snapshots(run, &opts.fit, progress)?;
    if snapshots.len() >= 2 {
        progress(FigureProgress::Stage("the dictionaries over training"));
        let groups = [crate::development::DevelopmentGroup {
            label: run.name.clone(),
            seeds: vec![snapshots],
        }];
        let readings = [
            (
                "development.png",
                crate::development::Reading::Independent,
                "independent fits",
            ),
            (
                "development-joint.png",
                crate::development::Reading::Joint,
                "joint fits",
            ),
        ];
        // Without the joint fits (`--no-joint-fits`) there is no joint figure to draw.
        let count = if opts.fit.get().joint { 2 } else { 1 };
        for (file, reading, what) in readings.into_iter().take(count) {
            save(
                out.join(file),
                &crate::development::figure_development(
                    &groups,
                    reading,
                    format!("The dictionaries of {} over training, {what}", run.name),
                ),
                &mut files,
            )?;
        }
        let path = out.join("tuning-training.csv");
        write_file(&path, &crate::development::development_csv(&groups))?;
        files.push(path);
    }
    Ok(files)
}

/// A one-line description of a run's configuration for the comparison table.
fn describe(config: &ValidConfig) -> String {
    let scales: Vec<String> = config
        .config()
        .scales
        .iter()
        .map(|s| format!("{} K={}", s.name, s.atoms))
        .collect();
    let actions: Vec<String> = config
        .config()
        .agent
        .joints
        .iter()
        .map(|&j| format!("{} {}", j.name(), config.config().actions.of(j).len()))
        .collect();
    format!(
        "{}; actions: {}; policy {:?}",
        scales.join(" + "),
        actions.join(", "),
        config.config().agent.policy
    )
}

/// Runs drawn as one box of a comparison: one run, or the seeds of one configuration.
#[derive(Debug, Clone)]
pub struct RunGroup<'a> {
    /// The box's label.
    pub label: String,
    /// The runs whose test trials are pooled.
    pub runs: Vec<&'a RunResults>,
}

/// The joints, in the order of [`Joint::ALL`], that some run of `groups` moves
/// (`agent.joints`). The error of a joint no run moves is the stimulus's own motion (or zero,
/// for static stimuli) and says nothing about the agents, so figures and tables leave it out.
#[must_use]
pub fn moved_joints(groups: &[RunGroup<'_>]) -> Vec<Joint> {
    let moved: Vec<Joint> = Joint::ALL
        .into_iter()
        .filter(|j| {
            groups
                .iter()
                .flat_map(|g| &g.runs)
                .any(|r| r.config.config().agent.joints.contains(j))
        })
        .collect();
    if moved.is_empty() {
        Joint::ALL.to_vec()
    } else {
        moved
    }
}

/// One group per run, labelled by the run's name.
#[must_use]
pub fn each_run(runs: &[RunResults]) -> Vec<RunGroup<'_>> {
    runs.iter()
        .map(|r| RunGroup {
            label: r.name.clone(),
            runs: vec![r],
        })
        .collect()
}

/// Pools the runs that share their resolved configuration, i.e. differ only in the seed, as the
/// paper pools its seeds in Figures 5B and 8; groups keep the order of their first run, labelled
/// by its name and the number of seeds (`cas-s1 (3 seeds)`).
///
/// # Errors
/// [`FigureError::NoData`] when two runs of a group have the same seed (the same experiment
/// twice would count its trials twice).
pub fn pool_by_config(runs: &[RunResults]) -> Result<Vec<RunGroup<'_>>> {
    let mut groups: Vec<RunGroup<'_>> = Vec::new();
    for run in runs {
        match groups.iter_mut().find(|g| g.runs[0].config == run.config) {
            Some(group) => {
                if let Some(twin) = group.runs.iter().find(|r| r.seed == run.seed) {
                    return Err(FigureError::NoData {
                        run: run.name.clone(),
                        what: format!(
                            "same configuration and seed ({}) as run {}: pooling it would \
                             count the same trials twice",
                            run.seed, twin.name
                        ),
                    });
                }
                group.runs.push(run);
            }
            None => groups.push(RunGroup {
                label: String::new(),
                runs: vec![run],
            }),
        }
    }
    for group in &mut groups {
        group.label = match group.runs.len() {
            1 => group.runs[0].name.clone(),
            n => format!("{} ({n} seeds)", group.runs[0].name),
        };
    }
    Ok(groups)
}

/// The last test point of every run of `group` (the same for all of them) and the pooled rows.
fn final_rows(group: &RunGroup<'_>) -> Result<(u64, Vec<TestRow>)> {
    let mut last = None;
    let mut rows = Vec::new();
    for run in &group.runs {
        let Some(&it) = run.tests.iterations().last() else {
            return Err(FigureError::NoData {
                run: run.name.clone(),
                what: "tests.csv has no test point".into(),
            });
        };
        match last {
            Some(first) if first != it => {
                return Err(FigureError::NoData {
                    run: run.name.clone(),
                    what: format!(
                        "last test point at iteration {it}, the other runs of {} at {first}",
                        group.label
                    ),
                });
            }
            _ => last = Some(it),
        }
        rows.extend(run.tests.at(it));
    }
    let Some(it) = last else {
        return Err(FigureError::NoData {
            run: group.label.clone(),
            what: "no run to compare".into(),
        });
    };
    Ok((it, rows))
}

/// One box of a comparison: a group's errors of one joint at its last test point.
#[derive(Debug, Clone, PartialEq)]
pub struct ComparisonRow {
    /// Index of the group.
    pub group: usize,
    /// The joint.
    pub joint: Joint,
    /// The last test point's iteration.
    pub iteration: u64,
    /// Trials pooled.
    pub trials: usize,
    /// Median and quartiles of the absolute errors (the unit of [`error_unit`]).
    pub quartiles: Quartiles,
    /// Student's t-test and Cohen's d against the first group (none for the first group itself
    /// or for degenerate samples, e.g. all errors zero).
    pub against_first: Option<(stats::TTest, f64)>,
}

/// The unit of a joint's error in comparisons and Figure 5.
pub fn error_unit(joint: Joint) -> &'static str {
    match joint {
        Joint::Vergence => "deg",
        Joint::Pan | Joint::Tilt => "deg/s",
    }
}

/// Per joint (in the order of [`Joint::ALL`]) and group, the absolute errors at the last test
/// point, the trials of a group's runs pooled, with the t-test and Cohen's d against the first
/// group: the numbers of Figures 5B and 8.
///
/// # Errors
/// [`FigureError::NoData`] for no groups, an empty group, a run without tests or runs of one
/// group whose last test points differ; [`FigureError::Stats`] for an empty sample.
pub fn compare_groups(groups: &[RunGroup<'_>]) -> Result<Vec<ComparisonRow>> {
    if groups.is_empty() {
        return Err(FigureError::NoData {
            run: String::new(),
            what: "no run to compare".into(),
        });
    }
    let finals: Vec<(u64, Vec<TestRow>)> = groups.iter().map(final_rows).collect::<Result<_>>()?;
    let mut rows = Vec::new();
    for joint in Joint::ALL {
        let samples: Vec<Vec<f64>> = groups
            .iter()
            .zip(&finals)
            .map(|(g, (_, rows))| {
                joint_errors(rows, joint, g.runs[0].config.config().world.rig.iteration_s)
            })
            .collect();
        for (i, ((it, _), x)) in finals.iter().zip(&samples).enumerate() {
            let against_first = (i > 0)
                .then(|| {
                    let t = stats::student_t_test(x, &samples[0]).ok()?;
                    let d = stats::cohens_d(x, &samples[0]).ok()?;
                    Some((t, d))
                })
                .flatten();
            rows.push(ComparisonRow {
                group: i,
                joint,
                iteration: *it,
                trials: x.len(),
                quartiles: summary::quartiles(x)?,
                against_first,
            });
        }
    }
    Ok(rows)
}

/// Figures 5B and 8 from groups of runs: per joint, the median and IQR of the absolute errors at
/// the last test point, the trials of a group's runs pooled ([`compare_groups`]); writes
/// `comparison.png` and `comparison.csv` (with Student's t-test and Cohen's d of every group
/// against the first) into `out`.
///
/// # Errors
/// As [`compare_groups`], and [`FigureError::Io`] / [`FigureError::Plot`] for the files.
pub fn draw_comparison(groups: &[RunGroup<'_>], out: &Path) -> Result<Vec<PathBuf>> {
    let rows = compare_groups(groups)?;
    fs::create_dir_all(out).map_err(|source| FigureError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut csv = String::from(
        "group,runs,seeds,config,iteration,joint,unit,trials,median,q1,q3,t_vs_first,df,p_vs_first,cohens_d_vs_first\n",
    );
    let mut panels = Vec::new();
    let joints = moved_joints(groups);
    for &joint in &joints {
        let mut boxes = Vec::new();
        for row in rows.iter().filter(|r| r.joint == joint) {
            let group = &groups[row.group];
            let q = row.quartiles;
            let test = row.against_first.map_or_else(
                || ",,,".to_owned(),
                |(t, d)| format!("{},{},{:e},{d}", t.statistic, t.df, t.p_value),
            );
            let names: Vec<&str> = group.runs.iter().map(|r| r.name.as_str()).collect();
            let seeds: Vec<String> = group.runs.iter().map(|r| r.seed.to_string()).collect();
            let _ = writeln!(
                csv,
                "\"{}\",\"{}\",{},\"{}\",{},{},{},{},{},{},{},{test}",
                group.label,
                names.join(" "),
                seeds.join(" "),
                describe(&group.runs[0].config),
                row.iteration,
                joint.name(),
                error_unit(joint),
                row.trials,
                q.median,
                q.q1,
                q.q3
            );
            boxes.push(CategoryBox {
                label: group.label.clone(),
                q1: q.q1,
                median: q.median,
                q3: q.q3,
                color: None,
            });
        }
        panels.push(Panel::Categories(CategoryPlot {
            title: format!("{} error", joint_label(joint)),
            y_label: format!("|{} error| ({})", joint.name(), error_unit(joint)),
            boxes,
        }));
    }
    let mut files = Vec::new();
    let width = (560 + 40 * groups.len() as u32).min(1000) * joints.len() as u32;
    save(
        out.join("comparison.png"),
        &Figure {
            width,
            height: 560,
            rows: 1,
            columns: joints.len(),
            title: format!(
                "Final test errors (median, IQR box); t-test and Cohen's d vs {} in comparison.csv",
                groups[0].label
            ),
            panels,
        },
        &mut files,
    )?;
    let path = out.join("comparison.csv");
    write_file(&path, &csv)?;
    files.push(path);
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deg_per_px_matches_the_papers_values() {
        let c = aec_experiment::ExperimentConfig::default()
            .check()
            .expect("valid");
        assert!((deg_per_px(&c, 2) - 1.125).abs() < 1e-12);
        assert!((deg_per_px(&c, 0) - 0.28125).abs() < 1e-12);
        // 7 x 7 coarse and 15 x 15 fine patches (section 2.3).
        assert_eq!((patch_count(&c, 0), patch_count(&c, 1)), (49.0, 225.0));
    }

    #[test]
    fn nice_limits_round_up_to_one_two_five_steps() {
        let v: Vec<f64> = (0..100).map(|i| i as f64 * 0.031).collect();
        // The 95th percentile is 2.9337: the next step is 5.
        assert_eq!(nice_limit(&v, 0.95, 0.5), 5.0);
        assert_eq!(nice_limit(&[0.01, f64::INFINITY], 0.95, 0.5), 0.5);
        assert_eq!(nice_limit(&[-12.0, 3.0], 1.0, 0.5), 20.0);
    }

    #[test]
    fn spread_picks_distinct_atoms() {
        assert_eq!(spread(600, 6), vec![0, 100, 200, 300, 400, 500]);
        assert_eq!(spread(4, 6), vec![0, 1, 2, 3]);
    }
}
