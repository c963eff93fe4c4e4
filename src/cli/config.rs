//! `aec config`: print a complete, checked configuration.

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::ExperimentConfig;

use super::Global;

#[derive(clap::Args)]
pub struct Args {
    /// A configuration file (the keys it sets; every other key the paper's value).
    #[arg(conflicts_with = "preset")]
    file: Option<PathBuf>,
    /// A configuration built into the library instead of a file: `paper` (the paper's values)
    /// or `tiny` (trains in a second; for trying the machinery, it learns nothing).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(ExperimentConfig::PRESETS))]
    preset: Option<String>,
    /// Change a key after the file or preset, as `aec study run --set`: a dotted key and a
    /// TOML value, e.g. `--set training.iterations=1200`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

/// Prints the configuration as TOML with every key written out (what a run of it stores as
/// `config.toml`), after checking it as `aec train` does.
pub fn exec(Args { file, preset, set }: Args, _: &Global) -> anyhow::Result<ExitCode> {
    let (config, origin) = match (&file, &preset) {
        (Some(path), _) => (ExperimentConfig::read(path)?, path.display().to_string()),
        (None, Some(name)) => (ExperimentConfig::preset(name)?, format!("preset {name}")),
        (None, None) => (
            ExperimentConfig::default(),
            "the paper's defaults".to_owned(),
        ),
    };
    let config = config.with_assignments(&set, &format!("{origin} with --set"))?;
    print!("{}", config.config().to_toml()?);
    Ok(ExitCode::SUCCESS)
}
