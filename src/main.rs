//! `aec`: train, resume and test Active Efficient Coding agents from the command line.

use std::path::PathBuf;

use aec::experiment::ExperimentConfig;
use aec::experiment::testing::TestSummary;
use aec::experiment::training::{Progress, Trainer};
use anyhow::Context;
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

#[derive(Parser)]
#[command(
    name = "aec",
    version,
    about = "Active Efficient Coding (Lelais et al. 2019): train and test agents"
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
        Command::Test { run } => {
            let trainer =
                Trainer::resume(&run).with_context(|| format!("opening {}", run.display()))?;
            print_table(trainer.test_summaries());
            Ok(())
        }
    }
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
