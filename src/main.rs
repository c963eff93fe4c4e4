//! `aec`: train, resume and test Active Efficient Coding agents from the command line. The
//! commands are in [`cli`]; this file parses, dispatches and reports errors.

use std::process::ExitCode;

use clap::Parser;

mod cli;

fn main() -> ExitCode {
    let cli = cli::Cli::parse();
    if cli.dies_of_sigpipe() {
        cli::stdout::restore_sigpipe();
    }
    cli::stdout::report_failed_prints();
    let signals = match cli::Signals::install() {
        Ok(signals) => signals,
        Err(e) => {
            report(&e);
            return ExitCode::FAILURE;
        }
    };
    // The commands run on a worker of the rayon pool (RAYON_NUM_THREADS threads, default the
    // cores), so that the agent's eyes and scales run in parallel (aec-experiment's
    // `agent::join`).
    let outcome = match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool.install(|| cli.exec(&signals)),
        Err(e) => Err(anyhow::Error::new(e).context("starting the thread pool")),
    };
    match outcome {
        Ok(code) => code,
        Err(e) => {
            report(&e);
            ExitCode::FAILURE
        }
    }
}

/// Prints an error and the causes that add something to it: a library error often repeats its
/// source's message, and a user's mistake needs no backtrace (even with `RUST_BACKTRACE=1`).
fn report(error: &anyhow::Error) {
    eprintln!("error: {error}");
    let mut shown = error.to_string();
    for cause in error.chain().skip(1) {
        let text = cause.to_string();
        if !shown.contains(&text) {
            eprintln!("  caused by: {text}");
            shown.push_str(&text);
        }
    }
}
