//! A member's process as `aec study run` starts it: its own process group (a Ctrl-C reaches
//! only the parent, which forwards one SIGTERM), its stderr appended to its log, its stdout
//! the pipe of its [`Message`]s.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::sync::mpsc::Sender;
use std::thread::JoinHandle;

use aec::experiment::study::Member;
use anyhow::Context;

use super::message::Message;

/// What a member's reader thread passes on: the member's index and a message, or the error of a
/// line that is none.
pub type Heard = (usize, anyhow::Result<Message>);

/// A running member process.
pub struct Child {
    process: std::process::Child,
    /// The thread that reads the member's stdout; it ends when the member does.
    reader: Option<JoinHandle<()>>,
}

impl Child {
    /// Starts `exe study member ROOT ID --progress` for the member `index`, with
    /// `RAYON_NUM_THREADS` set to `threads` if given; its messages go to `heard`.
    pub fn spawn(
        exe: &Path,
        root: &Path,
        (index, member): (usize, &Member),
        log: &Path,
        threads: Option<usize>,
        heard: &Sender<Heard>,
    ) -> anyhow::Result<Self> {
        let log_file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(log)
            .with_context(|| format!("opening {}", log.display()))?;
        let mut command = Command::new(exe);
        command
            .arg("study")
            .arg("member")
            .arg(root)
            .arg(member.id())
            .arg("--progress")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(log_file));
        if let Some(threads) = threads {
            command.env("RAYON_NUM_THREADS", threads.to_string());
        }
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt;
            command.process_group(0);
        }
        let mut process = command
            .spawn()
            .with_context(|| format!("starting {} for {}", exe.display(), member.id()))?;
        let reader = process.stdout.take().map(|stdout| {
            let heard = heard.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                    if heard.send((index, Message::parse(&line))).is_err() {
                        break;
                    }
                }
            })
        });
        Ok(Self { process, reader })
    }

    /// The member's exit status once it has ended; its last messages have then been passed on.
    pub fn try_wait(&mut self) -> anyhow::Result<Option<ExitStatus>> {
        let status = self.process.try_wait().context("waiting for a member")?;
        if status.is_some()
            && let Some(reader) = self.reader.take()
        {
            // The reader ends at the end of the member's stdout.
            let _ = reader.join();
        }
        Ok(status)
    }

    /// Asks the member to checkpoint and stop.
    pub fn terminate(&self) {
        #[cfg(unix)]
        if let Ok(pid) = libc::pid_t::try_from(self.process.id()) {
            // SAFETY: kill(2) with a child's PID and a valid signal number has no memory
            // effects.
            unsafe {
                libc::kill(pid, libc::SIGTERM);
            }
        }
    }
}

/// The last `n` non-empty lines of a log, joined.
pub fn log_tail(path: &Path, n: usize) -> String {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join(" | ")
}
