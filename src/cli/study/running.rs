//! A running member as `aec study run` sees it: its process, its bar, what it last said and its
//! pace.

use std::fmt::Write as _;
use std::time::Instant;

use indicatif::ProgressBar;

use super::child::Child;
use super::message::Message;
use crate::cli::pace::Pace;

/// What a running member last said.
#[derive(Debug, Clone, Default)]
pub struct Said {
    /// Its iteration.
    pub iteration: u64,
    /// Its `training.iterations`.
    pub total: u64,
    /// The test point under way: (iteration, trials).
    pub testing: Option<(u64, usize)>,
    /// The last test point's iteration and median vergence error.
    pub last_test: Option<(u64, f64)>,
    /// Test points done, counted from where it resumed.
    pub tests_done: u64,
}

impl Said {
    /// Takes in a message.
    fn apply(&mut self, message: Message) {
        match message {
            Message::Progress { iteration, total } => {
                self.iteration = iteration;
                self.total = total;
                self.testing = None;
            }
            Message::TestStarted { iteration, trials } => {
                self.testing = Some((iteration, trials));
            }
            Message::TestDone {
                iteration,
                vergence,
                ..
            } => {
                self.testing = None;
                self.tests_done += 1;
                self.last_test = Some((iteration, vergence));
            }
        }
    }
}

/// A member the runner started.
pub struct Running {
    /// Its index among the study's members.
    pub index: usize,
    /// Its process.
    pub child: Child,
    /// When it started.
    pub started: Instant,
    /// Its bar.
    pub bar: ProgressBar,
    /// What it last said.
    pub said: Said,
    /// Its training and test points timed apart, for the study's ETA.
    pub pace: Pace,
    /// Whether it sent a line that is no message (reported once).
    pub garbled: bool,
}

impl Running {
    /// Takes in a message the member sent at `now`.
    pub fn hear(&mut self, message: Message, now: Instant) {
        let (testing, tested) = (self.said.testing.is_some(), self.said.tests_done);
        self.said.apply(message);
        if self.said.tests_done > tested {
            self.pace.test_done(now);
        } else if self.said.testing.is_some() && !testing {
            self.pace.test_started(now);
        }
    }

    /// Shows what the member last said on its bar.
    pub fn update_bar(&self) {
        let said = &self.said;
        if said.total > 0 {
            self.bar.set_length(said.total);
            self.bar.set_position(said.iteration);
        }
        let mut message = String::new();
        if let Some((it, trials)) = said.testing {
            let _ = write!(message, "testing at {it} ({trials} trials)");
        } else if let Some((it, v)) = said.last_test {
            let _ = write!(message, "|vergence| {v:.3} deg at {it}");
        }
        self.bar.set_message(message);
    }
}
