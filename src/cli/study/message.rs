//! What a member (`aec study member --progress`) tells `aec study run`: one JSON object per
//! line on its stdout, `{"kind":"progress","iteration":400,"total":1000}`.

use std::io::{self, Write};

use aec::experiment::training::Progress;
use anyhow::Context;
use serde::{Deserialize, Serialize};

/// A member's progress, as its parent reads it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Message {
    /// Training reached `iteration` of `total`.
    Progress {
        /// Iterations done.
        iteration: u64,
        /// The member's `training.iterations`.
        total: u64,
    },
    /// The test point at `iteration` began.
    TestStarted {
        /// Its iteration.
        iteration: u64,
        /// Its trials.
        trials: usize,
    },
    /// The test point at `iteration` ended with these medians of the absolute errors.
    TestDone {
        /// Its iteration.
        iteration: u64,
        /// Vergence error, degrees.
        vergence: f64,
        /// Pan velocity error, degrees per iteration.
        pan: f64,
        /// Tilt velocity error, degrees per iteration.
        tilt: f64,
    },
}

impl Message {
    /// The message of a training event.
    pub fn of(event: &Progress) -> Self {
        match *event {
            Progress::Training { iteration, total }
            | Progress::Checkpoint {
                iteration, total, ..
            } => Self::Progress { iteration, total },
            Progress::TestStarted { iteration, trials } => Self::TestStarted { iteration, trials },
            Progress::TestDone(ref s) => Self::TestDone {
                iteration: s.iteration,
                vergence: s.vergence.median,
                pan: s.pan.median,
                tilt: s.tilt.median,
            },
        }
    }

    /// Writes the message as one line and flushes it (the parent reads it as it comes).
    pub fn send(&self, out: &mut impl Write) -> io::Result<()> {
        let mut line = serde_json::to_vec(self)?;
        line.push(b'\n');
        out.write_all(&line)?;
        out.flush()
    }

    /// Reads a line a member wrote; a line that is no message (another `aec` version, a stray
    /// print) is an error naming it.
    pub fn parse(line: &str) -> anyhow::Result<Self> {
        serde_json::from_str(line).with_context(|| format!("unreadable progress message {line:?}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_reads_back_as_it_was_sent() {
        let messages = [
            Message::Progress {
                iteration: 400,
                total: 1000,
            },
            Message::TestStarted {
                iteration: 500,
                trials: 216,
            },
            Message::TestDone {
                iteration: 500,
                vergence: 0.123_456_789_012_345_67,
                pan: 1.0 / 3.0,
                tilt: 2.5e-7,
            },
        ];
        let mut out = Vec::new();
        for m in &messages {
            m.send(&mut out).expect("send to a Vec");
        }
        let text = String::from_utf8(out).expect("UTF-8");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            r#"{"kind":"progress","iteration":400,"total":1000}"#
        );
        assert!(
            lines[2].starts_with(r#"{"kind":"test_done","#),
            "{}",
            lines[2]
        );
        let back: Vec<Message> = lines
            .iter()
            .map(|l| Message::parse(l).expect("a message"))
            .collect();
        assert_eq!(back, messages);
    }

    #[test]
    fn a_malformed_line_is_an_error_naming_it() {
        for line in [
            "progress 400 1000",
            r#"{"kind":"progress","iteration":400}"#,
            r#"{"kind":"restarted","iteration":400}"#,
            r#"{"kind":"progress","iteration":-1,"total":1000}"#,
            r#"{"kind":"progress","iteration":4"#,
            "",
        ] {
            let e = Message::parse(line).expect_err(line);
            assert!(e.to_string().contains(&format!("{line:?}")), "{e}");
            assert_eq!(e.chain().count(), 2, "the JSON error is kept: {e:#}");
        }
    }
}
