//! `aec figures`: the paper's figures of one run, or the comparison of several.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use aec::experiment::run_data::{RunResults, TrainedRun};
use aec::figures::probe::ProbeParams;
use aec::figures::{
    FigureOptions, FigureProgress, draw_comparison, draw_run_figures, each_run, pool_by_config,
};

use super::Global;
use super::analysis::{GaborFitArgs, RearingArgs};
use super::progress::{Bar, ProgressDisplay};

#[derive(clap::Args)]
pub struct Args {
    /// The run directory (several with --compare).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// Output folder (default: RUN/figures; with --compare, the first run's
    /// figures/comparison).
    #[arg(long)]
    out: Option<PathBuf>,
    /// A random-policy control run, drawn dashed in Figure 3A.
    #[arg(long)]
    control: Option<PathBuf>,
    /// Compare the final test errors of several runs (Figures 5B and 8); runs that differ
    /// only in the seed are pooled into one box, as the paper pools its seeds.
    #[arg(long)]
    compare: bool,
    /// With --compare: one box per run, seeds not pooled.
    #[arg(long, requires = "compare")]
    separate: bool,
    /// Test textures used by the policy probes (default: all of the run's; at least 1).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    probe_textures: Option<usize>,
    #[command(flatten)]
    fit: GaborFitArgs,
    #[command(flatten)]
    rearing: RearingArgs,
}

pub fn exec(args: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let options = FigureOptions {
        fit: args.fit.check()?,
        rearing: args.rearing.check()?,
        probe: ProbeParams {
            textures: args.probe_textures,
            ..ProbeParams::default()
        },
        ..FigureOptions::default()
    };
    if args.compare {
        compare(&args.runs, args.out, args.separate, global.quiet)
    } else {
        one_run(&args.runs, args.out, args.control, &options, global.quiet)
    }
    .map(|()| ExitCode::SUCCESS)
}

/// Figures 5B and 8 of several runs: the seeds of one configuration pooled, or `separate`.
fn compare(
    runs: &[PathBuf],
    out: Option<PathBuf>,
    separate: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let data = runs
        .iter()
        .map(|r| RunResults::open(r))
        .collect::<Result<Vec<_>, _>>()?;
    let groups = if separate {
        each_run(&data)
    } else {
        pool_by_config(&data)?
    };
    let out = out.unwrap_or_else(|| runs[0].join("figures").join("comparison"));
    let files = draw_comparison(&groups, &out)?;
    report_files(&files, &out, quiet);
    Ok(())
}

/// Figures 3-10 of one run (or evaluation), with an optional control run.
fn one_run(
    runs: &[PathBuf],
    out: Option<PathBuf>,
    control: Option<PathBuf>,
    options: &FigureOptions,
    quiet: bool,
) -> anyhow::Result<()> {
    let [run] = runs else {
        anyhow::bail!(
            "give one run (or several with --compare), got {}",
            runs.len()
        );
    };
    let data = TrainedRun::open(run)?;
    if let Some(record) = &data.evaluation {
        if control.is_some() {
            anyhow::bail!(
                "--control is drawn in Figure 3A, the training curves, and {} is an evaluation: \
                 it has no training of its own",
                run.display()
            );
        }
        if !quiet {
            eprintln!("{}", super::evaluate::describe(record, &data.model_dir));
        }
    }
    let control = control.map(|c| TrainedRun::open(&c)).transpose()?;
    let out = out.unwrap_or_else(|| run.join("figures"));
    let display = ProgressDisplay::new(quiet);
    let bar = display.bar(Bar::Stages, 0)?;
    let files = draw_run_figures(&data, control.as_ref(), &out, options, &mut |p| match p {
        FigureProgress::Stage(stage) => bar.set_message(stage),
        FigureProgress::Fitting { done, total } => {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        }
    })?;
    display.remove(&bar);
    report_files(&files, &out, quiet);
    Ok(())
}

/// The files written (unless quiet), then the output folder.
fn report_files(files: &[PathBuf], out: &Path, quiet: bool) {
    if !quiet {
        for f in files {
            println!("{}", f.display());
        }
    }
    println!("{}", out.display());
}
