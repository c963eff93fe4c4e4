//! The `aec` binary as a user on a cluster meets it: signals checkpoint before the exit, a
//! second writer is refused by PID, logs get plain progress lines, user errors print clearly
//! and without backtraces.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use aec::experiment::ExperimentConfig;
use aec::experiment::training::TrainingState;
use aec::icub::Bounds;

use crate::support::{aec, output, path, signal};

fn fresh_dir(name: &str) -> PathBuf {
    crate::support::fresh_dir("cli", name)
}

/// The tiny configuration, 1200 iterations long with a checkpoint every 100, as a file.
fn config_file(name: &str) -> PathBuf {
    let mut config = ExperimentConfig::tiny();
    config.training.iterations = 1200;
    config.training.checkpoint_every = 100;
    config.training.test_points = 2;
    let dir = fresh_dir(name);
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("tiny.toml");
    std::fs::write(&path, config.to_toml().expect("toml")).expect("write");
    path
}

fn done(run: &Path) -> u64 {
    TrainingState::load(&run.join("checkpoint.bin")).map_or(0, |s| s.iteration)
}

/// Waits until the run has a checkpoint past `iteration`.
fn wait_for(child: &mut Child, run: &Path, iteration: u64) {
    let deadline = Instant::now() + Duration::from_secs(300);
    while done(run) <= iteration {
        assert!(Instant::now() < deadline, "no checkpoint after 300 s");
        assert!(
            child.try_wait().expect("wait").is_none(),
            "aec ended before the signal"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn stderr_of(child: Child) -> (Option<i32>, String) {
    let out = child.wait_with_output().expect("wait");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn signals_checkpoint_refuse_a_second_writer_and_resume_exactly() {
    let config = config_file("signals-config");
    let straight = fresh_dir("signals-straight");
    let out = output(&[
        "train",
        "--quiet",
        "--config",
        path(&config),
        "--seed",
        "4",
        "--out",
        path(&straight),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let run = fresh_dir("signals-run");
    let mut child = aec(&[
        "train",
        "--config",
        path(&config),
        "--seed",
        "4",
        "--out",
        path(&run),
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .expect("spawn");
    wait_for(&mut child, &run, 100);
    let second = output(&["resume", path(&run)]);
    let second_err = String::from_utf8_lossy(&second.stderr);
    assert!(!second.status.success());
    assert!(
        second_err.contains(&format!(
            "in use by another aec process (PID {})",
            child.id()
        )),
        "{second_err}"
    );
    signal(child.id(), "INT");
    let (code, stderr) = stderr_of(child);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(
        stderr.contains(&format!("aec resume {}", path(&run))),
        "{stderr}"
    );
    let at_int = done(&run);
    assert!(at_int > 100 && at_int < 1200, "checkpoint at {at_int}");

    let mut child = aec(&["resume", path(&run)])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    wait_for(&mut child, &run, at_int);
    signal(child.id(), "TERM");
    let (code, stderr) = stderr_of(child);
    assert_eq!(code, Some(143), "{stderr}");

    let out = output(&["resume", "--quiet", path(&run)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for file in ["checkpoint.bin", "metrics.csv", "tests.csv"] {
        assert!(
            std::fs::read(straight.join(file)).expect("read")
                == std::fs::read(run.join(file)).expect("read"),
            "{file} differs after SIGINT at {at_int}, SIGTERM and resume"
        );
    }
    let table = output(&["test", path(&run)]);
    let table = String::from_utf8_lossy(&table.stdout);
    assert!(
        table.starts_with("each cell: median [first quartile, third quartile]"),
        "{table}"
    );
}

/// Issue 28 item 15: a second `train --out R` beside a running `train` says that another
/// process writes R and names its PID, as `resume` does (it said "already holds a run", naming
/// no one), and changes nothing of the running run.
#[test]
fn a_second_train_beside_a_running_one_names_the_writer_and_changes_nothing() {
    let config = config_file("second-train-config");
    let run = fresh_dir("second-train-run");
    let mut child = aec(&[
        "train",
        "--quiet",
        "--config",
        path(&config),
        "--seed",
        "4",
        "--out",
        path(&run),
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::piped())
    .spawn()
    .expect("spawn");
    wait_for(&mut child, &run, 100);
    let read = |file: &str| std::fs::read(run.join(file)).expect("read");
    let before: Vec<Vec<u8>> = ["config.toml", "seed", ".aec-run"]
        .iter()
        .map(|f| read(f))
        .collect();
    let second = output(&[
        "train",
        "--config",
        path(&config),
        "--seed",
        "5",
        "--out",
        path(&run),
    ]);
    let second_err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{second_err}");
    assert!(
        second_err.contains(&format!(
            "in use by another aec process (PID {})",
            child.id()
        )),
        "{second_err}"
    );
    let after: Vec<Vec<u8>> = ["config.toml", "seed", ".aec-run"]
        .iter()
        .map(|f| read(f))
        .collect();
    assert!(before == after, "the refused train changed the run's files");
    // The first run goes on to its end, and its files read as the run it wrote.
    let (code, stderr) = stderr_of(child);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(
        std::fs::read_to_string(run.join("seed")).expect("seed"),
        "4\n"
    );
    ok(&["test", path(&run)]);
    std::fs::remove_dir_all(&run).ok();
    std::fs::remove_dir_all(config.parent().expect("dir")).ok();
}

#[test]
fn a_log_gets_plain_progress_lines_and_the_first_line_says_what_runs() {
    let mut config = ExperimentConfig::tiny();
    config.training.checkpoint_every = 40;
    let dir = fresh_dir("log");
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("tiny.toml");
    std::fs::write(&file, config.to_toml().expect("toml")).expect("write");
    let run = dir.join("run");
    let out = output(&[
        "train",
        "--config",
        path(&file),
        "--out",
        path(&run),
        "--stop",
        "50",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let lines: Vec<&str> = stderr.lines().collect();
    assert!(
        lines[0].starts_with("aec train: ") && lines[0].contains("160 iterations"),
        "{stderr}"
    );
    assert!(
        stderr.contains("--stop 50 is not an interval boundary"),
        "{stderr}"
    );
    assert!(stderr.contains("iteration 40/160"), "{stderr}");
    assert!(stderr.contains("test at       0:"), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "stopped at iteration 60 of 160 with a checkpoint; continue with: aec resume {}",
            path(&run)
        )),
        "{stderr}"
    );
    // Continued to the end: the log's last line says so (every file is written by then).
    let out = output(&["resume", path(&run)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert_eq!(
        stderr.lines().last(),
        Some("finished at iteration 160 of 160"),
        "{stderr}"
    );

    let empty = dir.join("empty.toml");
    std::fs::write(&empty, "").expect("write");
    // An empty config is the paper's protocol: say so (and stop at once: the run is refused
    // by the existing directory, after the line).
    let out = output(&["train", "--config", path(&empty), "--out", path(&run)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("(every value the paper's default); 500000 iterations"),
        "{stderr}"
    );
    assert!(stderr.contains("already holds a run"), "{stderr}");
}

#[test]
fn user_errors_are_clear_once_and_without_a_backtrace() {
    let dir = fresh_dir("errors");
    std::fs::create_dir_all(&dir).expect("dir");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[training]\niterations = 250\n").expect("write");
    let file = dir.join("a-file");
    std::fs::write(&file, "not a directory").expect("write");
    let damaged = dir.join("damaged");
    std::fs::create_dir_all(&damaged).expect("dir");
    std::fs::write(damaged.join("config.toml"), "").expect("write");
    std::fs::write(damaged.join("seed"), "1\n").expect("write");
    std::fs::write(damaged.join("checkpoint.bin"), b"AECCKPT\0").expect("write");
    for (args, expected) in [
        (
            vec![
                "train",
                "--config",
                path(&bad),
                "--out",
                path(&dir.join("x")),
            ],
            "training.iterations",
        ),
        (
            vec!["train", "--out", path(&file)],
            "is a file, not a directory",
        ),
        (vec!["test", path(&damaged)], "not an AEC checkpoint"),
    ] {
        let out = aec(&args)
            .env("RUST_BACKTRACE", "1")
            .output()
            .expect("spawn");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(
            !stderr.to_lowercase().contains("backtrace"),
            "{args:?}: {stderr}"
        );
        let error_lines: Vec<&str> = stderr
            .lines()
            .filter(|l| l.starts_with("error") || l.trim_start().starts_with("caused by"))
            .collect();
        for (i, line) in error_lines.iter().enumerate() {
            let message = line.split_once(": ").map_or(*line, |(_, m)| m);
            assert!(
                !error_lines[..i].iter().any(|l| l.contains(message)),
                "{args:?}: a cause repeats the message above it:\n{stderr}"
            );
        }
    }
}

#[test]
fn figures_refuse_probing_no_texture_before_reading_anything() {
    // Zero probe textures would leave Figure 6 and the reward landscape without data; the
    // argument is refused as a usage error (exit 2) naming the flag, whatever the run.
    let out = output(&["figures", "no-such-run", "--probe-textures", "0"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--probe-textures"), "{stderr}");
    assert!(!stderr.contains("no-such-run"), "{stderr}");
}

/// The tiny configuration (160 iterations) as a file.
fn tiny_file(name: &str) -> PathBuf {
    let dir = fresh_dir(name);
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("tiny.toml");
    std::fs::write(&path, ExperimentConfig::tiny().to_toml().expect("toml")).expect("write");
    path
}

fn ok(args: &[&str]) -> Output {
    let out = output(args);
    assert!(
        out.status.success(),
        "aec {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn refused(args: &[&str]) -> String {
    let out = output(args);
    assert!(!out.status.success(), "aec {args:?} must fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Issue 32 and the evaluation messages of issue 28 item 15: an evaluation directory is read
/// like a run by `aec test`, `aec export` and `aec figures` (its tests, the source's
/// dictionaries); an unfinished one says how to finish it; one whose source moved on says so;
/// `evaluate` into a run or another evaluation names what is there; `evaluate` of an
/// unfinished run says so.
#[test]
fn an_evaluation_directory_is_a_run_for_every_reader() {
    let config = tiny_file("eval-reader");
    let dir = config.parent().expect("dir").to_path_buf();
    let run = dir.join("run");
    ok(&[
        "train",
        "--quiet",
        "--config",
        path(&config),
        "--out",
        path(&run),
    ]);
    let narrow = dir.join("narrow.toml");
    std::fs::write(
        &narrow,
        "[world.stimulus]\nshape = { kind = \"plane\", width = 0.3 }\n",
    )
    .expect("write");
    let eval = dir.join("eval");
    let evaluate = |source: &Path, overrides: &Path, out: &Path| {
        output(&[
            "evaluate",
            path(source),
            "--config",
            path(overrides),
            "--out",
            path(out),
        ])
    };
    assert!(evaluate(&run, &narrow, &eval).status.success());

    let test = ok(&["test", path(&eval), "--by-texture"]);
    let stdout = String::from_utf8_lossy(&test.stdout);
    assert!(
        stdout.contains(&format!("evaluation of {} at iteration 160", run.display()))
            && stdout.contains("|vergence| deg")
            && stdout.contains("medians by test texture"),
        "{stdout}"
    );
    let export = dir.join("export");
    ok(&["export", "--quiet", path(&eval), "--out", path(&export)]);
    let manifest = std::fs::read_to_string(export.join("manifest.json")).expect("manifest");
    assert!(
        manifest.contains(&format!("\"model_run\": \"{}\"", run.display())),
        "{manifest}"
    );
    let source_export = dir.join("source-export");
    ok(&[
        "export",
        "--quiet",
        path(&run),
        "--out",
        path(&source_export),
    ]);
    assert_eq!(
        std::fs::read(export.join("dictionary_fine_final.npy")).expect("eval"),
        std::fs::read(source_export.join("dictionary_fine_final.npy")).expect("source"),
        "the evaluation's dictionaries are its source's"
    );
    let figures = dir.join("figures");
    ok(&[
        "figures",
        "--quiet",
        path(&eval),
        "--out",
        path(&figures),
        "--probe-textures",
        "1",
        "--fit-starts",
        "1",
        "--no-joint-fits",
    ]);
    assert!(std::fs::read_dir(&figures).expect("figures").count() > 0);

    // Evaluating into the source run or into an evaluation of another configuration.
    let stderr = String::from_utf8_lossy(&evaluate(&run, &narrow, &run).stderr).into_owned();
    assert!(stderr.contains("it holds a run"), "{stderr}");
    let wide = dir.join("wide.toml");
    std::fs::write(
        &wide,
        "[world.stimulus]\nshape = { kind = \"plane\", width = 1.2 }\n",
    )
    .expect("write");
    let stderr = String::from_utf8_lossy(&evaluate(&run, &wide, &eval).stderr).into_owned();
    assert!(
        stderr.contains("an evaluation of another configuration")
            && stderr.contains("world.stimulus"),
        "{stderr}"
    );

    // An unfinished evaluation says how to finish it, and that command does.
    std::fs::remove_file(eval.join("evaluation.json")).expect("rm");
    let stderr = refused(&["test", path(&eval)]);
    let hint = format!(
        "aec evaluate {} --config {}/config.toml --out {}",
        run.display(),
        eval.display(),
        eval.display()
    );
    assert!(
        stderr.contains("has not finished") && stderr.contains(&hint),
        "{stderr}"
    );
    let config_of_eval = eval.join("config.toml");
    assert!(evaluate(&run, &config_of_eval, &eval).status.success());
    ok(&["test", path(&eval)]);

    // An evaluation of an unfinished run says so; once the run has moved on, the figures of
    // the evaluation say that too, while its test results still read.
    let half = dir.join("half");
    ok(&[
        "train",
        "--quiet",
        "--config",
        path(&config),
        "--out",
        path(&half),
        "--stop",
        "80",
    ]);
    let early = dir.join("early");
    let out = evaluate(&half, &narrow, &early);
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("has not finished training (iteration 80 of 160)"),
        "{stderr}"
    );
    ok(&["resume", "--quiet", path(&half)]);
    let stderr = refused(&["figures", path(&early), "--out", path(&dir.join("f2"))]);
    assert!(stderr.contains("it is at iteration 160 now"), "{stderr}");
    ok(&["test", path(&early)]);
    std::fs::remove_dir_all(&dir).ok();
}

/// Waits for `child` at most `limit`; kills it and fails when it has not ended by then.
fn ends_within(mut child: Child, limit: Duration, what: &str) -> Output {
    let deadline = Instant::now() + limit;
    while child.try_wait().expect("wait").is_none() {
        if Instant::now() > deadline {
            child.kill().ok();
            panic!("{what}: still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().expect("output")
}

#[test]
fn endless_and_oversized_configs_are_refused_after_the_bound() {
    let dir = fresh_dir("endless");
    std::fs::create_dir_all(&dir).expect("dir");
    // A device without end and 3 MB through a pipe: read up to the 1 MiB bound, then refused
    // (the device grew the process to 23 GB before).
    let zero = aec(&[
        "train",
        "--config",
        "/dev/zero",
        "--out",
        path(&dir.join("a")),
    ])
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .expect("spawn");
    let out = ends_within(zero, Duration::from_secs(30), "--config /dev/zero");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("/dev/zero") && stderr.contains("1048576"),
        "{stderr}"
    );
    let mut piped = aec(&[
        "train",
        "--config",
        "/dev/stdin",
        "--out",
        path(&dir.join("b")),
    ])
    .stdin(Stdio::piped())
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .expect("spawn");
    let mut stdin = piped.stdin.take().expect("stdin");
    let writer = std::thread::spawn(move || {
        use std::io::Write as _;
        let _ = stdin.write_all(&vec![b'#'; 3 << 20]);
    });
    let out = ends_within(piped, Duration::from_secs(30), "--config /dev/stdin");
    writer.join().expect("writer");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("more than the 1048576"), "{stderr}");
    for run in ["a", "b"] {
        assert!(!dir.join(run).exists(), "a refused config left {run}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[cfg(unix)]
#[test]
fn a_fifo_config_never_hangs_and_the_first_signal_ends_the_process() {
    let dir = fresh_dir("fifo");
    std::fs::create_dir_all(&dir).expect("dir");
    let fifo = dir.join("f.toml");
    let made = Command::new("mkfifo").arg(&fifo).status().expect("mkfifo");
    assert!(made.success());
    // No writer: refused at once (it blocked forever before).
    let alone = aec(&[
        "train",
        "--config",
        path(&fifo),
        "--out",
        path(&dir.join("a")),
    ])
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .expect("spawn");
    let out = ends_within(alone, Duration::from_secs(30), "a FIFO without a writer");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("f.toml") && stderr.contains("FIFO"),
        "{stderr}"
    );
    // A writer that never writes (this test holds the FIFO open): the read blocks, and the
    // first SIGTERM ends the process (it was swallowed before).
    let _held = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&fifo)
        .expect("hold the FIFO open");
    let blocked = aec(&[
        "train",
        "--config",
        path(&fifo),
        "--out",
        path(&dir.join("b")),
    ])
    .stdout(Stdio::piped())
    .stderr(Stdio::piped())
    .spawn()
    .expect("spawn");
    std::thread::sleep(Duration::from_millis(500));
    signal(blocked.id(), "TERM");
    let out = ends_within(
        blocked,
        Duration::from_secs(10),
        "SIGTERM while reading a FIFO",
    );
    assert!(!out.status.success());
    assert!(
        !dir.join("b").exists(),
        "the signalled start left a directory"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[cfg(unix)]
#[test]
fn a_closed_or_full_stdout_ends_quietly() {
    use std::os::unix::process::ExitStatusExt;
    let config = tiny_file("stdout");
    let run = config.with_file_name("run");
    ok(&[
        "train",
        "--quiet",
        "--config",
        path(&config),
        "--out",
        path(&run),
    ]);
    // `aec test RUN | head -0`: the reader is gone; SIGPIPE (exit 141 in a shell) or success,
    // never a panic (exit 101 with "failed printing to stdout" before).
    let mut closed = aec(&["test", path(&run)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(closed.stdout.take());
    let out = closed.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() || out.status.signal() == Some(13),
        "{:?}: {stderr}",
        out.status
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    // A full disk: one line naming stdout, exit 1.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .expect("/dev/full");
    let out = aec(&["test", path(&run)])
        .stdout(full)
        .output()
        .expect("spawn");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.starts_with("error: cannot write to standard output")
            && !stderr.contains("panicked"),
        "{stderr}"
    );
    std::fs::remove_dir_all(run.parent().expect("dir")).ok();
}

#[test]
fn late_failing_values_are_refused_at_check_naming_the_key() {
    let dir = fresh_dir("late");
    std::fs::create_dir_all(&dir).expect("dir");
    type Edit = fn(&mut ExperimentConfig);
    let edits: [(&str, Edit, &str); 7] = [
        (
            "velocity",
            |c| c.testing.velocity_fractions = vec![1e308],
            "testing.velocity_fractions",
        ),
        (
            "iterations",
            |c| c.testing.iterations = 200_000,
            "testing.iterations",
        ),
        // Derived from several sections (issue 28 item 12): each failed at the first interval
        // or test trial, with the run directory made (or panicked drawing a velocity).
        (
            "fixation",
            |c| c.draw.fixation_range = Bounds::new(0.01, 3.0),
            "draw.fixation_range",
        ),
        (
            "distance",
            |c| c.draw.distance_range = Bounds::new(0.5, 2.5),
            "draw.distance_range",
        ),
        (
            "centred",
            |c| c.world.stimulus.azimuth_range_deg = Bounds::new(5.0, 30.0),
            "world.stimulus.azimuth_range_deg",
        ),
        (
            "wide",
            |c| c.draw.azimuth_velocity_range = Bounds::new(-1e308, 1e308),
            "draw.azimuth_velocity_range",
        ),
        (
            "step",
            |c| c.world.rig.iteration_s = 1e308,
            "world.rig.iteration_s",
        ),
    ];
    for (name, edit, key) in edits {
        let mut config = ExperimentConfig::tiny();
        edit(&mut config);
        let file = dir.join(format!("{name}.toml"));
        std::fs::write(&file, config.to_toml().expect("toml")).expect("write");
        let out_dir = dir.join(name);
        let stderr = refused(&["train", "--config", path(&file), "--out", path(&out_dir)]);
        assert!(stderr.contains(key), "{name}: {stderr}");
        assert!(
            !out_dir.exists(),
            "{name}: the refused run left a directory"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[cfg(unix)]
#[test]
fn sigterm_inside_a_long_test_trial_ends_the_run_promptly() {
    // Test trials of 10000 iterations (the bound): SIGTERM inside the first test point ends the
    // run within a second or two, not after the trial (30 s and more before).
    let mut config = ExperimentConfig::tiny();
    config.testing.iterations = 10_000;
    let dir = fresh_dir("trial");
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("long-trials.toml");
    std::fs::write(&file, config.to_toml().expect("toml")).expect("write");
    let run = dir.join("run");
    let child = aec(&["train", "--config", path(&file), "--out", path(&run)])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !run.join("config.toml").exists() {
        assert!(Instant::now() < deadline, "no config.toml after 60 s");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(500));
    signal(child.id(), "TERM");
    let signalled = Instant::now();
    let out = ends_within(child, Duration::from_secs(20), "SIGTERM in a test trial");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        signalled.elapsed() < Duration::from_secs(5),
        "ended {:?} after SIGTERM: {stderr}",
        signalled.elapsed()
    );
    assert!(!out.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn printed_commands_are_quoted_for_the_shell() {
    let config = tiny_file("quoted");
    let run = config.with_file_name("run$(id) x");
    let out = output(&[
        "train",
        "--config",
        path(&config),
        "--out",
        path(&run),
        "--stop",
        "40",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let line = stderr
        .lines()
        .find(|l| l.contains("continue with: aec resume "))
        .unwrap_or_else(|| panic!("no continue line: {stderr}"));
    let command = line.split("continue with: ").nth(1).expect("command");
    // The shell reads it back as the one argument it names.
    let echoed = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "printf %s {}",
            command.trim_start_matches("aec resume ")
        ))
        .output()
        .expect("bash");
    assert_eq!(
        String::from_utf8_lossy(&echoed.stdout),
        path(&run),
        "{line}"
    );
    std::fs::remove_dir_all(config.parent().expect("dir")).ok();
}

/// Issue 30: `aec continue RUN --config OVR --iterations N --out DIR` trains on from RUN's
/// model (the first test point is RUN's last), `aec test` names the source, a key that shapes
/// the model is refused by name with no directory left, and the continued run resumes.
#[test]
fn aec_continue_trains_on_from_a_run_and_refuses_model_keys() {
    let dir = fresh_dir("continue");
    std::fs::create_dir_all(&dir).expect("dir");
    let tiny = dir.join("tiny.toml");
    std::fs::write(&tiny, ExperimentConfig::tiny().to_toml().expect("toml")).expect("write");
    let source = dir.join("source");
    let trained = output(&[
        "train",
        "--config",
        path(&tiny),
        "--out",
        path(&source),
        "--quiet",
    ]);
    assert!(trained.status.success(), "{trained:?}");
    let overrides = dir.join("normal.toml");
    std::fs::write(&overrides, "[dictionary]\nfrozen = true\n").expect("write");
    let out = dir.join("continued");
    let args = [
        "continue",
        path(&source),
        "--config",
        path(&overrides),
        "--iterations",
        "80",
        "--out",
        path(&out),
        "--stop",
        "40",
    ];
    let first = output(&args);
    assert!(first.status.success(), "{first:?}");
    let stderr = String::from_utf8_lossy(&first.stderr);
    assert!(
        stderr.contains("dictionary.frozen, training.iterations changed"),
        "{stderr}"
    );
    let resumed = output(&["resume", path(&out), "--quiet"]);
    assert!(resumed.status.success(), "{resumed:?}");
    let report = output(&["test", path(&out)]);
    let stdout = String::from_utf8_lossy(&report.stdout);
    assert!(
        stdout.contains("continued from") && stdout.contains("at iteration 160"),
        "{stdout}"
    );
    // The source's last test point, as the continued run's first.
    let row = |text: &str, iteration: &str| {
        text.lines()
            .find(|l| l.split_whitespace().next() == Some(iteration))
            .map(|l| {
                l.split_whitespace()
                    .skip(1)
                    .map(String::from)
                    .collect::<Vec<_>>()
            })
    };
    let source_report = output(&["test", path(&source)]);
    assert_eq!(
        row(&stdout, "0"),
        row(&String::from_utf8_lossy(&source_report.stdout), "160"),
        "{stdout}"
    );
    let shaping = dir.join("shaping.toml");
    std::fs::write(&shaping, "[agent]\njoints = [\"vergence\"]\n").expect("write");
    let refused_dir = dir.join("refused");
    let stderr = refused(&[
        "continue",
        path(&source),
        "--config",
        path(&shaping),
        "--out",
        path(&refused_dir),
    ]);
    assert!(stderr.contains("agent.joints"), "{stderr}");
    assert!(
        !refused_dir.exists(),
        "a refused continuation left a directory"
    );
    std::fs::remove_dir_all(&dir).ok();
}
