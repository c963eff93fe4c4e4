//! `aec study member`: run one member of a study directory (what `study run` and the SLURM
//! array tasks call).

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::ExperimentError;
use aec::experiment::run_dir::RunDirError;
use aec::experiment::study::{Member, MemberEnd, Study, StudyError};
use aec::experiment::training::Progress;

use super::message::Message;
use crate::cli::Global;

/// The exit code when another process runs the member.
pub const EXIT_BUSY: u8 = 75;

#[derive(clap::Args)]
pub struct Args {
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
}

pub fn exec(args: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let Global { quiet, signals } = *global;
    let dir = &args.dir;
    let study = Study::open(dir)?;
    let no_such = |name: String| StudyError::NoSuchMember {
        path: dir.clone(),
        member: name,
    };
    let chosen: &Member = match (args.id, args.train, args.evaluate) {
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
    // The messages go to the parent's pipe; when the parent is gone (killed), writing fails
    // and the member goes on alone, to its checkpoints and its end.
    let mut parent = args.progress.then(std::io::stdout);
    let mut observer = |event: Progress| {
        if let Some(out) = &mut parent {
            if Message::of(&event).send(out).is_err() {
                parent = None;
            }
        } else if !args.progress
            && !quiet
            && let Progress::TestDone(s) = event
        {
            eprintln!(
                "test at {}: |vergence| {:.3} deg, |pan| {:.3}, |tilt| {:.3} deg/it (medians)",
                s.iteration, s.vergence.median, s.pan.median, s.tilt.median
            );
        }
    };
    signals.stop_cleanly();
    match study.run_member(dir, chosen, &signals.raised, &mut observer) {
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
            if matches!(*source, ExperimentError::RunDir(RunDirError::Locked { .. })) =>
        {
            eprintln!("{member}: {source}");
            Ok(ExitCode::from(EXIT_BUSY))
        }
        Err(e) => Err(e.into()),
    }
}
