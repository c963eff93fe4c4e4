//! Runs a trainer to its end, its `--stop` or a signal, showing its progress: what `aec train`,
//! `resume` and `continue` share once their trainer is built.

use std::process::ExitCode;
use std::sync::Arc;

use aec::experiment::slurm::shell_quote;
use aec::experiment::training::{Progress as Event, RunEnd, Trainer, WindowMeans};

use super::Global;
use super::pace::RunPace;
use super::progress::{Bar, ProgressDisplay};
use super::test::print_table;

/// Trains until the run ends, stops at the interval boundary of `stop`, or a signal stops it
/// with a checkpoint (exit code 128 + the signal).
pub fn drive(mut trainer: Trainer, stop: Option<u64>, global: &Global) -> anyhow::Result<ExitCode> {
    let Global { quiet, signals } = *global;
    signals.stop_cleanly();
    trainer.set_interrupt_flag(Arc::clone(&signals.raised));
    let display = ProgressDisplay::new(quiet);
    let total = trainer.config().training.iterations;
    if let Some(requested) = stop {
        let boundary = trainer.stop_boundary(requested);
        if boundary != requested {
            display.say(format!(
                "note: --stop {requested} is not an interval boundary (training.interval = {}): \
                 stopping at {boundary}",
                trainer.config().training.interval
            ));
        }
    }
    let bar = display.bar(Bar::Run, total)?;
    bar.set_position(trainer.iteration());
    let first = trainer.iteration();
    let end = stop.map_or(total, |s| trainer.stop_boundary(s));
    let mut pace = RunPace::new(first, end, trainer.test_iterations());
    let end = trainer.run(stop, &mut |event| match event {
        Event::Training { iteration, .. } => {
            bar.set_position(iteration);
            bar.set_prefix(pace.describe(iteration));
        }
        // A checkpoint where this process started (the test point before training) says
        // nothing new.
        Event::Checkpoint {
            iteration,
            total,
            window,
        } if iteration > first => display.log(plain_progress(iteration, total, &pace, window)),
        Event::Checkpoint { .. } => {}
        Event::TestStarted { iteration, trials } => {
            pace.test_started();
            bar.set_message(format!("testing at {iteration} ({trials} trials)"));
            display.log(format!("test at {iteration}: {trials} trials ..."));
        }
        Event::TestDone(s) => {
            let took = pace.test_done();
            bar.set_message("");
            display.say(format!(
                "test at {:>7}: |vergence| {:.3} deg, |pan| {:.3}, |tilt| {:.3} deg/it (medians; \
                 {:.0} s)",
                s.iteration,
                s.vergence.median,
                s.pan.median,
                s.tilt.median,
                took.as_secs_f64()
            ));
        }
    })?;
    bar.set_position(trainer.iteration());
    display.remove(&bar);
    let root = trainer.run_dir().root().display().to_string();
    let code = match end {
        RunEnd::Finished => {
            // The log's last line: every file is written (the kill campaign places its last
            // kill by it, before the table reaches stdout).
            display.log(format!("finished at iteration {total} of {total}"));
            if !quiet {
                print_table(trainer.test_summaries(), trainer.test_trials().len());
            }
            ExitCode::SUCCESS
        }
        RunEnd::Stopped { iteration } => {
            display.say(format!(
                "stopped at iteration {iteration} of {total} with a checkpoint; continue with: \
                 aec resume {}",
                shell_quote(&root)
            ));
            ExitCode::SUCCESS
        }
        RunEnd::Interrupted { iteration } => {
            display.warn(format!(
                "interrupted at iteration {iteration} of {total}: checkpoint written; continue \
                 with: aec resume {}",
                shell_quote(&root)
            ));
            signals.exit_code()
        }
    };
    println!("{root}");
    Ok(code)
}

/// One line of progress for a log (stderr not a terminal): where, how fast, the last window.
fn plain_progress(
    iteration: u64,
    total: u64,
    pace: &RunPace,
    window: Option<WindowMeans>,
) -> String {
    let mut line = format!(
        "iteration {iteration}/{total} ({:.1} %), {}",
        100.0 * iteration as f64 / total.max(1) as f64,
        pace.describe(iteration)
    );
    if let Some(w) = window {
        line.push_str(&format!(
            "; window to {}: reconstruction {:.4}, |vergence| {:.3} deg, |pan| {:.3}, |tilt| \
             {:.3} deg/it",
            w.iteration, w.reconstruction, w.vergence, w.pan, w.tilt
        ));
    }
    line
}
