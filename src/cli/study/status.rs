//! `aec study status`: where every member of a study directory is.

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::study::{MemberKind, MemberState, Study};

use crate::cli::Global;

/// The exit code when some member has not finished.
const EXIT_UNFINISHED: u8 = 3;

#[derive(clap::Args)]
pub struct Args {
    /// The study directory.
    dir: PathBuf,
}

pub fn exec(Args { dir }: Args, _: &Global) -> anyhow::Result<ExitCode> {
    let study = Study::open(&dir)?;
    println!(
        "{:<28} {:<9} {:<9} {:>21} {:>16}",
        "member", "kind", "state", "iterations", "|vergence| deg"
    );
    let mut unfinished = 0;
    let mut counts = [0usize; 4];
    for m in &study.members {
        let s = study.status(&dir, m);
        let state = if s.state == MemberState::Partial && study.is_running(&dir, m) {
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
