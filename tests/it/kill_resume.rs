//! Nothing is lost when a run is killed: `aec train` killed with SIGKILL mid-run and continued by
//! `aec resume` ends with the same model, metrics and test results as an uninterrupted run.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use aec::experiment::ExperimentConfig;
use aec::experiment::checkpoint;
use aec::experiment::training::TrainingState;

/// The tiny configuration, longer (1200 iterations, a checkpoint every 100, test points at 0,
/// 600 and 1200): a few seconds, long enough to be killed in the middle.
fn config() -> ExperimentConfig {
    let mut config = ExperimentConfig::tiny();
    config.training.iterations = 1200;
    config.training.checkpoint_every = 100;
    config.training.test_points = 2;
    // Centred features add state to the model (their running mean); it must survive too.
    config.agent.feature_centering = 0.01;
    config
}

fn fresh_dir(name: &str) -> PathBuf {
    crate::support::fresh_dir("kill", name)
}

/// `aec ARGS --quiet`, its errors shown in the test's output.
fn aec(args: &[&str]) -> Command {
    let mut command = crate::support::aec(args);
    command
        .arg("--quiet")
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    command
}

fn run_to_end(args: &[&str]) {
    let status = aec(args).status().expect("spawn aec");
    assert!(status.success(), "aec {args:?} failed: {status}");
}

fn done(run: &Path) -> u64 {
    checkpoint::load::<TrainingState>(&run.join("checkpoint.bin")).map_or(0, |s| s.iteration)
}

fn model_bytes(run: &Path) -> Vec<u8> {
    let state: TrainingState = checkpoint::load(&run.join("checkpoint.bin")).expect("checkpoint");
    assert_eq!(state.iteration, 1200, "{} did not finish", run.display());
    bincode::serde::encode_to_vec(&state.model, bincode::config::standard()).expect("encode")
}

fn read(run: &Path, file: &str) -> String {
    std::fs::read_to_string(run.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

#[test]
fn killed_and_resumed_run_equals_an_uninterrupted_one() {
    let config_dir = fresh_dir("config");
    std::fs::create_dir_all(&config_dir).expect("config dir");
    let config_file = config_dir.join("tiny.toml");
    std::fs::write(&config_file, config().to_toml().expect("toml")).expect("write config");
    let config_file = config_file.to_str().expect("utf-8 path");

    let straight = fresh_dir("straight");
    let straight_str = straight.to_str().expect("utf-8 path");
    run_to_end(&[
        "train",
        "--config",
        config_file,
        "--seed",
        "3",
        "--out",
        straight_str,
    ]);

    let killed = fresh_dir("killed");
    let killed_str = killed.to_str().expect("utf-8 path");
    let mut child = aec(&[
        "train",
        "--config",
        config_file,
        "--seed",
        "3",
        "--out",
        killed_str,
    ])
    .spawn()
    .expect("spawn aec train");
    // Kill it once it has passed its second checkpoint, wherever it is in between.
    let deadline = Instant::now() + Duration::from_secs(300);
    while done(&killed) < 200 {
        assert!(Instant::now() < deadline, "no checkpoint after 300 s");
        assert!(
            child.try_wait().expect("wait").is_none(),
            "aec train ended before it could be killed"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("wait");
    assert!(!status.success(), "the run was meant to be killed");
    let at_kill = done(&killed);
    assert!(at_kill < 1200, "killed after the end ({at_kill})");

    run_to_end(&["resume", killed_str]);

    assert!(
        model_bytes(&straight) == model_bytes(&killed),
        "models differ after kill at {at_kill} and resume"
    );
    for file in ["metrics.csv", "tests.csv"] {
        assert_eq!(
            read(&straight, file),
            read(&killed, file),
            "{file} differs after kill at {at_kill} and resume"
        );
    }
    for dir in [&config_dir, &straight, &killed] {
        let _ = std::fs::remove_dir_all(dir);
    }
}
