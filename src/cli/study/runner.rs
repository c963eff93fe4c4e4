//! `aec study run`'s scheduler: the members N at a time, each in its own process
//! ([`Child`]), with the study's progress and ETA on one display.

use std::collections::VecDeque;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::{ExitCode, ExitStatus};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use aec::experiment::study::{Member, MemberKind, MemberState, Study};
use anyhow::Context;

use super::child::{Child, Heard, log_tail};
use super::cost::Cost;
use super::member::EXIT_BUSY;
use super::running::{Running, Said};
use crate::cli::Signals;
use crate::cli::pace::{Left, Pace, Spent, format_duration};
use crate::cli::progress::{Bar, ProgressDisplay};

/// Runs the members of a study N at a time.
pub struct Runner {
    study: Study,
    root: PathBuf,
    jobs: usize,
    quiet: bool,
    exe: PathBuf,
    /// Members left to run, in the order they start in.
    pending: VecDeque<usize>,
    /// Members found finished (now or before this process).
    finished: Vec<bool>,
    /// Members this process is about (all but those `--only` leaves out): the counts, the
    /// study's progress bar and the exit code are theirs.
    counted: Vec<bool>,
    failed: Vec<(usize, String)>,
    busy: Vec<usize>,
    interrupted: Vec<usize>,
    /// `RAYON_NUM_THREADS` of a member: the cores divided by the jobs, or `None` when the
    /// user set it.
    member_threads: Option<usize>,
    /// Work done per member, in training iterations (from its files, then from its messages;
    /// see [`Cost`]).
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
    /// The runner of the study stored in `root`, `jobs` members at a time.
    pub fn new(study: Study, root: PathBuf, jobs: usize, quiet: bool) -> anyhow::Result<Self> {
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
            counted: vec![true; n],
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

    /// Starts the trained members seed by seed (every condition's first seed, then every
    /// second seed, ...) instead of condition by condition.
    pub fn order_by_seed(&mut self) {
        let members = &self.study.members;
        self.pending
            .make_contiguous()
            .sort_by_key(|&i| (members[i].seed, i));
    }

    /// Runs only the members with these ids (and leaves the rest as they are).
    pub fn only(&mut self, ids: &[String]) {
        let members = &self.study.members;
        self.counted = members.iter().map(|m| ids.contains(&m.id())).collect();
        let counted = &self.counted;
        self.pending.retain(|&i| counted[i]);
        self.work_total = self.counted_sum(|i| self.cost[i].total());
        self.work_at_start = self.counted_sum(|i| self.progress[i]);
    }

    /// The sum of `f` over the counted members.
    fn counted_sum(&self, f: impl Fn(usize) -> u64) -> u64 {
        (0..self.counted.len())
            .filter(|&i| self.counted[i])
            .map(f)
            .sum()
    }

    /// The counted members that are finished.
    fn counted_done(&self) -> usize {
        (0..self.counted.len())
            .filter(|&i| self.counted[i] && self.finished[i])
            .count()
    }

    /// Runs the members to their ends, or until a signal stops them all with a checkpoint.
    pub fn run(mut self, signals: &Signals) -> anyhow::Result<ExitCode> {
        let display = ProgressDisplay::new(self.quiet);
        let total_bar = display.bar(Bar::Study, self.work_total.max(1))?;
        total_bar.set_position(self.work_at_start);
        let n = self.counted.iter().filter(|&&c| c).count();
        let done_before = self.counted_done();
        display.say(format!(
            "aec study: {} members of {} ({} finished already), {} at a time -> {}",
            n,
            self.study.name,
            done_before,
            self.jobs,
            self.root.display()
        ));
        let (tx, rx) = mpsc::channel();
        let mut running: Vec<Running> = Vec::new();
        let started = Instant::now();
        let mut stopping = false;
        let mut last_plain = Instant::now();
        signals.stop_cleanly();
        loop {
            if !stopping && signals.is_raised() {
                stopping = true;
                display.warn(
                    "stopping: every running member checkpoints and stops (run the study again \
                     to resume)",
                );
                for r in &running {
                    r.child.terminate();
                }
            }
            while !stopping && running.len() < self.jobs {
                let Some(index) = self.next_ready() else {
                    break;
                };
                running.push(self.start(index, &tx, &display)?);
            }
            if running.is_empty() {
                break;
            }
            // Wait up to 200 ms for a message, then take every message that is there.
            let first = rx.recv_timeout(Duration::from_millis(200)).ok();
            for heard in first
                .into_iter()
                .chain(std::iter::from_fn(|| rx.try_recv().ok()))
            {
                self.take_in(&mut running, heard, &display);
            }
            let mut k = 0;
            while k < running.len() {
                let Some(exit) = running[k].child.try_wait()? else {
                    k += 1;
                    continue;
                };
                // The member's last messages (its reader has ended).
                while let Ok(heard) = rx.try_recv() {
                    self.take_in(&mut running, heard, &display);
                }
                let r = running.swap_remove(k);
                display.remove(&r.bar);
                let line = self.ended(&r, exit, stopping);
                display.say(line);
            }
            let done = self.counted_done();
            let position = self.counted_sum(|i| self.progress[i]).min(self.work_total);
            total_bar.set_position(position);
            let eta = self.time_left(&running, Instant::now());
            let summary = format!(
                "{done}/{n} done, {} running, {} waiting; eta {eta}",
                running.len(),
                self.pending.len()
            );
            total_bar.set_message(summary.clone());
            if display.is_log() && last_plain.elapsed() >= Duration::from_secs(60) {
                last_plain = Instant::now();
                display.log(self.where_members_are(&summary, &running));
            }
        }
        display.remove(&total_bar);
        let done = self.counted_done();
        display.say(format!(
            "study {}: {done}/{n} members finished in {} ({} failed, {} stopped, {} run \
             elsewhere, {} not started)",
            self.study.name,
            format_duration(started.elapsed().as_secs_f64()),
            self.failed.len(),
            self.interrupted.len(),
            self.busy.len(),
            self.pending.len()
        ));
        for (i, tail) in &self.failed {
            display.say(format!(
                "  failed: {} ({}): {tail}",
                self.study.members[*i].id(),
                self.log_path(*i).display()
            ));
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

    /// Starts member `index`, with its bar.
    fn start(
        &self,
        index: usize,
        tx: &mpsc::Sender<Heard>,
        display: &ProgressDisplay,
    ) -> anyhow::Result<Running> {
        let m = &self.study.members[index];
        let child = Child::spawn(
            &self.exe,
            &self.root,
            (index, m),
            &self.log_path(index),
            self.member_threads,
            tx,
        )?;
        let bar = display.bar(Bar::Member, m.config.config().training.iterations.max(1))?;
        bar.set_prefix(m.id());
        if !m.trains() {
            bar.set_length(1);
            bar.set_message("testing");
        }
        display.log(format!("started {} ({})", m.id(), describe(m)));
        let resumed_at = self.study.status(&self.root, m).iteration;
        Ok(Running {
            index,
            child,
            started: Instant::now(),
            bar,
            said: Said::resumed_at(
                resumed_at,
                m.config.config().training.iterations,
                self.cost[index].points_before(resumed_at),
            ),
            pace: Pace::new(resumed_at, Instant::now()),
        })
    }

    /// Takes in what a running member sent; the first line of it that is no message is
    /// reported.
    fn take_in(
        &mut self,
        running: &mut [Running],
        (index, heard): Heard,
        display: &ProgressDisplay,
    ) {
        let Some(r) = running.iter_mut().find(|r| r.index == index) else {
            return;
        };
        if let Some(e) = r.hear(heard, Instant::now()) {
            let id = self.study.members[index].id();
            display.say(format!("warning: {id}: {e:#}"));
        }
        r.update_bar();
        let done = self.cost[index].done(r.said.iteration, r.said.tests_done);
        self.progress[index] = self.progress[index].max(done);
    }

    /// Books a member that ended with `exit`; the line that says how.
    fn ended(&mut self, r: &Running, exit: ExitStatus, stopping: bool) -> String {
        self.spent_by_ended = self.spent_by_ended.add(self.spent(r, Instant::now()));
        let m = &self.study.members[r.index];
        let done = self.cost[r.index].done(r.said.iteration, r.said.tests_done);
        self.progress[r.index] = self.progress[r.index].max(done);
        if exit.success() {
            self.progress[r.index] = self.cost[r.index].total();
        }
        let took = format_duration(r.started.elapsed().as_secs_f64());
        match exit.code() {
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
                let log = self.log_path(r.index);
                let tail = log_tail(&log, 4);
                self.failed.push((r.index, tail.clone()));
                format!("FAILED {} after {took} ({}): {tail}", m.id(), log.display())
            }
        }
    }

    /// The log's line a minute: the study's summary and where each running member is.
    fn where_members_are(&self, summary: &str, running: &[Running]) -> String {
        let mut line = format!("study: {summary}");
        for r in running {
            let m = &self.study.members[r.index];
            let _ = match r.said.testing {
                Some((it, trials)) => {
                    write!(line, "; {} testing at {it} ({trials} trials)", m.id())
                }
                None => write!(line, "; {} {}/{}", m.id(), r.said.iteration, r.said.total),
            };
        }
        line
    }

    /// The study's time left: the training iterations and test points left to the members
    /// that are running or waiting, at the training rate and the test point duration of the
    /// members timed in this process, shared by the members run at a time.
    fn time_left(&self, running: &[Running], now: Instant) -> Left {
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
}

/// What a member does, for the log's line when it starts.
fn describe(m: &Member) -> String {
    let source = m.source_id().unwrap_or_default();
    match m.kind {
        MemberKind::Train => format!(
            "train, {} iterations",
            m.config.config().training.iterations
        ),
        MemberKind::Continue { .. } => format!(
            "continue the model of {source}, {} iterations",
            m.config.config().training.iterations
        ),
        MemberKind::Evaluate { .. } => format!("test only, the model of {source}"),
    }
}
