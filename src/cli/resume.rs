//! `aec resume`: continue a run from its last checkpoint.

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::training::Trainer;
use anyhow::Context;

use super::Global;
use super::drive::drive;

#[derive(clap::Args)]
pub struct Args {
    /// The run directory.
    run: PathBuf,
    /// Stop (with a checkpoint) after this many iterations.
    #[arg(long)]
    stop: Option<u64>,
}

pub fn exec(Args { run, stop }: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let trainer = Trainer::resume(&run).with_context(|| format!("resuming {}", run.display()))?;
    // From its first line on, a signal stops the resumed run cleanly (a checkpoint and the
    // resume command), never at once without a word.
    global.signals.stop_cleanly();
    if !global.quiet {
        eprintln!(
            "aec resume: {} at iteration {} of {} (configuration {}, fingerprint {})",
            run.display(),
            trainer.iteration(),
            trainer.config().training.iterations,
            trainer.run_dir().config().display(),
            trainer.fingerprint()
        );
    }
    drive(trainer, stop, global)
}
