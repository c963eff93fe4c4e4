//! `aec evaluate`: a trained run's model tested under other conditions, into a directory of its
//! own.

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::evaluation::{self, EvaluationEnd, EvaluationRecord};
use aec::experiment::run_dir::RunDir;
use aec::experiment::testing;

use super::Global;
use super::source::{SourceRun, absolute_folder, overrides, set_key};
use super::test::print_table;

#[derive(clap::Args)]
pub struct Args {
    /// The trained run.
    run: PathBuf,
    /// A configuration file of overrides (like a preset); it may change world.stimulus,
    /// world.background, textures, testing and draw.
    #[arg(long)]
    config: Option<PathBuf>,
    /// A folder of PNG/JPEG images to test on (sets `textures.folder`).
    #[arg(long)]
    textures: Option<PathBuf>,
    /// The evaluation's directory.
    #[arg(long)]
    out: PathBuf,
}

pub fn exec(args: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let Args {
        run,
        config,
        textures,
        out,
    } = args;
    let Global { quiet, signals } = *global;
    let source = SourceRun::open(&run)?;
    let mut layer = overrides(config.as_deref())?;
    if let Some(folder) = textures {
        let folder = absolute_folder(&folder)?;
        let folder = toml::Value::String(folder.to_string_lossy().into_owned());
        set_key(&mut layer, "textures", "folder", folder);
    }
    let origin = config
        .as_deref()
        .map_or_else(|| "--textures".to_owned(), |p| p.display().to_string());
    let config = evaluation::evaluation_config(&source.config, &layer, &origin)?;
    let trials = testing::trial_count(&config, config.config().textures.test);
    if !quiet {
        eprintln!(
            "aec evaluate: the model of {} tested with {origin}: {trials} trials -> {}",
            run.display(),
            out.display()
        );
        if let Some(note) = source.unfinished_note("tested") {
            eprintln!("{note}");
        }
    }
    signals.stop_cleanly();
    match evaluation::evaluate(&run, config, &out, &signals.raised)? {
        EvaluationEnd::Finished(record) => {
            if !quiet {
                print_table(std::slice::from_ref(&record.summary), record.trials);
            }
            println!("{}", out.display());
            Ok(ExitCode::SUCCESS)
        }
        EvaluationEnd::Interrupted => {
            eprintln!("interrupted: nothing kept; run the same command again");
            Ok(signals.exit_code())
        }
    }
}

/// What a reader of an evaluation reads from where: its tests, the source run's model.
pub fn describe(record: &EvaluationRecord, model_dir: &RunDir) -> String {
    format!(
        "an evaluation: test trials from its tests.csv, dictionaries from {} (iteration {}, \
         fingerprint {} as the evaluation records)",
        model_dir.checkpoint().display(),
        record.source_iteration,
        record.source_fingerprint
    )
}
