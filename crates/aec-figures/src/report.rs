//! The report of a study (`aec study report DIR`): per section (one study file) the pooled test
//! errors over training (Figure 5A) and the final errors per condition with Student's t-test and
//! Cohen's d against the first condition (Figures 5B, 8); for every trained condition the
//! reconstruction error at the end of training (Figure 3A) and the section 3.1 numbers of its
//! dictionaries (mean +- SD over seeds, Brown-Forsythe of the disparity distributions against the
//! first trained condition), each next to the paper's value where the paper gives one; the
//! measures of the rearing study (Klimmasch et al. 2021: binocularity per scale, the left eye's
//! orientations) from the same fits; and the section 3.1 numbers over training, from the
//! members' dictionary snapshots.
//!
//! Built from [`compare_groups`], [`figure_5a_groups`], [`figure_3a`], [`tune_scales`] and
//! [`crate::development`]: the report draws nothing of its own. Members that have not finished are left out and counted.

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use aec_analysis::stats;
use aec_analysis::{
    BinocularityHistogram, GaborFitValidParams, JointSummary, LEFT_ORIENTATION_BINS,
    RearingSummary, RearingValidParams, TuningSummary,
};
use aec_experiment::config::{Joint, PolicyKind};
use aec_experiment::run_data::{RunResults, TrainedRun};
use aec_experiment::study::{Member, MemberState, Study};

use crate::development::{
    DevelopmentGroup, Reading, development_csv, figure_development, paper_tuning, tune_snapshots,
};
use crate::error::{FigureError, Result};
use crate::paper::{
    RunGroup, ScaleTuning, compare_groups, error_unit, figure_3a, figure_5a_groups, moved_joints,
    tune_scales,
};
use crate::plot::save_png;
use crate::progress::FigureProgress;

/// What the report computes.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// The Gabor fits of the dictionaries.
    pub fit: GaborFitValidParams,
    /// Bins and fit threshold of the rearing measures (binocularity, left-eye orientation).
    pub rearing: RearingValidParams,
    /// Markdown written by hand (the reading of the results), placed after the report's
    /// opening paragraphs, so that a regenerated report keeps it.
    pub preamble: Option<String>,
}

/// Progress of [`write_study_report`].
#[derive(Debug, Clone)]
pub enum ReportProgress {
    /// Reading the members.
    Reading,
    /// Fitting the dictionaries of a member.
    Fitting {
        /// The member.
        member: String,
        /// Atoms fitted of the member.
        done: usize,
        /// Atoms of the member.
        total: usize,
    },
    /// Drawing a section.
    Section(String),
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> FigureError + '_ {
    move |source| FigureError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The tunings of a finished trained member, from `figures/tuning-scales.json` when it holds
/// the fits of the same checkpoint with the same fit options, else fitted (and cached).
fn member_tuning(
    run: &TrainedRun,
    fit: &GaborFitValidParams,
    progress: &mut dyn FnMut(FigureProgress),
) -> Result<Vec<ScaleTuning>> {
    let cache = run.dir.figures().join("tuning-scales.json");
    // "start": the initial fits are those of the dictionaries the run started with
    // (`initial_model`), which a cache written before it did not know for a continued run.
    let key = format!("{}:{:?}:start", run.state.iteration, fit);
    if let Ok(text) = fs::read_to_string(&cache)
        && let Ok((stored, scales)) = serde_json::from_str::<(String, Vec<ScaleTuning>)>(&text)
        && stored == key
    {
        return Ok(scales);
    }
    let initial = crate::paper::initial_model(run)?;
    let scales = tune_scales(run, &initial, fit, progress)?;
    fs::create_dir_all(run.dir.figures()).map_err(io_err(&cache))?;
    let text = serde_json::to_string(&(key, &scales)).map_err(|e| FigureError::NoData {
        run: run.name.clone(),
        what: format!("tuning cache: {e}"),
    })?;
    fs::write(&cache, text).map_err(io_err(&cache))?;
    Ok(scales)
}

/// A condition's finished members, read back.
struct ConditionRuns {
    name: String,
    label: String,
    finished: Vec<RunResults>,
    members: usize,
}

fn pm(values: &[f64], digits: usize) -> String {
    match (stats::mean(values), stats::std_dev(values)) {
        (Ok(m), Ok(sd)) => format!("{m:.digits$} ± {sd:.digits$}"),
        (Ok(m), Err(_)) => format!("{m:.digits$}"),
        _ => "-".to_owned(),
    }
}

/// "mean ± SD" of `f` over `items` (in percent, with a `%`, if `percent`).
fn cell<T>(items: &[T], f: impl Fn(&T) -> Option<f64>, percent: bool, digits: usize) -> String {
    let v: Vec<f64> = items
        .iter()
        .filter_map(f)
        .map(|x| if percent { 100.0 * x } else { x })
        .collect();
    let text = pm(&v, digits);
    if percent { format!("{text} %") } else { text }
}

fn p_value(p: f64) -> String {
    if p < 1e-300 {
        "< 1e-300".to_owned()
    } else if p < 1e-3 {
        format!("{p:.1e}")
    } else {
        format!("{p:.3}")
    }
}

/// Writes the report of the study in `root` as `out/<file>` with its images in
/// `out/<file stem>/<section>/`; returns the files written.
///
/// # Errors
/// [`FigureError`], naming the run or the file at fault.
pub fn write_study_report(
    root: &Path,
    study: &Study,
    out: &Path,
    file: &str,
    opts: &ReportOptions,
    progress: &mut dyn FnMut(ReportProgress),
) -> Result<Vec<PathBuf>> {
    progress(ReportProgress::Reading);
    let images = Path::new(file).file_stem().map_or_else(
        || "report".to_owned(),
        |s| s.to_string_lossy().to_lowercase(),
    );
    let image_dir = out.join(&images);
    fs::create_dir_all(&image_dir).map_err(io_err(&image_dir))?;
    let mut files = Vec::new();
    // One reading of the members' states for the whole report (members may finish meanwhile).
    // A finished member whose files cannot be read (one deleted or edited) is left out and
    // named, rather than ending the report.
    let mut unreadable: Vec<String> = Vec::new();
    let done_ids: Vec<String> = study
        .members
        .iter()
        .filter(|m| study.status(root, m).state == MemberState::Finished)
        .filter(|m| {
            let read = if m.trains() {
                TrainedRun::open(&m.dir(root)).map(|_| ())
            } else {
                RunResults::open(&m.dir(root)).map(|_| ())
            };
            read.map_err(|e| unreadable.push(format!("{} ({e})", m.id())))
                .is_ok()
        })
        .map(Member::id)
        .collect();
    let finished = |m: &Member| done_ids.contains(&m.id());
    let mut md = String::new();
    let done = study.members.iter().filter(|m| finished(m)).count();
    let wall: f64 = study
        .members
        .iter()
        .filter(|m| finished(m))
        .filter_map(|m| member_wall_seconds(&m.dir(root)))
        .sum();
    let _ = writeln!(md, "# Study report: {}\n", study.name);
    let wall = if done == 0 {
        String::new()
    } else {
        // `+ 0.0`: an empty sum of floats is -0.0.
        format!(
            " The members' wall times sum to {:.1} h (how many ran at a time is not recorded).",
            wall / 3600.0 + 0.0
        )
    };
    let _ = writeln!(
        md,
        "Generated by `aec study report {}` from {done} of {} members finished.{wall} Errors are \
         the median [IQR] of the absolute error at the last iteration of every test trial, the \
         trials of a condition's seeds pooled: vergence in deg, pan and tilt in deg/s (1 deg/s = \
         0.1 deg/iteration).\n",
        root.display(),
        study.members.len(),
    );
    let unfinished: Vec<String> = study
        .members
        .iter()
        .filter(|m| !finished(m))
        .map(Member::id)
        .collect();
    if !unfinished.is_empty() {
        let _ = writeln!(
            md,
            "**Not finished, left out ({}):** {}.\n",
            unfinished.len(),
            unfinished.join(", ")
        );
    }
    if !unreadable.is_empty() {
        let _ = writeln!(
            md,
            "**Finished but unreadable, left out ({}):** {}.\n",
            unreadable.len(),
            unreadable.join("; ")
        );
    }
    if let Some(preamble) = &opts.preamble {
        let _ = writeln!(md, "{}\n", preamble.trim_end());
    }
    for section in &study.sections {
        progress(ReportProgress::Section(section.study.clone()));
        let conditions: Vec<ConditionRuns> = section
            .conditions
            .iter()
            .map(|c| {
                let members = study.condition_members(&c.name);
                let finished = members
                    .iter()
                    .filter(|m| c.seeds.contains(&m.seed) && finished(m))
                    .map(|m| RunResults::open(&m.dir(root)))
                    .collect::<std::result::Result<Vec<_>, _>>()?;
                Ok(ConditionRuns {
                    name: c.name.clone(),
                    label: c.label.clone(),
                    finished,
                    members: c.seeds.len(),
                })
            })
            .collect::<Result<_>>()?;
        let _ = writeln!(md, "## {}\n", section.study);
        if let Some(d) = &section.description {
            let _ = writeln!(md, "{d}.\n");
        }
        if let Some(p) = &section.paper {
            let _ = writeln!(md, "*The paper:* {p}\n");
        }
        let groups: Vec<RunGroup<'_>> = conditions
            .iter()
            .filter(|c| !c.finished.is_empty())
            .map(|c| RunGroup {
                label: c.label.clone(),
                runs: c.finished.iter().collect(),
            })
            .collect();
        // Vergence first, then pan and tilt, of the joints some member moves.
        let mut joints = moved_joints(&groups);
        joints.sort_by_key(|j| *j != Joint::Vergence);
        let heads: Vec<String> = joints
            .iter()
            .map(|&j| format!(" {} ({}) |", j.name(), error_unit(j)))
            .collect();
        let _ = writeln!(
            md,
            "| condition | seeds finished | trials |{}\n| --- | --- | --- |{}",
            heads.concat(),
            " --- |".repeat(joints.len())
        );
        if groups.is_empty() {
            let _ = writeln!(md, "\nNo member of this section has finished.\n");
            continue;
        }
        let rows = compare_groups(&groups)?;
        let mut g = 0;
        for c in &conditions {
            if c.finished.is_empty() {
                let _ = writeln!(
                    md,
                    "| {} | 0 of {} | |{}",
                    c.label,
                    c.members,
                    " |".repeat(joints.len())
                );
                continue;
            }
            let cell = |joint: Joint| {
                rows.iter()
                    .find(|r| r.group == g && r.joint == joint)
                    .map_or_else(String::new, |r| {
                        let q = r.quartiles;
                        format!("{:.3} [{:.3}, {:.3}]", q.median, q.q1, q.q3)
                    })
            };
            let trials = rows.iter().find(|r| r.group == g).map_or(0, |r| r.trials);
            let seeds: Vec<String> = c.finished.iter().map(|r| r.seed.to_string()).collect();
            let cells: Vec<String> = joints.iter().map(|&j| format!(" {} |", cell(j))).collect();
            let _ = writeln!(
                md,
                "| {} | {} of {} ({}) | {trials} |{}",
                c.label,
                c.finished.len(),
                c.members,
                seeds.join(", "),
                cells.concat()
            );
            g += 1;
        }
        if groups.len() > 1 {
            let _ = writeln!(
                md,
                "\nAgainst {} (Student's t-test on the pooled trials: p, Cohen's d):\n\n| condition |{}\n| --- |{}",
                groups[0].label,
                joints
                    .iter()
                    .map(|j| format!(" {} |", j.name()))
                    .collect::<String>(),
                " --- |".repeat(joints.len())
            );
            for (i, group) in groups.iter().enumerate().skip(1) {
                let cell = |joint: Joint| {
                    rows.iter()
                        .find(|r| r.group == i && r.joint == joint)
                        .and_then(|r| r.against_first)
                        .map_or_else(
                            || "-".to_owned(),
                            |(t, d)| format!("p {}, d {d:+.3}", p_value(t.p_value)),
                        )
                };
                let cells: Vec<String> =
                    joints.iter().map(|&j| format!(" {} |", cell(j))).collect();
                let _ = writeln!(md, "| {} |{}", group.label, cells.concat());
            }
        }
        let dir = image_dir.join(&section.study);
        fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        let curves = dir.join("errors.png");
        let trained: Vec<RunGroup<'_>> = groups
            .iter()
            .filter(|g| g.runs.iter().all(|r| r.tests.iterations().len() > 1))
            .cloned()
            .collect();
        if !trained.is_empty() {
            let figure = figure_5a_groups(
                &trained,
                format!(
                    "{}: test errors over training (seeds pooled)",
                    section.study
                ),
            )?;
            save_png(&curves, &figure).map_err(|source| FigureError::Plot {
                path: curves.clone(),
                source,
            })?;
            let _ = writeln!(
                md,
                "\n![{}: test errors over training]({images}/{}/errors.png)",
                section.study, section.study
            );
            files.push(curves);
        }
        if groups.len() > 1 {
            let boxes = crate::paper::draw_comparison(&groups, &dir)?;
            let _ = writeln!(
                md,
                "\n![{}: final test errors]({images}/{}/comparison.png)",
                section.study, section.study
            );
            files.extend(boxes);
        }
        // Figure 3A of the first seed of the first condition against a random-policy
        // condition of the section.
        let random = conditions.iter().find(|c| {
            c.finished
                .first()
                .is_some_and(|r| r.config.config().agent.policy == PolicyKind::Random)
        });
        if let (Some(random), Some(first)) = (random, conditions.first())
            && let (Some(r), Some(f)) = (random.finished.first(), first.finished.first())
            && first.name != random.name
        {
            let run = TrainedRun::open(f.dir.root())?;
            let control = TrainedRun::open(r.dir.root())?;
            let figure = figure_3a(&run, Some(&control))?;
            let path = dir.join("reconstruction.png");
            save_png(&path, &figure).map_err(|source| FigureError::Plot {
                path: path.clone(),
                source,
            })?;
            let _ = writeln!(
                md,
                "\n![{}: reconstruction error, {} dashed]({images}/{}/reconstruction.png)",
                section.study, random.label, section.study
            );
            files.push(path);
        }
        md.push('\n');
    }
    sensory_part(root, study, &finished, opts, progress, &mut md)?;
    let images = ReportImages {
        dir: image_dir,
        link: images,
    };
    files.extend(development_part(
        root, study, &finished, opts, progress, &mut md, &images,
    )?);
    let path = out.join(file);
    fs::write(&path, md).map_err(io_err(&path))?;
    files.push(path);
    Ok(files)
}

/// The reconstruction error at the end of training and the section 3.1 numbers of every trained
/// condition.
fn sensory_part(
    root: &Path,
    study: &Study,
    finished: &dyn Fn(&Member) -> bool,
    opts: &ReportOptions,
    progress: &mut dyn FnMut(ReportProgress),
    md: &mut String,
) -> Result<()> {
    let mut tunings: Vec<(String, Vec<Vec<ScaleTuning>>)> = Vec::new();
    let mut reconstruction = String::new();
    for name in study.condition_names() {
        let members: Vec<&Member> = study
            .condition_members(&name)
            .into_iter()
            .filter(|m| m.trains() && finished(m))
            .collect();
        if members.is_empty() {
            continue;
        }
        let mut per_seed = Vec::new();
        let mut last_windows: Vec<Vec<f64>> = Vec::new();
        for m in &members {
            let run = TrainedRun::open(&m.dir(root))?;
            let id = m.id();
            per_seed.push(member_tuning(&run, &opts.fit, &mut |p| {
                if let FigureProgress::Fitting { done, total } = p {
                    progress(ReportProgress::Fitting {
                        member: id.clone(),
                        done,
                        total,
                    });
                }
            })?);
            let mut row = Vec::new();
            for (k, scale) in run.config.config().scales.iter().enumerate() {
                let column = run
                    .metrics
                    .column(&format!("reconstruction_{}", scale.name))
                    .unwrap_or_default();
                let patches = crate::paper::patch_count(&run.config, k);
                let tail = &column[column.len().saturating_sub(10)..];
                row.push(stats::mean(tail).map_or(f64::NAN, |m| m / patches));
            }
            last_windows.push(row);
        }
        let scales: Vec<String> = per_seed[0].iter().map(|s| s.scale.clone()).collect();
        let cells: Vec<String> = (0..scales.len())
            .map(|k| {
                let v: Vec<f64> = last_windows
                    .iter()
                    .filter_map(|r| r.get(k).copied())
                    .collect();
                format!("{}: {}", scales[k], pm(&v, 3))
            })
            .collect();
        let _ = writeln!(
            reconstruction,
            "| {name} | {} | {} |",
            members.len(),
            cells.join("; ")
        );
        tunings.push((name, per_seed));
    }
    if tunings.is_empty() {
        return Ok(());
    }
    let _ = writeln!(
        md,
        "## Reconstruction error at the end of training (Figure 3A)\n\nE_S / P (eq. 2, per \
         patch), the mean of the last 10 metrics windows, mean ± SD over seeds.\n\n| condition \
         | seeds | per scale |\n| --- | --- | --- |\n{reconstruction}"
    );
    let _ = writeln!(
        md,
        "## The dictionaries (section 3.1)\n\nGabor fits of the trained atoms (eqs. 3-6, 16-17), \
         mean ± SD over seeds of each seed's statistic. *t: 1 px*: share of atoms with \
         |disparity| <= 1 px at t; *t, t-1: 1 px*: at t and t-1 (the reading of the paper's \
         45.5 % / 40 %, docs/analysis.md); *rho*: correlation of the left and right velocity \
         preferences; *vertical / horizontal*: orientation within 11.25 deg.\n\n| condition | \
         scale | seeds | residual | t: 1 px | t, t-1: 1 px | rho | vertical | horizontal |\n| \
         --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    for scale in ["coarse", "fine"] {
        if let Some(p) = paper_tuning(scale) {
            let _ = writeln!(
                md,
                "| **paper** | {scale} | | {} | | {:.1} % | {} | ~{:.0} % | ~{:.0} % |",
                p[0],
                100.0 * p[1],
                p[2],
                100.0 * p[3],
                100.0 * p[4]
            );
        }
    }
    let _ = writeln!(
        md,
        "| **paper**, initial | both | | 0.003 ± 0.006 | | | | | |\n| **paper**, white-noise \
         initialisation | both | | 0.188 ± 0.022 | | | | | |"
    );
    for (name, per_seed) in &tunings {
        let stages: [(&str, SummaryOf); 2] = [
            ("initial", |s| &s.initial_summary),
            ("trained", |s| &s.trained_summary),
        ];
        for (k, scale) in per_seed[0].iter().enumerate() {
            for (stage, pick) in stages {
                let summaries: Vec<&TuningSummary> =
                    per_seed.iter().filter_map(|s| s.get(k)).map(pick).collect();
                let col = |f: fn(&TuningSummary) -> Option<f64>, percent: bool, digits| {
                    cell(&summaries, |s| f(s), percent, digits)
                };
                let label = if stage == "initial" {
                    format!("{name} (initial)")
                } else {
                    name.clone()
                };
                let _ = writeln!(
                    md,
                    "| {label} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    scale.scale,
                    summaries.len(),
                    col(|s| Some(s.residual_mean), false, 3),
                    col(|s| Some(s.share_disparity_t_within_1px), true, 1),
                    col(|s| Some(s.share_disparity_both_within_1px), true, 1),
                    col(|s| s.velocity_correlation, false, 2),
                    col(|s| Some(s.share_vertical), true, 1),
                    col(|s| Some(s.share_horizontal), true, 1),
                );
            }
        }
    }
    joint_table(&tunings, md);
    rearing_tables(&tunings, &opts.rearing, md)?;
    // Brown-Forsythe of the disparity preferences at t (deg, the seeds' atoms pooled) of every
    // trained condition against the first.
    let Some((first_name, first)) = tunings.first() else {
        return Ok(());
    };
    let disparities = |per_seed: &[Vec<ScaleTuning>], scale: &str| -> Vec<f64> {
        per_seed
            .iter()
            .flat_map(|s| s.iter().filter(|t| t.scale == scale))
            .flat_map(|t| t.trained.iter().map(|a| a.disparity_t_px * t.deg_per_px))
            .filter(|d| d.is_finite())
            .collect()
    };
    let _ = writeln!(
        md,
        "\nSpread of the preferred disparities at t (deg; the atoms of all seeds pooled) \
         against {first_name}, Brown-Forsythe test (the paper: slanted/tilted training widens \
         it, p = 1.39e-3 coarse, 2.81e-2 fine). The spread is the median absolute deviation \
         from the median, what the test compares; a few badly fitted atoms have disparities of \
         tens of degrees, which make the SD meaningless.\n\n| condition | scale | spread | \
         spread of {first_name} | F | p |\n| --- | --- | --- | --- | --- | --- |"
    );
    let spread = |x: &[f64]| -> f64 {
        let Ok(m) = stats::median(x) else {
            return f64::NAN;
        };
        let deviations: Vec<f64> = x.iter().map(|v| (v - m).abs()).collect();
        stats::median(&deviations).unwrap_or(f64::NAN)
    };
    for (name, per_seed) in tunings.iter().skip(1) {
        for scale in ["coarse", "fine"] {
            let a = disparities(per_seed, scale);
            let b = disparities(first, scale);
            if a.len() < 2 || b.len() < 2 {
                continue;
            }
            let Ok(test) = stats::brown_forsythe(&[&a, &b]) else {
                continue;
            };
            let _ = writeln!(
                md,
                "| {name} | {scale} | {:.3} | {:.3} | {:.2} | {} |",
                spread(&a),
                spread(&b),
                test.statistic,
                p_value(test.p_value)
            );
        }
    }
    md.push('\n');
    Ok(())
}

/// The section 3.1 numbers read from the joint fits, as the lab's analysis read them
/// (`aec_analysis::pair`): only atoms whose pairs one shape with two phases explains (at most
/// 20 % of their energy left), orientation bins of 15 deg.
fn joint_table(tunings: &[(String, Vec<Vec<ScaleTuning>>)], md: &mut String) {
    let any_joint = tunings
        .iter()
        .flat_map(|(_, seeds)| seeds.iter().flatten())
        .any(|s| s.trained_summary.joint.is_some());
    if !any_joint {
        // Fitted without the joint fits (`--no-joint-fits`): no table of nothing.
        return;
    }
    let _ = writeln!(
        md,
        "\nThe same dictionaries read as the lab's MATLAB analysis read them (docs/analysis.md, \
         *joint fits*): each pair of sub-fields fitted by one Gabor with a phase of its own per \
         sub-field, disparity and speed from the phase difference alone, and only the atoms \
         whose pair the joint model explains (at most 20 % of its energy unexplained) counted. \
         *binocular*: share of atoms whose (left, right) pair at t is explained; *motion*: \
         whose two (t, t-1) pairs are; vertical and horizontal within 7.5 deg.\n\n| condition \
         | scale | seeds | binocular | t: 1 px | t, t-1: 1 px | motion | rho | vertical | \
         horizontal |\n| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    );
    for (name, per_seed) in tunings {
        for (k, scale) in per_seed[0].iter().enumerate() {
            for initial in [true, false] {
                let joints: Vec<(usize, &JointSummary)> = per_seed
                    .iter()
                    .filter_map(|s| s.get(k))
                    .filter_map(|s| {
                        let summary = if initial {
                            &s.initial_summary
                        } else {
                            &s.trained_summary
                        };
                        summary.joint.as_ref().map(|j| (summary.atoms, j))
                    })
                    .collect();
                if joints.is_empty() {
                    continue;
                }
                let col = |f: fn(usize, &JointSummary) -> Option<f64>, percent: bool, digits| {
                    cell(&joints, |(n, j)| f(*n, j), percent, digits)
                };
                let label = if initial {
                    format!("{name} (initial)")
                } else {
                    name.clone()
                };
                let _ = writeln!(
                    md,
                    "| {label} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    scale.scale,
                    joints.len(),
                    col(|n, j| Some(j.atoms_binocular as f64 / n as f64), true, 1),
                    col(|_, j| Some(j.share_disparity_t_within_1px), true, 1),
                    col(|_, j| Some(j.share_disparity_both_within_1px), true, 1),
                    col(|n, j| Some(j.atoms_motion as f64 / n as f64), true, 1),
                    col(|_, j| j.velocity_correlation, false, 2),
                    col(|_, j| Some(j.share_vertical), true, 1),
                    col(|_, j| Some(j.share_horizontal), true, 1),
                );
            }
        }
    }
}

/// The rearing measures (Klimmasch et al. 2021) of every trained condition's trained atoms: the
/// binocularity histograms per scale (eq. 11 and the fit-free form, at t) and the left eye's
/// orientations with both scales pooled; mean ± SD over seeds of each seed's shares.
fn rearing_tables(
    tunings: &[(String, Vec<Vec<ScaleTuning>>)],
    params: &RearingValidParams,
    md: &mut String,
) -> Result<()> {
    let p = params.get();
    let bins: Vec<String> = p
        .binocularity_edges
        .windows(2)
        .map(|w| format!("{} to {}", w[0], w[1]))
        .collect();
    let _ = writeln!(
        md,
        "\n### Binocularity (Klimmasch et al. 2021)\n\nShare of the counted trained atoms per bin \
         of the binocularity index at t (-1: left eye only, 0: both, +1: right eye only), mean ± \
         SD over seeds (docs/analysis.md, *Binocularity*). *eq. 11*: the dominant eye's fit shown \
         to both eyes, counting the atoms both of whose fits leave at most {} of the frame's \
         energy unexplained (*counted*: their share of all atoms); *norms*: the fit-free form \
         from the sub-fields' norms, every atom. *The paper:* normal, vertical and horizontal \
         rearing mostly binocular (normal most, the coarse scale more than the fine one); \
         orthogonal rearing and strabismus monocular and symmetric; monocular deprivation (of the \
         right eye) biased to the left eye.\n\n| condition | scale | form | seeds | counted | {} |\n\
         | --- | --- | --- | --- | --- |{}",
        p.max_unexplained,
        bins.join(" | "),
        " --- |".repeat(bins.len())
    );
    type Form = (&'static str, fn(&RearingSummary) -> &BinocularityHistogram);
    let forms: [Form; 2] = [
        ("eq. 11", |r| &r.binocularity_t),
        ("norms", |r| &r.norm_binocularity_t),
    ];
    let mut all = Vec::with_capacity(tunings.len());
    for (name, per_seed) in tunings {
        let summaries = per_seed
            .iter()
            .map(|scales| {
                scales
                    .iter()
                    .map(|s| aec_analysis::rearing_summary(&s.trained, params))
                    .collect::<std::result::Result<Vec<_>, _>>()
            })
            .collect::<std::result::Result<Vec<_>, _>>()?;
        for (k, scale) in per_seed[0].iter().enumerate() {
            for (form, pick) in forms {
                let hs: Vec<&BinocularityHistogram> = summaries
                    .iter()
                    .filter_map(|s| s.get(k))
                    .map(pick)
                    .collect();
                let counted = cell(
                    &hs,
                    |h| {
                        let atoms = h.counted() + h.excluded + h.undefined;
                        (atoms > 0).then(|| h.counted() as f64 / atoms as f64)
                    },
                    true,
                    1,
                );
                let shares: Vec<String> = (0..bins.len())
                    .map(|i| cell(&hs, |h| h.shares.get(i).copied(), true, 1))
                    .collect();
                let _ = writeln!(
                    md,
                    "| {name} | {} | {form} | {} | {counted} | {} |",
                    scale.scale,
                    hs.len(),
                    shares.join(" | ")
                );
            }
        }
        all.push((name, summaries));
    }
    let centres: Vec<String> = (0..LEFT_ORIENTATION_BINS)
        .map(|i| format!("{} deg", 15 * i))
        .collect();
    let _ = writeln!(
        md,
        "\n### Orientation of the left eye's fits (Klimmasch et al. 2021)\n\nShare of the counted \
         fits per 15-deg bin (centred on 0 deg = vertical stripes, 15, ..., 165 deg), the left \
         eye's fits at t of both scales pooled, counting the fits that leave at most {} of their \
         frame's energy unexplained; mean ± SD over seeds. *The paper:* vertical and horizontal \
         over-represented after normal rearing; vertical rearing loses the horizontal peak (90 \
         deg), horizontal rearing the vertical one (0 deg); monocular deprivation and strabismus \
         leave the histogram about unchanged.\n\n| condition | seeds | counted | {} |\n| --- | \
         --- | --- |{}",
        p.max_unexplained,
        centres.join(" | "),
        " --- |".repeat(centres.len())
    );
    for (name, summaries) in &all {
        // Per seed: the counts of both scales added up.
        let pooled: Vec<(usize, Vec<usize>)> = summaries
            .iter()
            .map(|scales| {
                let mut counts = vec![0; LEFT_ORIENTATION_BINS];
                for s in scales {
                    for (c, n) in counts.iter_mut().zip(&s.orientation_left.counts) {
                        *c += n;
                    }
                }
                (scales.iter().map(|s| s.atoms).sum(), counts)
            })
            .collect();
        let counted = cell(
            &pooled,
            |(atoms, c)| (*atoms > 0).then(|| c.iter().sum::<usize>() as f64 / *atoms as f64),
            true,
            1,
        );
        let shares: Vec<String> = (0..LEFT_ORIENTATION_BINS)
            .map(|i| {
                cell(
                    &pooled,
                    |(_, c)| {
                        let n: usize = c.iter().sum();
                        (n > 0).then(|| c[i] as f64 / n as f64)
                    },
                    true,
                    1,
                )
            })
            .collect();
        let _ = writeln!(
            md,
            "| {name} | {} | {counted} | {} |",
            pooled.len(),
            shares.join(" | ")
        );
    }
    Ok(())
}

/// Where a report's images go, and how the report links them.
struct ReportImages {
    dir: PathBuf,
    link: String,
}

/// The section 3.1 numbers over training, for every trained condition whose members kept
/// dictionary snapshots at two test points or more (issue #20).
fn development_part(
    root: &Path,
    study: &Study,
    finished: &dyn Fn(&Member) -> bool,
    opts: &ReportOptions,
    progress: &mut dyn FnMut(ReportProgress),
    md: &mut String,
    images: &ReportImages,
) -> Result<Vec<PathBuf>> {
    let mut groups = Vec::new();
    for name in study.condition_names() {
        let mut seeds = Vec::new();
        for m in study
            .condition_members(&name)
            .into_iter()
            .filter(|m| m.trains() && finished(m))
        {
            let run = TrainedRun::open(&m.dir(root))?;
            let id = m.id();
            let tunings = tune_snapshots(&run, &opts.fit, &mut |p| {
                if let FigureProgress::Fitting { done, total } = p {
                    progress(ReportProgress::Fitting {
                        member: format!("{id} snapshots"),
                        done,
                        total,
                    });
                }
            })?;
            if tunings.len() >= 2 {
                seeds.push(tunings);
            }
        }
        if !seeds.is_empty() {
            groups.push(DevelopmentGroup { label: name, seeds });
        }
    }
    if groups.is_empty() {
        return Ok(Vec::new());
    }
    let dir = images.dir.join("development");
    fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    let figure_path = dir.join("development.png");
    let joint_path = dir.join("development-joint.png");
    let joint = opts.fit.get().joint;
    let readings = [
        (&figure_path, Reading::Independent, "independent fits"),
        (&joint_path, Reading::Joint, "joint fits, the lab's reading"),
    ];
    // Without the joint fits (`--no-joint-fits`) there is no joint figure to draw.
    for (path, reading, what) in readings.into_iter().take(if joint { 2 } else { 1 }) {
        let figure = figure_development(
            &groups,
            reading,
            format!(
                "The dictionaries over training, {what} (mean over seeds; the paper's values \
                 after 5 x 10^5 dashed)"
            ),
        );
        save_png(path, &figure).map_err(|source| FigureError::Plot {
            path: path.clone(),
            source,
        })?;
    }
    let csv_path = dir.join("development.csv");
    fs::write(&csv_path, development_csv(&groups)).map_err(io_err(&csv_path))?;
    let _ = writeln!(
        md,
        "## The dictionaries over training\n\nThe section 3.1 numbers of the dictionary \
         snapshots every member keeps at its test points (mean ± SD over seeds), at the first \
         test point after the start and at the end; every test point is in the figure and in \
         [development.csv]({link}/development/development.csv).\n\n![The dictionaries over \
         training]({link}/development/development.png)\n\n{joint_figure}| condition | scale | iteration | \
         seeds | residual | t, t-1: 1 px | rho | vertical | disparity 5-95 % (px) |\n| --- | \
         --- | --- | --- | --- | --- | --- | --- | --- |",
        link = images.link,
        joint_figure = if joint {
            format!(
                "![The same, joint fits]({}/development/development-joint.png)\n\n",
                images.link
            )
        } else {
            String::new()
        }
    );
    for group in &groups {
        let first = &group.seeds[0];
        let picks: Vec<u64> = [first.get(1), first.last()]
            .into_iter()
            .flatten()
            .map(|p| p.iteration)
            .collect();
        for (k, scale) in first[0].scales.iter().enumerate() {
            for &iteration in picks.iter().collect::<std::collections::BTreeSet<_>>() {
                let summaries: Vec<&TuningSummary> = group
                    .seeds
                    .iter()
                    .filter_map(|seed| seed.iter().find(|p| p.iteration == iteration))
                    .filter_map(|p| p.scales.get(k))
                    .map(|s| &s.summary)
                    .collect();
                let col = |f: fn(&TuningSummary) -> Option<f64>, percent: bool, digits| {
                    cell(&summaries, |s| f(s), percent, digits)
                };
                let _ = writeln!(
                    md,
                    "| {} | {} | {iteration} | {} | {} | {} | {} | {} | {} to {} |",
                    group.label,
                    scale.scale,
                    summaries.len(),
                    col(|s| Some(s.residual_mean), false, 3),
                    col(|s| Some(s.share_disparity_both_within_1px), true, 1),
                    col(|s| s.velocity_correlation, false, 2),
                    col(|s| Some(s.share_vertical), true, 1),
                    col(|s| s.disparity_t_range_px.map(|r| r[0]), false, 2),
                    col(|s| s.disparity_t_range_px.map(|r| r[1]), false, 2),
                );
            }
        }
    }
    md.push('\n');
    Ok(vec![figure_path, joint_path, csv_path])
}

/// Picks the initial or the trained summary of a scale's tunings.
type SummaryOf = fn(&ScaleTuning) -> &TuningSummary;

/// The wall time a member's files record (training: `summary.json`, test-only:
/// `evaluation.json`).
fn member_wall_seconds(dir: &Path) -> Option<f64> {
    ["summary.json", "evaluation.json"].iter().find_map(|f| {
        let text = fs::read_to_string(dir.join(f)).ok()?;
        let v: serde_json::Value = serde_json::from_str(&text).ok()?;
        v.get("wall_seconds")?.as_f64()
    })
}
