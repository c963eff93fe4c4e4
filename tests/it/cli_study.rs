//! `aec study` as a user meets it: a study stopped by a signal, or killed with its members,
//! and run again ends with every member's files byte for byte those of an uninterrupted study;
//! `status` tells finished from unfinished; `slurm` writes job arrays; `evaluate` tests a run.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use aec::experiment::training::TrainingState;

use crate::support::{AEC, output, path, signal};

fn smoke() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/smoke.toml")
}

fn fresh_dir(name: &str) -> PathBuf {
    crate::support::fresh_dir("cli-study", name)
}

/// `aec study run` of the smoke study, 600 iterations a member (a few seconds each).
fn study_run(out: &Path) -> Command {
    let mut command = Command::new(AEC);
    command
        .args(["study", "run", path(&smoke()), "--out", path(out)])
        .args(["--jobs", "2", "--length", "600"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}

const MEMBERS: [&str; 6] = [
    "STD/seed-1",
    "STD/seed-2",
    "CAS/seed-1",
    "CAS/seed-2",
    "sphere/seed-1",
    "sphere/seed-2",
];

/// Waits until some trained member has a checkpoint past iteration 200.
fn wait_for_progress(child: &mut Child, out: &Path) {
    let deadline = Instant::now() + Duration::from_secs(300);
    loop {
        let progressed = MEMBERS[..4].iter().any(|m| {
            TrainingState::load(&out.join(m).join("checkpoint.bin"))
                .is_ok_and(|s| s.iteration > 200)
        });
        if progressed {
            return;
        }
        assert!(Instant::now() < deadline, "no member progressed in 300 s");
        assert!(
            child.try_wait().expect("wait").is_none(),
            "the study ended first"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn assert_same_members(reference: &Path, other: &Path) {
    for member in MEMBERS {
        let files: &[&str] = if member.starts_with("sphere") {
            &["tests.csv", "config.toml", "evaluation.json"]
        } else {
            &[
                "metrics.csv",
                "tests.csv",
                "checkpoint.bin",
                "config.toml",
                "dictionaries/coarse_000000000000.npy",
                "dictionaries/fine_000000000600.npy",
            ]
        };
        for file in files {
            let a = std::fs::read(reference.join(member).join(file)).expect("reference file");
            let b = std::fs::read(other.join(member).join(file)).expect("file");
            if *file == "evaluation.json" {
                // Holds its wall time and where the trained run was: compare the results.
                let strip = |bytes: &[u8]| {
                    let mut v: serde_json::Value = serde_json::from_slice(bytes).expect("json");
                    let object = v.as_object_mut().expect("object");
                    object.remove("wall_seconds");
                    object.remove("source");
                    v
                };
                assert_eq!(strip(&a), strip(&b), "{member}/{file}");
            } else {
                assert!(
                    a == b,
                    "{member}/{file} differs from the uninterrupted study"
                );
            }
        }
    }
}

/// The PIDs whose parent is `parent` (Linux: /proc/PID/stat).
fn children_of(parent: u32) -> Vec<u32> {
    let mut pids = Vec::new();
    for entry in std::fs::read_dir("/proc").expect("/proc").flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(entry.path().join("stat")) else {
            continue;
        };
        // pid (comm) state ppid ...: comm may hold spaces, so read after the last ')'.
        let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
        if after.split_whitespace().nth(1).and_then(|p| p.parse().ok()) == Some(parent) {
            pids.push(pid);
        }
    }
    pids
}

#[test]
fn a_stopped_or_killed_study_run_again_equals_an_uninterrupted_one() {
    let reference = fresh_dir("reference");
    let run = study_run(&reference).output().expect("study");
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let status = output(&["study", "status", path(&reference)]);
    assert!(status.status.success());
    assert!(String::from_utf8_lossy(&status.stdout).contains("6 finished"));

    // SIGTERM: every member checkpoints, the study exits 143 and says how to go on.
    let stopped = fresh_dir("stopped");
    let mut child = study_run(&stopped).spawn().expect("study");
    wait_for_progress(&mut child, &stopped);
    signal(child.id(), "TERM");
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(143), "{stderr}");
    assert!(stderr.contains("stopped with a checkpoint"), "{stderr}");
    let status = output(&["study", "status", path(&stopped)]);
    assert_eq!(status.status.code(), Some(3), "an unfinished study");
    let again = study_run(&stopped).output().expect("again");
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_same_members(&reference, &stopped);

    // SIGKILL of the study and of every member process it runs.
    let killed = fresh_dir("killed");
    let mut child = study_run(&killed).spawn().expect("study");
    wait_for_progress(&mut child, &killed);
    // Stopped first, the study cannot start a member between the listing and the kills (one
    // started then would outlive it and write beside the study run again).
    signal(child.id(), "STOP");
    let members = children_of(child.id());
    assert!(!members.is_empty(), "no member processes");
    for pid in members {
        signal(pid, "KILL");
    }
    signal(child.id(), "KILL");
    child.wait().expect("wait");
    let again = study_run(&killed).output().expect("again");
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_same_members(&reference, &killed);

    // SIGKILL of the study alone (docs/studies.md: its members go on alone): the members it
    // was running train to their end with their parent gone, and a new study run finishes the
    // rest as if nothing had happened.
    let orphaned = fresh_dir("orphaned");
    let mut child = study_run(&orphaned).spawn().expect("study");
    wait_for_progress(&mut child, &orphaned);
    signal(child.id(), "STOP");
    let members = children_of(child.id());
    assert!(!members.is_empty(), "no member processes");
    signal(child.id(), "KILL");
    child.wait().expect("wait");
    let deadline = Instant::now() + Duration::from_secs(300);
    while members
        .iter()
        .any(|pid| Path::new(&format!("/proc/{pid}")).exists())
    {
        assert!(
            Instant::now() < deadline,
            "orphaned members still running after 300 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let finished = MEMBERS[..4]
        .iter()
        .filter(|m| {
            TrainingState::load(&orphaned.join(m).join("checkpoint.bin"))
                .is_ok_and(|s| s.iteration == 600)
        })
        .count();
    assert!(
        finished >= members.len(),
        "{finished} members at their end, {} were running when the study was killed",
        members.len()
    );
    let again = study_run(&orphaned).output().expect("again");
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_same_members(&reference, &orphaned);
    for dir in [reference, stopped, killed, orphaned] {
        std::fs::remove_dir_all(dir).ok();
    }
}

#[test]
fn slurm_writes_two_arrays_and_a_submit_script() {
    let out = fresh_dir("slurm");
    let written = output(&[
        "study",
        "slurm",
        path(&smoke()),
        "--out",
        path(&out),
        "--partition",
        "debug",
        "--time",
        "0:10:00",
    ]);
    assert!(
        written.status.success(),
        "{}",
        String::from_utf8_lossy(&written.stderr)
    );
    let train = std::fs::read_to_string(out.join("slurm/train.sbatch")).expect("train.sbatch");
    assert!(train.contains("#SBATCH --array=0-3"), "{train}");
    assert!(train.contains("#SBATCH --partition=debug"));
    assert!(train.contains("study member") && train.contains("--train \"$SLURM_ARRAY_TASK_ID\""));
    let evaluate = std::fs::read_to_string(out.join("slurm/evaluate.sbatch")).expect("evaluate");
    assert!(evaluate.contains("#SBATCH --array=0-1"), "{evaluate}");
    let submit = std::fs::read_to_string(out.join("slurm/submit.sh")).expect("submit.sh");
    assert!(submit.contains("--dependency=afterany:$train"), "{submit}");
    // A task runs its member like `study run` does.
    let task = output(&["study", "member", path(&out), "--train", "1"]);
    assert!(
        task.status.success(),
        "{}",
        String::from_utf8_lossy(&task.stderr)
    );
    assert!(out.join("STD/seed-2/checkpoint.bin").exists());
    let missing = output(&["study", "member", path(&out), "--train", "4"]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("has no member --train 4"));
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn evaluate_tests_a_trained_run_under_overrides() {
    let dir = fresh_dir("evaluate");
    let study = dir.join("study");
    let task = output(&[
        "study",
        "run",
        path(&smoke()),
        "--out",
        path(&study),
        "--seeds",
        "1",
    ]);
    assert!(
        task.status.success(),
        "{}",
        String::from_utf8_lossy(&task.stderr)
    );
    let overrides = dir.join("narrow.toml");
    std::fs::write(
        &overrides,
        "[world.stimulus]\nshape = { kind = \"plane\", width = 0.3 }\n",
    )
    .expect("write");
    let out = dir.join("narrow");
    let run = path(&study.join("STD/seed-1")).to_owned();
    let evaluated = output(&[
        "evaluate",
        &run,
        "--config",
        path(&overrides),
        "--out",
        path(&out),
    ]);
    assert!(
        evaluated.status.success(),
        "{}",
        String::from_utf8_lossy(&evaluated.stderr)
    );
    assert!(String::from_utf8_lossy(&evaluated.stdout).contains("|vergence| deg"));
    assert!(out.join("evaluation.json").exists());
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[learner]\ndiscount = 0.5\n").expect("write");
    let refused = output(&[
        "evaluate",
        &run,
        "--config",
        path(&bad),
        "--out",
        path(&dir.join("x")),
    ]);
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("learner.discount") && stderr.contains("may change"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `--only` runs the members named and those they start from, and nothing else; the exit
/// code is that of the members run. A pattern that matches nothing is refused before any work.
#[test]
fn study_run_only_runs_the_members_named_and_their_sources() {
    let out = fresh_dir("only");
    let study = smoke();
    let only = |pattern: &str| {
        let args = ["study", "run", path(&study), "--out", path(&out)];
        output(&[&args[..], &["--jobs", "2", "--only", pattern]].concat())
    };
    let task = only("sphere/seed-2");
    assert!(
        task.status.success(),
        "{}",
        String::from_utf8_lossy(&task.stderr)
    );
    for member in MEMBERS {
        let ran = out.join(member).join("tests.csv").exists();
        let asked = matches!(member, "sphere/seed-2" | "STD/seed-2");
        assert_eq!(ran, asked, "{member}");
    }
    let refused = only("STD/seed-7");
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        stderr.contains("STD/seed-7") && stderr.contains("matches"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn slurm_scripts_quote_what_sbatch_and_bash_would_split_and_refuse_control_characters() {
    // A study file and an output folder with a space, `#` and `$` in their names: every
    // `#SBATCH` value is one argument for sbatch's parser and every script line is valid bash.
    let dir = fresh_dir("slurm-quoting");
    let odd = dir.join("sl dir $HOME");
    std::fs::create_dir_all(&odd).expect("dir");
    let study = odd.join("my st#dy.toml");
    std::fs::copy(smoke(), &study).expect("copy");
    // The smoke study's presets are relative to it.
    std::fs::create_dir_all(odd.join("../configs")).ok();
    for preset in ["cas.toml", "sphere.toml"] {
        std::fs::copy(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("configs")
                .join(preset),
            dir.join("configs").join(preset),
        )
        .expect("preset");
    }
    let out = odd.join("out #1");
    let written = output(&[
        "study",
        "slurm",
        path(&study),
        "--out",
        path(&out),
        "--time",
        "0:10:00",
    ]);
    let stderr = String::from_utf8_lossy(&written.stderr);
    assert!(written.status.success(), "{stderr}");
    for script in ["train.sbatch", "evaluate.sbatch", "submit.sh"] {
        let file = out.join("slurm").join(script);
        let checked = Command::new("bash")
            .arg("-n")
            .arg(&file)
            .output()
            .expect("bash -n");
        assert!(
            checked.status.success(),
            "{script}: {}",
            String::from_utf8_lossy(&checked.stderr)
        );
    }
    let train = std::fs::read_to_string(out.join("slurm/train.sbatch")).expect("train");
    let output_line = train
        .lines()
        .find(|l| l.starts_with("#SBATCH --output="))
        .expect("--output line");
    assert!(
        output_line.starts_with("#SBATCH --output=\"") && output_line.contains("out #1"),
        "{output_line}"
    );
    let job = train
        .lines()
        .find(|l| l.starts_with("#SBATCH --job-name="))
        .expect("--job-name line");
    assert!(job.contains("\"") && job.contains("st#dy"), "{job}");
    // The printed submit command runs as printed (quoted for the shell).
    let printed = String::from_utf8_lossy(&written.stdout).into_owned() + &stderr;
    let submit = printed
        .lines()
        .skip_while(|l| !l.contains("Submit with:"))
        .nth(1)
        .expect("submit line");
    assert!(submit.trim_start().starts_with("bash "), "{submit}");
    assert!(submit.contains('\''), "{submit}");
    // A newline in a value would write a line of its own into the script: refused, by name.
    let refused = output(&[
        "study",
        "slurm",
        path(&smoke()),
        "--out",
        path(&dir.join("x")),
        "--partition",
        "cpu\necho INJECTED",
    ]);
    assert!(!refused.status.success());
    let message = String::from_utf8_lossy(&refused.stderr);
    assert!(
        message.contains("--partition") && message.contains("control character"),
        "{message}"
    );
    assert!(!dir.join("x").exists(), "a refused study left a directory");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_member_whose_parent_is_gone_goes_on_to_its_end() {
    // `study member --progress` writes its progress lines to its parent's pipe; with the parent
    // gone (the read end closed), the member keeps training and writes its checkpoints.
    let out = fresh_dir("orphan");
    let written = output(&[
        "study",
        "slurm",
        path(&smoke()),
        "--out",
        path(&out),
        "--length",
        "600",
    ]);
    assert!(
        written.status.success(),
        "{}",
        String::from_utf8_lossy(&written.stderr)
    );
    let mut member = Command::new(AEC)
        .args(["study", "member", path(&out), "STD/seed-1", "--progress"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("member");
    drop(member.stdout.take());
    let end = member.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&end.stderr);
    assert!(end.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let state = TrainingState::load(&out.join("STD/seed-1/checkpoint.bin")).expect("checkpoint");
    assert_eq!(state.iteration, 600);
    // A closed stdout of `study status` ends it quietly (SIGPIPE or success), never a panic.
    let mut status = Command::new(AEC)
        .args(["study", "status", path(&out)])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("status");
    drop(status.stdout.take());
    let end = status.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&end.stderr);
    assert!(!stderr.contains("panicked"), "{stderr}");
    {
        use std::os::unix::process::ExitStatusExt;
        assert!(
            end.status.success() || end.status.signal() == Some(13),
            "{:?}: {stderr}",
            end.status
        );
    }
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn status_and_report_name_what_is_missing_instead_of_counting_it_finished() {
    let out = fresh_dir("missing");
    let run = output(&[
        "study",
        "run",
        path(&smoke()),
        "--out",
        path(&out),
        "--seeds",
        "1",
        "--length",
        "200",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    std::fs::remove_file(out.join("CAS/seed-1/metrics.csv")).expect("remove");
    let status = output(&["study", "status", path(&out)]);
    let text = String::from_utf8_lossy(&status.stdout);
    let cas = text
        .lines()
        .find(|l| l.contains("CAS/seed-1"))
        .unwrap_or_else(|| panic!("no CAS line: {text}"));
    assert!(!cas.to_lowercase().contains("finished"), "{text}");
    let report = output(&[
        "study",
        "report",
        path(&out),
        "--fit-starts",
        "1",
        "--no-joint-fits",
    ]);
    let stderr = String::from_utf8_lossy(&report.stderr);
    assert!(report.status.success(), "{stderr}");
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(!md.contains("-0.0 h"), "{md}");
    assert!(
        md.contains("STD"),
        "the readable members are reported: {md}"
    );
    // The member without its metrics.csv is named among those left out.
    assert!(
        md.lines()
            .any(|l| l.contains("left out") && l.contains("CAS/seed-1")),
        "the report does not name the member it leaves out: {md}"
    );

    // No member finished: the report says so, with no wall time ("-0.0 h" before).
    for condition in ["STD", "CAS", "sphere"] {
        std::fs::remove_dir_all(out.join(condition)).expect("remove");
    }
    let report = output(&[
        "study",
        "report",
        path(&out),
        "--fit-starts",
        "1",
        "--no-joint-fits",
    ]);
    let stderr = String::from_utf8_lossy(&report.stderr);
    assert!(report.status.success(), "{stderr}");
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(!md.contains("-0.0 h") && !md.contains("wall times"), "{md}");
    assert!(md.contains("from 0 of 3 members finished"), "{md}");
    assert!(
        md.contains("No member of this section has finished"),
        "{md}"
    );
    assert!(
        md.contains("**Not finished, left out (3):** STD/seed-1, CAS/seed-1, sphere/seed-1."),
        "{md}"
    );
    std::fs::remove_dir_all(&out).ok();
}
