//! The `aec` command line, laid out like cargo's: one module per subcommand, each with its
//! `Args` (clap derive) and an `exec(args, &Global) -> Result<ExitCode>`. Adding a subcommand
//! is a new module, a variant of [`Command`] and a line of [`Command::exec`].

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod analysis;
mod config;
mod r#continue;
mod drive;
mod evaluate;
mod export;
mod figures;
mod pace;
mod progress;
mod replay;
mod resume;
mod signals;
mod source;
pub mod stdout;
mod study;
mod test;
mod train;

pub use signals::Signals;

#[derive(Parser)]
#[command(
    name = "aec",
    version,
    about = "Active Efficient Coding (Lelais et al. 2019): train and test agents, draw figures, export runs"
)]
pub struct Cli {
    /// Print nothing but errors and the final run directory.
    #[arg(long, short, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

/// What every command gets besides its own flags.
pub struct Global<'a> {
    /// `--quiet`.
    pub quiet: bool,
    /// SIGINT and SIGTERM.
    pub signals: &'a Signals,
}

#[derive(Subcommand)]
enum Command {
    /// Start a new run: train with the testing protocol at every test point.
    Train(train::Args),
    /// Continue a run from its last checkpoint.
    Resume(resume::Args),
    /// Start a new run from another run's model (its latest checkpoint: dictionaries, learner
    /// weights, feature mean) with a changed configuration, e.g. normal input after monocular
    /// deprivation; `aec resume` continues it like any run.
    Continue(r#continue::Args),
    /// Print the test results of a run or of an evaluation (`aec evaluate`).
    Test(test::Args),
    /// Draw the paper's figures 3-10 and write the tuning numbers of section 3.1 from a run;
    /// with --compare, figures 5B and 8 (final test errors) from several runs.
    Figures(figures::Args),
    /// Test a trained run's model under other conditions (a sphere, another stimulus width,
    /// photographs): the testing protocol with the overrides, into a directory of its own.
    Evaluate(evaluate::Args),
    /// Studies: the paper's experiments as conditions x seeds (`studies/*.toml`), run here N at
    /// a time or as SLURM job arrays, with one report.
    Study(study::Args),
    /// Write a run's dictionaries (initial and final), test table and metrics as NumPy .npy
    /// files, with a manifest.json naming shapes and columns.
    Export(export::Args),
    /// Animate test trials of a run as a GIF (the paper's Videos 1 and 2): both eyes' views
    /// with the scales' windows, their red/cyan anaglyph, each scale's reconstruction, and the
    /// errors and actions over the trial; --compare puts the untrained agent or another run
    /// beside it.
    Replay(replay::Args),
    /// Print a complete configuration as TOML, checked: the paper's defaults, a preset
    /// (`--preset tiny`) or a file, with `--set key=value` changes; every key is written out,
    /// with the value a run of it uses.
    Config(config::Args),
}

impl Command {
    fn exec(self, global: &Global) -> anyhow::Result<ExitCode> {
        match self {
            Self::Train(args) => train::exec(args, global),
            Self::Resume(args) => resume::exec(args, global),
            Self::Continue(args) => r#continue::exec(args, global),
            Self::Test(args) => test::exec(args, global),
            Self::Figures(args) => figures::exec(args, global),
            Self::Evaluate(args) => evaluate::exec(args, global),
            Self::Study(args) => study::exec(args, global),
            Self::Export(args) => export::exec(args, global),
            Self::Replay(args) => replay::exec(args, global),
            Self::Config(args) => config::exec(args, global),
        }
    }
}

impl Cli {
    /// Whether a closed stdout should end the process as it ends other Unix tools (SIGPIPE,
    /// exit 141): every command but a study member, whose stdout is its parent's pipe and which
    /// must go on to its next checkpoint when the parent is gone.
    pub fn dies_of_sigpipe(&self) -> bool {
        !matches!(&self.command, Command::Study(args) if args.is_member())
    }

    /// Runs the command.
    pub fn exec(self, signals: &Signals) -> anyhow::Result<ExitCode> {
        let global = Global {
            quiet: self.quiet,
            signals,
        };
        self.command.exec(&global)
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_well_formed() {
        super::Cli::command().debug_assert();
    }
}
