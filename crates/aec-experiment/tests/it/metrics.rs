//! The training metrics report what a user needs to judge a run: here, how much each actor still
//! explores (the entropy of its softmax policy, which collapses when the actor's logits grow
//! without bound; docs/learner.md).

use std::path::{Path, PathBuf};

use aec_experiment::ExperimentConfig;
use aec_experiment::config::PolicyKind;
use aec_experiment::training::{Progress, Trainer};

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-metrics-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The `entropy_<joint>` columns of every metrics window of a run of `config`.
fn entropies(config: ExperimentConfig, name: &str) -> Vec<Vec<f64>> {
    let dir = fresh_dir(name);
    let mut trainer = Trainer::start(&dir, config.check().expect("valid"), 3).expect("start");
    trainer.run(None, &mut |_: Progress| {}).expect("run");
    let text = std::fs::read_to_string(Path::new(&dir).join("metrics.csv")).expect("metrics.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let columns: Vec<usize> = ["entropy_pan", "entropy_tilt", "entropy_vergence"]
        .iter()
        .map(|name| {
            header
                .iter()
                .position(|h| h == name)
                .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
        })
        .collect();
    lines
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            columns
                .iter()
                .map(|&c| cells[c].parse().expect("number"))
                .collect()
        })
        .collect()
}

#[test]
fn metrics_report_each_actors_policy_entropy() {
    let windows = entropies(ExperimentConfig::tiny(), "nac");
    assert_eq!(windows.len(), 8);
    let max = 13f64.ln();
    for window in &windows {
        for &h in window {
            assert!(h > 0.0 && h <= max + 1e-9, "entropy {h} outside (0, ln 13]");
        }
    }
    // Small initial weights: the untrained pan and tilt actors choose nearly uniformly among
    // their 13 actions (the vergence mask leaves the vergence actor fewer).
    assert!(
        windows[0][..2].iter().all(|&h| h > 0.99 * max),
        "{:?}",
        windows[0]
    );
}

#[test]
fn the_random_control_has_no_policy_entropy_to_report() {
    let mut config = ExperimentConfig::tiny();
    config.agent.policy = PolicyKind::Random;
    for window in entropies(config, "random") {
        assert!(window.iter().all(|h| h.is_nan()), "{window:?}");
    }
}
