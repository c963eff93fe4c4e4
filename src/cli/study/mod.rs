//! `aec study ...`: run a study's members N at a time as child processes, show where it is,
//! write its report and its SLURM job arrays, run one member.

use std::path::Path;
use std::process::ExitCode;

use aec::experiment::study::{Study, StudyError, StudyOptions};

use super::Global;

mod child;
mod cost;
mod member;
mod message;
mod report;
mod run;
mod runner;
mod running;
mod slurm;
mod status;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: Command,
}

impl Args {
    /// Whether this is `aec study member`.
    pub fn is_member(&self) -> bool {
        matches!(self.command, Command::Member(_))
    }
}

/// The `aec study` subcommands.
#[derive(clap::Subcommand)]
enum Command {
    /// Run a study's members, N at a time: finished members are skipped, interrupted ones
    /// resume; kill it and run it again at any moment.
    Run(run::Args),
    /// Print where every member of a study directory is (exit code 3 if any is unfinished).
    Status(status::Args),
    /// Run one member of a study directory (what `study run` and the SLURM array tasks call).
    Member(member::Args),
    /// Write the study's report: DIR/report.md with its figures (Figures 3A, 5A, 5B, 8, the
    /// statistics between conditions, the section 3.1 numbers of the dictionaries).
    Report(report::Args),
    /// Write SLURM job arrays for a study (one task per member) and print how to submit them.
    Slurm(slurm::Args),
}

pub fn exec(args: Args, global: &Global) -> anyhow::Result<ExitCode> {
    match args.command {
        Command::Run(args) => run::exec(args, global),
        Command::Status(args) => status::exec(args, global),
        Command::Member(args) => member::exec(args, global),
        Command::Report(args) => report::exec(args, global),
        Command::Slurm(args) => slurm::exec(args, global),
    }
}

/// The short form of a study on the command line.
#[derive(clap::Args, Debug, Clone, Default)]
struct ShortForm {
    /// `training.iterations` of every trained member (a quick look: 100000).
    #[arg(long)]
    length: Option<u64>,
    /// Seeds 1..=N for every condition.
    #[arg(long)]
    seeds: Option<u64>,
    /// A configuration key for every member, after its presets: `--set testing.max_textures=10`
    /// (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl ShortForm {
    /// The study file at `path` with these options.
    fn load(&self, path: &Path) -> Result<Study, StudyError> {
        let mut options = StudyOptions {
            length: self.length,
            seeds: self.seeds,
            ..StudyOptions::default()
        };
        for assignment in &self.set {
            options.set_key(assignment)?;
        }
        Study::load(path, &options)
    }
}
