//! What the tests of the `aec` binary share: the binary, fresh scratch directories, the
//! command line as a user types it, and signals.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// The `aec` binary of this build.
pub const AEC: &str = env!("CARGO_BIN_EXE_aec");

/// An empty scratch directory `aec-<topic>-<name>-<pid>` (removed first if a run left it).
pub fn fresh_dir(topic: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-{topic}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `aec ARGS` with no standard input (as from a batch script).
pub fn aec(args: &[&str]) -> Command {
    let mut command = Command::new(AEC);
    command.args(args).stdin(Stdio::null());
    command
}

/// What `aec ARGS` printed and its status.
pub fn output(args: &[&str]) -> Output {
    aec(args).output().expect("spawn aec")
}

/// `p` as a command-line argument.
pub fn path(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Sends the signal `name` (`TERM`, `KILL`, ...) to the process `pid`.
pub fn signal(pid: u32, name: &str) {
    let status = Command::new("kill")
        .args([&format!("-{name}"), &pid.to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
}
