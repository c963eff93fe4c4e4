//! `aec study report`: the study's report with its figures.

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::study::Study;
use aec::figures::report::{ReportOptions, ReportProgress, write_study_report};
use anyhow::Context;

use crate::cli::Global;
use crate::cli::analysis::{GaborFitArgs, RearingArgs};
use crate::cli::progress::{Bar, ProgressDisplay};

#[derive(clap::Args)]
// The fit flags are shared with `aec figures`; here the help says what matters for a study.
#[command(mut_arg("fit_starts", |a| a.help(
    "Levenberg-Marquardt starts per Gabor fit (the fits are cached per member)"
)))]
pub struct Args {
    /// The study directory.
    dir: PathBuf,
    /// Output folder (default: DIR); the images go into OUT/<file stem>/.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The report's file name.
    #[arg(long, default_value = "report.md")]
    file: String,
    #[command(flatten)]
    fit: GaborFitArgs,
    #[command(flatten)]
    rearing: RearingArgs,
    /// A Markdown file written by hand (the reading of the results), placed after the
    /// report's opening paragraphs.
    #[arg(long)]
    preamble: Option<PathBuf>,
}

pub fn exec(args: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let dir = &args.dir;
    let study = Study::open(dir)?;
    let out = args.out.unwrap_or_else(|| dir.clone());
    let preamble = args
        .preamble
        .map(|p| {
            aec::experiment::input::read_text(&p, 1 << 20)
                .with_context(|| format!("cannot read the preamble {}", p.display()))
        })
        .transpose()?;
    let options = ReportOptions {
        fit: args.fit.check()?,
        rearing: args.rearing.check()?,
        preamble,
    };
    let display = ProgressDisplay::new(global.quiet);
    let bar = display.bar(Bar::Stages, 0)?;
    let files = write_study_report(dir, &study, &out, &args.file, &options, &mut |p| match p {
        ReportProgress::Reading => bar.set_message("reading the members"),
        ReportProgress::Section(s) => {
            bar.set_message(format!("section {s}"));
            display.log(format!("section {s}"));
        }
        ReportProgress::Fitting {
            member,
            done,
            total,
        } => {
            bar.set_message(format!("Gabor fits of {member}"));
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            if done == total {
                display.log(format!("fitted {member}"));
            }
        }
    })?;
    display.remove(&bar);
    if !global.quiet {
        for f in &files {
            println!("{}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
