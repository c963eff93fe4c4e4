//! The SLURM job scripts of a study (`aec study slurm`): one job array per kind of member
//! (train, evaluate) and a `submit.sh` that submits them, the evaluate array after the train
//! array. A pure function of the study and the options: the caller writes the files.
//!
//! Every value is quoted for the parser that reads it. `#SBATCH` lines are read by sbatch,
//! which splits an argument at unquoted white space, ends the line at an unquoted `#`, takes
//! `'` and `"` as quotes and `\` as an escape of the next character anywhere: a value of only
//! `[A-Za-z0-9/._-+=:,@%]` is written as it is, any other in double quotes with `\` and `"`
//! escaped. `--output` is also a SLURM filename pattern, whose
//! `%` starts a replacement (`%%` is a `%`) and in which a backslash turns the replacements off:
//! a root holding a backslash is refused. The script lines are read by bash and use POSIX
//! single quotes. Control characters (a newline would start a line of its own) are refused in
//! every value.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::study::Study;

/// What `aec study slurm` is given.
#[derive(Debug, Clone)]
pub struct SlurmOptions {
    /// `--partition` of the jobs (none: the cluster's default).
    pub partition: Option<String>,
    /// `--time` of a task.
    pub time: String,
    /// `--cpus-per-task`.
    pub cpus_per_task: usize,
    /// `--mem` of a task (none: the cluster's default).
    pub mem: Option<String>,
    /// The `aec` binary the tasks run (absolute).
    pub aec: PathBuf,
}

/// One script to write.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmScript {
    /// The file name in `ROOT/slurm/` (`train.sbatch`, `evaluate.sbatch`, `submit.sh`).
    pub file: String,
    /// Its text.
    pub text: String,
}

/// A value that cannot be put into a SLURM script.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{what} {value:?} cannot be written into a SLURM script: {reason}")]
pub struct SlurmError {
    /// Which value (`--partition`, the study directory, ...).
    pub what: String,
    /// The value.
    pub value: String,
    /// Why.
    pub reason: String,
}

/// The scripts of `study` in the study directory `root` (absolute): the job arrays of its
/// kinds of member that have members, then `submit.sh`.
///
/// # Errors
/// [`SlurmError`] for a value with a control character, or a root with a backslash.
pub fn slurm_scripts(
    study: &Study,
    root: &Path,
    o: &SlurmOptions,
) -> Result<Vec<SlurmScript>, SlurmError> {
    let root_text = text_of("the study directory", root)?;
    if root_text.contains('\\') {
        return Err(SlurmError {
            what: "the study directory".into(),
            value: root_text,
            reason: "a backslash turns off SLURM's %-patterns of --output".into(),
        });
    }
    let aec = text_of("the aec binary", &o.aec)?;
    let dir = text_of("the study directory", &root.join("slurm"))?;
    let mut scripts = Vec::new();
    for (train, name) in [(true, "train"), (false, "evaluate")] {
        let members = study.members_of_kind(train).len();
        if members == 0 {
            continue;
        }
        let mut s = String::from("#!/bin/bash\n");
        let _ = writeln!(
            s,
            "# {members} {name} members of study {}; written by `aec study slurm`.",
            printable("the study's name", &study.name)?
        );
        s.push_str(&format!(
            "# Task N runs `aec study member DIR --{name} N`: a finished member is skipped, an\n\
             # interrupted one resumes, so a requeued or re-submitted task continues where it \
             was.\n"
        ));
        let directive = |s: &mut String, key: &str, what: &str, value: &str| {
            sbatch_value(what, value).map(|v| {
                let _ = writeln!(s, "#SBATCH --{key}={v}");
            })
        };
        directive(
            &mut s,
            "job-name",
            "the job name",
            &format!("aec-{}-{name}", study.name),
        )?;
        let _ = writeln!(s, "#SBATCH --array=0-{}", members - 1);
        let _ = writeln!(s, "#SBATCH --cpus-per-task={}", o.cpus_per_task);
        let _ = writeln!(s, "#SBATCH --ntasks=1");
        directive(&mut s, "time", "--time", &o.time)?;
        if let Some(p) = &o.partition {
            directive(&mut s, "partition", "--partition", p)?;
        }
        if let Some(m) = &o.mem {
            directive(&mut s, "mem", "--mem", m)?;
        }
        directive(
            &mut s,
            "output",
            "the study directory",
            &format!(
                "{}/logs/slurm-{name}-%A_%a.out",
                root_text.replace('%', "%%")
            ),
        )?;
        s.push_str(
            "#SBATCH --requeue\n\
             # SIGTERM 5 minutes before the time limit: the member checkpoints and exits.\n\
             #SBATCH --signal=B:TERM@300\n\
             #SBATCH --open-mode=append\n\
             set -euo pipefail\n\
             export RAYON_NUM_THREADS=\"${SLURM_CPUS_PER_TASK:-1}\"\n",
        );
        let _ = writeln!(
            s,
            "exec {} --quiet study member {} --{name} \"$SLURM_ARRAY_TASK_ID\"",
            shell_quote(&aec),
            shell_quote(&root_text)
        );
        scripts.push(SlurmScript {
            file: format!("{name}.sbatch"),
            text: s,
        });
    }
    let mut submit = String::from("#!/bin/bash\n");
    let _ = writeln!(
        submit,
        "# Submits the arrays of study {} (written by `aec study slurm`). Safe to run again:",
        printable("the study's name", &study.name)?
    );
    submit
        .push_str("# finished members are skipped, interrupted ones resume.\nset -euo pipefail\n");
    let _ = writeln!(submit, "cd {}", shell_quote(&dir));
    let has_train = !study.members_of_kind(true).is_empty();
    if has_train {
        submit.push_str(
            "train=$(sbatch --parsable train.sbatch)\ntrain=${train%%;*}\necho \"train $train\"\n",
        );
    }
    if !study.members_of_kind(false).is_empty() {
        if has_train {
            // afterany: the test-only members also start when a training task failed or was
            // cancelled; those whose trained member is unfinished fail at once, and the next
            // submit runs them.
            submit.push_str(
                "evaluate=$(sbatch --parsable --dependency=afterany:$train evaluate.sbatch)\n",
            );
        } else {
            submit.push_str("evaluate=$(sbatch --parsable evaluate.sbatch)\n");
        }
        submit.push_str("evaluate=${evaluate%%;*}\necho \"evaluate $evaluate\"\n");
    }
    scripts.push(SlurmScript {
        file: "submit.sh".into(),
        text: submit,
    });
    Ok(scripts)
}

/// `text` for a POSIX shell: as it is when it holds only characters no shell treats
/// specially, else in single quotes (`'` written as `'\''`).
pub fn shell_quote(text: &str) -> String {
    let plain = !text.is_empty()
        && text
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c));
    if plain {
        text.to_owned()
    } else {
        format!("'{}'", text.replace('\'', r"'\''"))
    }
}

/// `value` as one argument of an `#SBATCH` line (see the module docs).
fn sbatch_value(what: &str, value: &str) -> Result<String, SlurmError> {
    let value = printable(what, value)?;
    let plain = !value.is_empty()
        && value
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c));
    if plain {
        return Ok(value);
    }
    Ok(format!(
        "\"{}\"",
        value.replace('\\', r"\\").replace('"', "\\\"")
    ))
}

/// `value` if it has no control character.
fn printable(what: &str, value: &str) -> Result<String, SlurmError> {
    if let Some(c) = value.chars().find(|c| c.is_control()) {
        return Err(SlurmError {
            what: what.into(),
            value: value.into(),
            reason: format!("it holds the control character {c:?}"),
        });
    }
    Ok(value.to_owned())
}

/// A path as text, refused when it is not UTF-8 or holds a control character.
fn text_of(what: &str, path: &Path) -> Result<String, SlurmError> {
    let text = path.to_str().ok_or_else(|| SlurmError {
        what: what.into(),
        value: path.display().to_string(),
        reason: "it is not UTF-8".into(),
    })?;
    printable(what, text)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// sbatch's reading of one `#SBATCH` argument (its `_get_argument`): white space ends it
    /// unless quoted, `'`/`"` quote, `\` escapes the next character, an unquoted `#` ends the
    /// line.
    fn sbatch_argument(line: &str) -> (String, String) {
        let mut out = String::new();
        let mut chars = line.chars();
        let mut quote: Option<char> = None;
        let mut rest = String::new();
        while let Some(c) = chars.next() {
            match (c, quote) {
                ('\\', _) => {
                    if let Some(n) = chars.next() {
                        out.push(n);
                    }
                }
                (q, Some(open)) if q == open => quote = None,
                (c, Some(_)) => out.push(c),
                ('"' | '\'', None) => quote = Some(c),
                ('#', None) => {
                    rest = chars.collect();
                    break;
                }
                (c, None) if c.is_whitespace() => {
                    rest = chars.collect();
                    break;
                }
                (c, None) => out.push(c),
            }
        }
        (out, rest)
    }

    #[test]
    fn sbatch_values_survive_sbatchs_parser() {
        for value in [
            "cpu",
            "/x/sl dir/y",
            "my st#dy",
            "it's",
            "say \"hi\"",
            r"back\slash",
            "%A $HOME `id` $(id)",
        ] {
            let quoted = sbatch_value("v", value).unwrap();
            let (parsed, rest) = sbatch_argument(&quoted);
            assert_eq!(parsed, value, "{quoted}");
            assert!(rest.is_empty(), "{quoted} leaves {rest:?}");
        }
    }

    #[test]
    fn control_characters_are_refused() {
        for value in ["cpu\necho INJECTED", "a\rb", "tab\there", "nul\0"] {
            let e = sbatch_value("--partition", value).unwrap_err();
            assert_eq!(e.what, "--partition");
        }
    }

    #[test]
    fn shell_quote_leaves_plain_paths_and_quotes_the_rest() {
        assert_eq!(shell_quote("runs/paper-1"), "runs/paper-1");
        assert_eq!(shell_quote("run$(id)"), "'run$(id)'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
        assert_eq!(shell_quote("a b"), "'a b'");
    }
}
