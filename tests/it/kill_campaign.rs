//! The kill campaign (issues 15, 33): `scripts/kill-campaign.sh` kills one run 20 times
//! (SIGKILL, SIGTERM, SIGINT; at start-up, in training, during test points and checkpoint
//! writes), each kill placed by an event the run reports, continues it each time and compares
//! its files byte for byte with an uninterrupted run's. This test runs the script with the
//! binary cargo built, so there is one implementation, at three plan seeds.
//!
//! In the default suite; `KILL_CAMPAIGN_ARGS="--kills 30"` passes arguments on to the script.

use std::path::Path;
use std::process::Command;

use aec::experiment::ExperimentConfig;

use crate::support::AEC;

fn script() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/kill-campaign.sh")
}

/// The configuration of tests/it/kill_resume.rs: the tiny one, 1200 iterations long.
fn expected_config() -> ExperimentConfig {
    let mut config = ExperimentConfig::tiny();
    config.training.iterations = 1200;
    config.training.checkpoint_every = 100;
    config.training.test_points = 2;
    config.agent.feature_centering = 0.01;
    config
}

#[test]
fn the_scripts_configuration_is_the_rust_tests_one() {
    // The script derives its TOML from the `tiny` preset with `aec config --set`: the result
    // must be the configuration the Rust tests use.
    let out = Command::new("bash")
        .arg(script())
        .args(["--aec", AEC, "--print-config"])
        .output()
        .expect("run bash");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("utf-8 config");
    let config =
        ExperimentConfig::parse_toml(&text, "kill-campaign.sh --print-config").expect("config");
    assert_eq!(
        config,
        expected_config(),
        "the script's configuration drifted from ExperimentConfig::tiny() made longer"
    );
}

/// Runs the campaign at plan seed `seed`; its lines (a line per kill, then the summary) are
/// printed on failure (or with `--nocapture`).
fn campaign(seed: u32) {
    let extra = std::env::var("KILL_CAMPAIGN_ARGS").unwrap_or_default();
    let out = Command::new("bash")
        .arg(script())
        .args(["--aec", AEC, "--seed", &seed.to_string()])
        .args(extra.split_whitespace())
        .output()
        .expect("run bash");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{text}");
    assert!(
        out.status.success(),
        "the kill campaign at plan seed {seed} failed ({}): it says at which kill and keeps the \
         run\n{text}",
        out.status
    );
    assert!(text.contains("kills recovered, files identical"), "{text}");
}

#[test]
fn twenty_kills_recover_to_the_files_of_an_uninterrupted_run_plan_seed_1() {
    campaign(1);
}

#[test]
fn twenty_kills_recover_to_the_files_of_an_uninterrupted_run_plan_seed_2() {
    campaign(2);
}

#[test]
fn twenty_kills_recover_to_the_files_of_an_uninterrupted_run_plan_seed_15() {
    campaign(15);
}
