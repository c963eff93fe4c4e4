//! Runs that cannot be corrupted (issue 15): one writer per run, a run resumes only as the run it
//! started as, lost rows are found, a failed start leaves nothing, an interrupted run checkpoints
//! and resumes exactly, and two identical runs write identical files.

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use aec_experiment::error::ExperimentError;
use aec_experiment::run_data::{RunDataError, TrainedRun};
use aec_experiment::run_dir::RunDirError;
use aec_experiment::training::{Progress, RunEnd, Trainer};
use aec_experiment::{ConfigError, ExperimentConfig};

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aec-integrity-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

fn bytes(dir: &Path, file: &str) -> Vec<u8> {
    std::fs::read(dir.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"))
}

fn quiet(_: Progress) {}

/// A tiny run stopped at iteration 80 (of 160), its trainer dropped.
fn half_run(name: &str) -> PathBuf {
    let dir = fresh_dir(name);
    let mut trainer =
        Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 5).expect("start");
    let end = trainer.run(Some(80), &mut quiet).expect("run");
    assert_eq!(end, RunEnd::Stopped { iteration: 80 });
    dir
}

#[test]
fn a_second_writer_is_refused_while_the_first_holds_the_run() {
    let dir = fresh_dir("writers");
    let trainer =
        Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 1).expect("start");
    let err = Trainer::resume(&dir).expect_err("a second writer must be refused");
    assert!(
        matches!(err, ExperimentError::RunDir(RunDirError::Locked { pid: Some(p), .. }) if p == std::process::id()),
        "{err}"
    );
    drop(trainer);
    Trainer::resume(&dir).expect("the lock goes with its holder");
}

#[test]
fn an_edited_config_is_refused_on_resume_naming_the_keys() {
    let dir = half_run("edited");
    let path = dir.join("config.toml");
    let original = read(&dir, "config.toml");
    let mut config = ExperimentConfig::read(&path).expect("read");
    config.learner = config.learner.critic_rate(0.2);
    config.testing.velocity_fractions = vec![0.5];
    std::fs::write(&path, config.to_toml().expect("toml")).expect("write");
    let err = Trainer::resume(&dir).expect_err("an edited run must be refused");
    let ExperimentError::ConfigChanged { keys, .. } = &err else {
        panic!("expected ConfigChanged, got {err}");
    };
    assert_eq!(
        keys,
        &["learner.critic_rate", "testing.velocity_fractions"],
        "{err}"
    );
    std::fs::write(&path, original).expect("undo");
    Trainer::resume(&dir).expect("the undone edit resumes");
}

#[test]
fn a_checkpoint_of_another_run_with_the_same_shapes_is_refused() {
    let ours = half_run("ours");
    let theirs = fresh_dir("theirs");
    let mut config = ExperimentConfig::tiny();
    config.learner = config.learner.actor_rate(0.1);
    let mut other = Trainer::start(&theirs, config.check().expect("valid"), 5).expect("start");
    other.run(Some(80), &mut quiet).expect("run");
    drop(other);
    std::fs::copy(theirs.join("checkpoint.bin"), ours.join("checkpoint.bin")).expect("copy");
    let err = Trainer::resume(&ours).expect_err("a foreign checkpoint must be refused");
    assert!(
        matches!(&err, ExperimentError::ConfigChanged { keys, .. } if keys == &["learner.actor_rate"]),
        "{err}"
    );
}

#[test]
fn lost_rows_are_found_on_resume() {
    for (file, cut) in [("metrics.csv", "truncated"), ("tests.csv", "deleted")] {
        let dir = half_run(&format!("lost-{file}"));
        let path = dir.join(file);
        if cut == "deleted" {
            std::fs::remove_file(&path).expect("delete");
        } else {
            let text = read(&dir, file);
            let kept: Vec<&str> = text.lines().take(3).collect();
            std::fs::write(&path, kept.join("\n") + "\n").expect("truncate");
        }
        let err = Trainer::resume(&dir).expect_err("lost rows must be found");
        assert!(
            matches!(
                err,
                ExperimentError::RunDir(RunDirError::RowsMissing { .. })
            ),
            "{file} {cut}: {err}"
        );
        assert!(err.to_string().contains(file), "{err}");
    }
}

#[test]
fn a_failed_start_leaves_nothing_behind() {
    let dir = fresh_dir("failed-start");
    let mut config = ExperimentConfig::tiny();
    config.textures.folder = Some(dir.with_extension("no-such-folder"));
    let err = Trainer::start(&dir, config.check().expect("valid"), 1)
        .expect_err("no such texture folder");
    assert!(matches!(err, ExperimentError::Images(_)), "{err}");
    assert!(
        !dir.exists(),
        "a failed start must not create the run directory"
    );
    Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 1)
        .expect("the directory is still free");
}

#[test]
fn a_temporary_file_left_by_a_full_disk_does_not_block_resume() {
    let dir = half_run("stale");
    std::fs::write(dir.join("checkpoint.bin.tmp"), b"half a checkpoint").expect("write");
    let mut trainer = Trainer::resume(&dir).expect("resume");
    assert!(!dir.join("checkpoint.bin.tmp").exists());
    assert_eq!(
        trainer.run(None, &mut quiet).expect("run"),
        RunEnd::Finished
    );
}

#[test]
fn a_relative_texture_folder_is_resolved_against_the_config_file() {
    let dir = fresh_dir("relative");
    std::fs::create_dir_all(dir.join("study")).expect("dir");
    let path = dir.join("study").join("run.toml");
    std::fs::write(&path, "[textures]\nfolder = \"../images\"\n").expect("write");
    let config = ExperimentConfig::load(&path).expect("load").into_config();
    let folder = config.textures.folder.expect("folder");
    assert!(folder.is_absolute(), "{}", folder.display());
    assert_eq!(
        folder,
        std::path::absolute(dir.join("study/../images")).expect("abs")
    );
}

#[test]
fn counts_that_are_not_whole_intervals_or_overflow_are_refused() {
    let invalid_key = |text: &str| match ExperimentConfig::from_toml(text, "t.toml") {
        Err(ConfigError::Invalid { key, reason }) => (key, reason.to_string()),
        other => panic!("{text}: expected an invalid key, got {other:?}"),
    };
    let (key, message) = invalid_key("[training]\niterations = 250\n");
    assert_eq!(key, "training.iterations");
    assert!(message.contains("240 or 280"), "{message}");
    let (key, _) = invalid_key(&format!("[training]\niterations = {}\n", i64::MAX));
    assert_eq!(key, "training.iterations");
    let (key, _) = invalid_key("[testing]\nvelocity_fractions = []\n");
    assert_eq!(key, "testing.velocity_fractions");
    let (key, _) = invalid_key("[textures]\ntest = 0\n");
    assert_eq!(key, "textures.test");
    let (key, _) = invalid_key("[textures]\nsize = 100000\n");
    assert_eq!(key, "textures.size");
}

#[test]
fn a_run_is_refused_before_anything_is_allocated_when_it_cannot_fit_memory() {
    let dir = fresh_dir("memory");
    let mut config = ExperimentConfig::tiny();
    config.scales[0].atoms = 100_000_000;
    let err = Trainer::start(&dir, config.check().expect("valid"), 1).expect_err("too large");
    assert!(
        err.to_string().contains("scales[0] (coarse).atoms"),
        "{err}"
    );
    assert!(!dir.exists());
}

/// Interrupted during the first test point and again in the middle of training, the run
/// checkpoints each time, and resumed it ends with files identical to an uninterrupted run's
/// (checkpoints compared byte for byte: no wall time in them).
#[test]
fn an_interrupted_run_checkpoints_and_resumes_exactly() {
    let straight = fresh_dir("straight");
    let mut trainer = Trainer::start(
        &straight,
        ExperimentConfig::tiny().check().expect("valid"),
        9,
    )
    .expect("start");
    assert_eq!(
        trainer.run(None, &mut quiet).expect("run"),
        RunEnd::Finished
    );
    drop(trainer);

    let broken = fresh_dir("broken");
    let mut trainer = Trainer::start(&broken, ExperimentConfig::tiny().check().expect("valid"), 9)
        .expect("start");
    let flag = trainer.interrupt_flag();
    flag.store(true, Ordering::Relaxed);
    assert_eq!(
        trainer.run(None, &mut quiet).expect("run"),
        RunEnd::Interrupted { iteration: 0 },
        "interrupted during the test point before training"
    );
    assert!(
        trainer.test_summaries().is_empty(),
        "the cut test point is dropped"
    );
    drop(trainer);

    let mut trainer = Trainer::resume(&broken).expect("resume");
    let flag = trainer.interrupt_flag();
    let end = trainer
        .run(None, &mut |p| {
            if let Progress::Training { iteration: 100, .. } = p {
                flag.store(true, Ordering::Relaxed);
            }
        })
        .expect("run");
    assert_eq!(
        end,
        RunEnd::Interrupted { iteration: 100 },
        "stops at the next interval boundary, a checkpoint written there though none is due"
    );
    drop(trainer);

    let mut trainer = Trainer::resume(&broken).expect("resume");
    assert_eq!(trainer.iteration(), 100);
    assert_eq!(
        trainer.run(None, &mut quiet).expect("run"),
        RunEnd::Finished
    );
    drop(trainer);
    for file in [
        "checkpoint.bin",
        "metrics.csv",
        "tests.csv",
        "config.toml",
        "seed",
    ] {
        assert!(
            bytes(&straight, file) == bytes(&broken, file),
            "{file} differs between the interrupted and the uninterrupted run"
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&read(&broken, "summary.json")).expect("json");
    assert!(
        summary["fingerprint"]
            .as_str()
            .is_some_and(|f| f.len() == 17)
    );
}

#[test]
fn a_checkpoint_that_does_not_fit_its_config_is_a_typed_error_for_the_analysis() {
    let dir = half_run("misfit");
    let path = dir.join("config.toml");
    let mut config = ExperimentConfig::read(&path).expect("read");
    config.scales.truncate(1);
    std::fs::write(&path, config.to_toml().expect("toml")).expect("write");
    // The checkpoint's configuration names the change first (as `resume` does) ...
    let err = TrainedRun::open(&dir).expect_err("an edited config must be refused");
    assert!(
        matches!(&err, RunDataError::ConfigChanged { keys, .. } if keys.iter().any(|k| k.starts_with("scales"))),
        "{err}"
    );
    // ... and a checkpoint without it (format 4) is checked by the model's shapes.
    write_format_4(&dir.join("checkpoint.bin"));
    let err = TrainedRun::open(&dir).expect_err("a misfit must be refused");
    assert!(matches!(err, RunDataError::ModelMismatch { .. }), "{err}");
    assert!(
        err.to_string().contains("2 sparse coders for 1 scales"),
        "{err}"
    );
}

/// Kill campaign, bug 1: a start killed after writing `seed` but before `config.toml` (which
/// marks a run) leaves a dead claim that the next start takes over.
#[test]
fn a_start_killed_before_its_config_is_taken_over_by_the_next_start() {
    let dir = fresh_dir("dead-start");
    std::fs::create_dir_all(&dir).expect("dir");
    std::fs::write(dir.join(".aec-run"), "999999\n").expect("claim");
    std::fs::write(dir.join("seed"), "5\n").expect("seed");
    let mut trainer = Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 5)
        .expect("taken over");
    assert_eq!(
        trainer.run(Some(40), &mut quiet).expect("run"),
        RunEnd::Stopped { iteration: 40 }
    );
}

/// Kill campaign, bug 2: a kill between the final checkpoint's rename and the summary's left
/// `summary.json` at the checkpoint before for good; resume rewrites it.
#[test]
fn a_summary_left_behind_by_a_kill_is_rewritten_on_resume() {
    let dir = half_run("stale-summary");
    let older = read(&dir, "summary.json");
    let mut trainer = Trainer::resume(&dir).expect("resume");
    assert_eq!(
        trainer.run(None, &mut quiet).expect("run"),
        RunEnd::Finished
    );
    drop(trainer);
    std::fs::write(dir.join("summary.json"), older).expect("put the old summary back");
    let trainer = Trainer::resume(&dir).expect("resume a finished run");
    drop(trainer);
    let summary: serde_json::Value =
        serde_json::from_str(&read(&dir, "summary.json")).expect("json");
    assert_eq!(summary["iterations_done"], 160);
    assert_eq!(summary["tests"].as_array().map(Vec::len), Some(2));
}

/// Kill campaign, bug 3: interrupted during a test point (a checkpoint without that test), then
/// killed after the repeated test's rows were appended but before its checkpoint: the rows of
/// the test the checkpoint does not hold are dropped, and the run ends as an uninterrupted one.
#[test]
fn rows_of_a_repeated_test_point_that_its_checkpoint_lacks_are_dropped() {
    let straight = fresh_dir("retest-straight");
    let mut trainer = Trainer::start(
        &straight,
        ExperimentConfig::tiny().check().expect("valid"),
        6,
    )
    .expect("start");
    trainer.run(None, &mut quiet).expect("run");
    drop(trainer);

    let dir = fresh_dir("retest");
    let mut trainer =
        Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 6).expect("start");
    trainer.interrupt_flag().store(true, Ordering::Relaxed);
    assert_eq!(
        trainer.run(None, &mut quiet).expect("run"),
        RunEnd::Interrupted { iteration: 0 }
    );
    drop(trainer);
    let untested = bytes(&dir, "checkpoint.bin");
    let mut trainer = Trainer::resume(&dir).expect("resume");
    trainer.run(Some(20), &mut quiet).expect("repeat the test");
    drop(trainer);
    // The state a kill before the new checkpoint's rename leaves: the old checkpoint, the
    // repeated test's rows appended.
    std::fs::write(dir.join("checkpoint.bin"), untested).expect("write");
    let mut trainer = Trainer::resume(&dir).expect("resume after the kill");
    assert_eq!(
        trainer.run(None, &mut quiet).expect("run"),
        RunEnd::Finished
    );
    drop(trainer);
    for file in ["checkpoint.bin", "metrics.csv", "tests.csv"] {
        assert!(
            bytes(&straight, file) == bytes(&dir, file),
            "{file} differs"
        );
    }
}

#[test]
fn a_config_file_larger_than_any_configuration_is_refused_before_parsing() {
    let dir = fresh_dir("big-config");
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("big.toml");
    std::fs::write(&path, "#".repeat(2 << 20)).expect("write");
    let err = ExperimentConfig::load(&path).expect_err("too large");
    assert!(matches!(err, ConfigError::TooLarge { .. }), "{err}");
}

/// The field layout of a format-4 checkpoint: the state with the wall time last, as the build
/// before the run identity wrote it.
#[derive(serde::Serialize)]
struct StateV4<'a> {
    seed: u64,
    iteration: u64,
    model: &'a aec_experiment::Model,
    world: &'a Option<aec_icub::WorldState>,
    interval_rng: &'a aec_experiment::seed::RunRng,
    action_rng: &'a aec_experiment::seed::RunRng,
    window: &'a aec_experiment::training::MetricsWindow,
    tests: &'a [aec_experiment::testing::TestSummary],
    wall_seconds: f64,
}

/// Rewrites the checkpoint at `path` as format 4 wrote it (no identity, no row digests).
fn write_format_4(path: &Path) {
    use aec_experiment::checkpoint;
    use aec_experiment::training::TrainingState;
    let state = TrainingState::load(path).expect("load");
    let old = StateV4 {
        seed: state.seed,
        iteration: state.iteration,
        model: &state.model,
        world: &state.world,
        interval_rng: &state.interval_rng,
        action_rng: &state.action_rng,
        window: &state.window,
        tests: &state.tests,
        wall_seconds: 12.5,
    };
    checkpoint::save(path, &old).expect("save");
    let mut file = std::fs::read(path).expect("read");
    file[8..12].copy_from_slice(&4u32.to_le_bytes());
    std::fs::write(path, file).expect("write");
}

/// Runs whose checkpoint the previous format (4) wrote still load and resume, and end as an
/// uninterrupted run of this build; their identity is recorded from then on.
#[test]
fn a_format_4_checkpoint_is_read_and_its_run_resumes_exactly() {
    use aec_experiment::training::TrainingState;
    let straight = fresh_dir("v4-straight");
    let mut trainer = Trainer::start(
        &straight,
        ExperimentConfig::tiny().check().expect("valid"),
        5,
    )
    .expect("start");
    trainer.run(None, &mut quiet).expect("run");
    drop(trainer);

    let dir = half_run("v4");
    let path = dir.join("checkpoint.bin");
    write_format_4(&path);

    let read = TrainingState::load(&path).expect("a format-4 checkpoint is read");
    assert!(read.identity.is_none());
    assert_eq!(read.iteration, 80);
    let mut trainer = Trainer::resume(&dir).expect("resume");
    assert_eq!(
        trainer.run(None, &mut quiet).expect("run"),
        RunEnd::Finished
    );
    drop(trainer);
    for file in ["checkpoint.bin", "metrics.csv", "tests.csv"] {
        assert!(
            bytes(&straight, file) == bytes(&dir, file),
            "{file} differs"
        );
    }
}

/// The field layout of a format-5 checkpoint: the state without the row digests.
#[derive(serde::Serialize)]
struct StateV5<'a> {
    seed: u64,
    iteration: u64,
    model: &'a aec_experiment::Model,
    world: &'a Option<aec_icub::WorldState>,
    interval_rng: &'a aec_experiment::seed::RunRng,
    action_rng: &'a aec_experiment::seed::RunRng,
    window: &'a aec_experiment::training::MetricsWindow,
    tests: &'a [aec_experiment::testing::TestSummary],
    identity: &'a Option<aec_experiment::training::RunIdentity>,
}

/// A checkpoint of format 5 (before the row digests) is read, its run resumes exactly, and the
/// digests of its files are recorded from then on.
#[test]
fn a_format_5_checkpoint_is_read_and_its_run_resumes_exactly() {
    use aec_experiment::checkpoint;
    use aec_experiment::training::TrainingState;
    let straight = fresh_dir("v5-straight");
    let mut trainer = Trainer::start(
        &straight,
        ExperimentConfig::tiny().check().expect("valid"),
        5,
    )
    .expect("start");
    trainer.run(None, &mut quiet).expect("run");
    drop(trainer);

    let dir = half_run("v5");
    let path = dir.join("checkpoint.bin");
    let state = TrainingState::load(&path).expect("load");
    let old = StateV5 {
        seed: state.seed,
        iteration: state.iteration,
        model: &state.model,
        world: &state.world,
        interval_rng: &state.interval_rng,
        action_rng: &state.action_rng,
        window: &state.window,
        tests: &state.tests,
        identity: &state.identity,
    };
    checkpoint::save(&path, &old).expect("save");
    let mut file = std::fs::read(&path).expect("read");
    file[8..12].copy_from_slice(&5u32.to_le_bytes());
    std::fs::write(&path, file).expect("write");
    let read = TrainingState::load(&path).expect("a format-5 checkpoint is read");
    assert!(read.identity.is_some() && read.rows.is_none());
    TrainedRun::open(&dir).expect("readers read it (unchecked rows)");
    let mut trainer = Trainer::resume(&dir).expect("resume");
    trainer.run(None, &mut quiet).expect("run");
    drop(trainer);
    for file in ["checkpoint.bin", "metrics.csv", "tests.csv"] {
        assert!(
            bytes(&straight, file) == bytes(&dir, file),
            "{file} differs"
        );
    }
}

/// Copies the files of a run directory (not `dictionaries/`).
fn copy_run(from: &Path, name: &str) -> PathBuf {
    let to = fresh_dir(name);
    std::fs::create_dir_all(&to).expect("dir");
    for entry in std::fs::read_dir(from).expect("read dir") {
        let path = entry.expect("entry").path();
        if path.is_file() {
            std::fs::copy(&path, to.join(path.file_name().expect("name"))).expect("copy");
        }
    }
    to
}

/// Issue 28 item 1: `train --out` into a directory without `config.toml` but with files no
/// aborted start leaves (a run whose config was removed, a user's own files) is refused, naming
/// them, and changes nothing.
#[test]
fn a_directory_holding_other_files_than_an_aborted_start_is_refused_naming_them() {
    let run = half_run("not-empty-source");
    let dir = copy_run(&run, "not-empty");
    std::fs::remove_file(dir.join("config.toml")).expect("rm");
    let checkpoint = bytes(&dir, "checkpoint.bin");
    let metrics = bytes(&dir, "metrics.csv");
    let err = Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 2)
        .expect_err("must be refused");
    let ExperimentError::RunDir(RunDirError::NotEmpty { entries, .. }) = &err else {
        panic!("expected NotEmpty, got {err}");
    };
    assert!(
        entries.contains(&"checkpoint.bin".to_owned())
            && entries.contains(&"metrics.csv".to_owned()),
        "{err}"
    );
    assert!(err.to_string().contains("`checkpoint.bin`"), "{err}");
    assert_eq!(bytes(&dir, "checkpoint.bin"), checkpoint);
    assert_eq!(bytes(&dir, "metrics.csv"), metrics);
    // A user's directory holding a lone `seed` (no claim beside it) is not a dead start.
    let user = fresh_dir("not-empty-user");
    std::fs::create_dir_all(&user).expect("dir");
    std::fs::write(user.join("seed"), "7\n").expect("write");
    let err = Trainer::start(&user, ExperimentConfig::tiny().check().expect("valid"), 2)
        .expect_err("refused");
    assert!(
        matches!(&err, ExperimentError::RunDir(RunDirError::NotEmpty { entries, .. }) if entries == &["seed"]),
        "{err}"
    );
    // What a start killed before its config leaves is taken over; an empty directory is used.
    std::fs::write(user.join(".aec-run"), "999999\n").expect("claim");
    std::fs::write(user.join("config.toml.tmp"), "half").expect("tmp");
    drop(
        Trainer::start(&user, ExperimentConfig::tiny().check().expect("valid"), 2)
            .expect("a dead start is taken over"),
    );
    let empty = fresh_dir("not-empty-empty");
    std::fs::create_dir_all(&empty).expect("dir");
    drop(
        Trainer::start(&empty, ExperimentConfig::tiny().check().expect("valid"), 2)
            .expect("an empty directory"),
    );
}

/// Issue 28 item 2: the lock is on the directory itself, so deleting `.aec-run` (a stale-lock
/// cleanup) does not let a second writer in.
#[test]
fn deleting_the_lock_file_does_not_let_a_second_writer_in() {
    let dir = fresh_dir("unlinked-lock");
    let trainer =
        Trainer::start(&dir, ExperimentConfig::tiny().check().expect("valid"), 1).expect("start");
    std::fs::remove_file(dir.join(".aec-run")).expect("rm .aec-run");
    let err = Trainer::resume(&dir).expect_err("a second writer must be refused");
    assert!(
        matches!(err, ExperimentError::RunDir(RunDirError::Locked { .. })),
        "{err}"
    );
    drop(trainer);
    Trainer::resume(&dir).expect("the lock goes with its holder");
}

/// Issue 28 item 3: a checkpoint of another seed, copied together with its `seed`, does not
/// cover this run's rows: resume and the readers refuse it, naming the file.
#[test]
fn a_foreign_checkpoint_copied_with_its_seed_is_refused() {
    let ours = half_run("foreign-ours");
    let theirs = fresh_dir("foreign-theirs");
    let mut other = Trainer::start(&theirs, ExperimentConfig::tiny().check().expect("valid"), 6)
        .expect("start");
    other.run(Some(80), &mut quiet).expect("run");
    drop(other);
    for file in ["checkpoint.bin", "seed"] {
        std::fs::copy(theirs.join(file), ours.join(file)).expect("copy");
    }
    let err = Trainer::resume(&ours).expect_err("a foreign checkpoint must be refused");
    assert!(
        matches!(&err, ExperimentError::RunDir(RunDirError::RowsChanged { path, iteration: 80, .. }) if path.ends_with("metrics.csv")),
        "{err}"
    );
    assert!(err.to_string().contains("comes from another run"), "{err}");
    let err = TrainedRun::open(&ours).expect_err("the readers refuse it too");
    assert!(
        matches!(&err, RunDataError::RunDir(RunDirError::RowsChanged { .. })),
        "{err}"
    );
}

/// Issue 28 item 5: one value edited in `metrics.csv` or `tests.csv` (row counts unchanged) is
/// refused by resume and by the readers, naming the file.
#[test]
fn an_edited_csv_value_is_refused_by_resume_and_the_readers() {
    for file in ["metrics.csv", "tests.csv"] {
        let dir = half_run(&format!("edited-{file}"));
        let text = read(&dir, file);
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        let mut fields: Vec<String> = lines[1].split(',').map(str::to_owned).collect();
        let last = fields.len() - 1;
        fields[last] = "0.125".into();
        lines[1] = fields.join(",");
        std::fs::write(dir.join(file), lines.join("\n") + "\n").expect("write");
        let err = Trainer::resume(&dir).expect_err("an edited value must be refused");
        assert!(
            matches!(&err, ExperimentError::RunDir(RunDirError::RowsChanged { path, .. }) if path.ends_with(file)),
            "{file}: {err}"
        );
        let err = TrainedRun::open(&dir).expect_err("the readers refuse it");
        assert!(err.to_string().contains(file), "{err}");
        let err = aec_experiment::run_data::RunResults::open(&dir).expect_err("results too");
        assert!(
            err.to_string().contains("is not the file this run wrote"),
            "{err}"
        );
        std::fs::write(dir.join(file), text).expect("undo");
        TrainedRun::open(&dir).expect("the undone edit reads");
    }
    // Rows past the checkpoint (a run being written) are not read, and not refused.
    let dir = half_run("edited-past");
    let mut metrics = read(&dir, "metrics.csv");
    let extra = metrics
        .lines()
        .last()
        .expect("row")
        .replacen("80,", "100,", 1);
    metrics.push_str(&extra);
    metrics.push('\n');
    std::fs::write(dir.join("metrics.csv"), metrics).expect("write");
    let run = TrainedRun::open(&dir).expect("rows past the checkpoint are left out");
    assert_eq!(run.metrics.rows.len(), 4);
}

/// Issue 28 item 6: every reader checks `config.toml` against the checkpoint, as resume does.
#[test]
fn every_reader_refuses_an_edited_config_naming_the_key() {
    let dir = half_run("reader-config");
    let path = dir.join("config.toml");
    let mut config = ExperimentConfig::read(&path).expect("read");
    config.textures.seed = 601;
    std::fs::write(&path, config.to_toml().expect("toml")).expect("write");
    for err in [
        TrainedRun::open(&dir).expect_err("figures, export"),
        aec_experiment::run_data::RunResults::open(&dir).expect_err("compare, report"),
    ] {
        let RunDataError::ConfigChanged { keys, .. } = &err else {
            panic!("expected ConfigChanged, got {err}");
        };
        assert_eq!(keys, &["textures.seed"], "{err}");
    }
}

/// Issue 28 item 16: a symlink in a run directory is refused (resume would append through it
/// to a file outside the run), and a run file is never written through one.
#[cfg(unix)]
#[test]
fn a_symlink_in_a_run_directory_is_refused_and_never_written_through() {
    let dir = half_run("symlink");
    let outside = fresh_dir("symlink-outside");
    std::fs::create_dir_all(&outside).expect("dir");
    let target = outside.join("metrics.csv");
    std::fs::rename(dir.join("metrics.csv"), &target).expect("move");
    std::os::unix::fs::symlink(&target, dir.join("metrics.csv")).expect("symlink");
    let before = std::fs::read(&target).expect("read");
    let err = Trainer::resume(&dir).expect_err("a symlink must be refused");
    assert!(
        matches!(&err, ExperimentError::RunDir(RunDirError::Symlink { path }) if path.ends_with("metrics.csv")),
        "{err}"
    );
    assert_eq!(std::fs::read(&target).expect("read"), before);
    // A `.tmp` symlink planted where a checkpoint write goes is not followed either.
    let log = aec_experiment::run_dir::CsvLog::new(dir.join("metrics.csv"), &["iteration"]);
    assert!(log.append(&["1".into()]).is_err());
    assert_eq!(std::fs::read(&target).expect("read"), before);
    let victim = outside.join("victim");
    std::fs::write(&victim, "keep").expect("write");
    std::os::unix::fs::symlink(&victim, outside.join("x.tmp")).expect("symlink");
    assert!(aec_experiment::run_dir::RunDir::write_atomic(&outside.join("x"), b"new").is_err());
    assert_eq!(std::fs::read_to_string(&victim).expect("read"), "keep");
}
