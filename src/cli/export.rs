//! `aec export`: a run's dictionaries, test table and metrics as NumPy `.npy` files.

use std::path::PathBuf;
use std::process::ExitCode;

use aec::experiment::export::export_run;
use aec::experiment::run_data::TrainedRun;

use super::Global;

#[derive(clap::Args)]
pub struct Args {
    /// The run directory.
    run: PathBuf,
    /// Output folder (default: RUN/export).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn exec(Args { run, out }: Args, global: &Global) -> anyhow::Result<ExitCode> {
    let data = TrainedRun::open(&run)?;
    let out = out.unwrap_or_else(|| run.join("export"));
    let arrays = export_run(&data, &out)?;
    if !global.quiet {
        if let Some(record) = &data.evaluation {
            eprintln!("{}", super::evaluate::describe(record, &data.model_dir));
        }
        for a in &arrays {
            println!("{:<32} {} {:?}", a.file, a.dtype, a.shape);
        }
    }
    println!("{}", out.display());
    Ok(ExitCode::SUCCESS)
}
