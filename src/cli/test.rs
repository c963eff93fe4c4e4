//! `aec test`: the test table of a run or of an evaluation, and the table every command prints.

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::run_data::{RunResults, TestRow};
use aec::experiment::run_dir::RunDir;
use aec::experiment::summary::{Quartiles, quartiles};
use aec::experiment::testing::{self, TestSummary};
use aec::experiment::training::TrainingState;
use aec::experiment::{continuation, evaluation};
use anyhow::Context;

use super::Global;

#[derive(clap::Args)]
pub struct Args {
    /// The run or evaluation directory.
    run: PathBuf,
    /// Also print the medians of the last test point's trials texture by texture.
    #[arg(long)]
    by_texture: bool,
}

/// Reads the run (its checkpoint's summaries) or the evaluation only (a run being trained can
/// be looked at) and checks it as every reader checks.
pub fn exec(Args { run, by_texture }: Args, _: &Global) -> anyhow::Result<ExitCode> {
    let dir = RunDir::open(&run)?;
    let checkpoint = dir.checkpoint();
    let is_evaluation = evaluation::record_path(&run).exists() || evaluation::is_unfinished(&run);
    if !is_evaluation && !checkpoint.exists() {
        anyhow::bail!(
            "{} has no checkpoint yet: the run has not finished its first test point",
            run.display()
        );
    }
    let results = RunResults::open(&run)?;
    let trials = testing::trial_count(&results.config, results.config.config().textures.test);
    match &results.evaluation {
        Some(record) => {
            println!(
                "evaluation of {} at iteration {} ({} trials)",
                record.source.display(),
                record.source_iteration,
                record.trials
            );
            // From the trials (`tests.csv`, checked against the record's digest), not from
            // the record's own summary.
            let summary = results
                .tests
                .summary(record.source_iteration)
                .with_context(|| format!("{}", results.dir.tests().display()))?;
            print_table(&[summary], record.trials);
        }
        None => {
            if let Some(from) = continuation::read_record(&run)? {
                println!(
                    "continued from {} at iteration {} (fingerprint {}); iterations below count \
                     from the continuation's start",
                    from.source.display(),
                    from.source_iteration,
                    from.source_fingerprint
                );
            }
            print_table(&TrainingState::load(&checkpoint)?.tests, trials);
        }
    }
    if by_texture {
        print_by_texture(&results.tests.last());
    }
    Ok(ExitCode::SUCCESS)
}

/// The medians of one test point's trials, texture by texture.
fn print_by_texture(last: &[TestRow]) {
    let mut textures: Vec<usize> = last.iter().map(|r| r.texture).collect();
    textures.sort_unstable();
    textures.dedup();
    let iteration = last.first().map_or(0, |r| r.iteration);
    println!(
        "medians by test texture at iteration {iteration} (texture: index among the test \
         textures)"
    );
    println!(
        "{:>9}  {:>7}  {:>14}  {:>12}  {:>13}",
        "texture", "trials", "|vergence| deg", "|pan| deg/it", "|tilt| deg/it"
    );
    for texture in textures {
        let rows: Vec<_> = last.iter().filter(|r| r.texture == texture).collect();
        let median = |f: fn(&TestRow) -> f64| {
            let values: Vec<f64> = rows.iter().map(|r| f(r).abs()).collect();
            quartiles(&values).map_or_else(|_| "-".to_owned(), |q| format!("{:.3}", q.median))
        };
        println!(
            "{texture:>9}  {:>7}  {:>14}  {:>12}  {:>13}",
            rows.len(),
            median(|r| r.vergence_error),
            median(|r| r.pan_error),
            median(|r| r.tilt_error)
        );
    }
}

/// The test table: per test point, the quartiles of the absolute errors of the trials.
pub fn print_table(tests: &[TestSummary], trials: usize) {
    println!(
        "each cell: median [first quartile, third quartile] of the absolute error at the last \
         iteration of the {trials} test trials"
    );
    println!(
        "{:>9}  {:>22}  {:>22}  {:>22}",
        "iteration", "|vergence| deg", "|pan| deg/it", "|tilt| deg/it"
    );
    for s in tests {
        let cell = |q: &Quartiles| format!("{:.3} [{:.3}, {:.3}]", q.median, q.q1, q.q3);
        println!(
            "{:>9}  {:>22}  {:>22}  {:>22}",
            s.iteration,
            cell(&s.vergence),
            cell(&s.pan),
            cell(&s.tilt)
        );
    }
}
