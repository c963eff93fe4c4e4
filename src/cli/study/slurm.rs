//! `aec study slurm`: a study's SLURM job arrays (the scripts are `aec_experiment::slurm`'s),
//! written into the study directory.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use aec::experiment::slurm::{SlurmOptions, shell_quote, slurm_scripts};
use aec::experiment::study::Study;
use anyhow::Context;

use super::ShortForm;
use crate::cli::Global;

#[derive(clap::Args)]
pub struct Args {
    /// The study file.
    study: PathBuf,
    /// The study directory (on a file system every node sees).
    #[arg(long)]
    out: PathBuf,
    /// `--partition` of the jobs.
    #[arg(long)]
    partition: Option<String>,
    /// `--time` of a task (a task that hits it checkpoints; re-submit to resume).
    #[arg(long, default_value = "4:00:00")]
    time: String,
    /// `--cpus-per-task` (training uses one core, test points all of them).
    #[arg(long, default_value_t = 2)]
    cpus_per_task: usize,
    /// `--mem` of a task (e.g. 4G).
    #[arg(long)]
    mem: Option<String>,
    /// The `aec` binary the tasks run (default: this one).
    #[arg(long)]
    aec: Option<PathBuf>,
    #[command(flatten)]
    short: ShortForm,
}

pub fn exec(args: Args, _: &Global) -> anyhow::Result<ExitCode> {
    let loaded = args.short.load(&args.study)?;
    let aec = match args.aec {
        Some(path) => path,
        None => std::env::current_exe().context("locating the aec binary")?,
    };
    let slurm = SlurmOptions {
        partition: args.partition,
        time: args.time,
        cpus_per_task: args.cpus_per_task,
        mem: args.mem,
        aec: std::path::absolute(&aec).unwrap_or(aec),
    };
    let out = args.out;
    // Refuse what cannot be written into a script before the study directory exists.
    let root = std::path::absolute(&out).unwrap_or_else(|_| out.clone());
    slurm_scripts(&loaded, &root, &slurm)?;
    let study = loaded.store(&out)?;
    write_slurm(&study, &out, &slurm)?;
    Ok(ExitCode::SUCCESS)
}

/// Writes the scripts into ROOT/slurm (removing an array the study no longer has) and prints
/// how to submit and follow them.
fn write_slurm(study: &Study, root: &Path, o: &SlurmOptions) -> anyhow::Result<()> {
    let root = std::path::absolute(root).unwrap_or_else(|_| root.to_path_buf());
    let scripts = slurm_scripts(study, &root, o)?;
    let dir = root.join("slurm");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::create_dir_all(root.join("logs"))
        .with_context(|| format!("creating {}", root.join("logs").display()))?;
    // An array whose kind has no members any more (the study changed) is removed.
    for stale in ["train.sbatch", "evaluate.sbatch"] {
        let path = dir.join(stale);
        if path.exists() && !scripts.iter().any(|s| s.file == stale) {
            std::fs::remove_file(&path).with_context(|| format!("removing {}", path.display()))?;
        }
    }
    for script in &scripts {
        let path = dir.join(&script.file);
        write_executable(&path, &script.text)?;
        println!("{}", path.display());
    }
    eprintln!(
        "{} trained and {} test-only members. Submit with:\n  bash {}\nfollow with:\n  {} study status {}\nre-submit after a failure or a time limit: finished members are skipped",
        study.members_of_kind(true).len(),
        study.members_of_kind(false).len(),
        shell_quote(&dir.join("submit.sh").to_string_lossy()),
        shell_quote(&o.aec.to_string_lossy()),
        shell_quote(&root.to_string_lossy())
    );
    Ok(())
}

fn write_executable(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
            .with_context(|| format!("making {} executable", path.display()))?;
    }
    Ok(())
}
