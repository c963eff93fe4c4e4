//! `aec`: train, resume and test Active Efficient Coding agents from the command line.

use std::path::PathBuf;

use aec::experiment::ExperimentConfig;
use aec::experiment::analysis::GaborFitParams;
use aec::experiment::analysis::probe::ProbeParams;
use aec::experiment::export::export_run;
use aec::experiment::figures::{
    FigureOptions, FigureProgress, draw_comparison, draw_run_figures, each_run, pool_by_config,
};
use aec::experiment::run_data::{RunData, RunResults};
use aec::experiment::testing::TestSummary;
use aec::experiment::training::{Progress, Trainer};
use anyhow::Context;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Parser)]
#[command(
    name = "aec",
    version,
    about = "Active Efficient Coding (Lelais et al. 2019): train and test agents, draw figures, export runs"
)]
struct Cli {
    /// Print nothing but errors and the final run directory.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Start a new run: train with the testing protocol at every test point.
    Train {
        /// Configuration file (defaults to the paper's values).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Run directory to create.
        #[arg(long)]
        out: PathBuf,
        /// Stop (with a checkpoint) after this many iterations; `aec resume` continues.
        #[arg(long)]
        stop: Option<u64>,
        /// A folder of PNG/JPEG images to use instead of the procedural textures (sets
        /// `textures.folder`), split into disjoint training and test sets.
        #[arg(long)]
        textures: Option<PathBuf>,
    },
    /// Continue a run from its last checkpoint.
    Resume {
        /// The run directory.
        run: PathBuf,
        /// Stop (with a checkpoint) after this many iterations.
        #[arg(long)]
        stop: Option<u64>,
    },
    /// Print the test results of a run.
    Test {
        /// The run directory.
        run: PathBuf,
    },
    /// Draw the paper's figures 3-10 and write the tuning numbers of section 3.1 from a run;
    /// with --compare, figures 5B and 8 (final test errors) from several runs.
    Figures {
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
        /// Test textures used by the policy probes (default: all of the run's).
        #[arg(long)]
        probe_textures: Option<usize>,
        /// Levenberg-Marquardt starts per Gabor fit (more: slower, slightly lower residuals).
        #[arg(long, default_value_t = 4)]
        fit_starts: usize,
    },
    /// Write a run's dictionaries (initial and final), test table and metrics as NumPy .npy
    /// files, with a manifest.json naming shapes and columns.
    Export {
        /// The run directory.
        run: PathBuf,
        /// Output folder (default: RUN/export).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Train {
            config,
            seed,
            out,
            stop,
            textures,
        } => {
            let mut config = match config {
                Some(path) => ExperimentConfig::load(&path)?,
                None => ExperimentConfig::default(),
            };
            if textures.is_some() {
                config.textures.folder = textures;
            }
            let trainer = Trainer::start(&out, config, seed)
                .with_context(|| format!("starting {}", out.display()))?;
            drive(trainer, stop, cli.quiet)
        }
        Command::Resume { run, stop } => {
            let trainer =
                Trainer::resume(&run).with_context(|| format!("resuming {}", run.display()))?;
            drive(trainer, stop, cli.quiet)
        }
        Command::Figures {
            runs,
            out,
            control,
            compare,
            separate,
            probe_textures,
            fit_starts,
        } => figures(
            runs,
            out,
            control,
            compare.then_some(if separate {
                Grouping::EachRun
            } else {
                Grouping::PoolSeeds
            }),
            probe_textures,
            fit_starts,
            cli.quiet,
        ),
        Command::Export { run, out } => {
            let data = RunData::open(&run)?;
            let out = out.unwrap_or_else(|| run.join("export"));
            let arrays = export_run(&data, &out)?;
            if !cli.quiet {
                for a in &arrays {
                    println!("{:<32} {} {:?}", a.file, a.dtype, a.shape);
                }
            }
            println!("{}", out.display());
            Ok(())
        }
        Command::Test { run } => {
            let trainer =
                Trainer::resume(&run).with_context(|| format!("opening {}", run.display()))?;
            print_table(trainer.test_summaries());
            Ok(())
        }
    }
}

/// How `aec figures --compare` forms its boxes.
#[derive(Debug, Clone, Copy)]
enum Grouping {
    /// The runs of one configuration pooled.
    PoolSeeds,
    /// One box per run.
    EachRun,
}

fn figures(
    runs: Vec<PathBuf>,
    out: Option<PathBuf>,
    control: Option<PathBuf>,
    compare: Option<Grouping>,
    probe_textures: Option<usize>,
    fit_starts: usize,
    quiet: bool,
) -> anyhow::Result<()> {
    if let Some(grouping) = compare {
        let data = runs
            .iter()
            .map(|r| RunResults::open(r))
            .collect::<Result<Vec<_>, _>>()?;
        let groups = match grouping {
            Grouping::PoolSeeds => pool_by_config(&data)?,
            Grouping::EachRun => each_run(&data),
        };
        let out = out.unwrap_or_else(|| runs[0].join("figures").join("comparison"));
        let files = draw_comparison(&groups, &out)?;
        report_files(&files, &out, quiet);
        return Ok(());
    }
    let [run] = runs.as_slice() else {
        anyhow::bail!(
            "give one run (or several with --compare), got {}",
            runs.len()
        );
    };
    let data = RunData::open(run)?;
    let control = control.map(|c| RunData::open(&c)).transpose()?;
    let out = out.unwrap_or_else(|| run.join("figures"));
    let options = FigureOptions {
        fit: GaborFitParams {
            starts: fit_starts,
            ..GaborFitParams::default()
        }
        .check()?,
        probe: ProbeParams {
            textures: probe_textures,
            ..ProbeParams::default()
        },
        ..FigureOptions::default()
    };
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} {msg} [{bar:40}] {pos}/{len}")
            .context("progress style")?
            .progress_chars("=> "),
    );
    let files = draw_run_figures(&data, control.as_ref(), &out, &options, &mut |p| match p {
        FigureProgress::Stage(stage) => bar.set_message(stage),
        FigureProgress::Fitting { done, total } => {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        }
    })?;
    bar.finish_and_clear();
    report_files(&files, &out, quiet);
    Ok(())
}

fn report_files(files: &[PathBuf], out: &std::path::Path, quiet: bool) {
    if !quiet {
        for f in files {
            println!("{}", f.display());
        }
    }
    println!("{}", out.display());
}

fn drive(mut trainer: Trainer, stop: Option<u64>, quiet: bool) -> anyhow::Result<()> {
    let total = trainer.config().training.iterations;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} it ({per_sec}, eta {eta}) {msg}",
        )
        .context("progress style")?
        .progress_chars("=> "),
    );
    bar.set_position(trainer.iteration());
    trainer.run(stop, &mut |progress| match progress {
        Progress::Training { iteration, .. } => bar.set_position(iteration),
        Progress::TestStarted { iteration, trials } => {
            bar.set_message(format!("testing at {iteration} ({trials} trials)"))
        }
        Progress::TestDone(s) => {
            bar.set_message("");
            bar.println(format!(
                "test at {:>7}: |vergence| {:.3} deg, |pan| {:.3}, |tilt| {:.3} deg/it (medians)",
                s.iteration, s.vergence.median, s.pan.median, s.tilt.median
            ));
        }
    })?;
    bar.finish_and_clear();
    if !quiet {
        print_table(trainer.test_summaries());
    }
    println!("{}", trainer.run_dir().root().display());
    Ok(())
}

fn print_table(tests: &[TestSummary]) {
    println!(
        "{:>9}  {:>22}  {:>22}  {:>22}",
        "iteration", "|vergence| deg", "|pan| deg/it", "|tilt| deg/it"
    );
    for s in tests {
        let cell = |q: &aec::experiment::analysis::stats::Quartiles| {
            format!("{:.3} [{:.3}, {:.3}]", q.median, q.q1, q.q3)
        };
        println!(
            "{:>9}  {:>22}  {:>22}  {:>22}",
            s.iteration,
            cell(&s.vergence),
            cell(&s.pan),
            cell(&s.tilt)
        );
    }
}
