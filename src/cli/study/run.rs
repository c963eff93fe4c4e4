//! `aec study run`: a study's members N at a time; finished members are skipped, interrupted
//! ones resume.

use std::path::PathBuf;
use std::process::ExitCode;

use super::ShortForm;
use super::runner::Runner;
use crate::cli::Global;

/// The order in which `aec study run` starts trained members.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
enum Order {
    /// Condition by condition, as the study file lists them.
    Study,
    /// Seed by seed: every condition's first seed, then every second seed, ...
    Seeds,
}

#[derive(clap::Args)]
pub struct Args {
    /// The study file (`studies/*.toml`).
    study: PathBuf,
    /// The study directory (members in DIR/<condition>/seed-<n>).
    #[arg(long)]
    out: PathBuf,
    /// Members at a time (default: the number of cores). Each member gets the cores
    /// divided by the jobs as its threads (`RAYON_NUM_THREADS`, unless that is set), so
    /// that the members do not oversubscribe the machine.
    #[arg(long)]
    jobs: Option<usize>,
    /// The order of the trained members: `study` (condition by condition) or `seeds`
    /// (seed 1 of every condition first, then seed 2, ...: a study stopped early has every
    /// condition).
    #[arg(long, value_enum, default_value_t = Order::Study)]
    order: Order,
    /// Run only the members that match (`condition/seed-n`, `*` for any characters:
    /// `--only 'strabismus-*/seed-2'`), with the members they start from; repeatable.
    #[arg(long, value_name = "PATTERN")]
    only: Vec<String>,
    #[command(flatten)]
    short: ShortForm,
}

pub fn exec(args: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let study = args.short.load(&args.study)?.store(&args.out)?;
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let only: Option<Vec<String>> = (!args.only.is_empty())
        .then(|| study.select(&args.only))
        .transpose()?
        .map(|members| members.iter().map(|m| m.id()).collect());
    let mut runner = Runner::new(study, args.out, jobs, global.quiet)?;
    if let Some(ids) = &only {
        runner.only(ids);
    }
    if args.order == Order::Seeds {
        runner.order_by_seed();
    }
    runner.run(global.signals)
}
