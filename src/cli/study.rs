//! `aec study ...`: run a study's members N at a time as child processes, show where it is,
//! write its SLURM job arrays, run one member.
//!
//! Each member runs in its own `aec study member` process (its own process group, so a Ctrl-C
//! reaches only this one, which forwards one SIGTERM: every member checkpoints and stops). A
//! member's stderr goes to `DIR/logs/<condition>-seed-<n>.log`; its stdout carries progress
//! lines (`progress ITERATION TOTAL`, `test ITERATION TRIALS`, `tested ITERATION VERGENCE PAN
//! TILT`) that the parent reads for its display.

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::io::{BufRead, BufReader, IsTerminal, Write as _};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::sync::atomic::Ordering;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use aec::experiment::slurm::{SlurmOptions, shell_quote, slurm_scripts};
use aec::experiment::study::{
    Member, MemberEnd, MemberKind, MemberState, Study, StudyError, StudyOptions,
};
use aec::experiment::training::Progress;
use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use crate::pace::{Pace, Spent};
use crate::{Signals, format_duration};

/// Exit code of `aec study member` when another process runs the member.
pub const EXIT_BUSY: u8 = 75;
/// Exit code of `aec study status` when some member has not finished.
pub const EXIT_UNFINISHED: u8 = 3;

/// The short form of a study on the command line.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ShortForm {
    /// `training.iterations` of every trained member (a quick look: 100000).
    #[arg(long)]
    pub length: Option<u64>,
    /// Seeds 1..=N for every condition.
    #[arg(long)]
    pub seeds: Option<u64>,
    /// A configuration key for every member, after its presets: `--set testing.max_textures=10`
    /// (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

impl ShortForm {
    fn options(&self) -> Result<StudyOptions, StudyError> {
        let mut options = StudyOptions {
            length: self.length,
            seeds: self.seeds,
            ..StudyOptions::default()
        };
        for assignment in &self.set {
            options.set_key(assignment)?;
        }
        Ok(options)
    }
}

/// The order in which `aec study run` starts trained members.
/// The options of the rearing measures (Klimmasch et al. 2021: binocularity, the left eye's
/// orientations), shared by `aec figures` and `aec study report`.
#[derive(clap::Args, Debug, Clone)]
pub struct RearingArgs {
    /// Bin edges of the binocularity histograms, comma-separated, strictly increasing from -1
    /// to 1.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_values_t = aec::analysis::BINOCULARITY_EDGES
    )]
    binocularity_edges: Vec<f64>,
    /// The largest share of a frame's energy a Gabor fit may leave unexplained for the
    /// binocularity index (eq. 11) and the left eye's orientation histogram to count it.
    #[arg(long, default_value_t = 0.2)]
    max_unexplained: f64,
}

impl RearingArgs {
    /// The checked options.
    pub fn check(&self) -> anyhow::Result<aec::analysis::RearingValidParams> {
        Ok(aec::analysis::RearingParams {
            binocularity_edges: self.binocularity_edges.clone(),
            max_unexplained: self.max_unexplained,
        }
        .check()?)
    }
}

#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// Condition by condition, as the study file lists them.
    Study,
    /// Seed by seed: every condition's first seed, then every second seed, ...
    Seeds,
}

/// The `aec study` subcommands.
#[derive(clap::Subcommand, Debug)]
pub enum StudyCommand {
    /// Run a study's members, N at a time: finished members are skipped, interrupted ones
    /// resume; kill it and run it again at any moment.
    Run {
        /// The study file (`studies/*.toml`).
        study: PathBuf,
        /// The study directory (members in DIR/<condition>/seed-<n>).
        #[arg(long)]
        out: PathBuf,
        /// Members at a time (default: the number of cores). Each member gets the cores
        /// divided by the jobs as its threads (`RAYON_NUM_THREADS`, unless that is set), so
        /// that the members do not oversubscribe the machine.
        #[arg(long)]
        jobs: Option<usize>,
        /// The order of the trained members: `study` (condition by condition) or `seeds`
        /// (seed 1 of every condition first, then seed 2, ...: a study stopped early has every
        /// condition).
        #[arg(long, value_enum, default_value_t = Order::Study)]
        order: Order,
        #[command(flatten)]
        short: ShortForm,
    },
    /// Print where every member of a study directory is (exit code 3 if any is unfinished).
    Status {
        /// The study directory.
        dir: PathBuf,
    },
    /// Run one member of a study directory (what `study run` and the SLURM array tasks call).
    Member {
        /// The study directory.
        dir: PathBuf,
        /// The member, `condition/seed-n`.
        #[arg(conflicts_with_all = ["train", "evaluate"])]
        id: Option<String>,
        /// The N-th trained member (0-based: a SLURM array index).
        #[arg(long, value_name = "N", conflicts_with = "evaluate")]
        train: Option<usize>,
        /// The N-th test-only member.
        #[arg(long, value_name = "N")]
        evaluate: Option<usize>,
        /// Print machine-readable progress lines on stdout.
        #[arg(long)]
        progress: bool,
    },
    /// Write the study's report: DIR/report.md with its figures (Figures 3A, 5A, 5B, 8, the
    /// statistics between conditions, the section 3.1 numbers of the dictionaries).
    Report {
        /// The study directory.
        dir: PathBuf,
        /// Output folder (default: DIR); the images go into OUT/<file stem>/.
        #[arg(long)]
        out: Option<PathBuf>,
        /// The report's file name.
        #[arg(long, default_value = "report.md")]
        file: String,
        /// Levenberg-Marquardt starts per Gabor fit (the fits are cached per member).
        #[arg(long, default_value_t = 4)]
        fit_starts: usize,
        /// Skip the joint fits of pairs of sub-fields (the lab's reading of section 3.1; they
        /// take about four times the independent fits' time).
        #[arg(long)]
        no_joint_fits: bool,
        #[command(flatten)]
        rearing: RearingArgs,
        /// A Markdown file written by hand (the reading of the results), placed after the
        /// report's opening paragraphs.
        #[arg(long)]
        preamble: Option<PathBuf>,
    },
    /// Write SLURM job arrays for a study (one task per member) and print how to submit them.
    Slurm {
        /// The study file.
        study: PathBuf,
        /// The study directory (on a file system every node sees).
        #[arg(long)]
        out: PathBuf,
        /// `--partition` of the jobs.
        #[arg(long)]
        partition: Option<String>,
        /// `--time` of a task (a task that hits it checkpoints; re-submit to resume).
        #[arg(long, default_value = "4:00:00")]
        time: String,
        /// `--cpus-per-task` (training uses one core, test points all of them).
        #[arg(long, default_value_t = 2)]
        cpus_per_task: usize,
        /// `--mem` of a task (e.g. 4G).
        #[arg(long)]
        mem: Option<String>,
        /// The `aec` binary the tasks run (default: this one).
        #[arg(long)]
        aec: Option<PathBuf>,
        #[command(flatten)]
        short: ShortForm,
    },
}

/// Runs an `aec study` subcommand.
pub fn run(command: StudyCommand, quiet: bool, signals: &Signals) -> anyhow::Result<ExitCode> {
    match command {
        StudyCommand::Run {
            study,
            out,
            jobs,
            order,
            short,
        } => {
            let loaded = Study::load(&study, &short.options()?)?;
            let study = loaded.store(&out)?;
            let jobs = jobs
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
                .max(1);
            let mut runner = Runner::new(study, out, jobs, quiet)?;
            if order == Order::Seeds {
                let members = &runner.study.members;
                runner
                    .pending
                    .make_contiguous()
                    .sort_by_key(|&i| (members[i].seed, i));
            }
            runner.run(signals)
        }
        StudyCommand::Status { dir } => status(&dir),
        StudyCommand::Report {
            dir,
            out,
            file,
            fit_starts,
            no_joint_fits,
            rearing,
            preamble,
        } => report(
            &dir,
            out,
            &file,
            aec::analysis::GaborFitParams {
                starts: fit_starts,
                joint: !no_joint_fits,
                ..Default::default()
            },
            &rearing,
            preamble.as_deref(),
            quiet,
        ),
        StudyCommand::Member {
            dir,
            id,
            train,
            evaluate,
            progress,
        } => member(&dir, id, train, evaluate, progress, quiet, signals),
        StudyCommand::Slurm {
            study,
            out,
            partition,
            time,
            cpus_per_task,
            mem,
            aec,
            short,
        } => {
            let loaded = Study::load(&study, &short.options()?)?;
            let aec = match aec {
                Some(path) => path,
                None => std::env::current_exe().context("locating the aec binary")?,
            };
            let slurm = SlurmOptions {
                partition,
                time,
                cpus_per_task,
                mem,
                aec: std::path::absolute(&aec).unwrap_or(aec),
            };
            // Refuse what cannot be written into a script before the study directory exists.
            let root = std::path::absolute(&out).unwrap_or_else(|_| out.clone());
            slurm_scripts(&loaded, &root, &slurm)?;
            let study = loaded.store(&out)?;
            write_slurm(&study, &out, &slurm)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn report(
    dir: &Path,
    out: Option<PathBuf>,
    file: &str,
    fit: aec::analysis::GaborFitParams,
    rearing: &RearingArgs,
    preamble: Option<&Path>,
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    use aec::figures::report::{ReportOptions, ReportProgress, write_study_report};
    let study = Study::open(dir)?;
    let out = out.unwrap_or_else(|| dir.to_path_buf());
    let preamble = preamble
        .map(|p| {
            aec::experiment::input::read_text(p, 1 << 20)
                .with_context(|| format!("cannot read the preamble {}", p.display()))
        })
        .transpose()?;
    let options = ReportOptions {
        fit: fit.check()?,
        rearing: rearing.check()?,
        preamble,
    };
    let bar = if quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} {msg} [{bar:30}] {pos}/{len}")
            .context("progress style")?
            .progress_chars("=> "),
    );
    let plain = !quiet && !std::io::stderr().is_terminal();
    let files = write_study_report(dir, &study, &out, file, &options, &mut |p| match p {
        ReportProgress::Reading => bar.set_message("reading the members"),
        ReportProgress::Section(s) => {
            bar.set_message(format!("section {s}"));
            if plain {
                eprintln!("section {s}");
            }
        }
        ReportProgress::Fitting {
            member,
            done,
            total,
        } => {
            bar.set_message(format!("Gabor fits of {member}"));
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            if plain && done == total {
                eprintln!("fitted {member}");
            }
        }
    })?;
    bar.finish_and_clear();
    if !quiet {
        for f in &files {
            println!("{}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn status(dir: &Path) -> anyhow::Result<ExitCode> {
    let study = Study::open(dir)?;
    println!(
        "{:<28} {:<9} {:<9} {:>21} {:>16}",
        "member", "kind", "state", "iterations", "|vergence| deg"
    );
    let mut unfinished = 0;
    let mut counts = [0usize; 4];
    for m in &study.members {
        let s = study.status(dir, m);
        let state = if s.state == MemberState::Partial && study.is_running(dir, m) {
            "running"
        } else {
            s.state.name()
        };
        counts[s.state as usize] += 1;
        if s.state != MemberState::Finished {
            unfinished += 1;
        }
        let iterations = if m.trains() {
            format!("{}/{}", s.iteration, s.total)
        } else {
            "test only".to_owned()
        };
        let vergence = s
            .vergence
            .map_or_else(|| "-".to_owned(), |v| format!("{v:.3}"));
        let kind = match m.kind {
            MemberKind::Train => "train",
            MemberKind::Continue { .. } => "continue",
            MemberKind::Evaluate { .. } => "evaluate",
        };
        println!(
            "{:<28} {kind:<9} {state:<9} {iterations:>21} {vergence:>16}",
            m.id()
        );
    }
    println!(
        "{} members: {} finished, {} partial, {} waiting, {} blocked on their trained member",
        study.members.len(),
        counts[MemberState::Finished as usize],
        counts[MemberState::Partial as usize],
        counts[MemberState::Waiting as usize],
        counts[MemberState::Blocked as usize],
    );
    Ok(if unfinished == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_UNFINISHED)
    })
}

fn member(
    dir: &Path,
    id: Option<String>,
    train: Option<usize>,
    evaluate: Option<usize>,
    progress: bool,
    quiet: bool,
    signals: &Signals,
) -> anyhow::Result<ExitCode> {
    let study = Study::open(dir)?;
    let no_such = |name: String| StudyError::NoSuchMember {
        path: dir.to_path_buf(),
        member: name,
    };
    let chosen: &Member = match (id, train, evaluate) {
        (Some(id), _, _) => study.member(&id).ok_or_else(|| no_such(id.clone()))?,
        (None, Some(n), _) => *study
            .members_of_kind(true)
            .get(n)
            .ok_or_else(|| no_such(format!("--train {n}")))?,
        (None, None, Some(n)) => *study
            .members_of_kind(false)
            .get(n)
            .ok_or_else(|| no_such(format!("--evaluate {n}")))?,
        (None, None, None) => {
            anyhow::bail!("name the member (condition/seed-n), or give --train N or --evaluate N")
        }
    };
    if !quiet {
        eprintln!(
            "aec study member: {} of {} -> {}",
            chosen.id(),
            dir.display(),
            chosen.dir(dir).display()
        );
    }
    // The progress lines go to the parent's pipe; when the parent is gone (killed), writing
    // fails and the member goes on alone, to its checkpoints and its end.
    let mut parent = Some(std::io::stdout());
    let mut observer = |p: Progress| {
        if progress {
            let line = match p {
                Progress::Training { iteration, total }
                | Progress::Checkpoint {
                    iteration, total, ..
                } => format!("progress {iteration} {total}"),
                Progress::TestStarted { iteration, trials } => format!("test {iteration} {trials}"),
                Progress::TestDone(s) => format!(
                    "tested {} {} {} {}",
                    s.iteration, s.vergence.median, s.pan.median, s.tilt.median
                ),
            };
            if let Some(out) = &mut parent
                && writeln!(out, "{line}").and_then(|()| out.flush()).is_err()
            {
                parent = None;
            }
        } else if !quiet && let Progress::TestDone(s) = p {
            eprintln!(
                "test at {}: |vergence| {:.3} deg, |pan| {:.3}, |tilt| {:.3} deg/it (medians)",
                s.iteration, s.vergence.median, s.pan.median, s.tilt.median
            );
        }
    };
    signals.stop_cleanly();
    let end = study.run_member(dir, chosen, &signals.raised, &mut observer);
    match end {
        Ok(MemberEnd::AlreadyFinished) => {
            if !quiet {
                eprintln!("{} was finished already", chosen.id());
            }
            Ok(ExitCode::SUCCESS)
        }
        Ok(MemberEnd::Finished) => Ok(ExitCode::SUCCESS),
        Ok(MemberEnd::Interrupted) => {
            eprintln!(
                "{} interrupted: checkpoint written; running it again resumes it",
                chosen.id()
            );
            Ok(signals.exit_code())
        }
        Err(StudyError::Run { member, source })
            if matches!(
                *source,
                aec::experiment::ExperimentError::RunDir(
                    aec::experiment::run_dir::RunDirError::Locked { .. }
                )
            ) =>
        {
            eprintln!("{member}: {source}");
            Ok(ExitCode::from(EXIT_BUSY))
        }
        Err(e) => Err(e.into()),
    }
}

/// What a running member last said.
#[derive(Debug, Clone, Default)]
struct Said {
    iteration: u64,
    total: u64,
    testing: Option<(u64, usize)>,
    last_test: Option<(u64, f64)>,
    tests_done: u64,
}

/// A member's work in training iterations, for the study's progress bar (the ETA times training
/// and test points apart, [`crate::pace`]): a greedy test iteration on all
/// cores costs about a third of a training iteration on one (docs/PERFORMANCE.md: 3.3 ms per
/// training iteration, 2.3 ms per test iteration and thread).
#[derive(Debug, Clone, Copy)]
struct Cost {
    iterations: u64,
    points: u64,
    per_point: u64,
}

impl Cost {
    fn of(m: &Member) -> Self {
        let trials = aec::experiment::testing::test_trials(&m.config, m.config.textures.test).len();
        let per_point = (trials as u64 * m.config.testing.iterations) / 3;
        if m.trains() {
            Self {
                iterations: m.config.training.iterations,
                points: aec::experiment::training::test_iterations(&m.config.training).len() as u64,
                per_point,
            }
        } else {
            Self {
                iterations: 0,
                points: 1,
                per_point,
            }
        }
    }

    fn total(&self) -> u64 {
        self.iterations + self.points * self.per_point
    }

    /// Test points at or before `iteration` (those a member resumed there has done).
    fn points_before(&self, iteration: u64) -> u64 {
        if self.iterations == 0 || iteration == 0 {
            return 0;
        }
        (1 + (self.points - 1) * iteration / self.iterations).min(self.points)
    }

    fn done(&self, iteration: u64, tests: u64) -> u64 {
        (iteration.min(self.iterations) + tests.min(self.points) * self.per_point).min(self.total())
    }

    /// The training iterations and test points left to a member at `iteration` with `tests`
    /// test points done.
    fn left(&self, iteration: u64, tests: u64) -> (u64, u64) {
        (
            self.iterations.saturating_sub(iteration),
            self.points.saturating_sub(tests),
        )
    }
}

/// A line a member printed on stdout: (member index, line).
type Event = (usize, String);

struct Running {
    index: usize,
    child: Child,
    /// The thread that forwards the member's stdout; it ends when the member does.
    reader: Option<std::thread::JoinHandle<()>>,
    started: Instant,
    bar: ProgressBar,
    said: Said,
    /// The member's training and test points timed apart, for the study's ETA.
    pace: Pace,
}

impl Running {
    /// Takes in a line the member printed at `now`.
    fn hear(&mut self, line: &str, now: Instant) {
        let (testing, tested) = (self.said.testing.is_some(), self.said.tests_done);
        apply(&mut self.said, line);
        if self.said.tests_done > tested {
            self.pace.test_done(now);
        } else if self.said.testing.is_some() && !testing {
            self.pace.test_started(now);
        }
    }
}

/// Runs the members of a study N at a time.
struct Runner {
    study: Study,
    root: PathBuf,
    jobs: usize,
    quiet: bool,
    exe: PathBuf,
    /// Members left to run, in the study's order.
    pending: VecDeque<usize>,
    /// Members found finished (now or before this process).
    finished: Vec<bool>,
    failed: Vec<(usize, String)>,
    busy: Vec<usize>,
    interrupted: Vec<usize>,
    /// `RAYON_NUM_THREADS` of a member: the cores divided by the jobs, or `None` when the
    /// user set it.
    member_threads: Option<usize>,
    /// Work done per member, in training iterations (from its files, then from its progress
    /// lines; see [`Cost`]).
    progress: Vec<u64>,
    cost: Vec<Cost>,
    work_total: u64,
    work_at_start: u64,
    /// Where each member was when this process started (iteration, test points done).
    resumed: Vec<(u64, u64)>,
    /// The time members that ended in this process spent training and testing.
    spent_by_ended: Spent,
}

impl Runner {
    fn new(study: Study, root: PathBuf, jobs: usize, quiet: bool) -> anyhow::Result<Self> {
        let exe = std::env::current_exe().context("locating the aec binary")?;
        let n = study.members.len();
        let mut finished = vec![false; n];
        let mut pending = VecDeque::new();
        let mut progress = vec![0; n];
        let mut cost = Vec::with_capacity(n);
        let mut resumed = Vec::with_capacity(n);
        let mut work_total = 0;
        for (i, m) in study.members.iter().enumerate() {
            let s = study.status(&root, m);
            let c = Cost::of(m);
            work_total += c.total();
            progress[i] = if s.state == MemberState::Finished {
                c.total()
            } else {
                c.done(s.iteration, c.points_before(s.iteration))
            };
            resumed.push((s.iteration, c.points_before(s.iteration)));
            cost.push(c);
            if s.state == MemberState::Finished {
                finished[i] = true;
            } else {
                pending.push_back(i);
            }
        }
        std::fs::create_dir_all(root.join("logs"))
            .with_context(|| format!("creating {}", root.join("logs").display()))?;
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let member_threads = std::env::var_os("RAYON_NUM_THREADS")
            .is_none()
            .then(|| (cores / jobs).max(1));
        Ok(Self {
            member_threads,
            study,
            root,
            jobs,
            quiet,
            exe,
            pending,
            finished,
            failed: Vec::new(),
            busy: Vec::new(),
            interrupted: Vec::new(),
            work_at_start: progress.iter().sum(),
            progress,
            cost,
            work_total,
            resumed,
            spent_by_ended: Spent::default(),
        })
    }

    /// The study's time left: the training iterations and test points left to the members
    /// that are running or waiting, at the training rate and the test point duration of the
    /// members timed in this process, shared by the members run at a time.
    fn time_left(&self, running: &[Running], now: Instant) -> crate::pace::Left {
        let spent = running
            .iter()
            .map(|r| self.spent(r, now))
            .fold(self.spent_by_ended, Spent::add);
        let mut left = (0, 0);
        let mut members = 0;
        let waiting = self.pending.iter().map(|&i| (i, self.resumed[i]));
        let under_way = running
            .iter()
            .map(|r| (r.index, (r.said.iteration, r.said.tests_done)));
        for (i, (iteration, tests)) in waiting.chain(under_way) {
            let (iterations, points) = self.cost[i].left(iteration, tests);
            left = (left.0 + iterations, left.1 + points);
            members += 1;
        }
        spent.left(left.0, left.1).shared_by(self.jobs.min(members))
    }

    /// What a running member spent up to `now`; a test-only member's time outside its test
    /// point (loading its model) is no training time.
    fn spent(&self, r: &Running, now: Instant) -> Spent {
        let mut spent = r.pace.spent(r.said.iteration, now);
        if !self.study.members[r.index].trains() {
            spent.training = 0.0;
        }
        spent
    }

    fn log_path(&self, index: usize) -> PathBuf {
        let m = &self.study.members[index];
        self.root
            .join("logs")
            .join(format!("{}-seed-{}.log", m.condition, m.seed))
    }

    /// The next member to run: a test-only or continued member whose trained member is
    /// finished (it was waiting), else the next member trained from scratch.
    fn next_ready(&mut self) -> Option<usize> {
        let ready = |i: usize| {
            let m = &self.study.members[i];
            m.source_id().is_some_and(|source| {
                self.study
                    .members
                    .iter()
                    .position(|s| s.id() == source)
                    .is_some_and(|s| self.finished[s])
            })
        };
        let position = self.pending.iter().position(|&i| ready(i)).or_else(|| {
            self.pending
                .iter()
                .position(|&i| self.study.members[i].source_id().is_none())
        })?;
        self.pending.remove(position)
    }

    fn spawn(
        &self,
        index: usize,
        tx: &mpsc::Sender<Event>,
    ) -> anyhow::Result<(Child, Option<std::thread::JoinHandle<()>>)> {
        let m = &self.study.members[index];
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.log_path(index))
            .with_context(|| format!("opening {}", self.log_path(index).display()))?;
        let mut command = Command::new(&self.exe);
        command
            .arg("study")
            .arg("member")
            .arg(&self.root)
            .arg(m.id())
            .arg("--progress")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(log));
        if let Some(threads) = self.member_threads {
            command.env("RAYON_NUM_THREADS", threads.to_string());
        }
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt;
            command.process_group(0);
        }
        let mut child = command
            .spawn()
            .with_context(|| format!("starting {} for {}", self.exe.display(), m.id()))?;
        let reader = child.stdout.take().map(|stdout| {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                    if tx.send((index, line)).is_err() {
                        break;
                    }
                }
            })
        });
        Ok((child, reader))
    }

    fn run(mut self, signals: &Signals) -> anyhow::Result<ExitCode> {
        let interactive = !self.quiet && std::io::stderr().is_terminal();
        let plain = !self.quiet && !interactive;
        let multi = if interactive {
            MultiProgress::new()
        } else {
            MultiProgress::with_draw_target(indicatif::ProgressDrawTarget::hidden())
        };
        let total_bar = multi.add(ProgressBar::new(self.work_total.max(1)));
        total_bar.set_style(
            ProgressStyle::with_template("{elapsed_precise} study [{bar:30}] {percent}% {msg}")
                .context("progress style")?
                .progress_chars("=> "),
        );
        total_bar.set_position(self.work_at_start);
        let member_style =
            ProgressStyle::with_template("  {prefix:<24} [{bar:30}] {pos}/{len} {msg}")
                .context("progress style")?
                .progress_chars("=> ");
        let n = self.study.members.len();
        let done_before = self.finished.iter().filter(|&&f| f).count();
        let header = format!(
            "aec study: {} members of {} ({} finished already), {} at a time -> {}",
            n,
            self.study.name,
            done_before,
            self.jobs,
            self.root.display()
        );
        if !self.quiet {
            multi.suspend(|| eprintln!("{header}"));
        }
        let (tx, rx) = mpsc::channel();
        let mut running: Vec<Running> = Vec::new();
        let started = Instant::now();
        let mut stopping = false;
        let mut last_plain = Instant::now();
        signals.stop_cleanly();
        loop {
            if !stopping && signals.raised.load(Ordering::Relaxed) {
                stopping = true;
                let line = "stopping: every running member checkpoints and stops (run the study \
                            again to resume)";
                multi.suspend(|| eprintln!("{line}"));
                for r in &running {
                    terminate(&r.child);
                }
            }
            while !stopping && running.len() < self.jobs {
                let Some(index) = self.next_ready() else {
                    break;
                };
                let (child, reader) = self.spawn(index, &tx)?;
                let m = &self.study.members[index];
                let bar = multi.add(ProgressBar::new(m.config.training.iterations.max(1)));
                bar.set_style(member_style.clone());
                bar.set_prefix(m.id());
                if !m.trains() {
                    bar.set_length(1);
                    bar.set_message("testing");
                }
                if plain {
                    eprintln!("started {} ({})", m.id(), describe(m));
                }
                let resumed_at = self.study.status(&self.root, m).iteration;
                let said = Said {
                    iteration: resumed_at,
                    total: m.config.training.iterations,
                    tests_done: self.cost[index].points_before(resumed_at),
                    ..Said::default()
                };
                running.push(Running {
                    index,
                    child,
                    reader,
                    started: Instant::now(),
                    bar,
                    said,
                    pace: Pace::new(resumed_at, Instant::now()),
                });
            }
            if running.is_empty() {
                break;
            }
            // Wait up to 200 ms for a line, then take every line that is there.
            let first = rx.recv_timeout(Duration::from_millis(200)).ok();
            for (index, line) in first
                .into_iter()
                .chain(std::iter::from_fn(|| rx.try_recv().ok()))
            {
                if let Some(r) = running.iter_mut().find(|r| r.index == index) {
                    r.hear(&line, Instant::now());
                    update_bar(&r.bar, &r.said);
                    let done = self.cost[index].done(r.said.iteration, r.said.tests_done);
                    self.progress[index] = self.progress[index].max(done);
                }
            }
            let mut k = 0;
            while k < running.len() {
                let Some(exit) = running[k]
                    .child
                    .try_wait()
                    .context("waiting for a member")?
                else {
                    k += 1;
                    continue;
                };
                let mut r = running.swap_remove(k);
                // The member's last lines: its reader ends at the end of its stdout.
                if let Some(reader) = r.reader.take() {
                    let _ = reader.join();
                }
                while let Ok((index, line)) = rx.try_recv() {
                    if index == r.index {
                        r.hear(&line, Instant::now());
                    } else if let Some(other) = running.iter_mut().find(|o| o.index == index) {
                        other.hear(&line, Instant::now());
                    }
                }
                self.spent_by_ended = self.spent_by_ended.add(self.spent(&r, Instant::now()));
                r.bar.finish_and_clear();
                multi.remove(&r.bar);
                let m = &self.study.members[r.index];
                let done = self.cost[r.index].done(r.said.iteration, r.said.tests_done);
                self.progress[r.index] = self.progress[r.index].max(done);
                if exit.success() {
                    self.progress[r.index] = self.cost[r.index].total();
                }
                let took = format_duration(r.started.elapsed().as_secs_f64());
                let line = match exit.code() {
                    Some(0) => {
                        self.finished[r.index] = true;
                        let test = r.said.last_test.map_or_else(String::new, |(it, v)| {
                            format!(": |vergence| {v:.3} deg at {it}")
                        });
                        format!("finished {} in {took}{test}", m.id())
                    }
                    Some(code) if code == i32::from(EXIT_BUSY) => {
                        self.busy.push(r.index);
                        format!("{} is run by another process: left to it", m.id())
                    }
                    Some(130 | 143) | None if stopping => {
                        self.interrupted.push(r.index);
                        format!("{} stopped with a checkpoint after {took}", m.id())
                    }
                    _ => {
                        let tail = log_tail(&self.log_path(r.index), 4);
                        self.failed.push((r.index, tail.clone()));
                        format!(
                            "FAILED {} after {took} ({}): {tail}",
                            m.id(),
                            self.log_path(r.index).display()
                        )
                    }
                };
                if !self.quiet {
                    multi.suspend(|| eprintln!("{line}"));
                }
            }
            let done = self.finished.iter().filter(|&&f| f).count();
            let position = self.progress.iter().sum::<u64>().min(self.work_total);
            total_bar.set_position(position);
            let eta = self.time_left(&running, Instant::now());
            let summary = format!(
                "{done}/{n} done, {} running, {} waiting; eta {eta}",
                running.len(),
                self.pending.len()
            );
            total_bar.set_message(summary.clone());
            if plain && last_plain.elapsed() >= Duration::from_secs(60) {
                last_plain = Instant::now();
                let mut line = format!("study: {summary}");
                for r in &running {
                    let m = &self.study.members[r.index];
                    let _ = match r.said.testing {
                        Some((it, trials)) => {
                            write!(line, "; {} testing at {it} ({trials} trials)", m.id())
                        }
                        None => write!(line, "; {} {}/{}", m.id(), r.said.iteration, r.said.total),
                    };
                }
                eprintln!("{line}");
            }
        }
        total_bar.finish_and_clear();
        let done = self.finished.iter().filter(|&&f| f).count();
        let blocked = self.pending.len();
        if !self.quiet {
            eprintln!(
                "study {}: {done}/{n} members finished in {} ({} failed, {} stopped, {} run elsewhere, {blocked} not started)",
                self.study.name,
                format_duration(started.elapsed().as_secs_f64()),
                self.failed.len(),
                self.interrupted.len(),
                self.busy.len(),
            );
            for (i, tail) in &self.failed {
                eprintln!(
                    "  failed: {} ({}): {tail}",
                    self.study.members[*i].id(),
                    self.log_path(*i).display()
                );
            }
        }
        println!("{}", self.root.display());
        Ok(if stopping {
            signals.exit_code()
        } else if !self.failed.is_empty() || done < n {
            ExitCode::FAILURE
        } else {
            ExitCode::SUCCESS
        })
    }
}

fn describe(m: &Member) -> String {
    let source = m.source_id().unwrap_or_default();
    match m.kind {
        MemberKind::Train => format!("train, {} iterations", m.config.training.iterations),
        MemberKind::Continue { .. } => format!(
            "continue the model of {source}, {} iterations",
            m.config.training.iterations
        ),
        MemberKind::Evaluate { .. } => format!("test only, the model of {source}"),
    }
}

fn apply(said: &mut Said, line: &str) {
    let words: Vec<&str> = line.split_whitespace().collect();
    match words.as_slice() {
        ["progress", it, total] => {
            said.iteration = it.parse().unwrap_or(said.iteration);
            said.total = total.parse().unwrap_or(said.total);
            said.testing = None;
        }
        ["test", it, trials] => {
            said.testing = Some((it.parse().unwrap_or(0), trials.parse().unwrap_or(0)));
        }
        ["tested", it, vergence, ..] => {
            said.testing = None;
            said.tests_done += 1;
            if let (Ok(it), Ok(v)) = (it.parse(), vergence.parse()) {
                said.last_test = Some((it, v));
            }
        }
        _ => {}
    }
}

fn update_bar(bar: &ProgressBar, said: &Said) {
    if said.total > 0 {
        bar.set_length(said.total);
        bar.set_position(said.iteration);
    }
    let mut message = String::new();
    if let Some((it, trials)) = said.testing {
        let _ = write!(message, "testing at {it} ({trials} trials)");
    } else if let Some((it, v)) = said.last_test {
        let _ = write!(message, "|vergence| {v:.3} deg at {it}");
    }
    bar.set_message(message);
}

/// The last `n` non-empty lines of a log, joined.
fn log_tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join(" | ")
}

/// Asks a member to checkpoint and stop.
fn terminate(child: &Child) {
    #[cfg(unix)]
    if let Ok(pid) = libc::pid_t::try_from(child.id()) {
        // SAFETY: kill(2) with a child's PID and a valid signal number has no memory effects.
        unsafe {
            libc::kill(pid, libc::SIGTERM);
        }
    }
    #[cfg(not(unix))]
    let _ = child;
}

fn write_slurm(study: &Study, root: &Path, o: &SlurmOptions) -> anyhow::Result<()> {
    let root = std::path::absolute(root).unwrap_or_else(|_| root.to_path_buf());
    let scripts = slurm_scripts(study, &root, o)?;
    let dir = root.join("slurm");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::create_dir_all(root.join("logs"))
        .with_context(|| format!("creating {}", root.join("logs").display()))?;
    // An array whose kind has no members any more (the study changed) is removed.
    for stale in ["train.sbatch", "evaluate.sbatch"] {
        let path = dir.join(stale);
        if path.exists() && !scripts.iter().any(|s| s.file == stale) {
            std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
        }
    }
    for script in &scripts {
        let path = dir.join(&script.file);
        write_executable(&path, &script.text)?;
        println!("{}", path.display());
    }
    eprintln!(
        "{} trained and {} test-only members. Submit with:\n  bash {}\nfollow with:\n  {} study status {}\nre-submit after a failure or a time limit: finished members are skipped",
        study.members_of_kind(true).len(),
        study.members_of_kind(false).len(),
        shell_quote(&dir.join("submit.sh").to_string_lossy()),
        shell_quote(&o.aec.to_string_lossy()),
        shell_quote(&root.to_string_lossy())
    );
    Ok(())
}

fn write_executable(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
            .with_context(|| format!("making {} executable", path.display()))?;
    }
    Ok(())
}
