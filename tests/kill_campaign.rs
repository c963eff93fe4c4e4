//! The kill campaign (issue 15): `scripts/kill-campaign.sh` kills one run 20 times (SIGKILL,
//! SIGTERM, SIGINT; at start-up, in training, during test points and checkpoint writes),
//! continues it each time and compares its files byte for byte with an uninterrupted run's.
//! This test runs the script with the binary cargo built, so there is one implementation.
//!
//! Out of the default suite: `cargo test --release --test kill_campaign -- --ignored`
//! (`KILL_CAMPAIGN_ARGS="--seed 7"` passes arguments on to the script).

use std::path::Path;
use std::process::Command;

use aec::experiment::ExperimentConfig;

const AEC: &str = env!("CARGO_BIN_EXE_aec");

fn script() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/kill-campaign.sh")
}

/// The configuration of tests/kill_resume.rs: the tiny one, 1200 iterations long.
fn expected_config() -> ExperimentConfig {
    let mut config = ExperimentConfig::tiny();
    config.training.iterations = 1200;
    config.training.checkpoint_every = 100;
    config.training.test_points = 2;
    config.agent.feature_centering = 0.01;
    config
}

#[test]
#[ignore = "kill campaign: about a minute; run with cargo test --release --test kill_campaign -- --ignored"]
fn twenty_kills_recover_to_the_files_of_an_uninterrupted_run() {
    // The script writes its TOML by hand: it must be the configuration the Rust tests use.
    let out = Command::new("bash")
        .arg(script())
        .arg("--print-config")
        .output()
        .expect("run bash");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("utf-8 config");
    let config =
        ExperimentConfig::from_toml(&text, "kill-campaign.sh --print-config").expect("config");
    assert_eq!(
        config,
        expected_config(),
        "the script's configuration drifted from ExperimentConfig::tiny() made longer"
    );

    // The campaign prints a line per kill and its summary; stdout and stderr go to the test's.
    // KILL_CAMPAIGN_ARGS adds arguments (`--seed 7`, `--skip config,retest`).
    let extra = std::env::var("KILL_CAMPAIGN_ARGS").unwrap_or_default();
    let status = Command::new("bash")
        .arg(script())
        .args(["--aec", AEC])
        .args(extra.split_whitespace())
        .status()
        .expect("run bash");
    assert!(
        status.success(),
        "the kill campaign failed ({status}); its output says at which kill and keeps the run"
    );
}
