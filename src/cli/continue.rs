//! `aec continue`: a new run from another run's model with a changed configuration.

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::continuation;
use aec::experiment::training::Trainer;
use anyhow::Context;

use super::Global;
use super::drive::drive;
use super::source::{SourceRun, overrides, set_key};

#[derive(clap::Args)]
pub struct Args {
    /// The run whose model the new run starts from.
    run: PathBuf,
    /// A configuration file of overrides laid on RUN's configuration, so what RUN changed
    /// stays changed unless set back (normal input after monocular deprivation sets the blur
    /// back to 0); it may not change what shapes or initialises the model (scales, atoms,
    /// joints, actions, policy, update delays, initialisations).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Training iterations of the new run (default: RUN's `training.iterations`).
    #[arg(long)]
    iterations: Option<u64>,
    /// Seed of the new run's random streams (default: RUN's seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Run directory to create.
    #[arg(long)]
    out: PathBuf,
    /// Stop (with a checkpoint) after this many iterations; `aec resume` continues.
    #[arg(long)]
    stop: Option<u64>,
}

pub fn exec(args: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let Args {
        run,
        config,
        iterations,
        seed,
        out,
        stop,
    } = args;
    let source = SourceRun::open(&run)?;
    let mut layer = overrides(config.as_deref())?;
    if let Some(n) = iterations {
        let n = i64::try_from(n).context("--iterations is too large")?;
        set_key(
            &mut layer,
            "training",
            "iterations",
            toml::Value::Integer(n),
        );
    }
    let origin = config
        .as_deref()
        .map_or_else(|| "--iterations".to_owned(), |p| p.display().to_string());
    let config = continuation::continuation_config(&source.config, &layer, &origin)?;
    let seed = match seed {
        Some(seed) => seed,
        None => source.dir.read_seed()?,
    };
    if !global.quiet {
        let changed = source.config.config().changed_keys(config.config())?;
        eprintln!(
            "aec continue: the model of {} with {}; {} iterations, seed {seed} -> {}",
            run.display(),
            if changed.is_empty() {
                "its configuration unchanged".to_owned()
            } else {
                format!("{} changed", changed.join(", "))
            },
            config.config().training.iterations,
            out.display()
        );
        if let Some(note) = source.unfinished_note("continued") {
            eprintln!("{note}");
        }
    }
    let trainer = Trainer::continue_from(&run, &out, config, seed)
        .with_context(|| format!("continuing {} into {}", run.display(), out.display()))?;
    drive(trainer, stop, global)
}
