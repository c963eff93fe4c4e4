//! `aec`: train, resume and test Active Efficient Coding agents from the command line.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use aec::experiment::ExperimentConfig;
use aec::experiment::export::export_run;
use aec::experiment::run_data::{RunResults, TrainedRun};
use aec::experiment::run_dir::RunDir;
use aec::experiment::slurm::shell_quote;
use aec::experiment::summary::Quartiles;
use aec::experiment::testing::{self, TestSummary};
use aec::experiment::training::{Progress, RunEnd, Trainer, TrainingState};
use aec::figures::probe::ProbeParams;
use aec::figures::{
    FigureOptions, FigureProgress, draw_comparison, draw_run_figures, each_run, pool_by_config,
};
use anyhow::Context;
use clap::{Parser, Subcommand};

#[path = "cli/pace.rs"]
mod pace;
#[path = "cli/study.rs"]
mod study;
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
    /// Start a new run from another run's model (its latest checkpoint: dictionaries, learner
    /// weights, feature mean) with a changed configuration, e.g. normal input after monocular
    /// deprivation; `aec resume` continues it like any run.
    Continue {
        /// The run whose model the new run starts from.
        run: PathBuf,
        /// A configuration file of overrides laid on RUN's configuration; it may not change
        /// what shapes or initialises the model (scales, atoms, joints, actions, policy, update
        /// delays, initialisations).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Training iterations of the new run (default: RUN's `training.iterations`).
        #[arg(long)]
        iterations: Option<u64>,
        /// Seed of the new run's random streams (default: RUN's seed).
        #[arg(long)]
        seed: Option<u64>,
        /// Run directory to create.
        #[arg(long)]
        out: PathBuf,
        /// Stop (with a checkpoint) after this many iterations; `aec resume` continues.
        #[arg(long)]
        stop: Option<u64>,
    },
    /// Print the test results of a run or of an evaluation (`aec evaluate`).
    Test {
        /// The run or evaluation directory.
        run: PathBuf,
        /// Also print the medians of the last test point's trials texture by texture.
        #[arg(long)]
        by_texture: bool,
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
        /// Test textures used by the policy probes (default: all of the run's; at least 1).
        #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
        probe_textures: Option<usize>,
        /// Levenberg-Marquardt starts per Gabor fit (more: slower, slightly lower residuals).
        #[arg(long, default_value_t = 4)]
        fit_starts: usize,
        /// Skip the joint fits of pairs of sub-fields (the lab's reading of section 3.1; they
        /// take about four times the independent fits' time).
        #[arg(long)]
        no_joint_fits: bool,
        #[command(flatten)]
        rearing: study::RearingArgs,
    },
    /// Test a trained run's model under other conditions (a sphere, another stimulus width,
    /// photographs): the testing protocol with the overrides, into a directory of its own.
    Evaluate {
        /// The trained run.
        run: PathBuf,
        /// A configuration file of overrides (like a preset); it may change world.stimulus,
        /// world.background, textures, testing and draw.
        #[arg(long)]
        config: Option<PathBuf>,
        /// A folder of PNG/JPEG images to test on (sets `textures.folder`).
        #[arg(long)]
        textures: Option<PathBuf>,
        /// The evaluation's directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Studies: the paper's experiments as conditions x seeds (`studies/*.toml`), run here N at
    /// a time or as SLURM job arrays, with one report.
    Study {
        #[command(subcommand)]
        command: study::StudyCommand,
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A closed stdout (`aec test RUN | head -1`) ends the process as it ends other Unix tools
    // (SIGPIPE, exit 141), not with a panic. A study member keeps the default of Rust programs:
    // its stdout is its parent's pipe, and when the parent is gone it must go on to its next
    // checkpoint (its progress lines are then dropped, `study::member`).
    if !matches!(
        &cli.command,
        Command::Study {
            command: study::StudyCommand::Member { .. }
        }
    ) {
        restore_sigpipe();
    }
    report_failed_prints();
    let signals = match Signals::install() {
        Ok(signals) => signals,
        Err(e) => {
            report(&e);
            return ExitCode::FAILURE;
        }
    };
    // The commands run on a worker of the rayon pool (RAYON_NUM_THREADS threads, default the
    // cores), so that the agent's eyes and scales run in parallel (aec-experiment's
    // `agent::join`).
    let outcome = match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool.install(|| run(cli, &signals)),
        Err(e) => Err(anyhow::Error::new(e).context("starting the thread pool")),
    };
    match outcome {
        Ok(code) => code,
        Err(e) => {
            report(&e);
            ExitCode::FAILURE
        }
    }
}

/// Prints an error and the causes that add something to it: a library error often repeats its
/// source's message, and a user's mistake needs no backtrace (even with `RUST_BACKTRACE=1`).
fn report(error: &anyhow::Error) {
    eprintln!("error: {error}");
    let mut shown = error.to_string();
    for cause in error.chain().skip(1) {
        let text = cause.to_string();
        if !shown.contains(&text) {
            eprintln!("  caused by: {text}");
            shown.push_str(&text);
        }
    }
}

/// SIGPIPE back to its default action (Rust programs start with it ignored).
#[cfg(unix)]
fn restore_sigpipe() {
    // SAFETY: signal(2) with a valid signal number and the default disposition; no handler
    // runs Rust code.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

#[cfg(not(unix))]
fn restore_sigpipe() {}

/// A print to stdout that fails (a full disk, `> /dev/full`) is the user's environment, not a
/// bug: one line naming it and exit 1, no panic message or backtrace. Any other panic keeps the
/// default report.
fn report_failed_prints() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let payload = info.payload();
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| payload.downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(cause) = message.strip_prefix("failed printing to stdout: ") {
            eprintln!("error: cannot write to standard output: {cause}");
            std::process::exit(1);
        }
        default(info);
    }));
}

/// SIGINT and SIGTERM. Until a command reaches the part of its work that can stop cleanly
/// ([`Signals::stop_cleanly`]: a run's training loop, an evaluation's trials, a study's
/// members), the first signal ends the process at once, wherever it is (reading a config, a
/// FIFO, drawing figures): nothing is lost that a kill at that moment would not lose. From then
/// on the first sets a flag (the run checkpoints and exits) and a second one exits at once.
struct Signals {
    raised: Arc<AtomicBool>,
    which: Arc<AtomicUsize>,
    immediate: Arc<AtomicBool>,
}

impl Signals {
    #[cfg(unix)]
    fn install() -> anyhow::Result<Self> {
        use signal_hook::consts::{SIGINT, SIGTERM};
        let raised = Arc::new(AtomicBool::new(false));
        let which = Arc::new(AtomicUsize::new(0));
        let immediate = Arc::new(AtomicBool::new(true));
        for signal in [SIGINT, SIGTERM] {
            signal_hook::flag::register_conditional_shutdown(
                signal,
                128 + signal,
                Arc::clone(&immediate),
            )
            .context("installing the signal handlers")?;
            // Registered before the flag is set, so it sees the flag as the previous signal
            // left it.
            signal_hook::flag::register_conditional_shutdown(
                signal,
                128 + signal,
                Arc::clone(&raised),
            )
            .context("installing the signal handlers")?;
            signal_hook::flag::register_usize(signal, Arc::clone(&which), signal as usize)
                .context("installing the signal handlers")?;
            signal_hook::flag::register(signal, Arc::clone(&raised))
                .context("installing the signal handlers")?;
        }
        Ok(Self {
            raised,
            which,
            immediate,
        })
    }

    #[cfg(not(unix))]
    fn install() -> anyhow::Result<Self> {
        Ok(Self {
            raised: Arc::new(AtomicBool::new(false)),
            which: Arc::new(AtomicUsize::new(0)),
            immediate: Arc::new(AtomicBool::new(true)),
        })
    }

    /// From now on the first signal only sets [`Signals::raised`]: the caller checks it and
    /// stops at its next safe point.
    fn stop_cleanly(&self) {
        self.immediate.store(false, Ordering::SeqCst);
    }

    /// The exit code of a run the signal stopped: 128 + the signal's number.
    fn exit_code(&self) -> ExitCode {
        let signal = self.which.load(Ordering::Relaxed);
        ExitCode::from(u8::try_from(128 + signal).unwrap_or(130))
    }
}

fn run(cli: Cli, signals: &Signals) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Train {
            config,
            seed,
            out,
            stop,
            textures,
        } => {
            let (mut config, origin) = match &config {
                Some(path) => (ExperimentConfig::load(path)?, path.display().to_string()),
                None => (
                    ExperimentConfig::default(),
                    "no --config: the paper's defaults".to_owned(),
                ),
            };
            if let Some(folder) = textures {
                config.textures.folder = Some(
                    std::path::absolute(&folder)
                        .with_context(|| format!("--textures {}", folder.display()))?,
                );
            }
            if !cli.quiet {
                eprintln!("{}", describe_start(&config, &origin, seed, &out));
            }
            let trainer = Trainer::start(&out, config, seed)
                .with_context(|| format!("starting {}", out.display()))?;
            drive(trainer, stop, cli.quiet, signals)
        }
        Command::Resume { run, stop } => {
            let trainer =
                Trainer::resume(&run).with_context(|| format!("resuming {}", run.display()))?;
            // From its first line on, a signal stops the resumed run cleanly (a checkpoint and
            // the resume command), never at once without a word.
            signals.stop_cleanly();
            if !cli.quiet {
                eprintln!(
                    "aec resume: {} at iteration {} of {} (configuration {}, fingerprint {})",
                    run.display(),
                    trainer.iteration(),
                    trainer.config().training.iterations,
                    trainer.run_dir().config().display(),
                    trainer.fingerprint()
                );
            }
            drive(trainer, stop, cli.quiet, signals)
        }
        Command::Continue {
            run,
            config,
            iterations,
            seed,
            out,
            stop,
        } => {
            let trainer = continue_run(&run, config.as_deref(), iterations, seed, &out, cli.quiet)?;
            drive(trainer, stop, cli.quiet, signals)
        }
        Command::Figures {
            runs,
            out,
            control,
            compare,
            separate,
            probe_textures,
            fit_starts,
            no_joint_fits,
            rearing,
        } => figures(
            runs,
            out,
            control,
            compare.then_some(if separate {
                Grouping::EachRun
            } else {
                Grouping::PoolSeeds
            }),
            FigureOptions {
                fit: aec::analysis::GaborFitParams {
                    starts: fit_starts,
                    joint: !no_joint_fits,
                    ..Default::default()
                }
                .check()?,
                rearing: rearing.check()?,
                probe: ProbeParams {
                    textures: probe_textures,
                    ..ProbeParams::default()
                },
                ..FigureOptions::default()
            },
            cli.quiet,
        )
        .map(|()| ExitCode::SUCCESS),
        Command::Study { command } => study::run(command, cli.quiet, signals),
        Command::Evaluate {
            run,
            config,
            textures,
            out,
        } => evaluate(
            &run,
            config.as_deref(),
            textures.as_deref(),
            &out,
            cli.quiet,
            signals,
        ),
        Command::Export { run, out } => {
            let data = TrainedRun::open(&run)?;
            let out = out.unwrap_or_else(|| run.join("export"));
            let arrays = export_run(&data, &out)?;
            if !cli.quiet {
                if let Some(record) = &data.evaluation {
                    eprintln!("{}", describe_evaluation(record, &data.model_dir));
                }
                for a in &arrays {
                    println!("{:<32} {} {:?}", a.file, a.dtype, a.shape);
                }
            }
            println!("{}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        Command::Test { run, by_texture } => test_results(&run, by_texture),
    }
}

/// `aec test`: the test table of a run (its checkpoint's summaries) or of an evaluation, read
/// only (a run being trained can be looked at) and checked as every reader checks.
fn test_results(run: &Path, by_texture: bool) -> anyhow::Result<ExitCode> {
    use aec::experiment::evaluation;
    let dir = RunDir::open(run)?;
    let checkpoint = dir.checkpoint();
    let is_evaluation = evaluation::record_path(run).exists() || evaluation::is_unfinished(run);
    if !is_evaluation && !checkpoint.exists() {
        anyhow::bail!(
            "{} has no checkpoint yet: the run has not finished its first test point",
            run.display()
        );
    }
    let results = RunResults::open(run)?;
    let trials = testing::test_trials(&results.config, results.config.textures.test).len();
    match &results.evaluation {
        Some(record) => {
            println!(
                "evaluation of {} at iteration {} ({} trials)",
                record.source.display(),
                record.source_iteration,
                record.trials
            );
            // From the trials (`tests.csv`, checked against the record's digest), not from
            // the record's own summary.
            let summary = results
                .tests
                .summary(record.source_iteration)
                .with_context(|| format!("{}", results.dir.tests().display()))?;
            print_table(&[summary], record.trials);
        }
        None => {
            if let Some(from) = aec::experiment::continuation::read_record(run)? {
                println!(
                    "continued from {} at iteration {} (fingerprint {}); iterations below count \
                     from the continuation's start",
                    from.source.display(),
                    from.source_iteration,
                    from.source_fingerprint
                );
            }
            print_table(&TrainingState::load(&checkpoint)?.tests, trials);
        }
    }
    if by_texture {
        let last = results.tests.last();
        let mut textures: Vec<usize> = last.iter().map(|r| r.texture).collect();
        textures.sort_unstable();
        textures.dedup();
        let iteration = last.first().map_or(0, |r| r.iteration);
        println!(
            "medians by test texture at iteration {iteration} (texture: index among the test \
             textures)"
        );
        println!(
            "{:>9}  {:>7}  {:>14}  {:>12}  {:>13}",
            "texture", "trials", "|vergence| deg", "|pan| deg/it", "|tilt| deg/it"
        );
        for texture in textures {
            let rows: Vec<_> = last.iter().filter(|r| r.texture == texture).collect();
            let median = |f: fn(&aec::experiment::run_data::TestRow) -> f64| {
                let values: Vec<f64> = rows.iter().map(|r| f(r).abs()).collect();
                aec::experiment::summary::quartiles(&values)
                    .map_or_else(|_| "-".to_owned(), |q| format!("{:.3}", q.median))
            };
            println!(
                "{texture:>9}  {:>7}  {:>14}  {:>12}  {:>13}",
                rows.len(),
                median(|r| r.vergence_error),
                median(|r| r.pan_error),
                median(|r| r.tilt_error)
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn evaluate(
    run: &Path,
    overrides: Option<&Path>,
    textures: Option<&Path>,
    out: &Path,
    quiet: bool,
    signals: &Signals,
) -> anyhow::Result<ExitCode> {
    use aec::experiment::evaluation::{self, EvaluationEnd};
    let source = RunDir::open(run)?;
    let trained = ExperimentConfig::load(&source.config())?;
    let mut layer = match overrides {
        Some(path) => aec::experiment::config::read_layer(path)?,
        None => toml::Table::new(),
    };
    if let Some(folder) = textures {
        let folder = std::path::absolute(folder)
            .with_context(|| format!("--textures {}", folder.display()))?;
        let mut t = toml::Table::new();
        t.insert(
            "folder".into(),
            toml::Value::String(folder.to_string_lossy().into_owned()),
        );
        let mut over = toml::Table::new();
        over.insert("textures".into(), toml::Value::Table(t));
        aec::experiment::config::merge_layer(&mut layer, &over);
    }
    let origin = overrides.map_or_else(|| "--textures".to_owned(), |p| p.display().to_string());
    let config = evaluation::evaluation_config(&trained, &layer, &origin)?;
    let trials = testing::test_trials(&config, config.textures.test).len();
    if !quiet {
        eprintln!(
            "aec evaluate: the model of {} tested with {origin}: {trials} trials -> {}",
            run.display(),
            out.display()
        );
        if let Ok(state) = TrainingState::load(&source.checkpoint())
            && state.iteration < trained.training.iterations
        {
            eprintln!(
                "note: {} has not finished training (iteration {} of {}): the model tested is \
                 that of iteration {}",
                run.display(),
                state.iteration,
                trained.training.iterations,
                state.iteration
            );
        }
    }
    signals.stop_cleanly();
    match evaluation::evaluate(run, config, out, &signals.raised)? {
        EvaluationEnd::Finished(record) => {
            if !quiet {
                print_table(std::slice::from_ref(&record.summary), record.trials);
            }
            println!("{}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        EvaluationEnd::Interrupted => {
            eprintln!("interrupted: nothing kept; run the same command again");
            Ok(signals.exit_code())
        }
    }
}

/// What a reader of an evaluation reads from where: its tests, the source run's model.
fn describe_evaluation(
    record: &aec::experiment::evaluation::EvaluationRecord,
    model_dir: &RunDir,
) -> String {
    format!(
        "an evaluation: test trials from its tests.csv, dictionaries from {} (iteration {}, \
         fingerprint {} as the evaluation records)",
        model_dir.checkpoint().display(),
        record.source_iteration,
        record.source_fingerprint
    )
}

/// `aec continue`: the continued run's configuration (RUN's with the overrides and the
/// length), then its start.
fn continue_run(
    run: &Path,
    overrides: Option<&Path>,
    iterations: Option<u64>,
    seed: Option<u64>,
    out: &Path,
    quiet: bool,
) -> anyhow::Result<Trainer> {
    use aec::experiment::continuation;
    let source = RunDir::open(run)?;
    let trained = ExperimentConfig::load(&source.config())?;
    let mut layer = match overrides {
        Some(path) => aec::experiment::config::read_layer(path)?,
        None => toml::Table::new(),
    };
    if let Some(n) = iterations {
        let n = i64::try_from(n).context("--iterations is too large")?;
        let mut training = toml::Table::new();
        training.insert("iterations".into(), toml::Value::Integer(n));
        let mut over = toml::Table::new();
        over.insert("training".into(), toml::Value::Table(training));
        aec::experiment::config::merge_layer(&mut layer, &over);
    }
    let origin = overrides.map_or_else(|| "--iterations".to_owned(), |p| p.display().to_string());
    let config = continuation::continuation_config(&trained, &layer, &origin)?;
    let seed = match seed {
        Some(seed) => seed,
        None => source.read_seed()?,
    };
    if !quiet {
        let changed = trained.changed_keys(&config)?;
        eprintln!(
            "aec continue: the model of {} with {}; {} iterations, seed {seed} -> {}",
            run.display(),
            if changed.is_empty() {
                "its configuration unchanged".to_owned()
            } else {
                format!("{} changed", changed.join(", "))
            },
            config.training.iterations,
            out.display()
        );
        if let Ok(state) = TrainingState::load(&source.checkpoint())
            && state.iteration < trained.training.iterations
        {
            eprintln!(
                "note: {} has not finished training (iteration {} of {}): the model continued \
                 is that of iteration {}",
                run.display(),
                state.iteration,
                trained.training.iterations,
                state.iteration
            );
        }
    }
    Trainer::continue_from(run, out, config, seed)
        .with_context(|| format!("continuing {} into {}", run.display(), out.display()))
}

/// The first line of `aec train`: which configuration, how long, where.
fn describe_start(config: &ExperimentConfig, origin: &str, seed: u64, out: &Path) -> String {
    let t = &config.training;
    let paper = if *config == ExperimentConfig::default() {
        " (every value the paper's default)"
    } else {
        ""
    };
    let textures = match &config.textures.folder {
        Some(folder) => format!("images from {}", folder.display()),
        None => "procedural textures".to_owned(),
    };
    format!(
        "aec train: {origin}{paper}; {} iterations in intervals of {}, {} test points of {} \
         trials; {} training / {} test {textures}; seed {seed} -> {}",
        t.iterations,
        t.interval,
        t.test_points + 1,
        testing::test_trials(config, config.textures.test).len(),
        config.textures.train,
        config.textures.test,
        out.display()
    )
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
    options: FigureOptions,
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
            eprintln!("{}", describe_evaluation(record, &data.model_dir));
        }
    }
    let control = control.map(|c| TrainedRun::open(&c)).transpose()?;
    let out = out.unwrap_or_else(|| run.join("figures"));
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

fn drive(
    mut trainer: Trainer,
    stop: Option<u64>,
    quiet: bool,
    signals: &Signals,
) -> anyhow::Result<ExitCode> {
    signals.stop_cleanly();
    trainer.set_interrupt_flag(Arc::clone(&signals.raised));
    let total = trainer.config().training.iterations;
    if let Some(requested) = stop {
        let boundary = trainer.stop_boundary(requested);
        if boundary != requested && !quiet {
            eprintln!(
                "note: --stop {requested} is not an interval boundary (training.interval = {}): \
                 stopping at {boundary}",
                trainer.config().training.interval
            );
        }
    }
    let interactive = !quiet && std::io::stderr().is_terminal();
    let bar = if interactive {
        ProgressBar::new(total)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} it ({prefix}) {msg}",
        )
        .context("progress style")?
        .progress_chars("=> "),
    );
    bar.set_position(trainer.iteration());
    let plain = !quiet && !interactive;
    let first = trainer.iteration();
    let end = stop.map_or(total, |s| trainer.stop_boundary(s));
    let mut pace = pace::RunPace::new(first, end, trainer.test_iterations());
    let end = trainer.run(stop, &mut |progress| match progress {
        Progress::Training { iteration, .. } => {
            bar.set_position(iteration);
            bar.set_prefix(pace.describe(iteration));
        }
        // A checkpoint where this process started (the test point before training) says
        // nothing new.
        Progress::Checkpoint {
            iteration,
            total,
            window,
        } if plain && iteration > first => {
            eprintln!("{}", plain_progress(iteration, total, &pace, window));
        }
        Progress::Checkpoint { .. } => {}
        Progress::TestStarted { iteration, trials } => {
            pace.test_started();
            bar.set_message(format!("testing at {iteration} ({trials} trials)"));
            if plain {
                eprintln!("test at {iteration}: {trials} trials ...");
            }
        }
        Progress::TestDone(s) => {
            let took = pace.test_done();
            bar.set_message("");
            let line = format!(
                "test at {:>7}: |vergence| {:.3} deg, |pan| {:.3}, |tilt| {:.3} deg/it (medians; \
                 {:.0} s)",
                s.iteration,
                s.vergence.median,
                s.pan.median,
                s.tilt.median,
                took.as_secs_f64()
            );
            if interactive {
                bar.println(line);
            } else if plain {
                eprintln!("{line}");
            }
        }
    })?;
    bar.set_position(trainer.iteration());
    bar.finish_and_clear();
    let root = trainer.run_dir().root().display().to_string();
    match end {
        RunEnd::Finished => {
            if plain {
                // The log's last line: every file is written (the kill campaign places its last
                // kill by it, before the table reaches stdout).
                eprintln!("finished at iteration {total} of {total}");
            }
            if !quiet {
                print_table(trainer.test_summaries(), trainer.test_trials().len());
            }
            println!("{root}");
            Ok(ExitCode::SUCCESS)
        }
        RunEnd::Stopped { iteration } => {
            if !quiet {
                eprintln!(
                    "stopped at iteration {iteration} of {total} with a checkpoint; continue \
                     with: aec resume {}",
                    shell_quote(&root)
                );
            }
            println!("{root}");
            Ok(ExitCode::SUCCESS)
        }
        RunEnd::Interrupted { iteration } => {
            eprintln!(
                "interrupted at iteration {iteration} of {total}: checkpoint written; continue \
                 with: aec resume {}",
                shell_quote(&root)
            );
            println!("{root}");
            Ok(signals.exit_code())
        }
    }
}

/// One line of progress for a log (stderr not a terminal): where, how fast, the last window.
fn plain_progress(
    iteration: u64,
    total: u64,
    pace: &pace::RunPace,
    window: Option<aec::experiment::training::WindowMeans>,
) -> String {
    let mut line = format!(
        "iteration {iteration}/{total} ({:.1} %), {}",
        100.0 * iteration as f64 / total.max(1) as f64,
        pace.describe(iteration)
    );
    if let Some(w) = window {
        line.push_str(&format!(
            "; window to {}: reconstruction {:.4}, |vergence| {:.3} deg, |pan| {:.3}, |tilt| \
             {:.3} deg/it",
            w.iteration, w.reconstruction, w.vergence, w.pan, w.tilt
        ));
    }
    line
}

/// `3725.0` s as `1h 02m 05s`.
pub(crate) fn format_duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, sec) => format!("{sec}s"),
        (0, min, sec) => format!("{min}m {sec:02}s"),
        (h, min, sec) => format!("{h}h {min:02}m {sec:02}s"),
    }
}

fn print_table(tests: &[TestSummary], trials: usize) {
    println!(
        "each cell: median [first quartile, third quartile] of the absolute error at the last \
         iteration of the {trials} test trials"
    );
    println!(
        "{:>9}  {:>22}  {:>22}  {:>22}",
        "iteration", "|vergence| deg", "|pan| deg/it", "|tilt| deg/it"
    );
    for s in tests {
        let cell = |q: &Quartiles| format!("{:.3} [{:.3}, {:.3}]", q.median, q.q1, q.q3);
        println!(
            "{:>9}  {:>22}  {:>22}  {:>22}",
            s.iteration,
            cell(&s.vergence),
            cell(&s.pan),
            cell(&s.tilt)
        );
    }
}
