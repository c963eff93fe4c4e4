//! `aec config`: the complete configuration a run of a preset, a file and `--set` changes uses,
//! and clear refusals of changes that are not a configuration.

use aec::experiment::ExperimentConfig;

use crate::support::{fresh_dir, output, path};

/// What `aec config ARGS` printed, parsed; the command must succeed.
fn printed(args: &[&str]) -> ExperimentConfig {
    let mut all = vec!["config"];
    all.extend_from_slice(args);
    let out = output(&all);
    assert!(
        out.status.success(),
        "aec {all:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("utf-8");
    ExperimentConfig::parse_toml(&text, "aec config").expect("the printed TOML parses")
}

/// What `aec config ARGS` printed on stderr; the command must fail.
fn refused(args: &[&str]) -> String {
    let mut all = vec!["config"];
    all.extend_from_slice(args);
    let out = output(&all);
    assert!(!out.status.success(), "aec {all:?} succeeded");
    assert!(out.stdout.is_empty(), "a refusal prints no configuration");
    String::from_utf8(out.stderr).expect("utf-8")
}

#[test]
fn presets_files_and_changes_print_the_configuration_a_run_uses() {
    assert_eq!(printed(&[]), ExperimentConfig::default());
    assert_eq!(printed(&["--preset", "paper"]), ExperimentConfig::default());
    assert_eq!(printed(&["--preset", "tiny"]), ExperimentConfig::tiny());

    let mut longer = ExperimentConfig::tiny();
    longer.training.iterations = 1200;
    longer.agent.feature_centering = 0.01;
    let changed = printed(&[
        "--preset",
        "tiny",
        "--set",
        "training.iterations=1200",
        "--set",
        "agent.feature_centering=0.01",
    ]);
    assert_eq!(changed, longer);

    // A file sets some keys; the rest are the paper's; --set comes after the file.
    let dir = fresh_dir("config", "file");
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("short.toml");
    std::fs::write(&file, "[training]\niterations = 500\ninterval = 10\n").expect("write");
    let mut expected = ExperimentConfig::default();
    expected.training.iterations = 700;
    expected.training.interval = 10;
    assert_eq!(
        printed(&[path(&file), "--set", "training.iterations=700"]),
        expected
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn changes_that_are_not_a_configuration_are_refused_by_name() {
    let message = refused(&["--set", "training.iterationz=5"]);
    assert!(message.contains("iterationz"), "{message}");
    let message = refused(&["--set", "training.iterations"]);
    assert!(message.contains("expected key=value"), "{message}");
    let message = refused(&["--set", "training..iterations=5"]);
    assert!(message.contains("dotted key"), "{message}");
    let message = refused(&["--set", "training.interval=0"]);
    assert!(message.contains("training.interval"), "{message}");
    let message = refused(&["--preset", "huge"]);
    assert!(
        message.contains("tiny"),
        "the refusal lists the presets: {message}"
    );
    assert!(!message.contains("panicked"), "{message}");
}
