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
    /// Whether it sent a line that is no message.
    garbled: bool,
}

impl Said {
    /// A member that starts at `iteration` of `total` with `tests_done` test points done.
    pub fn resumed_at(iteration: u64, total: u64, tests_done: u64) -> Self {
        Self {
            iteration,
            total,
            tests_done,
            ..Self::default()
        }
    }

    /// Takes in what the member sent: a message, or the error of a line that is none, which is
    /// handed back the first time (to be reported once) and changes nothing.
    fn take(&mut self, heard: anyhow::Result<Message>) -> Option<anyhow::Error> {
        let message = match heard {
            Ok(message) => message,
            Err(e) => return (!std::mem::replace(&mut self.garbled, true)).then_some(e),
        };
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
        None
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
}

impl Running {
    /// Takes in what the member sent at `now`; the error of its first line that is no
    /// message, to be reported.
    pub fn hear(&mut self, heard: anyhow::Result<Message>, now: Instant) -> Option<anyhow::Error> {
        let (testing, tested) = (self.said.testing.is_some(), self.said.tests_done);
        let unreadable = self.said.take(heard);
        if self.said.tests_done > tested {
            self.pace.test_done(now);
        } else if self.said.testing.is_some() && !testing {
            self.pace.test_started(now);
        }
        unreadable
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_unreadable_line_is_reported_once_and_changes_nothing() {
        let mut said = Said::default();
        let heard = |line: &str| Message::parse(line);
        assert!(
            said.take(heard(r#"{"kind":"progress","iteration":400,"total":1000}"#))
                .is_none()
        );
        assert!(
            said.take(heard(
                r#"{"kind":"test_started","iteration":500,"trials":8}"#
            ))
            .is_none()
        );
        let first = said.take(heard("progress 600 1000"));
        assert!(
            first.is_some_and(|e| e.to_string().contains("progress 600 1000")),
            "the first unreadable line is handed back"
        );
        assert!(said.take(heard("{")).is_none(), "reported once");
        assert_eq!((said.iteration, said.total), (400, 1000));
        assert_eq!(said.testing, Some((500, 8)));
        let done = r#"{"kind":"test_done","iteration":500,"vergence":0.25,"pan":1.0,"tilt":0.5}"#;
        assert!(said.take(heard(done)).is_none());
        assert_eq!(said.testing, None);
        assert_eq!(said.tests_done, 1);
        assert_eq!(said.last_test, Some((500, 0.25)));
    }
}
