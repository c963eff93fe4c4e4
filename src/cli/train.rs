//! `aec train`: start a new run.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use aec::experiment::testing;
use aec::experiment::training::Trainer;
use aec::experiment::{ExperimentConfig, ValidConfig};
use anyhow::Context;

use super::Global;
use super::drive::drive;
use super::source::absolute_folder;

#[derive(clap::Args)]
pub struct Args {
    /// Configuration file (defaults to the paper's values).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run directory to create.
    #[arg(long)]
    out: PathBuf,
    /// Stop (with a checkpoint) after this many iterations; `aec resume` continues.
    #[arg(long)]
    stop: Option<u64>,
    /// A folder of PNG/JPEG images to use instead of the procedural textures (sets
    /// `textures.folder`), split into disjoint training and test sets.
    #[arg(long)]
    textures: Option<PathBuf>,
}

pub fn exec(args: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let Args {
        config,
        seed,
        out,
        stop,
        textures,
    } = args;
    let (mut config, origin) = match &config {
        Some(path) => (ExperimentConfig::read(path)?, path.display().to_string()),
        None => (
            ExperimentConfig::default(),
            "no --config: the paper's defaults".to_owned(),
        ),
    };
    if let Some(folder) = textures {
        config.textures.folder = Some(absolute_folder(&folder)?);
    }
    let config = config.check()?;
    if !global.quiet {
        eprintln!("{}", describe_start(&config, &origin, seed, &out));
    }
    let trainer = Trainer::start(&out, config, seed)
        .with_context(|| format!("starting {}", out.display()))?;
    drive(trainer, stop, global)
}

/// The first line of `aec train`: which configuration, how long, where.
fn describe_start(valid: &ValidConfig, origin: &str, seed: u64, out: &Path) -> String {
    let config = valid.config();
    let t = &config.training;
    let paper = if *config == ExperimentConfig::default() {
        " (every value the paper's default)"
    } else {
        ""
    };
    let textures = match &config.textures.folder {
        Some(folder) => format!("images from {}", folder.display()),
        None => "procedural textures".to_owned(),
    };
    format!(
        "aec train: {origin}{paper}; {} iterations in intervals of {}, {} test points of {} \
         trials; {} training / {} test {textures}; seed {seed} -> {}",
        t.iterations,
        t.interval,
        t.test_points + 1,
        testing::trial_count(valid, config.textures.test),
        config.textures.train,
        config.textures.test,
        out.display()
    )
}
