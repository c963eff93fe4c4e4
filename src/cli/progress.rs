//! The one progress display of the commands that take a while (training, studies, figures,
//! reports): bars when stderr is a terminal, plain lines when it is a log (a cluster job,
//! `nohup`), nothing but warnings with `--quiet`.

use std::fmt::Display as Show;
use std::io::IsTerminal;

use anyhow::Context;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Where the display goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Bars,
    Lines,
    Quiet,
}

/// The kinds of bar, each with its layout.
#[derive(Debug, Clone, Copy)]
pub enum Bar {
    /// A run's iterations, its pace as the prefix and its test point as the message.
    Run,
    /// A whole study's work.
    Study,
    /// One member of a study, named by the prefix.
    Member,
    /// Named stages with a count of items (figures, reports).
    Stages,
}

impl Bar {
    fn template(self) -> &'static str {
        match self {
            Self::Run => "{elapsed_precise} [{bar:40}] {pos}/{len} it ({prefix}) {msg}",
            Self::Study => "{elapsed_precise} study [{bar:30}] {percent}% {msg}",
            Self::Member => "  {prefix:<24} [{bar:30}] {pos}/{len} {msg}",
            Self::Stages => "{elapsed_precise} {msg} [{bar:40}] {pos}/{len}",
        }
    }
}

/// Bars on a terminal, lines in a log: what a person watching the command sees.
pub struct ProgressDisplay {
    mode: Mode,
    bars: MultiProgress,
}

impl ProgressDisplay {
    /// The display of a command, `quiet` or not, on this process's stderr.
    pub fn new(quiet: bool) -> Self {
        let mode = if quiet {
            Mode::Quiet
        } else if std::io::stderr().is_terminal() {
            Mode::Bars
        } else {
            Mode::Lines
        };
        let bars = match mode {
            Mode::Bars => MultiProgress::new(),
            Mode::Lines | Mode::Quiet => {
                MultiProgress::with_draw_target(ProgressDrawTarget::hidden())
            }
        };
        Self { mode, bars }
    }

    /// A new bar of `len` items, drawn only on a terminal.
    pub fn bar(&self, kind: Bar, len: u64) -> anyhow::Result<ProgressBar> {
        let style = ProgressStyle::with_template(kind.template())
            .context("progress style")?
            .progress_chars("=> ");
        Ok(self.bars.add(ProgressBar::new(len).with_style(style)))
    }

    /// Clears a bar and takes it off the display.
    pub fn remove(&self, bar: &ProgressBar) {
        bar.finish_and_clear();
        self.bars.remove(bar);
    }

    /// Whether the display is a log: events that a bar shows are written as lines.
    pub fn is_log(&self) -> bool {
        self.mode == Mode::Lines
    }

    /// A line for the person watching (not with `--quiet`), above the bars.
    pub fn say(&self, line: impl Show) {
        if self.mode != Mode::Quiet {
            self.warn(line);
        }
    }

    /// A line that stands for a bar's change in a log (only there).
    pub fn log(&self, line: impl Show) {
        if self.is_log() {
            eprintln!("{line}");
        }
    }

    /// A line printed even with `--quiet` (an interruption, a stop), above the bars.
    pub fn warn(&self, line: impl Show) {
        self.bars.suspend(|| eprintln!("{line}"));
    }
}
